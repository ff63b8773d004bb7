"""The ``"sa"`` multigrid backend (issue 16): kernels against SciPy, the V-cycle's
symmetry, thread invariance, the pattern cache, and D_e against exact results."""

import warnings

import numba
import numpy as np
import pytest
import scipy.sparse as sp

import micromacro as mm
from micromacro.core.assembly import assemble
from micromacro.core.network import links
from micromacro.core.solver import condense, kernels, sa

from .lattices import bcc, fcc, random_dense


def rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def random_bsr(nrows, ncols, density, rng, dtype=np.float64, r=6, c=6):
    m = sp.random(nrows, ncols, density=density, random_state=rng, format="csr")
    m = m + sp.eye(nrows, ncols, format="csr")  # no empty row when square
    pattern = m.tobsr(blocksize=(1, 1))
    data = rng.standard_normal((pattern.nnz, r, c)).astype(dtype)
    return sp.bsr_matrix((data, pattern.indices, pattern.indptr), shape=(nrows * r, ncols * c))


@pytest.fixture(scope="module")
def packing():
    return random_dense(400, seed=5)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_bsr_product_and_residual_match_scipy(dtype):
    rng = np.random.default_rng(1)
    m = random_bsr(50, 50, 0.1, rng, dtype)
    A = sa.Bsr.of(m)
    x = rng.standard_normal((50, 6, 6))
    b = rng.standard_normal((50, 6, 6))
    ref = (m.astype(np.float64) @ x.reshape(300, 6)).reshape(50, 6, 6)
    assert rel(A.mm(x), ref) < 1e-13
    assert rel(A.residual(x, b), b - ref) < 1e-13


def test_spgemm_matches_scipy_with_empty_rows_and_rectangles():
    rng = np.random.default_rng(2)
    a = random_bsr(40, 40, 0.08, rng)
    a.data[:12] = 0.0  # explicit zero blocks stay in the pattern
    b = random_bsr(40, 15, 0.1, rng)
    b = sp.bsr_matrix(b.toarray() * np.repeat(rng.random(40) > 0.3, 6)[:, None], blocksize=(6, 6))
    c = sa.matmul(sa.Bsr.of(a), sa.Bsr.of(b), np.float64)
    assert rel(c.scipy().toarray(), (a @ b).toarray()) < 1e-13
    assert np.all(np.diff(c.indices[c.indptr[0] : c.indptr[1]]) > 0)  # sorted columns
    again = sa.matmul(sa.Bsr.of(a), sa.Bsr.of(b), np.float64, (c.indptr, c.indices))
    assert np.array_equal(again.data, c.data)


def test_prolongator_is_jacobi_smoothed_tentative():
    rng = np.random.default_rng(3)
    m = random_bsr(30, 30, 0.1, rng)
    A = sa.Bsr.of(m)
    dinv = rng.standard_normal((30, 6, 6))
    agg = rng.integers(0, 7, 30)
    T = sp.bsr_matrix((rng.standard_normal((30, 6, 6)), agg, np.arange(31)), shape=(180, 42)).tobsr(
        blocksize=(6, 6)
    )
    P = sa.prolongator(A, dinv, 2.0, sa.Bsr.of(T))
    Dinv = sp.block_diag(list(dinv)).toarray()
    expected = T.toarray() - (sa.OMEGA / 2.0) * Dinv @ m.toarray() @ T.toarray()
    assert rel(P.scipy().toarray(), expected) < 1e-12


def _scaled(packing, rint=1.6, ks=0.2):
    from micromacro.core.solver import _scale
    from micromacro.core.solver.amg import rigid_modes

    system = assemble(links(packing, rint), 1.0, ks)
    sc = _scale(system, 0, 1e-8)
    B = rigid_modes(packing.positions, packing.n) / sc.s[:, None]
    B[sc.pinned] = 0.0
    return sc, B


def test_vcycle_is_symmetric_positive_definite(packing):
    sc, B = _scaled(packing)
    h = sa.build_hierarchy(sc.As, B)
    assert len(h.levels) >= 2
    assert h.levels[1].A.data.dtype == sa.COARSE_DTYPE
    rng = np.random.default_rng(4)
    u, v = rng.standard_normal((2, packing.n, 6, 6))
    Mu, Mv = h.vcycle(u), h.vcycle(v)
    a, b = np.einsum("nik,nik->k", v, Mu), np.einsum("nik,nik->k", u, Mv)
    assert np.abs(a - b).max() < 1e-6 * np.abs(a).max()  # float32 coarse levels: round-off
    assert np.all(np.einsum("nik,nik->k", u, Mu) > 0)


