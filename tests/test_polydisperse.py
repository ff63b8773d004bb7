"""Polydisperse packings, the area rules and the link rules of the engines (issue 15)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import micromacro as mm
from micromacro.conventions import VOIGT_PAIRS
from micromacro.core.link_systems import arms_of, rule_system
from micromacro.core.rule_stiffness import link_maps
from micromacro.core.rules import AREA_RULES, LINK_RULES
from micromacro.core.stiffness import affine_stiffness, block_bsr, link_matrix
from micromacro.errors import InputError, SingularNetworkError
from micromacro.theory import prefactor, theory

from .lattices import cscl, fcc, polydisperse, random_dense

RULES = tuple(LINK_RULES)
FORCE_BASED = tuple(r for r, energy in LINK_RULES.items() if not energy)


def rel(a, b):
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / np.abs(b).max())


@pytest.fixture(scope="module")
def equal300():
    return random_dense(300, seed=3, fraction=0.62)


@pytest.fixture(scope="module")
def poly400():
    return polydisperse(400, seed=1, fuzz=0.3)


# ----------------------------------------------------------------- equal radii


@pytest.mark.parametrize("area", AREA_RULES)
def test_equal_radii_every_area_and_gap_give_the_paper(equal300, area):
    base = mm.homogenize(mm.links(equal300, 1.4), 1.0, 0.3, rtol=1e-10)
    paper = mm.homogenize(mm.links(equal300, 1.4, area=area), 1.0, 0.3, rtol=1e-10)
    gap = mm.homogenize(mm.links(equal300, 1.4, area=area, link_rule="gap"), 1.0, 0.3, rtol=1e-10)
    assert np.array_equal(paper.D, base.D)  # the same code path: bit-identical
    assert rel(gap.D, base.D) < 1e-12
    assert gap.asymmetry == 0.0 and gap.input["link_rule"] == "gap"
    assert paper.input["area"] == area


def _bsr(n, i, j, blocks):
    """BSR with K_ii, K_jj summed on the diagonal, K_ij at (i, j), K_ji at (j, i)."""
    diag = np.zeros((n, 36))
    for c in range(36):
        diag[:, c] = np.bincount(i, blocks["ii"].reshape(-1, 36)[:, c], n) + np.bincount(
            j, blocks["jj"].reshape(-1, 36)[:, c], n
        )
    return block_bsr(n, i, j, diag.reshape(n, 6, 6), blocks["ij"], blocks["ji"])


def test_equal_radii_cohfrict_is_paper_with_beta_scaled_shear(equal300):
    """Equal radii, yade-cohfrict: B = M_β T with the paper's T, so K = Tᵀ (W M_β) T."""
    net = mm.links(equal300, 1.4, link_rule="yade-cohfrict")
    kn, ks = 1.0, 0.4
    K = rule_system(net, kn, ks, "symmetric").K_uu.toarray()
    Ti, Tj = link_maps(net.normal, arms_of(net, "paper"))[2:4]  # the paper's T
    M = link_maps(net.normal, arms_of(net))[4]  # M_β of the rule
    WM = link_matrix(net.normal, net.area / net.length, kn, ks) @ M
    tT = np.swapaxes
    blocks = {
        "ii": tT(Ti, 1, 2) @ WM @ Ti,
        "jj": tT(Tj, 1, 2) @ WM @ Tj,
        "ij": tT(Ti, 1, 2) @ WM @ Tj,
        "ji": tT(Tj, 1, 2) @ WM @ Ti,
    }
    K_ref = _bsr(net.n_particles, net.i, net.j, blocks).toarray()
    assert np.abs(K - K_ref).max() < 1e-12 * np.abs(K).max()
    assert np.abs(K - K.T).max() < 1e-12 * np.abs(K).max()
    assert not np.allclose(arms_of(net).beta, 1.0)  # the test is not trivial
    res = mm.homogenize(net, kn, ks, rtol=1e-10)
    assert res.asymmetry < 1e-10


