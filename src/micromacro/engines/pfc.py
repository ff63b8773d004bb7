r"""PFC's linear parallel bond (Itasca ``linearpbond``) for a calibrated link model.

Derived from Itasca's documentation and Potyondy & Cundall (2004); PFC does not run here,
so this mapping is not re-measured in the engine (it is checked against PFC's own
formulas on two particles in ``tests/test_pfc.py``). A parallel bond between balls of
radii R_1, R_2 has

.. math::

    \bar R = \bar\lambda \min(R_1, R_2), \quad \bar A = \pi \bar R^2, \quad
    \bar I = \pi \bar R^4/4, \quad \bar J = 2\bar I, \quad
    \bar k_n = \frac{\bar E^*}{R_1 + R_2}, \quad \bar k_s = \frac{\bar k_n}{\bar\kappa^*},

force increments k̄n Ā Δδ_n, k̄s Ā Δδ_s at the centre of the gap, moments k̄n Ī Δθ_b
(bending) and k̄s J̄ Δθ_t (twist). micromacro's rule ``pfc-pbond``
(:mod:`micromacro.core.rules`) has the gap-centre kinematics, A = π min(R)² and the
stiffness k·A/(R_1 + R_2), so with λ̄ (``pb_rmul``)

* k_N A/(R_1+R_2) = k̄n Ā  ⇔  **Ē* = k_N/λ̄²** (``pb_emod``), **κ̄* = k_N/k_S**
  (``pb_kratio``); pb_kn = k_N/(λ̄²(R_1+R_2)), pb_ks = pb_kn·k_S/k_N per bond;
* k_B (I/(R_1+R_2)) = k̄n Ī with I = A²/(4π)  ⇔  **kb_kn = λ̄²**, and likewise
  **kt_ks = λ̄²** (J = 2I, J̄ = 2Ī): the bond's moments are part of the model, so a
  calibration for PFC holds kb_kn = kt_ks = λ̄² (``calibrate --engine pfc-pbond
  --pb-rmul λ̄``).

PFC's linear (contact) part in parallel acts only where balls touch or overlap and never
in tension; the linearised bonded model here is the bond alone (set the linear part's
``emod`` to 0, or keep the packing's balls apart, for the elastic constants to be these).
"""

from __future__ import annotations

import math

from micromacro.engines.model import EngineModel
from micromacro.errors import InputError

__all__ = ["pb_moments", "pfc_blocks", "pfc_text"]


def pb_moments(pb_rmul: float) -> dict[str, float]:
    """The moment ratios kb_kn = kt_ks = λ̄² of PFC's bond (module docstring)."""
    try:
        lam = float(pb_rmul)
    except (TypeError, ValueError) as err:
        raise InputError(f"--pb-rmul must be a number > 0, got {pb_rmul!r}") from err
    if not (math.isfinite(lam) and lam > 0):
        raise InputError(f"--pb-rmul (PFC's bond radius multiplier) must be > 0, got {pb_rmul}")
    return {"kb_kn": lam * lam, "kt_ks": lam * lam}


def _mismatch(model: EngineModel) -> str | None:
    """Why ``model`` is not PFC's parallel bond, or None."""
    if model.link_rule != "pfc-pbond":
        return (
            f"PFC's parallel bond is the link rule 'pfc-pbond', not {model.link_rule!r}: these "
            "numbers are for a different model; calibrate with --link-rule pfc-pbond (what "
            "--engine pfc-pbond implies when no --link-rule is given)"
        )
    if model.kb_kn <= 0 or not math.isclose(model.kb_kn, model.kt_ks, rel_tol=1e-12):
        return (
            f"PFC's bond has kb_kn = kt_ks = pb_rmul^2, not {model.kb_kn:g}, {model.kt_ks:g}: "
            "calibrate with --pb-rmul"
        )
    return None


def pfc_blocks(model: EngineModel) -> dict:
    """PFC's parameters of ``model``: ``params`` (pb_rmul, pb_emod, pb_kratio and the
    per-bond pb_kn·(R_1 + R_2)), ``mismatch`` (None, or why PFC does not run the model)."""
    if model.kn <= 0 or model.ks <= 0:
        raise InputError("PFC's parallel bond needs k_N > 0 and k_S > 0 (pb_kratio = k_N/k_S)")
    mismatch = _mismatch(model)
    lam = math.sqrt(model.kb_kn) if model.kb_kn > 0 else 1.0
    emod = model.kn / (lam * lam)
    params = {
        "pb_rmul": lam,
        "pb_emod": emod,
        "pb_kratio": model.kn / model.ks,
        "pb_kn": f"{emod!r} / (R1 + R2)",
        "pb_ks": f"{emod * model.ks / model.kn!r} / (R1 + R2)",
    }
    return {"params": params, "mismatch": mismatch}


def pfc_text(model: EngineModel, header: list[str]) -> str:
    """What ``calibrate --engine pfc-pbond`` prints: the record and PFC's parameters."""
    blocks = pfc_blocks(model)
    p = blocks["params"]
    lines = ["PFC linear parallel bond (linearpbond; derived from Itasca's documentation, not run)"]
    lines += header
    if blocks["mismatch"]:
        lines.append(f"WARNING: {blocks['mismatch']}")
    lines += [
        f"pb_rmul   = {p['pb_rmul']:.10g}   (bond radius = pb_rmul * min(R1, R2))",
        f"pb_emod   = {p['pb_emod']:.10g}   (E-bar*; pb_kn = pb_emod / (R1 + R2))",
        f"pb_kratio = {p['pb_kratio']:.10g}   (kappa-bar*; pb_ks = pb_kn / pb_kratio)",
        f"per bond: pb_kn = {p['pb_kn']}, pb_ks = {p['pb_ks']} (stress per length)",
        "moments: bending pb_kn*I-bar, twist pb_ks*J-bar (PFC's own; the calibration holds "
        "kb_kn = kt_ks = pb_rmul^2)",
        "linear part: emod 0 (or balls apart): the bond alone is the calibrated model",
    ]
    return "\n".join(lines) + "\n"
