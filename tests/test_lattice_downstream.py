"""Issue 25 downstream: ``min_area`` in studies, ``calibrate --from/--map`` of facet networks.

A tiny study of the Voronoi network (N = 80, one packing, six k_S/k_N) is run once;
calibrating from it at a stored point must give that point's k_S/k_N and k_N back (the
interpolation passes through its nodes), and its map must hold the stored ν, E/k_N.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import micromacro as mm
from micromacro.calibration import calibrate, calibration_map, calibration_map_from_study
from micromacro.cli import main
from micromacro.errors import InputError
from micromacro.io import read_packing, write_packing
from micromacro.studies import parse_study, plan, run_study

from .lattices import random_dense
from .studies_helpers import pinned_code_fixture, spec_error  # noqa: F401

LATTICE = """\
[study]
name = "lattice"

[defaults]
seeds = 1

[[sweep]]
name = "facets"
N = [80]
network = ["voronoi", "laguerre"]
ks_kn = [0, 0.05, 0.1, 0.2, 0.5, 1.0]
"""
MIXED = """\
[study]
name = "mixed"

[defaults]
seeds = 1
min_area = 0.05

[[sweep]]
name = "both"
N = [80]
network = ["cutoff", "voronoi"]
rint_ratio = [1.6]
ks_kn = [0.2, 1.0]
"""


def test_min_area_is_a_study_key(pinned_code):
    spec = parse_study(MIXED, source="m.toml")
    sw = spec.sweeps[0]
    assert sw.min_area == 0.05 and sw.as_dict()["min_area"] == 0.05
    pts = plan.points(spec, Path("store"))
    by_net = {
        net: [pt for pt in pts.values() if pt.network == net] for net in ("cutoff", "voronoi")
    }
    assert {pt.min_area for pt in by_net["voronoi"]} == {0.05}
    assert {pt.min_area for pt in by_net["cutoff"]} == {0.0}  # the cutoff network has none
    plain = plan.points(parse_study(MIXED.replace("min_area = 0.05\n", ""), "p.toml"), Path("s"))
    cut = {k for k, pt in pts.items() if pt.network == "cutoff"}
    vor = {k for k, pt in pts.items() if pt.network == "voronoi"}
    assert cut <= set(plain) and not (vor & set(plain))  # only the facet points change key
    assert (
        "min_area"
        not in parse_study(MIXED.replace("min_area = 0.05\n", ""), "p").sweeps[0].as_dict()
    )
    tasks = {t["network"]: t for t in plan.tasks(pts.values())}
    assert tasks["voronoi"]["min_area"] == 0.05 and tasks["cutoff"]["min_area"] == 0.0


def test_min_area_errors(tmp_path):
    assert "min_area must be in [0, 1)" in spec_error(tmp_path, MIXED.replace("0.05", "1.5"))
    assert "min_area must be" in spec_error(tmp_path, MIXED.replace("0.05", '"big"'))
    cutoff_only = MIXED.replace('network = ["cutoff", "voronoi"]\n', "")
    assert "min_area is for the voronoi and laguerre" in spec_error(tmp_path, cutoff_only)


def test_min_area_study_records_it(tmp_path):
    df = run_study(parse_study(MIXED, "m.toml"), tmp_path, scheduler="synchronous", quiet=True)
    assert (df["status"] == "ok").all()
    csv = pd.read_csv(tmp_path / "results.csv")
    vor, cut = csv[csv["network"] == "voronoi"], csv[csv["network"] == "cutoff"]
    assert (vor["min_area"] == 0.05).all() and (cut["min_area"] == 0.0).all()
    packing, _ = read_packing_of(tmp_path, vor["packing_key"].iloc[0])
    full = mm.links(packing, network="voronoi")
    cut_net = mm.links(packing, network="voronoi", min_area=0.05)
    assert cut_net.count < full.count
    assert (vor["links_count"] == cut_net.count).all()
    assert (vor["theory_prefactor"] < 1.0).all()  # Σ A L / 3V without the dropped facets
    summary = pd.read_csv(tmp_path / "summary.csv")
    assert set(summary.loc[summary["network"] == "voronoi", "min_area"]) == {0.05}


def read_packing_of(out: Path, key: str):
    path = out / "store" / "packings" / f"{key}.txt"
    return read_packing(path), path


@pytest.fixture(scope="module")
def lattice_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("lattice")
    df = run_study(parse_study(LATTICE, "l.toml"), out, scheduler="synchronous", quiet=True)
    assert (df["status"] == "ok").all() and len(df) == 12
    return out


def _stored(out: Path, network: str, ks_kn: float) -> pd.Series:
    csv = pd.read_csv(out / "results.csv")
    row = csv[(csv["network"] == network) & np.isclose(csv["ks_kn"], ks_kn)]
    assert len(row) == 1
    return row.iloc[0]


@pytest.mark.parametrize("network", ["voronoi", "laguerre"])
def test_calibrate_from_a_network_study(lattice_study, network):
    row = _stored(lattice_study, network, 0.2)
    kn = 4.0  # the stored point at k_S/k_N = 0.2, scaled: E = 4 E/k_N, k_N = 4, k_S = 0.8
    cal = calibrate(
        kn * row["E_mean"], row["nu_mean"], source=lattice_study, network=network,
        verify_seeds=0, progress=False,
    )  # fmt: skip
    assert cal.method == "study" and cal.network == network and cal.rint_ratio is None
    assert cal.ks_kn == pytest.approx(0.2, rel=1e-6)
    assert cal.kn == pytest.approx(kn, rel=1e-6)
    assert cal.to_dict()["input"]["min_area"] == 0.0
    # the stored point is the homogenized packing of the store
    packing, _ = read_packing_of(lattice_study, row["packing_key"])
    res = mm.homogenize(mm.links(packing, network=network), 1.0, 0.2)
    assert res.nu_mean == pytest.approx(row["nu_mean"], rel=1e-6)


def test_calibrate_from_refuses_what_the_study_lacks(lattice_study, tmp_path):
    cal = calibrate(1.0, 0.2, source=mixed_like(lattice_study, tmp_path), network="voronoi",
                    min_area=0.05, verify_seeds=0, progress=False)  # fmt: skip
    assert cal.min_area == 0.05 and cal.to_dict()["input"]["min_area"] == 0.05
    from micromacro.cli.calibrate import summary_text

    assert "min_area = 0.05" in summary_text(cal)
    with pytest.raises(InputError, match="no results with .*min_area=0.1") as err:
        calibrate(1.0, 0.2, source=lattice_study, network="voronoi", min_area=0.1)
    assert "\n" not in str(err.value)
    with pytest.raises(InputError, match="network=cutoff"):  # a facet study has no cutoff rows
        calibrate(1.0, 0.2, 1.6, source=lattice_study)
    thin = tmp_path / "results.csv"
    csv = pd.read_csv(lattice_study / "results.csv")
    csv[csv["ks_kn"] < 0.07].to_csv(thin, index=False)
    with pytest.raises(InputError, match="the voronoi network has no k_S/k_N sweep"):
        calibrate(1.0, 0.2, source=thin, network="voronoi")


def mixed_like(study: Path, tmp_path: Path) -> Path:
    """The study's table with its Voronoi rows relabelled min_area = 0.05 (a stored table)."""
    csv = pd.read_csv(study / "results.csv")
    csv.loc[csv["network"] == "voronoi", "min_area"] = 0.05
    path = tmp_path / "relabelled.csv"
    csv.to_csv(path, index=False)
    return path


