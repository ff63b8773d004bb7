"""Calibration (issue 5): round trip, agreement with eq. 16 at large R_int, the paper's
finding at R_int/R = 1.05, out-of-range targets, study source, map, CLI.

Small packings (N = 300, cached once per session) keep the whole file well under a minute.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from micromacro.calibration import (
    CalibrationWarning,
    analytic_inverse,
    calibrate,
    calibration_map,
    calibration_map_from_study,
    get_packing,
    plot_calibration_map,
)
from micromacro.cli import main
from micromacro.core.homogenization import homogenize
from micromacro.core.network import links
from micromacro.errors import InputError
from micromacro.generate.compaction import pack

N = 300  # R_int/R = 3 needs 4·R_int < C, i.e. N >= 270 at phi = 0.645
#: stated tolerance of the calibrated alpha against the analytical inverse of eq. 16 at R_int/R >= 3
ALPHA_RTOL_LARGE_RINT = 0.02


@pytest.fixture(scope="session")
def cache(tmp_path_factory):
    d = tmp_path_factory.mktemp("packings")
    for s in range(3):
        get_packing(N, s, d)
    return d


def _theory_study(path, rints=(1.3, 2.0), seeds=(0, 1, 2), bump=False):
    """A synthetic study folder whose relation is eq. 16-17 (plus a small seed offset)."""
    alphas = [0.0, *np.logspace(-2, 2, 17), math.inf]
    rows = []
    for r in rints:
        for s in seeds:
            pref = 2.0 * r**3 * (1 + 0.01 * s)
            for a in alphas:
                if math.isinf(a):
                    nu, E, Et, units = -1.0, 0.0, 0.0, "k_S"
                else:
                    nu = (1 - a) / (4 + a) + 0.002 * s
                    if bump and 0.5 < a < 2:
                        nu += 0.2
                    E = Et = pref * (2 + 3 * a) / (4 + a)
                    units = "k_N"
                rows.append(
                    {
                        "N": 1000,
                        "seed": s,
                        "packing_fraction": 0.64,
                        "rint_ratio": r,
                        "ks_kn": a,
                        "E_mean": E,
                        "nu_mean": nu,
                        "G_mean": np.nan,
                        "E_theory": Et,
                        "nu_theory": (1 - a) / (4 + a) if math.isfinite(a) else -1.0,
                        "links_per_particle": 5.0,
                        "status": "ok",
                        "units": units,
                    }
                )
    path.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(path / "results.csv", index=False)
    return path


# ---------------------------------------------------------------------------
# numerics
# ---------------------------------------------------------------------------


def test_round_trip_recovers_kn_ks(cache):
    kn0, ks0 = 2.0e9, 0.6e9
    vals = []
    for s in (0, 1):
        p = get_packing(N, s, cache)
        res = homogenize(links(p, 1.6), kn=kn0, ks=ks0, positions=p.positions)
        vals.append((res.E_mean, res.nu_mean))
    E, nu = np.mean(vals, axis=0)
    cal = calibrate(E, nu, 1.6, n=N, seeds=2, verify_seeds=1, cache=cache, progress=False)
    assert cal.seeds == [0, 1] and cal.verified["seeds"] == [2]
    # within the stated uncertainty (std over packings), and to < 1 %
    assert abs(cal.kn - kn0) <= cal.kn_std, (cal.kn, kn0, cal.kn_std)
    assert abs(cal.ks - ks0) <= cal.ks_std, (cal.ks, ks0, cal.ks_std)
    assert abs(cal.kn / kn0 - 1) < 0.01 and abs(cal.ks / ks0 - 1) < 0.01
    for p in cal.per_packing:  # the root finder hit the target on each packing
        assert abs(p["nu_at_root"] - nu) < 1e-5
    # verification on a fresh packing reaches the targets within the spread of a cell
    assert abs(cal.verified["E_mean"] / E - 1) < 0.03
    assert abs(cal.verified["nu_mean"] - nu) < 0.01


def test_large_rint_agrees_with_eq16(cache):
    nu = 0.2
    cal = calibrate(
        1.0,
        nu,
        3.0,
        n=N,
        seeds=1,
        verify_seeds=0,
        grid=(0.0, 0.1, 1.0),
        xtol=1e-4,
        cache=cache,
        progress=False,
    )
    a_th = (1 - 4 * nu) / (1 + nu)
    assert cal.analytic["ks_kn"] == pytest.approx(a_th)
    assert abs(cal.ks_kn / a_th - 1) < ALPHA_RTOL_LARGE_RINT, (cal.ks_kn, a_th)
    assert abs(cal.kn / cal.analytic["kn"] - 1) < ALPHA_RTOL_LARGE_RINT


def test_small_rint_alpha_above_eq16(cache):
    # the paper: at R_int/R < 1.3 the theory underestimates nu, so a larger k_S/k_N is needed,
    # and overestimates E, so a larger k_N is needed
    nu = 0.2
    cal = calibrate(1.0, nu, 1.05, n=N, seeds=2, verify_seeds=0, cache=cache, progress=False)
    a_th = (1 - 4 * nu) / (1 + nu)
    assert cal.ks_kn > 1.1 * a_th, (cal.ks_kn, a_th)
    assert cal.kn > 1.1 * cal.analytic["kn"]
    assert cal.reachable["nu_max"] > 0.29  # clearly above 1/4 (paper: up to 0.343)


def test_nu_above_reach_gives_range(cache):
    with pytest.raises(
        InputError, match=r"out of reach at R_int/R = 3.*reachable range -1 < nu <= 0\.2[45]"
    ):
        calibrate(1.0, 0.3, 3.0, n=N, seeds=1, verify_seeds=0, cache=cache, progress=False)
    # above 1/4 but reachable at 1.05; eq. 16 has no solution there
    cal = calibrate(1.0, 0.27, 1.05, n=N, seeds=1, verify_seeds=0, cache=cache, progress=False)
    assert cal.analytic["kn"] is None and cal.ks_kn > 0


@pytest.mark.parametrize(
    "E, nu, match",
    [
        (1.0, -1.0, "out of reach.*-1 < nu"),
        (1.0, -1.5, "out of reach"),
        (1.0, 0.5, "nu < 1/2"),
        (0.0, 0.2, "E must be > 0"),
        (-3e9, 0.2, "E must be > 0"),
        (float("nan"), 0.2, "E must be a finite"),
        # beyond homogenize's stiffness range: refused before any work (E = 1e300 failed
        # in the verification after the calibration, 1e-300 gave kn_std = 0 by underflow)
        (1e300, 0.2, r"E = 1e\+300 is outside 1e-90 … 1e\+90: give it in another unit"),
        (1e-300, 0.2, r"E = 1e-300 is outside 1e-90"),
        (5e-324, 0.2, r"E = 4\.94066e-324 is outside"),
    ],
)
def test_bad_targets(tmp_path, E, nu, match):
    with pytest.raises(InputError, match=match):
        calibrate(E, nu, 1.6, n=N, seeds=1, cache=tmp_path / "c", progress=False)
    assert not (tmp_path / "c").exists()  # rejected before any work


def test_bad_setup(cache):
    with pytest.raises(InputError, match="too small for psd 'fuller:1,10'"):
        calibrate(1.0, 0.2, 5.0, n=N, seeds=1, psd="fuller:1,10", cache=cache, progress=False)
    with pytest.raises(InputError, match="fresh packings"):
        calibrate(1.0, 0.2, 1.6, n=N, seeds=2, verify_seeds=[1], cache=cache, progress=False)
    with pytest.raises(InputError, match="rint_ratio"):
        calibrate(1.0, 0.2, 0.9, n=N, seeds=1, cache=cache, progress=False)


# ---------------------------------------------------------------------------
# study source
# ---------------------------------------------------------------------------


def test_a_root_far_below_the_first_stored_ratio_warns(tmp_path):
    """Between k_S = 0 and the first stored k_S/k_N (0.01 here) the deviation is linear in
    α: a root half a decade below 0.01 is as coarse as a wide bracket, which warned; this
    did not (the audit's 0, 0.2, 1, 5: 0.0500 for 0.0474)."""
    import warnings

    src = _theory_study(tmp_path / "study", seeds=(0,))
    with pytest.warns(CalibrationWarning, match="coarse around nu = 0.2496"):
        calibrate(30e9, 0.2496, 2.0, source=src, verify_seeds=0, progress=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CalibrationWarning)
        calibrate(30e9, 0.2, 2.0, source=src, verify_seeds=0, progress=False)


def test_from_study_interpolates(tmp_path):
    src = _theory_study(tmp_path / "study")
    cal = calibrate(30e9, 0.1, 2.0, source=src, verify_seeds=0, progress=False)
    assert cal.method == "study" and cal.N == 1000 and cal.seeds == [0, 1, 2]
    # per seed: nu = eq. 16 + 0.002 s, so alpha solves (1-a)/(4+a) = 0.1 - 0.002 s
    for p in cal.per_packing:
        t = 0.1 - 0.002 * p["seed"]
        assert p["ks_kn"] == pytest.approx((1 - 4 * t) / (1 + t), rel=2e-3)
        assert p["kn"] == pytest.approx(
            30e9 / (2.0 * 8 * (1 + 0.01 * p["seed"]) * (2 + 3 * p["ks_kn"]) / (4 + p["ks_kn"])),
            rel=2e-3,
        )
    assert cal.ks_kn_std > 0 and cal.kn_std > 0
    # the record names the study's k_S/k_N values, not the on-demand grid it did not use
    stored = [0.0, *np.logspace(-2, 2, 17)]
    assert cal.tolerance["grid"] == pytest.approx(stored, rel=1e-12)
    assert "interpolated study" in cal.tolerance["root_finder"]
    # the analytic answer uses the study's mean prefactor
    assert cal.analytic["prefactor"] == pytest.approx(16.0 * 1.01, rel=1e-9)


def test_from_real_study_matches_on_demand(cache, tmp_path):
    # a stored relation with 2 values per decade, computed on the same packings as the
    # on-demand calibration: the interpolated answer must agree to well below the spread
    alphas = [0.0, 0.01, 0.0316, 0.1, 0.316, 1.0, 10.0]
    rows = []
    for s in (0, 1):
        p = get_packing(N, s, cache)
        net = links(p, 1.05)
        for a in alphas:
            res = homogenize(net, kn=1.0, ks=a, positions=p.positions)
            rows.append(
                {
                    "N": N,
                    "seed": s,
                    "packing_fraction": p.packing_fraction,
                    "rint_ratio": 1.05,
                    "ks_kn": a,
                    "E_mean": res.E_mean,
                    "nu_mean": res.nu_mean,
                    "E_theory": res.theory["E"],
                    "nu_theory": res.theory["nu"],
                    "status": "ok",
                }
            )
    (tmp_path / "s").mkdir()
    pd.DataFrame(rows).to_csv(tmp_path / "s" / "results.csv", index=False)
    stored = calibrate(1.0, 0.2, 1.05, source=tmp_path / "s", verify_seeds=0, progress=False)
    direct = calibrate(
        1.0,
        0.2,
        1.05,
        n=N,
        seeds=2,
        verify_seeds=0,
        grid=(0.0, 0.1, 1.0),
        xtol=1e-5,
        cache=cache,
        progress=False,
    )
    for a, b in zip(stored.per_packing, direct.per_packing):
        assert a["seed"] == b["seed"]
        assert a["ks_kn"] == pytest.approx(b["ks_kn"], rel=0.01)
        assert a["kn"] == pytest.approx(b["kn"], rel=0.005)
    assert abs(stored.ks_kn - direct.ks_kn) < direct.ks_kn_std


def test_from_study_errors(tmp_path):
    src = _theory_study(tmp_path / "study")
    with pytest.raises(InputError, match=r"outside the range studied.*1\.3 … 2"):
        calibrate(30e9, 0.2, 5.0, source=src, verify_seeds=0, progress=False)
    with pytest.raises(InputError, match="was not studied"):
        calibrate(30e9, 0.2, 1.6, source=src, verify_seeds=0, progress=False)
    with pytest.raises(InputError, match=r"reachable range -1 < nu <= 0\.25"):
        calibrate(30e9, 0.3, 2.0, source=src, verify_seeds=0, progress=False)
    with pytest.raises(InputError, match=r"smallest value stored; reachable range -0\.95"):
        calibrate(30e9, -0.99, 2.0, source=src, verify_seeds=0, progress=False)
    with pytest.raises(InputError, match="no results.csv"):
        calibrate(30e9, 0.2, 2.0, source=tmp_path / "nothing", verify_seeds=0, progress=False)


def test_target_within_the_slack_above_nu_at_ks_zero_is_ks_zero(tmp_path):
    # nu(k_S = 0) = 0.25 on seed 0 of the synthetic study; a target above it by less than
    # the 1e-12 accepted passed the ceiling check and then found no bracket (IndexError);
    # its root is k_S = 0, as for the target 0.25 itself
    src = _theory_study(tmp_path / "study", rints=(2.0,))
    for nu in (0.25, 0.25 + 5e-13):
        cal = calibrate(1.0, nu, 2.0, source=src, verify_seeds=0, progress=False)
        first = cal.per_packing[0]
        assert first["seed"] == 0 and first["ks_kn"] == 0.0 and first["ks"] == 0.0
        assert first["nu_at_root"] == 0.25
        assert all(p["ks_kn"] > 0 for p in cal.per_packing[1:])  # nu(0) = 0.252, 0.254
    with pytest.raises(InputError, match="out of reach"):
        calibrate(1.0, 0.25 + 1e-11, 2.0, source=src, verify_seeds=0, progress=False)


def test_out_of_reach_message_tells_target_and_limit_apart(tmp_path):
    # nu = -0.9999999999 below nu(1e8) = -0.99999999... was 'nu = -1 is out of reach ...
    # reachable range -1.0000 <= nu'
    src = _theory_study(tmp_path / "study", rints=(2.0,))
    with pytest.raises(
        InputError, match=r"nu = -0\.9519231 is out of reach.* -0\.95192308 <= nu <= 0\.2500"
    ):
        calibrate(1.0, -0.9519231, 2.0, source=src, verify_seeds=0, progress=False)
    with pytest.raises(
        InputError, match=r"nu = 0\.2500001 is out of reach.*nu\(k_S = 0\) = 0\.2500000;"
    ):
        calibrate(1.0, 0.2500001, 2.0, source=src, verify_seeds=0, progress=False)


def test_non_monotone_relation_warns(tmp_path):
    src = _theory_study(tmp_path / "study", bump=True)
    with pytest.warns(CalibrationWarning, match="not monotonically decreasing"):
        cal = calibrate(1.0, -0.5, 2.0, source=src, verify_seeds=0, progress=False)  # crossed once
    assert cal.ks_kn > 2
    with pytest.raises(InputError, match="several k_S/k_N"), warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)
        calibrate(1.0, 0.2, 2.0, source=src, verify_seeds=0, progress=False)


