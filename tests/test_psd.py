"""Radius distributions (gradings) for polydisperse packings: micromacro.generate.psd."""

from __future__ import annotations

import numpy as np
import pytest

from micromacro.errors import InputError
from micromacro.generate.psd import grading_report, mass_passing, parse_psd, sample_radii

SPECS = ["uniform:0.3", "lognormal:0.25", "fuller:0.5,2", "fuller:1,4,0.7", "bidisperse:2,0.6"]


def _bound(r: np.ndarray) -> float:
    """Stratified sampling: the mass curve is off by about one particle's share of the volume."""
    return 2.0 * float(np.max(r**3) / np.sum(r**3)) + 2.0 / len(r)


@pytest.mark.parametrize("spec", SPECS)
@pytest.mark.parametrize("n", [500, 20000])
def test_realised_grading_follows_the_request(spec, n):
    r = sample_radii(spec, n, seed=4, radius=1.0)
    assert r.shape == (n,) and np.all(r > 0)
    rep = grading_report(spec, r, 1.0)
    assert rep["ks_mass"] <= _bound(r)  # i.i.d. sampling would give ~1/sqrt(n): fails at 20000
    req, got = rep["d10_d50_d90_requested"], rep["d10_d50_d90_realised"]
    assert np.allclose(req, got, rtol=0.02 if n == 500 else 0.003)


@pytest.mark.parametrize("spec", ["uniform:0.3", "lognormal:0.4", "bidisperse:3,0.7"])
def test_relative_kinds_have_the_requested_number_mean(spec):
    r = sample_radii(spec, 20000, seed=1, radius=2.5)
    assert r.mean() == pytest.approx(2.5, rel=2e-3)


def test_uniform_fuzz_bounds_and_lognormal_sigma():
    r = sample_radii("uniform:0.3", 5000, seed=2, radius=1.0)
    assert r.min() >= 0.7 and r.max() <= 1.3 and r.max() - r.min() > 0.59
    s = sample_radii("lognormal:0.3", 20000, seed=2, radius=1.0)
    assert np.std(np.log(s)) == pytest.approx(0.3, rel=0.01)


def test_fuller_is_truncated_and_bidisperse_counts_are_exact():
    r = sample_radii("fuller:1,4", 10000, seed=3)
    assert 2 * r.min() >= 1.0 - 1e-12 and 2 * r.max() <= 4.0 + 1e-12
    b = sample_radii("bidisperse:2,0.5", 999, seed=3)
    small, large = np.unique(b)
    assert large / small == pytest.approx(2.0)
    # volume fraction of the large spheres: 0.5 to within one sphere
    frac = np.sum(b[b == large] ** 3) / np.sum(b**3)
    assert abs(frac - 0.5) <= large**3 / np.sum(b**3)


def test_same_seed_same_bits_other_seed_other_radii():
    a = sample_radii("lognormal:0.2", 300, seed=7)
    assert np.array_equal(a, sample_radii("lognormal:0.2", 300, seed=7))
    assert not np.array_equal(a, sample_radii("lognormal:0.2", 300, seed=8))
    assert np.array_equal(sample_radii(None, 5, seed=1, radius=2.0), np.full(5, 2.0))


def test_sieve_table_in_percent_matches_the_fuller_curve(tmp_path):
    d = np.geomspace(1.0, 4.0, 60)
    p = 100 * (np.sqrt(d) - 1.0) / (2.0 - 1.0)  # Fuller Q = 0.5 truncated at 1, in %
    f = tmp_path / "sieve.txt"
    np.savetxt(f, np.c_[d, p], header="diameter passing_percent")
    g = parse_psd(f"sieve:{f}")
    assert g is not None and g.kind == "sieve"
    x = np.linspace(0.5, 2.0, 50)
    assert np.allclose(mass_passing(g, x), mass_passing(parse_psd("fuller:1,4"), x), atol=2e-4)
    r = sample_radii(g, 20000, seed=5)
    assert grading_report(g, r)["ks_mass"] <= _bound(r) + 2e-4


@pytest.mark.parametrize(
    "spec, words",
    [
        ("gauss:0.2", "unknown --psd kind"),
        ("uniform:", "expected uniform:FUZZ"),
        ("uniform:1.0", "[0, 1)"),
        ("uniform:-0.1", "[0, 1)"),
        ("uniform:abc", "not a number"),
        ("lognormal:0", "SIGMA must be > 0"),
        ("fuller:2,1", "DMIN < DMAX"),
        ("fuller:1,2,0", "Q must be > 0"),
        ("fuller:1", "expected fuller"),
        ("bidisperse:0.5,0.3", "RATIO >= 1"),
        ("sieve:/nonexistent/table.txt", "no such file"),
    ],
)
def test_bad_specs_are_one_line_errors(spec, words):
    with pytest.raises(InputError, match=None) as exc:
        parse_psd(spec)
    assert words in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize(
    "rows, words",
    [
        ([(1, 0), (2, 60), (3, 50), (4, 100)], "must not decrease"),
        ([(1, 0), (2, 50), (4, 90)], "must reach 100 %"),
        ([(2, 0), (1, 50), (4, 100)], "increasing"),
    ],
)
def test_bad_sieve_tables(tmp_path, rows, words):
    f = tmp_path / "s.txt"
    np.savetxt(f, np.array(rows, float))
    with pytest.raises(InputError) as exc:
        parse_psd(f"sieve:{f}")
    assert words in str(exc.value)


