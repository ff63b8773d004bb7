"""Numba kernels of the multigrid backend: BSR products with several vectors, SpGEMM.

Every kernel runs its block rows in parallel (``prange``) and computes each row in one
fixed order on one thread, so the results are the same bit for bit on any number of
threads. Matrices are BSR arrays ``(indptr, indices, data)`` with ``data`` of shape
(nnzb, r, c), float64 or float32 (products accumulate in float64); vectors are stacks
of blocks, shape (rows, c, k), for k right-hand sides at once (k = 6 in the products).
The 6×6-block kernels work on flat views (a block as 36 numbers) and are compiled with
LLVM's SLP vectoriser (:mod:`micromacro._jit`), which packs their fixed 6-long inner
loops into FMAs; ``FASTMATH`` lets it reassociate the sums (round-off differs from strict
IEEE order, but is the same on any thread count).
"""

from __future__ import annotations

import numba
import numpy as np

from micromacro._jit import njit

__all__ = [
    "name",
    "bsr_mm",
    "bsr_tmm",
    "chebyshev_step",
    "column_dots",
    "cg_update",
    "cg_direction",
    "scale_block_rows",
    "spgemm_symbolic",
    "spgemm_numeric",
    "spd_block_inverses",
    "block_dots",
    "lanczos_step",
    "gather_transposed",
    "scale_symmetric",
    "gram_schmidt",
]

#: the kernel set's name (:func:`.sa.kernels_for`)
name = "numba"
#: chunks of block rows of the reductions
MM_CHUNKS = 256
#: chunks of block rows of the SpGEMM (one slot map and accumulator each)
SPGEMM_CHUNKS = 64
#: LLVM flags of the block products: reassociation and FMA contraction
FASTMATH = {"reassoc", "contract"}


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def _bsr_mm(indptr, indices, data, x, alpha, y, beta, out):  # pragma: no cover - compiled
    """out = alpha·A·x + beta·y on flat blocks: data (nnzb, 36), x, y, out (n, 36)."""
    nb = indptr.shape[0] - 1
    for i in numba.prange(nb):
        acc = np.zeros(36)
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            for a in range(6):
                for b in range(6):
                    v = np.float64(data[p, 6 * a + b])
                    for q in range(6):
                        acc[6 * a + q] += v * x[j, 6 * b + q]
        if beta == 0.0:
            for k in range(36):
                out[i, k] = alpha * acc[k]
        else:
            for k in range(36):
                out[i, k] = alpha * acc[k] + beta * y[i, k]
    return out


def _flat(a: np.ndarray) -> np.ndarray:
    """A (n, 6, 6) C-contiguous stack of blocks as an (n, 36) view (a copy would lose
    the kernel's writes, so anything else is refused)."""
    if not a.flags.c_contiguous or a.shape[1:] != (6, 6):
        raise ValueError(f"expected a C-contiguous (n, 6, 6) array, got shape {a.shape}")
    return a.reshape(a.shape[0], 36)


def bsr_mm(indptr, indices, data, x, alpha, y, beta, out):
    """out = alpha·A·x + beta·y for 6×6 blocks, x, y, out of shape (n, 6, 6), C-contiguous.

    ``y`` may be ``out`` or ``x`` (a row of y is read before that row of out is
    written); with beta = 0 it is not read.
    """
    _bsr_mm(indptr, indices, _flat(data), _flat(x), alpha, _flat(y), beta, _flat(out))
    return out


@njit(parallel=True, cache=True)
def chebyshev_step(dinv, r, d, x, c_d, c_r, first):  # pragma: no cover - compiled
    """d ← c_d·d + c_r·D⁻¹r, then x ← x + d (``first``: x ← d), row by row; d is not
    read when c_d = 0, x not when ``first``."""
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
                if first:
                    x[i, a, q] = v
                else:
                    x[i, a, q] += v


@njit(parallel=True, cache=True)
def spd_block_inverses(blocks, rcond, out):  # pragma: no cover - compiled
    """out[i] = blocks[i]⁻¹ by Cholesky for symmetric positive definite 6×6 blocks.

    Returns a mask of the blocks that are not (a pivot ≤ rcond·max diagonal, or a
    non-positive diagonal): their ``out`` is left undefined, for the caller to fill.
    """
    nb = blocks.shape[0]
    bad = np.zeros(nb, dtype=np.bool_)
    for i in numba.prange(nb):
        L = np.zeros((6, 6))
        top = 0.0
        for a in range(6):
            top = max(top, blocks[i, a, a])
        for a in range(6):
            for b in range(a + 1):
                s = 0.5 * (blocks[i, a, b] + blocks[i, b, a])
                for c in range(b):
                    s -= L[a, c] * L[b, c]
                if a == b:
                    if not s > rcond * top:
                        bad[i] = True
                        s = 1.0
                    L[a, a] = np.sqrt(s)
                else:
                    L[a, b] = s / L[b, b]
        W = np.zeros((6, 6))  # W = L⁻¹ (lower triangular)
        for a in range(6):
            W[a, a] = 1.0 / L[a, a]
            for b in range(a):
                s = 0.0
                for c in range(b, a):
                    s -= L[a, c] * W[c, b]
                W[a, b] = s / L[a, a]
        for a in range(6):  # out = Wᵀ W
            for b in range(6):
                s = 0.0
                for c in range(max(a, b), 6):
                    s += W[c, a] * W[c, b]
                out[i, a, b] = s
    return bad


