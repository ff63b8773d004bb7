"""Numba kernels of the multigrid backend: BSR products with several vectors, SpGEMM.

Every kernel runs its block rows in parallel (``prange``) and computes each row in one
fixed order on one thread, so the results are the same bit for bit on any number of
threads. Matrices are BSR arrays ``(indptr, indices, data)`` with ``data`` of shape
(nnzb, r, c), float64 or float32 (products accumulate in float64); vectors are stacks
of blocks, shape (rows, c, k), for k right-hand sides at once (k = 6 in the products).
"""

from __future__ import annotations

import numba
import numpy as np

from micromacro.core.solver._bsr66 import SPGEMM_CHUNKS, bsr_mm, spgemm_numeric

__all__ = [
    "bsr_mm",
    "bsr_tmm",
    "chebyshev_step",
    "block_apply",
    "column_dots",
    "cg_update",
    "cg_direction",
    "scale_block_rows",
    "spgemm_symbolic",
    "spgemm_numeric",
]

#: chunks of block rows of the reductions (SpGEMM: SPGEMM_CHUNKS, one marker array each)
MM_CHUNKS = 256


@numba.njit(parallel=True, cache=True)
def chebyshev_step(dinv, r, d, x, c_d, c_r):  # pragma: no cover - compiled
    """d ← c_d·d + c_r·D⁻¹r, then x ← x + d, row by row (d is not read when c_d = 0)."""
    nb = r.shape[0]
    k = r.shape[2]
    for i in numba.prange(nb):
        for a in range(6):
            for q in range(k):
                z = 0.0
                for b in range(6):
                    z += dinv[i, a, b] * r[i, b, q]
                v = c_r * z if c_d == 0.0 else c_d * d[i, a, q] + c_r * z
                d[i, a, q] = v
                x[i, a, q] += v


@numba.njit(parallel=True, cache=True)
def block_apply(blocks, x, out):  # pragma: no cover - compiled
    """out[i] = blocks[i]·x[i] for a block-diagonal matrix (rows in parallel)."""
    nb, r, c = blocks.shape
    k = x.shape[2]
    for i in numba.prange(nb):
        for a in range(r):
            for q in range(k):
                s = 0.0
                for b in range(c):
                    s += blocks[i, a, b] * x[i, b, q]
                out[i, a, q] = s
    return out


@numba.njit(parallel=True, cache=True)
def spgemm_symbolic(a_ptr, a_ind, b_ptr, b_ind, ncols):  # pragma: no cover - compiled
    """Row pointer and sorted column indices of the block pattern of C = A·B."""
    n = a_ptr.shape[0] - 1
    counts = np.zeros(n + 1, dtype=np.int64)
    chunk = (n + SPGEMM_CHUNKS - 1) // SPGEMM_CHUNKS
    for t in numba.prange(SPGEMM_CHUNKS):
        mark = np.full(ncols, -1, dtype=np.int64)
        for i in range(t * chunk, min(n, (t + 1) * chunk)):
            m = 0
            for p in range(a_ptr[i], a_ptr[i + 1]):
                g = a_ind[p]
                for s in range(b_ptr[g], b_ptr[g + 1]):
                    col = b_ind[s]
                    if mark[col] != i:
                        mark[col] = i
                        m += 1
            counts[i + 1] = m
    ptr = np.cumsum(counts)
    ind = np.empty(ptr[-1], dtype=np.int32)
    for t in numba.prange(SPGEMM_CHUNKS):
        mark = np.full(ncols, -1, dtype=np.int64)
        for i in range(t * chunk, min(n, (t + 1) * chunk)):
            m = ptr[i]
            for p in range(a_ptr[i], a_ptr[i + 1]):
                g = a_ind[p]
                for s in range(b_ptr[g], b_ptr[g + 1]):
                    col = b_ind[s]
                    if mark[col] != i:
                        mark[col] = i
                        ind[m] = col
                        m += 1
            ind[ptr[i] : m].sort()
    return ptr, ind


@numba.njit(parallel=True, cache=True)
def scale_block_rows(indptr, data, blocks, factor):  # pragma: no cover - compiled
    """data[p] ← factor · blocks[i] · data[p] for every block p of row i (in place)."""
    nb = indptr.shape[0] - 1
    r, c = data.shape[1], data.shape[2]
    tmp_rows = blocks.shape[1]
    for i in numba.prange(nb):
        tmp = np.empty((tmp_rows, c))
        for p in range(indptr[i], indptr[i + 1]):
            for a in range(tmp_rows):
                for q in range(c):
                    s = 0.0
                    for b in range(r):
                        s += blocks[i, a, b] * data[p, b, q]
                    tmp[a, q] = s
            for a in range(tmp_rows):
                for q in range(c):
                    data[p, a, q] = factor * tmp[a, q]
    return data


@numba.njit(parallel=True, cache=True)
def column_dots(u, v):  # pragma: no cover - compiled
    """Σ_rows u·v per column of (n, k) arrays; partial sums in fixed chunks (deterministic)."""
    n, k = u.shape
    chunk = (n + MM_CHUNKS - 1) // MM_CHUNKS
    part = np.zeros((MM_CHUNKS, k))
    for t in numba.prange(MM_CHUNKS):
        for i in range(t * chunk, min(n, (t + 1) * chunk)):
            for q in range(k):
                part[t, q] += u[i, q] * v[i, q]
    return part.sum(axis=0)


@numba.njit(parallel=True, cache=True)
def cg_update(x, r, p, ap, alpha):  # pragma: no cover - compiled
    """x ← x + α·p, r ← r − α·ap per column; returns ‖r‖² per column (fixed chunks)."""
    n, k = x.shape
    chunk = (n + MM_CHUNKS - 1) // MM_CHUNKS
    part = np.zeros((MM_CHUNKS, k))
    for t in numba.prange(MM_CHUNKS):
        for i in range(t * chunk, min(n, (t + 1) * chunk)):
            for q in range(k):
                x[i, q] += alpha[q] * p[i, q]
                v = r[i, q] - alpha[q] * ap[i, q]
                r[i, q] = v
                part[t, q] += v * v
    return part.sum(axis=0)


@numba.njit(parallel=True, cache=True)
def cg_direction(p, z, beta):  # pragma: no cover - compiled
    """p ← z + β·p per column, in place."""
    n, k = p.shape
    for i in numba.prange(n):
        for q in range(k):
            p[i, q] = z[i, q] + beta[q] * p[i, q]


#: fixed parts of the transposed product (one partial sum each, added in order)
TMM_PARTS = 8


@numba.njit(parallel=True, cache=True)
def bsr_tmm(indptr, indices, data, r, ncols, out):  # pragma: no cover - compiled
    """out = Aᵀ·r for a BSR matrix A (6×6 blocks) without storing Aᵀ.

    The block rows are cut into :data:`TMM_PARTS` fixed parts, each scattering into its
    own partial sum; the parts are added in order, so the result is the same on any
    thread count.
    """
    nb = indptr.shape[0] - 1
    part = np.zeros((TMM_PARTS, ncols, 6, 6))
    chunk = (nb + TMM_PARTS - 1) // TMM_PARTS
    for t in numba.prange(TMM_PARTS):
        for f in range(t * chunk, min(nb, (t + 1) * chunk)):
            for p in range(indptr[f], indptr[f + 1]):
                col = indices[p]
                for b in range(6):
                    for a in range(6):
                        v = np.float64(data[p, a, b])
                        for q in range(6):
                            part[t, col, b, q] += v * r[f, a, q]
    out[...] = 0.0
    for t in range(TMM_PARTS):
        out += part[t]
    return out