_SIEVE_ROWS = [("0.5", "0"), ("1.25", "35.5"), ("2", "70"), ("4", "100")]


@pytest.mark.parametrize(
    "header, sep, newline, bom",
    [
        ("", ",", "\n", False),
        ("diameter [mm],passing [%]", ",", "\r\n", True),  # a spreadsheet's CSV export
        ('"d","P"', ",", "\r\n", False),
        ("d\tpassing", "\t", "\n", False),  # a tab-separated export
        ("d;p", ";", "\r\n", True),
        ("# a comment", "  ", "\n", False),
    ],
)
def test_sieve_tables_in_csv_and_tab_exports_read_as_the_plain_table(
    tmp_path, header, sep, newline, bom
):
    plain = tmp_path / "plain.txt"
    plain.write_text("\n".join(f"{d} {p}" for d, p in _SIEVE_ROWS) + "\n")
    lines = ([header] if header else []) + [sep.join(row) for row in _SIEVE_ROWS]
    f = tmp_path / "export.csv"
    f.write_bytes((b"\xef\xbb\xbf" if bom else b"") + newline.join(lines).encode() + b"\n")
    ref, g = parse_psd(f"sieve:{plain}"), parse_psd(f"sieve:{f}")
    assert np.array_equal(g.sizes, ref.sizes) and np.array_equal(g.passing, ref.passing)
    assert np.array_equal(g.sizes, [float(d) for d, _ in _SIEVE_ROWS])


@pytest.mark.parametrize("sep", [";", "\t"])
def test_decimal_commas_are_read_with_semicolons_and_tabs(tmp_path, sep):
    """A spreadsheet's export in a comma-decimal locale (0,5;40), as the packing CSV reader
    takes it; it was refused ("decimal commas are not read")."""
    f = tmp_path / "lab.csv"
    f.write_text(f"d{sep}passing\n0,5{sep}0\n1{sep}40,5\n2{sep}100\n")
    g = parse_psd(f"sieve:{f}")
    assert g.sizes.tolist() == [0.5, 1.0, 2.0] and g.passing[1] == pytest.approx(0.405)


@pytest.mark.parametrize(
    "text, line, words",
    [
        ("d,p\n1,0\n2,x\n4,100\n", 3, "expected two numbers"),
        ("1,0\n2,5,40\n4,100\n", 2, "decimal commas"),  # with ',' separators: ambiguous
        ("1 0\n2 40 7\n4 100\n", 2, "expected two numbers"),
        ("d p\nsize passing\n1 0\n4 100\n", 2, "expected two numbers"),  # one header only
        ("1,0\r\n3,50\r\n2,60\r\n4,100\r\n", 3, "increasing"),
        ("1,0\n2,60\n3,50\n4,100\n", 3, "must not decrease"),
    ],
)
def test_a_bad_sieve_line_is_named_file_colon_line(tmp_path, text, line, words):
    f = tmp_path / "lab.csv"
    f.write_text(text)
    with pytest.raises(InputError) as exc:
        parse_psd(f"sieve:{f}")
    assert f"{f}:{line}: " in str(exc.value) and words in str(exc.value)
    assert "\n" not in str(exc.value)


# ---------------------------------------------------------------------------
# Packings of a grading (micromacro.generate.compaction.pack with psd=)
# ---------------------------------------------------------------------------


def _pair_gaps(p) -> np.ndarray:
    """L − R_i − R_j of every pair closer than 2·R_max (all images)."""
    from micromacro.core.neighbours import periodic_pairs

    r = np.asarray(p.radii)
    found = periodic_pairs(p.positions, p.cell, 2.0 * float(r.max()))
    return np.linalg.norm(found.d, axis=1) - r[found.i] - r[found.j]


@pytest.fixture(scope="module")
def sieve_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("psd") / "lab.sieve"
    path.write_text("# d  passing %\n0.5 0\n1.0 30\n1.5 70\n2.0 100\n")
    return str(path)


@pytest.mark.parametrize(
    "spec", ["uniform:0.3", "lognormal:0.2", "fuller:0.8,3.2", "bidisperse:2,0.5", "sieve"]
)
def test_packing_has_the_requested_grading(spec, sieve_file):
    from micromacro.generate.compaction import pack

    spec = f"sieve:{sieve_file}" if spec == "sieve" else spec
    n = 600
    p = pack(n, seed=2, psd=spec, threads=1)
    r = np.asarray(p.radii)
    assert not p.equal_radii and p.meta["psd"] == spec
    # the radii drawn from the seed, to round-off (made in units of the smallest one)
    np.testing.assert_allclose(np.sort(r), np.sort(sample_radii(spec, n, seed=2)), rtol=1e-14)
    rep = grading_report(spec, r, 1.0)
    assert rep["ks_mass"] <= _bound(r)
    assert p.packing_fraction == pytest.approx(
        4.0 * np.pi / 3.0 * np.sum(r**3) / p.cell.edge**3, rel=1e-12
    )
    assert p.meta["jammed"]  # (the search may end on its lowest jammed state at small N)
    assert _pair_gaps(p).min() >= -1e-4 * r.min()  # overlaps within the tolerance


