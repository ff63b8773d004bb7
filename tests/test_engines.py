"""Engine parameters (micromacro.engines), ``calibrate --engine`` and ``export-yade``.

The parameter blocks are executed against a fake YADE namespace that records what they
set; the link table is checked against a brute-force neighbour search written here. The
tests marked ``yade`` run the exported check script in YADE (skipped without ``yade``
on PATH; ``make crosscheck`` installs it).
"""

from __future__ import annotations

import ast
import importlib.util
import itertools
import json
import math
import shutil
import subprocess
import sys
import time
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from micromacro import Cell, Packing, homogenize, links, read_packing
from micromacro.calibration import Calibration
from micromacro.cli import main
from micromacro.engines import (
    TABLE_COLUMNS,
    EngineMismatchWarning,
    EngineModel,
    check_script,
    engine_parameters,
)
from micromacro.engines.yade import yade_blocks
from micromacro.errors import InputError

POLY = Path(__file__).parent / "data" / "poly150_uniform03.txt"  # pack --n 150 --psd uniform:0.3
F = 1.5
YADE_RULES = ("gap", "yade-cpm", "yade-cpm-noratchet", "yade-cohfrict")


@pytest.fixture(scope="module")
def poly():
    return read_packing(POLY)


def _brute_links(p, f):
    """Every (i, j, k) with |x_j + kC - x_i| <= f (R_i + R_j), i < j, over all 27 images."""
    x, r, c = p.positions, np.asarray(p.radii), p.cell.edge
    out = {}
    for k in itertools.product((-1, 0, 1), repeat=3):
        d = x[None, :, :] + np.array(k) * c - x[:, None, :]
        length = np.linalg.norm(d, axis=2)
        hit = np.argwhere(length <= f * (r[:, None] + r[None, :]))
        for i, j in hit:
            if i < j:
                out[(int(i), int(j), *k)] = float(length[i, j])
    return out


def _area(rule, a, b):
    rad = {"min": min(a, b), "mean": 0.5 * (a + b), "harmonic": 2 * a * b / (a + b)}[rule]
    return math.pi * rad**2


@pytest.mark.parametrize("area", ["min", "mean"])
def test_table_matches_brute_force_links(poly, area):
    kn, ks = 3.0, 0.7
    model = EngineModel(kn, ks, F, "gap", area, "uniform:0.3")
    table = engine_parameters("table", model, poly).table
    assert tuple(table.columns) == TABLE_COLUMNS
    brute = _brute_links(poly, F)
    rows = {(int(t.i), int(t.j), int(t.kx), int(t.ky), int(t.kz)): t for t in table.itertuples()}
    assert set(rows) == set(brute)
    r = np.asarray(poly.radii)
    for key, t in rows.items():
        A = _area(area, r[key[0]], r[key[1]])
        assert t.L0 == pytest.approx(brute[key], rel=1e-13)
        assert t.A == pytest.approx(A, rel=1e-13)
        assert t.kn == pytest.approx(kn * A / brute[key], rel=1e-12)
        assert t.ks == pytest.approx(ks * A / brute[key], rel=1e-12)


def test_table_files_round_trip(poly, tmp_path):
    import pyarrow.parquet as pq

    params = engine_parameters("table", EngineModel(1.0, 0.2, F, "yade-cpm", psd="u"), poly)
    written = params.write(tmp_path / "links.csv")
    assert written == [str(tmp_path / "links.parquet"), str(tmp_path / "links.csv")]
    back_csv = pd.read_csv(written[1])
    back_pq = pd.read_parquet(written[0])
    pd.testing.assert_frame_equal(back_pq, params.table)
    np.testing.assert_array_equal(back_csv.to_numpy(), params.table.to_numpy())  # %.17g
    meta = json.loads(pq.read_schema(written[0]).metadata[b"micromacro"])
    assert meta["link_rule"] == "yade-cpm" and meta["k_S"] == 0.2 and meta["rint_ratio"] == F
    assert f"{len(params.table)} links" in params.text


