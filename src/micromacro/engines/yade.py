"""YADE parameter blocks for a calibrated link model: CPM and CohFrict.

Each block is Python to paste into a YADE script, in two parts: ``material`` (before the
spheres are made, it defines ``mat``) and ``links`` (after the spheres exist: it sets up
``O.engines``, makes the links in one step and fixes them). The facts that hold for every
packing are written next to the numbers:

* CPM (``CpmMat``, ``Law2_ScGeom_CpmPhys_Cpm``): ``young`` is the link stiffness k_N, not
  the macroscopic E, and ``poisson`` is the stiffness ratio k_S/k_N, not the macroscopic ν
  (YADE makes kn = young·A/L0 and ks = poisson·kn with A = π·min(R_i, R_j)² and L0 the
  initial centre distance);
* a link is made for every pair with L ≤ f·(R_i + R_j) when
  ``Ig2_Sphere_Sphere_ScGeom(interactionDetectionFactor=f)`` and
  ``Bo1_Sphere_Aabb(aabbEnlargeFactor=f)`` are set in the first step; both are reset to 1
  after it, so that no link is added later (the links made persist);
* ``avoidGranularRatcheting`` selects the kinematics: for CPM True is micromacro's
  ``yade-cpm`` rule (YADE's default), False ``yade-cpm-noratchet``; for CohFrict True is
  ``yade-cohfrict``, False ``gap`` (:mod:`micromacro.engines.model`);
* CohFrict (``CohFrictMat``, ``Law2_ScGeom6D_CohFrictPhys_CohesionMoment``) computes its
  kn from the spheres' young and radii, ignoring L and any cross-section, so kn = k_N·A/L0,
  ks = k_S·A/L0 and ``unp`` (the initial penetration depth, so that the links start
  unloaded) are set on every interaction from Python after the first step.

The rule tables and the size of each effect are in ``docs/yade.md``.
"""

from __future__ import annotations

from micromacro._version import __version__
from micromacro.engines.model import YADE_RULES, EngineModel, engine_rule

__all__ = ["yade_blocks", "yade_text", "AREA_EXPRESSIONS"]

#: the cross-section of each area rule, as a Python expression of the radii r1, r2
AREA_EXPRESSIONS = {
    "min": "math.pi * min(r1, r2) ** 2",
    "mean": "math.pi * (0.5 * (r1 + r2)) ** 2",
    "harmonic": "math.pi * (2.0 * r1 * r2 / (r1 + r2)) ** 2",
}

_LAWS = {
    "yade-cpm": (
        "Ig2_Sphere_Sphere_ScGeom",
        "Ip2_CpmMat_CpmMat_CpmPhys()",
        "Law2_ScGeom_CpmPhys_Cpm()",
    ),
    "yade-cohfrict": (
        "Ig2_Sphere_Sphere_ScGeom6D",
        "Ip2_CohFrictMat_CohFrictMat_CohFrictPhys(setCohesionNow=True)",
        "Law2_ScGeom6D_CohFrictPhys_CohesionMoment()",
    ),
}


def _material(engine: str, model: EngineModel) -> str:
    """The ``mat = ...`` part: CPM's young = k_N, poisson = k_S/k_N; CohFrict's are unused."""
    if engine == "yade-cpm":
        return (
            "# young = k_N (a link stiffness, NOT the macroscopic E);\n"
            "# poisson = k_S/k_N (a stiffness ratio, NOT the macroscopic nu).\n"
            "# CPM makes kn = young*A/L0, ks = poisson*kn, A = pi*min(R_i, R_j)^2 on every link.\n"
            "# Add your strength parameters (sigmaT, epsCrackOnset, relDuctility, ...) and\n"
            "# density: they do not change the elastic constants.\n"
            f"mat = CpmMat(young={model.kn!r}, poisson={model.ks_kn!r})\n"
        )
    return (
        "# young, poisson do not set the links' kn, ks (they are set per interaction below);\n"
        "# add your cohesions, friction angle and density (no effect on the elastic constants).\n"
        "mat = CohFrictMat(young=1.0, poisson=1.0, isCohesive=True, momentRotationLaw=False,\n"
        "                  fragile=False, normalCohesion=1e30, shearCohesion=1e30)\n"
    )


