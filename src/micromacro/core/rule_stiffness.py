r"""Stiffness K = Tᵀ W B of the periodic cell for any link rule (:mod:`micromacro.core.rules`).

Per link, with the skew matrix :math:`[n]_\times` (:math:`[n]_\times v = n\times v`),
:math:`M_\beta = nn^T + \beta P_t` and the strain map G(kC) of
:func:`micromacro.core.stiffness.strain_map`, the kinematic and force maps are (3×6 per
particle, 3×6 for the six strain DOFs E)

.. math::

    B_i = [-M_\beta,\; b_i [n]_\times],\quad B_j = [M_\beta,\; b_j [n]_\times],\quad
    B_E = M_\beta G, \qquad
    T_i = [-I,\; t_i [n]_\times],\quad T_j = [I,\; t_j [n]_\times],\quad T_E = G,

and :math:`K_{ab} = T_a^T W B_b` for a, b ∈ {i, j, E}. For the energy-based rules
(β = 1, t = b) T = B and K is symmetric positive semidefinite; for ``paper`` this is
exactly :func:`micromacro.core.stiffness.assemble` (b = t = L/2). The E row collects the
forces across the periodic faces, i.e. V times the symmetrised Love–Weber stress at
equilibrium, so D_e = (K_EE − K_Eu K_uu⁻¹ K_uE)/V is the stiffness YADE's scripts measure;
it is not symmetric for the force-based rules.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from micromacro.core.rules import Arms
from micromacro.core.stiffness import (
    BlockPattern,
    StiffnessSystem,
    add_at,
    block_bsr,
    block_pattern,
    link_chunks,
    skew,
)

__all__ = [
    "RuleSystem",
    "RuleLinks",
    "assemble_rule",
    "assemble_rule_on",
    "link_maps",
    "moment_bsr",
    "moment_bsr_on",
    "moment_unit_blocks",
]


#: the system type of every rule: :class:`~micromacro.core.stiffness.StiffnessSystem`
RuleSystem = StiffnessSystem


def link_maps(normal: np.ndarray, arms: Arms) -> tuple[np.ndarray, ...]:
    """(m, 3, 6) maps B_i, B_j, T_i, T_j and the (m, 3, 3) translation part M_β of scalar
    arms along n (:func:`micromacro.core.laws.vector_maps` of :func:`~micromacro.core.laws.along_n`)."""
    from micromacro.core.laws import along_n, vector_maps

    return vector_maps(normal, along_n(normal, arms))


def _bsr(n: int, i: np.ndarray, j: np.ndarray, blocks: dict[str, np.ndarray]) -> sp.bsr_matrix:
    """BSR matrix with 6×6 blocks K_ii, K_jj summed on the diagonal, K_ij at (i, j), K_ji at (j, i)."""
    diag = np.zeros((n, 36))
    for c in range(36):
        diag[:, c] = np.bincount(i, blocks["ii"].reshape(-1, 36)[:, c], n) + np.bincount(
            j, blocks["jj"].reshape(-1, 36)[:, c], n
        )
    return block_bsr(n, i, j, diag.reshape(n, 6, 6), blocks["ij"], blocks["ji"])


def _arms_of(arms: Arms, sel: slice | np.ndarray) -> Arms:
    """The :class:`Arms` of the links ``sel``."""
    return Arms(
        arms.beta[sel],
        arms.b_i[sel],
        arms.b_j[sel],
        arms.t_i[sel],
        arms.t_j[sel],
        arms.energy_based,
    )


def _link_blocks(
    normal: np.ndarray, factor: np.ndarray, arms: Arms, kn: float, ks: float
) -> tuple[np.ndarray, ...]:
    """Per link (m, 3, 3): W M_β, W [n]×, [n]×ᵀ W M_β, [n]×ᵀ W [n]× in closed form.

    With W = a(k_N nnᵀ + k_S P_t) (a = A/L), [n]× n = 0 and P_t [n]× = [n]×:
    W M_β = a(k_N nnᵀ + β k_S P_t), W[n]× = a k_S [n]×, [n]×ᵀ W M_β = −a β k_S [n]×,
    [n]×ᵀ W [n]× = a k_S P_t.
    """
    nn = normal[:, :, None] * normal[:, None, :]
    P = np.eye(3) - nn
    S = skew(normal)
    aks = (factor * ks)[:, None, None]
    WM = factor[:, None, None] * (kn * nn + (arms.beta * ks)[:, None, None] * P)
    return WM, aks * S, -(aks * arms.beta[:, None, None]) * S, aks * P


def _uu_block(parts: tuple[np.ndarray, ...], s_a: float, t_a, s_b: float, b_b) -> np.ndarray:
    """(m, 6, 6) T_aᵀ W B_b with T_a = [s_a I, t_a [n]×], B_b = [s_b M_β, b_b [n]×]."""
    WM, WS, SWM, SWS = parts
    out = np.empty((WM.shape[0], 6, 6))
    out[:, :3, :3] = (s_a * s_b) * WM
    out[:, :3, 3:] = (s_a * b_b)[:, None, None] * WS
    out[:, 3:, :3] = (t_a * s_b)[:, None, None] * SWM
    out[:, 3:, 3:] = (t_a * b_b)[:, None, None] * SWS
    return out


def _strain_blocks(
    n: int, i: np.ndarray, j: np.ndarray, parts: tuple, G: np.ndarray, arms: Arms
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K_uE (N, 6, 6), K_Eu (N, 6 E, 6 DOF) and K_EE from the links with G(kC) ≠ 0.

    ``i``, ``j``, ``parts`` (:func:`_link_blocks`), ``G`` and ``arms`` are those links'.
    T_aᵀ W M_β G = [s_a W M_β G; t_a [n]×ᵀ W M_β G], Gᵀ W B_b = [s_b (W M_β G)ᵀ, b_b Gᵀ W [n]×].
    """
    K_uE, K_Eu = np.zeros((n, 6, 6)), np.zeros((n, 6, 6))
    if G.shape[0] == 0:
        return K_uE, K_Eu, np.zeros((6, 6))
    WMG = parts[0] @ G  # (p, 3, 6)
    SWMG = parts[2] @ G
    GWS = -np.swapaxes(parts[1] @ G, 1, 2)  # Gᵀ W[n]× = −(W[n]× G)ᵀ (skew)
    ends = ((i, -1.0, arms.t_i, arms.b_i), (j, 1.0, arms.t_j, arms.b_j))
    for idx, sign, t, b in ends:
        uE = np.concatenate([sign * WMG, t[:, None, None] * SWMG], axis=1)  # (p, 6, 6)
        Eu = np.concatenate([sign * np.swapaxes(WMG, 1, 2), b[:, None, None] * GWS], axis=2)
        for c in range(36):
            r, s = divmod(c, 6)
            K_uE[:, r, s] += np.bincount(idx, uE[:, r, s], n)
            K_Eu[:, r, s] += np.bincount(idx, Eu[:, r, s], n)
    return K_uE, K_Eu, np.einsum("pki,pkj->ij", G, WMG)