@pytest.mark.slow  # 10 s (issue 27.5)
def test_lanczos_estimate_is_close_to_the_largest_eigenvalue(packing):
    sc, _ = _scaled(packing)
    A = sa.Bsr.of(sc.As)
    D = A.diagonal_blocks()
    dinv = sa.pseudo_inverse_blocks(D)
    lmax = sa.lanczos_lmax(A, D, dinv, np.random.RandomState(0))
    # D⁻¹A is similar to L⁻¹AL⁻ᵀ (D = LLᵀ per block): a symmetric eigenproblem, 10× cheaper
    Linv = sp.block_diag(list(np.linalg.inv(np.linalg.cholesky(D))))
    exact = np.linalg.eigvalsh((Linv @ sc.As @ Linv.T).toarray()).max()
    assert 0.9 * exact < lmax <= exact * (1 + 1e-8)


@pytest.mark.parametrize("lattice", [fcc, bcc])
def test_sa_on_centrosymmetric_lattices_equals_affine(lattice):
    p = lattice(5)
    res = mm.homogenize(links(p, 1.2), 1.0, 0.3, solver="sa", positions=p.positions)
    assert res.solver["name"] == "sa"
    assert rel(res.D, res.affine["D"]) < 1e-8


@pytest.mark.parametrize("ks", [0.0, 0.2, 1.0])
def test_sa_matches_direct_on_a_random_packing(packing, ks):
    net = links(packing, 1.5)
    ref = mm.homogenize(net, 1.0, ks, solver="direct", check=False).D
    D = mm.homogenize(net, 1.0, ks, solver="sa", positions=packing.positions, check=False).D
    assert rel(D, ref) < 1e-8


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two Numba threads")
def test_one_and_two_threads_give_the_same_bits(packing):
    system = assemble(links(packing, 1.6), 1.0, 0.2)
    D1, i1 = condense(system, solver="sa", positions=packing.positions, threads=1)
    D2, i2 = condense(system, solver="sa", positions=packing.positions, threads=2)
    assert (i1.threads, i2.threads) == (1, 2)
    assert np.array_equal(D1, D2) and i1.iterations == i2.iterations


def test_pattern_cache_is_reused_and_changes_nothing(packing):
    net = links(packing, 1.6)
    cache: dict = {}
    plain = condense(assemble(net, 1.0, 0.5), solver="sa", positions=packing.positions)[0]
    first = condense(assemble(net, 1.0, 0.5), solver="sa", positions=packing.positions, cache=cache)
    records = list(cache["sa"])
    other = condense(assemble(net, 1.0, 0.1), solver="sa", positions=packing.positions, cache=cache)
    assert np.array_equal(first[0], plain)
    assert all(a is b for a, b in zip(records, cache["sa"]))  # the same records, reused
    ref = condense(assemble(net, 1.0, 0.1), solver="direct")[0]
    assert rel(other[0], ref) < 1e-8


def test_bad_thread_count_is_refused(packing):
    system = assemble(links(packing, 1.6), 1.0, 0.2)
    with pytest.raises(mm.InputError, match="threads"):
        condense(system, solver="sa", threads=0)


def test_block_inverses_cholesky_and_pseudo_inverse():
    """SPD blocks by Cholesky equal the exact inverse; singular ones get the pseudo-inverse."""
    rng = np.random.default_rng(3)
    g = rng.standard_normal((50, 6, 6))
    blocks = g @ np.swapaxes(g, 1, 2) + 0.1 * np.eye(6)
    blocks[7] = 0.0  # a missing block
    v = rng.standard_normal((6, 4))
    blocks[9] = v @ v.T  # rank 4
    blocks[11, 2, 2] = -10.0  # indefinite
    out = sa.pseudo_inverse_blocks(blocks)
    good = np.setdiff1d(np.arange(50), [7, 9, 11])
    assert rel(out[good], np.linalg.inv(blocks[good])) < 1e-10
    assert np.array_equal(out[7], np.zeros((6, 6)))
    assert rel(out[9], np.linalg.pinv(blocks[9])) < 1e-8
    w, v = np.linalg.eigh(blocks[11])  # negative eigenvalues are dropped too
    assert w.min() < 0
    assert rel(out[11], (v[:, w > 0] / w[w > 0]) @ v[:, w > 0].T) < 1e-8


