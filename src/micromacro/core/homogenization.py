"""From a link network to D_e and every quantity the paper derives from it.

``homogenize(net, kn, ks)`` assembles the periodic-cell stiffness system of the
network's link rule (:mod:`micromacro.core.link_systems`, eq. 18–24), condenses it onto
the six macroscopic strain DOFs (the paper's six unit-strain load cases with
stress = load/V; D_e as it is, not symmetrised, for the force-based ``yade-*`` rules,
with its relative asymmetry ‖D − Dᵀ‖/‖D‖) and evaluates the orthotropic constants, anisotropy measures,
isotropic fit, affine bound (eq. 11) and theory (eq. 16–17)
(:mod:`micromacro.elastic`). Optional moment springs on the links (``kb_kn`` = k_B/k_N,
``kt_ks`` = k_T/k_S; :mod:`micromacro.core.rules`, "Moment springs") stiffen D_e; they
change neither the affine bound (affine rotations are zero) nor the theory of eq. 16–17,
which does not cover them. Stiffness values are in the units of ``kn`` and ``ks``:
with ``kn=1`` they are the paper's E/k_N.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from micromacro._version import __version__
from micromacro.core import elastic, link_systems
from micromacro.core.checks import (
    check_moments,
    check_positions,
    check_solve_options,
    check_stiffnesses,
)
from micromacro.core.laws import arms_of_network
from micromacro.core.network import LinkNetwork
from micromacro.core.rules import ASYMMETRIC_STRESS, RULES
from micromacro.core.stiffness import FORMS, affine_stiffness
from micromacro.errors import IllConditionedError, InputError, SingularNetworkError
from micromacro.util import json_ready

__all__ = ["Homogenization", "homogenize", "Homogenizer", "check_stiffnesses", "check_moments"]

#: D_e is called singular when its smallest eigenvalue is below this times the largest
#: eigenvalue of the affine stiffness D_aff of the same links (an absolute scale)
SINGULAR_RTOL = 1e-8
#: D_aff − D_e ⪰ 0 (the affine bound, eq. 11) is judged violated when the smallest
#: eigenvalue of the symmetric part of D_aff − D_e is below −BOUND_RTOL times the largest
#: eigenvalue of D_aff (times rtol/1e-6 for looser solves; see :func:`_check_bound`)
BOUND_RTOL = 1e-5


@dataclass(eq=False)
class Homogenization:
    """Result of :func:`homogenize` (all stiffnesses in the units of kn, ks).

    Built by :func:`homogenize` and :class:`Homogenizer`; each parameter is kept as the
    attribute of the same name.

    Parameters
    ----------
    D : (6, 6) ndarray
        Macroscopic stiffness D_e, Voigt order xx, yy, zz, yz, zx, xy (not symmetrised for
        the force-based rules).
    E, nu, G : ndarray
        E_1, E_2, E_3; ν_12, ν_13, ν_21, ν_23, ν_31, ν_32; G_23, G_31, G_12 (eq. 25).
    anisotropy : dict
        ``dE_E``, ``dnu_nu``, ``dG_G``, ``Delta_D`` (eq. 26–29).
    isotropic : dict
        ``E``, ``nu``, ``K``, ``G`` of the isotropic projection of D.
    affine, theory : dict
        ``D``, ``E``, ``nu`` of the affine bound (eq. 11); ``E``, ``nu`` of eq. 16–17.
    links : dict
        Coordination statistics of the network.
    input, timings, solver : dict
        Provenance: ``input`` has the stiffnesses, the link and area rules, f, the moment
        ratios and the radius statistics.
    asymmetry : float, optional
        ‖D − Dᵀ‖/‖D‖ (Frobenius; 0 for the energy-based rules).
    version : str, optional
        The micromacro version that computed it.

    Attributes
    ----------
    D : (6, 6) ndarray
        D_e (eq. 24), units of k_N and k_S (a stress); Voigt order xx, yy, zz, yz, zx, xy
        with engineering shear strains γ = 2ε, so that σ = D_e·ε.
    E : (3,) ndarray
        Young's moduli E_1, E_2, E_3 of the orthotropic fit (eq. 25), units of D.
    nu : (6,) ndarray
        Poisson's ratios ν_12, ν_13, ν_21, ν_23, ν_31, ν_32 (eq. 25; dimensionless).
    G : (3,) ndarray
        Shear moduli G_23, G_31, G_12 (eq. 25), units of D.
    E_mean, nu_mean, G_mean : float
        The means of ``E``, ``nu``, ``G`` (the paper's E and ν of Figs. 5–9).
    anisotropy : dict
        ``dE_E``, ``dnu_nu``, ``dG_G`` (relative spreads, eq. 26–28) and ``Delta_D``
        (the largest abs(D_ij) over the entries that vanish for an isotropic material,
        normal–shear coupling and off-diagonal shear, divided by E_mean, eq. 29);
        dimensionless.
    isotropic : dict
        ``E``, ``nu``, ``K`` (bulk modulus), ``G`` of the isotropic projection of D.
    affine : dict
        ``D`` of the affine (Voigt) bound, eq. 11, and ``E``, ``nu`` of its isotropic
        projection (equal to ``theory`` for the energy-based rules). For ``yade-cpm`` and
        ``yade-cohfrict`` the rule's own affine stiffness (shear scaled by
        β = (R_i + R_j)/L), not a bound.
    theory : dict
        ``E``, ``nu`` of the analytical relation, eq. 16–17.
    links : dict
        Coordination statistics of the network (:meth:`LinkNetwork.stats`).
    input : dict
        k_N, k_S, the link and area rules, f = R_int/R, the moment ratios, the radius
        statistics.
    solver : dict
        Backend, iterations and residuals per strain component, threads.
    timings : dict
        Seconds per stage (assembly, solve, ...).
    asymmetry : float
        ‖D − Dᵀ‖/‖D‖ (Frobenius; 0 for the energy-based rules).
    version : str
        The micromacro version that computed it.

    See Also
    --------
    homogenize : computes it.

    Examples
    --------
    >>> import micromacro as mm
    >>> res = mm.homogenize(mm.links(mm.pack(50, seed=0), rint_ratio=1.5), kn=1.0, ks=0.2)
    >>> res
    Homogenization(E_mean=1.5111, nu_mean=0.193256, G_mean=0.641971, dE_E=0.039)
    >>> res.D.shape, res.E.round(4).tolist()
    ((6, 6), [1.4621, 1.5701, 1.5011])
    >>> round(res.theory["E"], 4), round(res.theory["nu"], 4)
    (1.5722, 0.1905)
    >>> sorted(res.to_dict())[:4]
    ['D', 'E', 'E_mean', 'G']
    """

    D: np.ndarray
    E: np.ndarray
    nu: np.ndarray
    G: np.ndarray
    anisotropy: dict
    isotropic: dict
    affine: dict
    theory: dict
    links: dict
    input: dict
    timings: dict
    solver: dict = field(default_factory=dict)
    asymmetry: float = 0.0
    version: str = __version__

    @property
    def E_mean(self) -> float:
        """E = (E_1 + E_2 + E_3)/3, units of k_N."""
        return float(np.mean(self.E))

    @property
    def nu_mean(self) -> float:
        """The mean ν of the six Poisson's ratios (dimensionless)."""
        return float(np.mean(self.nu))

    @property
    def G_mean(self) -> float:
        """G = (G_23 + G_31 + G_12)/3, units of k_N."""
        return float(np.mean(self.G))

    def directional_young(self, n: Any) -> Any:
        """Compute Young's modulus E(n) along directions: 1/(aᵀ C_e a).

        The uniaxial stiffness of eq. 25's C_e, a = (n_1², n_2², n_3², n_2n_3, n_3n_1,
        n_1n_2) (:func:`micromacro.core.elastic.directional_young`); E_1, E_2, E_3 along
        the axes.

        Parameters
        ----------
        n : (3,) or (k, 3) array_like
            The direction(s), normalised here.

        Returns
        -------
        float or (k,) ndarray
            E(n), units of k_N.

        Examples
        --------
        >>> import micromacro as mm
        >>> res = mm.homogenize(mm.links(mm.pack(50, seed=0), rint_ratio=1.5), kn=1.0, ks=0.2)
        >>> round(res.directional_young([1, 0, 0]), 4), round(float(res.E[0]), 4)
        (1.4621, 1.4621)
        >>> round(res.directional_young([1, 1, 1]), 4)  # stiffer along a diagonal here
        1.6343
        """
        return elastic.directional_young(self.D, n)

    def to_dict(self) -> dict:
        """The result as a JSON-ready dict (the schema: README.md, "JSON output").

        Returns
        -------
        dict
            Every attribute, arrays as nested lists, plus ``E_mean``, ``nu_mean`` and
            ``G_mean``; ``json.dumps`` takes it as it is.

        Examples
        --------
        >>> import json
        >>> import numpy as np
        >>> import micromacro as mm
        >>> grid = np.indices((3, 3, 3)).reshape(3, -1).T * 2.0
        >>> net = mm.links(mm.Packing(grid, cell=6.0, radius=1.0), rint_ratio=1.1)
        >>> record = mm.homogenize(net, kn=1.0, ks=0.5).to_dict()
        >>> [round(e, 6) for e in record["E"]], record["input"]["kn"]
        ([0.785398, 0.785398, 0.785398], 1.0)
        >>> len(json.dumps(record)) > 1000
        True
        """

        return json_ready(
            {
                "version": self.version,
                "input": self.input,
                "D": self.D,
                "asymmetry": self.asymmetry,
                "E": self.E,
                "nu": self.nu,
                "G": self.G,
                "E_mean": self.E_mean,
                "nu_mean": self.nu_mean,
                "G_mean": self.G_mean,
                "anisotropy": self.anisotropy,
                "isotropic": self.isotropic,
                "affine": self.affine,
                "theory": self.theory,
                "links": self.links,
                "solver": self.solver,
                "timings": self.timings,
            }
        )

    def __repr__(self) -> str:
        return (
            f"Homogenization(E_mean={self.E_mean:.6g}, nu_mean={self.nu_mean:.6g}, "
            f"G_mean={self.G_mean:.6g}, dE_E={self.anisotropy['dE_E']:.3g})"
        )