@pytest.mark.parametrize("rule", ["yade-cpm", "yade-cohfrict"])
def test_equal_length_lattice_yade_is_paper_with_ks_times_beta(rule):
    """FCC with a gap (R = 0.45 L): every link has β = 2R/L, D_e = the paper's at β·k_S."""
    p = fcc(3, radius=1.0)
    L = 2.0  # nearest-neighbour distance of the fcc helper
    gapped = mm.Packing(p.positions, p.cell, 0.45 * L)
    beta = 0.9
    f = 1.2  # 1.2 * 0.9 L = 1.08 L: nearest neighbours only (next at 1.41 L)
    yade = mm.homogenize(mm.links(gapped, f, link_rule=rule), 1.0, 0.5, rtol=1e-10)
    paper = mm.homogenize(mm.links(gapped, f), 1.0, beta * 0.5, rtol=1e-10)
    assert rel(yade.D, paper.D) < 1e-9
    plain = mm.homogenize(mm.links(gapped, f), 1.0, 0.5, rtol=1e-10)
    assert rel(plain.D, paper.D) > 1e-3  # β matters


# ------------------------------------------------------- two-radius lattice


def cscl_affine(r_a, r_b, area, kn, ks):
    """D_aff of the CsCl lattice (edge 1) by hand: per cell 3 A–A, 3 B–B edges, 8 A–B diagonals.

    Edge links along an axis: k_N on its normal entry, k_S/4 on the two shear entries
    that contain it. The four body diagonals: Σ v vᵀ = (4/9)[[J, 0], [0, I]] and
    Σ GᵀG = (4/3) diag(1, 1, 1, ½, ½, ½) (J: 3×3 ones).
    """
    rab = {"min": min(r_a, r_b), "mean": 0.5 * (r_a + r_b), "harmonic": 2 * r_a * r_b / (r_a + r_b)}
    c_edge = math.pi * (r_a**2 + r_b**2) * 1.0  # (A_AA + A_BB)·L, V = 1
    c_diag = 2.0 * math.pi * rab[area] ** 2 * math.sqrt(3.0) / 2.0  # two links per direction
    edge = c_edge * np.diag([kn, kn, kn, ks / 2, ks / 2, ks / 2])
    vv = np.zeros((6, 6))
    vv[:3, :3] = 4.0 / 9.0
    vv[3:, 3:] = 4.0 / 9.0 * np.eye(3)
    GG = 4.0 / 3.0 * np.diag([1, 1, 1, 0.5, 0.5, 0.5])
    return edge + c_diag * (kn * vv + ks * (GG - vv))


@pytest.mark.parametrize("area", AREA_RULES)
@pytest.mark.parametrize("rule", ["paper", "gap"])
def test_cscl_two_radii_is_affine(area, rule):
    """Every particle is a centre of symmetry with a cubic fabric: D_e = D_aff exactly."""
    r_a, r_b, kn, ks = 0.5, 0.4, 1.0, 0.3
    p = cscl(3, r_a, r_b)
    net = mm.links(p, 1.3, area=area, link_rule=rule)
    assert net.count == 14 * 27 and not p.equal_radii
    hand = cscl_affine(r_a, r_b, area, kn, ks)
    res = mm.homogenize(net, kn, ks, rtol=1e-12)
    assert rel(res.affine["D"], hand) < 1e-12
    assert rel(res.D, hand) < 1e-10
    th = theory(kn, ks, net.length, net.area, net.volume)
    assert math.isclose(res.theory["E"], th["E"], rel_tol=1e-14)


@pytest.mark.parametrize("rule", FORCE_BASED)
def test_cscl_force_based_is_its_affine(rule):
    """Centro-symmetric, cubic fabric: u = Hx, φ = 0 is in equilibrium for every rule too."""
    net = mm.links(cscl(3, 0.5, 0.4), 1.3, area="harmonic", link_rule=rule)
    res = mm.homogenize(net, 1.0, 0.3, rtol=1e-12)
    assert rel(res.D, res.affine["D"]) < 1e-9
    to_paper = rel(res.affine["D"], cscl_affine(0.5, 0.4, "harmonic", 1.0, 0.3))
    if rule == "yade-cpm-noratchet":  # β = 1: the paper's affine stiffness
        assert to_paper < 1e-12
    else:  # β-scaled shear (β < 1 with a gap)
        assert to_paper > 1e-3