@njit(parallel=True, cache=True)
def scale_symmetric(indptr, indices, data, s, add_diag, out):  # pragma: no cover - compiled
    """out = diag(s)·A·diag(s) + diag(add_diag) on BSR blocks (out may be data).

    Each entry is (data·s_row)·s_col, in that order, as NumPy's chunked expression in
    :func:`~micromacro.core.solver._scaled_bsr` computes it (the same bits). Returns the
    number of diagonal blocks found.
    """
    nb = indptr.shape[0] - 1
    r, c = data.shape[1], data.shape[2]
    found = np.zeros(nb, dtype=np.int64)
    for i in numba.prange(nb):
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            for a in range(r):
                for b in range(c):
                    out[p, a, b] = data[p, a, b] * s[i * r + a] * s[j * c + b]
            if j == i:
                found[i] += 1
                for a in range(r):
                    out[p, a, a] += add_diag[i * r + a]
    return found.sum()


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


@njit(parallel=True, cache=True)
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


@njit(parallel=True, cache=True)
def block_dots(blocks, u):  # pragma: no cover - compiled
    """Σ_i u_iᵀ·blocks[i]·u_i per column of u (n, 6, k): the D-inner products of a
    block-diagonal D, in fixed chunks (deterministic)."""
    nb, k = u.shape[0], u.shape[2]
    chunk = (nb + MM_CHUNKS - 1) // MM_CHUNKS
    part = np.zeros((MM_CHUNKS, k))
    for t in numba.prange(MM_CHUNKS):
        for i in range(t * chunk, min(nb, (t + 1) * chunk)):
            for a in range(6):
                for b in range(6):
                    m = blocks[i, a, b]
                    for q in range(k):
                        part[t, q] += u[i, a, q] * m * u[i, b, q]
    return part.sum(axis=0)


@njit(parallel=True, cache=True)
def lanczos_step(dinv, D, av, v, v_old, alpha, beta, w):  # pragma: no cover - compiled
    """w = D⁻¹·av − α·v − β·v_old per column (α, β of length k), in one pass that also
    returns wᵀ·D·w per column (partial sums in fixed chunks: deterministic)."""
    nb, k = v.shape[0], v.shape[2]
    chunk = (nb + MM_CHUNKS - 1) // MM_CHUNKS
    part = np.zeros((MM_CHUNKS, k))
    for t in numba.prange(MM_CHUNKS):
        for i in range(t * chunk, min(nb, (t + 1) * chunk)):
            for a in range(6):
                for q in range(k):
                    z = 0.0
                    for b in range(6):
                        z += dinv[i, a, b] * av[i, b, q]
                    w[i, a, q] = z - alpha[q] * v[i, a, q] - beta[q] * v_old[i, a, q]
            for a in range(6):
                for q in range(k):
                    z = 0.0
                    for b in range(6):
                        z += D[i, a, b] * w[i, b, q]
                    part[t, q] += w[i, a, q] * z
    return part.sum(axis=0)


@njit(parallel=True, cache=True)
def gather_transposed(data, order, out):  # pragma: no cover - compiled
    """out[p] = data[order[p]]ᵀ for blocks (the blocks of a transposed BSR matrix)."""
    r, c = data.shape[1], data.shape[2]
    for p in numba.prange(order.shape[0]):
        g = order[p]
        for a in range(c):
            for b in range(r):
                out[p, a, b] = data[g, b, a]
    return out


@njit(parallel=True, cache=True)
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


@njit(parallel=True, cache=True)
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


@njit(parallel=True, cache=True)
def cg_direction(p, z, beta):  # pragma: no cover - compiled
    """p ← z + β·p per column, in place."""
    n, k = p.shape
    for i in numba.prange(n):
        for q in range(k):
            p[i, q] = z[i, q] + beta[q] * p[i, q]


