"""Periodic neighbour search: the one copy used by every module.

For centres x in a periodic cell H (:class:`~micromacro.core.cell.Cell`; a cube
C·I in the paper) a pair i < j is a neighbour pair if some periodic image of j lies
within ``cutoff`` of i:

.. math::  d = x_j + H k - x_i, \\qquad |d| \\le \\text{cutoff}, \\qquad k \\in \\mathbb{Z}^3

(the branch vector and image shift of eq. 21). Three regimes, w being the perpendicular
widths of the cell:

* ``cutoff < min(w)/2``, cube or orthorhombic: each pair has at most one image within
  reach, the minimum image; the pairs come from ``scipy.spatial.cKDTree`` with
  ``boxsize = (L_x, L_y, L_z)`` (O(N)); inside
  :func:`~micromacro.core.kernel_set.numpy_kernels`, up to :data:`BRUTE_MAX` centres,
  from testing all N(N−1)/2 minimum images instead (the same pairs bit for bit, without
  SciPy's spatial module, which takes longer to import; issue 27.2).
* ``cutoff < min(w)/2``, triclinic: still one image per pair. The tree holds the centres
  and the images x + H k (k ∈ {−1, 0, 1}³) of those within ``cutoff`` of a face
  (fractional distance cutoff/w), and is queried with the centres (O(N); freud's
  neighbour queries, float32, were not needed).
* otherwise (cells smaller than about two cutoffs, tiny N): every image within reach is
  listed, by enumerating the shifts k_a ∈ {−m_a, …, m_a}, m_a = ⌈cutoff/w_a⌉, for all
  N(N−1)/2 pairs. A pair can then appear several times, once per image.

Pairs come in the order the search finds them unless ``sort=True`` (by i, then j).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from micromacro.core.cell import Cell, ReducedFrame, as_cell, positive_shifts, shift_range
from micromacro.core.kernel_set import use_numpy

__all__ = ["Pairs", "periodic_pairs"]


#: inside ``numpy_kernels()``, diagonal cells of at most this many centres are searched
#: pair by pair (no k-d tree)
BRUTE_MAX = 2000
#: pair tests per chunk of the pair-by-pair search (bounds its (rows, N, 3) temporaries)
BRUTE_CHUNK = 1 << 19


class Pairs(NamedTuple):
    """Neighbour pairs of a periodic cell.

    Attributes
    ----------
    i, j : (m,) int64 particle indices, i < j
    shift : (m, 3) int8 image shift k of particle j (eq. 21)
    d : (m, 3) float64 branch vectors x_j + H k − x_i
    """

    i: np.ndarray
    j: np.ndarray
    shift: np.ndarray
    d: np.ndarray

    @property
    def n(self) -> int:
        """Number of pairs m."""
        return int(self.i.shape[0])


def periodic_pairs(
    positions: np.ndarray,
    cell: Cell | float,
    cutoff: float,
    *,
    sort: bool = False,
    self_images: bool = False,
) -> Pairs:
    """All pairs (i < j, image k) with |x_j + H k − x_i| ≤ ``cutoff`` in a periodic cell.

    A cutoff of half the smallest width w or more finds a pair at several images k; one of
    w or more also finds a centre's own images (``self_images``).

    Parameters
    ----------
    positions : (N, 3) array
        Centres, wrapped into the cell.
    cell : Cell or float
        The cell H (a float is a cube edge C).
    cutoff : float
        Largest centre distance of a pair (inclusive).
    sort : bool
        Sort the pairs by (i, j); otherwise they come in search order.
    self_images : bool
        Also list each centre with its own images (i = j, one of k and −k: the same bar),
        which are within reach only for a cutoff ≥ w.

    Returns
    -------
    Pairs
        Indices, image shifts and branch vectors (see :class:`Pairs`).
    """
    x = np.asarray(positions, dtype=np.float64)
    cell = as_cell(cell)
    frame = ReducedFrame.of(cell, x)
    if frame is not None:
        return _pairs_of_reduced(frame, cutoff, sort, self_images)
    return _search(x, cell, cutoff, sort, self_images)


def _search(x: np.ndarray, cell: Cell, cutoff: float, sort: bool, self_images: bool) -> Pairs:
    """:func:`periodic_pairs` in a cell that :meth:`~micromacro.core.cell.Cell.reduced`
    leaves as it is."""
    if x.shape[0] < (1 if self_images and cutoff >= cell.min_width else 2):
        i = np.empty(0, dtype=np.int64)
        return Pairs(i, i.copy(), np.empty((0, 3), dtype=np.int8), np.empty((0, 3)))
    if cutoff < 0.5 * cell.min_width:
        if cell.diagonal and use_numpy(x.shape[0], BRUTE_MAX + 1):
            return _grid_pairs(x, cell, cutoff)
        if cell.diagonal:
            return _tree_pairs(x, cell, cutoff, sort)
        return _ghost_pairs(x, cell, cutoff, sort)
    i, j, k, d = _image_pairs(x, cell, cutoff, self_images)
    if sort and len(i):
        order = np.lexsort((j, i))
        i, j, k, d = i[order], j[order], k[order], d[order]
    return Pairs(np.ascontiguousarray(i), np.ascontiguousarray(j), k.astype(np.int8), d)


def _pairs_of_reduced(frame: ReducedFrame, cutoff: float, sort: bool, self_images: bool) -> Pairs:
    """The pairs of a skewed cell from a search in its reduced cell, the shifts in the
    skewed cell's basis (:class:`~micromacro.core.cell.ReducedFrame`). A centre's own
    images keep one of k and −k, the first nonzero component positive, as listed."""
    pairs = _search(frame.positions, frame.cell, cutoff, sort, self_images)
    k = frame.shifts(pairs.i, pairs.j, pairs.shift)
    d = pairs.d
    own = np.flatnonzero(pairs.i == pairs.j)
    if own.size:
        flip = own[~positive_shifts(k[own])]
        k[flip] *= -1
        d = d.copy()
        d[flip] *= -1
    return Pairs(pairs.i, pairs.j, k, d)


def _minimum_image(d: np.ndarray, cell: Cell) -> np.ndarray:
    """Wrap branch vectors d = x_j − x_i of a diagonal cell to their minimum image in
    place; returns the image shifts k (int8) with d = x_j + H k − x_i."""
    L = np.diag(cell.matrix)
    k = d / L if cell.kind == "orthorhombic" else d / float(L[0])
    np.rint(k, out=k)  # −(image shift)
    shift = (-k).astype(np.int8)
    k *= L if cell.kind == "orthorhombic" else float(L[0])
    d -= k  # x_j + kL − x_i
    return shift


#: the cell list's fixed cost (s) and cost per candidate pair, and the pair-by-pair search's
#: cost per pair, measured on the 2-core machine (N = 300–1000): the cell list is used
#: where it is estimated cheaper (N = 1000 at a cutoff of 3.2 R: 9 ms against 18 ms; at
#: 5 R, 3 cells per axis, 34 ms against 20 ms, so the pairs are tested one by one)
GRID_COSTS = (4e-3, 80e-9, 30e-9)
#: the 13 neighbour cells of a half stencil (first nonzero offset positive) and the cell itself
_HALF_STENCIL = np.array(
    [(0, 0, 0)]
    + [(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)
       if (a, b, c) > (0, 0, 0)],
    dtype=np.int64,
)  # fmt: skip


def _grid_pairs(x: np.ndarray, cell: Cell, cutoff: float) -> Pairs:
    """:func:`_brute_pairs` (the same pairs, sorted by (i, j)) from a cell list in NumPy:
    cells at least ``cutoff`` wide, each centre tested against the centres of its own cell
    and of 13 neighbours (a half stencil: each pair of cells once when every axis has 3 or
    more cells), where :data:`GRID_COSTS` estimate it cheaper than :func:`_brute_pairs`.
    N = 1000 in the cell of its packing: 16 ms for all pairs, 1.4 ms at a cutoff of R (the
    overlap check of a file read), 9 ms at 3.2 R (the links at R_int/R = 1.6)."""
    L = np.diag(cell.matrix)
    cells = np.floor(L / (cutoff * (1.0 + 1e-9))).astype(np.int64)
    n = x.shape[0]
    grid_cost = GRID_COSTS[0] + GRID_COSTS[1] * 14.0 * n * n / max(int(np.prod(cells)), 1)
    if np.any(cells < 3) or grid_cost > GRID_COSTS[2] * 0.5 * n * n:
        return _brute_pairs(x, cell, cutoff)
    c3 = np.minimum((x / L * cells).astype(np.int64), cells - 1)
    flat = lambda c: (c[:, 0] * cells[1] + c[:, 1]) * cells[2] + c[:, 2]  # noqa: E731
    order = np.argsort(flat(c3), kind="stable")
    counts = np.bincount(flat(c3), minlength=int(np.prod(cells)))
    start = np.cumsum(counts) - counts
    reach = (cutoff * (1.0 + 1e-9)) ** 2
    found_i, found_j = [], []
    for offset in _HALF_STENCIL:
        neighbour = flat((c3 + offset) % cells)
        m = counts[neighbour]
        p = np.repeat(np.arange(n), m)
        first = np.cumsum(m) - m
        q = order[np.repeat(start[neighbour] - first, m) + np.arange(p.size)]
        if not offset.any():  # the cell itself: each pair once
            keep = q > p
            p, q = p[keep], q[keep]
        f = (x[q] - x[p]) / L
        f -= np.rint(f)
        f *= L
        close = np.einsum("ij,ij->i", f, f) <= reach
        found_i.append(np.minimum(p[close], q[close]))
        found_j.append(np.maximum(p[close], q[close]))
    i, j = np.concatenate(found_i), np.concatenate(found_j)
    order = np.lexsort((j, i))
    i, j = i[order], j[order]
    d = x[j]
    d -= x[i]
    shift = _minimum_image(d, cell)
    ok = np.einsum("ij,ij->i", d, d) <= cutoff * cutoff
    return Pairs(i[ok], j[ok], shift[ok], d[ok])


def _brute_pairs(x: np.ndarray, cell: Cell, cutoff: float) -> Pairs:
    """Minimum-image pairs of a small diagonal cell by testing every pair (sorted by
    (i, j)); the same branch vectors as :func:`_tree_pairs`, without SciPy's spatial
    module, whose import takes longer than the search below :data:`BRUTE_MAX` centres.

    The test runs on fractional differences (a margin of 1e-9 over the cutoff); the
    pairs it keeps get their exact branch vectors and the exact test.
    """
    n = x.shape[0]
    L = np.diag(cell.matrix)
    s = (x / L).T.copy()  # fractional coordinates, one row per axis
    reach = (cutoff * (1.0 + 1e-9)) ** 2
    rows = max(1, BRUTE_CHUNK // n)
    found = []
    for a in range(0, n - 1, rows):
        b = min(n - 1, a + rows)
        r2 = np.zeros((b - a, n - a - 1))  # pairs (i in a..b, j > a), axis by axis
        for ax in range(3):
            f = s[ax, None, a + 1 :] - s[ax, a:b, None]
            f -= np.rint(f)
            f *= L[ax]
            f *= f
            r2 += f
        ii, jj = np.nonzero(r2 <= reach)
        keep = jj + 1 > ii
        found.append((ii[keep] + a, jj[keep] + a + 1))
    i = np.concatenate([f[0] for f in found]).astype(np.int64)
    j = np.concatenate([f[1] for f in found]).astype(np.int64)
    d = x[j]
    d -= x[i]
    shift = _minimum_image(d, cell)
    ok = np.einsum("ij,ij->i", d, d) <= cutoff * cutoff
    return Pairs(i[ok], j[ok], shift[ok], d[ok])


def _tree_pairs(x: np.ndarray, cell: Cell, cutoff: float, sort: bool) -> Pairs:
    """Minimum-image pairs from a periodic k-d tree (diagonal H, cutoff < min(L)/2).

    Sorted (if asked) before the branch vectors are formed, d and k computed in place:
    about 70 bytes per pair at the peak besides the tree's own.
    """
    from scipy.spatial import cKDTree

    L = np.diag(cell.matrix)
    tree = cKDTree(x, boxsize=L if cell.kind == "orthorhombic" else float(L[0]))
    pairs = tree.query_pairs(cutoff, output_type="ndarray")
    del tree
    if sort and len(pairs):
        pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    i = pairs[:, 0].astype(np.int64)
    j = pairs[:, 1].astype(np.int64)
    del pairs
    d = x[j]
    d -= x[i]  # x_j − x_i
    return Pairs(i, j, _minimum_image(d, cell), d)


def _ghost_pairs(x: np.ndarray, cell: Cell, cutoff: float, sort: bool) -> Pairs:
    """Minimum-image pairs of a triclinic cell (cutoff < min(w)/2) from one k-d tree of
    the centres and their images near the faces; each pair i < j is kept once."""
    from scipy.spatial import cKDTree

    s = cell.fractional(x)
    reach = cutoff / cell.widths  # fractional distance of the faces' neighbourhood
    parts, shifts = [np.arange(x.shape[0])], [np.zeros((x.shape[0], 3), np.int64)]
    r = (-1, 0, 1)
    for k in np.array([(a, b, c) for a in r for b in r for c in r if (a, b, c) != (0, 0, 0)]):
        near = np.ones(x.shape[0], dtype=bool)
        for ax in range(3):
            if k[ax] == 1:  # the image sits beyond face 1: sources near face 0
                near &= s[:, ax] <= reach[ax]
            elif k[ax] == -1:
                near &= s[:, ax] >= 1.0 - reach[ax]
        idx = np.flatnonzero(near)
        parts.append(idx)
        shifts.append(np.broadcast_to(k, (idx.size, 3)))
    src = np.concatenate(parts)
    shift = np.concatenate(shifts)
    images = x[src] + cell.images(shift)
    found = cKDTree(x).sparse_distance_matrix(cKDTree(images), cutoff, output_type="ndarray")
    i = found["i"].astype(np.int64)
    j = src[found["j"]]
    e = found["j"]
    del found
    keep = i < j
    i, j, k = i[keep], j[keep], shift[e[keep]]
    if sort and len(i):
        order = np.lexsort((j, i))
        i, j, k = i[order], j[order], k[order]
    d = x[j] + cell.images(k) - x[i]
    return Pairs(i, j, k.astype(np.int8), d)


def _image_pairs(x: np.ndarray, cell: Cell, cutoff: float, self_images: bool = False):
    """Every image within reach, by explicit enumeration of the shifts (small cells), in
    chunks of pairs that bound the (pairs, shifts, 3) temporaries; ``self_images``: also
    (i, i, k) for the shifts k whose first nonzero component is positive."""
    m = shift_range(cell, cutoff)
    grids = [np.arange(-k, k + 1, dtype=np.float64) for k in m]
    shifts = np.stack(np.meshgrid(*grids, indexing="ij"), -1).reshape(-1, 3)
    images = cell.images(shifts)
    n = x.shape[0]
    ii, jj = np.triu_indices(n, 0 if self_images else 1)
    own = positive_shifts(shifts)  # a centre's own images: one bar per ±k, none at k = 0
    found = []
    step = max(1, BRUTE_CHUNK // len(shifts))
    for a in range(0, len(ii), step):
        pi, pj = ii[a : a + step], jj[a : a + step]
        d = (x[pj] - x[pi])[:, None, :] + images[None]
        ok = np.einsum("pkc,pkc->pk", d, d) <= cutoff * cutoff
        ok[pi == pj] &= own
        p, k = np.nonzero(ok)
        found.append((pi[p], pj[p], shifts[k], d[p, k]))
    i, j, k, d = (np.concatenate([f[c] for f in found]) for c in range(4))
    return i.astype(np.int64), j.astype(np.int64), k, d
