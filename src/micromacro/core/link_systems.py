r"""The stiffness system of each link rule, its reuse over (k_N, k_S), and D_e from it.

Every ``link_rule`` (:mod:`micromacro.core.rules`) and network goes through the one
assembly K = Tᵀ W B of :func:`micromacro.core.assembly.assemble` with the rule's arms
(:mod:`micromacro.core.laws`); then

* the energy-based rules (``paper``, ``gap``, ``facet``, ``oofem-lattice``: T = B, K
  symmetric positive semidefinite): the conjugate-gradient
  :func:`micromacro.core.solver.condense`;
* ``yade-cpm``, ``yade-cpm-noratchet``, ``yade-cohfrict`` (force-based, K not symmetric):
  the six-column GMRES condensation
  :func:`micromacro.core.solver.nonsymmetric.condense_nonsymmetric`, preconditioned by
  the ``solver`` backend (``auto``: ``sa``) of the ``gap`` rule on the same links, with
  the adjoint-corrected D_e (not symmetrised). The reference's K_uu (all it needs) comes
  from the row-wise pass :func:`micromacro.core.fused_blocks.energy_uu` on the rule's
  block pattern (the same matrix to round-off).

K is linear in k_N and k_S for every rule: :func:`unit_systems` assembles K(1, 0) and
K(0, 1) once (and those of the ``gap`` reference for the force-based rules) and
:func:`combine` forms K(k_N, k_S) = k_N·K(1, 0) + k_S·K(0, 1) for each later call.

Moment springs (``kb_kn``, ``kt_ks``; :mod:`micromacro.core.rules`, "Moment springs") add
the symmetric φ–φ matrix k_N·kb_kn·M_B + k_S·kt_ks·M_T to K_uu of every rule (and of the
``gap`` preconditioner), with the unit matrices M_B = Σ (I/L) P_t, M_T = Σ (J/L) nnᵀ of
:func:`moment_units`: still linear in (k_N, k_S) for fixed ratios. With both ratios zero
nothing is assembled or added (today's K, bit for bit).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import scipy.sparse as sp

from micromacro.core.assembly import assemble
from micromacro.core.network import LinkNetwork
from micromacro.core.rule_stiffness import (
    RuleSystem,
    moment_bsr_on,
    moment_unit_blocks,
)
from micromacro.core.rules import RULES, Arms, link_arms
from micromacro.core.solver import condense
from micromacro.core.stiffness import (
    BlockPattern,
    StiffnessSystem,
    block_pattern,
    link_chunks,
    merge_blocks,
)
from micromacro.errors import SingularNetworkError

__all__ = [
    "unit_systems",
    "systems_of",
    "condense_systems",
    "combine",
    "rule_system",
    "solve",
    "arms_of",
    "moment_units",
    "with_moments",
    "NO_EQUILIBRIUM_RES",
]

System = StiffnessSystem

#: a force-based solve whose relative residual stays above this has no static equilibrium
NO_EQUILIBRIUM_RES = 1e-3


def arms_of(net: LinkNetwork, link_rule: str | None = None) -> Arms:
    """The :class:`~micromacro.core.rules.Arms` of the network's links (or of ``link_rule``)."""
    r = np.asarray(net.radii)
    return link_arms(link_rule or net.link_rule, net.length, r[net.i], r[net.j])


def rule_system(
    net: LinkNetwork, kn: float, ks: float, form: str, link_rule: str | None = None
) -> RuleSystem:
    """K = Tᵀ W B of ``link_rule`` (default: the network's) by the general assembly."""
    return _rule_system(_pattern(net), net, kn, ks, form, link_rule)


def _pattern(net: LinkNetwork) -> BlockPattern:
    """The BSR block pattern of the network's links (shared by all its systems)."""
    return block_pattern(net.n_particles, net.i, net.j)


def _rule_system(
    pattern: BlockPattern,
    net: LinkNetwork,
    kn: float,
    ks: float,
    form: str,
    link_rule: str | None = None,
) -> RuleSystem:
    """:func:`rule_system` on the network's ``pattern``: the one assembly
    (:func:`micromacro.core.assembly.assemble`)."""
    return assemble(net, kn, ks, form, link_rule, pattern)


def systems_of(
    net: LinkNetwork, kn: float, ks: float, form: str, pattern: BlockPattern | None = None
) -> tuple[System, ...]:
    """The rule's system at (k_N, k_S), and the ``gap`` reference for force-based rules
    (the symmetric system GMRES is preconditioned with: its K_uu only, K_uE = 0). The
    one rule dispatch."""
    pattern = _pattern(net) if pattern is None else pattern
    if RULES[net.link_rule]:
        return (_rule_system(pattern, net, kn, ks, form),)
    return _rule_system(pattern, net, kn, ks, form), _reference(pattern, net, kn, ks)