def test_kernel_chunking_covers_every_row():
    """More chunks than rows and fewer: every block row is computed exactly once."""
    rng = np.random.default_rng(7)
    for n in (3, kernels.MM_CHUNKS + 5):
        m = random_bsr(n, n, 0.05, rng)
        x = rng.standard_normal((n, 6, 6))
        assert rel(sa.Bsr.of(m).mm(x), (m @ x.reshape(-1, 6)).reshape(n, 6, 6)) < 1e-13


def test_threads_option_reaches_the_solver_and_is_checked(packing):
    net = links(packing, 1.6)
    res = mm.homogenize(net, 1.0, 0.2, solver="sa", positions=packing.positions, threads=1)
    assert res.solver["threads"] == 1
    with pytest.raises(mm.InputError, match="threads"):
        mm.homogenize(net, 1.0, 0.2, solver="amg", threads=-1)


def test_in_place_chunked_scaling_gives_the_same_bits(packing, monkeypatch):
    """overwrite=True scales K_uu's own memory, in chunks of rows: the same D_e bit for bit."""
    import micromacro.core.solver as solver_mod

    net = links(packing, 1.6)
    ref = condense(assemble(net, 1.0, 0.2), solver="amg", positions=packing.positions)[0]
    monkeypatch.setattr(solver_mod, "SCALE_CHUNK", 7)
    system = assemble(net, 1.0, 0.2)
    before = system.K_uu.data.copy()
    D = condense(system, solver="amg", positions=packing.positions, overwrite=True)[0]
    assert np.array_equal(D, ref)
    assert not np.array_equal(system.K_uu.data, before)  # scaled where it was


@pytest.mark.parametrize("overwrite", [False, True])
def test_numba_scaling_gives_the_numpy_bits(packing, monkeypatch, overwrite):
    """The threaded scaling pass and NumPy's chunked expression: the same bytes."""
    import micromacro.core.solver as solver_mod

    K = assemble(links(packing, 1.6), 1.0, 0.2).K_uu
    rng = np.random.default_rng(5)
    s, add = rng.uniform(0.5, 2.0, K.shape[0]), rng.uniform(0.0, 1.0, K.shape[0])
    monkeypatch.setattr(solver_mod, "NUMBA_SCALE_MIN", 1 << 62)
    ref = solver_mod._scaled_bsr(K, s, add).data
    monkeypatch.setattr(solver_mod, "NUMBA_SCALE_MIN", 1)
    new = solver_mod._scaled_bsr(K.copy() if overwrite else K, s, add, overwrite=overwrite)
    assert new.data.tobytes() == ref.tobytes()
    assert not np.array_equal(ref, K.data)


@pytest.mark.parametrize("solver", ["sa", "amg", "jacobi"])
def test_unconverged_solve_warns_from_the_final_residual(packing, solver):
    """Two iterations cannot reach rtol 1e-6: the residuals say so, and a warning names them."""
    system = assemble(links(packing, 1.6), 1.0, 0.2)
    with pytest.warns(RuntimeWarning, match="did not reach rtol"):
        _, info = condense(system, solver=solver, positions=packing.positions, maxiter=2)
    assert max(info.residuals) > 1e-5
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _, info = condense(system, solver=solver, positions=packing.positions)
    assert max(info.residuals) <= 1e-5


def test_block_kernels_refuse_arrays_they_would_copy():
    """A non-contiguous output would be reshaped into a copy and the product lost."""
    rng = np.random.default_rng(2)
    m = sa.Bsr.of(random_bsr(4, 4, 0.5, rng))
    x = rng.standard_normal((4, 6, 6))
    out = np.empty((4, 6, 12))[:, :, ::2]
    with pytest.raises(ValueError, match="C-contiguous"):
        kernels.bsr_mm(m.indptr, m.indices, m.data, x, 1.0, out, 0.0, out)
