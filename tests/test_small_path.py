"""The small-cell path (issue 27.2): NumPy link blocks, the pair-by-pair neighbour search,
the NumPy/SciPy multigrid kernels and the Python aggregation, each against the compiled
or library version it stands in for. Inside ``numpy_kernels()`` the path depends on size
only; outside it every cell runs compiled."""

import numpy as np
import pytest
import scipy.sparse as sp
from pyamg.aggregation import fit_candidates as pyamg_fit
from pyamg.aggregation import standard_aggregation as pyamg_aggregation

import micromacro as mm
from micromacro.core import link_blocks, neighbours
from micromacro.core.assembly import assemble
from micromacro.core.cell import Cell
from micromacro.core.kernel_set import numpy_kernels
from micromacro.core.link_blocks_jit import compiled_blocks
from micromacro.core.solver import aggregation, condense, kernels, kernels_numpy, sa
from micromacro.core.solver.amg import rigid_modes

from .lattices import random_dense
from .test_multigrid import random_bsr, rel

KERNEL_SETS = [kernels, kernels_numpy]


@pytest.fixture(scope="module")
def packing():
    return random_dense(400, seed=5)


def _arms(m, rng):
    normal = rng.standard_normal((m, 3))
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    r = [rng.standard_normal((m, 3)) for _ in range(4)]
    return normal, rng.random(m) + 0.5, *r, rng.random(m)


def test_numpy_link_blocks_equal_the_compiled_ones():
    args = _arms(500, np.random.default_rng(3))
    out = [[np.empty((500, 6, 6)) for _ in range(4)] for _ in range(2)]
    with numpy_kernels():
        link_blocks.vector_blocks(*args, 1.3, 0.4, *out[0])  # 500 < NUMPY_LINKS: NumPy
    compiled_blocks(*args, 1.3, 0.4, *out[1])
    for a, b in zip(*out):
        assert rel(a, b) < 1e-14


@pytest.mark.parametrize("kind", ["cube", "orthorhombic"])
def test_pair_by_pair_search_gives_the_trees_pairs_bit_for_bit(kind):
    rng = np.random.default_rng(4)
    cell = Cell(12.0) if kind == "cube" else Cell(np.diag([12.0, 15.0, 10.0]))
    x = rng.random((700, 3)) * np.diag(cell.matrix)
    x[0], x[1] = [1.0, 1.0, 1.0], [3.5, 1.0, 1.0]  # a pair at the cutoff exactly
    with numpy_kernels():
        got = neighbours.periodic_pairs(x, cell, 2.5, sort=True)
    ref = neighbours.periodic_pairs(x, cell, 2.5, sort=True)  # the k-d tree
    assert len(got.i) > 1000
    for a, b in zip(got, ref):
        assert a.dtype == b.dtype and np.array_equal(a, b)


@pytest.mark.parametrize(
    ("edges", "cutoff"),
    [((12.0, 12.0, 12.0), 2.5), ((12.0, 15.0, 10.0), 1.0), ((7.0, 12.0, 20.0), 2.0),
     ((9.0, 9.0, 9.0), 2.9), ((6.1, 6.1, 30.0), 1.5)],
)  # fmt: skip
def test_the_cell_list_gives_the_pair_by_pair_pairs_bit_for_bit(monkeypatch, edges, cutoff):
    """The NumPy cell list (:func:`neighbours._grid_pairs`, forced here whatever its cost
    estimate) and the test of every pair: the same pairs, order, shifts and vectors."""
    rng = np.random.default_rng(5)
    cell = Cell(np.diag(edges))
    x = rng.random((600, 3)) * np.array(edges)
    x[0], x[1] = [0.2, 0.2, 0.2], [edges[0] - 0.2, 0.2, 0.2]  # a pair across a face
    monkeypatch.setattr(neighbours, "GRID_COSTS", (0.0, 0.0, 1.0))
    got, ref = neighbours._grid_pairs(x, cell, cutoff), neighbours._brute_pairs(x, cell, cutoff)
    assert len(ref.i) > 50
    for a, b in zip(got, ref):
        assert a.dtype == b.dtype and np.array_equal(a, b)


@pytest.mark.parametrize("kern", KERNEL_SETS, ids=lambda k: k.name)
def test_products_match_scipy_on_either_kernel_set(kern):
    rng = np.random.default_rng(1)
    m = random_bsr(40, 30, 0.1, rng, np.float32)
    A = sa.Bsr.of(m, kern=kern)
    x = rng.standard_normal((30, 6, 6))
    r = rng.standard_normal((40, 6, 6))
    dense = m.astype(np.float64).toarray()
    assert rel(A.mm(x), (dense @ x.reshape(180, 6)).reshape(40, 6, 6)) < 1e-6
    assert rel(A.tmm(r), (dense.T @ r.reshape(240, 6)).reshape(30, 6, 6)) < 1e-6


