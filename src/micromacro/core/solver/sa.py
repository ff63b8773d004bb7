"""Multigrid backend ``"sa"``: smoothed aggregation for six right-hand sides at once.

The same kind of hierarchy as :mod:`.amg` (PyAMG's symmetric strength, standard
aggregation and tentative prolongator fitted to the rigid-body near-null space,
Galerkin coarse operators A_c = Pᵀ A P), built and applied differently (issue 16):

* the smoother is a Chebyshev polynomial in D⁻¹A (D: the 6×6 diagonal blocks) of
  degree :data:`DEGREE` on [λ_max/:data:`EIG_RATIO`, λ_max], applied to all six
  strain columns at once as BSR × multivector products, so a sweep streams each
  matrix once, not six times, and runs on several threads (:mod:`.kernels`); the
  same polynomial before and after the coarse correction keeps the V-cycle symmetric;
* the prolongator P = (I − ω D⁻¹A/λ_max)·T (ω = 4/3) and the triple product are Numba
  SpGEMMs on 6×6 blocks, with no copy of the fine matrix;
* after the coarse correction x += P·e the residual is updated by r −= (A·P)·e, with
  the A·P of the triple product kept, instead of a product with the fine matrix;
* P, A·P and the coarse levels are stored in float32 (:data:`COARSE_DTYPE`): the
  preconditioner changes by rounding only, CG and the variational D_e stay in float64
  on the fine matrix, so D_e moves by far less than the solver tolerance;
* the coarsest level is solved with a dense pseudo-inverse.

λ_max comes from :data:`LANCZOS_STEPS` Lanczos steps (D-inner product) from a start
vector of a local, seeded generator, raised by :data:`EIG_SAFETY`.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np
import scipy.sparse as sp

__all__ = [
    "Bsr",
    "Level",
    "Hierarchy",
    "Pattern",
    "sa_preconditioner",
    "build_hierarchy",
    "kernels_for",
    "NUMPY_BLOCKS",
]

#: degree of the Chebyshev smoother (before and after the coarse correction): 1 (a
#: damped block-Jacobi step) measured fastest at N = 1e5, R_int/R = 1.6 — 16 iterations
#: against 12 for degree 2 and 8 for degree 3, at fewer products in all (13.7 s, 18.5 s, 14.6 s)
DEGREE = 1
#: the smoother targets eigenvalues of D⁻¹A in [λ_max/EIG_RATIO, λ_max]
EIG_RATIO = 30.0
#: Lanczos steps of the λ_max estimate, and the factor it is raised by
LANCZOS_STEPS = 8
EIG_SAFETY = 1.1
#: Jacobi weight of the prolongation smoother, ω/λ_max
OMEGA = 4.0 / 3.0
#: coarsen until a level has at most this many 6×6 blocks, at most MAX_LEVELS levels
MAX_COARSE = 120
MAX_LEVELS = 10
#: storage of P, Pᵀ and A_c below the fine level
COARSE_DTYPE = np.float32
#: the fine matrix of the smoother and the set-up: None, the float64 matrix itself, or a
#: dtype for a copy; a float32 copy was not faster (the vectorised product is bound by
#: arithmetic, not bandwidth, at N = 1e5) and costs half a matrix of memory
FINE_DTYPE: Any = None
#: seed of the Lanczos start vectors
SEED = 20100415
#: inside :func:`~micromacro.core.kernel_set.numpy_kernels`, fine matrices of fewer block
#: rows (particles) than this run on the NumPy/SciPy kernels (:mod:`.kernels_numpy`)
NUMPY_BLOCKS = 3000


def kernels_for(compiled: bool) -> ModuleType:
    """The kernel set of a hierarchy, imported on first use.

    Parameters
    ----------
    compiled : bool
        True: the Numba kernels (:mod:`.kernels`); False: the NumPy/SciPy ones
        (:mod:`.kernels_numpy`), for fine matrices of fewer than :data:`NUMPY_BLOCKS`
        block rows solved on one thread (the choice of
        :func:`micromacro.core.solver.condense`).

    Returns
    -------
    module
        The kernel module.
    """
    if compiled:
        from micromacro.core.solver import kernels

        return kernels
    from micromacro.core.solver import kernels_numpy

    return kernels_numpy


@dataclass(eq=False)
class Bsr:
    """A BSR matrix as plain arrays: (indptr, indices, data (nnzb, r, c)) and its shape in blocks."""

    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray
    nrows: int
    ncols: int
    kern: Any = None

    def __post_init__(self) -> None:
        if self.kern is None:  # the compiled kernels (:func:`kernels_for`)
            self.kern = kernels_for(True)

    @classmethod
    def of(cls, m: sp.bsr_matrix, dtype: Any = None, kern: ModuleType | None = None) -> Bsr:
        """Wrap a SciPy BSR matrix: int64 row pointer, int32 indices (one set of compiled
        kernels), data as it is (no copy) or cast to ``dtype``; ``kern``: the kernel set
        (default: the compiled one)."""
        r, c = m.blocksize
        data = m.data if dtype is None else m.data.astype(dtype)
        ptr, ind = m.indptr.astype(np.int64), m.indices.astype(np.int32, copy=False)
        return cls(ptr, ind, data, m.shape[0] // r, m.shape[1] // c, kern)

    def scipy(self) -> sp.bsr_matrix:
        """The SciPy view (no copy)."""
        r, c = self.data.shape[1:]
        shape = (self.nrows * r, self.ncols * c)
        return sp.bsr_matrix((self.data, self.indices, self.indptr), shape=shape)

    def mm(self, x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """A·x for x of shape (ncols, 6, 6) (6×6 blocks)."""
        out = np.empty((self.nrows, 6, 6)) if out is None else out
        return self.kern.bsr_mm(self.indptr, self.indices, self.data, x, 1.0, out, 0.0, out)

    def residual(self, x: np.ndarray, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """b − A·x for x, b of shape (n, 6, 6)."""
        out = np.empty_like(b) if out is None else out
        return self.kern.bsr_mm(self.indptr, self.indices, self.data, x, -1.0, b, 1.0, out)

    def tmm(self, r: np.ndarray) -> np.ndarray:
        """Aᵀ·r for r of shape (nrows, 6, 6), without storing Aᵀ."""
        out = np.empty((self.ncols, 6, 6))
        return self.kern.bsr_tmm(self.indptr, self.indices, self.data, r, self.ncols, out)

    def add_product(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """y ← y + A·x in place."""
        return self.kern.bsr_mm(self.indptr, self.indices, self.data, x, 1.0, y, 1.0, y)

    def update_residual(self, d: np.ndarray, r: np.ndarray) -> np.ndarray:
        """r ← r − A·d in place."""
        return self.kern.bsr_mm(self.indptr, self.indices, self.data, d, -1.0, r, 1.0, r)

    def diagonal_blocks(self) -> np.ndarray:
        """(nrows, r, c) diagonal blocks, float64 (zero where a block is missing)."""
        rows = np.repeat(np.arange(self.nrows), np.diff(self.indptr))
        on = np.flatnonzero(rows == self.indices)
        out = np.zeros((self.nrows, *self.data.shape[1:]))
        out[rows[on]] = self.data[on]
        return out


def matmul(a: Bsr, b: Bsr, dtype: Any = np.float32, pattern: tuple | None = None) -> Bsr:
    """C = A·B (Numba SpGEMM), blocks stored as ``dtype``; ``pattern`` = C's (indptr,
    indices) when known (the symbolic pass is then skipped)."""
    if pattern is None:
        pattern = a.kern.spgemm_symbolic(a.indptr, a.indices, b.indptr, b.indices, b.ncols)
    ptr, ind = pattern
    data = np.empty((ind.shape[0], a.data.shape[1], b.data.shape[2]), dtype=dtype)
    args = (a.indptr, a.indices, a.data, b.indptr, b.indices, b.data, ptr, ind, data, b.ncols)
    a.kern.spgemm_numeric(*args)
    return Bsr(ptr, ind, data, a.nrows, b.ncols, a.kern)


def transpose(a: Bsr) -> Bsr:
    """Aᵀ with sorted indices: the block pattern transposed by SciPy (CSR of block numbers,
    1-based so none is an explicit zero), then the blocks gathered and transposed."""
    nnz = a.indices.shape[0]
    number = np.arange(1, nnz + 1, dtype=np.int64)
    pattern = sp.csr_matrix((number, a.indices, a.indptr), shape=(a.nrows, a.ncols))
    t = pattern.T.tocsr()
    t.sort_indices()
    order = t.data - 1
    r, c = a.data.shape[1:]
    out = np.empty((nnz, c, r), dtype=a.data.dtype)
    data = a.kern.gather_transposed(a.data, order, out)
    ptr, ind = t.indptr.astype(np.int64), t.indices.astype(np.int32, copy=False)
    return Bsr(ptr, ind, data, a.ncols, a.nrows, a.kern)


def pseudo_inverse_blocks(
    blocks: np.ndarray, rcond: float = 1e-10, kern: ModuleType | None = None
) -> np.ndarray:
    """Pseudo-inverse of each symmetric block (eigenvalues below rcond·max dropped).

    Positive definite blocks (pivots above 1e-8 of the largest diagonal) are inverted by
    Cholesky (:func:`.kernels.spd_block_inverses`); the rest by eigendecomposition.
    """
    out = np.empty(blocks.shape)
    kern = kernels_for(True) if kern is None else kern
    bad = kern.spd_block_inverses(np.ascontiguousarray(blocks, dtype=np.float64), 1e-8, out)
    if bad.any():
        sym = 0.5 * (blocks[bad] + np.swapaxes(blocks[bad], 1, 2))
        w, v = np.linalg.eigh(sym)
        cut = rcond * np.maximum(np.abs(w).max(axis=1, keepdims=True), 1e-300)
        winv = np.where(w > cut, 1.0 / np.where(w > cut, w, 1.0), 0.0)
        out[bad] = np.einsum("nij,nj,nkj->nik", v, winv, v)
    return out


@dataclass(eq=False)
class Level:
    """One level: A, its block-Jacobi inverse, λ_max(D⁻¹A), P to the next (the
    restriction Pᵀ is applied without being stored, :meth:`Bsr.tmm`), A·P, which
    updates the residual after the coarse correction (a product with fewer, float32
    blocks than A; the triple product needs it anyway), and the V-cycle's residual and
    direction buffers (``work``: a hierarchy serves one solve at a time)."""

    A: Bsr
    dinv: np.ndarray
    lmax: float
    P: Bsr | None = None
    AP: Bsr | None = None
    work: np.ndarray | None = None


@dataclass(eq=False)
class Hierarchy:
    """Levels from fine to coarse and the coarsest level's dense pseudo-inverse."""

    levels: list[Level]
    coarse_pinv: np.ndarray

    def vcycle(self, b: np.ndarray) -> np.ndarray:
        """One V-cycle from x = 0 for b of shape (nrows, 6, 6)."""
        return _vcycle(self, 0, b)


