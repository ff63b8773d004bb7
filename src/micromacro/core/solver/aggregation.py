"""Standard aggregation and the tentative prolongator in Python and NumPy, for small cells.

PyAMG's ``standard_aggregation`` (three greedy passes over the strength graph) and
``fit_candidates`` (the near-null space restricted to each aggregate, orthonormalised by
modified Gram–Schmidt, columns below ``tol`` of their norm dropped), written from their
published algorithm (PyAMG's ``amg_core/smoothed_aggregation.h``) so that the ``"sa"``
backend of a small cell needs neither PyAMG nor the SciPy modules it imports
(:mod:`.kernels_numpy`; issue 27.2). Cells from :data:`.sa.NUMPY_BLOCKS` particles use
PyAMG's compiled versions. ``tests/test_small_path.py`` compares the two.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["standard_aggregation", "fit_candidates"]


def _seed_pass(ptr: list, ind: list, x: list) -> int:
    """Pass 1: a node whose neighbours are all free becomes an aggregate with them."""
    n = len(x)
    nxt = 1
    for i in range(n):
        if x[i]:
            continue
        nbrs = [j for j in ind[ptr[i] : ptr[i + 1]] if j != i]
        if not nbrs:
            x[i] = -n  # isolated: never aggregated
        elif not any(x[j] for j in nbrs):
            x[i] = nxt
            for j in ind[ptr[i] : ptr[i + 1]]:
                x[j] = nxt
            nxt += 1
    return nxt


def standard_aggregation(indptr: np.ndarray, indices: np.ndarray) -> tuple[np.ndarray, int]:
    """Aggregates of the symmetric graph (indptr, indices), as PyAMG's standard aggregation.

    Parameters
    ----------
    indptr, indices : ndarray of int
        CSR pattern of the strength graph (self loops allowed).

    Returns
    -------
    agg : (n,) ndarray of int
        Aggregate of each node, −1 for isolated nodes.
    count : int
        Number of aggregates.
    """
    ptr, ind = indptr.tolist(), indices.tolist()
    n = len(ptr) - 1
    x = [0] * n
    nxt = _seed_pass(ptr, ind, x)
    for i in range(n):  # pass 2: join a neighbouring aggregate
        if not x[i]:
            for j in ind[ptr[i] : ptr[i + 1]]:
                if x[j] > 0:
                    x[i] = -x[j]
                    break
    nxt -= 1
    for i in range(n):  # pass 3: number from 0; what is left forms new aggregates
        xi = x[i]
        if xi:
            x[i] = xi - 1 if xi > 0 else (-1 if xi == -n else -xi - 1)
            continue
        x[i] = nxt
        for j in ind[ptr[i] : ptr[i + 1]]:
            if not x[j]:
                x[j] = nxt
        nxt += 1
    return np.array(x, dtype=np.int64), nxt


def fit_candidates(
    agg: np.ndarray, count: int, B: np.ndarray, tol: float = 1e-10
) -> tuple[sp.bsr_matrix, np.ndarray]:
    """Tentative prolongator T and coarse near-null space R with B = T·R on each aggregate.

    Parameters
    ----------
    agg : (n,) ndarray of int
        Aggregate of each node (−1: none), from :func:`standard_aggregation`.
    count : int
        Number of aggregates.
    B : (n·K, K) ndarray
        Near-null space, K rows per node.
    tol : float, optional
        A column is dropped when Gram–Schmidt leaves less than ``tol`` of its norm.

    Returns
    -------
    T : bsr_matrix
        (n·K, count·K), one K×K block per aggregated node, orthonormal columns.
    R : (count·K, K) ndarray
        The coarse near-null space.
    """
    k = B.shape[1]
    nodes = np.flatnonzero(agg >= 0)
    nodes = nodes[np.argsort(agg[nodes], kind="stable")]  # by aggregate, then node
    sizes = np.bincount(agg[nodes], minlength=count)
    start = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    slot = np.arange(nodes.size) - np.repeat(start, sizes)
    padded = np.zeros((count, max(int(sizes.max(initial=0)), 1), k, k))
    padded[agg[nodes], slot] = B.reshape(-1, k, k)[nodes]
    X = padded.reshape(count, -1, k)  # a view: the columns are orthonormalised in place
    R = np.zeros((count, k, k))
    for bj in range(k):  # modified Gram–Schmidt, all aggregates at once
        threshold = tol * np.sqrt(np.einsum("ar,ar->a", X[:, :, bj], X[:, :, bj]))
        for bi in range(bj):
            dot = np.einsum("ar,ar->a", X[:, :, bj], X[:, :, bi])
            X[:, :, bj] -= dot[:, None] * X[:, :, bi]
            R[:, bi, bj] = dot
        norm = np.sqrt(np.einsum("ar,ar->a", X[:, :, bj], X[:, :, bj]))
        ok = norm > threshold
        X[:, :, bj] *= np.where(ok, 1.0 / np.where(ok, norm, 1.0), 0.0)[:, None]
        R[:, bj, bj] = np.where(ok, norm, 0.0)
    blocks = np.empty((agg.shape[0], k, k))
    blocks[nodes] = padded[agg[nodes], slot]
    on = agg >= 0
    indptr = np.concatenate([[0], np.cumsum(on)])
    T = sp.bsr_matrix((blocks[on], agg[on], indptr), shape=(agg.shape[0] * k, count * k))
    return T, R.reshape(-1, k)
