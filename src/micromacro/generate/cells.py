"""Verlet pair lists of a periodic box (cube or orthorhombic): which pairs the force loop visits.

A list holds every pair closer than R_i + R_j + skin (int32 indices, int8 image
shifts), sorted by i; the box edges L = (L_x, L_y, L_z) are a (3,) array, and the
cells are sized by the largest pair cutoff 2·R_max + skin along each axis.
It comes from a Numba periodic cell list (half stencil of 14
cells, cells split into ``NCHUNK`` slabs searched in parallel; the result does not
depend on the thread count) when every edge holds three cutoffs, else from the one
periodic neighbour search of :mod:`micromacro.core.neighbours` (k-d tree, or explicit
image enumeration for widths smaller than two cutoffs, so N = 2 works).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange
from scipy.spatial import cKDTree

from micromacro.core.cell import Cell
from micromacro.core.neighbours import periodic_pairs
from micromacro.generate.kernels import NCHUNK

__all__ = ["as_edges"]  # and internal: _pairs, _spatial_sort


@njit(cache=True)
def _cell_sort(x, L, nx, ny, nz):
    """Counting sort of the particles into nx·ny·nz cells (cells of L_k / n_k along axis
    k): (cstart, member, xs)."""
    n = x.shape[0]
    csx = L[0] / nx
    csy = L[1] / ny
    csz = L[2] / nz
    ncell = nx * ny * nz
    cstart = np.zeros(ncell + 1, np.int64)
    cid = np.empty(n, np.int64)
    for a in range(n):
        cx = min(int(x[a, 0] / csx), nx - 1)
        cy = min(int(x[a, 1] / csy), ny - 1)
        cz = min(int(x[a, 2] / csz), nz - 1)
        c = (cx * ny + cy) * nz + cz
        cid[a] = c
        cstart[c + 1] += 1
    for c in range(ncell):
        cstart[c + 1] += cstart[c]
    fill = cstart[:ncell].copy()
    member = np.empty(n, np.int32)
    xs = np.empty((n, 3), np.float64)  # positions in cell order (locality)
    for a in range(n):  # ascending a: members of a cell stay in ascending order
        c = cid[a]
        k = fill[c]
        member[k] = a
        xs[k, 0] = x[a, 0]
        xs[k, 1] = x[a, 1]
        xs[k, 2] = x[a, 2]
        fill[c] = k + 1
    return cstart, member, xs


@njit(cache=True, inline="always")
def _wrap(b, nc):
    """Periodic cell index and image shift of cell coordinate b in [-1, nc]."""
    if b < 0:
        return b + nc, -1
    if b >= nc:
        return b - nc, 1
    return b, 0


@njit(parallel=True, cache=True)
def _cell_pairs(x, L, rad, skin, cap):
    """Pairs closer than rad_i + rad_j + skin by a periodic cell list (cells of at least
    the largest cutoff 2·max(rad) + skin along each axis; needs each edge L_k >= 3 of
    them), half stencil.

    Each pair once: within a cell, members in order; to the 13 neighbour cells with a
    lexicographically positive offset. Cells are split into NCHUNK contiguous slabs
    searched in parallel into separate buffers (``cap`` pairs each); the result is the
    same for any thread count. Returns (counts, pi, pj, sh) per chunk; a count larger
    than ``cap`` means the buffer was too small (rerun with a larger one)."""
    cut_max = 2.0 * rad.max() + skin
    nx = int(L[0] / cut_max)
    ny = int(L[1] / cut_max)
    nz = int(L[2] / cut_max)
    lx, ly, lz = L[0], L[1], L[2]
    ncell = nx * ny * nz
    cstart, member, xs = _cell_sort(x, L, nx, ny, nz)
    rs = rad[member]  # radii in cell order
    nch = NCHUNK
    counts = np.zeros(nch, np.int64)
    pi = np.empty((nch, cap), np.int32)
    pj = np.empty((nch, cap), np.int32)
    sh = np.empty((nch, cap, 3), np.int8)
    for ch in prange(nch):
        cnt = 0
        for c in range(ncell * ch // nch, ncell * (ch + 1) // nch):
            ax = c // (ny * nz)
            ay = (c // nz) % ny
            az = c % nz
            # particle-major: the pairs of one particle come out together
            for k in range(cstart[c], cstart[c + 1]):
                for o in range(14):  # the own cell, then half of the 26 neighbours
                    # offsets 13..26 of the 3x3x3 block: (0,0,0), then lexicographically > 0
                    q = o + 13
                    bx, sx = _wrap(ax + q // 9 - 1, nx)
                    by, sy = _wrap(ay + (q // 3) % 3 - 1, ny)
                    bz, sz = _wrap(az + q % 3 - 1, nz)
                    cb = (bx * ny + by) * nz + bz
                    xa = xs[k, 0] - sx * lx
                    ya = xs[k, 1] - sy * ly
                    za = xs[k, 2] - sz * lz
                    ra = rs[k]
                    k0 = k + 1 if o == 0 else cstart[cb]
                    for k2 in range(k0, cstart[cb + 1]):
                        dx = xs[k2, 0] - xa
                        dy = xs[k2, 1] - ya
                        dz = xs[k2, 2] - za
                        cut = ra + rs[k2] + skin
                        if dx * dx + dy * dy + dz * dz < cut * cut:
                            if cnt < cap:
                                pi[ch, cnt] = member[k]
                                pj[ch, cnt] = member[k2]
                                sh[ch, cnt, 0] = sx
                                sh[ch, cnt, 1] = sy
                                sh[ch, cnt, 2] = sz
                            cnt += 1
        counts[ch] = cnt
    return counts, pi, pj, sh


@njit(cache=True)
def _sort_pairs(n, pi, pj, sh):
    """Stable counting sort of the pairs by i: the force loop then reads x[i] and adds
    to row i of its buffer in particle order (N = 1.25e6: force loop 23.0 -> 20.8 ms per
    evaluation, same run; no change at 1e4 and 2.7e5, where the arrays fit in cache)."""
    start = np.zeros(n + 1, np.int64)
    for p in range(pi.shape[0]):
        start[pi[p] + 1] += 1
    for a in range(n):
        start[a + 1] += start[a]
    qi = np.empty_like(pi)
    qj = np.empty_like(pj)
    qs = np.empty_like(sh)
    for p in range(pi.shape[0]):
        i = pi[p]
        k = start[i]
        start[i] = k + 1
        qi[k] = i
        qj[k] = pj[p]
        qs[k, 0] = sh[p, 0]
        qs[k, 1] = sh[p, 1]
        qs[k, 2] = sh[p, 2]
    return qi, qj, qs


def as_edges(L: object) -> np.ndarray:
    """The box edges as a contiguous (3,) float64 array (a number is a cube's edge; a
    list is what a checkpoint holds)."""
    return np.ascontiguousarray(np.broadcast_to(np.asarray(L, dtype=np.float64), (3,)))


def _pairs(x: np.ndarray, L: np.ndarray, rad: np.ndarray, skin: float):
    """Pairs (i, j, image shift k) with |x_j + k·L − x_i| < rad_i + rad_j + skin (k·L per
    axis, ``L`` the (3,) edges or a cube's edge), sorted by i; x is wrapped in place."""
    return _sort_pairs(x.shape[0], *_pairs_unsorted(x, as_edges(L), rad, skin))


def _list_capacity(n: int, L: np.ndarray, rad: np.ndarray, skin: float) -> int:
    """Pairs per search chunk to allocate (a larger count is found and searched again)."""
    r_max = float(rad[0]) if n else 1.0
    if n and rad.min() == rad.max():  # equal spheres: the estimate measured for them
        return int(1.3 * n * 0.75 * (2.0 * r_max + skin) ** 3 / 2.0 / NCHUNK) + 64
    # ρ (4/3)π E[(R_i + R_j + skin)³] / 2 pairs per particle, E over (shuffled) neighbours
    mean_cut3 = float(np.mean((rad + np.roll(rad, 1) + skin) ** 3))
    per_particle = n / float(np.prod(L)) * (4.0 * np.pi / 3.0) * mean_cut3 / 2.0
    return int(1.3 * n * per_particle / NCHUNK) + 64


def _within(x: np.ndarray, L: np.ndarray, rad: np.ndarray, skin: float, pi, pj, sh):
    """The listed pairs that are closer than their own cutoff rad_i + rad_j + skin."""
    d = x[pj] - x[pi] + sh.astype(np.float64) * L
    keep = np.einsum("pc,pc->p", d, d) < (rad[pi] + rad[pj] + skin) ** 2
    return pi[keep], pj[keep], np.ascontiguousarray(sh[keep])


def _pairs_unsorted(x: np.ndarray, L: np.ndarray, rad: np.ndarray, skin: float):
    """The pairs of :func:`_pairs` in the order the search finds them."""
    np.mod(x, L, out=x)
    x[x >= L] = 0.0
    cutoff = 2.0 * float(rad.max()) + skin
    if cutoff * 3.0 <= L.min():
        cap = _list_capacity(x.shape[0], L, rad, skin)
        counts, pi, pj, sh = _cell_pairs(x, L, rad, skin, cap)
        if counts.max() > cap:
            counts, pi, pj, sh = _cell_pairs(x, L, rad, skin, int(counts.max()))
        return (
            np.concatenate([pi[c, : counts[c]] for c in range(NCHUNK)]),
            np.concatenate([pj[c, : counts[c]] for c in range(NCHUNK)]),
            np.concatenate([sh[c, : counts[c]] for c in range(NCHUNK)]),
        )
    if cutoff < 0.5 * L.min():
        # a k-d tree tuned for one query (not core.neighbours' balanced tree: it lists
        # the pairs in another order, which changes the force sums' rounding and so
        # the coordinates of packings with N ≲ 100)
        tree = cKDTree(x, boxsize=L, balanced_tree=False, compact_nodes=False)
        pr = tree.query_pairs(cutoff, output_type="ndarray")
        pi = np.ascontiguousarray(pr[:, 0], dtype=np.int32)
        pj = np.ascontiguousarray(pr[:, 1], dtype=np.int32)
        sh = np.ascontiguousarray(-np.rint((x[pj] - x[pi]) / L), dtype=np.int8)
    else:
        # widths smaller than two cutoffs (N ≲ 20): every image, by the package's one search
        found = periodic_pairs(x, Cell(L), cutoff)
        pi, pj, sh = found.i.astype(np.int32), found.j.astype(np.int32), found.shift
    if rad.min() == rad.max():  # equal spheres: every pair found is within its cutoff
        return pi, pj, sh
    return _within(x, L, rad, skin, pi, pj, sh)


def _spatial_sort(x: np.ndarray, L: np.ndarray) -> np.ndarray:
    """Permutation putting particles in cell order (cache locality of the force loop);
    ``L``: the (3,) box edges (or a cube's edge), cells of about 2 R along each axis."""
    n = x.shape[0]
    L = as_edges(L)
    nc = np.array([max(1, min(1024, int(round(v / 2.0)))) for v in L], dtype=np.int64)
    c = np.minimum((x / L * nc).astype(np.int64), nc - 1)
    key = (c[:, 0] * nc[1] + c[:, 1]) * nc[2] + c[:, 2]
    return np.argsort(key, kind="stable") if n > 1 else np.arange(n)
