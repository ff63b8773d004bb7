"""export-oofem: the deck, the refusals, and (marked ``oofem``) D_e re-measured by OOFEM."""

from __future__ import annotations

import importlib.util
import json
import sys

import numpy as np
import pytest

from micromacro import homogenize, links, read_packing
from micromacro.cli import main
from micromacro.core.packing import Packing
from micromacro.engines.oofem import (
    OofemModel,
    check_oofem,
    location_codes,
    oofem_deck,
    remeasure,
    run_deck,
)
from micromacro.errors import InputError
from micromacro.io import write_packing
from tests.lattices import random_dense
from tests.test_engines import POLY

needs_oofem = pytest.mark.skipif(
    importlib.util.find_spec("oofem") is None, reason="the oofem package is not installed"
)


@pytest.fixture(scope="module")
def cube():
    return random_dense(200, seed=1)


@pytest.fixture(scope="module")
def ortho(cube):
    """The cube packing stretched into an orthorhombic cell."""
    s = np.array([1.0, 1.1, 0.9])
    return Packing(cube.positions * s, np.diag(cube.cell.matrix) * s, 1.0)


@pytest.fixture(scope="module")
def poly():
    return read_packing(POLY)


def test_location_codes():
    shift = np.array([[0, 0, 0], [-1, -1, -1], [0, 0, -1], [0, 0, 1], [1, 1, 1], [1, 0, 0]])
    assert location_codes(shift).tolist() == [0, 1, 13, 14, 26, 22]


def _shoelace(poly, n):
    """Area of a planar polygon with normal n."""
    return 0.5 * abs(
        sum(np.dot(np.cross(poly[k], poly[(k + 1) % len(poly)]), n) for k in range(len(poly)))
    )


def test_deck_holds_the_network(cube):
    net = links(cube, 1.3)
    deck = oofem_deck(cube, net, OofemModel(2.0, 0.4, 0.3, 1.5), "case.out").splitlines()
    assert deck[0] == "case.out" and "LinearStatic nsteps 6 nmodules 0" in deck
    assert sum(line.startswith("lattice3dboundary ") for line in deck) == int(net.periodic.sum())
    assert sum(line.startswith("lattice3d ") for line in deck) == int((~net.periodic).sum())
    control = [line for line in deck if "dofidmask 6 31 32 33 40 41 42" in line]
    edges = [float(v) for v in control[0].split()[4:7]]
    assert edges == pytest.approx(np.diag(cube.cell.matrix).tolist(), rel=1e-15)
    first = next(line for line in deck if line.startswith("lattice3d ")).split()
    k = int(first[1]) - 1
    poly = np.array([float(v) for v in first[first.index("polycoords") + 2 :]]).reshape(-1, 3)
    assert _shoelace(poly, net.normal[k]) == pytest.approx(net.area[k], rel=1e-12)
    mid = cube.positions[net.i[k]] + 0.5 * net.d[k]
    assert poly.mean(axis=0) == pytest.approx(mid, abs=1e-12)
    material = next(line for line in deck if line.startswith("latticelinearelastic"))
    assert " e 2.0 a1 0.2 " in material


def test_refusals(cube, poly):
    H = np.diag(cube.cell.matrix) * np.eye(3)
    H[0, 1] = 1.0  # b tilted: triclinic
    tri = Packing(cube.positions, H, 1.0)
    cases = [
        (links(tri, 1.3), "triclinic"),
        (links(poly, 1.3, link_rule="gap"), "--link-rule paper"),
        (links(cube, 1.3, link_rule="yade-cpm"), "--link-rule paper"),
        (links(poly, network="laguerre"), "--link-rule oofem-lattice"),
    ]
    for net, remedy in cases:
        with pytest.raises(InputError, match=remedy) as err:
            check_oofem(net)
        assert "\n" not in str(err.value)
    check_oofem(links(cube, 1.3, link_rule="gap"))  # = paper for equal radii
    with pytest.raises(InputError, match="--kt-ks 1.5"):
        OofemModel(1.0, 0.2, 0.3, 1.0)
    with pytest.raises(InputError, match="k_S > 0"):
        OofemModel(1.0, 0.0)