def _reference(pattern: BlockPattern, net: LinkNetwork, kn: float, ks: float) -> System:
    """The ``gap`` reference of a force-based rule: K_uu only (K_uE, K_EE zero), by the
    row-wise pass of :func:`micromacro.core.fused_blocks.energy_uu` (the K_uu of
    ``assemble(..., "gap")`` to round-off, 0.25 of that assembly's time at N = 1e5)."""
    from micromacro.core.fused_blocks import energy_uu  # Numba: force-based rules only
    from micromacro.core.laws import arms_of_network

    arms = arms_of_network(net, "gap")
    K_uu = energy_uu(pattern, net.normal, net.stiffness_factor, arms, kn, ks)
    n = net.n_particles
    return System(K_uu, np.zeros((6 * n, 6)), np.zeros((6, 6)), net.volume, n)


def unit_systems(net: LinkNetwork, form: str) -> tuple[tuple[System, ...], tuple[System, ...]]:
    """The systems of :func:`systems_of` at (k_N, k_S) = (1, 0) and (0, 1)."""
    pattern = _pattern(net)
    return systems_of(net, 1.0, 0.0, form, pattern), systems_of(net, 0.0, 1.0, form, pattern)


def _mix(a: sp.bsr_matrix, b: sp.bsr_matrix, kn: float, ks: float) -> sp.bsr_matrix:
    """k_N·a + k_S·b on a's layout."""
    return _add_data(a, np.multiply(a.data, kn), ((ks, b.data),))


def _add_data(
    K: sp.bsr_matrix, data: np.ndarray, terms: tuple[tuple[float, np.ndarray], ...]
) -> sp.bsr_matrix:
    """The BSR matrix of K's layout with blocks ``data`` + Σ c·x over ``terms``.

    ``data`` (a new array) is updated in place, chunk by chunk: no temporary of the
    matrix's size, and the rounding of the whole-array expression data + c₁x₁ + c₂x₂.
    """
    for s in link_chunks(data.shape[0]):
        for c, x in terms:
            data[s] += c * x[s]
    return sp.bsr_matrix((data, K.indices, K.indptr), shape=K.shape)


def _combine_one(a: System, b: System, kn: float, ks: float) -> System:
    """k_N·a + k_S·b of two systems of the same links."""
    K_Eu = None
    if a.K_Eu is not None and b.K_Eu is not None:
        K_Eu = kn * a.K_Eu + ks * b.K_Eu
    return replace(
        a,
        K_uu=_mix(a.K_uu, b.K_uu, kn, ks),
        K_uE=kn * a.K_uE + ks * b.K_uE,
        K_EE=kn * a.K_EE + ks * b.K_EE,
        K_Eu=K_Eu,
    )


def combine(
    units: tuple[tuple[System, ...], tuple[System, ...]], kn: float, ks: float
) -> tuple[System, ...]:
    """K(k_N, k_S) = k_N·K(1, 0) + k_S·K(0, 1) for each system of :func:`unit_systems`."""
    return tuple(_combine_one(a, b, kn, ks) for a, b in zip(*units))


def moment_units(net: LinkNetwork) -> tuple[sp.bsr_matrix, sp.bsr_matrix]:
    """The unit moment matrices M_B = Σ (I/ℓ)·P_t and M_T = Σ (J/ℓ)·nnᵀ (φ–φ blocks;
    ℓ = L, or R_i + R_j for ``pfc-pbond``).

    Links with a polygonal ``net.section`` (facets) take its principal second moments:
    M_B = Σ (I_1 e_1e_1ᵀ + I_2 e_2e_2ᵀ)/L, J = I_1 + I_2.
    """
    pattern = _pattern(net)
    i, j, sec = net.i, net.j, net.section
    ell = net.stiffness_length  # L, or PFC's R_i + R_j

    def blocks(s: slice) -> tuple[np.ndarray, np.ndarray]:
        if sec is None:  # circles of area A
            return moment_unit_blocks(net.normal[s], net.area[s], ell[s])
        part = sec.take(s)
        args = (net.normal[s], net.area[s], ell[s], part.bending(), part.polar)
        return moment_unit_blocks(*args)

    def unit(k: int):
        return lambda s: blocks(s)[k]

    return moment_bsr_on(pattern, i, j, unit(0)), moment_bsr_on(pattern, i, j, unit(1))


def with_moments(
    system: System, moments: tuple[sp.bsr_matrix, sp.bsr_matrix], kb: float, kt: float
) -> System:
    """``system`` with k_B·M_B + k_T·M_T added to K_uu (absolute k_B, k_T)."""
    K, MB, MT = system.K_uu, moments[0], moments[1]
    if np.array_equal(K.indptr, MB.indptr) and np.array_equal(K.indices, MB.indices):
        K_new = _add_data(K, K.data.copy(), ((kb, MB.data), (kt, MT.data)))
    else:  # a different block layout: add as sparse matrices
        K_new = (K + kb * MB + kt * MT).tobsr(blocksize=(6, 6))
    return replace(system, K_uu=K_new)


