"""The iterative backends stop on the error of D_e, not only on the residual.

``data/sheared200_marginal.txt`` is ``pack(200, seed=4)`` with its centres and cell mapped
by a fixed F (a triclinic cell, see ``_F`` below): at rint_ratio 1.05 it keeps 400 links,
two per particle, a marginally rigid network whose V·D_e is about K_EE/200. There the
residual test ‖r‖ ≤ rtol·‖b‖ alone stopped CG with D_e off by 4e-7 (``direct``) and, in
the eq. 20 form, 3e-4 (``sa``, ``amg``), against the dense pseudo-inverse.
"""

from pathlib import Path

import numpy as np
import pytest

import micromacro as mm
from micromacro.core.solver.cg import multi_pcg

DATA = Path(__file__).parent / "data" / "sheared200_marginal.txt"
_F = np.array([[1.0, 0.25, -0.1], [0.05, 1.0, 0.2], [0.1, -0.15, 1.05]])


@pytest.fixture(scope="module", name="marginal")
def marginal_fixture():
    net = mm.links(mm.read_packing(DATA), rint_ratio=1.05)
    assert net.count == 2 * net.n_particles  # the marginal network this file is about
    return net


@pytest.fixture(scope="module", name="dense_D")
def dense_fixture(marginal):
    return mm.homogenize(marginal, kn=1.0, ks=0.2, solver="dense").D


@pytest.mark.parametrize(
    ("solver", "form"),
    [("direct", "symmetric"), ("direct", "eq20"), ("sa", "eq20"), ("amg", "eq20")],
)
def test_marginal_network_matches_the_dense_solve(marginal, dense_D, solver, form):
    D = mm.homogenize(marginal, kn=1.0, ks=0.2, solver=solver, form=form).D
    assert np.abs(D - dense_D).max() <= 1e-8 * np.abs(dense_D).max()


def test_energy_test_never_stops_earlier_and_floppy_systems_still_stop():
    """multi_pcg on a PSD system with 5 null modes and condition 1e6 (M = I)."""
    rng = np.random.default_rng(0)
    Q = np.linalg.qr(rng.normal(size=(40, 40)))[0]
    lam = np.concatenate([np.zeros(5), np.geomspace(1e-6, 1.0, 35)])  # PSD, 5 null modes
    A = (Q * lam) @ Q.T
    B = A @ rng.normal(size=(40, 3))  # consistent right-hand sides

    class Op:
        shape = A.shape

        def matmul(self, x, out=None):
            return A @ x

        def __matmul__(self, x):
            return A @ x

    class Identity:
        def matmat(self, x):
            return x.copy()

    exact = np.einsum("ij,ij->j", B, np.linalg.pinv(A, rcond=1e-12) @ B)
    c = exact * 1.001  # condensed entries c_j - b_jᵀA⁺b_j = 1e-3·c_j: near-floppy
    X0, its0, _ = multi_pcg(Op(), B, Identity(), 1e-6, 500)
    X1, its1, _ = multi_pcg(Op(), B, Identity(), 1e-6, 500, energy=c)
    assert (its1 >= its0).all()
    # error of the variational c_j - (2bᵀX - XᵀAX), relative to the condensed entries;
    # M = I underestimates rᵀA⁺r by up to 1/λ_min = 1e6, hence 1e-6 and not rtol² = 1e-12
    scale = (c - exact).max()
    err = [
        (exact - 2 * np.einsum("ij,ij->j", B, X) + np.einsum("ij,ij->j", X, A @ X)) / scale
        for X in (X0, X1)
    ]
    assert np.abs(err[0]).max() > 1e-5  # the residual test alone
    assert np.abs(err[1]).max() < 1e-6
    # a floppy system (condensed entries zero) stops well before maxiter
    _, its2, _ = multi_pcg(Op(), B, Identity(), 1e-6, 500, energy=exact)
    assert its2.max() < 500


@pytest.mark.parametrize("network", ["voronoi", "laguerre"])
def test_a_tight_rtol_converges_without_running_to_maxiter(network):
    """rtol = 1e-12 asked the energy test for rᵀz ≤ 1e-24·c, out of floating-point reach:
    at k_S = 0 (free rotations) CG ran on until it broke down (6–12 iterations instead of
    2) and warned 'did not reach rtol'; the floor 16ε·max c_j stops it."""
    import warnings

    from .lattices import random_dense

    net = mm.links(random_dense(30, seed=2, fraction=0.6), network=network)
    dense = mm.homogenize(net, kn=2.0, ks=0.0, solver="dense").D
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        res = mm.homogenize(net, kn=2.0, ks=0.0, solver="direct", rtol=1e-12)
    assert max(res.solver["iterations"]) <= 3
    assert np.abs(res.D - dense).max() <= 1e-10 * np.abs(dense).max()
