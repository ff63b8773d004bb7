"""Compile the Numba kernels once per machine, before any worker needs them (issue 27.3).

Every kernel is compiled with ``cache=True``: the first process that calls it compiles it
and writes it to Numba's on-disk cache, later processes load it in milliseconds. Without
this module a fresh clone's first study compiled the same kernels on every Dask worker
at once (two processes compiling on two cores, the first task 34–182 s) behind a bar whose
estimate of the remaining time made no sense.

:func:`warm_kernels` runs two small workloads that call every kernel with the argument
types of a study, each in its own process and both at once: the packing kernels
(:func:`micromacro.pack` of 60 spheres) and the network, assembly and solver kernels
(cutoff networks of perturbed FCC lattices, homogenized with the ``direct`` and ``sa``
backends, with the :class:`~micromacro.Homogenizer` of the study tasks and under the
force-based ``yade-cpm`` rule). It writes a
stamp file when they end; the stamp's name is a hash of what Numba's cache depends on
(the kernel sources' paths, sizes and modification times, the Numba, Python and CPU
versions, ``NUMBA_CACHE_DIR``), so a warm machine pays only that hash (no import of
Numba), and an edited kernel, another clone or another Numba warms up again.

``make run`` and ``make test`` call it once after the install (``python -m
micromacro.warmup``); ``micromacro study`` calls it before it starts its workers, so
the workers start after the cache is written.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

__all__ = ["KERNEL_MODULES", "COMPILE_ESTIMATE_S", "cache_key", "is_warm", "warm_kernels"]

#: the modules (relative to the package) whose functions are compiled with cache=True
#: (tests/test_warmup.py checks the list against the sources)
KERNEL_MODULES = (
    "core/fused_blocks.py",
    "core/link_blocks_jit.py",
    "core/scatter.py",
    "core/solver/kernels.py",
    "core/solver/transposed.py",
    "generate/cells.py",
    "generate/kernels.py",
)
#: the two workloads' wall time on the 2-core machine (36 s at load 3): the estimate printed
COMPILE_ESTIMATE_S = 40
#: environment of the workload processes: one thread, as the study's workers
_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}


def _cpu() -> str:
    """The CPU model (Linux ``/proc/cpuinfo``), else ``platform.processor()``."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def _version(dist: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(dist)
    except PackageNotFoundError:
        return "?"


def cache_key() -> str:
    """A hash of everything Numba's cache of the kernels depends on (no import of Numba).

    Returns
    -------
    str
        16 hexadecimal digits.
    """
    root = Path(__file__).resolve().parent
    parts = [sys.version, platform.machine(), _cpu(), os.environ.get("NUMBA_CACHE_DIR", "")]
    parts += [_version("numba"), _version("llvmlite"), _version("numpy")]
    for rel in KERNEL_MODULES:
        st = (root / rel).stat()
        parts.append(f"{root / rel}:{st.st_size}:{st.st_mtime_ns}")
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:16]


def _stamp_path() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "micromacro" / f"kernels-{cache_key()}.json"


def is_warm() -> bool:
    """Whether the kernels were compiled into Numba's cache on this machine (the stamp).

    Returns
    -------
    bool
        True when the stamp of :func:`cache_key` exists, or when Numba is switched off
        (``NUMBA_DISABLE_JIT``) and there is nothing to compile.
    """
    if os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"):
        return True
    return _stamp_path().exists()


def _pack_workload() -> None:
    """The packing kernels: a jammed packing of 60 spheres on one thread."""
    from micromacro.generate.compaction import pack

    pack(60, seed=0, threads=1)


def _lattice(cells: int, seed: int):
    """A perturbed FCC lattice of 4·cells³ spheres of radius 0.3 in a cube of edge cells."""
    import numpy as np

    from micromacro.core.cell import Cell
    from micromacro.core.packing import Packing

    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    grid = np.stack(np.meshgrid(*[np.arange(cells)] * 3, indexing="ij"), -1).reshape(-1, 1, 3)
    x = (grid + basis).reshape(-1, 3)
    x = x + np.random.default_rng(seed).uniform(-0.02, 0.02, x.shape)
    return Packing(x, Cell(float(cells)), 0.3)


