"""The block writes of the assembly as a parallel Numba kernel (large matrices).

:meth:`~micromacro.core.stiffness.BlockPattern.put` writes each link's two 6×6 blocks
at their slots of the BSR data; NumPy's fancy-index assignment does it at ~1 GB/s,
this kernel at memory speed, on every thread. The slots of the links are distinct, so
the writes never meet and the result is the same bytes as NumPy's. Imported only for
chunks of :data:`~micromacro.core.stiffness.NUMBA_PUT_MIN` links or more (it loads Numba).
"""

from __future__ import annotations

import numba
import numpy as np

from micromacro._jit import njit

__all__ = ["put_blocks"]


@njit(parallel=True, cache=True)
def _put(data, ij, ji, kij, kji, transpose):  # pragma: no cover - compiled
    for ell in numba.prange(kij.shape[0]):
        p, q = ij[ell], ji[ell]
        for a in range(6):
            for b in range(6):
                data[p, a, b] = kij[ell, a, b]
                data[q, a, b] = kij[ell, b, a] if transpose else kji[ell, a, b]


def put_blocks(
    data: np.ndarray, ij: np.ndarray, ji: np.ndarray, kij: np.ndarray, kji: np.ndarray | None
) -> None:
    """data[ij] = kij, data[ji] = kji (default kijᵀ), for distinct slots ij, ji."""
    kij = np.ascontiguousarray(kij, dtype=data.dtype)
    other = kij if kji is None else np.ascontiguousarray(kji, dtype=data.dtype)
    _put(data, ij, ji, kij, other, kji is None)
