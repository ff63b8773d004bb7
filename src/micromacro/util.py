"""Small helpers shared by the stages: atomic file writes, JSON conversion, progress bars,
thread limits, the bad value in a message. One copy of each; every module uses these."""

from __future__ import annotations

import contextlib
import os
import stat
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO


def process_umask() -> int:
    """The process umask (read by setting and restoring it; there is no getter)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: the output name that means standard output (``--json -``)
STDOUT = "-"


def is_stream(path: str | os.PathLike) -> bool:
    """True for ``-`` and for an existing path that is not a regular file or a folder
    (``/dev/stdout``, ``/dev/null``, a named pipe): written in place, never replaced."""
    if str(path) == STDOUT:
        return True
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))


@contextlib.contextmanager
def _stream(path: str | os.PathLike, mode: str, **kwargs) -> Iterator[IO]:
    """Standard output for ``-`` (text modes only), else the device or pipe opened as it is."""
    if str(path) != STDOUT:
        with open(path, mode, **kwargs) as fh:
            yield fh
        return
    if "b" in mode:
        yield sys.stdout.buffer
        sys.stdout.buffer.flush()
    else:
        yield sys.stdout
        sys.stdout.flush()


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", **kwargs) -> Iterator[IO]:
    """Open a temporary file beside ``path``; rename it onto ``path`` only on success.

    Nothing half-written is ever left at ``path``: on any exception the temporary
    file is removed and ``path`` keeps its previous content (or stays absent). A stream
    (:func:`is_stream`: ``-`` for standard output, a device, a pipe) is written in place.
    """
    if is_stream(path):
        with _stream(path, mode, **kwargs) as fh:
            yield fh
        return
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    except PermissionError as err:
        raise PermissionError(f"cannot write to {directory}: permission denied") from err
    try:
        os.fchmod(fd, 0o666 & ~process_umask())  # mkstemp makes 0600; give the mode open() would
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def physical_memory() -> float | None:
    """Bytes of physical memory of this machine (None where the OS does not say)."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):  # not POSIX: no check
        return None


def _nearest_existing(path: Path) -> Path:
    """``path`` or its nearest ancestor that exists (``.`` for a relative path)."""
    for candidate in (path, *path.parents):
        if candidate.exists():
            return candidate
    return Path(".")


def check_writable(
    path: str | os.PathLike,
    what: str,
    folder: bool = False,
    inputs: tuple = (),
    stdout: bool = False,
) -> Path:
    """Refuse, before any work, an output that cannot be written (one-line InputError).

    A temporary file is created and removed beside ``path`` (in it, for a ``folder``
    that exists; in its nearest existing ancestor for a folder that is still to be
    made): what fails after hours of work fails now instead. ``what`` names the option
    in the message (``"--json"``, ``"-o"``). An output that is one of the command's
    ``inputs`` is refused (it would be overwritten); a device or pipe must be writable;
    ``-`` (standard output) is accepted only where ``stdout`` says the output can go there.

    Parameters
    ----------
    path : str or os.PathLike
        The file (``folder=False``) or folder (``folder=True``) to be written.
    what : str
        The option that gave ``path``, for the message.
    folder : bool
        ``path`` is a folder that is written into (and made if missing).
    inputs : tuple of str or os.PathLike, optional
        The files the command reads, which ``path`` must not be.
    stdout : bool, optional
        Whether ``-`` (standard output) is a valid ``path``.

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`.
    """
    from micromacro.errors import InputError

    if str(path) == STDOUT and not folder:
        if stdout:
            return Path(path)
        raise InputError(f"{what} -: standard output is not an option here; give a file name")
    p = Path(path)
    if not folder and p.is_dir():
        raise InputError(f"{what} {p}: is a directory, not a file")
    _refuse_inputs(p, what, inputs)
    if not folder and is_stream(p):
        if not os.access(p, os.W_OK):
            raise InputError(f"{what} {p}: cannot write (permission denied)")
        return p
    start = p if folder else (p.parent if str(p.parent) else Path("."))
    base = _nearest_existing(start)
    if not base.is_dir():
        raise InputError(f"{what} {p}: cannot write ({base} is a file, not a directory)")
    if base != start and not folder:
        raise InputError(f"{what} {p}: cannot write (directory {start} does not exist)")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".check", dir=base)
        os.close(fd)
        os.unlink(tmp)
    except PermissionError as err:
        raise InputError(f"{what} {p}: cannot write (directory {base} is not writable)") from err
    except OSError as err:
        raise InputError(
            f"{what} {p}: cannot write (cannot create a file in {base}: {err.strerror or err})"
        ) from err
    return p


