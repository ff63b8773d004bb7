"""The six-column solve of the force-based rules (issue 27.1): D_e against a dense solve
of the same non-symmetric system, every backend and method, threads, and the quick
detection of a network without static equilibrium."""

from dataclasses import replace

import numpy as np
import pytest
import scipy.sparse as sp

import micromacro as mm
from micromacro.core import link_systems
from micromacro.core.homogenization import _check_network
from micromacro.core.rules import LINK_RULES
from micromacro.core.solver import nonsymmetric
from micromacro.core.solver.general import condense_general
from micromacro.core.solver.nonsymmetric import RESTART, condense_nonsymmetric
from micromacro.errors import SingularNetworkError

from .lattices import polydisperse

FORCE_BASED = tuple(r for r, energy in LINK_RULES.items() if not energy)


def rel(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


@pytest.fixture(scope="module")
def poly200():
    return polydisperse(200, seed=2, fuzz=0.3)


def systems(p, rule, ks=0.3):
    net = mm.links(p, 1.5, link_rule=rule)
    fixed = _check_network(net, "symmetric", None)
    rule_sys, ref = link_systems.systems_of(net, 1.0, ks, "symmetric")
    return net, fixed, rule_sys, ref


def dense_D(system, fixed):
    """D_e = (K_EE − K_Eu X)/V with X the least-squares (exact: the system is consistent)
    solution of K_uu X = K_uE on the free DOFs, from the dense matrix."""
    K = system.K_uu.toarray()
    diag = np.diag(K)
    pinned = diag <= 1e-14 * diag.max()
    pinned[6 * fixed : 6 * fixed + 3] = True
    f = ~pinned
    X = np.linalg.lstsq(K[np.ix_(f, f)], system.K_uE[f], rcond=None)[0]
    assert rel(K[np.ix_(f, f)] @ X, system.K_uE[f]) < 1e-10  # consistent
    return (system.K_EE - system.K_Eu[:, f] @ X) / system.volume


@pytest.mark.parametrize("rule", FORCE_BASED)
@pytest.mark.parametrize("solver", ["sa", "direct", "amg"])
def test_six_column_solve_matches_a_dense_solve(poly200, rule, solver):
    """rtol 1e-6 (homogenize's default): the adjoint-corrected D_e is within 1e-8 (it
    would be ~1e-6 off without the adjoint correction)."""
    _, fixed, rule_sys, ref = systems(poly200, rule)
    D_dense = dense_D(rule_sys, fixed)
    D, rec = condense_nonsymmetric(
        rule_sys, fixed, ref.K_uu, solver=solver, rtol=1e-6, positions=poly200.positions
    )
    assert rel(D, D_dense) < 1e-8
    assert rel(D, D.T) > 1e-7  # not symmetrised
    assert rec["backend"] == solver and all(rec["converged"])
    assert max(rec["residuals"]) <= 1e-6 and max(rec["adjoint_residuals"]) <= 1e-3


@pytest.mark.parametrize("method", ["gmres", "bicgstab"])
def test_both_methods_and_the_old_path_agree(poly200, method):
    _, fixed, rule_sys, ref = systems(poly200, "yade-cpm")
    D_old, _ = condense_general(rule_sys, fixed, ref.K_uu, rtol=1e-10)
    D, rec = condense_nonsymmetric(rule_sys, fixed, ref.K_uu, solver="sa", method=method)
    assert rec["method"] == method
    assert rel(D, D_old) < 1e-9


def test_homogenize_runs_the_six_column_solve(poly200):
    net, fixed, rule_sys, _ = systems(poly200, "yade-cohfrict", ks=0.2)
    res = mm.homogenize(net, 1.0, 0.2, solver="sa", threads=1)
    sv = res.solver
    assert sv["name"] == "gmres" and sv["backend"] == "sa" and sv["threads"] == 1
    assert rel(res.D, dense_D(rule_sys, fixed)) < 1e-8
    auto = mm.homogenize(net, 1.0, 0.2).solver
    assert auto["backend"] == "direct"  # tiny cell (n <= AUTO_DIRECT_MAX)


def test_one_and_two_threads_give_the_same_bits(poly200):
    net = mm.links(poly200, 1.5, link_rule="yade-cpm")
    a = mm.homogenize(net, 1.0, 0.3, solver="sa", threads=1)
    b = mm.homogenize(net, 1.0, 0.3, solver="sa", threads=2)
    assert np.array_equal(a.D, b.D)


def test_in_place_scaling_changes_nothing(poly200):
    _, fixed, rule_sys, ref = systems(poly200, "yade-cpm")
    D, _ = condense_nonsymmetric(rule_sys, fixed, ref.K_uu, solver="sa")
    D2, _ = condense_nonsymmetric(rule_sys, fixed, ref.K_uu, solver="sa", overwrite=True)
    assert np.array_equal(D, D2)


@pytest.mark.parametrize("kept", [0, RESTART + 1])
def test_kept_preconditioned_vectors_give_the_same_D(poly200, kept, monkeypatch):
    """X's update from the kept M·v_j (every cycle, or none) is M·(V·y) to round-off."""
    _, fixed, rule_sys, ref = systems(poly200, "yade-cpm")
    D, rec = condense_nonsymmetric(rule_sys, fixed, ref.K_uu, solver="sa")
    monkeypatch.setattr(nonsymmetric, "Z_KEPT", kept)
    D2, rec2 = condense_nonsymmetric(rule_sys, fixed, ref.K_uu, solver="sa")
    assert rel(D2, D) < 1e-12
    assert rec2["iterations"] == rec["iterations"]
    assert rec2["adjoint_iterations"] == rec["adjoint_iterations"]


def test_transposed_product_on_the_blocks_of_A(poly200):
    """Aᵀ·x − y on A's own blocks (symmetric pattern) is SciPy's; a pattern that is not
    symmetric has no such order."""
    from micromacro.core.solver.sa import Bsr
    from micromacro.core.solver.transposed import gathered_tmm, transpose_order

    for p in (poly200, chain_in_lattice()):
        net = mm.links(p, 1.5, link_rule="yade-cpm")
        K = link_systems.systems_of(net, 1.0, 0.3, "symmetric")[0].K_uu
        B = Bsr.of(K)
        order = transpose_order(B.indptr, B.indices, B.ncols)
        assert order is not None and not np.array_equal(order, np.arange(order.size))
        rng = np.random.default_rng(1)
        x, y = rng.normal(size=(2, B.nrows, 6, 6))
        out = gathered_tmm(B.indptr, B.indices, order, B.data, x, y, -1.0, np.empty_like(x))
        ref = K.T @ x.reshape(-1, 6) - y.reshape(-1, 6)
        assert rel(out.reshape(-1, 6), ref) < 1e-14
    upper = sp.triu(K).tobsr(blocksize=(6, 6))
    assert transpose_order(upper.indptr, upper.indices, upper.shape[1] // 6) is None


def test_bad_backend_is_refused(poly200):
    _, fixed, rule_sys, ref = systems(poly200, "yade-cpm")
    with pytest.raises(ValueError, match="unknown solver 'cg'"):
        condense_nonsymmetric(rule_sys, fixed, ref.K_uu, solver="cg")


def chain_in_lattice():
    """Simple cubic bulk plus a chain of small spheres wrapping the cell in x only."""
    g = np.arange(6) * 2.0
    x, y, z = np.meshgrid(g, g, g, indexing="ij")
    bulk = np.c_[x.ravel(), y.ravel(), z.ravel()] + 0.3
    chain = np.c_[np.arange(24) * 0.5, np.ones(24), np.ones(24)] + 0.3
    radii = np.r_[np.full(len(bulk), 0.85), np.full(len(chain), 0.22)]
    return mm.Packing(np.vstack([bulk, chain]), 12.0, radii=radii)


def inconsistent(system, cluster):
    """The system with a net x-force on the free ``cluster`` added to the first strain
    column: the cluster's rigid translation is a left null vector, so K_uu X = K_uE has
    no solution (no static equilibrium)."""
    K_uE = system.K_uE.copy()
    K_uE[6 * cluster, 0] += np.abs(K_uE).max()
    return replace(system, K_uE=K_uE)


@pytest.mark.parametrize("solver", ["sa", "direct"])
@pytest.mark.parametrize("method", ["gmres", "bicgstab"])
def test_no_equilibrium_stops_after_a_few_cycles(solver, method):
    """The residual stalls: the solve gives up after a few restart cycles (not the 50 of
    ``maxiter``), skips the adjoint, and the equilibrium check raises."""
    p = chain_in_lattice()
    net = mm.links(p, 1.2, link_rule="yade-cpm")
    fixed = _check_network(net, "symmetric", None)
    rule_sys, ref = link_systems.systems_of(net, 1.0, 0.3, "symmetric")
    rule_sys = inconsistent(rule_sys, np.arange(216, p.n))
    D, rec = condense_nonsymmetric(
        rule_sys, fixed, ref.K_uu, solver=solver, rtol=1e-6, warn=False, method=method
    )
    assert not rec["converged"][0] and all(rec["converged"][1:6])
    assert rec["iterations"][0] <= 4 * RESTART
    assert rec["adjoint_iterations"] == [0] * 6 and rec["adjoint_residuals"] == []
    with pytest.raises(SingularNetworkError, match="no static equilibrium"):
        link_systems._check_equilibrium(net, rec, 1e-6)
