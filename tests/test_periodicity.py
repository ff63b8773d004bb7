"""A packing that is not periodic (a sample with walls, a box cut from a larger packing)
read as a periodic cell: few links cross its faces, and links() warns (core.periodicity)."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

import micromacro as mm
from micromacro.core.periodicity import face_crossings, non_periodic_axes

from .lattices import bcc, fcc, polydisperse, random_dense, simple_cubic


@pytest.fixture(scope="module")
def big():
    return mm.pack(2000, seed=3)


def _cut(p, axes):
    """The spheres of ``p`` whose centres are at least a radius inside the faces along
    ``axes``: a sample with a gap at those faces, in the same cell."""
    x, C = p.positions, p.cell.edge
    keep = np.all((x[:, axes] >= 1.0) & (x[:, axes] <= C - 1.0), axis=1)
    return mm.Packing(x[keep], cell=C, radius=p.radius)


def _links_quietly(p, f):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any warning fails the test
        return mm.links(p, f)


@pytest.mark.parametrize("f", [1.0, 1.3, 1.6, 2.5])
def test_periodic_packings_pass(big, f):
    cases = [big, random_dense(200, seed=1), polydisperse(150, seed=2), fcc(4), bcc(4)]
    cases += [simple_cubic(5), big.tile((1, 1, 2))]
    cases.append(big.transformed(np.array([[1.0, 0.4, 0.0], [0.0, 1.0, -0.3], [0.0, 0, 1]])))
    for p in cases:
        _links_quietly(p, f)


def test_long_links_of_a_thin_cell_are_counted_across_the_planes_beyond_s_1(dense_thin):
    """Links up to 0.89 of a thin cell's width: the inner planes' crossings beyond s = 1
    were missed (c: 459 across the face against 358 inside, a false warning)."""
    net = _links_quietly(dense_thin, 1.6)
    counts = face_crossings(dense_thin, net.i, net.d)
    assert np.all(np.abs(counts[:, 0] - counts[:, 1]) < 3 * np.sqrt(counts[:, 1]))


@pytest.fixture(scope="module")
def dense_thin():
    F = np.array([[1.0, 0.2, 0.0], [0.0, 1.0, 0.1], [0.0, 0.0, 0.45]])
    return random_dense(60, seed=4, fraction=0.6).transformed(F)


def test_face_and_inner_counts_agree_in_a_periodic_packing(big):
    net = mm.links(big, 1.6)
    counts = face_crossings(big, net.i, net.d)
    assert np.all(np.abs(counts[:, 0] - counts[:, 1]) < 5 * np.sqrt(counts[:, 1]))
    moved = big.translated([3.3, -1.7, 5.1])  # faces elsewhere: the same statistics
    net = mm.links(moved, 1.6)
    again = face_crossings(moved, net.i, net.d)
    assert np.all(np.abs(again[:, 0] - again[:, 1]) < 5 * np.sqrt(again[:, 1]))


@pytest.mark.parametrize("axes", [[0, 1, 2], [1]])
def test_a_box_cut_from_a_larger_packing_warns_naming_the_axes(big, axes):
    cut = _cut(big, axes)
    with pytest.warns(UserWarning, match="does not look periodic") as record:
        net = mm.links(cut, 1.6)
    text = str(record[0].message)
    flagged = re.findall(r"([xyz]) (\d+) against (\d+)", text)
    assert [axis for axis, _, _ in flagged] == ["xyz"[a] for a in axes]
    assert all(int(face) < 0.5 * int(inner) for _, face, inner in flagged)
    assert "fewer links cross" in text and "more links" not in text
    assert non_periodic_axes(cut, net.i, net.d) == text


def test_the_cut_box_is_much_softer_so_the_warning_matters(big):
    with pytest.warns(UserWarning):
        cut = mm.homogenize(mm.links(_cut(big, [0, 1, 2]), 1.6), 1.0, 0.2).E_mean
    whole = mm.homogenize(mm.links(big, 1.6), 1.0, 0.2).E_mean
    assert cut < 0.5 * whole


def test_cli_prints_the_warning_and_still_answers(big, tmp_path, capsys):
    from micromacro.cli import main

    path = tmp_path / "cut.txt"
    mm.write_packing(_cut(big, [0]), path)
    code = main(["homogenize", str(path), "--rint-ratio", "1.6", "--ks-kn", "0.2", "--quiet"])
    err = capsys.readouterr().err
    assert code in (None, 0)
    assert "micromacro: warning: the packing does not look periodic" in err and "x 0 " not in err


@pytest.mark.parametrize(("make", "contacts"), [(bcc, 8), (fcc, 12), (simple_cubic, 6)])
def test_touching_lattices_at_rint_ratio_1_link_every_contact(make, contacts):
    """Every contact of a touching lattice is at L = 2R up to rounding; at f = 1 rounding
    decided which were linked (bcc: 112 of 512, fewer across the faces: a D_e of a
    different medium, found by the face check). Ties within TIE_TOL are now linked, and
    D_e is the affine one (every particle a centre of symmetry)."""
    p = make(4)
    net = _links_quietly(p, 1.0)
    assert net.count == contacts * p.n // 2
    res = mm.homogenize(net, 1.0, 0.3, rtol=1e-12)
    assert np.allclose(res.D, res.affine["D"], rtol=0, atol=1e-9 * np.abs(res.D).max())


def test_cli_quality_reports_any_packing_file(big, tmp_path, capsys):
    """micromacro quality: the report pack writes, for a file; a cut box is not periodic."""
    import json

    from micromacro.cli import main
    from micromacro.generate.quality import quality_report

    whole, cut = tmp_path / "whole.csv", tmp_path / "cut.txt"
    mm.write_packing(big, whole)
    mm.write_packing(_cut(big, [0, 1, 2]), cut)
    out = tmp_path / "q.json"
    assert main(["quality", str(whole), "--json", str(out)]) in (None, 0)
    text = capsys.readouterr().out
    assert "looks periodic" in text and "isostatic" in text
    report = json.loads(out.read_text())
    expected = quality_report(big)
    for key in ("packing_fraction", "contacts", "coordination_nonrattlers", "periodicity"):
        assert report[key] == expected[key]
    assert report["periodicity"]["looks_periodic"] is True
    assert main(["quality", str(cut), "--quiet", "--json", str(out)]) in (None, 0)
    assert json.loads(out.read_text())["periodicity"]["looks_periodic"] is False
    assert main(["quality", str(cut)]) in (None, 0)
    assert "DOES NOT LOOK PERIODIC" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--gap-tol", "-1"], "--gap-tol must be a number >= 0"),
        (["--gap-tol", "x"], "--gap-tol must be a number >= 0"),
        (["--json", "/nonexistent/q.json"], "--json"),
    ],
)
def test_cli_quality_errors_are_one_line(big, tmp_path, capsys, argv, message):
    from micromacro.cli import main

    path = tmp_path / "p.txt"
    mm.write_packing(big, path)
    assert main(["quality", str(path), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert main(["quality", str(tmp_path / "missing.txt")]) == 2
    assert "no such file" in capsys.readouterr().err


@pytest.mark.parametrize(("scale", "word"), [(0.98, "more"), (1.03, "fewer")])
def test_a_cell_not_the_packings_own_warns(big, scale, word):
    """The positions of a periodic packing in a cell 2 % too small (spheres overlap across
    the faces, by less than the heavy-overlap error) or 3 % too large (a gap at the faces):
    E off by +16 % and -13 % at f = 1.6 (N = 2000), and nothing else says so."""
    wrong = mm.Packing(big.positions, big.cell.edge * scale, radius=big.radius)
    with pytest.warns(UserWarning, match=f"{word} links cross the cell's faces"):
        mm.links(wrong, 1.6)


@pytest.mark.parametrize(
    ("scale", "message"),
    [
        (0.998, "spheres overlapping by more than 0.001 of R_i"),
        (1.002, "fewer contacts (gaps below 0.0001·R) cross the cell's faces"),
        (1.01, "fewer contacts (gaps below 0.0001·R) cross the cell's faces"),
    ],
)
def test_a_cell_slightly_off_is_found_by_the_contacts(big, scale, message):
    """A cell 1 % too large moved few of the links at f = 1.6 across the faces (E −5 %,
    no warning); every contact of the jammed packing crosses them, or overlaps across them."""
    wrong = mm.Packing(big.positions, big.cell.edge * scale, radius=big.radius)
    with pytest.warns(UserWarning, match=re.escape(message)):
        mm.links(wrong, 1.6)


def test_many_long_links_per_particle_are_not_a_false_alarm():
    """The spread of a plane's count grows with the links per particle: with σ = √n this
    polydisperse packing at f = 2.5 was flagged in 5 of 24 translations."""
    p = mm.pack(1000, seed=4, psd="uniform:0.3")
    rng = np.random.default_rng(0)
    for _ in range(24):
        shift = rng.uniform(0, 1, 3) @ p.cell.matrix.T
        _links_quietly(mm.Packing(p.cell.wrap(p.positions + shift), p.cell, radii=p.radii), 2.5)


@pytest.mark.yade
@pytest.mark.skipif(__import__("shutil").which("yade") is None, reason="yade is not on PATH")
def test_yade_random_dense_pack_in_a_box_is_not_a_periodic_cell(tmp_path):
    """YADE's randomDensePack(inAlignedBox(...)) cuts a periodic packing by the box; read
    with the box as the cell it gave E/k_N = 0.563 at f = 1.6 (about 2.0 periodic) and no
    warning. Now links() warns along x, y and z."""
    import subprocess

    out = tmp_path / "box.txt"
    script = tmp_path / "make.py"
    script.write_text(
        "from yade import pack\n"
        "sp = pack.randomDensePack(pack.inAlignedBox((0, 0, 0), (9, 9, 9)), radius=0.5, "
        "rRelFuzz=0, returnSpherePack=True, spheresInCell=600)\n"
        f"with open({str(out)!r}, 'w') as fh:\n"
        "    for c, r in sp:\n"
        "        fh.write('%.17g %.17g %.17g %.17g\\n' % (c[0], c[1], c[2], r))\n"
    )
    subprocess.run(["yade", "-n", "-x", "-j1", str(script)], cwd=tmp_path, check=True,
                   capture_output=True, timeout=600)  # fmt: skip
    box = mm.read_packing(out, cell=9.0)
    with pytest.warns(UserWarning, match="fewer links cross the cell's faces") as record:
        mm.links(box, 1.6)
    assert len(re.findall(r"[xyz] \d+ against \d+", str(record[0].message))) == 3


def test_large_networks_are_judged_on_a_sample_of_their_links(big, monkeypatch):
    import micromacro.core.periodicity as per

    monkeypatch.setattr(per, "MAX_LINKS", 3000)  # big has about 17 000 links at f = 1.6
    net = mm.links(big, 1.6)
    assert net.count > 3 * per.MAX_LINKS and per.non_periodic_axes(big, net.i, net.d) == ""
    cut = _cut(big, [2])
    with pytest.warns(
        UserWarning, match=r"fewer links cross the cell's faces than planes inside it \(z "
    ):
        mm.links(cut, 1.6)


def test_a_skewed_basis_is_judged_in_its_reduced_cell(big):
    """YADE's sheared cells (no flipCell) have links many cell widths long in their own
    basis; the report said "too few to judge" next to thousands of contacts."""
    from micromacro.generate.quality import quality_report

    U = np.array([[1, 12, 0], [0, 1, 0], [0, 0, 1]])
    skewed = mm.Packing(big.positions, big.cell.matrix @ U, radius=big.radius)
    assert quality_report(skewed)["periodicity"] == quality_report(big)["periodicity"]
    wrong = mm.Packing(big.positions, big.cell.matrix @ U * 1.01, radius=big.radius)
    with pytest.warns(UserWarning, match="fewer contacts"):
        mm.links(wrong, 1.6)