#: fixed parts of the transposed product (one partial sum each, added in order)
TMM_PARTS = 8


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def _bsr_tmm(indptr, indices, data, r, ncols):  # pragma: no cover - compiled
    """Aᵀ·r on flat blocks, in TMM_PARTS partial sums (see :func:`bsr_tmm`)."""
    nb = indptr.shape[0] - 1
    part = np.zeros((TMM_PARTS, ncols, 36))
    chunk = (nb + TMM_PARTS - 1) // TMM_PARTS
    for t in numba.prange(TMM_PARTS):
        for f in range(t * chunk, min(nb, (t + 1) * chunk)):
            for p in range(indptr[f], indptr[f + 1]):
                col = indices[p]
                for a in range(6):
                    for b in range(6):
                        v = np.float64(data[p, 6 * a + b])
                        for q in range(6):
                            part[t, col, 6 * b + q] += v * r[f, 6 * a + q]
    return part


def bsr_tmm(indptr, indices, data, r, ncols, out):
    """out = Aᵀ·r for a BSR matrix A (6×6 blocks) without storing Aᵀ.

    The block rows are cut into :data:`TMM_PARTS` fixed parts, each scattering into its
    own partial sum; the parts are added in order, so the result is the same on any
    thread count.
    """
    part = _bsr_tmm(indptr, indices, _flat(data), _flat(r), ncols)
    np.sum(part, axis=0, out=_flat(out))
    return out


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def _spgemm_numeric(
    a_ptr, a_ind, a_data, b_ptr, b_ind, b_data, c_ptr, c_ind, c_data, ncols
):  # pragma: no cover - compiled
    """C = A·B on flat blocks (see :func:`spgemm_numeric`)."""
    n = a_ptr.shape[0] - 1
    chunk = (n + SPGEMM_CHUNKS - 1) // SPGEMM_CHUNKS
    for t in numba.prange(SPGEMM_CHUNKS):
        slot = np.full(ncols, -1, dtype=np.int64)
        maxrow = 0
        for i in range(t * chunk, min(n, (t + 1) * chunk)):
            maxrow = max(maxrow, c_ptr[i + 1] - c_ptr[i])
        acc = np.zeros((maxrow, 36))
        for i in range(t * chunk, min(n, (t + 1) * chunk)):
            base = c_ptr[i]
            width = c_ptr[i + 1] - base
            for m in range(width):
                slot[c_ind[base + m]] = m
            acc[:width] = 0.0
            for p in range(a_ptr[i], a_ptr[i + 1]):
                g = a_ind[p]
                for s in range(b_ptr[g], b_ptr[g + 1]):
                    m = slot[b_ind[s]]
                    for x in range(6):
                        for y in range(6):
                            v = np.float64(a_data[p, 6 * x + y])
                            for z in range(6):
                                acc[m, 6 * x + z] += v * b_data[s, 6 * y + z]
            for m in range(width):
                for k in range(36):
                    c_data[base + m, k] = acc[m, k]
    return c_data


def spgemm_numeric(a_ptr, a_ind, a_data, b_ptr, b_ind, b_data, c_ptr, c_ind, c_data, ncols):
    """Fill ``c_data`` (its dtype) with the 6×6 blocks of C = A·B on the pattern (c_ptr, c_ind).

    Rows in SPGEMM_CHUNKS fixed chunks, each with its own slot map and float64
    accumulator (a float32 ``c_data`` rounds once, at the store).
    """
    args = (_flat(a_data), b_ptr, b_ind, _flat(b_data), c_ptr, c_ind, _flat(c_data), ncols)
    _spgemm_numeric(a_ptr, a_ind, *args)
    return c_data


@njit(parallel=True, cache=True)
def gram_schmidt(V, j, w, h):  # pragma: no cover - compiled
    """One classical Gram–Schmidt pass of w (n, k) against V[0..j] (V: (m, n, k)), per
    column: h[:j+1] ← V[i]ᵀw (the columns apart), w ← w − Σ_i h_i V[i]; returns ‖w‖²
    per column. Partial sums in fixed chunks of rows (the same bits on any thread count)."""
    _, n, k = V.shape
    chunk = (n + MM_CHUNKS - 1) // MM_CHUNKS
    part = np.zeros((MM_CHUNKS, j + 1, k))
    for t in numba.prange(MM_CHUNKS):
        for r in range(t * chunk, min(n, (t + 1) * chunk)):
            for i in range(j + 1):
                for q in range(k):
                    part[t, i, q] += V[i, r, q] * w[r, q]
    for i in range(j + 1):
        for q in range(k):
            acc = 0.0
            for t in range(MM_CHUNKS):
                acc += part[t, i, q]
            h[i, q] = acc
    norm = np.zeros((MM_CHUNKS, k))
    for t in numba.prange(MM_CHUNKS):
        for r in range(t * chunk, min(n, (t + 1) * chunk)):
            for i in range(j + 1):
                for q in range(k):
                    w[r, q] -= h[i, q] * V[i, r, q]
            for q in range(k):
                norm[t, q] += w[r, q] * w[r, q]
    out = np.zeros(k)
    for q in range(k):
        for t in range(MM_CHUNKS):
            out[q] += norm[t, q]
    return out