def test_cli_calibrate_from_network_study(lattice_study, tmp_path, capsys):
    row = _stored(lattice_study, "laguerre", 0.5)
    out = tmp_path / "cal.json"
    args = ["calibrate", "--E", str(row["E_mean"]), "--nu", str(row["nu_mean"])]
    args += ["--from", str(lattice_study), "--network", "laguerre", "--verify-seeds", "0"]
    assert main(args + ["--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "the laguerre network" in text and "interpolated" in text
    doc = json.loads(out.read_text())
    assert doc["input"]["network"] == "laguerre" and doc["input"]["method"] == "study"
    assert doc["ks_kn"] == pytest.approx(0.5, rel=1e-6) and doc["kn"] == pytest.approx(1.0)


def test_map_from_a_network_study(lattice_study, tmp_path):
    df = calibration_map_from_study(lattice_study, network="voronoi")
    assert df["rint_ratio"].isna().all() and set(df["network"]) == {"voronoi"}
    assert len(df) == 6 and (df["n_packings"] == 1).all()
    for a in (0.05, 0.5):
        got = df.loc[np.isclose(df["ks_kn"], a), "nu_mean"].iloc[0]
        assert got == pytest.approx(_stored(lattice_study, "voronoi", a)["nu_mean"], rel=1e-12)
    assert df["prefactor"].to_numpy() == pytest.approx(1.0, abs=1e-12)  # Σ A L = 3V
    with pytest.raises(InputError, match="takes no rint_ratio"):
        calibration_map_from_study(lattice_study, [1.6], network="voronoi")
    code = main(["calibrate", "--map", "--from", str(lattice_study), "--network", "laguerre",
                 "-o", str(tmp_path / "m"), "--quiet"])  # fmt: skip
    assert code == 0
    table = pd.read_csv(tmp_path / "m" / "calibration_map.csv")
    assert set(table["network"]) == {"laguerre"} and table["rint_ratio"].isna().all()
    assert (tmp_path / "m" / "calibration_map.png").stat().st_size > 0


def test_map_on_demand_of_a_facet_network(tmp_path):
    cache = tmp_path / "cache"
    df = calibration_map(None, n=60, seeds=1, alphas=[0.1, 1.0], cache=cache, progress=False,
                         network="laguerre", min_area=0.02)  # fmt: skip
    assert df["rint_ratio"].isna().all() and set(df["min_area"]) == {0.02}
    from micromacro.calibration.cache import get_packing

    q = get_packing(60, 0, cache)
    res = mm.homogenize(mm.links(q, network="laguerre", min_area=0.02), 1.0, 1.0)
    assert df.loc[df["ks_kn"] == 1.0, "nu_mean"].iloc[0] == pytest.approx(res.nu_mean, abs=1e-9)
    with pytest.raises(InputError, match="takes no rint_ratio"):
        calibration_map([1.6], n=60, seeds=1, network="voronoi", progress=False)


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--network", "delaunay"], "unknown network 'delaunay'"),
        (["--network", "voronoi", "--min-area", "2"], "min_area must be in [0, 1)"),
        (["--network", "voronoi", "--min-area", "abc"], "min_area must be a number"),
        (["--rint-ratio", "1.6", "--min-area", "0.1"], "min_area is for the voronoi"),
    ],
)
def test_cli_calibrate_bad_network_inputs(extra, message, capsys):
    assert main(["calibrate", "--E", "1", "--nu", "0.2", *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_cli_homogenize_min_area(tmp_path, capsys):
    p = random_dense(40, seed=0, fraction=0.6)
    path = tmp_path / "p.txt"
    write_packing(p, path)
    out = tmp_path / "o.json"
    args = ["homogenize", str(path), "--network", "voronoi", "--ks-kn", "0.3"]
    assert main(args + ["--min-area", "0.05", "--json", str(out)]) == 0
    assert "facets below 0.05 x the mean area dropped" in capsys.readouterr().out
    doc = json.loads(out.read_text())
    assert doc["input"]["min_area"] == 0.05
    assert doc["links"]["count"] == mm.links(p, network="voronoi", min_area=0.05).count
    for bad, message in (("abc", "min_area must be a number"), ("1", "min_area must be in")):
        assert main(args + ["--min-area", bad]) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1
    cutoff = ["homogenize", str(path), "--rint-ratio", "1.4", "--ks-kn", "0.3", "--min-area", "0.1"]
    assert main(cutoff) == 2
    assert "--min-area is for --network voronoi or laguerre" in capsys.readouterr().err
    with pytest.raises(InputError, match="min_area is for the voronoi"):
        mm.links(p, 1.4, min_area=0.1)
    cut_json = tmp_path / "c.json"
    assert (
        main(
            [
                "homogenize",
                str(path),
                "--rint-ratio",
                "1.4",
                "--ks-kn",
                "0.3",
                "--json",
                str(cut_json),
            ]
        )
        == 0
    )
    assert json.loads(cut_json.read_text())["input"]["min_area"] is None


def test_study_figures_of_network_studies(lattice_study, tmp_path):
    from micromacro.plotting.study import plot_study

    manifest = plot_study(lattice_study, formats=("png",))
    for net in ("voronoi", "laguerre"):
        folder = next(k.split("/")[0] for k in manifest if k.endswith(f"_{net}/fig9"))
        nu = manifest[f"{folder}/fig9"]["panels"]["Poisson ratio $\\nu$"]
        assert nu[f"{net} network ($N = 80$)"] == 6  # all six k_S/k_N of the stored sweep
        ks = manifest[f"{folder}/fig_ks"]["panels"]["$E/k_N$"]
        assert ks["numerical ($N = 80$, 1 seed)"] == 6
        assert "has no R_int" in manifest[f"{folder}/fig5"]["skipped"]
    mixed = tmp_path / "mixed"
    run_study(parse_study(MIXED, "m.toml"), mixed, scheduler="synchronous", quiet=True)
    manifest = plot_study(mixed, formats=("png",))  # cutoff and voronoi rows side by side
    assert any(k.endswith("_cutoff/fig9") and v["files"] for k, v in manifest.items())
    assert any(k.endswith("_voronoi/fig9") and v["files"] for k, v in manifest.items())
