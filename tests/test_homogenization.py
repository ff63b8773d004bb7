"""Physics of the homogenization core against exactly known results and invariances."""

import math
from pathlib import Path

import numpy as np
import pytest

import micromacro as mm
from micromacro.conventions import VOIGT_PAIRS
from micromacro.core import elastic
from micromacro.core.network import links
from micromacro.core.stiffness import affine_stiffness

from .lattices import bcc, fcc, random_dense, simple_cubic


def rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


@pytest.fixture(scope="module")
def dense300():
    return random_dense(300, seed=3)


@pytest.mark.parametrize("cells", [3, 4, 5])
@pytest.mark.parametrize("ks", [0.0, 0.2, 1.0, 3.0])
def test_simple_cubic_equals_affine_and_hand_values(cells, ks):
    p = simple_cubic(cells)
    net = links(p, 1.05)
    assert net.count == 3 * cells**3
    kn = 1.0
    if ks == 0.0:  # SC without shear springs cannot carry shear: singular, reported
        with pytest.raises(mm.SingularNetworkError, match="shear"):
            mm.homogenize(net, kn, ks)
        return
    res = mm.homogenize(net, kn, ks)
    assert rel(res.D, res.affine["D"]) < 1e-10
    A, L, Vp = math.pi, 2.0, 8.0
    expected = np.zeros((6, 6))
    expected[[0, 1, 2], [0, 1, 2]] = A * L * kn / Vp
    expected[[3, 4, 5], [3, 4, 5]] = A * L * ks / (2 * Vp)
    assert rel(res.D, expected) < 1e-10


def test_simple_cubic_checkerboard_mechanism_even_cells():
    """Even SC lattice: counter-rotating checkerboard is a global zero mode of K_uu."""
    p = simple_cubic(4)
    net = links(p, 1.05)
    from micromacro.core.assembly import assemble

    K = assemble(net, 1.0, 0.3).K_uu.toarray()
    phi = np.zeros((p.n, 6))
    idx = np.rint(p.positions / 2.0 - 0.15).astype(int)
    phi[:, 5] = (-1.0) ** idx.sum(axis=1)  # rotation about z, alternating
    v = phi.ravel()
    assert abs(v @ K @ v) < 1e-12 * np.abs(K).max() * v @ v
    for solver in ("dense", "direct", "amg", "sa", "jacobi"):
        res = mm.homogenize(net, 1.0, 0.3, solver=solver)
        assert np.all(np.isfinite(res.D))
        assert rel(res.D, res.affine["D"]) < 1e-10


@pytest.mark.parametrize("lattice,rint", [(fcc, 1.05), (fcc, 1.5), (bcc, 1.05), (bcc, 1.2)])
@pytest.mark.parametrize("ks", [0.0, 0.25, 2.0])
def test_centrosymmetric_lattices_equal_affine(lattice, rint, ks):
    p = lattice(3)
    net = links(p, rint)
    if lattice is bcc and rint == 1.05 and ks == 0.0:
        # nearest neighbours along <111> only: central springs cannot resist e_xx - e_yy
        with pytest.raises(mm.SingularNetworkError, match="normal"):
            mm.homogenize(net, 1.0, ks)
        return
    res = mm.homogenize(net, 1.0, ks)
    assert rel(res.D, res.affine["D"]) < 1e-10


def test_eq20_and_symmetric_forms_agree(dense300):
    net = links(dense300, 1.3)
    for ks in (0.0, 0.2, 1.0, 5.0):
        a = mm.homogenize(net, 1.0, ks, form="symmetric").D
        b = mm.homogenize(net, 1.0, ks, form="eq20").D
        assert rel(a, b) < 1e-10


@pytest.mark.parametrize("rule", ["gap", "yade-cohfrict", "yade-cpm", "yade-cpm-noratchet"])
def test_eq20_and_symmetric_forms_per_rule(dense300, rule):
    """The forms agree where the torque arms add up to L (the stress is symmetric at
    equilibrium); for YADE's CPM rules (arms R_i + R_j) eq. 20's shear rows differ, warned."""
    net = links(dense300, 1.3, link_rule=rule)
    a = mm.homogenize(net, 1.0, 0.2, form="symmetric").D
    if rule not in mm.core.rules.ASYMMETRIC_STRESS:
        b = mm.homogenize(net, 1.0, 0.2, form="eq20").D
        assert rel(a, b) < 1e-8
        return
    with pytest.warns(UserWarning, match="not symmetric"):
        b = mm.homogenize(net, 1.0, 0.2, form="eq20").D
    assert rel(a[:3], b[:3]) < 1e-8  # the normal stresses are the same
    assert rel(a, b) > 1e-5