class _Rec:
    """A fake YADE object: keeps positional arguments and keyword attributes."""

    def __init__(self, *args, **kw):
        self.args = args
        self.__dict__.update(kw)


class _FakeO:
    """Enough of YADE's Omega for the parameter blocks; records the state at O.step()."""

    def __init__(self, interactions=(), bodies=()):
        self.engines, self.interactions, self.bodies = [], list(interactions), list(bodies)
        self.at_step = []

    def step(self):
        bo1 = self.engines[1].args[0][0]
        ig2 = self.engines[2].args[0][0]
        newton = self.engines[-1]
        self.at_step.append((bo1.aabbEnlargeFactor, ig2.interactionDetectionFactor, newton.dead))


def _run_blocks(engine, model, interactions=(), bodies=()):
    """Execute the material and links blocks in a fake YADE namespace."""
    names = (
        "CpmMat CohFrictMat Bo1_Sphere_Aabb Ig2_Sphere_Sphere_ScGeom Ig2_Sphere_Sphere_ScGeom6D "
        "Ip2_CpmMat_CpmMat_CpmPhys Ip2_CohFrictMat_CohFrictMat_CohFrictPhys "
        "Law2_ScGeom_CpmPhys_Cpm Law2_ScGeom6D_CohFrictPhys_CohesionMoment ForceResetter "
        "InsertionSortCollider InteractionLoop NewtonIntegrator"
    ).split()
    ns = {n: type(n, (_Rec,), {}) for n in names}
    ns |= {"O": _FakeO(interactions, bodies), "Vector3": lambda *a: a}
    blocks = yade_blocks(engine, model)
    exec(blocks["material"], ns)
    exec(blocks["links"], ns)
    return ns, blocks


@pytest.mark.parametrize("rule, ratchet", [("yade-cpm", True), ("yade-cpm-noratchet", False)])
def test_cpm_block(rule, ratchet):
    model = EngineModel(2.5e10, 0.4e10, 1.3, rule, "min", "uniform:0.3")
    ns, blocks = _run_blocks("yade-cpm", model)
    mat, ig2, bo1 = ns["mat"], ns["ig2"], ns["bo1"]
    assert type(mat).__name__ == "CpmMat"
    assert mat.young == 2.5e10 and mat.poisson == pytest.approx(0.16, rel=1e-15)
    assert type(ig2).__name__ == "Ig2_Sphere_Sphere_ScGeom"
    assert ig2.avoidGranularRatcheting is ratchet and blocks["mismatch"] is None
    assert ns["O"].at_step == [(1.3, 1.3, True)]  # links made with f, nothing moving
    assert (bo1.aabbEnlargeFactor, ig2.interactionDetectionFactor) == (1.0, 1.0)
    assert not ns["newton"].dead
    assert blocks["params"]["CpmMat.poisson"] == model.ks_kn


@pytest.mark.parametrize(
    "rule, ratchet, area", [("gap", False, "mean"), ("yade-cohfrict", True, "harmonic")]
)
def test_cohfrict_block_sets_per_link_stiffness(poly, rule, ratchet, area):
    net = links(poly, F)
    r = np.asarray(poly.radii)
    bodies = [SimpleNamespace(shape=SimpleNamespace(radius=float(v))) for v in r]
    inter = [
        SimpleNamespace(
            id1=int(a),
            id2=int(b),
            geom=SimpleNamespace(penetrationDepth=r[a] + r[b] - L),
            phys=SimpleNamespace(),
        )
        for a, b, L in zip(net.i, net.j, net.length)
    ]
    model = EngineModel(3.0, 0.6, F, rule, area, "uniform:0.3")
    ns, blocks = _run_blocks("yade-cohfrict", model, inter, bodies)
    assert ns["ig2"].avoidGranularRatcheting is ratchet and blocks["mismatch"] is None
    assert type(ns["ig2"]).__name__ == "Ig2_Sphere_Sphere_ScGeom6D"
    assert ns["mat"].momentRotationLaw is False
    for x, L in zip(inter, net.length):
        A = _area(area, r[x.id1], r[x.id2])
        assert x.phys.kn == pytest.approx(3.0 * A / L, rel=1e-12)
        assert x.phys.ks == pytest.approx(0.6 * A / L, rel=1e-12)
        assert x.phys.unp == x.geom.penetrationDepth
        assert x.phys.normalForce == (0, 0, 0) == x.phys.shearForce