def test_cscl_areas_differ():
    """The area rules matter for unequal radii (the lattice test above is not trivial)."""
    Es = {a: cscl_affine(0.5, 0.4, a, 1.0, 0.3)[0, 0] for a in AREA_RULES}
    assert Es["min"] < Es["harmonic"] < Es["mean"]


# ------------------------------------------------------ polydisperse random


@pytest.mark.parametrize("rule", ["paper", "gap"])
def test_polydisperse_energy_based_symmetric_and_below_affine(poly400, rule):
    net = mm.links(poly400, 1.5, area="mean", link_rule=rule)
    if rule == "gap":
        s = rule_system(net, 1.0, 0.3, "symmetric")
        K = s.K_uu.tocsr()
        assert abs(K - K.T).max() < 1e-13 * abs(K).max()
        assert s.symmetric and s.K_Eu is None  # K_Eu = K_uEᵀ, not stored
    res = mm.homogenize(net, 1.0, 0.3, rtol=1e-10, positions=poly400.positions)
    assert np.array_equal(res.D, res.D.T)
    gap = np.linalg.eigvalsh(res.affine["D"] - res.D)
    assert gap.min() > -1e-10 * np.abs(res.D).max()
    assert gap.max() > 1e-3 * np.abs(res.D).max()  # fluctuations soften it


def test_polydisperse_affine_per_link_tensor_form(poly400):
    """Eq. 11 with per-link A, contracted literally, equals affine_stiffness."""
    net = mm.links(poly400, 1.5, area="harmonic")
    kn, ks = 1.0, 0.3
    D = np.zeros((6, 6))
    pairs = VOIGT_PAIRS
    for n, L, A in zip(net.normal, net.length, net.area):
        eps_n = np.zeros((6, 3))  # ε(E)·n for unit Voigt strains
        for c, (a, b) in enumerate(pairs):
            e = np.zeros((3, 3))
            e[a, b] = e[b, a] = 1.0 if a == b else 0.5
            eps_n[c] = e @ n
        normal = eps_n @ n
        D += (
            A
            * L
            * (kn * np.outer(normal, normal) + ks * (eps_n @ eps_n.T - np.outer(normal, normal)))
        )
    assert rel(affine_stiffness(net, kn, ks), D / net.volume) < 1e-12
    assert net.common_area is None
    assert math.isclose(net.area_length, float(np.sum(net.area * net.length)), rel_tol=1e-15)


def test_relabel_and_translate_force_based(poly400):
    p = poly400
    base = mm.homogenize(mm.links(p, 1.5, link_rule="yade-cpm"), 1.0, 0.5, rtol=1e-10)
    perm = np.random.default_rng(4).permutation(p.n)
    relabelled = mm.Packing(p.positions[perm], p.cell, radii=p.radii[perm])
    moved = p.translated([0.37 * p.cell.edge, -1.1, 2.9])
    for q in (relabelled, moved):
        res = mm.homogenize(mm.links(q, 1.5, link_rule="yade-cpm"), 1.0, 0.5, rtol=1e-10)
        assert rel(res.D, base.D) < 1e-9
    assert 1e-6 < base.asymmetry < 1e-2  # the force-based D_e is (slightly) not symmetric


@pytest.mark.parametrize("rule", RULES)
def test_homogenizer_reuse_matches_homogenize(poly400, rule):
    net = mm.links(poly400, 1.5, link_rule=rule)
    h = mm.Homogenizer(net)
    for ks in (0.2, 1.0):
        a = h(1.0, ks, rtol=1e-10)
        b = mm.homogenize(net, 1.0, ks, rtol=1e-10)
        assert rel(a.D, b.D) < 1e-9


