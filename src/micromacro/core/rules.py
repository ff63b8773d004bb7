r"""Link rules: cross-section and kinematics of a link between unequal spheres.

A link i→j has branch vector :math:`l = x_j + kC - x_i`, length L, normal n = l/L, gap
:math:`g = L - R_i - R_j` and relative centre displacement w (fluctuation plus the
periodic jump :math:`G(kC)E`). Every rule linearises to

.. math::

    \Delta_N = n\cdot w, \qquad
    \Delta_S = P_t\,[\beta\,w - (b_i\varphi_i + b_j\varphi_j)\times n], \qquad
    f = \frac{A}{L}\,(k_N \Delta_N n + k_S \Delta_S),

force f on i and −f on j, torque :math:`t_i\,n\times f` on i and :math:`t_j\,n\times f` on
j (:math:`P_t = I - nn^T`). The rules differ in β, the kinematic arms b and the torque arms
t (``a_i = R_i + g/2`` is the distance from centre i to the centre of the gap):

=======================  =================  ============  ============  ==============
``link_rule``            β                  b_i, b_j      t_i, t_j      energy-based
=======================  =================  ============  ============  ==============
``paper``                1                  L/2, L/2      L/2, L/2      yes
``gap``                  1                  a_i, a_j      a_i, a_j      yes
``yade-cpm``             (R_i + R_j)/L      R_i, R_j      R_i, R_j      no
``yade-cpm-noratchet``   1                  a_i, a_j      R_i, R_j      no
``yade-cohfrict``        (R_i + R_j)/L      R_i, R_j      a_i, a_j      no
``pfc-pbond``            1                  a_i, a_j      a_i, a_j      yes
=======================  =================  ============  ============  ==============

``pfc-pbond`` is PFC's linear parallel bond (Potyondy & Cundall 2004, Itasca's
``linearpbond``; derived from Itasca's documentation, not run): the kinematics of
``gap`` (contact at the centre of the gap) and the stiffness per link k·A/(R_i + R_j),
PFC's length, instead of k·A/L (:func:`stiffness_lengths`; the one place the length of
k·A/ℓ is chosen, used by the assembly, the moment springs, the affine bound, the
fields and the link table). Its cross-section is π·min(R_i, R_j)² (area ``min``);
PFC's bond radius λ̄·min R (``pb_rmul``) scales the stiffnesses by λ̄² and the moments
by λ̄⁴, which :mod:`micromacro.engines.pfc` absorbs into k_N and into
kb_kn = kt_ks = λ̄² (exact: D_e is linear in k·A and in k_B·I, k_T·J).

The facet networks of the tessellations (``network="voronoi"``, ``"laguerre"``;
:mod:`micromacro.core.tessellation`) have their own contact point, the facet
centroid c, off the centre line; their rules are energy-based (β = 1, t = r) with
vector arms r_i = c − x_i (:mod:`micromacro.core.laws`):

* ``facet``: at the centroid c (the default of the tessellation networks);
* ``oofem-lattice``: OOFEM's ``lattice3d``: c's offset across the link kept, its
  position along the link replaced by the mid-plane, r_i = P_t (c − x_i) + (L/2) n.

For Voronoi facets the two coincide (the facet lies in the mid-plane). The sphere
rules above refuse a tessellation network and the facet rules a cutoff network.

Sources: the paper (contact at the link midpoint); YADE's ``ScGeom::getIncidentVel``
(``avoidGranularRatcheting`` True: β-scaled translation, arms R; False: the velocity at the
gap centre), ``Law2_ScGeom_CpmPhys_Cpm`` (torques with arms R_i, R_j in periodic scenes) and
``Law2_ScGeom6D_CohFrictPhys_CohesionMoment`` (forces applied at the contact point), as
summarised in ``NOTES-yade-conventions.md``. ``gap`` is YADE's CohFrict with
``avoidGranularRatcheting=False``; it equals ``paper`` for equal radii. Every rule leaves a
rigid rotation of the assembly force-free (βL = b_i + b_j).

With the kinematic map B (Δ = B q) and the force map T (applied forces −Tᵀ W Δ,
W = (A/L)(k_N nnᵀ + k_S P_t)) the stiffness is K = Tᵀ W B: symmetric only when T = B.

Cross-section (``area``): ``min`` π·min(R_i, R_j)² (YADE CPM; πR² for equal radii),
``mean`` π((R_i + R_j)/2)², ``harmonic`` π(2R_iR_j/(R_i + R_j))².

Moment springs
--------------
Optionally a link also carries moments (issue 18). With the relative rotation
θ = φ_j − φ_i, its twist θ_t = (n·θ) n and bending θ_b = P_t θ,

.. math::

    M_t = k_T \frac{J}{L}\,\theta_t, \qquad M_b = k_B \frac{I}{L}\,\theta_b, \qquad
    I = \frac{A^2}{4\pi}, \quad J = \frac{A^2}{2\pi}

(the second moments of a circular section of area A: πr⁴/4, πr⁴/2), resisting on j and
opposite on i, i.e. the energy ½ θᵀ Q θ with Q = k_B (I/L) P_t + k_T (J/L) nnᵀ for every
link rule: only φ–φ blocks, symmetric, no coupling to E (the affine field has φ = 0, so
the affine bound of eq. 11 is unchanged) and zero under a rigid rotation (φ_i = φ_j).
Parameters ``kb_kn`` = k_B/k_N and ``kt_ks`` = k_T/k_S (default 0: the paper's model, bit
for bit; at most :data:`MAX_MOMENT_RATIO` = 1e6, see
:func:`~micromacro.core.checks.check_moments`); with fixed ratios K stays linear
in (k_N, k_S). Eq. 16–17 do not cover them.
At k_S = 0 no force involves the rotations, so moment springs leave D_e unchanged there:
ν(k_S = 0), the top of the reachable ν range, does not move; in between they stiffen D_e
towards (not to) the affine value (``examples/moments.toml``). YADE's CohFrict moment law
with these kr, ktw reproduces micromacro's D_e to 1e-11 (``benchmarks/yade/moments``).

How the engines' parameters map onto these (linearised; ``--moment-law`` presets,
:func:`moment_ratios`):

* **YADE CohFrict** (``CohFrictMat(momentRotationLaw=True, alphaKr, alphaKtw)``,
  ``Law2_ScGeom6D_CohFrictPhys_CohesionMoment``; sources ``pkg/dem/CohesiveFrictionalContactLaw.cpp``,
  ``ScGeom6D::precomputeRotations``, ``Ip2_CohFrictMat_CohFrictMat_CohFrictPhys``):
  ``kr = alphaKr·R_1 R_2·ks`` and ``ktw = alphaKtw·R_1 R_2·ks`` (harmonic means of the two
  materials' alphas; ``useMeanRad`` puts ((R_1+R_2)/2)² for R_1R_2), with ks the contact's
  shear stiffness (force/length). The relative orientation
  q = (ori_1 q⁰_1⁻¹)(q⁰_2 ori_2⁻¹) linearises to φ_1 − φ_2; twist = its component along n,
  bending the rest; moment ``ktw·twist·n + kr·bending`` on body 2 and its opposite on
  body 1 (total form; the incremental form linearises the same). This is exactly the
  spring above with k_T J/L = ktw, k_B I/L = kr, independent of the force law's β and
  arms (the moment law is symmetric even where the force law is not). With the paper's
  link set per interaction (ks = k_S A/L, as ``benchmarks/yade`` does; kr and ktw must
  then be set to alphaKr·R_1R_2·ks, alphaKtw·R_1R_2·ks too, since YADE computes them
  once from its own ks) and equal radii, A = πR²: **k_B/k_S = 4·alphaKr, k_T/k_S =
  2·alphaKtw**, i.e. kb_kn = 4·alphaKr·ks_kn, kt_ks = 2·alphaKtw (exact). Unequal radii:
  YADE's k_B/k_S = 4·alphaKr·(πR_iR_j/A), a per-link factor πR_iR_j/A
  (= R_max/R_min ≥ 1 for ``area="min"``) on the equal-radius value: not one constant,
  so not exact (the preset uses the equal-radius value).
* **LAMMPS** ``bond_style bpm/rotational`` (``bond_coeff`` Kr Ks Kt Kb ...; source
  ``src/BPM/bond_bpm_rotational.cpp``, after Wang 2009 and Mora & Wang 2009): normal force
  Kr·(r − r₀), shear from the bond rotation with arms r/2 (the ``paper`` rule), bending
  torque Kb·θ_bend and twisting torque Kt·ψ_twist from the relative rotation of the two
  particles (opposite on the two). Per bond: k_N A/L = Kr, k_S A/L = Ks, k_B I/L = Kb,
  k_T J/L = Kt, so ks_kn = Ks/Kr, **kb_kn = (Kb/Kr)·4π/A, kt_ks = (Kt/Ks)·2π/A**. LAMMPS
  takes one set per bond type (``normalize`` divides Kr, Ks, not Kt, Kb, by r₀): exact
  for equal-length bonds (lattices) or one bond type per length; for a random packing's
  spread of L the LAMMPS springs are not ∝ 1/L and the mapping is not exact.
* **OOFEM** ``latticelinearelastic`` (``e``, ``a1`` shear, ``a2`` bending, ``a3`` torsion,
  a3 = a2 by default; older releases have one a2 for all three rotations) on ``lattice3d``
  elements: D = e·diag(1, a1, a1, a3, a2, a2) on the strains (Δ, θ)/L, times A for the
  forces and the facet's polar and principal second moments for the moments. So
  k_N = e, ks_kn = a1, **kb_kn = a2, kt_ks = a3/a1** — exact for the ratios; OOFEM's
  section is the Voronoi facet polygon (its own A, I_1 ≠ I_2, I_p) with the contact at the
  facet centroid, not a circle on the link: the mapping of A, I, J is not exact.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from micromacro.core.checks import MAX_MOMENT_RATIO
from micromacro.errors import InputError

if TYPE_CHECKING:  # NumPy loads in the functions: the CLI's parsers import the names above
    import numpy as np

__all__ = [
    "LINK_RULES",
    "FACET_RULES",
    "RULES",
    "NETWORKS",
    "check_network_rule",
    "AREA_RULES",
    "MOMENT_LAWS",
    "MAX_MOMENT_RATIO",
    "Arms",
    "link_arms",
    "link_areas",
    "stiffness_lengths",
    "check_rule",
    "moment_ratios",
    "ASYMMETRIC_STRESS",
]

#: the link rules and whether each is energy-based (symmetric stiffness)
LINK_RULES = {
    "paper": True,
    "gap": True,
    "yade-cpm": False,
    "yade-cpm-noratchet": False,
    "yade-cohfrict": False,
    "pfc-pbond": True,
}
#: the rules whose torque arms do not add up to the link length (t_i + t_j = R_i + R_j ≠ L):
#: their Love–Weber stress is not symmetric at equilibrium, so the two ``form``\ s of the
#: periodic shear terms give different shear rows of D_e (:class:`~micromacro.Homogenizer`)
ASYMMETRIC_STRESS = frozenset({"yade-cpm", "yade-cpm-noratchet"})
#: the rules of the tessellation networks (contact at the facet; :mod:`micromacro.core.laws`)
FACET_RULES = {"facet": True, "oofem-lattice": True}
#: every link rule, sphere and facet, and whether it is energy-based
RULES = LINK_RULES | FACET_RULES
AREA_RULES = ("min", "mean", "harmonic")
#: the link networks: links within a cutoff, or one per facet of a tessellation
NETWORKS = ("cutoff", "voronoi", "laguerre")


def check_network_rule(network: str, link_rule: str) -> None:
    """One-line InputError when ``link_rule`` does not fit the ``network`` kind."""
    if network != "cutoff" and link_rule not in FACET_RULES:
        raise InputError(
            f"link rule {link_rule!r} is a sphere rule (contact on the centre line, set by "
            f"the radii); the {network} network takes {' or '.join(FACET_RULES)}"
        )
    if network == "cutoff" and link_rule in FACET_RULES:
        raise InputError(
            f"link rule {link_rule!r} needs a tessellation network (network='voronoi' or "
            "'laguerre'): a cutoff network has no facets"
        )


def check_rule(link_rule: str = "paper", area: str = "min") -> tuple[str, str]:
    """Validate ``link_rule`` and ``area``; one-line InputError naming the allowed values."""
    if link_rule not in RULES:
        raise InputError(f"unknown link rule {link_rule!r}; allowed: {', '.join(RULES)}")
    if area not in AREA_RULES:
        raise InputError(f"unknown area rule {area!r}; allowed: {', '.join(AREA_RULES)}")
    if link_rule == "pfc-pbond" and area != "min":
        raise InputError(
            f"link rule 'pfc-pbond' has PFC's bond section pi*(pb_rmul*min(R_i, R_j))^2, not "
            f"the area rule {area!r}: use --area min (pb_rmul enters through the stiffnesses)"
        )
    return link_rule, area


def link_areas(area: str, r_i: np.ndarray, r_j: np.ndarray) -> np.ndarray:
    """(m,) cross-sections A of the links for the rule ``area`` (see the module docstring)."""
    import numpy as np

    check_rule("paper", area)
    if area == "min":
        r = np.minimum(r_i, r_j)
    elif area == "mean":
        r = 0.5 * (r_i + r_j)
    else:
        r = 2.0 * r_i * r_j / (r_i + r_j)
    return np.pi * r * r


def stiffness_lengths(
    link_rule: str, length: np.ndarray, r_i: np.ndarray, r_j: np.ndarray
) -> np.ndarray:
    """(m,) the length ℓ of the link stiffness k·A/ℓ: L, or R_i + R_j for ``pfc-pbond``."""
    import numpy as np

    if link_rule == "pfc-pbond":
        return np.asarray(r_i, float) + np.asarray(r_j, float)
    return np.asarray(length, float)


@dataclass(frozen=True)
class Arms:
    """Per-link β, kinematic arms b_i, b_j and torque arms t_i, t_j (each (m,))."""

    beta: np.ndarray
    b_i: np.ndarray
    b_j: np.ndarray
    t_i: np.ndarray
    t_j: np.ndarray
    energy_based: bool


def link_arms(link_rule: str, length: np.ndarray, r_i: np.ndarray, r_j: np.ndarray) -> Arms:
    """The :class:`Arms` of rule ``link_rule`` for links of these lengths and end radii."""
    import numpy as np

    check_rule(link_rule)
    if link_rule in FACET_RULES:
        raise InputError(f"link rule {link_rule!r} needs a tessellation network (facets)")
    length = np.asarray(length, float)
    half_gap = 0.5 * (length - r_i - r_j)
    a_i, a_j = r_i + half_gap, r_j + half_gap
    one = np.ones_like(length)
    scaled = (r_i + r_j) / length
    if link_rule == "paper":
        return Arms(one, 0.5 * length, 0.5 * length, 0.5 * length, 0.5 * length, True)
    if link_rule in ("gap", "pfc-pbond"):
        return Arms(one, a_i, a_j, a_i, a_j, True)
    if link_rule == "yade-cpm":
        return Arms(scaled, r_i, r_j, r_i, r_j, False)
    if link_rule == "yade-cpm-noratchet":
        return Arms(one, a_i, a_j, r_i, r_j, False)
    return Arms(scaled, r_i, r_j, a_i, a_j, False)  # yade-cohfrict


#: ``--moment-law`` presets: name -> its parameters (see the module docstring)
MOMENT_LAWS = {
    "none": "",
    "yade-cohfrict": "ALPHA_KR,ALPHA_KTW",
    "lammps-bpm": "KR,KS,KT,KB",
    "oofem-lattice": "A1,A2[,A3]",
}


def _law_numbers(spec: str) -> tuple[str, list[float]]:
    """Split ``NAME:X,Y,...`` into the name and its numbers; InputError if malformed."""
    import numpy as np

    name, _, rest = spec.partition(":")
    if name not in MOMENT_LAWS:
        allowed = ", ".join(f"{k}:{v}" if v else k for k, v in MOMENT_LAWS.items())
        raise InputError(f"unknown moment law {name!r}; allowed: {allowed}")
    try:
        values = [float(x) for x in rest.split(",")] if rest else []
    except ValueError as err:
        raise InputError(f"moment law {spec!r}: parameters must be numbers") from err
    need = {"none": (0,), "yade-cohfrict": (2,), "lammps-bpm": (4,), "oofem-lattice": (2, 3)}
    if len(values) not in need[name] or any(not np.isfinite(v) or v < 0 for v in values):
        raise InputError(f"moment law {name!r} takes {MOMENT_LAWS[name] or 'no'} parameters >= 0")
    return name, values


def moment_ratios(spec: str, ks_kn: float, area: float | None = None) -> dict[str, float]:
    """(kb_kn, kt_ks[, ks_kn]) of a ``--moment-law`` preset (module docstring, exact cases).

    ``ks_kn`` is the model's k_S/k_N (YADE's kr, ktw scale with ks); ``area`` the links'
    common cross-section A (needed by ``lammps-bpm``). Presets that fix k_S/k_N
    themselves (``lammps-bpm``: Ks/Kr, ``oofem-lattice``: a1) return it as ``ks_kn``.
    """
    import numpy as np

    name, v = _law_numbers(spec)
    if name == "none":
        return {"kb_kn": 0.0, "kt_ks": 0.0}
    if name == "yade-cohfrict":
        return {"kb_kn": 4.0 * v[0] * ks_kn, "kt_ks": 2.0 * v[1]}
    if name == "oofem-lattice":
        a3 = v[2] if len(v) == 3 else v[1]
        if v[0] <= 0:
            raise InputError("moment law 'oofem-lattice': a1 (k_S/k_N) must be > 0")
        return {"kb_kn": v[1], "kt_ks": a3 / v[0], "ks_kn": v[0]}
    kr, ks, kt, kb = v
    if area is None or kr <= 0 or ks <= 0:
        raise InputError(
            "moment law 'lammps-bpm' needs Kr, Ks > 0 and equal cross-sections (equal radii)"
        )
    return {
        "kb_kn": kb / kr * 4.0 * np.pi / area,
        "kt_ks": kt / ks * 2.0 * np.pi / area,
        "ks_kn": ks / kr,
    }