def _describe_direction(v: np.ndarray) -> str:
    v = v / np.linalg.norm(v)
    if abs(abs(v @ elastic._VOLUMETRIC) - 1.0) < 1e-3:
        return "uniform volumetric strain"
    names = ["normal xx", "normal yy", "normal zz", "shear yz", "shear zx", "shear xy"]
    main = [names[k] for k in np.argsort(-np.abs(v)) if abs(v[k]) > 0.3]
    return " + ".join(main) + " (strain direction " + ", ".join(f"{x:+.2f}" for x in v) + ")"


def _check_singular(
    D: np.ndarray, D_aff: np.ndarray, kn: float, ks: float, net: LinkNetwork
) -> None:
    """Raise SingularNetworkError if D_e cannot carry load in some strain direction.

    The smallest eigenvalue of D_e is judged against an absolute scale, the largest
    eigenvalue of the affine stiffness D_aff of the same links (eq. 11, an upper bound
    of D_e): comparing D_e with itself misses networks whose every eigenvalue is
    round-off. With k_N = 0 uniform expansion is an exact zero mode (handled by the
    constants, eq. 25–29), so the complement is judged.
    """
    Dm = D
    if kn == 0:  # uniform expansion is an exact zero mode; check the complement
        v = elastic._VOLUMETRIC[:, None]
        P = np.eye(6) - v @ v.T
        Dm = P @ D @ P + v @ v.T * max(np.abs(D).max(), 1e-300)
    lam, vec = np.linalg.eigh(0.5 * (Dm + Dm.T))  # = Dm for the energy-based rules
    scale = max(float(np.linalg.eigvalsh(D_aff)[-1]), 0.0)
    if scale > 0 and lam[0] > SINGULAR_RTOL * scale:
        return
    where = _describe_direction(vec[:, 0])
    if kn > 0 and ks > kn and abs(vec[:, 0] @ elastic._VOLUMETRIC) > 0.99:
        remedy = (
            f"at ks/kn = {ks / kn:g} the volumetric stiffness (from k_N alone) is below "
            f"{SINGULAR_RTOL:g} of the shear stiffness: use ks_kn = inf (--ks-kn inf, k_N = 0), "
            "whose volumetric zero mode is handled"
        )
    else:
        remedy = "use a larger rint_ratio or a denser packing"
    raise SingularNetworkError(
        f"the link network cannot carry load in {where}: D_e is singular "
        f"(smallest eigenvalue {lam[0] / max(scale, 1e-300):.1e} of the affine stiffness's "
        f"largest, {net.count / max(net.n_particles, 1):.2f} links per particle); {remedy}"
    )


