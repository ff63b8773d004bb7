"""Numba threads for the parallel kernels: the threading layer and the default count.

Used by the packing generator (:mod:`micromacro.generate.threads`) and the multigrid
solver (:mod:`micromacro.core.solver.sa`). Every kernel splits its work into fixed
chunks, so results are the same bit for bit on any thread count; threads only change
the speed.

Threading layer (issue 14.4): TBB's workers spin at every barrier and in its
finalisation (``pack --n 300 --threads 2`` took 43 s instead of 4.7 s, and the process
stayed alive minutes after writing its output in ``tbb::finalize``); GNU OpenMP's
workers also spin by default before they sleep, and the workqueue layer is not
thread-safe (two Python threads running a kernel at once abort the process). Measured
at N = 1e4 on a loaded machine (load 4–6 on 2 cores): one thread 10.5 s; two threads
138 s with OpenMP as it comes, 15.2 s with the workqueue, 9.3 s with OpenMP told to
wait passively (``OMP_WAIT_POLICY=PASSIVE``). So unless the user chose a layer
(``NUMBA_THREADING_LAYER``), :func:`_choose_layer` prefers OpenMP with passive waiting
(unless ``OMP_WAIT_POLICY`` is set), then the workqueue, then TBB. It must run before
Numba launches its threads (the first parallel kernel call, or
``numba.get_num_threads``) and before the OpenMP runtime is loaded: importing this
module does it.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from typing import Any

import numba
import numpy as np

from micromacro.errors import InputError

__all__ = ["LAYER_PRIORITY", "other_load", "idle_cores", "check_threads", "numba_threads"]

#: numba.config (its attributes are made at run time: typed Any)
_CONFIG: Any = numba.config
#: threading layers in order of preference (Numba wants all three; the workqueue is
#: always available, so TBB is never reached)
LAYER_PRIORITY = ["omp", "workqueue", "tbb"]


def _choose_layer() -> None:
    """Prefer a threading layer that does not spin, unless the user chose one."""
    if "NUMBA_THREADING_LAYER" in os.environ or "NUMBA_THREADING_LAYER_PRIORITY" in os.environ:
        return
    if _CONFIG.THREADING_LAYER == "default":
        _CONFIG.THREADING_LAYER_PRIORITY = list(LAYER_PRIORITY)
        os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # read when libgomp loads


_choose_layer()


def other_load(loadavg: str | None = None) -> float:
    """How many cores other processes keep busy: the smaller of the 1-minute load average
    and the processes runnable right now besides this one (Linux ``/proc/loadavg``), so
    that a job that has just ended does not count; the load average alone elsewhere."""
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):
        load = 0.0
    try:
        if loadavg is None:
            with open("/proc/loadavg") as fh:
                loadavg = fh.read()
        running = int(loadavg.split()[3].split("/")[0]) - 1  # minus this process
        return max(0.0, min(load, float(running)))
    except (OSError, IndexError, ValueError):
        return load


def idle_cores() -> tuple[int, float]:
    """(cores this process may run on, cores kept busy by others)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cores = os.cpu_count() or 1
    return cores, other_load()


def check_threads(threads: Any, limit: int | None = None) -> int:
    """``threads`` as a positive int, capped at ``limit`` and Numba's thread count."""
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise InputError(f"threads must be a positive integer, got {threads!r}")
    cap = _CONFIG.NUMBA_NUM_THREADS if limit is None else min(limit, _CONFIG.NUMBA_NUM_THREADS)
    return int(min(threads, cap))


@contextlib.contextmanager
def numba_threads(threads: int) -> Iterator[None]:
    """Run the block on ``threads`` Numba threads and one BLAS thread."""
    from threadpoolctl import threadpool_limits

    before = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        with threadpool_limits(limits=1):
            yield
    finally:
        numba.set_num_threads(before)