def assemble_rule(
    n_particles: int,
    i: np.ndarray,
    j: np.ndarray,
    normal: np.ndarray,
    factor: np.ndarray,
    arms: Arms,
    strain: np.ndarray,
    kn: float,
    ks: float,
    volume: float,
) -> RuleSystem:
    """K = Tᵀ W B for links (i, j) with normals, A/L ``factor``, :class:`Arms`, vectorised.

    ``strain`` is the (m, 3, 6) map G(kC) of each link (zero for links inside the cell).
    Pairs (i, j) must be unique, as :func:`micromacro.links` makes them. The blocks are
    written in closed form (:func:`_link_blocks`); :func:`link_maps` gives the same K as
    explicit products (tests/test_rules.py checks it link by link).
    """
    per = np.flatnonzero(np.any(strain != 0, axis=(1, 2)))
    links = RuleLinks(i, j, np.asarray(normal, float), factor, arms)
    pattern = block_pattern(n_particles, i, j)
    return assemble_rule_on(pattern, links, per, strain[per], kn, ks, volume)


@dataclass(frozen=True, eq=False)
class RuleLinks:
    """The per-link input of :func:`assemble_rule_on`: ends, normals, A/L, :class:`Arms`."""

    i: np.ndarray
    j: np.ndarray
    normal: np.ndarray
    factor: np.ndarray
    arms: Arms