@pytest.mark.parametrize("rint", [1.05, 1.6])
@pytest.mark.parametrize("ks", [0.0, 0.1, 1.0, 10.0])
def test_affine_is_upper_bound(dense300, rint, ks):
    net = links(dense300, rint)
    res = mm.homogenize(net, 1.0, ks)
    lam = np.linalg.eigvalsh(res.affine["D"] - res.D)
    assert lam.min() > -1e-10 * np.abs(res.D).max()
    assert lam.max() > 1e-3 * np.abs(res.D).max()  # random packing: strictly below affine


def test_a_force_based_rule_above_its_own_affine_stiffness_is_no_error():
    """yade-cpm has no minimum principle: its (beta-scaled) affine D is no strict bound.
    On 3 spheres at R_int/R = 3, D_e exceeds it by 1.03e-5 of its largest eigenvalue and
    is right (the 4 x 4 x 4 tiling gives it to 1e-14); it raised IllConditionedError."""
    p = mm.pack(3, seed=3)
    net = links(p, 3.0, link_rule="yade-cpm")
    res = mm.homogenize(net, 1.0, 0.2)
    M = res.affine["D"] - res.D
    scale = np.linalg.eigvalsh(res.affine["D"])[-1]
    assert np.linalg.eigvalsh(0.5 * (M + M.T))[0] < -1e-5 * scale  # above it
    tiled = mm.homogenize(links(p.tile(4), 3.0, link_rule="yade-cpm"), 1.0, 0.2, check=False)
    assert np.abs(res.D - tiled.D).max() < 1e-10 * np.abs(res.D).max()


