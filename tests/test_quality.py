"""Tests of micromacro.generate.quality (issue 3): isotropy and amorphousness of a jammed N = 2000
packing, with an FCC crystal as the counter-example; contacts, rattlers, overlaps, links."""

import json
import math

import numpy as np
import pytest

from micromacro.core.network import links
from micromacro.core.packing import Packing
from micromacro.generate.compaction import pack
from micromacro.generate.quality import AMORPHOUS_Q6, contacts, quality_report


def fcc(k: int, radius: float = 1.0, jitter: float = 0.0, seed: int = 0) -> Packing:
    """k×k×k FCC unit cells of touching spheres (φ = π/√18, 12 contacts each)."""
    a = 2.0 * math.sqrt(2.0) * radius
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    g = np.stack(np.meshgrid(*[np.arange(k)] * 3, indexing="ij"), -1).reshape(-1, 3)
    x = (g[:, None, :] + basis[None]).reshape(-1, 3) * a
    if jitter:
        x = x + np.random.default_rng(seed).normal(scale=jitter, size=x.shape)
    return Packing(x, k * a, radius)


@pytest.fixture(scope="module")
def jammed2000():
    p = pack(2000, seed=11)
    return p, quality_report(p)


def test_isotropic_fabric(jammed2000):
    _, rep = jammed2000
    assert all(abs(e - 1.0 / 3.0) <= 0.03 for e in rep["fabric_eigenvalues"])
    assert math.isclose(sum(rep["fabric_eigenvalues"]), 1.0, rel_tol=1e-12)


def test_amorphous_and_fcc_counterexample(jammed2000):
    _, rep = jammed2000
    assert rep["crystallinity"]["Q6_global"] < AMORPHOUS_Q6
    assert rep["crystallinity"]["crystal_fraction"] < 0.1
    crystal = quality_report(fcc(8))  # 2048 spheres
    assert crystal["crystallinity"]["Q6_global"] == pytest.approx(0.5745, abs=1e-3)
    assert crystal["crystallinity"]["Q6_global"] >= AMORPHOUS_Q6  # fails the amorphous test
    assert crystal["crystallinity"]["crystal_fraction"] == 1.0
    # a thermally shaken crystal is still recognised
    shaken = quality_report(fcc(6, jitter=0.05))
    assert shaken["crystallinity"]["Q6_global"] > AMORPHOUS_Q6
    assert shaken["crystallinity"]["crystal_fraction"] > 0.9


def test_fcc_contacts_and_fabric():
    rep = quality_report(fcc(4))
    assert rep["coordination_all"] == 12.0 and rep["coordination_nonrattlers"] == 12.0
    assert rep["rattler_fraction"] == 0.0
    assert rep["packing_fraction"] == pytest.approx(math.pi / math.sqrt(18.0))
    np.testing.assert_allclose(rep["fabric_eigenvalues"], 1.0 / 3.0, atol=1e-12)
    assert rep["max_overlap_R"] < 1e-12


def test_jammed_report_fields(jammed2000):
    p, rep = jammed2000
    json.dumps(rep)  # JSON-ready
    assert rep["n"] == 2000 and rep["packing_fraction"] == p.packing_fraction
    assert rep["max_overlap_R"] < 1e-4
    assert abs(rep["coordination_nonrattlers"] - 6.0) < 0.3
    assert rep["coordination_all"] < rep["coordination_nonrattlers"]
    assert 0.0 < rep["rattler_fraction"] < 0.1
    lpp = rep["links_per_particle"]
    # notes: ~3.6 / 5.6 / 8.5 links per particle at 1.05 / 1.3 / 1.6; C = 23.5 R > 20 R for 5.0
    assert 3.3 < lpp["1.05"] < 4.4 and 5.2 < lpp["1.3"] < 6.4 and 8.0 < lpp["1.6"] < 9.3
    # far field: m/N -> φ (2 R_int / R)³ / 2 = 0.64 · 1000 / 2 = 320
    assert abs(lpp["5"] - p.packing_fraction * 1000 / 2) < 10


def test_links_per_particle_match_network(jammed2000):
    p, rep = jammed2000
    for r in ("1.05", "1.6"):
        net = links(p, float(r))
        assert rep["links_per_particle"][r] == net.count / p.n


def test_links_per_particle_of_a_small_cell_count_every_image():
    """N = 100 at f = 5: the cell is narrower than 4 R_int, pairs link at several images."""
    p = pack(100, seed=1)
    rep = quality_report(p)
    net = links(p, 5.0)
    assert net.repeated_pairs
    assert rep["links_per_particle"]["5"] == net.count / p.n
    assert rep["links_per_particle"]["5"] == pytest.approx(4 * p.packing_fraction * 125, rel=0.1)