def _solve_workload() -> None:
    """The network, assembly and solver kernels: ``direct`` (108 spheres) and ``sa``
    (256), by :func:`homogenize` and by the study's :class:`Homogenizer`; then
    :func:`_force_workload`."""
    from micromacro.core.homogenization import Homogenizer, homogenize
    from micromacro.core.network import links

    for cells in (3, 4):
        net = links(_lattice(cells, seed=cells), rint_ratio=1.6)
        homogenize(net, 1.0, 0.2)
        h = Homogenizer(net)
        for kn, ks in ((1.0, 0.2), (1.0, 0.0), (0.0, 1.0)):
            h(kn, ks)
    _force_workload()  # after the sa kernels it shares are in the cache


def _force_workload() -> None:
    """The kernels only the force-based rules call (energy rows, the non-symmetric
    scaling, GMRES's Gram–Schmidt, the adjoint's transposed product): ``yade-cpm`` on 256
    spheres with the ``sa`` backend (a first YADE-rule homogenize of 1000 spheres took
    9.7 s instead of 0.4 s without it)."""
    from micromacro.core.homogenization import homogenize
    from micromacro.core.network import links

    net = links(_lattice(4, seed=4), rint_ratio=1.6, link_rule="yade-cpm")
    homogenize(net, 1.0, 0.2, solver="sa")


WORKLOADS: dict[str, Callable[[], None]] = {"pack": _pack_workload, "solve": _solve_workload}


def _run_workloads() -> None:
    """Both workloads, each in its own process, at once; raise if one fails."""
    env = os.environ | _ENV
    procs = {
        name: subprocess.Popen(
            [sys.executable, "-m", "micromacro.warmup", "--workload", name],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name in WORKLOADS
    }
    errors = []
    for name, proc in procs.items():
        _, err = proc.communicate()
        if proc.returncode != 0:
            errors.append(
                f"{name}: {err.strip().splitlines()[-1] if err.strip() else proc.returncode}"
            )
    if errors:
        raise RuntimeError("compiling the kernels failed (" + "; ".join(errors) + ")")


def warm_kernels(
    note: Callable[[str], None] | None = None, run: Callable[[], None] | None = None
) -> float | None:
    """Compile every kernel into Numba's cache unless the stamp says it is there.

    Parameters
    ----------
    note : callable, optional
        Called with a one-line message before and after compiling (e.g. print to stderr);
        nothing is said on a warm machine.
    run : callable, optional
        What compiles (default: both workloads in two processes at once).

    Returns
    -------
    float or None
        The seconds it took, or None when the cache was already warm.
    """
    if is_warm():
        return None
    if note is not None:
        note(f"compiling kernels, once per machine, ~{COMPILE_ESTIMATE_S} s on 2 idle cores")
    t0 = time.perf_counter()
    (run or _run_workloads)()
    seconds = time.perf_counter() - t0
    stamp = _stamp_path()
    try:
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(json.dumps({"seconds": round(seconds, 1), "finished": time.time()}))
    except OSError:  # no writable cache folder: the next run loads the kernels again (~5 s)
        pass
    if note is not None:
        note(f"kernels compiled in {seconds:.0f} s (Numba's cache; later runs load them)")
    return seconds


def main(argv: list[str] | None = None) -> int:
    """``python -m micromacro.warmup [--workload pack|solve]``: warm the cache (or run one
    workload, in the processes :func:`warm_kernels` starts)."""
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--workload"] and len(argv) == 2 and argv[1] in WORKLOADS:
        WORKLOADS[argv[1]]()
        return 0
    if argv:
        print("usage: python -m micromacro.warmup [--workload pack|solve]", file=sys.stderr)
        return 2
    if warm_kernels(lambda s: print(f"micromacro: {s}", file=sys.stderr, flush=True)) is None:
        print("micromacro: kernels already compiled on this machine", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