def _check_bound(
    D: np.ndarray,
    D_aff: np.ndarray,
    rtol: float,
    kb_kn: float,
    kt_ks: float,
    energy_based: bool = True,
) -> None:
    """Raise IllConditionedError if D_e violates the affine bound D_aff − D_e ⪰ 0 (eq. 11).

    The affine field is admissible, so no solve can give a D_e above D_aff (moment
    springs do not change it: affine rotations are zero). A force-based rule has no
    minimum principle and its affine stiffness (the rule's β-scaled one) is no strict
    bound: yade-cpm on 3 spheres at R_int/R = 3 exceeds it by 1.03e-5 of its largest
    eigenvalue with the right D_e (the cell tiled 4 × 4 × 4 gives it to 1e-14; on 2000
    spheres at 5 the margin is +6.7e-5), so those rules (``energy_based`` False) are
    judged at 100 times the tolerance, which still catches the ill-conditioned solves
    below. Its smallest eigenvalue, relative to the
    largest of D_aff, was measured at the default rtol 1e-6 on N = 150–300 equal and
    polydisperse spheres, R_int/R 1.05–2, k_S/k_N 0.2, 1, ∞: ≥ −1.6e-10 in 306 solves
    of the rules paper, gap, yade-cpm, yade-cohfrict (kb_kn = kt_ks = 0, 10); ≥ −2.3e-10
    in 648 ``jacobi``, ``amg``, ``sa`` solves with kb_kn = kt_ks = 0 … 1e4, and −7.3e-8
    at the limit 1e6 (``jacobi``; ``amg``, ``sa`` −5e-11). Looser solves (``jacobi``,
    k_N = 0) give −1.6e-6, −1.4e-4, −2.6e-2 at rtol 1e-4, 1e-3, 1e-2; an ill-conditioned
    one (kb_kn = 3e14, translations pinned) −0.7 and worse. The tolerance is
    :data:`BOUND_RTOL` = 1e-5, times rtol/1e-6 above the default rtol: > 100 times the
    worst converged case.
    """
    if not D_aff.any():
        return
    M = D_aff - D
    worst = float(np.linalg.eigvalsh(0.5 * (M + M.T))[0])
    scale = float(np.linalg.eigvalsh(D_aff)[-1])
    loose = 1.0 if energy_based else 100.0
    if worst >= -BOUND_RTOL * loose * max(1.0, rtol / 1e-6) * scale:
        return
    if kb_kn or kt_ks:
        remedy = f"use a smaller kb_kn/kt_ks (now {kb_kn:g}, {kt_ks:g})"
    else:
        remedy = "use a smaller rtol or the direct solver"
    raise IllConditionedError(
        f"the solve is ill-conditioned: D_e exceeds the affine bound (eq. 11) by "
        f"{-worst / scale:.1e} of its largest eigenvalue, which no exact D_e can; {remedy}"
    )