def lanczos_lmax(A: Bsr, D: np.ndarray, dinv: np.ndarray, rng: np.random.RandomState) -> float:
    """Largest eigenvalue of D⁻¹A (self-adjoint in the D-inner product; D: the diagonal
    blocks): the largest of six Lanczos estimates from random starts, run together (one
    product per step)."""

    def dnorm(u: np.ndarray) -> np.ndarray:
        return np.sqrt(np.maximum(A.kern.block_dots(D, u), 0.0))

    v = rng.random_sample((A.nrows, 6, 6)) - 0.5
    Av, w = np.empty_like(v), np.empty_like(v)
    v /= dnorm(v)
    v_old, beta = np.zeros_like(v), np.zeros(6)
    alphas, betas = [], []
    for _ in range(min(LANCZOS_STEPS, 6 * A.nrows)):
        A.mm(v, out=Av)
        alpha = A.kern.column_dots(Av.reshape(-1, 6), v.reshape(-1, 6))
        wDw = A.kern.lanczos_step(dinv, D, Av, v, v_old, alpha, beta, w)
        alphas.append(alpha)
        beta = np.sqrt(np.maximum(wDw, 0.0))
        if np.any(beta <= 1e-12 * np.abs(alpha)):
            break
        betas.append(beta)
        w /= beta
        v_old, v, w = v, w, v_old
    k = len(alphas)
    a, b = np.array(alphas), np.array(betas[: k - 1]).reshape(k - 1, 6)
    return max(
        float(
            np.linalg.eigvalsh(np.diag(a[:, c]) + np.diag(b[:, c], 1) + np.diag(b[:, c], -1)).max()
        )
        for c in range(6)
    )


