"""``numba.njit`` with LLVM's SLP (superword) vectoriser switched on for one function.

Numba turns the SLP vectoriser off for all code by default (numba PR #8852: LLVM
miscompiled some patterns). It is what packs the fixed-size inner loops of the 6×6
block kernels of the solver into AVX2 FMAs: without it, LLVM vectorises the loop over
the blocks of a row instead, with 36 four-wide accumulators that spill to the stack.
Measured on the 2-core EPYC machine, the product of the N = 1e5, R_int/R = 1.6 matrix
(1.84 M 6×6 blocks) with six vectors: 189 ms → 97 ms on one thread, 96 ms → 53 ms on
two. The tests compare every kernel with SciPy's products, so a miscompilation fails them.

The switch is Numba's own (``numba.config.SLP_VECTORIZE``, read when a function is
compiled): :func:`njit` sets it, under a lock, only while a new signature is compiled
or loaded from the cache, and restores it, so other code keeps Numba's default.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable
from typing import Any

import numba

__all__ = ["njit"]

#: numba.config (its attributes are made at run time: typed Any)
_CONFIG: Any = numba.config
_LOCK = threading.RLock()


def njit(**options: Any) -> Callable[[Callable], Callable]:
    """Decorator: ``numba.njit(**options)`` compiled with the SLP vectoriser on.

    The wrapper calls the dispatcher directly once the argument types have a compiled
    overload (its ``dispatcher`` attribute is the Numba dispatcher).
    """

    def wrap(fn: Callable) -> Callable:
        dispatcher = numba.njit(**options)(fn)
        if not hasattr(dispatcher, "overloads"):  # NUMBA_DISABLE_JIT: the plain function
            return dispatcher

        @functools.wraps(fn)
        def call(*args: Any) -> Any:
            types = tuple(dispatcher.typeof_pyval(a) for a in args)
            if types in dispatcher.overloads:
                return dispatcher(*args)
            with _LOCK:
                saved = _CONFIG.SLP_VECTORIZE
                _CONFIG.SLP_VECTORIZE = 1
                try:
                    return dispatcher(*args)
                finally:
                    _CONFIG.SLP_VECTORIZE = saved

        call.dispatcher = dispatcher  # type: ignore[attr-defined]
        return call

    return wrap
