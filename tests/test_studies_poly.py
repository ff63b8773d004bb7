"""Studies with the model axes of issue 15: psd, area, link_rule (keys, checks, tables)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from micromacro.provenance import code_version
from micromacro.studies import load_study, parse_study, plan, run_study

from .studies_helpers import GOOD_SWEEP, TINY, pinned_code_fixture, spec_error, write  # noqa: F401

POLY = """\
[study]
name = "poly"

[defaults]
seeds = 2
psd = "uniform:0.3"

[[sweep]]
name = "rules"
N = [100]
rint_ratio = [1.5]
link_rule = ["paper", "yade-cpm"]
ks_kn = [0.2, 1.0]
"""


def _old_key(obj: dict) -> str:
    """The store key as the code before issue 15 computed it (an independent copy)."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:24]


def test_default_point_keys_unchanged(pinned_code):
    spec = parse_study(TINY, source="tiny.toml")
    pts = plan.points(spec, Path("store"))
    assert len(pts) == spec.n_points == 24
    pcode, rcode = code_version("packing"), code_version("result")
    for key, pt in pts.items():
        pj = pt.packing
        pkey = _old_key(
            {
                "stage": "packing",
                "N": pj.N,
                "seed": pj.seed,
                "radius": pj.radius,
                "options": pj.options,
                "code": pcode,
            }
        )
        kn, ks = (0.0, 1.0) if pt.ks_kn == np.inf else (1.0, pt.ks_kn)
        old = {
            "stage": "result",
            "packing": pkey,
            "rint_ratio": pt.rint_ratio,
            "kn": kn,
            "ks": ks,
            "homogenize": pt.homogenize,
            "code": rcode,
        }
        assert pj.key == pkey and key == _old_key(old)
    # the study's identity (study.json) has no new keys either: existing outputs resume
    assert set(spec.sweeps[0].as_dict()) == {
        "name",
        "description",
        "figures",
        "N",
        "rint_ratio",
        "ks_kn",
        "seeds",
        "radius",
        "packing",
        "homogenize",
    }


def test_axes_are_grid_axes_and_keys(pinned_code):
    spec = parse_study(
        POLY.replace(
            'link_rule = ["paper", "yade-cpm"]',
            'link_rule = ["paper", "yade-cpm"]\n'
            'area = ["min", "mean"]\npsd = ["none", "uniform:0.3"]',
        ),
        source="poly.toml",
    )
    sw = spec.sweeps[0]
    assert sw.psd == ("none", "uniform:0.3") and sw.area == ("min", "mean")
    assert spec.n_points == sw.n_points == 2 * 2 * 2 * 2 * 2
    pts = plan.points(spec, Path("store"))
    assert len(pts) == spec.n_points
    packings = {pt.packing.key for pt in pts.values()}
    assert len(packings) == 2 * 2  # seeds x psd: the rules share a packing
    graded = {pt.packing.psd_argument for pt in pts.values()}
    assert graded == {None, "uniform:0.3"}
    # one link task per packing x rint_ratio x area x link_rule
    assert len(plan.tasks(pts.values())) == 4 * 2 * 2
    assert sw.as_dict()["psd"] == ["none", "uniform:0.3"]


def test_psd_spelling_gives_one_key_and_sieve_file_hash(tmp_path, pinned_code):
    a = parse_study(POLY, source="a.toml")
    b = parse_study(POLY.replace('"uniform:0.3"', '" Uniform:0.30 "'), source="b.toml")
    ka = {pt.packing.key for pt in plan.points(a, tmp_path).values()}
    kb = {pt.packing.key for pt in plan.points(b, tmp_path).values()}
    assert ka == kb
    table = tmp_path / "grading.txt"
    table.write_text("1.0 0\n2.0 40\n4.0 100\n")
    sieve = POLY.replace('"uniform:0.3"', '"sieve:grading.txt"').replace("[100]", "[3000]")
    path = write(tmp_path, sieve)
    k1 = {pt.packing.key for pt in plan.points(load_study(path), tmp_path).values()}
    args = {pt.packing.psd_argument for pt in plan.points(load_study(path), tmp_path).values()}
    assert args == {f"sieve:{table.resolve()}"}  # absolute for the workers
    table.write_text("1.0 0\n2.0 60\n4.0 100\n")
    k2 = {pt.packing.key for pt in plan.points(load_study(path), tmp_path).values()}
    assert k1.isdisjoint(k2) and not k1 & ka