def prolongator(A: Bsr, dinv: np.ndarray, lmax: float, T: Bsr, pattern: tuple | None = None) -> Bsr:
    """P = T − (ω/λ_max)·D⁻¹A·T on the pattern of A·T (which holds T's blocks), as T's dtype."""
    AT = matmul(A, T, T.data.dtype, pattern)
    A.kern.scale_block_rows(AT.indptr, AT.data, dinv, -OMEGA / lmax)
    keys = np.repeat(np.arange(AT.nrows, dtype=np.int64), np.diff(AT.indptr)) * AT.ncols
    keys += AT.indices
    trow = np.repeat(np.arange(T.nrows, dtype=np.int64), np.diff(T.indptr))
    slots = np.searchsorted(keys, trow * AT.ncols + T.indices)
    AT.data[slots] += T.data
    return AT


@dataclass(eq=False)
class Pattern:
    """What a level's set-up keeps for the next matrix with the same pattern.

    The strength graph (symmetric, θ = 0) is the block pattern, so the aggregates and
    every SpGEMM pattern depend on the matrix pattern only, not on k_N, k_S: a
    :class:`~micromacro.Homogenizer` reuses them for every ratio (``cache``).
    """

    strength: tuple[np.ndarray, np.ndarray]
    aggregates: Any
    P: tuple
    AP: tuple
    Ac: tuple