def test_force_based_rules_differ_from_gap(poly400):
    net = {r: mm.links(poly400, 1.5, link_rule=r) for r in RULES}
    res = {r: mm.homogenize(n, 1.0, 1.0, rtol=1e-10) for r, n in net.items()}
    assert 1e-4 < rel(res["gap"].D, res["paper"].D) < 0.05
    assert res["yade-cpm"].E_mean < res["gap"].E_mean  # as in YADE (NOTES: -2 to -5 %)
    assert res["yade-cpm"].nu_mean > res["gap"].nu_mean
    for r in FORCE_BASED:
        assert res[r].asymmetry > 1e-7 and res[r].solver["name"] == "gmres"
    assert res["yade-cpm"].input["size_ratio"] == pytest.approx(
        poly400.radii.max() / poly400.radii.min()
    )


def test_radius_statistics(poly400):
    res = mm.homogenize(mm.links(poly400, 1.5), 1.0, 0.2)
    r = poly400.radii
    assert res.input["R_number_mean"] == pytest.approx(r.mean(), rel=1e-14)
    assert res.input["R_volume_mean"] == pytest.approx((r**4).sum() / (r**3).sum(), rel=1e-14)
    assert res.input["packing_fraction"] == pytest.approx(poly400.packing_fraction, rel=1e-14)
    assert poly400.packing_fraction == pytest.approx(
        4 * math.pi * (r**3).sum() / (3 * poly400.cell.edge**3), rel=1e-14
    )


def test_links_use_the_sum_of_radii():
    """L <= f (R_i + R_j): a big-small pair links where two small spheres would not."""
    pos = np.array([[1.0, 1, 1], [3.3, 1, 1], [1.0, 3.3, 1], [1.0, 1, 3.3]])
    p = mm.Packing(pos, 10.0, radii=[1.5, 0.5, 0.5, 1.0])
    net = mm.links(p, 1.2)  # reaches: 0-1 2.4, 0-3 3.0, 1-2 1.2 (L 3.25)
    got = {(int(i), int(j)) for i, j in zip(net.i, net.j)}
    assert got == {(0, 1), (0, 2), (0, 3)}


# ------------------------------------------------------------ no equilibrium


def chain_in_lattice():
    """Simple cubic bulk (R 0.85) plus a chain of small spheres wrapping the cell in x only."""
    g = np.arange(6) * 2.0
    x, y, z = np.meshgrid(g, g, g, indexing="ij")
    bulk = np.c_[x.ravel(), y.ravel(), z.ravel()] + 0.3
    chain = np.c_[np.arange(24) * 0.5, np.ones(24), np.ones(24)] + 0.3
    radii = np.r_[np.full(len(bulk), 0.85), np.full(len(chain), 0.22)]
    return mm.Packing(np.vstack([bulk, chain]), 12.0, radii=radii)


def test_chain_wrapping_one_direction_has_an_equilibrium_for_yade_cpm():
    """A chain that wraps the cell in one direction, inside a lattice: the force-based
    system is consistent (a dense solve leaves residuals ~1e-14; the old per-column
    GMRES stalled and called it 'no static equilibrium'), so D_e exists and the
    six-column GMRES finds the dense solve's D_e."""
    p = chain_in_lattice()
    ok = mm.homogenize(mm.links(p, 1.2), 1.0, 0.3)  # energy-based: fine
    assert ok.E_mean > 0
    net = mm.links(p, 1.2, link_rule="yade-cpm")
    dense = mm.homogenize(net, 1.0, 0.3, solver="dense", rtol=1e-8).D
    iterative = mm.homogenize(net, 1.0, 0.3, rtol=1e-8).D
    assert np.abs(iterative - dense).max() < 1e-6 * np.abs(dense).max()


@pytest.mark.parametrize("rule", RULES)
def test_floppy_slab_is_singular_for_every_rule(rule):
    g = np.arange(4) * 2.0
    x, y, z = np.meshgrid(g, g, np.arange(2) * 2.0, indexing="ij")
    slab = mm.Packing(np.c_[x.ravel(), y.ravel(), z.ravel()] + 0.3, 8.0, 0.9)
    with pytest.raises(SingularNetworkError):
        mm.homogenize(mm.links(slab, 1.2, link_rule=rule), 1.0, 0.3)


