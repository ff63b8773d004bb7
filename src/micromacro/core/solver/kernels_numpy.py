"""The multigrid kernels of :mod:`.kernels` in NumPy and SciPy, for small cells.

The same functions with the same arguments and in-place semantics as the Numba kernels,
so :mod:`.sa` runs on either set (:func:`.sa.kernels_for`). Inside
:func:`~micromacro.core.kernel_set.numpy_kernels` the ``"sa"`` backend uses these below
:data:`.sa.NUMPY_BLOCKS` block rows: a fresh process then never imports Numba or loads
its cached kernels, which took longer than the whole solve of a 1000-particle cell
(issue 27.2). The sums run in NumPy's and SciPy's order, not the
kernels' fixed chunks: results agree with the compiled set to rounding, and are the same
on every run.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = [
    "name",
    "bsr_mm",
    "bsr_tmm",
    "chebyshev_step",
    "column_dots",
    "scale_block_rows",
    "spgemm_symbolic",
    "spgemm_numeric",
    "spd_block_inverses",
    "block_dots",
    "lanczos_step",
    "gather_transposed",
]


#: the kernel set's name (:func:`.sa.kernels_for`)
name = "numpy"


def _matrix(indptr, indices, data, ncols: int) -> sp.bsr_matrix:
    """The SciPy BSR view of (indptr, indices, data), float64 (a float32 level is cast)."""
    r, c = data.shape[1:]
    shape = ((indptr.shape[0] - 1) * r, ncols * c)
    return sp.bsr_matrix((data.astype(np.float64, copy=False), indices, indptr), shape=shape)


def bsr_mm(indptr, indices, data, x, alpha, y, beta, out):
    """out = alpha·A·x + beta·y for 6×6 blocks, x, y, out of shape (n, 6, 6)."""
    ax = _matrix(indptr, indices, data, x.shape[0]) @ x.reshape(-1, x.shape[2])
    ax = ax.reshape(out.shape)
    if beta == 0.0:
        np.multiply(ax, alpha, out=out)
    else:
        ax *= alpha
        np.add(ax, beta * y, out=out)
    return out


def bsr_tmm(indptr, indices, data, r, ncols, out):
    """out = Aᵀ·r for a BSR matrix A (6×6 blocks)."""
    atr = _matrix(indptr, indices, data, ncols).T @ r.reshape(-1, r.shape[2])
    out[...] = atr.reshape(out.shape)
    return out


def chebyshev_step(dinv, r, d, x, c_d, c_r, first):
    """d ← c_d·d + c_r·D⁻¹r, then x ← x + d (``first``: x ← d)."""
    z = np.matmul(dinv, r)
    z *= c_r
    if c_d != 0.0:
        z += c_d * d
    d[...] = z
    if first:
        x[...] = z
    else:
        x += z


def spd_block_inverses(blocks, rcond, out):
    """Marks every block for the caller's eigendecomposition (``out`` is left as it is):
    :func:`.sa.pseudo_inverse_blocks` then inverts them all with ``np.linalg.eigh``."""
    return np.ones(blocks.shape[0], dtype=bool)


def scale_block_rows(indptr, data, blocks, factor):
    """data[p] ← factor · blocks[i] · data[p] for every block p of row i (in place)."""
    rows = np.repeat(np.arange(indptr.shape[0] - 1), np.diff(indptr))
    data[...] = factor * np.matmul(blocks[rows], data)
    return data


def spgemm_symbolic(a_ptr, a_ind, b_ptr, b_ind, ncols):
    """Row pointer (int64) and sorted column indices (int32) of the pattern of C = A·B."""
    na, nb = a_ptr.shape[0] - 1, b_ptr.shape[0] - 1
    a = sp.csr_matrix((np.ones(a_ind.shape[0]), a_ind, a_ptr), shape=(na, nb))
    b = sp.csr_matrix((np.ones(b_ind.shape[0]), b_ind, b_ptr), shape=(nb, ncols))
    c = a @ b  # positive sums: no entry of the pattern cancels
    c.sort_indices()
    return c.indptr.astype(np.int64), c.indices.astype(np.int32)


def spgemm_numeric(a_ptr, a_ind, a_data, b_ptr, b_ind, b_data, c_ptr, c_ind, c_data, ncols):
    """Fill ``c_data`` (its dtype) with the blocks of C = A·B on the pattern (c_ptr, c_ind)."""
    a = _matrix(a_ptr, a_ind, a_data, b_ptr.shape[0] - 1)
    c = (a @ _matrix(b_ptr, b_ind, b_data, ncols)).tobsr(blocksize=c_data.shape[1:])
    c.sort_indices()
    rows = np.repeat(np.arange(c.indptr.shape[0] - 1, dtype=np.int64), np.diff(c.indptr))
    want = np.repeat(np.arange(c_ptr.shape[0] - 1, dtype=np.int64), np.diff(c_ptr))
    keys = rows * ncols + c.indices
    slots = np.searchsorted(keys, want * ncols + c_ind)
    slots = np.minimum(slots, max(keys.shape[0] - 1, 0))
    found = keys[slots] == want * ncols + c_ind if keys.size else np.zeros(want.shape, bool)
    c_data[...] = 0.0
    c_data[found] = c.data[slots[found]]
    return c_data


def block_dots(blocks, u):
    """Σ_i u_iᵀ·blocks[i]·u_i per column of u (n, 6, k)."""
    return np.einsum("iaq,iaq->q", u, np.matmul(blocks, u))


def lanczos_step(dinv, D, av, v, v_old, alpha, beta, w):
    """w = D⁻¹·av − α·v − β·v_old per column; returns wᵀ·D·w per column."""
    w[...] = np.matmul(dinv, av) - alpha * v - beta * v_old
    return block_dots(D, w)


def gather_transposed(data, order, out):
    """out[p] = data[order[p]]ᵀ."""
    out[...] = np.swapaxes(data[order], 1, 2)
    return out


def column_dots(u, v):
    """Σ_rows u·v per column of (n, k) arrays."""
    return np.einsum("ij,ij->j", u, v)
