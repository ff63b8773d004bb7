"""Aᵀ·x for a structurally symmetric BSR matrix without storing Aᵀ (the adjoint of the
force-based rules, :mod:`.nonsymmetric`).

K_uu of every link network has a symmetric block pattern (blocks (i, j) and (j, i) of
each link, :func:`~micromacro.core.stiffness.block_pattern`), so Aᵀ has A's indptr and
indices; its block at slot s is ``data[order[s]]ᵀ`` with ``order`` the permutation of
:func:`.sa.transpose`. :func:`transpose_order` finds it (an index array of the blocks'
count, where the transpose gathers 36 numbers per block into a new matrix: 530 MB at
N = 1e5), and :func:`gathered_tmm` runs the product on it, row by row in parallel
(each row on one thread in one order: the same bits on any thread count).
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.sparse as sp

from micromacro._jit import njit
from micromacro.core.solver.kernels import FASTMATH

__all__ = ["transpose_order", "gathered_tmm"]


def transpose_order(indptr: np.ndarray, indices: np.ndarray, ncols: int) -> np.ndarray | None:
    """For each slot s of the transposed pattern, the slot of A whose block is Aᵀ's at s;
    None unless the pattern is symmetric (Aᵀ's indptr and indices are A's)."""
    nrows, nnz = indptr.shape[0] - 1, indices.shape[0]
    if nrows != ncols:
        return None
    number = np.arange(1, nnz + 1, dtype=np.int64)  # 1-based: none is an explicit zero
    t = sp.csr_matrix((number, indices, indptr), shape=(nrows, ncols)).T.tocsr()
    t.sort_indices()
    if not (np.array_equal(t.indptr, indptr) and np.array_equal(t.indices, indices)):
        return None
    return t.data - 1


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def _gathered_tmm(indptr, indices, order, data, x, y, beta, out):  # pragma: no cover
    """out = Aᵀ·x + beta·y on flat blocks: block s of row i of Aᵀ is data[order[s]]ᵀ."""
    for i in numba.prange(indptr.shape[0] - 1):
        acc = np.zeros(36)
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            g = order[p]
            for a in range(6):
                for b in range(6):
                    v = np.float64(data[g, 6 * b + a])
                    for q in range(6):
                        acc[6 * a + q] += v * x[j, 6 * b + q]
        if beta == 0.0:
            for k in range(36):
                out[i, k] = acc[k]
        else:
            for k in range(36):
                out[i, k] = acc[k] + beta * y[i, k]
    return out


def gathered_tmm(
    indptr: np.ndarray,
    indices: np.ndarray,
    order: np.ndarray,
    data: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    beta: float,
    out: np.ndarray,
) -> np.ndarray:
    """out = Aᵀ·x + beta·y for A = (indptr, indices, data) (6×6 blocks) of symmetric
    pattern, ``order`` from :func:`transpose_order`; x, y, out of shape (n, 6, 6),
    C-contiguous (y is not read when beta = 0)."""
    for a in (data, x, y, out):
        if not a.flags.c_contiguous or a.shape[1:] != (6, 6):
            raise ValueError(f"expected a C-contiguous (n, 6, 6) array, got shape {a.shape}")
    flat = [a.reshape(a.shape[0], 36) for a in (data, x, y, out)]
    _gathered_tmm(indptr, indices, order, flat[0], flat[1], flat[2], beta, flat[3])
    return out