def assemble_rule_on(
    pattern: BlockPattern,
    links: RuleLinks,
    per: np.ndarray,
    G: np.ndarray,
    kn: float,
    ks: float,
    volume: float,
) -> RuleSystem:
    """:func:`assemble_rule` on the :func:`~micromacro.core.stiffness.block_pattern` of
    the links, with the strain maps ``G`` (p, 3, 6) of the links ``per`` where G ≠ 0.

    The blocks go straight into the BSR data in chunks of links; the diagonal sums
    Σ K_ii + Σ K_jj are accumulated in link order (the same sums as one ``bincount``).
    """
    n = pattern.indptr.shape[0] - 1
    i, j, arms = links.i, links.j, links.arms
    data = np.empty((pattern.size, 6, 6))
    ends = np.zeros((2, 36, n))  # Σ K_ii at end i, Σ K_jj at end j
    for s in link_chunks(i.shape[0]):
        a = _arms_of(arms, s)
        parts = _link_blocks(links.normal[s], links.factor[s], a, kn, ks)
        kij = _uu_block(parts, -1.0, a.t_i, 1.0, a.b_j)
        pattern.put(data, s, kij, _uu_block(parts, 1.0, a.t_j, -1.0, a.b_i))
        add_at(ends[0], i[s], _uu_block(parts, -1.0, a.t_i, -1.0, a.b_i).reshape(-1, 36))
        add_at(ends[1], j[s], _uu_block(parts, 1.0, a.t_j, 1.0, a.b_j).reshape(-1, 36))
    for s in link_chunks(n):  # chunks of particles
        data[pattern.diag[s]] = (ends[0][:, s] + ends[1][:, s]).T.reshape(-1, 6, 6)
    del ends
    a = _arms_of(arms, per)
    parts = _link_blocks(links.normal[per], links.factor[per], a, kn, ks)
    K_uE, K_Eu, K_EE = _strain_blocks(n, i[per], j[per], parts, G, a)
    return RuleSystem(
        K_uu=pattern.matrix(data),
        K_uE=K_uE.reshape(6 * n, 6),
        K_EE=K_EE,
        volume=volume,
        n_particles=n,
        K_Eu=None if arms.energy_based else np.swapaxes(K_Eu, 1, 2).reshape(6 * n, 6).T.copy(),
    )


def moment_unit_blocks(
    normal: np.ndarray,
    area: np.ndarray,
    length: np.ndarray,
    bending: np.ndarray | None = None,
    polar: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(m, 3, 3) unit moment-spring matrices (I/L)·P_t (bending) and (J/L)·nnᵀ (twist).

    Circular sections of area A (``bending`` None): I = A²/(4π), J = A²/(2π). Polygonal
    sections (facets, as OOFEM's lattice elements): ``bending`` the (m, 3, 3) in-plane
    tensor I_1 e_1e_1ᵀ + I_2 e_2e_2ᵀ of the principal second moments and ``polar``
    J = I_1 + I_2 (:class:`~micromacro.core.tessellation.Section`), giving bending/L and
    (J/L)·nnᵀ. The link's moment matrix is Q = k_B·(bending part) + k_T·(twist part)
    (:mod:`micromacro.core.rules`, "Moment springs").
    """
    n = np.asarray(normal, float)
    nn = n[:, :, None] * n[:, None, :]
    if bending is not None and polar is not None:
        inv = (1.0 / length)[:, None, None]
        return inv * bending, (polar / length)[:, None, None] * nn
    inertia = (area * area / (4.0 * np.pi) / length)[:, None, None]
    return inertia * (np.eye(3) - nn), (2.0 * inertia) * nn


def moment_bsr(n_particles: int, i: np.ndarray, j: np.ndarray, Q: np.ndarray) -> sp.bsr_matrix:
    """(6N, 6N) BSR of the energy ½ Σ θᵀ Q θ, θ = φ_j − φ_i: only φ–φ blocks, ±Q.

    Same sparsity as :func:`micromacro.core.stiffness.assemble` and :func:`assemble_rule`
    on the same links (all built on :func:`~micromacro.core.stiffness.block_pattern`), so
    the two add by their ``data`` arrays.
    """
    pattern = block_pattern(n_particles, i, j)
    return moment_bsr_on(pattern, i, j, lambda s: Q[s])


def moment_bsr_on(
    pattern: BlockPattern,
    i: np.ndarray,
    j: np.ndarray,
    Q_of: Callable[[slice], np.ndarray],
) -> sp.bsr_matrix:
    """:func:`moment_bsr` on ``pattern``, with ``Q_of(s)`` the (c, 3, 3) Q of the links ``s``."""
    n = pattern.indptr.shape[0] - 1
    data = np.zeros((pattern.size, 6, 6))
    ends = np.zeros((2, 9, n))  # Σ Q at end i and at end j
    for s in link_chunks(i.shape[0]):
        Q = Q_of(s)
        data[pattern.ij[s], 3:, 3:] = -Q
        data[pattern.ji[s], 3:, 3:] = -np.swapaxes(Q, 1, 2)
        add_at(ends[0], i[s], Q.reshape(-1, 9))
        add_at(ends[1], j[s], Q.reshape(-1, 9))
    for s in link_chunks(n):  # chunks of particles
        data[pattern.diag[s], 3:, 3:] = (ends[0][:, s] + ends[1][:, s]).T.reshape(-1, 3, 3)
    return pattern.matrix(data)
