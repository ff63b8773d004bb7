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
