"""How many Numba threads a packing runs on (the threading layer: :mod:`micromacro.parallel`).

The work is always split into ``NCHUNK`` = 2 fixed chunks, so the coordinates are the
same bit for bit for 1 or 2 threads; the thread count only changes the speed. Each FIRE
step has three thread barriers, so a thread that shares its core with another busy
process stalls them all: two threads are used by default only on idle cores, for N
large enough to pay (:func:`_default_threads`).
"""

from __future__ import annotations

import sys

from micromacro import parallel
from micromacro.generate.kernels import NCHUNK
from micromacro.parallel import LAYER_PRIORITY, numba_threads

__all__ = ["LAYER_PRIORITY", "threads_for", "numba_threads"]


def _default_threads(n: int, progress: bool) -> int:
    """NCHUNK threads for n ≥ 5000 on a machine with that many idle cores, else 1."""
    if n < 5000:
        return 1
    cores, busy = parallel.idle_cores()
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
    return parallel.check_threads(threads, NCHUNK)