def _aggregate(A: Bsr, cached: Pattern | None) -> tuple[Any, tuple, Pattern | None]:
    """Standard aggregation of the strength graph, reused when its pattern is unchanged.

    With θ = 0 the strength graph is A's block pattern: PyAMG's aggregates for the
    compiled kernel set, :mod:`.aggregation`'s (the same algorithm) for the NumPy one.
    """
    if A.kern.name == "numpy":
        key = (A.indptr, A.indices)
        if cached is not None and all(np.array_equal(u, v) for u, v in zip(key, cached.strength)):
            return cached.aggregates, key, cached
        from micromacro.core.solver.aggregation import standard_aggregation

        return standard_aggregation(A.indptr, A.indices), key, None
    from pyamg.aggregation import standard_aggregation as pyamg_aggregation
    from pyamg.strength import symmetric_strength_of_connection

    S = symmetric_strength_of_connection(A.scipy())
    key = (S.indptr, S.indices)
    if cached is not None and all(np.array_equal(u, v) for u, v in zip(key, cached.strength)):
        return cached.aggregates, key, cached
    return pyamg_aggregation(S)[0], key, None


def _tentative(A: Bsr, aggregates: Any, B: np.ndarray) -> tuple[Any, np.ndarray]:
    """The tentative prolongator (6×6 BSR) and coarse near-null space of the aggregates."""
    if A.kern.name == "numpy":
        from micromacro.core.solver.aggregation import fit_candidates

        agg, count = aggregates
        return fit_candidates(agg, count, B)
    from pyamg.aggregation import fit_candidates as pyamg_fit

    T, B_coarse = pyamg_fit(aggregates, B)
    return T.tobsr(blocksize=(6, 6)), B_coarse