def test_dense_refuses_large_cells_at_once(tmp_path, capsys):
    """solver='dense' on 1331 particles was an O(N^3) eigen-decomposition of a 7992² matrix
    (minutes; at N = 1e5 a 2.6 TB allocation): now a one-line InputError, before any work."""
    from micromacro.cli import main
    from micromacro.core.solver import DENSE_MAX

    p = simple_cubic(11)
    assert p.n > DENSE_MAX
    with pytest.raises(mm.InputError, match="'dense'.*at most 1000 particles.*1331"):
        mm.homogenize(links(p, 1.05), 1.0, 0.2, solver="dense")
    path = tmp_path / "sc.txt"
    mm.write_packing(p, path)
    args = ["homogenize", str(path), "--rint-ratio", "1.05", "--ks-kn", "0.2", "--solver", "dense"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "use 'auto', 'direct' or 'sa'" in err


def test_solvers_agree_with_dense_pseudoinverse(dense300):
    net = links(dense300, 1.3)
    ref = mm.homogenize(net, 1.0, 0.3, solver="dense").D
    for solver in ("direct", "amg", "sa", "jacobi", "auto"):
        D = mm.homogenize(net, 1.0, 0.3, solver=solver, positions=dense300.positions).D
        assert rel(D, ref) < 1e-9


def test_translation_relabelling_and_fixed_particle_invariance(dense300):
    p = dense300
    ref = mm.homogenize(links(p, 1.3), 1.0, 0.4).D
    moved = p.translated([0.37 * p.cell.edge, -1.3, 2.9])
    assert rel(mm.homogenize(links(moved, 1.3), 1.0, 0.4).D, ref) < 1e-10
    perm = np.random.default_rng(0).permutation(p.n)
    relabelled = mm.Packing(p.positions[perm], p.cell, p.radius)
    assert rel(mm.homogenize(links(relabelled, 1.3), 1.0, 0.4).D, ref) < 1e-10
    for fixed in (0, 17, p.n - 1):
        assert rel(mm.homogenize(links(p, 1.3), 1.0, 0.4, fixed=fixed).D, ref) < 1e-10


@pytest.mark.parametrize("rule", ["paper", "yade-cpm"])
@pytest.mark.parametrize("solver", ["auto", "direct", "dense", "sa"])
def test_D_does_not_depend_on_the_length_unit(dense300, rule, solver):
    """D_e (a stress per strain) is the same for the packing in any length unit, here
    radii of 1e-9 and 1e9 (nanoparticles in metres, or micrometres for a rock mass):
    the zero-diagonal test once pinned every rotation below R ~ 1e-6, and the force-based
    rules' equilibrium check added forces to moments."""
    radii = np.random.default_rng(1).uniform(0.9, 1.0, dense300.n)
    p = mm.Packing(dense300.positions, dense300.cell, radii=radii)
    ref = mm.homogenize(links(p, 1.4, link_rule=rule), 1.0, 0.5, solver=solver)
    for scale in (1e-9, 1e9):
        q = mm.Packing(p.positions * scale, p.cell.matrix * scale, radii=p.radii * scale)
        res = mm.homogenize(links(q, 1.4, link_rule=rule), 1.0, 0.5, solver=solver)
        assert res.solver["pinned_dofs"] == ref.solver["pinned_dofs"] == 3
        assert rel(res.D, ref.D) < 1e-10


def test_pinned_dofs_are_the_same_in_any_length_unit():
    """A rattler (zero block) and rotations without stiffness are pinned; a rotation
    diagonal 1e-12 of the translations' in a cell of spacing 1e-6 (so 1 in that unit) is not."""
    from micromacro.core.solver.pinning import pinned_dofs

    diag = np.tile([2.0, 2.0, 2.0, 1.0, 1.0, 1.0], 4)
    diag[6:12] = 0.0  # a rattler
    diag[21:24] = 1e-30  # rotations of a particle whose links have k_S = 0
    for ell in (1e-6, 1.0, 1e6):
        d = diag * np.tile([1.0, 1.0, 1.0, ell**2, ell**2, ell**2], 4)
        pinned = pinned_dofs(d, 0, 4 * ell**3)
        want = np.zeros(24, dtype=bool)
        want[0:3] = want[6:12] = want[21:24] = True
        assert np.array_equal(pinned, want)


def voigt_rotate(D, R):
    """Rotate a Voigt stiffness (engineering shear) by the rotation matrix R."""
    pairs = VOIGT_PAIRS
    C = np.zeros((3, 3, 3, 3))
    for I, (i, j) in enumerate(pairs):
        for J, (k, l) in enumerate(pairs):
            for a, b in {(i, j), (j, i)}:
                for c, d in {(k, l), (l, k)}:
                    C[a, b, c, d] = D[I, J]
    Cr = np.einsum("ai,bj,ck,dl,ijkl->abcd", R, R, R, R, C)
    return np.array([[Cr[i, j, k, l] for (k, l) in pairs] for (i, j) in pairs])


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_rotation_by_90_degrees_permutes_D(dense300, axis):
    p = dense300
    R = np.zeros((3, 3))
    a, b = [k for k in range(3) if k != axis]
    R[axis, axis] = 1.0
    R[a, b], R[b, a] = -1.0, 1.0
    rotated = mm.Packing(p.positions @ R.T, p.cell, p.radius)
    D = mm.homogenize(links(p, 1.3), 1.0, 0.2).D
    Dr = mm.homogenize(links(rotated, 1.3), 1.0, 0.2).D
    assert rel(Dr, voigt_rotate(D, R)) < 1e-10
    assert rel(Dr, D) > 1e-4  # the random packing is not exactly isotropic: the test can tell


def _hole(p, rint, keep):
    """Remove all particles linked to a chosen site except the ``keep`` nearest; return base, site."""
    site = p.positions[0] + 0.3
    d = p.positions - site
    d -= p.cell.edge * np.rint(d / p.cell.edge)
    dist = np.linalg.norm(d, axis=1)
    near = np.argsort(dist)
    within = near[dist[near] <= 2 * rint * p.radius + 1e-9]
    drop = within[keep:]
    # also the kept ones must not be too close to the site
    base = mm.Packing(np.delete(p.positions, drop, axis=0), p.cell, p.radius)
    return base, site


@pytest.mark.parametrize("keep", [0, 1, 2])
def test_rattler_and_one_or_two_link_particles_leave_D_unchanged(dense300, keep):
    rint = 1.05
    base, site = _hole(dense300, rint, keep)
    with_site = mm.Packing(np.vstack([base.positions, site]), base.cell, base.radius)
    net = links(with_site, rint)
    assert net.degree[-1] == keep
    for ks in (0.0, 0.3):
        D0 = mm.homogenize(links(base, rint), 1.0, ks).D
        D1 = mm.homogenize(net, 1.0, ks).D
        if keep == 2 and ks > 0:
            # two links with shear springs make a stiff strut between the neighbours:
            # D_e changes, but the remaining zero mode (rotation about the axis through
            # both contact points) must not spoil the solve
            assert np.all(np.isfinite(D1)) and 1e-8 < rel(D1, D0) < 0.05
        else:  # rattler, one link, or two central bars (a planar mechanism): no energy
            assert rel(D1, D0) < 1e-10


def test_affine_isotropic_fit_reproduces_theory_exactly(dense300):
    for rint in (1.05, 1.6):
        net = links(dense300, rint)
        for kn, ks in ((1.0, 0.0), (1.0, 0.3), (2.0, 7.0), (0.0, 1.0)):
            D = affine_stiffness(net, kn, ks)
            iso = elastic.isotropic_fit(D)
            th = elastic.theory(kn, ks, net.length.sum(), net.area, net.volume)
            assert iso["nu"] == pytest.approx(th["nu"], rel=1e-12, abs=1e-12)
            assert iso["E"] == pytest.approx(th["E"], rel=1e-12, abs=1e-12)


def test_affine_voigt_matches_tensor_form_of_eq11(dense300):
    """Eq. (11) with N = n⊗n and T = n·I_S − n⊗n⊗n, contracted literally."""
    net = links(dense300, 1.3)
    kn, ks = 1.0, 0.3
    d = np.eye(3)
    IS = 0.5 * (np.einsum("ik,jl->ijkl", d, d) + np.einsum("il,jk->ijkl", d, d))
    C = np.zeros((3, 3, 3, 3))
    for n, L, A in zip(net.normal, net.length, net.area):
        N = np.outer(n, n)
        T = np.einsum("i,ijkl->jkl", n, IS) - np.einsum("i,j,k->ijk", n, n, n)
        C += A * L * (kn * np.einsum("ij,kl->ijkl", N, N) + ks * np.einsum("rij,rkl->ijkl", T, T))
    C /= net.volume
    pairs = VOIGT_PAIRS
    Dt = np.array([[C[i, j, k, l] for (k, l) in pairs] for (i, j) in pairs])
    assert rel(affine_stiffness(net, kn, ks), Dt) < 1e-12


def test_large_interaction_radius_matches_theory():
    p = random_dense(400, seed=5)
    net = links(p, 3.0)
    for ks in (0.05, 0.3, 1.0):
        res = mm.homogenize(net, 1.0, ks)
        assert abs(res.nu_mean - (1 - ks) / (4 + ks)) < 0.02
        assert abs(res.isotropic["nu"] - (1 - ks) / (4 + ks)) < 0.02


def test_kn_zero_limit():
    p = random_dense(300, seed=3)
    res = mm.homogenize(links(p, 1.3), 0.0, 1.0)
    assert np.allclose(res.nu, -1.0) and np.allclose(res.E, 0.0)
    assert np.all(res.G > 0)
    assert res.isotropic["nu"] == pytest.approx(-1.0, abs=1e-8)
    assert res.isotropic["K"] == 0.0 == res.isotropic["E"]  # was ~1e-13 of rounding
    assert res.isotropic["G"] == pytest.approx(res.G.mean(), rel=0.05)
    # continuity: a tiny kn gives nearly the same shear moduli
    near = mm.homogenize(links(p, 1.3), 1e-7, 1.0)
    assert np.allclose(near.G, res.G, rtol=1e-4)
    assert np.allclose(near.nu, -1.0, atol=1e-3)


def test_isotropic_material_constants_roundtrip():
    E, nu = 3.0, 0.2
    lam, mu = E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))
    D = np.zeros((6, 6))
    D[:3, :3] = lam
    D[[0, 1, 2], [0, 1, 2]] += 2 * mu
    D[[3, 4, 5], [3, 4, 5]] = mu
    o = elastic.orthotropic(D)
    assert np.allclose(o["E"], E) and np.allclose(o["nu"], nu) and np.allclose(o["G"], mu)
    a = elastic.anisotropy(D, o["E"], o["nu"], o["G"])
    assert all(abs(v) < 1e-12 for v in a.values())
    iso = elastic.isotropic_fit(D)
    assert iso["E"] == pytest.approx(E) and iso["nu"] == pytest.approx(nu)
    # an orthotropic compliance: nu_ij = -C_ji / C_ii
    C = np.linalg.inv(D)
    C[1, 0] = C[0, 1] = -0.05
    o2 = elastic.orthotropic(np.linalg.inv(C))
    assert o2["nu"][0] == pytest.approx(0.05 / C[0, 0])


