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
exactly the paper's model (b = t = L/2). The E row collects the
forces across the periodic faces, i.e. V times the symmetrised Love–Weber stress at
equilibrium, so D_e = (K_EE − K_Eu K_uu⁻¹ K_uE)/V is the stiffness YADE's scripts measure;
it is not symmetric for the force-based rules.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.sparse as sp

from micromacro.core.rules import Arms
from micromacro.core.stiffness import (
    BlockPattern,
    StiffnessSystem,
    add_at,
    block_pattern,
    link_chunks,
)

__all__ = [
    "assemble_rule",
    "RuleSystem",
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
) -> StiffnessSystem:
    """K = Tᵀ W B of explicit links with scalar :class:`Arms` along n: the one assembly
    (:func:`micromacro.core.assembly.assemble_vector`) on these arrays.

    ``strain`` is the (m, 3, 6) map G(Hk) of each link (zero inside the cell); ``factor``
    is A/L.
    """
    from micromacro.core.assembly import assemble_vector
    from micromacro.core.laws import along_n

    pattern = block_pattern(n_particles, i, j)
    arm_vectors = along_n(normal, arms)
    return assemble_vector(pattern, i, j, normal, factor, arm_vectors, strain, kn, ks, volume)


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

    Same sparsity as :func:`micromacro.core.assembly.assemble` and :func:`assemble_rule`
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