def solve(
    net: LinkNetwork,
    kn: float,
    ks: float,
    *,
    form: str,
    fixed: int,
    solver: str,
    rtol: float,
    positions: np.ndarray | None,
    units: tuple[tuple[System, ...], tuple[System, ...]] | None = None,
    kb_kn: float = 0.0,
    kt_ks: float = 0.0,
    moments: tuple[sp.bsr_matrix, sp.bsr_matrix] | None = None,
    solver_options: dict | None = None,
) -> tuple[np.ndarray, dict, float]:
    """D_e of the network's rule, the solver record, and the assembly time.

    ``solver_options`` go to :func:`~micromacro.core.solver.condense` (``threads``,
    ``cache``); the matrix assembled here is scaled in place (``overwrite``).

    ``kb_kn``, ``kt_ks`` add the moment springs k_B = kb_kn·k_N, k_T = kt_ks·k_S
    (``moments``: the :func:`moment_units` of ``net``, assembled here when not given).

    Raises :class:`SingularNetworkError` when a force-based rule's GMRES solve does not
    converge (no static equilibrium: e.g. clusters that wrap the cell in only one or two
    directions).
    """
    import time

    t0 = time.perf_counter()
    systems = systems_of(net, kn, ks, form) if units is None else combine(units, kn, ks)
    if kb_kn or kt_ks:
        moments = moment_units(net) if moments is None else moments
        systems = tuple(with_moments(s, moments, kn * kb_kn, ks * kt_ks) for s in systems)
    if net.repeated_pairs:  # a small cell: one block per place for the solvers
        systems = tuple(replace(s, K_uu=merge_blocks(s.K_uu)) for s in systems)
    t_assemble = time.perf_counter() - t0
    options = {"positions": positions, "overwrite": True, **(solver_options or {})}
    D, record = condense_systems(systems, fixed, solver=solver, rtol=rtol, **options)
    if not systems[0].symmetric:
        _check_equilibrium(net, record, rtol)
    return D, record, t_assemble


def condense_systems(
    systems: tuple[System, ...], fixed: int, *, solver: str, rtol: float, **options: Any
) -> tuple[np.ndarray, dict]:
    """The one condensation of a rule's systems (:func:`systems_of`): D_e and one record.

    A symmetric system (energy-based rules) goes to the CG condensation
    :func:`~micromacro.core.solver.condense`; a rule system with its ``gap`` reference
    (force-based rules) to the six-column GMRES
    :func:`~micromacro.core.solver.nonsymmetric.condense_nonsymmetric` preconditioned by
    the reference. ``options`` go to either (``positions``, ``threads``, ``cache``,
    ``overwrite``, ``return_solution``; ``adjoint`` for the second). The record is a dict
    with ``name``, ``threads``, ``iterations``, ``residuals``, ``pinned_dofs``, the times
    ``t_*`` and, when asked, ``solution`` (X of K_uu X = K_uE); the force-based solve adds
    ``adjoint_*``, ``converged``, ``rtol``, ``backend``, ``method``.
    """
    if len(systems) == 1:
        options.pop("adjoint", None)
        D, info = condense(systems[0], fixed, solver=solver, rtol=rtol, **options)
        record: dict[str, Any] = {
            "name": info.solver,
            "threads": info.threads,
            "iterations": info.iterations,
            "residuals": info.residuals,
            "pinned_dofs": info.pinned_dofs,
            **{f"t_{k}": v for k, v in info.timings.items()},
        }
        if info.solution is not None:
            record["solution"] = info.solution
        return D, record
    rule, ref = systems
    assert not rule.symmetric
    # only the force-based rules need it (issue 27.2: start-up of the energy-based path)
    from micromacro.core.solver.nonsymmetric import condense_nonsymmetric

    return condense_nonsymmetric(
        rule, fixed, ref.K_uu, solver=solver, rtol=rtol, warn=False, **options
    )


def _check_equilibrium(net: LinkNetwork, rec: dict, rtol: float) -> None:
    """SingularNetworkError if the force-based solve found no static equilibrium."""
    worst = max(rec["residuals"] + rec["adjoint_residuals"], default=0.0)
    if all(rec["converged"]) and worst <= NO_EQUILIBRIUM_RES:
        return
    deg = net.degree
    raise SingularNetworkError(
        f"no static equilibrium under the force-based link rule {net.link_rule!r}: GMRES "
        f"left a relative residual {worst:.1e} (rtol {rtol:g}); typical causes are clusters "
        "that wrap the cell in only one or two directions, or a floppy network "
        f"({net.count / max(net.n_particles, 1):.2f} links per particle, "
        f"{int(np.sum((deg > 0) & (deg < 3)))} particles with 1-2 links); "
        "use a larger rint_ratio, a denser packing or an energy-based rule (paper, gap)"
    )