def test_cli_refusals_are_one_line(poly, tmp_path, capsys):
    args = ["export-oofem", str(POLY), "--rint-ratio", "1.3", "--ks", "0.2", "-o"]
    assert main([*args, str(tmp_path / "a.in"), "--link-rule", "gap"]) == 2
    assert main([*args, str(tmp_path / "a.in"), "--kb-kn", "1", "--kt-ks", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("micromacro: error: ") for line in err)
    assert not (tmp_path / "a.in").exists()


def test_the_deck_never_names_itself_as_its_output(tmp_path, capsys):
    """``-o case.out``: the deck named case.out as OOFEM's output file, so a run wrote
    OOFEM's output over the deck."""
    for name, output in [
        ("case.out", "case.out.out"),
        ("case.in", "case.out"),
        ("case", "case.out"),
    ]:
        deck = tmp_path / name
        argv = ["export-oofem", str(POLY), "--rint-ratio", "1.3", "--ks-kn", "0.2", "--quiet"]
        assert main([*argv, "-o", str(deck)]) == 0
        assert deck.read_text().splitlines()[0] == output


def test_missing_oofem_gives_the_install_command(cube, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "oofem", None)  # import oofem -> ImportError
    with pytest.raises(InputError, match=r"pip install 'micromacro\[oofem\]'"):
        run_deck(str(tmp_path / "x.in"), np.ones(3), 1.0)
    path = tmp_path / "cube.txt"
    write_packing(cube, path)
    argv = ["export-oofem", str(path), "--rint-ratio", "1.3", "--ks", "0.2", "--run", "-o"]
    assert main([*argv, str(tmp_path / "case.in")]) == 2
    assert "pip install 'micromacro[oofem]'" in capsys.readouterr().err
    assert (tmp_path / "case.in").exists()  # the deck is written before the run


def _agreement(packing, net, model, tmp_path):
    deck = tmp_path / "case.in"
    deck.write_text(oofem_deck(packing, net, model, "case.out"))
    return remeasure(packing, net, model, str(deck))


@pytest.mark.oofem
@needs_oofem
def test_oofem_paper_model_on_a_cube(cube, tmp_path):
    res = _agreement(cube, links(cube, 1.3), OofemModel(1.0, 0.2), tmp_path)
    assert res["relative_difference"] < 1e-8
    assert (tmp_path / "case.out").read_text().count("Output for time") == 6


@pytest.mark.oofem
@needs_oofem
def test_oofem_sphere_model_with_moment_springs(poly, tmp_path):
    net = links(poly, 1.3, link_rule="paper", area="mean")
    res = _agreement(poly, net, OofemModel(1.0, 0.2, 0.4, 2.0), tmp_path)
    assert res["relative_difference"] < 1e-8


@pytest.mark.oofem
@needs_oofem
@pytest.mark.parametrize("network, rule", [("voronoi", "facet"), ("laguerre", "oofem-lattice")])
def test_oofem_facet_networks(ortho, poly, tmp_path, network, rule):
    packing = ortho if network == "voronoi" else poly
    net = links(packing, network=network, link_rule=rule)
    res = _agreement(packing, net, OofemModel(1.0, 0.3), tmp_path)
    assert res["relative_difference"] < 1e-8
    D_mm = homogenize(net, kn=1.0, ks=0.3).D
    assert np.abs(np.array(res["D_micromacro"]) - D_mm).max() < 1e-5 * np.abs(D_mm).max()


@pytest.mark.oofem
@needs_oofem
def test_cli_run(ortho, tmp_path, capsys):
    path = tmp_path / "ortho.txt"
    write_packing(ortho, path)
    argv = ["export-oofem", str(path), "--network", "voronoi", "--kn", "2", "--ks", "0.5"]
    assert main([*argv, "-o", str(tmp_path / "case.in"), "--run"]) == 0
    out = capsys.readouterr().out
    assert "max|D - D_micromacro| / max|D_micromacro| = " in out
    result = json.loads((tmp_path / "case.result.json").read_text())
    assert np.array(result["D_oofem"]).shape == (6, 6) and result["relative_difference"] < 1e-8
    strict = [*argv, "-o", str(tmp_path / "b.in"), "--run", "--tolerance", "1e-300"]
    assert main(strict) == 1


@pytest.mark.oofem
@needs_oofem
def test_cli_run_quiet_prints_nothing(cube, tmp_path, capfd):
    """--quiet: OOFEM's own console output (written by the library to fd 1) goes to
    DECK.log, and nothing reaches the terminal."""
    path = tmp_path / "cube.txt"
    write_packing(cube, path)
    deck = tmp_path / "case.in"
    argv = ["export-oofem", str(path), "--rint-ratio", "1.3", "--kn", "1", "--ks", "0.2"]
    assert main([*argv, "-o", str(deck), "--run", "--quiet"]) == 0
    out = capfd.readouterr()
    assert out.out == "" and out.err == ""
    assert "Real time consumed" in (tmp_path / "case.in.log").read_text()


def test_calibrate_engine_oofem_prints_the_records():
    from micromacro.engines import EngineModel, engine_parameters

    out = engine_parameters("oofem", EngineModel(2.0, 0.4, 1.3, kb_kn=0.3, kt_ks=1.5), warn=False)
    assert out.mismatch is None and "latticecs 1 material 1" in out.text
    assert "latticelinearelastic 1 d 0. talpha 0. e 2.0 a1 0.2 a2 " in out.text
    assert out.params["a2"] == pytest.approx(0.3 * 0.9977253085256835, rel=1e-12)
    bad = engine_parameters("oofem", EngineModel(2.0, 0.4, 1.3, link_rule="yade-cpm"), warn=False)
    assert "different model" in bad.mismatch
    twist = engine_parameters("oofem", EngineModel(2.0, 0.4, 1.3, kb_kn=0.3, kt_ks=0.3), warn=False)
    assert "one a2" in twist.mismatch


def _simple_cubic(n=4):
    """An n^3 simple cubic lattice (spacing 2, radius 1): singular without moment springs."""
    grid = np.indices((n, n, n)).reshape(3, -1).T * 2.0
    return Packing(grid, 2.0 * n, 1.0)


def test_a_singular_oofem_solve_is_a_clear_error(poly, tmp_path, monkeypatch, capsys):
    """OOFEM's skyline solver gives NaN for a singular stiffness: --run printed 'differs
    from micromacro's by nan ... above --tolerance' (exit 1) and wrote NaN into the
    result file. Now one line naming the cause and the cure, exit 2, no result file."""
    import micromacro.engines.oofem as oo

    monkeypatch.setattr(oo, "run_deck", lambda *a: np.full((6, 6), np.nan))
    argv = ["export-oofem", str(POLY), "--rint-ratio", "1.0", "--ks-kn", "0.2", "--run", "-o"]
    assert main([*argv, str(tmp_path / "case.in")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("micromacro: error: OOFEM's solve failed")
    assert "3 particles with one link" in err and "--kb-kn" in err and "nan" not in err
    assert not (tmp_path / "case.result.json").exists()
    cube = _simple_cubic()
    model = OofemModel(1.0, 0.2)
    with pytest.raises(InputError, match="mechanism.*moment springs"):
        remeasure(cube, links(cube, 1.05), model, str(tmp_path / "case.in"))


@pytest.mark.oofem
@needs_oofem
def test_oofem_on_a_simple_cubic_lattice_says_why_it_fails(tmp_path, capsys):
    """The checkerboard mechanism of an even simple cubic lattice: OOFEM's D_e is NaN."""
    path = tmp_path / "sc.txt"
    write_packing(_simple_cubic(), path)
    argv = ["export-oofem", str(path), "--rint-ratio", "1.05", "--ks-kn", "0.2", "--run"]
    assert main([*argv, "-o", str(tmp_path / "sc.in")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "mechanism" in err
    assert not (tmp_path / "sc.result.json").exists()


def _facet_calibration(network, link_rule, **kw):
    from tests.test_engines import _calibration

    base = dict(rint_ratio=None, network=network, link_rule=link_rule, area="facet")
    return _calibration(**(base | kw))


def test_calibrate_engine_oofem_on_facet_networks():
    """OOFEM's lattice3d is the engine of the facet networks (export-oofem writes their
    decks), but calibrate --network voronoi --engine oofem ended, after the calibration,
    in 'the engines run cutoff networks'."""
    from micromacro.engines import EngineModel, engine_parameters

    out = _facet_calibration("voronoi", "facet").for_engine("oofem")
    assert out.mismatch is None and "voronoi network (one link per facet" in out.text
    assert "f = " not in out.text and "a2 = kb_kn (export-oofem writes the facet" in out.text
    model = EngineModel(2.0, 0.6, None, "facet", "facet", kb_kn=0.3, kt_ks=1.0, network="voronoi")
    assert engine_parameters("oofem", model, warn=False).params["a2"] == 0.3  # own moments
    lag = _facet_calibration("laguerre", "oofem-lattice").for_engine("oofem")
    assert lag.mismatch is None
    with pytest.warns(UserWarning, match="--link-rule oofem-lattice"):
        _facet_calibration("laguerre", "facet").for_engine("oofem")
    with pytest.raises(InputError, match="only oofem"):
        _facet_calibration("voronoi", "facet").for_engine("yade-cpm")


@pytest.mark.parametrize(
    "flags, rule",
    [(["--network", "voronoi"], "facet"), (["--network", "laguerre"], "oofem-lattice")],
)
def test_cli_calibrate_facets_for_oofem(monkeypatch, capsys, flags, rule):
    """--engine oofem implies OOFEM's facet rule; other engines are refused before work."""
    import micromacro.calibration as cal_mod

    seen = {}

    def fake(*a, **k):
        seen.update(k)
        return _facet_calibration(k["network"], k["link_rule"], timings={"total": 1})

    monkeypatch.setattr(cal_mod, "calibrate", fake)
    monkeypatch.setattr("micromacro.cli.calibrate.summary_text", lambda cal: "summary")
    args = ["calibrate", "--E", "30e9", "--nu", "0.15", "--psd", "uniform:0.3", *flags]
    assert main([*args, "--engine", "oofem"]) == 0
    printed = capsys.readouterr()
    assert seen["link_rule"] == rule and "latticelinearelastic 1" in printed.out
    assert "different model" not in printed.err
    seen.clear()
    assert main([*args, "--engine", "yade-cpm"]) == 2 and not seen  # refused before work
    assert "only oofem (lattice3d) runs facet networks" in capsys.readouterr().err