def homogenize(
    net: LinkNetwork,
    kn: float = 1.0,
    ks: float = 0.0,
    *,
    form: str = "symmetric",
    fixed: int | None = None,
    solver: str = "auto",
    rtol: float = 1e-6,
    positions: np.ndarray | None = None,
    check: bool = True,
    kb_kn: float = 0.0,
    kt_ks: float = 0.0,
    threads: int | None = None,
) -> Homogenization:
    """Macroscopic stiffness D_e of the periodic cell and the constants derived from it.

    The constants (eq. 25) come from the raw D_e. This is the one-shot use of
    :class:`Homogenizer` (which assembles K at (kn, ks) directly); for many (kn, ks) on
    one network keep a :class:`Homogenizer`, which assembles once.

    Parameters
    ----------
    net : LinkNetwork
        Link network (:func:`micromacro.links`); its ``link_rule`` picks the assembly and
        solver (:mod:`micromacro.core.link_systems`).
    kn, ks : float, optional
        Link stiffnesses k_N, k_S (eq. 3–4); ``kn=0, ks>0`` is the limit k_S/k_N → ∞.
    form : {"symmetric", "eq20"}, optional
        ``"symmetric"`` strain or the paper's ``"eq20"`` form of the periodic shear terms
        (the same D_e for every rule whose torque arms add up to L; for ``yade-cpm`` and
        ``yade-cpm-noratchet``, whose arms R_i + R_j leave the Love–Weber stress
        unsymmetric (:data:`~micromacro.core.rules.ASYMMETRIC_STRESS`), ``"symmetric"``
        gives the stiffness of the symmetrised stress, as YADE's scripts measure it, and
        ``"eq20"`` that of the stress components conjugate to eq. 20: the shear rows
        differ by about the asymmetry, 1e-4 to 2e-3, and a warning says so).
    fixed : int, optional
        Supported particle (default: the one with the most links); D_e does not depend
        on it.
    solver : {"auto", "direct", "amg", "sa", "jacobi", "dense"}, optional
        See :mod:`micromacro.core.solver`; for the force-based rules the preconditioner
        of their six-column GMRES, built on the ``gap`` rule (``auto``: LU up to 300
        particles, ``sa`` above; :mod:`micromacro.core.solver.nonsymmetric`).
    rtol : float, optional
        Relative residual of the conjugate-gradient (GMRES) solves, at most
        :data:`~micromacro.core.checks.RTOL_MAX` = 1e-3 (looser solves stop before D_e has
        converged: E 0.4 % off at 1e-2 with ``jacobi``, 180 % at 0.5).
    positions : (N, 3) array_like, optional
        Particle centres, to sharpen the AMG near-null space.
    check : bool, optional
        Raise :class:`~micromacro.errors.SingularNetworkError` if D_e is singular and
        :class:`~micromacro.errors.IllConditionedError` if it exceeds the affine bound.
    kb_kn, kt_ks : float, optional
        Moment springs on the links, k_B = kb_kn·k_N (bending) and k_T = kt_ks·k_S
        (twist), moments k_B (I/L) θ_b and k_T (J/L) θ_t (:mod:`micromacro.core.rules`);
        0 (the default) is the paper's model, bit for bit.
    threads : int, optional
        Threads of the ``"sa"`` solver (default: one per idle core for N ≥ 5000; D_e is
        the same bit for bit on any count).

    Returns
    -------
    Homogenization
        D_e, the constants E, ν, G (eq. 25), the anisotropy measures (eq. 26–29), the
        affine bound (eq. 11), the theory of eq. 16–17 and the provenance.

    Raises
    ------
    InputError
        Bad stiffnesses (negative, NaN), an unknown ``form``, a ``net`` that is not a
        :class:`LinkNetwork` (a Packing: pass ``links(packing, rint_ratio)``), or
        ``positions`` that are not the (N, 3) finite centres.
    SingularNetworkError
        A network without links, a singular D_e or (force-based rules) no static
        equilibrium.
    IllConditionedError
        A D_e above the affine bound.

    See Also
    --------
    Homogenizer : many (kn, ks) on one network, assembled once.
    links : the network.
    micromacro.calibrate : the inverse problem, (E, ν) → (k_N, k_S).

    References
    ----------
    Stránský, Jirásek & Šmilauer, "Macroscopic elastic properties of particle models":
    the link stiffnesses (eq. 3–4), the affine bound (eq. 11), the theory (eq. 16–17),
    the periodic cell (eq. 20–21), the constants (eq. 25) and anisotropy (eq. 26–29).

    Examples
    --------
    >>> import micromacro as mm
    >>> net = mm.links(mm.pack(50, seed=0), rint_ratio=1.5)
    >>> res = mm.homogenize(net, kn=1.0, ks=0.2)
    >>> round(res.E_mean, 4), round(res.nu_mean, 4)
    (1.5111, 0.1933)
    >>> res.D[:3, :3].round(3)
    array([[1.613, 0.406, 0.388],
           [0.406, 1.736, 0.407],
           [0.388, 0.407, 1.654]])
    >>> mm.homogenize(net, kn=-1.0)
    Traceback (most recent call last):
    ...
    micromacro.errors.InputError: kn must be a finite number >= 0, got -1.0
    """
    return Homogenizer(net, form=form, positions=positions)._solve(
        kn,
        ks,
        reuse=False,
        fixed=fixed,
        solver=solver,
        rtol=rtol,
        check=check,
        kb_kn=kb_kn,
        kt_ks=kt_ks,
        threads=threads,
    )


