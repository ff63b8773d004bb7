"""PFC's linear parallel bond: the rule ``pfc-pbond`` against PFC's own formulas, by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from micromacro import homogenize, links
from micromacro.cli import main
from micromacro.core.assembly import assemble
from micromacro.core.link_systems import moment_units
from micromacro.core.packing import Packing
from micromacro.engines import EngineModel, engine_parameters
from micromacro.errors import InputError
from tests.test_engines import POLY, _calibration

# two balls along x, in a cube of edge 10: R1 = 1, R2 = 0.5, L = 1.6 (gap 0.1)
R1, R2, L = 1.0, 0.5, 1.6
# PFC's parameters: pb_rmul, pb_emod (E-bar*), pb_kratio (kappa-bar*)
LAM, EMOD, KRATIO = 0.8, 10.0, 2.5


def _pfc_stiffness() -> np.ndarray:
    """The 12×12 stiffness of the bond in PFC's formulas, written out for a bond along x.

    R̄ = λ̄ min R = 0.4, Ā = πR̄², Ī = πR̄⁴/4, J̄ = 2Ī; k̄n = Ē*/(R1 + R2), k̄s = k̄n/κ̄*.
    Contact at the gap centre x_c = x1 + (R1 + g/2) e_x: arms a1 = 1.05, a2 = −0.55 along x.
    Relative displacement at x_c (DOFs u1, φ1, u2, φ2):
    δx = u2x − u1x;  δy = u2y − u1y − 0.55 φ2z − 1.05 φ1z;  δz = u2z − u1z + 0.55 φ2y + 1.05 φ1y.
    Energy ½[k̄nĀ δx² + k̄sĀ(δy² + δz²) + k̄sJ̄ θx² + k̄nĪ(θy² + θz²)], θ = φ2 − φ1.
    """
    rb = LAM * min(R1, R2)
    A, I = math.pi * rb**2, math.pi * rb**4 / 4.0
    J = 2.0 * I
    kn = EMOD / (R1 + R2)
    ks = kn / KRATIO
    rows = np.zeros((6, 12))  # δx δy δz θx θy θz
    rows[0, [0, 6]] = -1.0, 1.0
    rows[1, [1, 7, 11, 5]] = -1.0, 1.0, -0.55, -1.05
    rows[2, [2, 8, 10, 4]] = -1.0, 1.0, 0.55, 1.05
    for k in range(3):
        rows[3 + k, [3 + k, 9 + k]] = -1.0, 1.0
    W = np.diag([kn * A, ks * A, ks * A, ks * J, kn * I, kn * I])
    return rows.T @ W @ rows


def _micromacro_stiffness() -> np.ndarray:
    p = Packing(np.array([[4.0, 5.0, 5.0], [4.0 + L, 5.0, 5.0]]), 10.0, radii=[R1, R2])
    net = links(p, 1.1, link_rule="pfc-pbond")
    assert net.count == 1
    params = engine_parameters("pfc-pbond", _model(), warn=False).params
    kn = params["pb_emod"] * LAM**2  # k_N = Ē* λ̄²
    ks = kn / params["pb_kratio"]
    kb_kn = kt_ks = LAM**2
    K = assemble(net, kn, ks).K_uu.toarray()
    M_B, M_T = moment_units(net)
    return K + kb_kn * kn * M_B.toarray() + kt_ks * ks * M_T.toarray()


def _model(**kw) -> EngineModel:
    base = dict(kn=EMOD * LAM**2, ks=EMOD * LAM**2 / KRATIO, rint_ratio=1.1,
                link_rule="pfc-pbond", kb_kn=LAM**2, kt_ks=LAM**2)  # fmt: skip
    return EngineModel(**(base | kw))


def test_two_balls_match_pfc_formulas():
    K_pfc = _pfc_stiffness()
    K = _micromacro_stiffness()
    assert np.abs(K - K_pfc).max() < 1e-13 * np.abs(K_pfc).max()
    assert K[0, 0] == pytest.approx(EMOD / 1.5 * math.pi * 0.16, rel=1e-14)  # k̄n Ā by hand


def test_parameters_in_pfc_terms():
    out = engine_parameters("pfc-pbond", _model(), warn=False)
    p = out.params
    assert (p["pb_rmul"], p["pb_emod"], p["pb_kratio"]) == pytest.approx((LAM, EMOD, KRATIO))
    assert out.mismatch is None and "pb_emod   = 10" in out.text and "not run" in out.text
    # the advice names the option to change: the rule was given with --engine pfc-pbond too
    gap = engine_parameters("pfc-pbond", _model(link_rule="gap"), warn=False).mismatch
    assert gap and "--link-rule pfc-pbond" in gap
    assert engine_parameters("pfc-pbond", _model(kt_ks=0.1), warn=False).mismatch


def test_rule_uses_pfc_length_not_L():
    p = Packing(np.array([[4.0, 5.0, 5.0], [4.0 + L, 5.0, 5.0]]), 10.0, radii=[R1, R2])
    net = links(p, 1.1, link_rule="pfc-pbond")
    assert net.stiffness_length[0] == R1 + R2 and net.stiffness_factor[0] == net.area[0] / 1.5
    gap = links(p, 1.1, link_rule="gap")
    assert gap.stiffness_length[0] == gap.length[0] == pytest.approx(L, rel=1e-15)
    # the same kinematics as gap, stiffness scaled by L/(R1 + R2)
    K_g = assemble(gap, 1.0, 0.3).K_uu.toarray()
    K_p = assemble(net, 1.0, 0.3).K_uu.toarray()
    assert np.allclose(K_p, K_g * gap.length[0] / (R1 + R2), rtol=1e-14, atol=0)
    with pytest.raises(InputError, match="--area min"):
        links(p, 1.1, link_rule="pfc-pbond", area="mean")


def test_pfc_rule_homogenizes():
    from micromacro import read_packing

    net = links(read_packing(POLY), 1.3, link_rule="pfc-pbond")
    res = homogenize(net, kn=1.0, ks=0.3, kb_kn=0.64, kt_ks=0.64)
    assert res.asymmetry < 1e-12 and 0 < res.E_mean


def test_cli_calibrate_pfc(monkeypatch, capsys):
    import micromacro.calibration as cal_mod

    seen = {}

    def fake(*a, **k):
        seen.update(k)
        reach = {"kb_kn": k["kb_kn"], "kt_ks": k["kt_ks"]}
        return _calibration(link_rule=k["link_rule"], reachable=reach, timings={"total": 1})

    monkeypatch.setattr(cal_mod, "calibrate", fake)
    monkeypatch.setattr("micromacro.cli.calibrate.summary_text", lambda cal: "summary")
    args = [
        "calibrate",
        "--E",
        "30e9",
        "--nu",
        "0.2",
        "--rint-ratio",
        "1.5",
        "--psd",
        "uniform:0.3",
    ]
    assert main([*args, "--engine", "pfc-pbond", "--pb-rmul", "0.8"]) == 0
    out = capsys.readouterr().out
    assert seen["link_rule"] == "pfc-pbond" and seen["area"] == "min"
    assert seen["kb_kn"] == seen["kt_ks"] == pytest.approx(0.64)
    assert f"pb_emod   = {2.1e10 / 0.64:.10g}" in out and "pb_kratio = 5.25" in out
    assert main([*args, "--pb-rmul", "0.8"]) == 2  # without --engine pfc-pbond
    assert main([*args, "--engine", "pfc-pbond", "--pb-rmul", "0.8", "--kb-kn", "1"]) == 2
    assert main([*args, "--engine", "pfc-pbond", "--pb-rmul", "-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(e.startswith("micromacro: error: ") for e in err)


@pytest.mark.parametrize("rule", ["paper", "gap", "pfc-pbond"])
def test_theory_is_the_isotropic_affine_bound_of_the_rule(rule):
    """Eq. 16-17 is the isotropic part of the affine bound of an energy-based rule, with
    Σ A L²/ℓ for the stiffness k·A/ℓ: pfc-pbond's theory line used Σ A L before (E 2.06
    against the affine 2.52, below the numerical D_e's 2.42)."""
    from micromacro.io import read_packing

    res = homogenize(links(read_packing(POLY), 1.6, link_rule=rule), 1.0, 0.2)
    assert res.theory["E"] == pytest.approx(res.affine["E"], rel=1e-12)
    assert res.theory["nu"] == pytest.approx(res.affine["nu"], rel=1e-12)
    assert res.theory["E"] > res.E_mean