def test_floppy_network_is_reported():
    p = random_dense(200, seed=2, fraction=0.3)
    net = links(p, 1.0)
    with pytest.raises(mm.SingularNetworkError, match="larger rint_ratio"):
        mm.homogenize(net, 1.0, 0.2)


def test_auto_solver_choice():
    from micromacro.core.solver import choose_solver

    assert choose_solver(100, 18.0) == "direct"
    assert choose_solver(150, 18.0) == "direct"
    assert choose_solver(200, 18.0) == "sa"  # benchmarks/bench_small.py: fastest from 200
    assert choose_solver(1000, 18.0) == "sa"  # R_int/R = 1.6: 2.2x faster than amg
    assert choose_solver(3000, 600.0) == "sa"  # R_int/R = 5
    assert choose_solver(10_000, 18.0) == "sa"  # large cells: threaded multigrid
    assert choose_solver(10_000, 600.0) == "sa"


def test_kn_zero_with_jacobi_and_amg_agree():
    p = random_dense(300, seed=3)
    net = links(p, 1.3)
    ref = mm.homogenize(net, 0.0, 1.0, solver="dense").D
    for solver in ("amg", "sa", "jacobi", "direct"):
        assert rel(mm.homogenize(net, 0.0, 1.0, solver=solver).D, ref) < 1e-8