@pytest.mark.parametrize(
    "engine, rule, area, psd, bad",
    [
        ("yade-cpm", "paper", "min", "uniform:0.3", True),
        ("yade-cpm", "gap", "min", "uniform:0.3", True),
        ("yade-cpm", "yade-cohfrict", "min", None, True),
        ("yade-cpm", "yade-cpm", "mean", "uniform:0.3", True),
        ("yade-cpm", "yade-cpm", "mean", None, False),  # every area is pi R^2
        ("yade-cohfrict", "paper", "min", "uniform:0.3", True),
        ("yade-cohfrict", "paper", "min", None, False),  # paper = gap for equal spheres
        ("yade-cohfrict", "yade-cpm", "min", None, True),
        ("yade-cohfrict", "gap", "harmonic", "uniform:0.3", False),
    ],
)
def test_mismatch_is_said(engine, rule, area, psd, bad):
    model = EngineModel(1.0, 0.2, F, rule, area, psd)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        params = engine_parameters(engine, model)
    hits = [w for w in caught if issubclass(w.category, EngineMismatchWarning)]
    assert bool(hits) is bad and (params.mismatch is not None) is bad
    assert ("# WARNING:" in params.text) is bad
    compile(params.text, "<block>", "exec")  # the whole text is valid Python
    if rule == "paper" and psd is None:
        assert params.params["avoidGranularRatcheting"] is False


def test_unknown_engine_and_table_without_packing():
    with pytest.raises(
        InputError, match="allowed: yade-cpm, yade-cohfrict, oofem, lammps-bpm, pfc-pbond, table"
    ):
        engine_parameters("lammps", EngineModel(1.0, 0.2, F))
    with pytest.raises(InputError, match="needs a packing"):
        engine_parameters("table", EngineModel(1.0, 0.2, F))


def _script_data(text):
    """The DATA literal of a check script."""
    for node in ast.parse(text).body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "DATA":
            return ast.literal_eval(node.value)
    raise AssertionError("no DATA in the script")


@pytest.mark.parametrize("rule", YADE_RULES)
def test_check_script_embeds_micromacro(poly, rule):
    text = check_script(poly, F, 2.0, 0.5, link_rule=rule, source=POLY.name)
    data = _script_data(text)
    net = links(poly, F, link_rule=rule)
    res = homogenize(net, kn=2.0, ks=0.5, rtol=1e-10)
    np.testing.assert_allclose(data["D"], res.D, rtol=1e-8, atol=1e-10 * np.abs(res.D).max())
    assert {tuple(x) for x in data["link_list"]} == set(_brute_links(poly, F))
    np.testing.assert_array_equal(np.array(data["spheres"])[:, :3], poly.positions)
    np.testing.assert_array_equal(np.array(data["spheres"])[:, 3], poly.radii)
    engine = "yade-cpm" if rule.startswith("yade-cpm") else "yade-cohfrict"
    blocks = yade_blocks(engine, EngineModel(2.0, 0.5, F, rule, "min", "x"))
    assert data["engine"] == engine and data["links_setup"] == blocks["links"]
    assert data["strain"] == 1e-6 and data["tolerance"] == 1e-4
    compile(text, "check.py", "exec")


def test_check_script_refuses_what_yade_cannot_run(poly):
    with pytest.raises(InputError, match="no YADE law runs the link rule 'paper'"):
        check_script(poly, F, 1.0, 0.2, link_rule="paper")
    with pytest.raises(InputError, match="not the area rule 'mean'"):
        check_script(poly, F, 1.0, 0.2, link_rule="yade-cpm", area="mean")
    with pytest.raises(InputError, match="kn > 0"):
        check_script(poly, F, 0.0, 0.2)


