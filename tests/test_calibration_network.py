"""``calibrate --network voronoi|laguerre``: the relation ν(k_S/k_N) of facet networks."""

from __future__ import annotations

import json

import pytest

from micromacro.calibration import calibrate
from micromacro.calibration.cache import get_packing
from micromacro.cli import main
from micromacro.core.homogenization import homogenize
from micromacro.core.network import links
from micromacro.errors import InputError

N = 120  # a tessellation needs no R_int: small cells are fine


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    d = tmp_path_factory.mktemp("packings")
    for s in range(2):
        get_packing(N, s, d)
    return d


def test_voronoi_round_trip(cache):
    kn0, ks0 = 3.0, 0.9
    p = get_packing(N, 0, cache)
    res = homogenize(links(p, network="voronoi"), kn=kn0, ks=ks0, positions=p.positions)
    cal = calibrate(
        res.E_mean, res.nu_mean, n=N, seeds=[0], verify_seeds=[1], cache=cache,
        progress=False, network="voronoi",
    )  # fmt: skip
    assert cal.rint_ratio is None and cal.network == "voronoi"
    assert cal.link_rule == "facet" and cal.area == "facet"
    assert cal.ks_kn == pytest.approx(ks0 / kn0, rel=1e-5)
    assert cal.kn == pytest.approx(kn0, rel=1e-5)
    assert abs(cal.verified["nu_mean"] - res.nu_mean) < 0.02
    assert cal.analytic["prefactor"] == pytest.approx(1.0, abs=1e-12)  # Σ A L / 3V = 1
    assert cal.to_dict()["input"]["network"] == "voronoi"
    assert "network=voronoi" in repr(cal)


def test_network_inputs():
    with pytest.raises(InputError, match="takes no rint_ratio"):
        calibrate(1.0, 0.2, 1.6, n=N, network="laguerre", progress=False)
    with pytest.raises(InputError, match="needs rint_ratio"):
        calibrate(1.0, 0.2, n=N, progress=False)
    with pytest.raises(InputError, match="sphere rule"):
        calibrate(1.0, 0.2, n=N, network="voronoi", link_rule="gap", progress=False)


def test_cli_laguerre(cache, tmp_path, capsys):
    out = tmp_path / "cal.json"
    args = ["calibrate", "--E", "10", "--nu", "0.15", "--network", "laguerre", "--n", str(N)]
    args += ["--seeds", "1", "--verify-seeds", "0", "--cache", str(cache), "--quiet"]
    assert main(args + ["--json", str(out), "--link-rule", "oofem-lattice"]) == 0
    doc = json.loads(out.read_text())
    assert doc["input"]["network"] == "laguerre" and doc["input"]["rint_ratio"] is None
    assert doc["input"]["link_rule"] == "oofem-lattice"
    assert (
        main(
            ["calibrate", "--E", "1", "--nu", "0.2", "--network", "voronoi"]
            + ["--rint-ratio", "1.6"]
        )
        == 2
    )
    assert "takes no --rint-ratio" in capsys.readouterr().err
