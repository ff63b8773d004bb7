r"""What the links carry: particle displacements and link forces under a macroscopic strain.

The condensation of eq. (24) solves :math:`K_{uu} X = K_{uE}` for the particle DOFs of the
periodic cell; under a macroscopic strain E (Voigt, engineering shear) the particle
displacements and rotations are :math:`q = -X E`: the *total* displacement of each
particle (the images of a periodic link's far end move by the extra jump
:math:`G(kC)E = \varepsilon(E)\,kC`) and its rotation φ. The *non-affine* displacement is
:math:`\tilde u_p = u_p - \varepsilon(E)\,x_p`, periodic, defined up to a rigid
translation (its mean over the linked particles is set to zero); with the symmetric
strain the affine field has no rotation, so φ is non-affine as it is. For every link rule (:mod:`micromacro.core.rules`) the kinematic map B of
:func:`micromacro.core.rule_stiffness.link_maps` gives the relative displacement at the
contact, with the macroscopic jump :math:`M_\beta G(kC) E` of the periodic links
(eq. 20–21, symmetric form),

.. math::

    \Delta = B_i q_i + B_j q_j + M_\beta G(kC)\,E, \qquad
    f = \frac{A}{L}\,(k_N \Delta_N n + k_S \Delta_S)
    \quad (\Delta_N = n\cdot\Delta,\ \Delta_S = (I - nn^T)\Delta),

eq. (3–4): f is the force on particle i (−f on j), so the normal force
:math:`f_N = n\cdot f` is positive in tension. At equilibrium the Love–Weber stress
:math:`\sigma = \frac1V \sum_l \mathrm{sym}(f_l \otimes l_l)` (branch vectors
:math:`l = x_j + kC - x_i`) is the column :math:`D_e E` of the macroscopic stiffness.

:func:`network_fields` computes these for the six unit strains (load cases ``xx`` … ``xy``)
or for one given strain; :func:`love_weber` gives the stress back. Optional moment springs
(``kb_kn``, ``kt_ks``; :mod:`micromacro.core.rules`, "Moment springs") add the link moment
:math:`M = Q\,(\varphi_j - \varphi_i)`, :math:`Q = k_B (I/L) P_t + k_T (J/L) nn^T`, on
particle i (−M on j); they change the rotations and hence the forces, not the form of
the Love–Weber stress.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from micromacro.conventions import VOIGT, VOIGT_COLS, VOIGT_ROWS
from micromacro.core.checks import check_moments, check_stiffnesses
from micromacro.core.laws import arms_of_network, vector_maps
from micromacro.core.link_systems import (
    NO_EQUILIBRIUM_RES,
    condense_systems,
    moment_units,
    systems_of,
    with_moments,
)
from micromacro.core.network import LinkNetwork
from micromacro.core.rule_stiffness import RuleSystem, moment_unit_blocks
from micromacro.core.stiffness import StiffnessSystem, strain_map
from micromacro.errors import InputError, SingularNetworkError

__all__ = [
    "NetworkFields",
    "network_fields",
    "solve_strains",
    "link_forces",
    "love_weber",
    "parse_strain",
    "check_positions",
]

#: relative residual of the solves behind the fields (tighter than homogenize's 1e-6:
#: the Love–Weber stress of the forces is first order in it, D_e second order)
FIELDS_RTOL = 1e-10


@dataclass(frozen=True, eq=False)
class NetworkFields:
    """Particle and link fields of one network under c load cases.

    Made by :func:`network_fields`; each parameter is kept as the attribute of the same
    name. Forces and moments act on particle i of each link, per unit strain and in the
    units of k_N, k_S and the radii.

    Parameters
    ----------
    names : tuple of str
        The c load-case names: ``VOIGT`` for the six unit strains, ``("",)`` for one
        strain.
    strains : (c, 6) ndarray
        The macroscopic strain of each case (Voigt, engineering shear).
    u, phi : (c, N, 3) ndarray
        Non-affine displacement ũ = u − ε(E)x (mean over linked particles zero) and
        rotation φ.
    normal_force : (c, m) ndarray
        f_N = n·f, positive in tension.
    shear_force : (c, m, 3) ndarray
        The shear force vector (I − nnᵀ) f.
    kn, ks : float
        The link stiffnesses.
    link_rule : str
        The link rule.
    solver : dict
        What the solve did.
    moment : (c, m, 3) ndarray or None, optional
        The moment-spring moment on particle i (None without moment springs).
    kb_kn, kt_ks : float, optional
        The moment-spring ratios k_B/k_N, k_T/k_S.
    """

    names: tuple[str, ...]
    strains: np.ndarray
    u: np.ndarray
    phi: np.ndarray
    normal_force: np.ndarray
    shear_force: np.ndarray
    kn: float
    ks: float
    link_rule: str
    solver: dict
    moment: np.ndarray | None = None
    kb_kn: float = 0.0
    kt_ks: float = 0.0

    @property
    def shear_magnitude(self) -> np.ndarray:
        """(c, m) shear force magnitudes ‖f_S‖."""
        return np.linalg.norm(self.shear_force, axis=2)

    def force(self, net: LinkNetwork) -> np.ndarray:
        """(c, m, 3) the link force vectors f = f_N n + f_S (on particle i)."""
        return self.normal_force[:, :, None] * net.normal[None] + self.shear_force


def check_positions(net: LinkNetwork, positions: np.ndarray) -> np.ndarray:
    """``positions`` as an (N, 3) float array; InputError if they do not fit ``net``."""
    positions = np.asarray(positions, dtype=np.float64)
    if positions.shape != (net.n_particles, 3):
        raise InputError(
            f"positions must be ({net.n_particles}, 3) for this network, got {positions.shape}"
        )
    return positions


def parse_strain(text: str | np.ndarray | list) -> np.ndarray:
    """A strain ``"exx,eyy,ezz,gyz,gzx,gxy"`` (engineering shear) as a (6,) array."""
    try:
        parts = text.split(",") if isinstance(text, str) else list(np.ravel(text))
        strain = np.array([float(p) for p in parts], dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(f"strain must be six numbers exx,eyy,ezz,gyz,gzx,gxy: {err}") from err
    if strain.shape != (6,) or not np.all(np.isfinite(strain)) or not np.any(strain):
        raise InputError(
            f"strain must be six finite numbers exx,eyy,ezz,gyz,gzx,gxy, not all zero; got {text!r}"
        )
    return strain


def _systems(
    net: LinkNetwork, kn: float, ks: float, kb: float, kt: float
) -> tuple[StiffnessSystem | RuleSystem, ...]:
    """The rule's system (symmetric strain form), the gap reference for force-based rules,
    with the moment springs k_B, k_T (absolute) added when either is nonzero."""
    systems = systems_of(net, kn, ks, "symmetric")
    if kb or kt:
        units = moment_units(net)
        systems = tuple(with_moments(s, units, kb, kt) for s in systems)
    return systems


def _solve(
    systems: tuple, S: np.ndarray, fixed: int, link_rule: str, **options
) -> tuple[np.ndarray, dict]:
    """X of K_uu X = K_uE·S by the one condensation
    (:func:`~micromacro.core.link_systems.condense_systems`), no adjoint; a force-based
    solve without equilibrium raises."""
    rule = systems[0]
    K_Eu = None if rule.symmetric else S.T @ rule.K_Eu
    projected = replace(rule, K_uE=rule.K_uE @ S, K_Eu=K_Eu, K_EE=S.T @ rule.K_EE @ S)
    rtol = options["rtol"]
    _, rec = condense_systems(
        (projected, *systems[1:]), fixed, return_solution=True, adjoint=False, **options
    )
    worst = max(rec["residuals"], default=0.0)
    if not rule.symmetric and worst > NO_EQUILIBRIUM_RES:
        raise SingularNetworkError(
            f"no static equilibrium under the force-based link rule {link_rule!r}: GMRES left "
            f"a relative residual {worst:.1e}; use a larger rint_ratio or a denser packing"
        )
    if not rule.symmetric and not all(rec["converged"][: S.shape[1]]):
        warnings.warn(
            f"GMRES did not reach rtol {rtol:g} (worst residual {worst:.1e}); "
            "the link forces may be inaccurate",
            RuntimeWarning,
            stacklevel=3,
        )
    keep = ("name", "iterations", "residuals")
    return rec.pop("solution"), {k: rec[k] for k in keep}


def solve_strains(
    net: LinkNetwork,
    kn: float,
    ks: float,
    strains: np.ndarray | None = None,
    *,
    fixed: int | None = None,
    solver: str = "auto",
    rtol: float = FIELDS_RTOL,
    positions: np.ndarray | None = None,
    kb_kn: float = 0.0,
    kt_ks: float = 0.0,
) -> tuple[np.ndarray, dict]:
    """Particle DOFs q = −X·E (6N × c, order u_x u_y u_z φ_x φ_y φ_z) for each strain E.

    ``strains`` is (c, 6) (default: the six unit strains); the system is projected onto
    them (K_uE·Eᵀ), so one strain costs one solve. ``fixed`` is the supported particle
    (default: the one with the most links, as :func:`micromacro.homogenize`); ``solver``
    and ``positions`` as there (energy-based rules; the force-based ones use GMRES);
    ``kb_kn``, ``kt_ks`` the moment springs k_B = kb_kn·k_N, k_T = kt_ks·k_S.
    """
    kn, ks = check_stiffnesses(kn, ks)
    kb_kn, kt_ks = check_moments(kb_kn, kt_ks)
    if net.count == 0:
        raise SingularNetworkError("the network has no links: nothing to solve")
    S = np.eye(6) if strains is None else np.asarray(strains, dtype=np.float64).reshape(-1, 6).T
    fixed = int(np.argmax(net.degree)) if fixed is None else int(fixed)
    systems = _systems(net, kn, ks, kn * kb_kn, ks * kt_ks)
    X, record = _solve(
        systems, S, fixed, net.link_rule, solver=solver, rtol=rtol, positions=positions
    )
    return -X, record


def link_forces(
    net: LinkNetwork, kn: float, ks: float, q: np.ndarray, strains: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Normal (c, m) and shear (c, m, 3) link forces from particle DOFs q (6N × c).

    Δ = B_i q_i + B_j q_j + M_β G(kC) E with the rule's kinematic map
    (:func:`~micromacro.core.laws.vector_maps`), f = (A/L)(k_N Δ_N n + k_S Δ_S).
    """
    Bi, Bj, _, _, M = vector_maps(net.normal, arms_of_network(net))
    c = strains.shape[0]
    dofs = q.reshape(net.n_particles, 6, c)
    jump = M @ strain_map(net.images, "symmetric")  # (m, 3, 6)
    delta = np.einsum("mkl,cl->mkc", jump, strains)
    delta += np.einsum("mkd,mdc->mkc", Bi, dofs[net.i])
    delta += np.einsum("mkd,mdc->mkc", Bj, dofs[net.j])
    n = net.normal
    a = net.stiffness_factor[:, None]
    dn = np.einsum("mk,mkc->mc", n, delta)
    shear = (ks * a[:, :, None]) * (delta - n[:, :, None] * dn[:, None, :])
    return (kn * a * dn).T, np.moveaxis(shear, 2, 0)


