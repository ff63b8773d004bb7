"""Studies with the ``network`` axis of issue 25: cutoff, voronoi, laguerre."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest

from micromacro.studies import parse_study, plan, run_study

from .studies_helpers import TINY, pinned_code_fixture, spec_error  # noqa: F401

NETWORK = """\
[study]
name = "lattice"

[defaults]
seeds = 1

[[sweep]]
name = "net"
N = [80]
network = ["cutoff", "voronoi"]
rint_ratio = [1.05, 1.6]
ks_kn = [0.2, 1.0]
"""


def test_network_axis_grid_and_keys(pinned_code):
    spec = parse_study(NETWORK, source="net.toml")
    sw = spec.sweeps[0]
    assert sw.network == ("cutoff", "voronoi")
    # cutoff: 2 rint_ratio x 2 ks; voronoi: one point per ks (no rint_ratio)
    assert spec.n_points == sw.n_points == 2 * 2 + 2
    pts = plan.points(spec, Path("store"))
    assert len(pts) == spec.n_points
    vor = [pt for pt in pts.values() if pt.network == "voronoi"]
    assert len(vor) == 2
    assert all(pt.rint_ratio is None and pt.link_rule == "facet" for pt in vor)
    assert all(pt.area == "facet" for pt in vor)
    # the cutoff points keep the keys of the same study without the axis
    plain = parse_study(NETWORK.replace('network = ["cutoff", "voronoi"]\n', ""), source="p.toml")
    cut = {k for k, pt in pts.items() if pt.network == "cutoff"}
    assert cut == set(plan.points(plain, Path("store")))
    assert "network" not in plain.sweeps[0].as_dict()
    assert sw.as_dict()["network"] == ["cutoff", "voronoi"]
    tasks = plan.tasks(pts.values())
    assert len(tasks) == 2 + 1
    assert {t["network"] for t in tasks} == {"cutoff", "voronoi"}


def test_default_network_keeps_keys(pinned_code):
    spec = parse_study(TINY, source="tiny.toml")
    explicit = parse_study(TINY.replace("seeds = 2", 'seeds = 2\nnetwork = "cutoff"'), "t.toml")
    assert set(plan.points(spec, Path("store"))) == set(plan.points(explicit, Path("store")))


def test_facet_rules_pair_with_their_networks(pinned_code):
    text = NETWORK.replace(
        'network = ["cutoff", "voronoi"]',
        'network = ["cutoff", "laguerre"]\nlink_rule = ["paper", "oofem-lattice"]',
    )
    pts = plan.points(parse_study(text, source="n.toml"), Path("store")).values()
    assert {(pt.network, pt.link_rule) for pt in pts} == {
        ("cutoff", "paper"),
        ("laguerre", "oofem-lattice"),
    }


def test_tessellation_sweep_needs_no_rint_ratio(pinned_code):
    text = NETWORK.replace('["cutoff", "voronoi"]', '"voronoi"').replace(
        "rint_ratio = [1.05, 1.6]\n", ""
    )
    spec = parse_study(text, source="v.toml")
    assert spec.sweeps[0].rint_ratio == () and spec.n_points == 2


def test_network_errors(tmp_path):
    no_r = NETWORK.replace("rint_ratio = [1.05, 1.6]\n", "")
    assert "rint_ratio is required for the cutoff network" in spec_error(tmp_path, no_r)
    bad = NETWORK.replace('"voronoi"]', '"delaunay"]')
    assert "unknown network 'delaunay'" in spec_error(tmp_path, bad)
    facet_only = NETWORK.replace('network = ["cutoff", "voronoi"]', 'link_rule = "facet"')
    assert "cutoff network needs a sphere link_rule" in spec_error(tmp_path, facet_only)
    mixed = NETWORK.replace('network = ["cutoff", "voronoi"]', 'link_rule = ["paper", "facet"]')
    assert "need a tessellation network" in spec_error(tmp_path, mixed)


@pytest.mark.slow
def test_tiny_network_study_runs(tmp_path):
    text = NETWORK.replace("rint_ratio = [1.05, 1.6]", "rint_ratio = [1.6]")
    df = run_study(
        parse_study(text, source="n.toml"), tmp_path, scheduler="synchronous", quiet=True
    )
    assert (df["status"] == "ok").all() and len(df) == 4
    csv = pd.read_csv(tmp_path / "results.csv")
    assert "network" in csv.columns
    assert sorted(csv["network"]) == ["cutoff", "cutoff", "voronoi", "voronoi"]
    vor = csv[csv["network"] == "voronoi"]
    assert vor["rint_ratio"].isna().all() and (vor["link_rule"] == "facet").all()
    assert vor["theory_prefactor"].to_numpy() == pytest.approx(1.0, abs=1e-12)  # Σ A L = 3V
    assert (vor["E_mean"] > 0).all() and all(math.isfinite(v) for v in vor["nu_mean"])
    summary = pd.read_csv(tmp_path / "summary.csv")
    assert set(summary["network"]) == {"cutoff", "voronoi"}
