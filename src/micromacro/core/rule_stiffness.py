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
    Pairs (i, j) must be unique, as :func:`micromacro.links` makes them.
    """
    W = _link_matrix(normal, factor, kn, ks)
    Bi, Bj, Ti, Tj, M = link_maps(normal, arms)
    WBi, WBj = W @ Bi, W @ Bj
    tT = np.swapaxes
    blocks = {
        "ii": tT(Ti, 1, 2) @ WBi,
        "jj": tT(Tj, 1, 2) @ WBj,
        "ij": tT(Ti, 1, 2) @ WBj,
        "ji": tT(Tj, 1, 2) @ WBi,
    }
    K_uu = _bsr(n_particles, i, j, blocks)
    WBE = W @ (M @ strain)  # (m, 3, 6)
    K_uE = np.zeros((n_particles, 6, 6))
    K_Eu = np.zeros((n_particles, 6, 6))
    TiWBE, TjWBE = tT(Ti, 1, 2) @ WBE, tT(Tj, 1, 2) @ WBE  # (m, 6, 6)
    GW = tT(strain, 1, 2) @ W  # (m, 6, 3)
    GWBi, GWBj = GW @ Bi, GW @ Bj
    for c in range(36):
        r, s = divmod(c, 6)
        K_uE[:, r, s] = np.bincount(i, TiWBE[:, r, s], n_particles) + np.bincount(
            j, TjWBE[:, r, s], n_particles
        )
        K_Eu[:, r, s] = np.bincount(i, GWBi[:, r, s], n_particles) + np.bincount(
            j, GWBj[:, r, s], n_particles
        )
    K_EE = np.einsum("pki,pkj->ij", strain, WBE)
    return RuleSystem(
        K_uu=K_uu,
        K_uE=K_uE.reshape(6 * n_particles, 6),
        K_Eu=np.swapaxes(K_Eu, 1, 2).reshape(6 * n_particles, 6).T.copy(),
        K_EE=K_EE,
        volume=volume,
        n_particles=n_particles,
        symmetric=arms.energy_based,
    )