def asymmetry(D: np.ndarray) -> float:
    """Relative asymmetry ‖D − Dᵀ‖/‖D‖ (Frobenius norms) of a stiffness matrix."""
    norm = float(np.linalg.norm(D))
    return float(np.linalg.norm(D - D.T)) / norm if norm > 0 else 0.0


def _affine(net: LinkNetwork, kn: float, ks: float) -> np.ndarray:
    """The affine stiffness of eq. (11) for the network's rule (β-scaled shear for yade-*)."""
    if RULES[net.link_rule]:
        return affine_stiffness(net, kn, ks)
    return affine_stiffness(net, kn, ks, beta=arms_of_network(net).beta)


#: below this packing fraction a network without links hints at radii in the wrong units
LOOSE_FRACTION = 0.3


def _check_network(net: LinkNetwork, form: str, fixed: int | None) -> int:
    """Validate the form and the network; the supported particle (default: most links)."""
    if form not in FORMS:
        raise InputError(f"form must be one of {FORMS}, got {form!r}")
    if net.count == 0:
        phi = _fraction(net)
        hint = (
            f"; its packing fraction {phi:.3g} is far below a dense packing's 0.6-0.74: are "
            "the radii in the units of the positions and the cell (not halved, not in mm "
            "against m)?"
            if phi < LOOSE_FRACTION
            else ""
        )
        raise SingularNetworkError(
            f"the network has no links ({net.describe()}): "
            f"use a larger rint_ratio or a denser packing{hint}"
        )
    if fixed is None:
        return int(np.argmax(net.degree))
    if not 0 <= int(fixed) < net.n_particles:
        raise InputError(f"fixed particle {fixed} out of range 0..{net.n_particles - 1}")
    return int(fixed)