def _coarsen(
    level: Level, B: np.ndarray, cached: Pattern | None
) -> tuple[Bsr, np.ndarray, Pattern]:
    """P (COARSE_DTYPE), the coarse near-null space and the pattern record of one level."""
    aggregates, key, cached = _aggregate(level.A, cached)
    T, B_coarse = _tentative(level.A, aggregates, B)
    T = Bsr.of(T, COARSE_DTYPE, level.A.kern)
    P = prolongator(level.A, level.dinv, level.lmax, T, None if cached is None else cached.P)
    AP = matmul(level.A, P, COARSE_DTYPE, None if cached is None else cached.AP)
    level.P, level.AP = P, AP
    Ac = matmul(transpose(P), AP, COARSE_DTYPE, None if cached is None else cached.Ac)
    if cached is None:
        patterns = [(m.indptr, m.indices) for m in (P, AP, Ac)]
        cached = Pattern(key, aggregates, *patterns)
    return Ac, B_coarse, cached


def _level(A: Bsr, rng: np.random.RandomState) -> Level:
    """A level's block-Jacobi inverse and λ_max(D⁻¹A)."""
    D = A.diagonal_blocks()
    dinv = pseudo_inverse_blocks(D, kern=A.kern)
    return Level(A=A, dinv=dinv, lmax=EIG_SAFETY * lanczos_lmax(A, D, dinv, rng))


def build_hierarchy(
    As: sp.bsr_matrix,
    near_null: np.ndarray | None = None,
    cache: dict | None = None,
    kern: ModuleType | None = None,
) -> Hierarchy:
    """Smoothed-aggregation hierarchy of the scaled, shifted fine matrix ``As`` (6×6 BSR).

    ``cache`` (a dict, kept by the caller between matrices of one network) holds the
    pattern records (:class:`Pattern`) of each level and is updated; ``kern`` is the
    kernel set of every level (default: the compiled one, :func:`kernels_for`).
    """
    rng = np.random.RandomState(SEED)
    nb = As.shape[0] // 6
    B = np.kron(np.ones((nb, 1)), np.eye(6)) if near_null is None else near_null
    records = [] if cache is None else cache.setdefault("sa", [])
    levels = [_level(Bsr.of(As, FINE_DTYPE, kern), rng)]
    while len(levels) < MAX_LEVELS and levels[-1].A.nrows > MAX_COARSE:
        depth = len(levels) - 1
        cached = records[depth] if depth < len(records) else None
        Ac, B, record = _coarsen(levels[-1], B, cached)
        if Ac.nrows >= levels[-1].A.nrows:  # no coarsening left (all nodes isolated)
            levels[-1].P = levels[-1].AP = None
            break
        records[depth:] = [record]
        levels.append(_level(Ac, rng))
    last = levels[-1].A.scipy().toarray().astype(np.float64)
    w, v = np.linalg.eigh(0.5 * (last + last.T))
    keep = w > 1e-12 * max(abs(w).max(), 1e-300)
    coarse_pinv = (v[:, keep] / w[keep]) @ v[:, keep].T
    return Hierarchy(levels=levels, coarse_pinv=coarse_pinv)


def _coefficients() -> list[tuple[float, float]]:
    """(c_d, λ_max·c_r) of the DEGREE steps of the Chebyshev recurrence (Saad, *Iterative
    Methods*, Alg. 12.1) for D⁻¹A on [λ_max/EIG_RATIO, λ_max] (:func:`.kernels.chebyshev_step`)."""
    lmin = 1.0 / EIG_RATIO
    theta, delta = 0.5 * (1.0 + lmin), 0.5 * (1.0 - lmin)
    sigma = theta / delta
    rho = 1.0 / sigma
    steps = [(0.0, 1.0 / theta)]
    for _ in range(1, DEGREE):
        rho_new = 1.0 / (2.0 * sigma - rho)
        steps.append((rho_new * rho, 2.0 * rho_new / delta))
        rho = rho_new
    return steps