@pytest.mark.parametrize("spec", ["uniform:0.3", "bidisperse:2,0.5"])
def test_jammed_polydisperse_packings_are_isostatic(spec):
    from micromacro.generate.compaction import pack
    from micromacro.generate.quality import quality_report

    rep = quality_report(pack(1500, seed=3, psd=spec, threads=1))
    assert abs(rep["coordination_nonrattlers"] - 6.0) < 0.1
    assert rep["rattler_fraction"] < 0.15
    # polydisperse spheres jam denser than equal ones (0.643)
    assert 0.645 < rep["packing_fraction"] < 0.69
    # each size class: ~a quarter of the volume; the smallest spheres rattle most
    classes = rep["size_classes"]
    assert sum(c["n"] for c in classes) == 1500
    ratt = sum(c["n"] * c["rattler_fraction"] for c in classes)
    assert ratt == pytest.approx(rep["rattler_fraction"] * 1500)
    assert classes[0]["rattler_fraction"] >= classes[-1]["rattler_fraction"]


def test_same_seed_same_bits_for_any_thread_count():
    from micromacro.generate.compaction import pack

    a = pack(400, seed=5, psd="lognormal:0.2", threads=1)
    b = pack(400, seed=5, psd="lognormal:0.2", threads=2)
    assert a.positions.tobytes() == b.positions.tobytes() and a.cell == b.cell
    assert np.asarray(a.radii).tobytes() == np.asarray(b.radii).tobytes()
    c = pack(400, seed=6, psd="lognormal:0.2", threads=1)
    assert not np.array_equal(np.sort(a.radii), np.sort(c.radii))


def test_a_grading_of_equal_radii_is_the_equal_sphere_packing():
    from micromacro.generate.compaction import pack

    plain = pack(300, seed=4)
    fuzz0 = pack(300, seed=4, psd="uniform:0")
    assert fuzz0.equal_radii and fuzz0.positions.tobytes() == plain.positions.tobytes()
    assert "psd" not in plain.meta and fuzz0.meta["psd"] == "uniform:0"


def test_fraction_mode_with_a_grading_has_no_overlaps():
    from micromacro.generate.compaction import pack

    p = pack(400, seed=1, psd="uniform:0.3", fraction=0.6, threads=1)
    assert p.packing_fraction == pytest.approx(0.6, rel=1e-12)
    assert _pair_gaps(p).min() >= 0.0
    # above the equal-sphere limit (0.645), below this grading's jamming (≈ 0.67)
    q = pack(400, seed=1, psd="bidisperse:2,0.5", fraction=0.65, threads=1)
    assert q.packing_fraction == pytest.approx(0.65, rel=1e-12) and _pair_gaps(q).min() >= 0.0


def test_pack_options_check_the_grading():
    from micromacro.generate.options import pack_options

    assert pack_options(psd=" uniform:0.3 ").psd == "uniform:0.3"
    assert pack_options(psd=None).psd is None
    for empty in ("", "  "):  # an unset shell variable is not a request for equal spheres
        with pytest.raises(InputError, match=r"^--psd is empty .*leave --psd out"):
            pack_options(psd=empty)
    assert "psd" not in pack_options(psd="uniform:0.3").protocol_options()
    with pytest.raises(InputError, match=r"^unknown --psd kind 'sand'; allowed: uniform:FUZZ"):
        pack_options(psd="sand:2")
    with pytest.raises(InputError, match=r"FUZZ must be in \[0, 1\), got 1.5$"):
        pack_options(psd="uniform:1.5")
    with pytest.raises(InputError, match=r"in \(0, 0.645\] for protocol 'jam', got 0.65"):
        pack_options(fraction=0.65)  # without a grading the equal-sphere limit
    assert pack_options(fraction=0.65, psd="uniform:0.3").fraction == 0.65


def test_grading_too_wide_for_the_cell_is_refused_before_any_work():
    from micromacro.generate.compaction import pack

    with pytest.raises(InputError, match=r"too big for a cell of 40 such spheres.*N >~ \d+"):
        pack(40, seed=1, psd="fuller:1,50")
    with pytest.raises(InputError, match="leave --radius at 1"):
        pack(40, seed=1, radius=2.0, psd="fuller:1,2")


def test_psd_none_is_equal_spheres_as_in_study_files():
    """A study's psd axis writes "none"; pack(psd="none") was refused ("unknown kind")."""
    from micromacro.generate.compaction import pack

    a, b = pack(20, seed=1, psd="none"), pack(20, seed=1)
    assert a.equal_radii and np.array_equal(a.positions, b.positions) and "psd" not in a.meta