def _constants(D: np.ndarray, D_aff: np.ndarray, kn: float, ks: float, net: LinkNetwork) -> dict:
    """E, ν, G (eq. 25), anisotropy (eq. 26–29), isotropic fit, affine bound (eq. 11),
    theory (eq. 16–17) and the link statistics, as :class:`Homogenization` fields."""
    ortho = elastic.orthotropic(D, volumetric_null=(kn == 0))
    aff_iso = elastic.isotropic_fit(D_aff)
    stats: dict = net.stats()
    if net.network != "cutoff":
        from micromacro.core.tessellation import tessellation_report

        stats["tessellation"] = tessellation_report(net)  # facets per cell, areas, c
    return {
        "E": ortho["E"],
        "nu": ortho["nu"],
        "G": ortho["G"],
        "anisotropy": elastic.anisotropy(D, ortho["E"], ortho["nu"], ortho["G"]),
        "isotropic": _isotropic(D, kn),
        "affine": {"D": D_aff, "E": aff_iso["E"], "nu": aff_iso["nu"]},
        "theory": elastic.theory(kn, ks, _theory_lengths(net), net.area, net.volume)
        | {"geometry_ratio": net.geometry_ratio},
        "links": stats,
    }


def _isotropic(D: np.ndarray, kn: float) -> dict:
    """The isotropic fit of D_e; with k_N = 0 uniform expansion is an exact zero mode, so
    K = E = 0 and ν = −1 exactly, as eq. 25's constants (not K ~ 1e-13 of rounding)."""
    fit = elastic.isotropic_fit(D)
    if kn == 0:
        fit.update(K=0.0, E=0.0, nu=-1.0)
    return fit


def _theory_lengths(net: LinkNetwork) -> np.ndarray:
    """The L of eq. 16–17's Σ A L, whose links have the stiffness k·A/L: L²/ℓ for the
    stiffness k·A/ℓ (``pfc-pbond``: ℓ = R_i + R_j; otherwise ℓ = L and this is L)."""
    if net.link_rule != "pfc-pbond":
        return net.length
    return net.length**2 / net.stiffness_length


def _input(net: LinkNetwork, kn: float, ks: float, form: str, fixed: int) -> dict:
    """The ``input`` record of a result: the packing, the link rule and the stiffnesses."""
    return {
        "N": net.n_particles,
        "C": net.cell.to_json(),
        "H": net.cell.matrix.tolist(),
        "cell_kind": net.cell.kind,
        "R": net.radius,
        "packing_fraction": _fraction(net),
        **radius_stats(net.radii),
        "network": net.network,
        "min_area": None if net.network == "cutoff" else net.min_area,
        "rint_ratio": net.rint_ratio,
        "link_rule": net.link_rule,
        "area": net.area_rule,
        "kn": kn,
        "ks": ks,
        "ks_kn": (ks / kn if kn > 0 else math.inf),
        "form": form,
        "fixed": fixed,
    }