def _calibration(**kw):
    base = dict(
        E=30e9, nu=0.2, rint_ratio=F, kn=2.1e10, ks=4.0e9, ks_kn=4.0e9 / 2.1e10,
        kn_std=2e8, ks_std=5e7, ks_kn_std=0.004, kn_sem=1e8, ks_sem=2e7, ks_kn_sem=0.002,
        N=150, seeds=[0, 1], per_packing=[{}, {}], analytic={}, reachable={}, relation=[],
        method="on-demand", psd="uniform:0.3", link_rule="yade-cpm",
        verified={"seeds": [2], "E_mean": 3.01e10, "E_std": math.nan, "nu_mean": 0.199,
                  "nu_std": math.nan},
    )  # fmt: skip
    return Calibration(**(base | kw))


def test_for_engine_echoes_the_record(poly):
    cal = _calibration()
    params = cal.for_engine("yade-cpm")
    for piece in (
        "E = 3e+10, nu = 0.2", "k_N 2e+08", "E = 3.01e+10", "grading uniform:0.3",
        "f = 1.5", "area min", "link rule yade-cpm", f"young={cal.kn!r}",
        f"poisson={cal.ks / cal.kn!r}", "avoidGranularRatcheting=True",
    ):  # fmt: skip
        assert piece in params.text
    table = cal.for_engine("table", poly)
    assert len(table.table) == links(poly, F).count and "link rule yade-cpm" in table.text
    with pytest.warns(EngineMismatchWarning, match="different model"):
        _calibration(link_rule="paper").for_engine("yade-cpm")


