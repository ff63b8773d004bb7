"""Tests of ``pack`` in orthorhombic boxes (issue 24 item 6): ``aspect`` LX:LY:LZ in the
API, the CLI, study files and ``calibrate``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from micromacro.calibration.options import check_n, packing_options
from micromacro.cli import main
from micromacro.core.neighbours import periodic_pairs
from micromacro.errors import InputError
from micromacro.generate import cells, system
from micromacro.generate.compaction import OVERLAP_TOLERANCE, pack
from micromacro.generate.options import box_edges, parse_aspect, shortest_edge
from micromacro.generate.quality import quality_report
from micromacro.io import read_packing
from micromacro.studies import parse_study, plan, run_study

PHI_BAND = (0.63, 0.645)


def min_distance(p) -> float:
    """Smallest centre distance over every periodic image (the package's one search)."""
    found = periodic_pairs(p.positions, p.cell, 2.5 * p.radius)
    return float(np.linalg.norm(found.d, axis=1).min())


@pytest.fixture(scope="module")
def boxes():
    """A cube and a 1:1:2 box of the same N and seed."""
    return pack(300, seed=1), pack(300, seed=1, aspect=(1, 1, 2))


def test_orthorhombic_jammed_packing(boxes):
    cube, box = boxes
    L = box.cell.widths
    assert box.cell.kind == "orthorhombic" and cube.cell.kind == "cube"
    np.testing.assert_allclose(L / L[0], [1.0, 1.0, 2.0], rtol=0, atol=1e-12)
    assert 2.0 - min_distance(box) < OVERLAP_TOLERANCE
    assert PHI_BAND[0] <= box.packing_fraction <= PHI_BAND[1]
    assert abs(box.packing_fraction - cube.packing_fraction) < 0.005
    assert math.isclose(box.cell.volume, 4.0 * math.pi * 300 / 3.0 / box.packing_fraction)
    assert box.meta["jammed"] is True and box.meta["aspect"] == [1.0, 1.0, 2.0]
    assert np.all((box.positions >= 0.0) & (box.positions < L))


def test_quality_report_records_the_box(boxes):
    _, box = boxes
    rep = quality_report(box)
    assert rep["cell_kind"] == "orthorhombic"
    np.testing.assert_array_equal(np.array(rep["cell"]), box.cell.matrix)
    assert rep["max_overlap_R"] < OVERLAP_TOLERANCE
    assert abs(rep["coordination_nonrattlers"] - 6.0) <= 0.3
    assert rep["links_per_particle"]["1.05"] is not None
    json.dumps(rep)


def test_the_cube_aspect_is_the_default_call(boxes):
    cube, _ = boxes
    for aspect in [(1, 1, 1), "1:1:1", [2.5, 2.5, 2.5], None]:
        again = pack(300, seed=1, aspect=aspect)
        assert again.positions.tobytes() == cube.positions.tobytes()
        assert again.cell == cube.cell and again.cell.kind == "cube"
        assert "aspect" not in again.meta and again.meta["options"] == cube.meta["options"]


def test_ratios_are_relative_and_follow_the_axes(boxes):
    _, box = boxes
    scaled = pack(300, seed=1, aspect="2:2:4")
    assert scaled.positions.tobytes() == box.positions.tobytes()
    other = pack(300, seed=1, aspect=(2, 1, 1)).cell.widths
    np.testing.assert_allclose(other / other[1], [2.0, 1.0, 1.0], rtol=0, atol=1e-12)


def test_threads_do_not_change_an_orthorhombic_packing():
    """Three different edges (cells per axis 3, 6, 9 or so): 1 or 2 threads, same bits."""
    a = pack(400, seed=4, threads=1, aspect=(1, 2, 3))
    b = pack(400, seed=4, threads=2, aspect=(1, 2, 3))
    assert a.positions.tobytes() == b.positions.tobytes() and a.cell == b.cell
    assert a.meta["steps"] == b.meta["steps"]


def test_fraction_mode_and_grading_in_a_box():
    p = pack(300, seed=2, fraction=0.6, aspect=(1, 3, 1))
    assert math.isclose(p.packing_fraction, 0.6, rel_tol=1e-12)
    assert min_distance(p) >= 2.0  # zero overlaps
    g = pack(300, seed=2, psd="uniform:0.2", aspect="1:1:2")
    assert g.cell.kind == "orthorhombic" and g.meta["jammed"] is True


@pytest.mark.parametrize(
    "edges, cutoff",
    [((9.0, 9.5, 20.0), 2.3), ((7.0, 14.0, 21.0), 2.3), ((5.0, 12.0, 12.0), 2.3)],
)
def test_cell_list_per_axis_finds_exactly_the_kdtree_pairs(edges, cutoff):
    """Cell lists per axis (each edge >= 3 cutoffs) and the k-d tree fallback (5 < 3·2.3)."""
    L = np.array(edges)
    rng = np.random.default_rng(3)
    x = rng.random((400, 3)) * L
    pi, pj, sh = cells._pairs(x, L, np.ones(400), cutoff - 2.0)
    d = x[pj] - x[pi] + sh * L
    assert np.all(np.einsum("pc,pc->p", d, d) < cutoff**2)
    ref = cKDTree(x, boxsize=L).query_pairs(cutoff, output_type="ndarray")
    got = np.stack([np.minimum(pi, pj), np.maximum(pi, pj)], 1)
    assert len(pi) == len(ref)
    assert set(map(tuple, got.tolist())) == set(map(tuple, ref.tolist()))


def test_rescale_keeps_the_ratios():
    s = system._random_start(200, 0, 0.7, {"skin": 0.3, "dt_max": 0.5}, aspect=(1.0, 1.0, 3.0))
    s.rescale(0.7, 0.6)
    np.testing.assert_allclose(s.L / s.L[0], [1.0, 1.0, 3.0], rtol=0, atol=1e-12)
    assert math.isclose(float(np.prod(s.L)), 200 * 4.0 * math.pi / 3.0 / 0.6)


@pytest.mark.parametrize(
    "aspect",
    [
        (1, 1),
        "1:2",
        (1, 2, 3, 4),
        (1, 0, 1),
        (1, -2, 1),
        (1, 1, math.nan),
        "1:inf:1",
        "a:b:c",
        3,
        (True, 1, 1),
    ],
)
def test_bad_aspect_is_a_one_line_error(aspect):
    with pytest.raises(InputError, match="aspect") as err:
        pack(300, aspect=aspect)
    assert "\n" not in str(err.value)


def test_extreme_aspects():
    with pytest.raises(InputError, match="at most 1e"):
        parse_aspect((1, 1, 1e7))
    with pytest.raises(InputError, match="narrower than a sphere diameter"):
        pack(300, aspect=(1, 1, 1000))
    assert shortest_edge(None) == 1.0 and shortest_edge("1:1:8") == pytest.approx(0.5)
    assert box_edges(27.0, (1.0, 1.0, 1.0)) == (27.0 ** (1 / 3),) * 3


@pytest.mark.parametrize("value", ["1:0:2", "1:2", "nan:1:1", "x"])
def test_cli_bad_aspect_exit_2(tmp_path, capsys, value):
    out = tmp_path / "p.txt"
    assert main(["pack", "--n", "300", "--aspect", value, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--aspect" in err[0] and not out.exists()


def test_cli_pack_aspect(tmp_path, capsys):
    out = tmp_path / "p.txt"
    assert main(["pack", "--n", "300", "--seed", "1", "--aspect", "1:1:2", "-o", str(out)]) == 0
    assert "cell 9." in capsys.readouterr().out
    rep = json.loads((tmp_path / "p.quality.json").read_text())
    assert rep["cell_kind"] == "orthorhombic"
    back = read_packing(out)
    np.testing.assert_allclose(back.cell.widths / back.cell.widths[0], [1, 1, 2], atol=1e-12)


STUDY = """\
[[sweep]]
name = "box"
N = [120]
seeds = 1
rint_ratio = [1.05]
ks_kn = [0.5]
"""


def _keys(text: str) -> list[str]:
    return sorted(plan.points(parse_study(text, source="s.toml")))


def test_study_aspect_validates_and_keys():
    cube = _keys(STUDY)
    assert _keys(STUDY + "packing = { aspect = [1, 1, 1] }\n") == cube
    box = _keys(STUDY + "packing = { aspect = [1, 1, 2] }\n")
    assert box != cube
    assert _keys(STUDY + 'packing = { aspect = "2:2:4" }\n') == box
    with pytest.raises(InputError, match="aspect") as err:
        parse_study(STUDY + "packing = { aspect = [1, 2] }\n", source="s.toml")
    assert "s.toml:7" in str(err.value)
    # a box whose shortest edge is under 4 R_int links pairs at several images: accepted
    tall = STUDY.replace("[1.05]", "[1.6]")
    parse_study(tall + "packing = { aspect = [1, 1, 8] }\n", source="s.toml")


def test_study_with_aspect_runs(tmp_path):
    spec = parse_study(STUDY + "packing = { aspect = [1, 1, 2] }\n", source="s.toml")
    df = run_study(spec, tmp_path / "out", scheduler="synchronous", quiet=True)
    assert list(df["status"]) == ["ok"] and list(df["packing_aspect"]) == ["1:1:2"]
    (stored,) = (tmp_path / "out" / "store" / "packings").glob("*.txt")
    assert read_packing(stored).cell.kind == "orthorhombic"


def test_calibrate_options_take_aspect():
    assert packing_options(None, None, None, None, "1:1:1") == {}
    assert packing_options(None, 0.6, None, None, (1, 1, 2)) == {
        "fraction": 0.6,
        "aspect": [1.0, 1.0, 2.0],
    }
    with pytest.raises(InputError, match="study source"):
        packing_options(None, None, None, "somewhere", "1:1:2")
    with pytest.raises(InputError, match="aspect"):
        packing_options(None, None, None, None, "1:-1:2")
    assert check_n(120, 1.6) == 120
    assert check_n(120, 1.6, None, "1:1:8") == 120  # several images per pair: solved
    assert check_n(200, 1.6, "fuller:1,4") == 200
    with pytest.raises(InputError, match="shortest edge"):  # pack's cell is too thin
        check_n(200, 1.6, "fuller:1,4", "1:1:8")


def test_calibrate_cli_with_aspect(tmp_path):
    out = tmp_path / "cal.json"
    args = ["calibrate", "--E", "1", "--nu", "0.2", "--rint-ratio", "1.05", "--n", "300"]
    args += ["--seeds", "1", "--verify-seeds", "0", "--no-cache", "--quiet", "--json", str(out)]
    assert main(args + ["--aspect", "1:1:2"]) == 0
    assert json.loads(out.read_text())["input"]["pack_options"] == {"aspect": [1.0, 1.0, 2.0]}
    assert main(args + ["--aspect", "1:1"]) == 2


def test_checkpoint_in_a_box_resumes_and_is_not_taken_by_a_cube(tmp_path, monkeypatch, capsys):
    ck = tmp_path / "state.npz"
    original = system._System.minimize
    calls = {"n": 0}

    def dying(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 3:  # after the first minimisation and one search round
            raise KeyboardInterrupt
        return original(self, *a, **k)

    monkeypatch.setattr(system._System, "minimize", dying)
    with pytest.raises(KeyboardInterrupt):
        pack(300, seed=5, checkpoint=str(ck), aspect=(1, 1, 2))
    monkeypatch.setattr(system._System, "minimize", original)
    resumed = pack(300, seed=5, checkpoint=str(ck), aspect=(1, 1, 2))
    assert "resumed from" in capsys.readouterr().err
    ref = pack(300, seed=5, aspect=(1, 1, 2))
    assert resumed.positions.tobytes() == ref.positions.tobytes() and resumed.cell == ref.cell
    cube = pack(300, seed=5, checkpoint=str(ck))
    assert "ignoring checkpoint" in capsys.readouterr().err
    assert cube.positions.tobytes() == pack(300, seed=5).positions.tobytes()