def test_analytic_inverse_matches_eq16_17():
    a = analytic_inverse(2.0, 0.1, prefactor=3.0)
    alpha = a["ks_kn"]
    assert (1 - alpha) / (4 + alpha) == pytest.approx(0.1)
    assert a["kn"] * 3.0 * (2 + 3 * alpha) / (4 + alpha) == pytest.approx(2.0)
    assert analytic_inverse(1.0, 0.3, 3.0)["kn"] is None


# ---------------------------------------------------------------------------
# map and CLI
# ---------------------------------------------------------------------------


@pytest.mark.slow  # 10 s (issue 27.5)
def test_calibration_map_and_figure(cache, tmp_path):
    df = calibration_map(
        [1.05, 1.6], n=N, seeds=2, alphas=[0, 0.1, 1, 10, "inf"], cache=cache, progress=False
    )
    assert len(df) == 10 and set(df["n_packings"]) == {2}
    for _, g in df.groupby("rint_ratio"):
        g = g.sort_values("ks_kn")
        assert np.all(np.diff(g["nu_mean"]) < 0)  # monotone, as in the paper
        assert g["nu_mean"].iloc[-1] == pytest.approx(-1.0)
        fin = g[np.isfinite(g["ks_kn"])]
        assert np.all(np.isfinite(fin["nu_ci95"])) and np.all(fin["E_kn_ci95"] > 0)
        assert np.all(np.diff(fin["E_kn_mean"]) > 0)
    nu0 = df[(df["ks_kn"] == 0)].set_index("rint_ratio")["nu_mean"]
    assert nu0[1.05] > nu0[1.6] + 0.04  # larger nu at small R_int
    files = plot_calibration_map(df, tmp_path / "fig" / "map")
    assert [f.rsplit(".", 1)[1] for f in files] == ["png", "pdf"]
    heads = [open(f, "rb").read(8) for f in files]
    assert heads[0].startswith(b"\x89PNG") and heads[1].startswith(b"%PDF")