def test_contacts_gap_tolerance_and_overlap():
    # two spheres in a big cell: gap 5e-5 R counts at gap_tol 1e-4, not at 1e-5
    p = Packing(np.array([[1.0, 1.0, 1.0], [3.00005, 1.0, 1.0]]), 10.0, 1.0)
    assert quality_report(p, gap_tol=1e-4, rint_ratios=())["contacts"] == 1
    assert quality_report(p, gap_tol=1e-5, rint_ratios=())["contacts"] == 0
    q = Packing(np.array([[1.0, 1.0, 1.0], [2.9, 1.0, 1.0]]), 10.0, 1.0)
    assert quality_report(q, rint_ratios=())["max_overlap_R"] == pytest.approx(0.1)
    # across the periodic boundary
    r = Packing(np.array([[0.5, 1.0, 1.0], [8.6, 1.0, 1.0]]), 10.0, 1.0)
    assert quality_report(r, rint_ratios=())["max_overlap_R"] == pytest.approx(0.1)


def test_rattler_pruning_is_iterative():
    # a chain of spheres: nobody has 4 contacts -> all rattlers, no z without rattlers
    # (null: it said 0.0, as if measured)
    x = np.array([[2.0 * k, 0.0, 0.0] for k in range(5)]) + 1.0
    rep = quality_report(Packing(x, 30.0, 1.0), rint_ratios=())
    assert rep["contacts"] == 4 and rep["rattler_fraction"] == 1.0
    assert rep["coordination_nonrattlers"] is None


def _two_sizes(gap: float) -> Packing:
    """A sphere of radius 1 and one of radius 2 with the gap L − R_i − R_j = gap, far
    from everything else (a big cell with two distant spheres of radius 0.5)."""
    x = np.array([[10.0, 10.0, 10.0], [13.0 + gap, 10.0, 10.0], [30.0, 30.0, 30.0], [1, 30, 1]])
    return Packing(x, 40.0, radii=np.array([1.0, 2.0, 0.5, 0.5]))


@pytest.mark.parametrize("gap, touching", [(1.4e-4, True), (-0.01, True), (1.6e-4, False)])
def test_contacts_of_unequal_spheres_use_the_pair_radius(gap, touching):
    # gap_tol 1e-4 in units of (R_i + R_j)/2 = 1.5: contacts up to a gap of 1.5e-4
    i, j, d = contacts(_two_sizes(gap), 1e-4)
    assert (i.size == 1) == touching
    if touching:
        assert {int(i[0]), int(j[0])} == {0, 1}
        assert np.linalg.norm(d[0]) == pytest.approx(3.0 + gap)


def test_polydisperse_report_adds_grading_and_size_classes():
    p = pack(800, seed=2, psd="uniform:0.3", threads=1)
    rep = quality_report(p)
    assert rep["psd"] == "uniform:0.3"
    g = rep["grading"]
    assert g["size_ratio"] == pytest.approx(np.max(p.radii) / np.min(p.radii))
    assert g["ks_mass"] < 0.02 and len(g["d10_d50_d90_realised"]) == 3
    classes = rep["size_classes"]
    assert [c["class"] for c in classes] == [0, 1, 2, 3]
    largest = float(np.max(p.radii) ** 3 / np.sum(p.radii**3))
    for c in classes:  # about equal shares of the solid volume, radii in order
        assert abs(c["volume_fraction"] - 0.25) <= largest
    assert all(a["radius_max"] <= b["radius_min"] for a, b in zip(classes, classes[1:]))
    # coordination grows with size (a large sphere has more neighbours)
    z = [c["coordination_all"] for c in classes]
    assert z == sorted(z) and z[-1] > z[0] + 1.0
    mean_z = sum(c["n"] * c["coordination_all"] for c in classes) / p.n
    assert mean_z == pytest.approx(rep["coordination_all"])
    assert rep["max_overlap_R"] < 1e-4
    json.dumps(rep)  # JSON-ready


def test_equal_sphere_report_has_no_grading(jammed2000):
    _, rep = jammed2000
    assert "grading" not in rep and "size_classes" not in rep and "psd" not in rep


def test_bidisperse_size_classes_are_labelled_small_and_large():
    """Two sizes fill two of the four volume classes: labelled by size, numbered 0 and 1."""
    from micromacro.cli.pack import _grading_lines

    rng = np.random.default_rng(3)
    radii = np.where(rng.random(300) < 0.8, 1.0, 2.0)
    p = Packing(rng.uniform(0, 20.0, (300, 3)), 20.0, radii=radii)
    rep = quality_report(p)
    classes = rep["size_classes"]
    assert [(c["class"], c["label"]) for c in classes] == [(0, "small"), (1, "large")]
    assert [c["radius_min"] for c in classes] == [1.0, 2.0]
    text = "\n".join(_grading_lines(rep))
    assert "size class small    r = 1:" in text and "size class large    r = 2:" in text
    assert "size class 1" not in text and "size class 3" not in text


def test_bad_arguments_are_input_errors():
    """gap_tol=-1 reported 0 contacts; a network gave an AttributeError."""
    import micromacro as mm
    from micromacro.errors import InputError

    p = mm.read_packing("examples/random500.txt")
    with pytest.raises(InputError, match="gap_tol must be a finite number >= 0"):
        quality_report(p, gap_tol=-1.0)
    with pytest.raises(InputError, match="needs a Packing, got LinkNetwork"):
        quality_report(mm.links(p, 1.3))