# ------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"area": "max"}, "unknown area rule 'max'; allowed: min, mean, harmonic"),
        ({"link_rule": "cpm"}, "unknown link rule 'cpm'; allowed: paper, gap, yade-cpm"),
    ],
)
def test_bad_rules(poly400, kwargs, message):
    with pytest.raises(InputError, match=message) as err:
        mm.links(poly400, 1.5, **kwargs)
    assert "\n" not in str(err.value)


def test_unequal_spheres_in_a_narrow_cell_have_the_d_of_their_tiling():
    """Radii 1 and 1.5 in a cube of 5 at f = 2: the pair at its 8 images within reach, the
    larger sphere with its own (3 bars), the smaller without; 3 x 3 x 3 holds single images."""
    p = mm.Packing(np.array([[1.0, 1, 1], [3.5, 3.5, 3.5]]), 5.0, radii=[1.0, 1.5])
    net = mm.links(p, 2.0)
    assert net.count == 11 and net.repeated_pairs and np.sum(net.i == net.j) == 3
    D = mm.homogenize(net, 1.0, 0.3, solver="dense").D
    tiled = mm.links(p.tile(3), 2.0)
    assert not tiled.repeated_pairs
    D_tiled = mm.homogenize(tiled, 1.0, 0.3, solver="direct").D
    assert np.abs(D - D_tiled).max() < 1e-10 * np.abs(D).max()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"radii": [1.0, -1.0]}, "particle 1 has radius -1.0"),
        ({"radii": [1.0, float("nan")]}, "particle 1 has radius nan"),
        ({"radii": [1.0]}, "radii must have shape \\(2,\\)"),
        ({"radius": 2.0, "radii": [1.0, 1.5]}, "is not the mean of the radii"),
        ({}, "give the radius"),
        # Packing(x, cell, radii) put the array into radius: "The truth value of an array
        # with more than one element is ambiguous" (a ValueError, not an InputError)
        ({"radius": [1.0, 1.5]}, "give per-particle radii as radii="),
        ({"radius": np.array([1.0, 1.5]), "radii": [1.0, 1.5]}, "radius is one number"),
    ],
)
def test_bad_radii(kwargs, message):
    with pytest.raises(InputError, match=message):
        mm.Packing(np.array([[1.0, 1, 1], [4.0, 4, 4]]), 8.0, **kwargs)


def test_radii_read_only_and_equal_snapped():
    p = mm.Packing(np.zeros((2, 3)) + [[0, 0, 0], [3, 3, 3]], 8.0, radii=[1.0, 1.0 + 1e-12])
    assert p.equal_radii and p.radius == 1.0 and np.all(p.radii == 1.0)
    with pytest.raises(ValueError):
        p.radii[0] = 2.0
    q = mm.Packing(p.positions, 8.0, 1.0)
    assert q.equal_radii and np.all(q.radii == 1.0)


def test_prefactor_needs_per_link_lengths_for_per_link_areas(poly400):
    net = mm.links(poly400, 1.5)
    assert prefactor(net.area, net.length, net.volume) == pytest.approx(
        net.area_length / (3 * net.volume), rel=1e-14
    )
    with pytest.raises(InputError, match="need the per-link lengths"):
        prefactor(net.area, float(net.length.sum()), net.volume)


def test_an_empty_packing_is_refused():
    """Packing(empty) was accepted; links() then failed with a ZeroDivisionError."""
    with pytest.raises(InputError, match="at least one particle"):
        mm.Packing(np.empty((0, 3)), 8.0, radius=1.0)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: mm.Packing([["a", "b", "c"]], 8.0, radius=1.0), "array of real numbers"),
        (lambda p: mm.Packing(np.array([[1 + 1j, 2, 3]]), 8.0, radius=1.0), "complex128"),
        (lambda p: p.translated([1.0, 2.0]), "shift must be 3 numbers"),
        (lambda p: p.transformed(np.eye(2)), "Q must be a 3 x 3 matrix"),
    ],
)
def test_positions_and_maps_of_the_wrong_kind_are_input_errors(make, message):
    """NumPy raised its own errors deep inside, or dropped imaginary parts silently."""
    p = mm.Packing(np.array([[1.0, 1, 1], [4.0, 4, 4]]), 8.0, radius=1.0)
    with pytest.raises(InputError, match=message):
        make(p)
