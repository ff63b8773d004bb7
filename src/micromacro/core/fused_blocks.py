r"""K_uu of an energy-based rule assembled row by row, straight into the BSR data.

The ``gap`` reference that preconditions the force-based rules
(:func:`micromacro.core.link_systems.systems_of`) needs only its K_uu, on the block
pattern of the rule's own system. Energy-based arms (β = 1, t = r) give, with
C(r) = [I, −[r]×], B_i = −C(r_i), B_j = C(r_j) and W = a(k_S I + (k_N − k_S) nnᵀ)
(:mod:`micromacro.core.assembly`),

.. math::

    K_{pp} \mathrel{+}= Y\,C(r_p), \qquad K_{pq} = -Y\,C(r_q), \qquad
    Y = C(r_p)^T W = \begin{bmatrix} W \\ [r_p]_\times W \end{bmatrix},

for each link (p, q) seen from its end p. One compiled pass runs over the block rows in
parallel (each row on one thread, its blocks in the pattern's order: the same bits on
any number of threads), computes the blocks of every slot of the row from its link and
writes them into the data in place, the diagonal block as the row's sum. Nothing of the
links' size is allocated: no per-link blocks, no scatter, no accumulation by
``np.add.at`` (the general assembly :func:`~micromacro.core.assembly.assemble_vector`
spends most of a pass there). ``tests/test_assembly.py`` compares it with that assembly.
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.sparse as sp

from micromacro._jit import njit
from micromacro.core.laws import LinkArms
from micromacro.core.stiffness import BlockPattern

__all__ = ["energy_uu"]


@numba.njit(cache=True, inline="always")
def _skew(r, S):  # pragma: no cover - compiled
    """S = [r]×."""
    S[0, 0], S[0, 1], S[0, 2] = 0.0, -r[2], r[1]
    S[1, 0], S[1, 1], S[1, 2] = r[2], 0.0, -r[0]
    S[2, 0], S[2, 1], S[2, 2] = -r[1], r[0], 0.0


@njit(parallel=True, cache=True)
def _energy_rows(indptr, owner, normal, factor, r_i, r_j, kn, ks, data):  # pragma: no cover
    """Fill ``data`` (nnzb, 6, 6): owner[s] = 2l (slot (i_l, j_l)), 2l + 1 ((j_l, i_l)) or
    −1 (the diagonal block)."""
    for p in numba.prange(indptr.shape[0] - 1):
        diag = np.zeros((6, 6))
        W = np.empty((3, 3))
        Y = np.empty((6, 3))
        Sp = np.empty((3, 3))
        Sq = np.empty((3, 3))
        dslot = indptr[p]
        for s in range(indptr[p], indptr[p + 1]):
            o = owner[s]
            if o < 0:
                dslot = s
                continue
            ell = o >> 1
            if o & 1 == 0:
                _skew(r_i[ell], Sp)
                _skew(r_j[ell], Sq)
            else:
                _skew(r_j[ell], Sp)
                _skew(r_i[ell], Sq)
            n = normal[ell]
            a = factor[ell]
            for x in range(3):
                for y in range(3):
                    W[x, y] = a * ((kn - ks) * n[x] * n[y] + (ks if x == y else 0.0))
            for x in range(3):
                for y in range(3):
                    Y[x, y] = W[x, y]
                    acc = 0.0
                    for z in range(3):
                        acc += Sp[x, z] * W[z, y]
                    Y[3 + x, y] = acc
            for x in range(6):
                for y in range(3):
                    data[s, x, y] = -Y[x, y]
                    diag[x, y] += Y[x, y]
                    accq = 0.0
                    accp = 0.0
                    for z in range(3):
                        accq += Y[x, z] * Sq[z, y]
                        accp += Y[x, z] * Sp[z, y]
                    data[s, x, 3 + y] = accq
                    diag[x, 3 + y] -= accp
        for x in range(6):
            for y in range(6):
                data[dslot, x, y] = diag[x, y]


def energy_uu(
    pattern: BlockPattern,
    normal: np.ndarray,
    factor: np.ndarray,
    arms: LinkArms,
    kn: float,
    ks: float,
) -> sp.bsr_matrix:
    """K_uu = Bᵀ W B of energy-based arms on the block ``pattern`` of the links, row by row.

    Parameters
    ----------
    pattern : BlockPattern
        The :func:`~micromacro.core.stiffness.block_pattern` of the links (i, j).
    normal : (m, 3) ndarray
        The unit normals n.
    factor : (m,) ndarray
        A/L per link.
    arms : LinkArms
        Energy-based :class:`~micromacro.core.laws.LinkArms` (β = 1, t = r).
    kn, ks : float
        Link stiffnesses k_N, k_S.

    Returns
    -------
    scipy.sparse.bsr_matrix
        (6n, 6n), the K_uu of :func:`~micromacro.core.assembly.assemble_vector` on the
        same links (to round-off: the diagonal blocks are summed in another order).
    """
    if not arms.energy_based:
        raise ValueError("energy_uu takes energy-based arms (beta = 1, t = r)")
    m = pattern.ij.shape[0]
    owner = np.empty(pattern.size, dtype=np.int64)
    owner[pattern.diag] = -1
    owner[pattern.ij] = np.arange(0, 2 * m, 2, dtype=np.int64)
    owner[pattern.ji] = np.arange(1, 2 * m, 2, dtype=np.int64)
    data = np.empty((pattern.size, 6, 6))
    f64 = np.float64
    _energy_rows(
        pattern.indptr, owner, np.ascontiguousarray(normal, dtype=f64),
        np.ascontiguousarray(factor, dtype=f64), np.ascontiguousarray(arms.r_i, dtype=f64),
        np.ascontiguousarray(arms.r_j, dtype=f64), float(kn), float(ks), data,
    )  # fmt: skip
    return pattern.matrix(data)
