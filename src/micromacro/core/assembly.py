r"""K = Tᵀ W B of the periodic cell for links with vector contact arms (any contact point).

With the :class:`~micromacro.core.laws.LinkArms` of each link, the maps of
:mod:`micromacro.core.laws` (3×6 per particle, 3×6 for the six strain DOFs E)

.. math::

    B_i = [-M_\beta,\ [r_i]_\times],\quad B_j = [M_\beta,\ -[r_j]_\times],\quad
    B_E = M_\beta\,G(Hk), \qquad
    T_i = [-I,\ [t_i]_\times],\quad T_j = [I,\ -[t_j]_\times],\quad T_E = G(Hk),

give the blocks :math:`K_{ab} = T_a^T W B_b`, a, b ∈ {i, j, E}, with
W = (A/L)(k_N nnᵀ + k_S (I − nnᵀ)) (eq. 3–4; the paper's eq. 18 K^e = L Bᵀ D B with
ε = Δ/L, times A). This is **the one assembly** of every link rule and network (a
contact point anywhere: the link midpoint of the paper, the gap centre, a facet
centroid; any cell): :func:`assemble`. The 6×6 blocks of each link come from one
compiled loop (:mod:`micromacro.core.link_blocks`), written straight into the BSR data
(:func:`~micromacro.core.stiffness.block_pattern`) in chunks of links. Measured at
N = 1e5, R_int/R = 1.6 (872 k links, 2 threads), it takes 0.55–0.8 of the time of the
closed-form assemblies it replaced (paper, gap, yade-cpm), with the same K to 5e-16.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from micromacro.core.laws import LinkArms, arms_of_network, vector_maps
from micromacro.core.link_blocks import vector_blocks
from micromacro.core.stiffness import (
    BlockPattern,
    StiffnessSystem,
    add_at,
    block_pattern,
    link_chunks,
    link_matrix,
    strain_map,
)

if TYPE_CHECKING:
    from micromacro.core.network import LinkNetwork

__all__ = ["assemble", "assemble_vector"]


def _strain_blocks(
    n: int,
    i: np.ndarray,
    j: np.ndarray,
    normal: np.ndarray,
    factor: np.ndarray,
    arms: LinkArms,
    G: np.ndarray,
    kn: float,
    ks: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K_uE, K_Eu (each (n, 36)) and K_EE of the periodic links (G ≠ 0): T_aᵀ W M_β G,
    Gᵀ W B_a and Gᵀ W M_β G."""
    K_uE, K_Eu = np.zeros((n, 36)), np.zeros((n, 36))
    Bi, Bj, Ti, Tj, M = vector_maps(normal, arms)
    W = link_matrix(normal, factor, kn, ks)
    WMG = W @ M @ G  # (p, 3, 6)
    GT = np.swapaxes(G, 1, 2)
    for idx, B, T in ((i, Bi, Ti), (j, Bj, Tj)):
        add_at(K_uE.T, idx, (np.swapaxes(T, 1, 2) @ WMG).reshape(-1, 36))
        add_at(K_Eu.T, idx, (GT @ (W @ B)).reshape(-1, 36))
    return K_uE, K_Eu, np.einsum("pki,pkj->ij", G, WMG)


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
) -> StiffnessSystem:
    """K = Tᵀ W B on the block ``pattern`` of the links (i, j), vectorised over chunks.

    Parameters
    ----------
    pattern : BlockPattern
        The :func:`~micromacro.core.stiffness.block_pattern` of (i, j).
    i, j : (m,) ndarray of int
        The link ends.
    normal : (m, 3) ndarray
        The unit normals n.
    factor : (m,) ndarray
        A/L per link.
    arms : LinkArms
        The links' :class:`~micromacro.core.laws.LinkArms`.
    G : (m, 3, 6) ndarray
        Strain maps G(Hk) (zero inside the cell).
    kn, ks : float
        Link stiffnesses k_N, k_S.
    volume : float
        V = det H.

    Returns
    -------
    RuleSystem
        K_uu (BSR), K_uE, K_EE, and K_Eu for force-based arms (None: symmetric).
    """
    n = pattern.indptr.shape[0] - 1
    data = np.empty((pattern.size, 6, 6))
    ends = np.zeros((2, 36, n))
    for s in link_chunks(i.shape[0]):
        c = s.stop - s.start
        kij, kji, kii, kjj = (np.empty((c, 6, 6)) for _ in range(4))
        a = arms.take(s)
        vector_blocks(
            np.ascontiguousarray(normal[s]), np.ascontiguousarray(factor[s]),
            np.ascontiguousarray(a.r_i), np.ascontiguousarray(a.r_j),
            np.ascontiguousarray(a.t_i), np.ascontiguousarray(a.t_j),
            np.ascontiguousarray(a.beta, dtype=np.float64), float(kn), float(ks),
            kij, kji, kii, kjj,
        )  # fmt: skip
        pattern.put(data, s, kij, kji)
        add_at(ends[0], i[s], kii.reshape(-1, 36))
        add_at(ends[1], j[s], kjj.reshape(-1, 36))
    for s in link_chunks(n):
        data[pattern.diag[s]] = (ends[0][:, s] + ends[1][:, s]).T.reshape(-1, 6, 6)
    del ends
    per = np.flatnonzero(np.any(G != 0, axis=(1, 2)))
    K_uE, K_Eu, K_EE = _strain_blocks(n, i[per], j[per], normal[per], factor[per],
                                      arms.take(per), G[per], kn, ks)  # fmt: skip
    return StiffnessSystem(
        K_uu=pattern.matrix(data),
        K_uE=K_uE.reshape(6 * n, 6),
        K_EE=K_EE,
        volume=volume,
        n_particles=n,
        K_Eu=None
        if arms.energy_based
        else np.swapaxes(K_Eu.reshape(n, 6, 6), 1, 2).reshape(6 * n, 6).T.copy(),
    )


def assemble(
    net: LinkNetwork,
    kn: float,
    ks: float,
    form: str = "symmetric",
    link_rule: str | None = None,
    pattern: BlockPattern | None = None,
) -> StiffnessSystem:
    """K of the periodic cell for the network's links under ``link_rule`` (eq. 18–24).

    Parameters
    ----------
    net : LinkNetwork
        The links (:class:`~micromacro.core.network.LinkNetwork`).
    kn, ks : float
        Link stiffnesses k_N, k_S (eq. 3–4).
    form : {"symmetric", "eq20"}, optional
        The form of the periodic jump (:func:`~micromacro.core.stiffness.strain_map`;
        the same D_e).
    link_rule : str, optional
        The rule whose arms are used (default: the network's own).
    pattern : BlockPattern, optional
        The network's :func:`~micromacro.core.stiffness.block_pattern` (reused).

    Returns
    -------
    StiffnessSystem
        K_uu, K_uE, K_EE and, for a force-based rule, K_Eu.
    """
    if pattern is None:
        pattern = block_pattern(net.n_particles, net.i, net.j)
    G = strain_map(net.images, form)
    arms = arms_of_network(net, link_rule)
    factor = net.stiffness_factor  # A/ℓ, ℓ = L or PFC's R_i + R_j
    return assemble_vector(pattern, net.i, net.j, net.normal, factor, arms, G, kn, ks, net.volume)
