"""How many Numba threads a packing runs on, and on which threading layer.

The work is always split into ``NCHUNK`` = 2 fixed chunks, so the coordinates are the
same bit for bit for 1 or 2 threads; the thread count only changes the speed. Each FIRE
step has three thread barriers, so a thread that shares its core with another busy
process stalls them all: two threads are used by default only on idle cores, for N
large enough to pay (:func:`_default_threads`).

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
import sys
from collections.abc import Iterator
from typing import Any

import numba
import numpy as np

from micromacro.errors import InputError
from micromacro.generate.kernels import NCHUNK

__all__ = ["LAYER_PRIORITY", "threads_for", "numba_threads"]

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


def _other_load(loadavg: str | None = None) -> float:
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


def _default_threads(n: int, progress: bool) -> int:
    """NCHUNK threads for n ≥ 5000 on a machine with that many idle cores, else 1."""
    if n < 5000:
        return 1
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cores = os.cpu_count() or 1
    busy = _other_load()
    if cores >= NCHUNK and busy < cores - 1.5:
        return NCHUNK
    if progress and cores >= NCHUNK:
        print(
            f"pack: machine busy (load {busy:.1f} on {cores} cores): 1 thread "
            f"(--threads {NCHUNK} to override)",
            file=sys.stderr,
        )
    return 1


def threads_for(threads: int | None, n: int, progress: bool) -> int:
    """The thread count to run on: ``threads`` (checked) or the default for ``n``."""
    if threads is None:
        threads = _default_threads(n, progress)
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise InputError(f"threads must be a positive integer, got {threads!r}")
    return int(min(threads, NCHUNK, _CONFIG.NUMBA_NUM_THREADS))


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