def test_homogenizer_reuses_assembly_and_matches_homogenize(dense300):
    net = links(dense300, 1.3)
    h = mm.Homogenizer(net, positions=dense300.positions)
    for kn, ks in ((1.0, 0.0), (1.0, 0.25), (2.0, 7.0), (0.0, 1.0)):
        a = h(kn, ks).D
        b = mm.homogenize(net, kn, ks).D
        assert rel(a, b) < 1e-9
    assert h._systems is not None
    with pytest.raises(mm.InputError):
        h(-1.0, 0.2)


def test_homogenizer_owns_the_assembly_and_homogenize_is_its_one_shot(dense300, monkeypatch):
    """homogenize has only public keywords and assembles K at (kn, ks) directly; a
    Homogenizer assembles its unit systems and moment units once over every (kn, ks)."""
    import inspect

    from micromacro.core import link_systems

    params = inspect.signature(mm.homogenize).parameters
    assert not [k for k in params if k.startswith("_")]
    net = links(dense300, 1.3)
    calls = {"unit_systems": 0, "moment_units": 0}

    def counting(name):
        real = getattr(link_systems, name)

        def wrapped(*args, **kw):
            calls[name] += 1
            return real(*args, **kw)

        return wrapped

    for name in calls:
        monkeypatch.setattr(link_systems, name, counting(name))
    one = mm.homogenize(net, 1.0, 0.25)
    assert calls == {"unit_systems": 0, "moment_units": 0}
    h = mm.Homogenizer(net, positions=dense300.positions)
    for kn, ks in ((1.0, 0.25), (2.0, 7.0), (0.0, 1.0)):
        h(kn, ks, kb_kn=0.5, kt_ks=0.1)
    assert calls == {"unit_systems": 1, "moment_units": 1}
    assert rel(h(1.0, 0.25).D, one.D) < 1e-9
    assert calls == {"unit_systems": 1, "moment_units": 1}