def test_cli_calibrate_engine(monkeypatch, tmp_path, capsys):
    import micromacro.calibration as cal_mod

    monkeypatch.setattr(cal_mod, "calibrate", lambda *a, **k: _calibration(timings={"total": 1}))
    monkeypatch.setattr("micromacro.cli.calibrate.summary_text", lambda cal: "summary")
    out = tmp_path / "cpm.py"
    args = ["calibrate", "--E", "30e9", "--nu", "0.2", "--rint-ratio", "1.5", "--psd",
            "uniform:0.3", "--link-rule", "yade-cpm"]  # fmt: skip
    assert main([*args, "--engine", "yade-cpm", "--engine-out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "CpmMat(young=" in printed and out.read_text() in printed
    assert main([*args, "--engine", "table", "--packing", str(POLY), "--engine-out",
                 str(tmp_path / "t")]) == 0  # fmt: skip
    assert len(pd.read_csv(tmp_path / "t.csv")) == links(read_packing(POLY), F).count
    assert f"packing (i, j number its spheres): {POLY}" in capsys.readouterr().out
    meta = json.loads(pq.read_schema(tmp_path / "t.parquet").metadata[b"micromacro"])
    assert meta["packing"]["source"] == str(POLY)  # which packing the table is of
    assert main([*args, "--engine", "bogus"]) == 2
    assert main([*args, "--engine-out", str(out)]) == 2  # needs --engine
    err = capsys.readouterr().err
    assert "unknown engine 'bogus'" in err and "needs --engine" in err
    assert main([*args, "--engine", "yade-cpm", "--packing", str(POLY)]) == 0  # issue 28.7


@pytest.mark.parametrize(
    "flags, rules, warned",
    [
        (["--engine", "yade-cpm"], ("yade-cpm", "min"), False),
        (["--engine", "yade-cohfrict"], ("yade-cohfrict", "min"), False),
        (["--engine", "yade-cohfrict", "--area", "mean"], ("yade-cohfrict", "mean"), False),
        (["--engine", "table"], ("paper", "min"), False),
        (["--engine", "yade-cpm", "--link-rule", "paper"], ("paper", "min"), True),
        (["--engine", "yade-cpm", "--area", "mean"], ("yade-cpm", "mean"), True),
        ([], ("paper", "min"), False),
    ],
)
def test_cli_engine_implies_its_rules(monkeypatch, capsys, flags, rules, warned):
    import micromacro.calibration as cal_mod

    seen = {}

    def fake(*a, **k):
        seen.update(k)
        return _calibration(link_rule=k["link_rule"], area=k["area"], timings={"total": 1})

    monkeypatch.setattr(cal_mod, "calibrate", fake)
    monkeypatch.setattr("micromacro.cli.calibrate.summary_text", lambda cal: "summary")
    args = ["calibrate", "--E", "30e9", "--nu", "0.2", "--rint-ratio", "1.5", "--psd",
            "uniform:0.3", *flags]  # fmt: skip
    if "table" in flags:
        args += ["--packing", str(POLY)]
    assert main(args) == 0
    assert (seen["link_rule"], seen["area"]) == rules
    assert ("different model" in capsys.readouterr().err) is warned


def test_cli_export_yade(tmp_path, capsys):
    out = tmp_path / "check.py"
    argv = ["export-yade", str(POLY), "--rint-ratio", "1.5", "--kn", "2", "--ks", "0.5"]
    assert main([*argv, "--link-rule", "gap", "-o", str(out)]) == 0
    data = _script_data(out.read_text())
    assert data["engine"] == "yade-cohfrict" and data["kn"] == 2.0 and data["ks"] == 0.5
    assert "avoidGranularRatcheting=False" in capsys.readouterr().out
    assert main([*argv, "--link-rule", "paper", "-o", str(tmp_path / "x.py")]) == 2
    assert main([*argv, "-o", str(tmp_path / "no" / "x.py")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "'paper'" in err[0] and "does not exist" in err[1]
    assert not (tmp_path / "x.py").exists()


@pytest.mark.parametrize("on_path", [True, False])
def test_cli_export_yade_says_how_to_get_yade(tmp_path, capsys, monkeypatch, on_path):
    """Without YADE on PATH the command said only 'run it with: yade ...'."""
    import micromacro.cli.export_yade as cli

    monkeypatch.setattr(cli.shutil, "which", lambda name: "/usr/bin/yade" if on_path else None)
    argv = ["export-yade", str(POLY), "--rint-ratio", "1.5", "--ks-kn", "0.2"]
    assert main([*argv, "-o", str(tmp_path / "check.py")]) == 0
    out = capsys.readouterr().out
    assert "run it with: yade -n -x -j1" in out
    assert ("apt-get install -y yade" in out) is not on_path


# --- YADE itself -------------------------------------------------------------------------

needs_yade = pytest.mark.skipif(shutil.which("yade") is None, reason="yade is not on PATH")


@pytest.mark.yade
@needs_yade
@pytest.mark.parametrize("rule", YADE_RULES)
def test_yade_remeasures_D(poly, tmp_path, rule):
    """YADE's dynamic D_e of the exported script equals micromacro's to 1e-4 relative."""
    script = tmp_path / "check.py"
    script.write_text(check_script(poly, F, 1.0, 0.2, link_rule=rule, source=POLY.name))
    t0 = time.perf_counter()
    run = subprocess.run(
        ["yade", "-n", "-x", "-j1", str(script), str(tmp_path / "out.json")],
        cwd=tmp_path, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    wall = time.perf_counter() - t0
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    got = json.loads((tmp_path / "out.json").read_text())
    D, Dm = np.array(got["D"]), np.array(got["micromacro"]["D"])
    rel = np.abs(D - Dm).max() / np.abs(Dm).max()
    assert rel < 1e-4 and got["rel_diff_D"] == pytest.approx(rel)
    assert got["E_mean"] == pytest.approx(got["micromacro"]["E_mean"], rel=1e-4)
    print(f"{rule}: |dD|/|D| = {rel:.2e}, YADE {wall:.1f} s, micromacro "
          f"{got['micromacro_seconds']:.3f} s")  # fmt: skip


@pytest.mark.yade
@needs_yade
def test_the_yade_check_takes_the_same_steps_in_any_unit_of_length(poly, tmp_path):
    """The masses' stiffness rows added k_S·b to k_N: 150 spheres took 12 240 steps at
    R = 1 and 233 740 with the lengths times 0.002 (2-mm grains in metres)."""
    steps = []
    for s in (1.0, 2e-3):
        small = Packing(poly.positions * s, Cell(poly.cell.matrix * s), radii=poly.radii * s)
        script = tmp_path / f"check{s:g}.py"
        script.write_text(check_script(small, F, 2.1e10, 0.19 * 2.1e10,
                                       link_rule="yade-cpm-noratchet", source="unit"))  # fmt: skip
        out = tmp_path / f"out{s:g}.json"
        run = subprocess.run(["yade", "-n", "-x", "-j1", str(script), str(out)], cwd=tmp_path,
                             capture_output=True, text=True, timeout=600)  # fmt: skip
        assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
        steps.append(json.loads(out.read_text())["steps"])
    assert abs(steps[1] - steps[0]) <= 0.1 * steps[0], steps


@pytest.mark.yade
@needs_yade
@pytest.mark.parametrize("rule", ["gap", "yade-cpm"])
def test_yade_remeasures_D_in_a_triclinic_cell(poly, tmp_path, rule):
    """Issue 24: the exported script sets O.cell.hSize from H; YADE's D_e equals ours."""
    F_shear = np.array([[1.0, 0.2, 0.05], [0.0, 1.0, -0.1], [0.03, 0.0, 1.0]])
    tri = poly.transformed(F_shear)
    assert tri.cell.kind == "triclinic"
    script = tmp_path / "check.py"
    script.write_text(check_script(tri, F, 1.0, 0.2, link_rule=rule, source="tri"))
    run = subprocess.run(
        ["yade", "-n", "-x", "-j1", str(script), str(tmp_path / "out.json")],
        cwd=tmp_path, capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    got = json.loads((tmp_path / "out.json").read_text())
    D, Dm = np.array(got["D"]), np.array(got["micromacro"]["D"])
    assert np.abs(D - Dm).max() / np.abs(Dm).max() < 1e-4


@pytest.mark.yade
@needs_yade
def test_yade_check_fails_when_the_numbers_differ(poly, tmp_path):
    """The check exits 1 when micromacro's embedded D_e is not YADE's (a 1 % bigger k_N)."""
    text = check_script(poly, F, 1.0, 0.2, link_rule="yade-cpm", tolerance=1e-3)
    text = text.replace("mat = CpmMat(young=1.0,", "mat = CpmMat(young=1.01,", 1)
    assert "young=1.01" in text
    script = tmp_path / "check.py"
    script.write_text(text)
    run = subprocess.run(
        ["yade", "-n", "-x", "-j1", str(script)], cwd=tmp_path, capture_output=True, text=True,
        timeout=600,
    )  # fmt: skip
    assert run.returncode == 1, run.stdout[-2000:] + run.stderr[-2000:]
    assert "differ by more than the tolerance" in run.stderr


@pytest.mark.skipif(
    importlib.util.find_spec("yade") is not None, reason="yade is importable: the script would run"
)
def test_check_script_run_by_python_says_run_it_by_yade(poly, tmp_path):
    """``python check.py`` gave a ModuleNotFoundError traceback (No module named 'yade')."""
    script = tmp_path / "check.py"
    script.write_text(check_script(poly, F, 1.0, 0.2, link_rule="gap"))
    run = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=60
    )
    assert run.returncode == 2 and run.stdout == ""
    assert run.stderr.count("\n") == 1 and "run it with yade -n -x -j1" in run.stderr


@pytest.mark.yade
@needs_yade
def test_yade_runs_a_strongly_sheared_cell_in_its_reduced_form(poly, tmp_path):
    """A cell sheared by xy = 0.7, which YADE's collider refuses (its boxes grow with the
    shear; the script exited 2 naming the cure): the export now writes the same lattice's
    least sheared cell (xy = -0.3), which YADE runs, and its D_e agrees."""
    shear = np.eye(3)
    shear[0, 1] = 0.7
    tri = poly.transformed(shear)
    script = tmp_path / "check.py"
    script.write_text(check_script(tri, F, 1.0, 0.2, link_rule="yade-cpm"))
    assert "'cell_given': [[" in script.read_text()  # the cell as given, kept
    run = subprocess.run(
        ["yade", "-n", "-x", "-j1", str(script), str(tmp_path / "out.json")],
        cwd=tmp_path, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    assert "agreement within the tolerance" in run.stdout


@pytest.mark.parametrize("quiet", [[], ["--quiet"]])
@pytest.mark.parametrize(
    "command, engine, out, tolerance",
    [("export-oofem", "oofem", "case.in", "1e-08"), ("export-lammps", "lammps", "out", "0.0001")],
)
def test_remeasure_above_the_tolerance_says_so(
    tmp_path, monkeypatch, capsys, quiet, command, engine, out, tolerance
):
    """``--run``'s exit status 1 came without a word on stderr (none at all with --quiet)."""
    import importlib

    module = importlib.import_module(f"micromacro.engines.{engine}")
    rel = 3.7e-3  # an engine that disagrees
    record = {"relative_difference": rel, f"{engine}_seconds": 0.1}
    monkeypatch.setattr(module, "remeasure", lambda *a: record)
    argv = [command, str(POLY), "--rint-ratio", "1.3", "--ks-kn", "0.2", "--run", *quiet]
    assert main([*argv, "-o", str(tmp_path / out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{rel:.3g}" in err and f"above --tolerance {tolerance}" in err
    assert main([*argv, "-o", str(tmp_path / out), "--tolerance", str(2 * rel)]) == 0
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"kn": -1.0}, "kn must be a finite number >= 0"),  # printed CpmMat(young=-1)
        ({"kn": math.nan}, "kn must be a finite number >= 0"),
        ({"kn": "30e9"}, "kn must be a number"),
        ({"kb_kn": -0.5}, "kb_kn must be a finite number >= 0"),
        ({"rint_ratio": 0.9}, "rint_ratio = R_int/R must be a finite number >= 1"),
    ],
)
def test_an_engine_model_is_checked_as_homogenize_checks_it(kwargs, message):
    model = {"kn": 30e9, "ks": 6e9, "rint_ratio": 1.5} | kwargs
    with pytest.raises(InputError, match=message):
        engine_parameters("yade-cpm", EngineModel(**model), warn=False)


def test_link_table_checks_its_network_and_stiffnesses():
    from micromacro.engines import link_table

    p = read_packing(POLY)
    with pytest.raises(InputError, match="needs a LinkNetwork"):
        link_table(p, 1.0, 0.2)  # was an AttributeError
    with pytest.raises(InputError, match="kn must be a finite number >= 0"):
        link_table(links(p, 1.5), -1.0, 0.2)  # wrote negative stiffnesses


def test_a_cell_that_yades_collider_refuses_is_refused_at_export(tmp_path):
    """Bounding boxes 2 (f R_max + R_min/2) wide (the collider's verletDist) over half an
    edge: exported, then YADE exited 2. Measured with YADE 2023.02a on pack(60, seed=1,
    psd="uniform:0.3"): f = 1.18 (3.761 against 3.777) ran, 1.2 (3.813) was refused."""
    from micromacro import pack

    p = pack(60, seed=1, psd="uniform:0.3")
    assert check_script(p, 1.18, 1.0, 0.2, link_rule="yade-cohfrict", source="p")
    with pytest.raises(InputError, match="YADE's collider refuses this cell"):
        check_script(p, 1.2, 1.0, 0.2, link_rule="yade-cohfrict", source="p")