def test_cli_json_keys(cache, tmp_path, capsys):
    out = tmp_path / "cal.json"
    rc = main(
        [
            "calibrate",
            "--E",
            "30e9",
            "--nu",
            "0.2",
            "--rint-ratio",
            "1.05",
            "--n",
            str(N),
            "--seeds",
            "2",
            "--verify-seeds",
            "1",
            "--cache",
            str(cache),
            "--json",
            str(out),
            "--quiet",
        ]
    )
    assert rc == 0 and capsys.readouterr().out == ""
    d = json.loads(out.read_text())
    for k in ("kn", "ks", "ks_kn", "kn_std", "ks_std"):
        assert isinstance(d[k], float) and d[k] > 0, k
    for k in ("E_mean", "E_std", "nu_mean", "nu_std"):
        assert k in d["verified"]
    assert (
        isinstance(d["verified"]["E_mean"], float) and d["verified"]["E_std"] is None
    )  # one fresh packing
    # one fresh N = 300 cell: its E differs from the ensemble's by about its own anisotropy
    # (ΔE/E ≈ 4 % here), so allow 8 %; a wrong calibration is off by far more
    assert d["verified"]["per_seed"][0]["dE_E"] < 0.08
    assert abs(d["verified"]["E_mean"] / 30e9 - 1) < 0.08
    assert d["analytic"]["kn"] > 0 and d["analytic"]["ks"] > 0
    assert d["ks"] == pytest.approx(d["ks_kn"] * d["kn"])