def test_amg_vcycle_matches_pyamg_preconditioner():
    """Our one-V-cycle operator is PyAMG's preconditioner without its residual checks."""
    import pyamg
    import scipy.sparse as sp

    from micromacro.core.solver.amg import vcycle_operator

    A = pyamg.gallery.poisson((30, 30, 6), format="csr")
    A = (A + sp.identity(A.shape[0])).tobsr(blocksize=(6, 6))
    ml = pyamg.smoothed_aggregation_solver(
        A,
        symmetry="symmetric",
        max_coarse=120,
        improve_candidates=None,
        presmoother=("block_gauss_seidel", {"sweep": "forward"}),
        postsmoother=("block_gauss_seidel", {"sweep": "backward"}),
    )
    assert len(ml.levels) > 1
    b = np.random.default_rng(1).random((A.shape[0], 2))
    ours = vcycle_operator(ml) @ b
    theirs = np.column_stack([ml.aspreconditioner() @ c for c in b.T])
    assert np.array_equal(ours, theirs)


def test_amg_result_is_reproducible_bit_for_bit(dense300):
    net = links(dense300, 1.3)
    a = mm.homogenize(net, 1.0, 0.2, solver="amg").D
    np.random.seed(99)  # the global generator's state must not matter
    b = mm.homogenize(net, 1.0, 0.2, solver="amg").D
    assert np.array_equal(a, b)


def test_finite_clusters_store_no_energy_with_every_backend():
    """A dimer and a trimer in holes of the packing (finite clusters) leave D_e unchanged."""
    p = random_dense(400, seed=8)
    pos = p.positions
    holes = [pos[0], pos[200]]
    keep = np.ones(p.n, bool)
    for c in holes:
        d = pos - c
        d -= p.cell.edge * np.rint(d / p.cell.edge)
        keep &= np.linalg.norm(d, axis=1) > 4.5
    base = mm.Packing(pos[keep], p.cell, p.radius)
    dimer = holes[0] + np.array([[-1.0, 0, 0], [1.0, 0, 0]])
    trimer = holes[1] + np.array([[-1.0, 0, 0], [1.0, 0, 0], [0, np.sqrt(3.0), 0]])
    full = mm.Packing(np.vstack([base.positions, dimer, trimer]), p.cell, p.radius)
    rint = 1.05
    net = links(full, rint)
    assert net.degree[-5:].tolist() == [1, 1, 2, 2, 2]
    ref = mm.homogenize(links(base, rint), 1.0, 0.3, solver="direct").D
    for solver in ("direct", "amg", "sa", "jacobi"):
        D = mm.homogenize(net, 1.0, 0.3, solver=solver, positions=full.positions).D
        assert rel(D, ref) < 1e-8, solver


def _brute_pairs(x, cell, cutoff):
    """Every (i < j, k) with |x_j + kC − x_i| ≤ cutoff, by brute force over k ∈ [-3, 3]³."""
    r = np.arange(-3, 4)
    ks = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)
    out = set()
    for i in range(len(x)):
        for j in range(i + 1, len(x)):
            for k in ks:
                if np.linalg.norm(x[j] + k * cell - x[i]) <= cutoff:
                    out.add((i, j, *map(int, k)))
    return out


@pytest.mark.parametrize("cell, cutoff", [(10.0, 3.0), (10.0, 4.9), (3.0, 2.5), (2.0, 3.1)])
def test_periodic_pairs_match_brute_force_in_large_and_small_cells(cell, cutoff):
    from micromacro.core.neighbours import periodic_pairs

    x = np.random.default_rng(7).random((12, 3)) * cell
    pairs = periodic_pairs(x, cell, cutoff, sort=True)
    found = {(int(i), int(j), *map(int, k)) for i, j, k in zip(pairs.i, pairs.j, pairs.shift)}
    assert found == _brute_pairs(x, cell, cutoff)
    assert len(found) == pairs.n  # no pair listed twice
    assert np.allclose(pairs.d, x[pairs.j] + pairs.shift * cell - x[pairs.i], atol=1e-12)
    assert np.all(np.diff(pairs.i) >= 0)