@pytest.mark.parametrize(
    "line, words",
    [
        ('psd = "uniform:1.5"', ["psd", "FUZZ", "[0, 1)", "study.toml:"]),
        ('psd = "gauss:0.2"', ["psd", "unknown", "uniform:FUZZ", "fuller:"]),
        ('psd = "sieve:missing.txt"', ["psd", "no such file"]),
        ('psd = "fuller:4,1"', ["psd", "DMIN < DMAX"]),
        ('area = "max"', ["area", "'max'", "min, mean, harmonic"]),
        ('link_rule = ["paper", "yade"]', ["link_rule", "'yade'", "yade-cpm", "gap"]),
        ('link_rule = ["gap", "gap"]', ["link_rule", "distinct"]),
        ("area = 3", ["area", "name"]),
    ],
)
def test_bad_axes_one_line_errors(tmp_path, line, words):
    for text in (GOOD_SWEEP + line + "\n", f"[defaults]\n{line}\n\n" + GOOD_SWEEP):
        msg = spec_error(tmp_path, text)
        for w in words:
            assert w in msg, (w, msg)
        key_line = 1 + text.splitlines().index(line)
        assert f"study.toml:{key_line}:" in msg, msg


def test_axes_are_not_options(tmp_path):
    msg = spec_error(tmp_path, GOOD_SWEEP + 'packing = { psd = "uniform:0.3" }\n')
    assert "set by the study itself" in msg and "psd" in msg
    msg = spec_error(tmp_path, GOOD_SWEEP + 'homogenize = { link_rule = "gap" }\n')
    assert "set by the study itself" in msg and "link_rule" in msg


def test_graded_cell_check(tmp_path):
    # radii 0.5..2: the largest spheres need a far larger cell than the mean radius
    text = GOOD_SWEEP.replace("[100]", "[60]").replace("[1.6]", "[1.5]")
    msg = spec_error(tmp_path, text + 'psd = "fuller:1,4"\n')
    assert "R_max" in msg and "4*R_max" in msg and "fuller:1,4" in msg
    load_study(write(tmp_path, text.replace("[60]", "[2000]") + 'psd = "fuller:1,4"\n'))


@pytest.fixture(scope="module")
def poly_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("poly")
    df = run_study(parse_study(POLY, source="poly.toml"), out, scheduler="synchronous", quiet=True)
    return out, df


def test_poly_study_end_to_end(poly_run):
    import pandas as pd

    out, df = poly_run
    assert (df["status"] == "ok").all() and len(df) == 2 * 2 * 2
    assert set(df["psd"]) == {"uniform:0.3"} and set(df["link_rule"]) == {"paper", "yade-cpm"}
    assert set(df["area"]) == {"min"}
    assert (df["size_ratio"] > 1.3).all() and (df["R_volume_mean"] > df["R_number_mean"]).all()
    paper, cpm = (
        df[df["link_rule"] == r].set_index(["seed", "ks_kn"]) for r in ("paper", "yade-cpm")
    )
    assert (paper["asymmetry"] == 0).all() and (cpm["asymmetry"] > 1e-7).all()
    # same packings, different kinematics: E differs (YADE's CPM is softer, issue 15)
    assert (paper["packing_key"] == cpm["packing_key"]).all()
    assert not np.allclose(paper["E_mean"], cpm["E_mean"], rtol=1e-6)
    summary = pd.read_csv(out / "summary.csv")
    assert len(summary) == 2 * 2 and set(summary["link_rule"]) == {"paper", "yade-cpm"}
    assert (summary["n_seeds"] == 2).all() and "asymmetry" in summary
    par = pd.read_parquet(out / "results.parquet")
    assert list(par["link_rule"]) == list(df["link_rule"])
    stored = json.loads(next((out / "store" / "packings").glob("*.json")).read_text())
    assert stored["psd"] == "uniform:0.3"


def test_figures_per_model(poly_run):
    from micromacro.plotting.study import plot_study

    out, _ = poly_run
    manifest = plot_study(out, formats=("png",), dpi=40)
    for rule in ("paper", "yade-cpm"):
        entry = manifest[f"uniform0.3_min_{rule}/fig9"]
        assert entry["files"] and all(Path(f).exists() for f in entry["files"])
        assert f"uniform0.3_min_{rule}" in entry["files"][0]
        assert entry["title"] == f"psd uniform:0.3, area min, link rule {rule}"
        # one nu per k_S/k_N of this model: the two rules are not averaged together
        counts = [n for series in entry["panels"].values() for n in series.values()]
        assert 2 in counts
    assert "fig9" not in manifest