@pytest.mark.parametrize("flags", [["--seeds", "1"], ["--seed0", "1"], ["--map", "--seeds", "2"]])
def test_cli_from_study_refuses_seed_flags(tmp_path, capsys, flags):
    # they were ignored: --seeds 1 --from S calibrated on every packing of S, saying nothing
    src = _theory_study(tmp_path / "study")
    target = [] if "--map" in flags else ["--E", "1", "--nu", "0.2"]
    argv = ["calibrate", *target, "--rint-ratio", "2", "--from", str(src), *flags]
    assert main([*argv, "-o", str(tmp_path / "m"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--from uses the study's packings" in err, err


def test_cli_text_errors_and_map(tmp_path, capsys):
    src = _theory_study(tmp_path / "study")
    rc = main(
        [
            "calibrate",
            "--E",
            "30e9",
            "--nu",
            "0.2",
            "--rint-ratio",
            "2",
            "--from",
            str(src),
            "--verify-seeds",
            "0",
        ]
    )
    text = capsys.readouterr().out
    assert rc == 0
    assert (
        "k_S/k_N = " in text and "analytic (eq. 16-17" in text and "numerical vs analytic" in text
    )
    rc = main(
        [
            "calibrate",
            "--E",
            "30e9",
            "--nu",
            "0.3",
            "--rint-ratio",
            "5",
            "--from",
            str(src),
            "--quiet",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2 and "outside the range studied" in err and "Traceback" not in err
    rc = main(
        [
            "calibrate",
            "--E",
            "30e9",
            "--nu",
            "0.3",
            "--rint-ratio",
            "2",
            "--from",
            str(src),
            "--quiet",
        ]
    )
    err = capsys.readouterr().err
    assert (
        rc == 2 and "reachable range -1 < nu <= 0.25" in err and len(err.strip().splitlines()) == 1
    )
    rc = main(["calibrate", "--E", "-1", "--nu", "0.2", "--rint-ratio", "2", "--quiet"])
    assert rc == 2 and "E must be > 0" in capsys.readouterr().err
    out = tmp_path / "map"
    rc = main(
        [
            "calibrate",
            "--map",
            "--rint-ratio",
            "1.3,2",
            "--from",
            str(src),
            "-o",
            str(out),
            "--quiet",
        ]
    )
    assert rc == 0
    table = pd.read_csv(out / "calibration_map.csv")
    assert set(table["rint_ratio"]) == {1.3, 2.0} and len(table) == 2 * 19
    assert (out / "calibration_map.png").stat().st_size > 1000 and (
        out / "calibration_map.pdf"
    ).stat().st_size > 1000


def test_map_from_study_matches_rows(tmp_path):
    src = _theory_study(tmp_path / "study")
    df = calibration_map_from_study(src, [2.0])
    g = df.set_index("ks_kn")
    assert g.loc[1.0, "nu_mean"] == pytest.approx(0.002)  # mean over seeds 0, 1, 2
    assert math.isnan(g.loc[math.inf, "E_kn_mean"]) and g.loc[math.inf, "nu_mean"] == -1.0


# ---------------------------------------------------------------------------
# defects of issues 13 and 14
# ---------------------------------------------------------------------------


def test_unreadable_cache_entry_warns_and_is_regenerated(tmp_path):
    """issue 13: a corrupt cached packing was silently skipped (except InputError: pass)."""
    first = get_packing(40, 3, tmp_path)
    (path,) = tmp_path.glob("pack-n40-seed3-*.txt")
    path.write_text("# cell abc\n1 2\n")
    with pytest.warns(CalibrationWarning, match=r"cached packing .* is unreadable \(.+\); regen"):
        again = get_packing(40, 3, tmp_path)
    assert np.array_equal(again.positions, first.positions)
    assert np.array_equal(get_packing(40, 3, tmp_path).positions, first.positions)  # re-stored


def test_cli_json_into_missing_folder_is_refused(tmp_path, capsys):
    """issue 14.9: calibrate --json created missing parent folders while pack -o refuses."""
    src = _theory_study(tmp_path / "study")
    target = tmp_path / "missing" / "deeper" / "cal.json"
    args = ["calibrate", "--E", "30e9", "--nu", "0.2", "--rint-ratio", "2", "--from", str(src)]
    rc = main([*args, "--verify-seeds", "0", "--json", str(target), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    assert f"directory {target.parent} does not exist" in err
    assert not (tmp_path / "missing").exists()
    (tmp_path / "here").mkdir()
    rc = main(
        [*args, "--verify-seeds", "0", "--json", str(tmp_path / "here" / "c.json"), "--quiet"]
    )
    assert rc == 0 and json.loads((tmp_path / "here" / "c.json").read_text())["kn"] > 0


@pytest.mark.parametrize("value", ["-30e9", "-3E10", "-1.5e+9", "-30"])
def test_cli_negative_number_after_flag(tmp_path, value, capsys):
    """issue 14.9: '--E -30e9' was taken for an option ('expected one argument')."""
    rc = main(["calibrate", "--E", value, "--nu", "0.2", "--rint-ratio", "2", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "E must be > 0, got -" in err and "expected one argument" not in err


def test_cli_negative_nu_after_flag(tmp_path, capsys):
    src = _theory_study(tmp_path / "study")
    args = ["calibrate", "--E", "1", "--nu", "-2e-1", "--rint-ratio", "2", "--from", str(src)]
    assert main([*args, "--verify-seeds", "0", "--quiet", "--json", str(tmp_path / "c.json")]) == 0
    assert json.loads((tmp_path / "c.json").read_text())["input"]["nu"] == -0.2


def test_map_alphas_are_parsed_as_ratios(cache):
    with pytest.raises(InputError, match="alphas: give k_S/k_N values >= 0"):
        calibration_map([1.6], n=N, seeds=1, alphas=[0, "abc"], cache=cache, progress=False)
    with pytest.raises(InputError, match="alphas: give k_S/k_N values >= 0"):
        calibration_map([1.6], n=N, seeds=1, alphas=[-1.0, 1.0], cache=cache, progress=False)


# --- the model: psd, area, link_rule (issue 15) ------------------------------


@pytest.mark.parametrize(
    "flags, words",
    [
        (["--psd", "uniform:1.2"], ["FUZZ", "[0, 1)"]),
        (["--psd", "gauss:1"], ["unknown --psd kind", "lognormal:SIGMA"]),
        (["--area", "max"], ["'max'", "min, mean, harmonic"]),
        (["--link-rule", "yade"], ["'yade'", "paper, gap, yade-cpm"]),
    ],
)
def test_cli_bad_model_one_line(tmp_path, capsys, flags, words):
    for extra in ([], ["--map"]):
        target = ["--E", "30e9", "--nu", "0.2"] if not extra else []
        rc = main(["calibrate", *target, "--rint-ratio", "1.5", *flags, *extra, "--quiet"])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and len(err.splitlines()) == 1 and "Traceback" not in err
        assert all(w in err for w in words), err


def test_calibrate_psd_yade_cpm_verified(tmp_path):
    """k_N, k_S of YADE's CPM kinematics on graded packings reproduce the target on fresh
    packings of the same grading (within the spread between packings)."""
    cal = calibrate(
        30e9,
        0.2,
        1.5,
        n=200,
        seeds=2,
        verify_seeds=2,
        cache=tmp_path,
        progress=False,
        psd="uniform:0.3",
        link_rule="yade-cpm",
    )
    v = cal.verified
    assert abs(v["nu_error"]) < 3 * v["nu_std"] + 1e-3
    assert abs(v["E_rel_error"]) < 3 * v["E_std"] / 30e9 + 2e-3
    assert all(row["asymmetry"] > 1e-7 for row in v["per_seed"])  # force-based rule used
    echo = cal.to_dict()["input"]
    assert (echo["psd"], echo["area"], echo["link_rule"]) == ("uniform:0.3", "min", "yade-cpm")
    names = sorted(p.name for p in tmp_path.glob("pack-*.txt"))
    assert len(names) == 4 and all("-default-" not in n for n in names)
    p = get_packing(200, 0, tmp_path, psd="uniform:0.3")
    assert p.radii.max() / p.radii.min() > 1.5  # the cached packing is the graded one


def test_cache_key_holds_the_grading(tmp_path):
    from micromacro.calibration.cache import cache_path

    plain = cache_path(100, 0, tmp_path, {})
    assert "-default-" in plain.name  # equal spheres: the existing cache stays valid
    a, b = (
        cache_path(100, 0, tmp_path, {}, "uniform:0.3"),
        cache_path(100, 0, tmp_path, {}, "uniform:0.2"),
    )
    assert len({plain, a, b}) == 3
    table = tmp_path / "g.txt"
    table.write_text("1 0\n2 50\n3 100\n")
    s1 = cache_path(100, 0, tmp_path, {}, f"sieve:{table}")
    table.write_text("1 0\n2 60\n3 100\n")
    assert cache_path(100, 0, tmp_path, {}, f"sieve:{table}") != s1


def test_from_study_selects_the_model(tmp_path):
    src = _theory_study(tmp_path / "study")
    with pytest.raises(InputError, match="no results for psd=none, area=min, link_rule=yade-cpm"):
        calibrate(30e9, 0.1, 2.0, source=src, verify_seeds=0, progress=False, link_rule="yade-cpm")
    df = pd.read_csv(src / "results.csv")
    other = df.assign(link_rule="yade-cpm", nu_mean=df["nu_mean"] - 0.01)
    pd.concat([df.assign(link_rule="paper"), other]).to_csv(src / "results.csv", index=False)
    paper = calibrate(30e9, 0.1, 2.0, source=src, verify_seeds=0, progress=False)
    cpm = calibrate(
        30e9, 0.1, 2.0, source=src, verify_seeds=0, progress=False, link_rule="yade-cpm"
    )
    assert cpm.ks_kn < paper.ks_kn  # a lower nu(alpha) needs a smaller k_S/k_N
    mp = calibration_map_from_study(src, [2.0], link_rule="yade-cpm")
    assert set(mp["link_rule"]) == {"yade-cpm"}
    assert mp["nu_mean"].max() == pytest.approx(paper.reachable["nu_max_mean"] - 0.01, abs=1e-3)


def test_from_study_uses_and_checks_its_packing_options(tmp_path):
    """The rows of packings made with other options (here: stopped at phi = 0.55) are
    not mixed into one relation, and the verification packings are made as the study's."""
    src = _theory_study(tmp_path / "study", rints=(1.3,))
    df = pd.read_csv(src / "results.csv").assign(N=60)
    loose = df.assign(packing_fraction_target=0.55, packing_fraction=0.55)
    loose["nu_mean"] -= 0.01
    pd.concat([df, loose]).to_csv(src / "results.csv", index=False)
    opts = dict(source=src, progress=False, cache=tmp_path / "cache")
    with pytest.raises(InputError, match=r"different packing options \(default; fraction=0\.55\)"):
        calibrate(30e9, 0.1, 1.3, verify_seeds=0, **opts)
    with pytest.raises(InputError, match=r"different packing options"):
        calibration_map_from_study(src, [1.3])
    loose.to_csv(src / "results.csv", index=False)
    cal = calibrate(30e9, 0.1, 1.3, verify_seeds=1, **opts)
    assert cal.pack_options == {"fraction": 0.55}
    assert cal.verified["per_seed"][0]["packing_fraction"] == pytest.approx(0.55)
    df.to_csv(src / "results.csv", index=False)
    jammed = calibrate(30e9, 0.1, 1.3, verify_seeds=0, **opts)
    assert jammed.pack_options is None and cal.ks_kn < jammed.ks_kn


def test_calibrate_with_moment_springs_held_fixed(cache):
    """Round trip with k_B = 2 k_N, k_T = 3 k_S: the calibrated k_N, k_S reproduce the
    targets with the same moment ratios, and the reachable ν range records them."""
    kn0, ks0, moments = 2.0, 0.3, {"kb_kn": 2.0, "kt_ks": 3.0}
    p = get_packing(N, 0, cache)
    res = homogenize(links(p, 1.3), kn=kn0, ks=ks0, positions=p.positions, **moments)
    opts = dict(n=N, seeds=[0], verify_seeds=0, cache=cache, progress=False)
    cal = calibrate(res.E_mean, res.nu_mean, 1.3, **opts, **moments)
    assert cal.kn == pytest.approx(kn0, rel=1e-4) and cal.ks == pytest.approx(ks0, rel=1e-4)
    assert cal.reachable["kb_kn"] == 2.0 and cal.reachable["kt_ks"] == 3.0
    plain = calibrate(res.E_mean, res.nu_mean, 1.3, **opts)
    assert abs(plain.ks / plain.kn - ks0 / kn0) > 1e-3  # without them: another answer
    assert plain.reachable["kb_kn"] == 0.0
    with pytest.raises(InputError, match="kt_ks"):
        calibrate(1.0, 0.2, 1.3, **opts, kt_ks=-1.0)


def test_cli_moment_helper_for_calibrate():
    from micromacro.cli.homogenize import moments_from_args

    assert moments_from_args(1.5, None, None, None) == (1.5, 0.0)
    assert moments_from_args(None, None, "none", None) == (0.0, 0.0)
    with pytest.raises(InputError, match="give --kb-kn/--kt-ks"):
        moments_from_args(None, None, "yade-cohfrict:0.5,0.5", None)
    with pytest.raises(InputError, match="not both"):
        moments_from_args(1.0, None, "none", None)


def test_study_rows_are_selected_by_moment_ratios(tmp_path):
    import pandas as pd

    from micromacro.calibration.study_source import select_model

    df = pd.DataFrame({"ks_kn": [0.1, 0.1, 0.2], "kb_kn": [0.0, 2.0, np.nan]})
    csv = tmp_path / "results.csv"
    assert list(select_model(df, csv, {"kb_kn": 2.0}).index) == [1]
    assert list(select_model(df, csv, {}).index) == [0, 2]  # NaN: stored before the axes
    assert list(select_model(df.drop(columns="kb_kn"), csv, None).index) == [0, 1, 2]
    with pytest.raises(InputError, match="kb_kn=5"):
        select_model(df, csv, {"kb_kn": 5.0})


def test_cli_moment_springs_are_held_fixed(cache, tmp_path, capsys):
    """``calibrate --kb-kn`` passes the ratio to the library (same answer as the API)."""
    out = tmp_path / "cal.json"
    argv = ["calibrate", "--E", "30e9", "--nu", "0.1", "--rint-ratio", "1.05", "--n", str(N)]
    argv += ["--seeds", "2", "--verify-seeds", "1", "--cache", str(cache), "--quiet"]
    assert main([*argv, "--kb-kn", "10", "--json", str(out)]) == 0
    got = json.loads(out.read_text())
    api = calibrate(
        30e9, 0.1, 1.05, n=N, seeds=2, verify_seeds=1, cache=cache, kb_kn=10.0, progress=False
    )
    assert got["reachable"]["kb_kn"] == 10.0
    assert got["ks_kn"] == pytest.approx(api.ks_kn, rel=1e-12)
    plain = calibrate(30e9, 0.1, 1.05, n=N, seeds=2, verify_seeds=1, cache=cache, progress=False)
    assert abs(plain.ks_kn - api.ks_kn) > 1e-3  # bending springs change the answer

    assert main([*argv, "--moment-law", "yade-cohfrict:1,1"]) == 2  # presets need a fixed ks_kn
    assert "give --kb-kn/--kt-ks" in capsys.readouterr().err


# ---------------------------------------------------------------------------
# issue 28, item 7: the user's own packings, and generated ones at a packing fraction
# ---------------------------------------------------------------------------

POLY = Path(__file__).parent / "data" / "poly150_uniform03.txt"  # pack --n 150 --psd uniform:0.3


def test_calibrate_on_the_users_packing():
    from micromacro.io import read_packing

    cal = calibrate(30e9, 0.2, 1.5, packings=[POLY], link_rule="yade-cpm", verify_seeds=0)
    p = read_packing(POLY)
    assert cal.N == p.n == 150 and cal.packings == [str(POLY)] and cal.verified["seeds"] == []
    assert cal.per_packing[0]["packing_fraction"] == pytest.approx(p.packing_fraction)
    assert cal.psd is not None  # unequal radii: not labelled equal spheres
    res = homogenize(links(p, 1.5, link_rule="yade-cpm"), kn=cal.kn, ks=cal.ks)
    assert res.nu_mean == pytest.approx(0.2, abs=1e-5)
    assert res.E_mean == pytest.approx(30e9, rel=1e-4)
    from micromacro.cli.calibrate import summary_text

    text = summary_text(cal)  # it said "(seeds 0)" for a file
    assert "1 packing (the files given)" in text and "seed" not in text.split("verification")[0]
    assert "    file   1: k_S/k_N" in text
    with pytest.raises(InputError, match="either packings or a study source"):
        calibrate(30e9, 0.2, 1.5, packings=[POLY], source=str(POLY))
    with pytest.raises(InputError, match="have N = 60, 150; calibrate on packings of one size"):
        calibrate(30e9, 0.2, 1.5, packings=[POLY, pack(60, seed=1)])  # reported N = 150
    with pytest.raises(InputError, match="own radii"):
        calibrate(30e9, 0.2, 1.5, packings=[POLY], psd="uniform:0.3")


def test_cli_calibrate_packing_without_engine(tmp_path, capsys):
    out = tmp_path / "c.json"
    args = [
        "calibrate",
        "--E",
        "30e9",
        "--nu",
        "0.2",
        "--rint-ratio",
        "1.5",
        "--packing",
        str(POLY),
    ]
    assert main([*args, "--link-rule", "yade-cpm", "--json", str(out), "--quiet"]) == 0
    d = json.loads(out.read_text())
    assert d["input"]["packings"] == [str(POLY)] and d["input"]["N"] == 150
    for extra in (["--seeds", "3"], ["--verify-seeds", "2"], ["--fraction", "0.6"]):
        assert main([*args, *extra]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and extra[1] in err, err


def test_calibrate_at_a_packing_fraction(tmp_path, capsys):
    cal = calibrate(30e9, 0.2, 1.3, n=N, seeds=1, verify_seeds=1, fraction=0.6, cache=tmp_path)
    assert cal.per_packing[0]["packing_fraction"] == pytest.approx(0.6, abs=1e-9)
    assert cal.verified["per_seed"][0]["packing_fraction"] == pytest.approx(0.6, abs=1e-9)
    assert cal.to_dict()["input"]["fraction"] == 0.6 and cal.pack_options == {"fraction": 0.6}
    base = ["calibrate", "--E", "30e9", "--nu", "0.2", "--rint-ratio", "1.3", "--n", str(N)]
    assert main([*base, "--fraction", "0.7", "--cache", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "0.7" in err, err
    src = _theory_study(tmp_path / "study")
    assert main([*base, "--fraction", "0.6", "--from", str(src)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "fraction" in err, err


def test_nu_above_reach_names_the_range_over_every_packing(tmp_path, cache):
    """The error used to quote the first packing that fell short (seed 1 here), whose
    nu(k_S = 0) is above what the other packings reach: a target under it failed again."""
    src = _theory_study(tmp_path / "study")  # nu(0) = 1/4 + 0.002 seed
    df = pd.read_csv(src / "results.csv")
    df["nu_mean"] += df["seed"].map({0: 0.010, 1: 0.0, 2: -0.006})  # 0.260, 0.252, 0.248
    df.to_csv(src / "results.csv", index=False)
    with pytest.raises(InputError) as exc:
        calibrate(1.0, 0.255, 2.0, source=src, verify_seeds=0, progress=False)
    msg = str(exc.value)
    assert "reachable range -1 < nu <= 0.2480" in msg and "packing seed 2" in msg
    assert "0.2600, 0.2520, 0.2480" in msg  # per packing
    opts = dict(n=N, verify_seeds=0, cache=cache, progress=False)
    tops = [calibrate(1.0, 0.2, 1.3, seeds=[s], **opts).reachable["nu_max"] for s in (0, 1)]
    with pytest.raises(InputError, match=f"nu <= {min(tops):.4f}"):
        calibrate(1.0, (tops[0] + tops[1]) / 2, 1.3, seeds=[0, 1], **opts)
