"""Periodic neighbour search: the one copy used by every module.

For centres x in the periodic cube [0, C)³ (``cell`` = C) a pair i < j is a neighbour
pair if some periodic image of j lies within ``cutoff`` of i:

.. math::  d = x_j + k\\,C - x_i, \\qquad |d| \\le \\text{cutoff}, \\qquad k \\in \\mathbb{Z}^3

(the branch vector and image shift of eq. 21). Two regimes:

* ``cutoff < C/2``: each pair has at most one image within reach, the minimum image;
  the pairs come from ``scipy.spatial.cKDTree`` with ``boxsize=C`` (O(N)).
* ``cutoff ≥ C/2`` (cells smaller than about two cutoffs, tiny N): every image within
  reach is listed, by enumerating the shifts k ∈ {−m, …, m}³, m = ⌈cutoff/C⌉, for all
  N(N−1)/2 pairs. A pair can then appear several times, once per image.

Pairs come in the order the search finds them unless ``sort=True`` (by i, then j).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["Pairs", "periodic_pairs"]


class Pairs(NamedTuple):
    """Neighbour pairs of a periodic cell.

    Attributes
    ----------
    i, j : (m,) int64 particle indices, i < j
    shift : (m, 3) int8 image shift k of particle j (eq. 21)
    d : (m, 3) float64 branch vectors x_j + kC − x_i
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
    positions: np.ndarray, cell: float, cutoff: float, *, sort: bool = False
) -> Pairs:
    """All pairs (i < j, image k) with |x_j + kC − x_i| ≤ ``cutoff`` in a periodic cube.

    Parameters
    ----------
    positions : (N, 3) array
        Centres, wrapped into [0, C).
    cell : float
        Cube edge C.
    cutoff : float
        Largest centre distance of a pair (inclusive).
    sort : bool
        Sort the pairs by (i, j); otherwise they come in search order.

    Returns
    -------
    Pairs
        Indices, image shifts and branch vectors (see :class:`Pairs`).
    """
    x = np.asarray(positions, dtype=np.float64)
    if x.shape[0] < 2:
        i = np.empty(0, dtype=np.int64)
        return Pairs(i, i.copy(), np.empty((0, 3), dtype=np.int8), np.empty((0, 3)))
    if cutoff < 0.5 * cell:
        return _tree_pairs(x, cell, cutoff, sort)
    i, j, k, d = _image_pairs(x, cell, cutoff)
    if sort and len(i):
        order = np.lexsort((j, i))
        i, j, k, d = i[order], j[order], k[order], d[order]
    return Pairs(np.ascontiguousarray(i), np.ascontiguousarray(j), k.astype(np.int8), d)


def _tree_pairs(x: np.ndarray, cell: float, cutoff: float, sort: bool) -> Pairs:
    """Minimum-image pairs from a periodic k-d tree (needs cutoff < C/2).

    Sorted (if asked) before the branch vectors are formed, d and k computed in place:
    about 70 bytes per pair at the peak besides the tree's own.
    """
    tree = cKDTree(x, boxsize=cell)
    pairs = tree.query_pairs(cutoff, output_type="ndarray")
    del tree
    if sort and len(pairs):
        pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    i = pairs[:, 0].astype(np.int64)
    j = pairs[:, 1].astype(np.int64)
    del pairs
    d = x[j]
    d -= x[i]  # x_j − x_i
    k = d / cell
    np.rint(k, out=k)  # −(image shift)
    shift = (-k).astype(np.int8)
    k *= cell
    d -= k  # x_j + kC − x_i
    return Pairs(i, j, shift, d)


def _image_pairs(x: np.ndarray, cell: float, cutoff: float):
    """Every image within reach, by explicit enumeration of the shifts (small cells)."""
    m = int(math.ceil(cutoff / cell))
    r = np.arange(-m, m + 1, dtype=np.float64)
    shifts = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)
    ii, jj = np.triu_indices(x.shape[0], 1)
    d = (x[jj] - x[ii])[:, None, :] + shifts[None] * cell
    ok = np.einsum("pkc,pkc->pk", d, d) <= cutoff * cutoff
    p, k = np.nonzero(ok)
    return ii[p].astype(np.int64), jj[p].astype(np.int64), shifts[k], d[p, k]
