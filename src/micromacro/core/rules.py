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
=======================  =================  ============  ============  ==============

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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from micromacro.errors import InputError

__all__ = ["LINK_RULES", "AREA_RULES", "Arms", "link_arms", "link_areas", "check_rule"]

#: the link rules and whether each is energy-based (symmetric stiffness)
LINK_RULES = {
    "paper": True,
    "gap": True,
    "yade-cpm": False,
    "yade-cpm-noratchet": False,
    "yade-cohfrict": False,
}
AREA_RULES = ("min", "mean", "harmonic")


def check_rule(link_rule: str = "paper", area: str = "min") -> tuple[str, str]:
    """Validate ``link_rule`` and ``area``; one-line InputError naming the allowed values."""
    if link_rule not in LINK_RULES:
        raise InputError(f"unknown link rule {link_rule!r}; allowed: {', '.join(LINK_RULES)}")
    if area not in AREA_RULES:
        raise InputError(f"unknown area rule {area!r}; allowed: {', '.join(AREA_RULES)}")
    return link_rule, area


def link_areas(area: str, r_i: np.ndarray, r_j: np.ndarray) -> np.ndarray:
    """(m,) cross-sections A of the links for the rule ``area`` (see the module docstring)."""
    check_rule("paper", area)
    if area == "min":
        r = np.minimum(r_i, r_j)
    elif area == "mean":
        r = 0.5 * (r_i + r_j)
    else:
        r = 2.0 * r_i * r_j / (r_i + r_j)
    return np.pi * r * r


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
    check_rule(link_rule)
    length = np.asarray(length, float)
    half_gap = 0.5 * (length - r_i - r_j)
    a_i, a_j = r_i + half_gap, r_j + half_gap
    one = np.ones_like(length)
    scaled = (r_i + r_j) / length
    if link_rule == "paper":
        return Arms(one, 0.5 * length, 0.5 * length, 0.5 * length, 0.5 * length, True)
    if link_rule == "gap":
        return Arms(one, a_i, a_j, a_i, a_j, True)
    if link_rule == "yade-cpm":
        return Arms(scaled, r_i, r_j, r_i, r_j, False)
    if link_rule == "yade-cpm-noratchet":
        return Arms(one, a_i, a_j, r_i, r_j, False)
    return Arms(scaled, r_i, r_j, a_i, a_j, False)  # yade-cohfrict
