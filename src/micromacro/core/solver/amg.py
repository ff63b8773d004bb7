"""AMG backend: PyAMG smoothed aggregation on 6×6 blocks as the CG preconditioner P.

The hierarchy is the one ``pyamg.smoothed_aggregation_solver`` builds with the options
below (symmetric strength, standard aggregation, rigid-body near-null space, one
Jacobi step ω = 4/3 on the tentative prolongator, Galerkin coarse operators), assembled
here from PyAMG's public building blocks for one reason: PyAMG estimates the spectral
radius ρ(D⁻¹A) of every level from a random start vector drawn from NumPy's *global*
generator (``np.random.rand``; PyAMG offers no seed argument, pyamg/pyamg#139), and
seeding that generator races between threads. Here the start vectors come from a
*local* generator; the default, ``RandomState(AMG_SEED)``, draws the same vectors the
global seed did, so D_e is bit-identical to the former set-up and reproducible in any
thread. The V-cycle (:func:`vcycle_operator`) is written from the public level
attributes (A, P, R, smoothers, coarse solver) because PyAMG's ``aspreconditioner()``
adds two residual products with the fine matrix per application (~20 % of the cost).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import scipy.sparse.linalg as spla

__all__ = ["amg_preconditioner", "sa_hierarchy", "vcycle_operator", "rigid_modes", "AMG_SEED"]

#: seed of the local generator for PyAMG's spectral-radius start vectors
AMG_SEED = 20100415
#: coarsen until a level has at most this many 6×6 blocks
MAX_COARSE = 120
#: at most this many levels
MAX_LEVELS = 10
#: Jacobi weight of the prolongation smoother, ω/ρ(D⁻¹A) (PyAMG's default)
OMEGA = 4.0 / 3.0

Generator = np.random.Generator | np.random.RandomState


def amg_preconditioner(
    As: Any, near_null: np.ndarray | None = None, rng: Generator | None = None, **_: Any
) -> spla.LinearOperator:
    """Smoothed-aggregation V-cycle, forward/backward block Gauss–Seidel, as a linear operator.

    Forward/backward block Gauss–Seidel keeps the V-cycle symmetric at half the cost of
    symmetric sweeps; no candidate improvement because the rigid-body modes are exact
    near-null vectors (both measured in benchmarks/bench_homogenize.py's set-up).

    Parameters
    ----------
    As : the scaled, shifted BSR matrix A + δI
    near_null : (n, 6) near-null space (rigid-body modes), or None for translations only
    rng : generator for the spectral-radius start vectors (default ``RandomState(AMG_SEED)``)
    """
    ml = sa_hierarchy(As, near_null, np.random.RandomState(AMG_SEED) if rng is None else rng)
    return vcycle_operator(ml)


def sa_hierarchy(A: Any, B: np.ndarray | None, rng: Generator) -> Any:
    """Smoothed-aggregation hierarchy of ``A`` (a PyAMG ``MultilevelSolver``).

    Equal to ``pyamg.smoothed_aggregation_solver(A, B, symmetry="symmetric",
    max_coarse=MAX_COARSE, improve_candidates=None, ...)`` except that the start vectors
    of the spectral-radius estimates are drawn from ``rng``.
    """
    from pyamg.aggregation import fit_candidates, standard_aggregation
    from pyamg.multilevel import MultilevelSolver
    from pyamg.relaxation.smoothing import change_smoothers
    from pyamg.strength import symmetric_strength_of_connection
    from pyamg.util.linalg import approximate_spectral_radius
    from pyamg.util.utils import get_blocksize, get_diagonal, scale_rows

    blocksize = get_blocksize(A)
    if B is None:
        B = np.kron(np.ones((A.shape[0] // blocksize, 1)), np.eye(blocksize))
    level = MultilevelSolver.Level()
    level.A, level.B = A, np.asarray(B, dtype=A.dtype)
    levels = [level]
    while len(levels) < MAX_LEVELS and int(level.A.shape[0] / blocksize) > MAX_COARSE:
        A = level.A
        aggregates, _ = standard_aggregation(symmetric_strength_of_connection(A))
        T, B_coarse = fit_candidates(aggregates, level.B)
        D_inv_A = scale_rows(A, get_diagonal(A, inv=True), copy=True)
        rho = approximate_spectral_radius(D_inv_A, initial_guess=rng.random((A.shape[1], 1)))
        level.P = T - ((OMEGA / rho) * D_inv_A) @ T
        level.R = level.P.T
        level = MultilevelSolver.Level()
        level.A, level.B = levels[-1].R @ A @ levels[-1].P, B_coarse
        levels.append(level)
    ml = MultilevelSolver(levels)
    change_smoothers(
        ml,
        ("block_gauss_seidel", {"sweep": "forward"}),
        ("block_gauss_seidel", {"sweep": "backward"}),
    )
    return ml


def vcycle_operator(ml: Any) -> spla.LinearOperator:
    """One V-cycle of a PyAMG hierarchy from x = 0, as a linear operator.

    Written from the hierarchy's public attributes; the same arithmetic as PyAMG's
    cycle, without the two residual products that ``aspreconditioner()`` adds.
    """
    import scipy.sparse.linalg as spla

    if len(ml.levels) < 2:  # a single level: PyAMG's coarse solve
        return ml.aspreconditioner(cycle="V")

    def apply(b: np.ndarray) -> np.ndarray:
        b = np.asarray(b, dtype=np.float64)
        if b.ndim == 2:
            return np.column_stack([apply(col) for col in b.T])
        x = np.zeros_like(b)
        _vcycle(ml, 0, x, np.ascontiguousarray(b))
        return x

    shape = ml.levels[0].A.shape
    return spla.LinearOperator(shape, matvec=apply, matmat=apply, dtype=np.float64)


def _vcycle(ml: Any, lvl: int, x: np.ndarray, b: np.ndarray) -> None:
    """V-cycle on level ``lvl``, updating ``x`` in place."""
    level = ml.levels[lvl]
    level.presmoother(level.A, x, b)
    coarse_b = level.R @ (b - level.A @ x)
    if lvl == len(ml.levels) - 2:
        coarse_x = ml.coarse_solver(ml.levels[-1].A, coarse_b)
    else:
        coarse_x = np.zeros_like(coarse_b)
        _vcycle(ml, lvl + 1, coarse_x, coarse_b)
    x += level.P @ coarse_x
    level.postsmoother(level.A, x, b)


def rigid_modes(positions: np.ndarray | None, n: int) -> np.ndarray:
    """(6N, 6) rigid-body modes of N particles: 3 translations, 3 rotations (u = e×x, φ = e)."""
    B = np.zeros((n, 6, 6))
    B[:, [0, 1, 2], [0, 1, 2]] = 1.0
    x = np.zeros((n, 3)) if positions is None else positions - positions.mean(axis=0)
    # rotation about e_k: u = e_k × x
    B[:, 1, 3], B[:, 2, 3] = -x[:, 2], x[:, 1]
    B[:, 0, 4], B[:, 2, 4] = x[:, 2], -x[:, 0]
    B[:, 0, 5], B[:, 1, 5] = -x[:, 1], x[:, 0]
    B[:, [3, 4, 5], [3, 4, 5]] = 1.0
    return B.reshape(6 * n, 6)
