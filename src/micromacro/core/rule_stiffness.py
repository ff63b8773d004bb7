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

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from micromacro.core.rules import Arms
from micromacro.core.stiffness import block_bsr, skew

__all__ = ["RuleSystem", "assemble_rule", "link_maps"]


@dataclass(frozen=True, eq=False)
class RuleSystem:
    """K of the periodic cell split as K_uu (6N×6N BSR), K_uE (6N×6), K_Eu (6×6N), K_EE."""

    K_uu: sp.bsr_matrix
    K_uE: np.ndarray
    K_Eu: np.ndarray
    K_EE: np.ndarray
    volume: float
    n_particles: int
    symmetric: bool


def link_maps(normal: np.ndarray, arms: Arms) -> tuple[np.ndarray, ...]:
    """(m, 3, 6) maps B_i, B_j, T_i, T_j and the (m, 3, 3) translation part M_β."""
    n = np.asarray(normal, float)
    m = n.shape[0]
    nn = n[:, :, None] * n[:, None, :]
    eye = np.broadcast_to(np.eye(3), (m, 3, 3))
    M = nn + arms.beta[:, None, None] * (eye - nn)
    S = skew(n)
    Bi = np.concatenate([-M, arms.b_i[:, None, None] * S], axis=2)
    Bj = np.concatenate([M, arms.b_j[:, None, None] * S], axis=2)
    Ti = np.concatenate([-eye, arms.t_i[:, None, None] * S], axis=2)
    Tj = np.concatenate([eye, arms.t_j[:, None, None] * S], axis=2)
    return Bi, Bj, Ti, Tj, M


def _link_matrix(normal: np.ndarray, factor: np.ndarray, kn: float, ks: float) -> np.ndarray:
    """(m, 3, 3) W = (A/L)(k_N nnᵀ + k_S (I − nnᵀ)), ``factor`` = A/L."""
    nn = normal[:, :, None] * normal[:, None, :]
    w = (kn - ks) * nn
    w[:, [0, 1, 2], [0, 1, 2]] += ks
    return w * factor[:, None, None]


def _bsr(n: int, i: np.ndarray, j: np.ndarray, blocks: dict[str, np.ndarray]) -> sp.bsr_matrix:
    """BSR matrix with 6×6 blocks K_ii, K_jj summed on the diagonal, K_ij at (i, j), K_ji at (j, i)."""
    diag = np.zeros((n, 36))
    for c in range(36):
        diag[:, c] = np.bincount(i, blocks["ii"].reshape(-1, 36)[:, c], n) + np.bincount(
            j, blocks["jj"].reshape(-1, 36)[:, c], n
        )
    return block_bsr(n, i, j, diag.reshape(n, 6, 6), blocks["ij"], blocks["ji"])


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
    n: int, i: np.ndarray, j: np.ndarray, parts: tuple, strain: np.ndarray, arms: Arms
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K_uE (N, 6, 6), K_Eu (N, 6 E, 6 DOF) and K_EE from the links with G(kC) ≠ 0.

    T_aᵀ W M_β G = [s_a W M_β G; t_a [n]×ᵀ W M_β G], Gᵀ W B_b = [s_b (W M_β G)ᵀ, b_b Gᵀ W [n]×].
    """
    per = np.flatnonzero(np.any(strain != 0, axis=(1, 2)))
    K_uE, K_Eu = np.zeros((n, 6, 6)), np.zeros((n, 6, 6))
    if per.size == 0:
        return K_uE, K_Eu, np.zeros((6, 6))
    G = strain[per]
    WMG = parts[0][per] @ G  # (p, 3, 6)
    SWMG = parts[2][per] @ G
    GWS = -np.swapaxes(parts[1][per] @ G, 1, 2)  # Gᵀ W[n]× = −(W[n]× G)ᵀ (skew)
    ends = (
        (i[per], -1.0, arms.t_i[per], arms.b_i[per]),
        (j[per], 1.0, arms.t_j[per], arms.b_j[per]),
    )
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
    parts = _link_blocks(np.asarray(normal, float), factor, arms, kn, ks)
    blocks = {
        "ii": _uu_block(parts, -1.0, arms.t_i, -1.0, arms.b_i),
        "jj": _uu_block(parts, 1.0, arms.t_j, 1.0, arms.b_j),
        "ij": _uu_block(parts, -1.0, arms.t_i, 1.0, arms.b_j),
        "ji": _uu_block(parts, 1.0, arms.t_j, -1.0, arms.b_i),
    }
    K_uu = _bsr(n_particles, i, j, blocks)
    del blocks
    K_uE, K_Eu, K_EE = _strain_blocks(n_particles, i, j, parts, strain, arms)
    return RuleSystem(
        K_uu=K_uu,
        K_uE=K_uE.reshape(6 * n_particles, 6),
        K_Eu=np.swapaxes(K_Eu, 1, 2).reshape(6 * n_particles, 6).T.copy(),
        K_EE=K_EE,
        volume=volume,
        n_particles=n_particles,
        symmetric=arms.energy_based,
    )


def moment_unit_blocks(
    normal: np.ndarray, area: np.ndarray, length: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(m, 3, 3) unit moment-spring matrices (I/L)·P_t (bending) and (J/L)·nnᵀ (twist).

    I = A²/(4π), J = A²/(2π) (circular section of area A); the link's moment matrix is
    Q = k_B (I/L) P_t + k_T (J/L) nnᵀ (:mod:`micromacro.core.rules`, "Moment springs").
    """
    n = np.asarray(normal, float)
    nn = n[:, :, None] * n[:, None, :]
    inertia = (area * area / (4.0 * np.pi) / length)[:, None, None]
    return inertia * (np.eye(3) - nn), (2.0 * inertia) * nn


def moment_bsr(n_particles: int, i: np.ndarray, j: np.ndarray, Q: np.ndarray) -> sp.bsr_matrix:
    """(6N, 6N) BSR of the energy ½ Σ θᵀ Q θ, θ = φ_j − φ_i: only φ–φ blocks, ±Q.

    Same sparsity as :func:`micromacro.core.stiffness.assemble` and :func:`assemble_rule`
    on the same links (both built by :func:`~micromacro.core.stiffness.block_bsr`), so
    the two add by their ``data`` arrays.
    """
    m = Q.shape[0]
    diag = np.zeros((n_particles, 6, 6))
    for r in range(3):
        for c in range(3):
            diag[:, 3 + r, 3 + c] = np.bincount(i, Q[:, r, c], n_particles) + np.bincount(
                j, Q[:, r, c], n_particles
            )
    kij = np.zeros((m, 6, 6))
    kij[:, 3:, 3:] = -Q
    return block_bsr(n_particles, i, j, diag, kij)