def _refuse_inputs(p: Path, what: str, inputs: tuple) -> None:
    """InputError if the output ``p`` is one of the ``inputs`` (the same file)."""
    from micromacro.errors import InputError

    for source in inputs:
        try:
            same = os.path.samefile(p, source)
        except OSError:  # one of them does not exist
            same = False
        if same:
            raise InputError(
                f"{what} {p}: is the input file {source}, which it would overwrite; "
                "choose another name"
            )


def json_ready(v, nan_as_none: bool = True):
    """Nested NumPy containers -> plain Python for ``json.dump`` (non-finite floats -> None)."""
    import math

    import numpy as np

    if isinstance(v, np.ndarray):
        return json_ready(v.tolist(), nan_as_none)
    if isinstance(v, dict):
        return {str(k): json_ready(x, nan_as_none) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_ready(x, nan_as_none) for x in v]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (float, np.floating)):
        return None if nan_as_none and not math.isfinite(v) else float(v)
    if isinstance(v, np.integer):
        return int(v)
    return v


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """Limit BLAS/OpenMP pools to one thread (many small NumPy calls run faster so)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        yield


@contextlib.contextmanager
def native_stdout_to(path: str | os.PathLike) -> Iterator[None]:
    """Send what compiled code prints to standard output (file descriptor 1, which
    ``sys.stdout`` does not see) to the file ``path`` (appended), e.g. an engine's own
    console output; C's stdio buffers are flushed before fd 1 is restored."""
    import ctypes
    import sys

    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(path, "ab") as log:
            os.dup2(log.fileno(), 1)
            try:
                yield
            finally:
                ctypes.CDLL(None).fflush(None)
                os.dup2(saved, 1)
    finally:
        os.close(saved)


#: seconds between two progress lines when stderr is not a terminal (a batch job's log)
LOG_INTERVAL = 30.0


def progress_bar(total: int | None, desc: str, enabled: bool = True, unit: str = "it", **kwargs):
    """A tqdm bar on stderr (the one place the package configures tqdm).

    ``enabled=False`` gives a disabled bar whose methods do nothing, so callers never
    branch on it. Extra keyword arguments go to :class:`tqdm.tqdm`. When stderr is not a
    terminal (a log file, a pipe), the bar prints plain lines instead of redrawing one:
    the first, then at most one every ``LOG_INTERVAL`` seconds, and the last state.
    """
    import sys

    from tqdm import tqdm

    options = {"file": sys.stderr, "dynamic_ncols": True, "leave": False, "smoothing": 0.1}
    isatty = getattr(sys.stderr, "isatty", None)
    cls = tqdm if isatty is not None and isatty() else _log_bar_class()
    return cls(total=total, desc=desc, unit=unit, disable=not enabled, **(options | kwargs))


def _log_bar_class():
    """A tqdm subclass for logs: one line per display, rate-limited (see progress_bar)."""
    import time

    from tqdm import tqdm

    class LogBar(tqdm):
        _logged_at = -float("inf")
        _last_line = ""

        def __init__(self, *args, **kwargs):
            # the last state is printed on close anyway; tqdm's leave=True would add an
            # empty line after it
            super().__init__(*args, **(kwargs | {"leave": False}))

        def display(self, msg=None, pos=None):
            closing = self.disable  # tqdm.close sets it before its last display
            if msg == "" and not closing:
                return False
            now = time.monotonic()
            if not closing and now - self._logged_at < LOG_INTERVAL:
                return False
            line = self.__str__() if not msg else msg
            if line != self._last_line:
                self.fp.write(line + "\n")
                self.fp.flush()
            self._logged_at, self._last_line = now, line
            return False  # nothing for tqdm.close to clear

    return LogBar


@contextlib.contextmanager
def kept_warnings() -> Iterator[list[str]]:
    """Warnings shown as usual inside the block, and their texts kept in the list yielded
    (for a JSON record of the run)."""
    import warnings

    texts: list[str] = []
    shown = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        texts.append(str(message))
        shown(message, category, filename, lineno, file, line)

    warnings.showwarning = show
    try:
        yield texts
    finally:
        warnings.showwarning = shown


def with_value(msg: str, value: object) -> str:
    """``msg`` naming the bad ``value``: ``" (got 'x')"`` appended unless it already does.

    A validator's own message names the value ("..., got nan", "unknown area 'mni'");
    pydantic's do not. Appending blindly gave "got nan (got nan)".
    """
    shown = (
        repr(value) in msg
        if isinstance(value, str)
        else (f"got {value!r}" in msg or f"got {value}" in msg)
    )
    return msg if shown else f"{msg} (got {value!r})"