def _fraction(net: LinkNetwork) -> float:
    """Solid fraction Σ(4/3)πR_i³/V (the paper's 4πNR³/(3V) for equal spheres)."""
    if net.equal_radii:
        return 4.0 * math.pi * net.n_particles * net.radius**3 / (3.0 * net.volume)
    return 4.0 * math.pi * float(np.sum(np.asarray(net.radii) ** 3)) / (3.0 * net.volume)


def radius_stats(radii: np.ndarray) -> dict:
    """Number- and volume-weighted mean radius (Σr/N, Σr⁴/Σr³), size ratio R_max/R_min."""
    r = np.asarray(radii, dtype=np.float64)
    if r.size == 0:
        return {"R_number_mean": math.nan, "R_volume_mean": math.nan, "size_ratio": math.nan}
    r3 = r**3
    return {
        "R_number_mean": float(r.mean()),
        "R_volume_mean": float(np.sum(r3 * r) / np.sum(r3)),
        "size_ratio": float(np.max(r)) / float(np.min(r)),
    }


_EQ20_ASYMMETRIC = (
    "form='eq20' with link rule {rule!r}: its torque arms R_i + R_j are not the link "
    "length, so the stress of its link forces is not symmetric; the shear rows of D_e "
    "are then those of the stress components conjugate to eq. 20, which differ from "
    "form='symmetric' (the symmetrised stress, as YADE's scripts measure it) by about "
    "the asymmetry (1e-4 to 2e-3 measured)"
)

#: the keyword options of a :class:`Homogenizer` call (those of :func:`homogenize` but form)
_CALL_OPTIONS = ("fixed", "solver", "rtol", "positions", "check", "kb_kn", "kt_ks", "threads")


def _not_a_network(net: object) -> str:
    """The message for a ``net`` that is not a :class:`LinkNetwork` (a Packing, most often)."""
    return (
        f"net must be a LinkNetwork, got a {type(net).__name__}: make it with "
        "mm.links(packing, rint_ratio=...)"
    )