def test_amg_setup_never_touches_numpys_global_generator(dense300, monkeypatch):
    """Issue 13: the set-up seeded np.random's global state (threads raced on it)."""
    net = links(dense300, 1.3)
    ref = mm.homogenize(net, 1.0, 0.2, solver="amg").D

    def forbidden(*args, **kwargs):
        raise AssertionError("NumPy's global generator was used")

    for name in ("seed", "get_state", "set_state", "rand", "random"):
        monkeypatch.setattr(np.random, name, forbidden)
    assert np.array_equal(mm.homogenize(net, 1.0, 0.2, solver="amg").D, ref)


def test_amg_hierarchy_equals_pyamgs_smoothed_aggregation(dense300):
    """Our hierarchy is PyAMG's, with the start vectors from a local generator."""
    import pyamg
    import scipy.sparse as sp

    from micromacro.core.assembly import assemble
    from micromacro.core.solver import amg

    A = assemble(links(dense300, 1.3), 1.0, 0.2).K_uu + 1e-8 * np.eye(6 * dense300.n)
    A = sp.bsr_matrix(A, blocksize=(6, 6))
    B = amg.rigid_modes(dense300.positions, dense300.n)
    np.random.seed(amg.AMG_SEED)
    theirs = pyamg.smoothed_aggregation_solver(
        A.copy(), B=B, symmetry="symmetric", max_coarse=amg.MAX_COARSE, improve_candidates=None
    )
    ours = amg.sa_hierarchy(A.copy(), B, np.random.RandomState(amg.AMG_SEED))
    assert len(ours.levels) == len(theirs.levels) > 1
    for a, b in zip(ours.levels, theirs.levels):
        assert np.array_equal(a.A.toarray(), b.A.toarray())
    other = amg.sa_hierarchy(A.copy(), B, np.random.default_rng(5))
    assert rel(other.levels[-1].A.toarray(), ours.levels[-1].A.toarray()) < 1e-2


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("rint", [1.8, 2.0, 2.2])
def test_dilute_network_of_round_off_stiffness_is_singular(seed, rint):
    """Issue 14.1: phi = 0.05, every eigenvalue of D_e round-off; reported, not returned."""
    p = mm.Packing(np.random.default_rng(seed).random((100, 3)) * 20.0, 20.0, 1.0)
    net = links(p, rint)
    with pytest.raises(mm.SingularNetworkError, match="cannot carry load.*larger rint_ratio"):
        mm.homogenize(net, 1.0, 0.2)


def test_huge_ks_kn_suggests_infinity_not_a_larger_rint_ratio():
    net = links(random_dense(300, seed=3), 1.6)
    with pytest.raises(mm.SingularNetworkError, match="volumetric") as err:
        mm.homogenize(net, 1.0, 1e10)
    assert "--ks-kn inf" in str(err.value) and "larger rint_ratio" not in str(err.value)
    assert mm.homogenize(net, 0.0, 1.0).G_mean > 0  # the remedy works


@pytest.mark.parametrize("kn, ks", [(1.0, 0.0), (1.0, 0.2), (1.0, 1e6), (0.0, 1.0)])
def test_jammed_packing_at_contact_radius_is_not_singular(kn, ks):
    p = mm.read_packing(Path(__file__).parent.parent / "examples" / "random500.txt")
    res = mm.homogenize(links(p, 1.05), kn, ks)
    assert res.G_mean > 0 and (kn == 0 or res.E_mean > 0)


def test_numbers_given_as_text_or_bools_are_refused(dense300):
    """float() took "1" and True: kn="1", rint_ratio=True (taken as 1) ran."""
    with pytest.raises(mm.InputError, match="rint_ratio must be a number, got True"):
        links(dense300, True)
    with pytest.raises(mm.InputError, match="rint_ratio must be a number, got '1.3'"):
        links(dense300, "1.3")
    with pytest.raises(mm.InputError, match="kn must be a number, got '1'"):
        mm.homogenize(links(dense300, 1.3), "1", 0.2)


