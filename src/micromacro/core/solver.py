"""Static condensation of the periodic cell onto the macroscopic strain DOFs.

    V·D_e = K_EE − K_Eu K_uu⁺ K_uE

K_uu is only positive *semi*definite: rigid translation, rattlers (no links),
particles with one or two links, finite clusters, global mechanisms (e.g. the
checkerboard of counter-rotating particles in a simple cubic lattice) and, with
k_S = 0, every rotation are zero-energy modes. Because K is PSD, K_uu·v = 0 implies
K_Eu·v = 0, so K_uu X = K_uE is consistent and D_e is the same for every solution X.
How this module computes it, the same for every backend:

1. One particle is supported (its three translations fixed, as in the paper); DOFs
   whose diagonal is zero (rattlers, rotations when k_S = 0) are pinned to zero.
   Pinned DOFs get an identity row and a zero right-hand side.
2. The system is scaled symmetrically by diag(K)^(-1/2).
3. A preconditioner P ≈ (K + δI)⁻¹ is built for the *shifted* matrix (δ = 1e-8 by
   default), which is positive definite whatever the remaining null space.
4. Conjugate gradients on the unshifted, consistent system, for the six strain
   components at once, preconditioned by P. CG on a consistent PSD system converges to a
   solution; components in the null space do not change D_e.
5. D_e is evaluated variationally, V·D_e = K_EE − 2XᵀK_uE + XᵀK_uuX, whose error is
   second order in the solver residual.

Backends (``solver=``): ``"dense"`` (eigen-decomposition pseudo-inverse, exact
minimum-norm solution, small systems only), ``"direct"`` (sparse LU of the shifted
matrix as P: SciPy SuperLU), ``"amg"`` (PyAMG smoothed aggregation with rigid-body
near-null space as P), ``"jacobi"`` (6×6 block-Jacobi P, for large R_int/R) and
``"auto"`` (:func:`choose_solver`). New backends register a preconditioner factory in
``PRECONDITIONERS``. The six right-hand sides are solved together
(:func:`_multi_pcg`), so each iteration streams the matrix once.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from micromacro.core.stiffness import StiffnessSystem

__all__ = ["condense", "CondensationInfo", "PRECONDITIONERS", "AUTO_DIRECT_MAX"]

#: ``solver="auto"`` uses the direct backend up to this many particles, AMG above
AUTO_DIRECT_MAX = 300
#: ``solver="auto"`` uses block-Jacobi CG above this many 6×6 blocks per matrix row
AUTO_JACOBI_BLOCKS = 50.0


@dataclass
class CondensationInfo:
    """What the solve did: backend, iterations per strain component, residuals, times."""

    solver: str
    pinned_dofs: int
    iterations: list = field(default_factory=list)
    residuals: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)


def _dense_solve(A: sp.spmatrix, rhs: np.ndarray) -> np.ndarray:
    """Minimum-norm solution by eigen-decomposition (reference backend, small systems)."""
    a = A.toarray()
    lam, vec = np.linalg.eigh(a)
    keep = lam > 1e-10 * max(lam.max(), 1e-300)
    return vec[:, keep] @ ((vec[:, keep].T @ rhs) / lam[keep, None])


def _direct_preconditioner(As: sp.bsr_matrix, **_) -> spla.LinearOperator:
    """Sparse LU (SuperLU, symmetric mode) of the shifted matrix."""
    As = As.tocsc()
    lu = spla.splu(
        As, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
    )
    return spla.LinearOperator(As.shape, matvec=lu.solve, matmat=lu.solve, dtype=np.float64)


def _amg_preconditioner(
    As: sp.bsr_matrix, near_null: np.ndarray | None = None, **_
) -> spla.LinearOperator:
    """PyAMG smoothed aggregation on 6×6 blocks, rigid-body near-null space, block Gauss–Seidel.

    Forward/backward block Gauss–Seidel keeps the V-cycle symmetric at half the cost of
    symmetric sweeps; ``improve_candidates=None`` because the rigid-body modes are exact
    near-null vectors (both measured in benchmarks/bench_homogenize.py's set-up).
    """
    import pyamg

    # PyAMG estimates spectral radii from random vectors drawn from NumPy's global
    # generator: seed it for the set-up so that D_e is reproducible bit for bit
    state = np.random.get_state()
    try:
        np.random.seed(20100415)
        ml = pyamg.smoothed_aggregation_solver(
            As,
            B=near_null,
            symmetry="symmetric",
            max_coarse=120,
            improve_candidates=None,
            presmoother=("block_gauss_seidel", {"sweep": "forward"}),
            postsmoother=("block_gauss_seidel", {"sweep": "backward"}),
        )
    finally:
        np.random.set_state(state)
    return _vcycle_operator(ml)


def _vcycle_operator(ml) -> spla.LinearOperator:
    """One V-cycle of a PyAMG hierarchy from x = 0, as a linear operator.

    PyAMG's ``aspreconditioner()`` calls ``solve(maxiter=1)``, which adds two residual
    products with the fine matrix per application (measured: ~20 % of the cost).
    """
    cycle = getattr(ml, "_MultilevelSolver__solve", None)
    if cycle is None or len(ml.levels) < 2:  # other PyAMG versions, or a single level
        return ml.aspreconditioner(cycle="V")

    def apply(b):
        b = np.asarray(b, dtype=np.float64)
        if b.ndim == 2:
            return np.column_stack([apply(col) for col in b.T])
        x = np.zeros_like(b)
        cycle(0, x, np.ascontiguousarray(b), "V", 1)
        return x

    shape = ml.levels[0].A.shape
    return spla.LinearOperator(shape, matvec=apply, matmat=apply, dtype=np.float64)


def _jacobi_preconditioner(A: sp.bsr_matrix, **_) -> spla.LinearOperator:
    """Block-Jacobi: inverse of each particle's 6×6 diagonal block (of the shifted matrix).

    Cheapest per iteration; the best choice for large R_int/R, where hundreds of links
    per particle make the system well conditioned and the AMG hierarchy dense.
    """
    R = A.blocksize[0]
    nb = A.shape[0] // R
    rows = np.repeat(np.arange(nb), np.diff(A.indptr))
    blocks = A.data[np.flatnonzero(rows == A.indices)]
    inv = np.linalg.inv(blocks)

    def apply(x):
        x = np.asarray(x)
        shape = x.shape
        y = np.einsum("nij,njk->nik", inv, x.reshape(nb, R, -1))
        return y.reshape(shape)

    return spla.LinearOperator(A.shape, matvec=apply, matmat=apply, dtype=np.float64)


#: backend name -> factory(A_shifted_bsr, near_null=...) -> LinearOperator ≈ (A + δI)⁻¹
PRECONDITIONERS: dict[str, Callable[..., spla.LinearOperator]] = {
    "direct": _direct_preconditioner,
    "amg": _amg_preconditioner,
    "jacobi": _jacobi_preconditioner,
}

VOIGT_NAMES = ("xx", "yy", "zz", "yz", "zx", "xy")


def choose_solver(n_particles: int, blocks_per_row: float) -> str:
    """Backend for ``solver="auto"``, by measurement (benchmarks/bench_homogenize.py):
    direct for tiny cells, block-Jacobi CG when a particle has more than
    ``AUTO_JACOBI_BLOCKS`` neighbour blocks (R_int/R ≳ 2.5), AMG-CG otherwise."""
    if n_particles <= AUTO_DIRECT_MAX:
        return "direct"
    return "jacobi" if blocks_per_row > AUTO_JACOBI_BLOCKS else "amg"


def _rigid_modes(positions: np.ndarray | None, n: int) -> np.ndarray:
    """(6N, 6) rigid-body modes: 3 translations, 3 rotations (u = e×x, φ = e)."""
    B = np.zeros((n, 6, 6))
    B[:, [0, 1, 2], [0, 1, 2]] = 1.0
    x = np.zeros((n, 3)) if positions is None else positions - positions.mean(axis=0)
    # rotation about e_k: u = e_k × x
    B[:, 1, 3], B[:, 2, 3] = -x[:, 2], x[:, 1]
    B[:, 0, 4], B[:, 2, 4] = x[:, 2], -x[:, 0]
    B[:, 0, 5], B[:, 1, 5] = -x[:, 1], x[:, 0]
    B[:, [3, 4, 5], [3, 4, 5]] = 1.0
    return B.reshape(6 * n, 6)


def _scaled_bsr(K: sp.bsr_matrix, s: np.ndarray, add_diag: np.ndarray) -> sp.bsr_matrix:
    """diag(s)·K·diag(s) + diag(add_diag) for a BSR matrix with all diagonal blocks present."""
    R, Cb = K.blocksize
    nb = K.shape[0] // R
    indptr, indices = K.indptr, K.indices
    rows = np.repeat(np.arange(nb), np.diff(indptr))
    sb = s.reshape(nb, R)
    data = K.data * sb[rows][:, :, None]
    data *= sb[indices][:, None, :]
    is_diag = np.flatnonzero(rows == indices)
    if len(is_diag) != nb:
        raise ValueError("every particle must have a diagonal block")
    data[is_diag[:, None], np.arange(R), np.arange(R)] += add_diag.reshape(nb, R)
    return sp.bsr_matrix((data, indices, indptr), shape=K.shape)


class _Unshifted:
    """The operator (A + δI) − δI, for a stored shifted matrix ``As`` = A + δI."""

    def __init__(self, As: sp.bsr_matrix, shift: float):
        self.As, self.shift, self.shape = As, shift, As.shape

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        return self.As @ x - self.shift * x


def _multi_pcg(A, B: np.ndarray, M: spla.LinearOperator, rtol: float, maxiter: int):
    """Preconditioned CG for the k columns of B at once (independent recurrences).

    Each column has its own step lengths; the products A·P and M·R act on all columns
    together, so a BSR product streams the matrix once per iteration, not k times.
    Returns X, iterations per column, converged flags.
    """
    bn = np.linalg.norm(B, axis=0)
    X = np.asarray(M.matmat(B))
    R = B - A @ X
    Z = np.asarray(M.matmat(R))
    P = Z.copy()
    rz = np.einsum("ij,ij->j", R, Z)
    its = np.zeros(B.shape[1], dtype=int)
    done = np.linalg.norm(R, axis=0) <= rtol * bn
    for _ in range(maxiter):
        if done.all():
            break
        AP = A @ P
        pAp = np.einsum("ij,ij->j", P, AP)
        ok = ~done & (pAp > 0)
        alpha = np.where(ok, rz / np.where(ok, pAp, 1.0), 0.0)
        X += alpha * P
        R -= alpha * AP
        its += ~done
        done |= ~ok | (np.linalg.norm(R, axis=0) <= rtol * bn)
        Z = np.asarray(M.matmat(R))
        rz_new = np.einsum("ij,ij->j", R, Z)
        beta = np.where(~done & (rz != 0), rz_new / np.where(rz != 0, rz, 1.0), 0.0)
        P = Z + beta * P
        rz = rz_new
    converged = np.linalg.norm(B - A @ X, axis=0) <= 10 * rtol * np.maximum(bn, 1e-300)
    return X, its, converged | (bn == 0)


def condense(
    system: StiffnessSystem,
    fixed: int = 0,
    *,
    solver: str = "auto",
    rtol: float = 1e-6,
    shift: float = 1e-8,
    maxiter: int = 2000,
    positions: np.ndarray | None = None,
) -> tuple[np.ndarray, CondensationInfo]:
    """D_e = (K_EE − K_Eu K_uu⁺ K_uE)/V for a PSD K_uu (see the module docstring).

    ``fixed`` is the supported particle (three translations set to zero; D_e does not
    depend on the choice). ``positions`` (optional) improve the AMG near-null space.
    Returns D_e (6×6, symmetric) and a :class:`CondensationInfo`.
    """
    t0 = time.perf_counter()
    N = system.n_particles
    K = system.K_uu
    diag = K.diagonal()
    scale_ref = diag.max() if diag.size else 1.0
    pinned = diag <= 1e-14 * scale_ref
    if 0 <= fixed < N:
        pinned[6 * fixed : 6 * fixed + 3] = True
    free = ~pinned
    s = 1.0 / np.sqrt(np.where(free, diag, 1.0))
    # one matrix in memory: the scaled, shifted A + δI; CG applies it as (A + δI) − δI
    As = _scaled_bsr(K, np.where(free, s, 0.0), np.where(pinned, 1.0, shift))
    A = _Unshifted(As, shift)
    rhs = s[:, None] * np.where(free[:, None], system.K_uE, 0.0)
    info = CondensationInfo(solver=solver, pinned_dofs=int(pinned.sum()))
    if solver == "auto":
        solver = choose_solver(N, K.nnz / max(N, 1) / 36.0)
    info.solver = solver
    t1 = time.perf_counter()
    if solver == "dense":
        Y = _dense_solve(As - shift * sp.identity(As.shape[0], format="csr"), rhs)
        info.iterations = [0] * 6
    else:
        if solver not in PRECONDITIONERS:
            raise ValueError(
                f"unknown solver {solver!r}; choose from auto, dense, {', '.join(PRECONDITIONERS)}"
            )
        near_null = None
        if solver == "amg":
            near_null = _rigid_modes(positions, N) / s[:, None]
            near_null[pinned] = 0.0
        P = PRECONDITIONERS[solver](As, near_null=near_null)
        if solver == "jacobi":
            # SciPy's CSR product with six vectors is ~1.8x faster than its BSR one (measured);
            # the block-Jacobi preconditioner no longer needs the BSR form
            As = As.tocsr()
            A = _Unshifted(As, shift)
        t_setup = time.perf_counter()
        info.timings["setup"] = t_setup - t1
        Y, its, converged = _multi_pcg(A, rhs, P, rtol, maxiter)
        info.iterations = [int(k) for k in its]
        if not converged.all():
            bad = ", ".join(VOIGT_NAMES[c] for c in np.flatnonzero(~converged))
            warnings.warn(
                f"CG did not reach rtol {rtol:g} in {maxiter} iterations for strain component(s) {bad}; "
                "D_e may be inaccurate",
                RuntimeWarning,
                stacklevel=2,
            )
    t2 = time.perf_counter()
    # variational D_e in scaled DOFs (X = diag(s)·Y; pinned entries of Y are zero):
    # XᵀK_uE = Yᵀ·rhs and XᵀK_uuX = Yᵀ A Y; one product A·Y serves the residuals too
    Y[pinned] = 0.0
    AY = A @ Y
    bn = np.linalg.norm(rhs, axis=0)
    res = np.linalg.norm(rhs - AY, axis=0)
    info.residuals = [float(r / b) if b else 0.0 for r, b in zip(res, bn)]
    VD = system.K_EE - 2.0 * (Y.T @ rhs) + Y.T @ AY
    D = 0.5 * (VD + VD.T) / system.volume
    info.timings.update(prepare=t1 - t0, solve=t2 - t1)
    return D, info