def test_numpy_kernels_equal_the_compiled_ones():
    rng = np.random.default_rng(6)
    a, b = random_bsr(30, 30, 0.15, rng), random_bsr(30, 12, 0.2, rng)
    A, B = sa.Bsr.of(a, kern=kernels), sa.Bsr.of(b, kern=kernels)
    pat = kernels.spgemm_symbolic(A.indptr, A.indices, B.indptr, B.indices, 12)
    pat_np = kernels_numpy.spgemm_symbolic(A.indptr, A.indices, B.indptr, B.indices, 12)
    assert all(np.array_equal(u, v) and u.dtype == v.dtype for u, v in zip(pat, pat_np))
    c = [sa.matmul(sa.Bsr.of(a, kern=k), sa.Bsr.of(b, kern=k), np.float64) for k in KERNEL_SETS]
    assert rel(c[1].data, c[0].data) < 1e-14
    blocks = rng.standard_normal((30, 6, 6))
    u, v, w = (rng.standard_normal((30, 6, 6)) for _ in range(3))
    for k1, k2 in ((kernels, kernels_numpy),):
        assert rel(k2.block_dots(blocks, u), k1.block_dots(blocks, u)) < 1e-13
        alpha, beta = rng.random(6), rng.random(6)
        w1, w2 = np.empty_like(u), np.empty_like(u)
        d1 = k1.lanczos_step(blocks, blocks, u, v, w, alpha, beta, w1)
        d2 = k2.lanczos_step(blocks, blocks, u, v, w, alpha, beta, w2)
        assert rel(w2, w1) < 1e-14 and rel(d2, d1) < 1e-13
        x1, x2, dd1, dd2 = u.copy(), u.copy(), v.copy(), v.copy()
        k1.chebyshev_step(blocks, w, dd1, x1, 0.3, 0.7, False)
        k2.chebyshev_step(blocks, w, dd2, x2, 0.3, 0.7, False)
        assert rel(x2, x1) < 1e-14 and rel(dd2, dd1) < 1e-14
        s1, s2 = A.data.copy(), A.data.copy()
        k1.scale_block_rows(A.indptr, s1, blocks, -0.5)
        k2.scale_block_rows(A.indptr, s2, blocks, -0.5)
        assert rel(s2, s1) < 1e-14


def _pattern_and_modes(packing):
    system = assemble(mm.links(packing, 1.3), 1.0, 0.2)
    K = system.K_uu
    B = rigid_modes(packing.positions, K.shape[0] // 6)
    B[:3] = 0.0  # the supported particle's translations, pinned as condense does
    return K, B


def test_python_aggregation_is_pyamgs(packing):
    K, _ = _pattern_and_modes(packing)
    S = sp.csr_matrix((np.ones(K.indices.size), K.indices, K.indptr))
    agg, count = aggregation.standard_aggregation(K.indptr, K.indices)
    ref = pyamg_aggregation(S)[0]
    assert count == ref.shape[1] and np.array_equal(agg, ref.indices)
    # an isolated node and a chain: -1 and the third pass
    g = sp.csr_matrix(np.array([[1, 0, 0, 0], [0, 1, 1, 0], [0, 1, 1, 1], [0, 0, 1, 1]]))
    agg, count = aggregation.standard_aggregation(g.indptr, g.indices)
    ref = pyamg_aggregation(g)[0]
    assert agg[0] == -1 and count == ref.shape[1]
    assert np.array_equal(agg[1:], ref.indices)


def test_numpy_tentative_prolongator_is_pyamgs(packing):
    K, B = _pattern_and_modes(packing)
    agg, count = aggregation.standard_aggregation(K.indptr, K.indices)
    T, R = aggregation.fit_candidates(agg, count, B)
    S = sp.csr_matrix((np.ones(K.indices.size), K.indices, K.indptr))
    T_ref, R_ref = pyamg_fit(pyamg_aggregation(S)[0], B)
    assert rel(T.toarray(), T_ref.toarray()) < 1e-12 and rel(R, R_ref) < 1e-12
    assert np.allclose(T @ R, B)  # B = T·R on the aggregated nodes (here all)


@pytest.mark.parametrize("rint_ratio, ks", [(1.05, 0.2), (1.6, 0.0), (1.6, 1.0)])
def test_numpy_and_compiled_sa_give_the_same_solve(packing, rint_ratio, ks, monkeypatch):
    net = mm.links(packing, rint_ratio)
    with numpy_kernels():
        small = mm.homogenize(net, 1.0, ks, solver="sa", positions=packing.positions)
        monkeypatch.setattr(sa, "NUMPY_BLOCKS", 0)  # the compiled kernels at any size
        big = mm.homogenize(net, 1.0, ks, solver="sa", positions=packing.positions)
    assert small.solver["iterations"] == big.solver["iterations"]
    assert rel(small.D, big.D) < 1e-12


def test_numpy_kernels_only_inside_the_block_and_below_the_limit(packing, monkeypatch):
    net = mm.links(packing, 1.6)
    used = []
    monkeypatch.setattr(sa, "kernels_for", lambda compiled: used.append(compiled) or kernels)
    with numpy_kernels():
        _, one = condense(assemble(net, 1.0, 0.2), solver="sa", threads=1)
        _, two = condense(assemble(net, 1.0, 0.2), solver="sa", threads=2)
        monkeypatch.setattr(sa, "NUMPY_BLOCKS", packing.n)  # not below the limit
        condense(assemble(net, 1.0, 0.2), solver="sa")
    condense(assemble(net, 1.0, 0.2), solver="sa")  # outside: compiled
    assert used == [False, False, True, True]
    assert one.threads == two.threads == 1  # the same path on any thread count


@pytest.mark.parametrize("solver, threaded", [("direct", False), ("jacobi", False), ("sa", True)])
def test_only_sa_runs_cg_on_the_compiled_products(packing, solver, threaded):
    """The SciPy backends keep SciPy's products in CG (a regression: the small-cell work
    once sent them through the Numba kernels, which changed D_e in the 15th digit)."""
    from micromacro.core.solver import _iterate, _scale

    sc = _scale(assemble(mm.links(packing, 1.3), 1.0, 0.2), 0, 1e-8)
    _, A, _, _ = _iterate(sc, solver, 1e-8, 1e-6, 200, packing.positions)
    assert A.threaded is threaded
    with numpy_kernels():
        _, A, _, _ = _iterate(sc, solver, 1e-8, 1e-6, 200, packing.positions)
    assert A.threaded is False
