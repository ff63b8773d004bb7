r"""K = Tᵀ W B of the periodic cell for links with vector contact arms (any contact point).

With the :class:`~micromacro.core.laws.LinkArms` of each link, the maps of
:mod:`micromacro.core.laws` (3×6 per particle, 3×6 for the six strain DOFs E)

.. math::

    B_i = [-M_\beta,\ [r_i]_\times],\quad B_j = [M_\beta,\ -[r_j]_\times],\quad
    B_E = M_\beta\,G(Hk), \qquad
    T_i = [-I,\ [t_i]_\times],\quad T_j = [I,\ -[t_j]_\times],\quad T_E = G(Hk),

give the blocks :math:`K_{ab} = T_a^T W B_b`, a, b ∈ {i, j, E}, with
W = (A/L)(k_N nnᵀ + k_S (I − nnᵀ)) (eq. 3–4). This is the general assembly: a contact
point anywhere (a facet centroid off the centre line), any cell. The closed forms of
:mod:`micromacro.core.stiffness` (the paper's rule) and
:mod:`micromacro.core.rule_stiffness` (arms along n) are its fast paths for contacts on
the centre line and give the same K (``tests/test_assembly.py``).
"""

from __future__ import annotations

import numpy as np

from micromacro.core.laws import LinkArms, vector_maps
from micromacro.core.rule_stiffness import RuleSystem
from micromacro.core.stiffness import BlockPattern, add_at, link_chunks, link_matrix

__all__ = ["assemble_vector"]


def assemble_vector(
    pattern: BlockPattern,
    i: np.ndarray,
    j: np.ndarray,
    normal: np.ndarray,
    factor: np.ndarray,
    arms: LinkArms,
    G: np.ndarray,
    kn: float,
    ks: float,
    volume: float,
) -> RuleSystem:
    """K = Tᵀ W B on the block ``pattern`` of the links (i, j), vectorised over chunks.

    Parameters
    ----------
    pattern : the :func:`~micromacro.core.stiffness.block_pattern` of (i, j)
    i, j : (m,) link ends;  normal : (m, 3) n;  factor : (m,) A/L
    arms : the links' :class:`~micromacro.core.laws.LinkArms`
    G : (m, 3, 6) strain maps G(Hk) (zero inside the cell)
    kn, ks : link stiffnesses;  volume : V = det H

    Returns
    -------
    RuleSystem
        K_uu (BSR), K_uE, K_EE, and K_Eu for force-based arms (None: symmetric).
    """
    n = pattern.indptr.shape[0] - 1
    data = np.empty((pattern.size, 6, 6))
    ends = np.zeros((2, 36, n))
    K_uE, K_Eu, K_EE = np.zeros((n, 36)), np.zeros((n, 36)), np.zeros((6, 6))
    for s in link_chunks(i.shape[0]):
        Bi, Bj, Ti, Tj, M = vector_maps(normal[s], arms.take(s))
        W = link_matrix(normal[s], factor[s], kn, ks)
        WBi, WBj = W @ Bi, W @ Bj
        TiT, TjT = np.swapaxes(Ti, 1, 2), np.swapaxes(Tj, 1, 2)
        pattern.put(data, s, TiT @ WBj, TjT @ WBi)
        add_at(ends[0], i[s], (TiT @ WBi).reshape(-1, 36))
        add_at(ends[1], j[s], (TjT @ WBj).reshape(-1, 36))
        WMG = W @ M @ G[s]  # (c, 3, 6)
        GT = np.swapaxes(G[s], 1, 2)
        add_at(K_uE.T, i[s], (TiT @ WMG).reshape(-1, 36))
        add_at(K_uE.T, j[s], (TjT @ WMG).reshape(-1, 36))
        add_at(K_Eu.T, i[s], (GT @ WBi).reshape(-1, 36))
        add_at(K_Eu.T, j[s], (GT @ WBj).reshape(-1, 36))
        K_EE += np.einsum("pki,pkj->ij", G[s], WMG)
    for s in link_chunks(n):
        data[pattern.diag[s]] = (ends[0][:, s] + ends[1][:, s]).T.reshape(-1, 6, 6)
    return RuleSystem(
        K_uu=pattern.matrix(data),
        K_uE=K_uE.reshape(6 * n, 6),
        K_EE=K_EE,
        volume=volume,
        n_particles=n,
        K_Eu=None
        if arms.energy_based
        else np.swapaxes(K_Eu.reshape(n, 6, 6), 1, 2).reshape(6 * n, 6).T.copy(),
    )
