"""Command-line interface: ``micromacro SUBCOMMAND ...``.

Each subcommand lives in its own module of this package and exposes
``register(subparsers)``, which adds its parser and sets ``func=run``. Any
:class:`~micromacro.errors.InputError` (and file-system errors) becomes a one-line
message on stderr and exit status 2; Ctrl-C exits with 130, SIGTERM (handled as Ctrl-C:
a study keeps its points and tables) with 143. Never a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import threading
import warnings
from collections.abc import Iterator

from micromacro._version import __version__
from micromacro.cli._startup import defer_unused_imports
from micromacro.errors import InputError

#: subcommand modules, in the order shown by --help
SUBCOMMANDS = (
    "homogenize",
    "pack",
    "quality",
    "study",
    "plot",
    "calibrate",
    "export_yade",
    "export_oofem",
    "export_lammps",
)


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The ``micromacro`` parser; with ``argv`` that names a command first, only that
    command's module is imported and its parser built (a third of ``--version``'s time)."""
    parser = argparse.ArgumentParser(
        prog="micromacro",
        description="Calibrate discrete particle models: link stiffnesses (k_N, k_S, R_int) "
        "to macroscopic elastic constants (E, nu) by periodic-cell homogenization.",
    )
    parser.add_argument("--version", action="version", version=f"micromacro {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    command = {name.replace("_", "-"): name for name in SUBCOMMANDS}.get(argv[0] if argv else "")
    for name in (command,) if command else SUBCOMMANDS:
        try:
            module = importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as exc:
            if exc.name == f"{__name__}.{name}":
                continue  # subcommand not built yet
            raise
        module.register(sub)
    return parser


def _showwarning(message, category, filename, lineno, file=None, line=None):
    print(f"micromacro: warning: {message}", file=sys.stderr)


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill``, a batch system's time limit), handled as Ctrl-C: a study keeps
    its stored points, writes their tables and says how to resume."""


def _terminate(signum: int, frame: object) -> None:
    raise Terminated


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM raises :class:`Terminated` while a command runs (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _stdout_gone() -> bool:
    """Whether stdout is a pipe whose reader has closed it (POLLERR on its write end)."""
    import select

    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        return any(ev & select.POLLERR for _, ev in poller.poll(0))
    except (AttributeError, OSError, ValueError):  # no poll (Windows), no real stdout
        return True


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    warnings.showwarning = _showwarning
    defer_unused_imports()
    try:
        with _sigterm_as_interrupt():
            return int(args.func(args) or 0)
    except InputError as exc:
        print(f"micromacro: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError as exc:
        if not _stdout_gone():
            print(f"micromacro: error: BrokenPipeError: {exc}", file=sys.stderr)
            return 1
        # the reader of stdout left (``| head``): stop quietly, as cat and grep do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, as a shell reports a process killed by it
    except (OSError, MemoryError) as exc:
        print(f"micromacro: error: {exc.__class__.__name__}: {exc}", file=sys.stderr)
        return 1
    except Terminated:
        print("micromacro: terminated (SIGTERM)", file=sys.stderr)
        return 128 + signal.SIGTERM
    except KeyboardInterrupt:
        print("micromacro: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