@pytest.mark.parametrize(
    "options, message",
    [
        ({"rtol": "x"}, "rtol must be a number in"),
        ({"rtol": -1.0}, "rtol must be a number in"),
        ({"rtol": float("nan")}, "rtol must be a number in"),
        ({"rtol": 1.0}, "rtol must be a number in"),
        ({"rtol": 0.5}, "stops the solve before D_e has converged"),  # was E +183 % (jacobi)
        ({"rtol": "1e-6"}, "rtol must be a number in"),
        ({"rtol": 2e-3}, r"rtol must be a number in \(0, 0.001\]"),
        ({"fixed": 2.5}, "fixed must be a particle index"),
        ({"fixed": True}, "fixed must be a particle index"),
        ({"check": "no"}, "check must be True or False"),
    ],
)
def test_bad_solve_options_are_input_errors(dense300, options, message):
    """A wrong type or range is a one-line InputError, not a NumPy error deep in the
    solver or silently accepted (rtol = -1 ran the solver to its iteration limit)."""
    net = links(dense300, 1.3)
    with pytest.raises(mm.InputError, match=message):
        mm.homogenize(net, 1.0, 0.2, **options)
    with pytest.raises(mm.InputError, match=message):
        mm.Homogenizer(net)(1.0, 0.2, **options)


@pytest.mark.parametrize(
    "positions, message",
    [
        (np.zeros((5, 3)), r"positions must be the \(300, 3\) particle centres"),
        (np.zeros((3, 300)), r"positions must be the \(300, 3\) particle centres"),
        ("x", "positions must be"),
        (np.full((300, 3), np.nan), "finite"),
    ],
)
@pytest.mark.parametrize("solver", ["direct", "sa"])
def test_bad_positions_are_input_errors(dense300, positions, message, solver):
    """positions of the wrong shape gave a NumPy broadcast error inside the AMG set-up
    (solver sa or amg) and were silently ignored by the direct solver."""
    net = links(dense300, 1.3)
    with pytest.raises(mm.InputError, match=message):
        mm.homogenize(net, 1.0, 0.2, solver=solver, positions=positions)
    with pytest.raises(mm.InputError, match=message):
        mm.Homogenizer(net, positions=positions)
    with pytest.raises(mm.InputError, match=message):
        mm.Homogenizer(net)(1.0, 0.2, solver=solver, positions=positions)


def test_positions_given_as_a_list_are_used(dense300):
    net = links(dense300, 1.3)
    ref = mm.homogenize(net, 1.0, 0.2, solver="sa", positions=dense300.positions).D
    got = mm.homogenize(net, 1.0, 0.2, solver="sa", positions=dense300.positions.tolist()).D
    assert np.array_equal(got, ref)


@pytest.mark.parametrize("make", [mm.homogenize, mm.Homogenizer])
def test_a_packing_instead_of_its_network_is_an_input_error(dense300, make):
    """homogenize(packing) raised AttributeError: 'Packing' object has no attribute
    'count'; Homogenizer(packing) was accepted and failed so on the first call."""
    with pytest.raises(mm.InputError, match=r"links\(packing, rint_ratio"):
        make(dense300)
    with pytest.raises(mm.InputError, match="LinkNetwork"):
        make(dense300.positions)


@pytest.mark.parametrize("thing", ["positions", "network"])
def test_links_of_something_that_is_not_a_packing_is_an_input_error(dense300, thing):
    arg = dense300.positions if thing == "positions" else links(dense300, 1.3)
    with pytest.raises(mm.InputError, match="packing must be a micromacro.Packing"):
        links(arg, 1.3)


def test_homogenizer_names_its_own_options_in_errors(dense300):
    h = mm.Homogenizer(links(dense300, 1.3))
    with pytest.raises(TypeError, match=r"Homogenizer\(\.\.\.\)\(kn, ks, \*\*options\).*'form'"):
        h(1.0, 0.2, form="eq20")
    with pytest.raises(TypeError, match="ks_kn.*allowed: fixed, solver"):
        h(1.0, 0.2, ks_kn=0.2)


def test_homogenizer_call_options_are_those_of_its_solve():
    import inspect

    from micromacro.core.homogenization import _CALL_OPTIONS

    params = inspect.signature(mm.Homogenizer._solve).parameters
    assert set(_CALL_OPTIONS) == set(params) - {"self", "kn", "ks", "reuse"}
    assert set(_CALL_OPTIONS) == set(inspect.signature(mm.homogenize).parameters) - {
        "net",
        "kn",
        "ks",
        "form",
    }