def _presmooth(level: Level, b: np.ndarray, x: np.ndarray, r: np.ndarray, d: np.ndarray) -> None:
    """x = S·b from x = 0 (DEGREE Chebyshev steps) and r = b − A·x; b is not changed.

    One fused pass (D⁻¹r, direction, x) and one product per step.
    """
    for k, (c_d, c_r) in enumerate(_coefficients()):
        level.A.kern.chebyshev_step(
            level.dinv, b if k == 0 else r, d, x, c_d, c_r / level.lmax, k == 0
        )
        if k == 0:
            level.A.residual(d, b, out=r)  # r = b − A·x (x = d)
        else:
            level.A.update_residual(d, r)


def _postsmooth(level: Level, x: np.ndarray, r: np.ndarray, d: np.ndarray) -> None:
    """DEGREE Chebyshev steps on x for r = b − A·x (r is used up)."""
    steps = _coefficients()
    for k, (c_d, c_r) in enumerate(steps):
        if k:
            level.A.update_residual(d, r)
        level.A.kern.chebyshev_step(level.dinv, r, d, x, c_d, c_r / level.lmax, False)


def _vcycle(h: Hierarchy, lvl: int, b: np.ndarray) -> np.ndarray:
    """V-cycle on level ``lvl`` from x = 0: Chebyshev, coarse correction x += P·e (and
    r −= (A·P)·e), Chebyshev. The residual and direction live in the level's buffers."""
    level = h.levels[lvl]
    if lvl == len(h.levels) - 1:
        k = b.shape[2]
        flat = b.reshape(-1, k)
        return (h.coarse_pinv @ flat).reshape(b.shape)
    assert level.P is not None and level.AP is not None
    if level.work is None or level.work.shape[1:] != b.shape:
        level.work = np.empty((2, *b.shape))
    r, d = level.work
    x = np.empty_like(b)
    _presmooth(level, b, x, r, d)
    e = _vcycle(h, lvl + 1, level.P.tmm(r))
    level.P.add_product(e, x)
    level.AP.update_residual(e, r)  # r = b − A·x
    _postsmooth(level, x, r, d)
    return x


class VCycleOperator:
    """The V-cycle of a :class:`Hierarchy` as a linear operator on (6N,) or (6N, k) arrays
    (``matvec``, ``matmat``, ``@``), the interface of SciPy's ``LinearOperator`` that
    the Krylov solvers use, without importing ``scipy.sparse.linalg``."""

    dtype = np.dtype(np.float64)

    def __init__(self, hierarchy: Hierarchy, shape: tuple[int, int]) -> None:
        self.hierarchy, self.shape = hierarchy, shape

    def matmat(self, b: np.ndarray) -> np.ndarray:
        """One V-cycle per column of b, six columns at a time."""
        nb = self.shape[0] // 6
        h = self.hierarchy
        cols = np.asarray(b, dtype=np.float64).reshape(6 * nb, -1)
        if cols.shape[1] == 6:  # the six strain columns: no copy
            return h.vcycle(np.ascontiguousarray(cols).reshape(nb, 6, 6)).reshape(np.shape(b))
        out = np.empty_like(cols)
        for c0 in range(0, cols.shape[1], 6):  # groups of six columns (zero-padded)
            w = min(6, cols.shape[1] - c0)
            group = np.zeros((6 * nb, 6))
            group[:, :w] = cols[:, c0 : c0 + w]
            out[:, c0 : c0 + w] = h.vcycle(group.reshape(nb, 6, 6)).reshape(6 * nb, 6)[:, :w]
        return out.reshape(np.shape(b))

    matvec = matmat
    __matmul__ = matmat


def sa_preconditioner(
    As: sp.bsr_matrix,
    near_null: np.ndarray | None = None,
    cache: dict | None = None,
    compiled: bool = True,
    **_: Any,
) -> VCycleOperator:
    """The V-cycle of :func:`build_hierarchy` as a linear operator.

    ``compiled=False`` runs it on the NumPy/SciPy kernels (:mod:`.kernels_numpy`).
    """
    h = build_hierarchy(As, near_null, cache, kernels_for(compiled))
    return VCycleOperator(h, As.shape)