def link_moments(net: LinkNetwork, kb: float, kt: float, phi: np.ndarray) -> np.ndarray:
    """(c, m, 3) moment-spring moments M = Q (φ_j − φ_i) on particle i, ``phi`` (c, N, 3)."""
    bend, twist = moment_unit_blocks(net.normal, net.area, net.stiffness_length)
    theta = phi[:, net.j] - phi[:, net.i]
    return np.einsum("mkl,cml->cmk", kb * bend + kt * twist, theta)


def _non_affine(
    net: LinkNetwork, positions: np.ndarray, u: np.ndarray, strains: np.ndarray
) -> np.ndarray:
    """(c, N, 3) ũ = u − ε(E)x, mean zero over the linked particles, zero for the others."""
    # ε(E)·x = G(x)·E (the symmetric strain map of eq. 20–21 applied to the centres)
    u = u - np.einsum("nkl,cl->cnk", strain_map(positions, "symmetric"), strains)
    linked = net.degree > 0
    u[:, ~linked] = 0.0  # undetermined: particles without links do not move
    u[:, linked] -= u[:, linked].mean(axis=1, keepdims=True)  # a rigid translation
    return u


def network_fields(
    net: LinkNetwork,
    kn: float = 1.0,
    ks: float = 0.0,
    strain: np.ndarray | str | None = None,
    *,
    positions: np.ndarray,
    solver: str = "auto",
    rtol: float = FIELDS_RTOL,
    fixed: int | None = None,
    kb_kn: float = 0.0,
    kt_ks: float = 0.0,
) -> NetworkFields:
    """Displacements, rotations and link forces under the six unit strains (or ``strain``).

    Parameters
    ----------
    net : LinkNetwork
        The link network (:func:`micromacro.links`), any link rule.
    kn, ks : float, optional
        Link stiffnesses (eq. 3–4); defaults 1 and 0.
    strain : (6,) array_like or str, optional
        None for the six unit strains (load cases ``xx`` … ``xy``), or one strain
        exx, eyy, ezz, gyz, gzx, gxy (array or comma-separated text; engineering shear).
    positions : (N, 3) ndarray
        Particle centres of the packing of ``net`` (for the affine part ε(E)x taken off
        the displacements, and the AMG near-null space).
    solver, rtol, fixed, kb_kn, kt_ks : optional
        As :func:`solve_strains`.

    Returns
    -------
    NetworkFields
        The fields of every load case.

    Notes
    -----
    The displacements of particles without links are zero (undetermined); so are the
    rotations when k_S = 0. Floppy parts (particles with one or two links) carry no
    force in their undetermined components, which the solver fixes arbitrarily.
    """
    strains = np.eye(6) if strain is None else parse_strain(strain)[None, :]
    positions = check_positions(net, positions)
    names = VOIGT if strain is None else ("",)
    options: dict[str, Any] = {"fixed": fixed, "solver": solver, "rtol": rtol}
    options.update(positions=positions, kb_kn=kb_kn, kt_ks=kt_ks)
    q, record = solve_strains(net, kn, ks, strains, **options)
    fn, fs = link_forces(net, kn, ks, q, strains)
    dofs = np.moveaxis(q.reshape(net.n_particles, 6, -1), 2, 0)  # (c, N, 6)
    phi = dofs[:, :, 3:].copy()
    return NetworkFields(
        names=tuple(names),
        strains=strains,
        u=_non_affine(net, positions, dofs[:, :, :3], strains),
        phi=phi,
        normal_force=fn,
        shear_force=fs,
        kn=float(kn),
        ks=float(ks),
        link_rule=net.link_rule,
        solver=record,
        moment=link_moments(net, kn * kb_kn, ks * kt_ks, phi) if kb_kn or kt_ks else None,
        kb_kn=float(kb_kn),
        kt_ks=float(kt_ks),
    )


def love_weber(net: LinkNetwork, fields: NetworkFields) -> np.ndarray:
    """(c, 6) Voigt stress σ = (1/V) Σ sym(f ⊗ l) of each load case (= D_e E at equilibrium)."""
    f = fields.force(net)
    s = np.einsum("cmk,ml->ckl", f, net.d) / net.volume
    s = 0.5 * (s + np.swapaxes(s, 1, 2))
    return s[:, VOIGT_ROWS, VOIGT_COLS]