def _links(engine: str, model: EngineModel, ratchet: bool) -> str:
    """Engines, the first step that makes the links, the reset of f, CohFrict's kn/ks/unp."""
    ig2, ip2, law2 = _LAWS[engine]
    f = model.rint_ratio
    text = (
        f"f = {f!r}  # links for L <= f*(R_i + R_j) in the first step only\n"
        "bo1 = Bo1_Sphere_Aabb(aabbEnlargeFactor=f)\n"
        f"ig2 = {ig2}(interactionDetectionFactor=f, avoidGranularRatcheting={ratchet})\n"
        "newton = NewtonIntegrator(damping=0.2)  # your damping, gravity, ...\n"
        "O.engines = [\n"
        "    ForceResetter(),\n"
        "    InsertionSortCollider([bo1]),\n"
        f"    InteractionLoop([ig2], [{ip2}], [{law2}]),\n"
        "    newton,\n"
        "]  # add your boundary engines, timestepper, ...\n"
        "newton.dead = True  # step 0 makes the links; nothing moves\n"
        "O.step()\n"
        "newton.dead = False\n"
        "bo1.aabbEnlargeFactor = 1.0  # no new links from now on\n"
        "ig2.interactionDetectionFactor = 1.0\n"
    )
    if engine == "yade-cohfrict":
        text += _cohfrict_links(model)
    return text


def _cohfrict_links(model: EngineModel) -> str:
    """CohFrict: kn = k_N·A/L0, ks = k_S·A/L0, unp = initial penetration, on every link."""
    return (
        "import math\n\n"
        f"K_N, K_S = {model.kn!r}, {model.ks!r}  # link stiffnesses k_N, k_S\n"
        "for i in O.interactions:\n"
        "    r1, r2 = O.bodies[i.id1].shape.radius, O.bodies[i.id2].shape.radius\n"
        "    L0 = r1 + r2 - i.geom.penetrationDepth  # initial centre distance\n"
        f"    A = {AREA_EXPRESSIONS[model.area]}  # area rule {model.area!r}\n"
        "    i.phys.kn = K_N * A / L0\n"
        "    i.phys.ks = K_S * A / L0\n"
        "    i.phys.unp = i.geom.penetrationDepth  # the link starts unloaded\n"
        "    i.phys.normalForce = Vector3(0, 0, 0)\n"
        "    i.phys.shearForce = Vector3(0, 0, 0)\n"
    )


def yade_blocks(engine: str, model: EngineModel) -> dict:
    """The parameter blocks of YADE law ``engine`` (``yade-cpm`` or ``yade-cohfrict``).

    Parameters
    ----------
    engine : str
        ``"yade-cpm"`` or ``"yade-cohfrict"``.
    model : EngineModel
        The calibrated link model.

    Returns
    -------
    dict
        ``material`` and ``links`` (the two Python parts, see the module docstring),
        ``params`` (the numbers by name), ``avoidGranularRatcheting`` and ``mismatch``
        (None, or why the engine does not run the model's rules).
    """
    ratchet, mismatch = engine_rule(engine, model)
    ratchet = True if ratchet is None else ratchet
    params: dict = {
        "interactionDetectionFactor": model.rint_ratio,
        "aabbEnlargeFactor": model.rint_ratio,
        "reset_factors_after_first_step": 1.0,
        "avoidGranularRatcheting": ratchet,
    }
    if engine == "yade-cpm":
        params |= {"CpmMat.young": model.kn, "CpmMat.poisson": model.ks_kn}
    else:
        params |= {
            "kn": f"{model.kn!r} * A / L0",
            "ks": f"{model.ks!r} * A / L0",
            "A": AREA_EXPRESSIONS[model.area],
            "unp": "i.geom.penetrationDepth after the first step",
        }
    return {
        "material": _material(engine, model),
        "links": _links(engine, model, ratchet),
        "params": params,
        "avoidGranularRatcheting": ratchet,
        "mismatch": mismatch,
    }


def yade_text(engine: str, model: EngineModel, header: list[str]) -> str:
    """The whole block to paste: a comment header (the record), material, spheres, links."""
    blocks = yade_blocks(engine, model)
    law = "CPM" if engine == "yade-cpm" else "CohFrict"
    lines = [f"# micromacro {__version__}: YADE {law} parameters ({engine})"]
    lines += [f"# {h}" for h in header]
    if blocks["mismatch"]:
        lines.append(f"# WARNING: {blocks['mismatch']}")
    lines.append(
        f"# avoidGranularRatcheting={blocks['avoidGranularRatcheting']} runs micromacro's "
        f"{_rule_name(engine, blocks['avoidGranularRatcheting'])!r} rule"
    )
    body = (
        blocks["material"]
        + "\n# ... O.periodic = True, the cell and your spheres (material=mat) go here ...\n\n"
        + blocks["links"]
    )
    return "\n".join(lines) + "\n" + body


def _rule_name(engine: str, ratchet: bool) -> str:
    return YADE_RULES[engine][ratchet]