class Homogenizer:
    """Homogenize one link network for many (k_N, k_S), assembling it once.

    The stiffness system of every link rule is linear in k_N and k_S, so K(1, 0) and
    K(0, 1) are assembled on the first call and combined for every later one (twice the
    matrix memory of a single :func:`homogenize`; four times for the force-based rules,
    which keep the ``gap`` preconditioner's too). The ``"sa"`` solver keeps its
    aggregates and SpGEMM patterns for the later calls (they depend on the pattern only).
    Moment springs (``kb_kn``, ``kt_ks``) are added to the combined K from their unit
    matrices, assembled on the first call that needs them. Calls ``h(kn, ks, **options)``
    take the keyword options of :func:`homogenize` but ``form`` and return a
    :class:`Homogenization`.

    Parameters
    ----------
    net : LinkNetwork
        Link network (:func:`micromacro.links`).
    form : {"symmetric", "eq20"}, optional
        The form of the periodic shear terms, as in :func:`homogenize`.
    positions : (N, 3) array_like, optional
        Particle centres, to sharpen the AMG near-null space (the default of every call).

    Raises
    ------
    InputError
        An unknown ``form``, a ``net`` that is not a :class:`LinkNetwork`, bad
        ``positions``; the calls raise as :func:`homogenize` (TypeError for an unknown
        option).

    See Also
    --------
    homogenize : one (kn, ks).

    Examples
    --------
    >>> import micromacro as mm
    >>> packing = mm.pack(50, seed=0)
    >>> h = mm.Homogenizer(mm.links(packing, rint_ratio=1.5), positions=packing.positions)
    >>> results = [h(1.0, a) for a in (0.01, 0.1, 1.0)]
    >>> [round(r.nu_mean, 4) for r in results]
    [0.2499, 0.2222, 0.0064]
    >>> [round(r.E_mean, 4) for r in results]
    [1.2181, 1.3617, 2.4688]
    """

    def __init__(
        self, net: LinkNetwork, *, form: str = "symmetric", positions: np.ndarray | None = None
    ):
        if not isinstance(net, LinkNetwork):
            raise InputError(_not_a_network(net))
        if form not in FORMS:
            raise InputError(f"form must be one of {FORMS}, got {form!r}")
        positions = check_positions(positions, net.n_particles)
        if form == "eq20" and net.link_rule in ASYMMETRIC_STRESS:
            warnings.warn(_EQ20_ASYMMETRIC.format(rule=net.link_rule), stacklevel=2)
        self.net, self.form, self.positions = net, form, positions
        self._systems: tuple | None = None
        self._moments: tuple | None = None
        self._cache: dict = {}  # the solver's set-up that depends on the pattern only

    def __call__(self, kn: float = 1.0, ks: float = 0.0, **options: Any) -> Homogenization:
        """D_e and its constants at (kn, ks), on the network assembled once.

        Parameters
        ----------
        kn, ks : float, optional
            The link stiffnesses k_N, k_S (eq. 3–4); defaults 1 and 0.
        **options
            The keyword options of :func:`homogenize` but ``form`` (``positions``
            defaults to the Homogenizer's).

        Returns
        -------
        Homogenization
            As :func:`homogenize` of the same network and options.

        Raises
        ------
        InputError
            As :func:`homogenize`: negative or non-finite stiffnesses, unknown options.

        Examples
        --------
        >>> import numpy as np
        >>> import micromacro as mm
        >>> grid = np.indices((3, 3, 3)).reshape(3, -1).T * 2.0
        >>> net = mm.links(mm.Packing(grid, cell=6.0, radius=1.0), rint_ratio=1.1)
        >>> h = mm.Homogenizer(net)
        >>> [round(h(1.0, ks).G_mean, 4) for ks in (0.5, 1.0)]
        [0.1963, 0.3927]
        >>> h(-1.0, 0.5)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        micromacro.errors.InputError: ...
        """
        unknown = sorted(set(options) - set(_CALL_OPTIONS))
        if unknown:
            raise TypeError(
                f"Homogenizer(...)(kn, ks, **options) got unexpected option(s) "
                f"{', '.join(map(repr, unknown))}; allowed: {', '.join(_CALL_OPTIONS)}"
                + (
                    " (form is the Homogenizer's: Homogenizer(net, form=...))"
                    if "form" in unknown
                    else ""
                )
            )
        return self._solve(kn, ks, reuse=True, **options)

    def _solve(
        self,
        kn: float,
        ks: float,
        *,
        reuse: bool,
        fixed: int | None = None,
        solver: str = "auto",
        rtol: float = 1e-6,
        positions: np.ndarray | None = None,
        check: bool = True,
        kb_kn: float = 0.0,
        kt_ks: float = 0.0,
        threads: int | None = None,
    ) -> Homogenization:
        """One solve; ``reuse`` keeps the unit systems, the moment units and the solver's
        set-up for later calls (False: K is assembled at (kn, ks) and nothing is kept)."""
        net, form = self.net, self.form
        kn, ks = check_stiffnesses(kn, ks)
        kb_kn, kt_ks = check_moments(kb_kn, kt_ks)
        rtol, fixed = check_solve_options(rtol, fixed, check)
        if threads is not None:
            from micromacro.parallel import check_threads

            threads = check_threads(threads)
        fixed = _check_network(net, form, fixed)
        positions = (
            self.positions if positions is None else check_positions(positions, net.n_particles)
        )
        t0 = time.perf_counter()
        if reuse and self._systems is None:
            self._systems = link_systems.unit_systems(net, form)
        if reuse and (kb_kn or kt_ks) and self._moments is None:
            self._moments = link_systems.moment_units(net)
        t_units = time.perf_counter()
        D, record, t_assemble = link_systems.solve(
            net,
            kn,
            ks,
            form=form,
            fixed=fixed,
            solver=solver,
            rtol=rtol,
            positions=positions,
            units=self._systems if reuse else None,
            kb_kn=kb_kn,
            kt_ks=kt_ks,
            moments=self._moments if reuse else None,
            solver_options={"threads": threads, "cache": self._cache if reuse else None},
        )
        t2 = time.perf_counter()
        D_aff = _affine(net, kn, ks)
        if check:
            _check_singular(D, D_aff, kn, ks, net)
            _check_bound(D, D_aff, rtol, kb_kn, kt_ks, RULES[net.link_rule])
        constants = _constants(D, D_aff, kn, ks, net)
        t3 = time.perf_counter()
        t1 = t_units + t_assemble  # the unit systems' assembly (first call) counts too
        return Homogenization(
            D=D,
            **constants,
            input=_input(net, kn, ks, form, fixed) | {"kb_kn": kb_kn, "kt_ks": kt_ks},
            timings={
                "assemble": t1 - t0,
                "solve": t2 - t1,
                "constants": t3 - t2,
                "total": t3 - t0,
            },
            solver=record,
            asymmetry=asymmetry(D),
        )
