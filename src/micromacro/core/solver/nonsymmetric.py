r"""Six-column condensation for the force-based link rules (K = Tᵀ W B, not symmetric).

The same system as :func:`micromacro.core.solver.general.condense_general` (pinned and
scaled by diag^(-1/2), the adjoint-corrected D_e)

.. math::

    V D_e = K_{EE} - K_{Eu} X - Y^T K_{uE} + Y^T K_{uu} X, \qquad
    K_{uu} X = K_{uE}, \quad K_{uu}^T Y = K_{Eu}^T,

solved differently (issue 27.1): the six strain columns run together, sharing every
matrix product and every preconditioner application, right-preconditioned by a
backend of :data:`micromacro.core.solver.PRECONDITIONERS` built on the *symmetric*
reference (the ``gap`` rule's K on the same links, shifted by δ). With the ``"sa"``
backend the V-cycle takes the six columns at once and the products run on the
threaded Numba 6×6 block kernel (:mod:`.kernels`), Kᵀ·x for the adjoint on K's own blocks
(:mod:`.transposed`; a transposed copy only for a pattern that is not symmetric).

Method (:data:`METHOD`): restarted GMRES(:data:`RESTART`) with classical Gram–Schmidt,
one Arnoldi process per column (``"gmres"``), or BiCGSTAB per column (``"bicgstab"``);
both measured by benchmarks/bench_rules.py, GMRES chosen (one V-cycle per iteration).

A network without static equilibrium makes K_uu X = K_uE inconsistent: the residual
stops falling. A column whose true residual falls by less than :data:`STALL` over a
restart cycle is given up (``converged`` False), so the caller's check
(:func:`micromacro.core.link_systems._check_equilibrium`) raises after two or three
cycles instead of running all restarts.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

import numpy as np
import scipy.sparse as sp

from micromacro.core.rule_stiffness import RuleSystem
from micromacro.core.solver import (
    NUMBA_PRODUCT,
    PRECONDITIONERS,
    _scaled_bsr,
    _threads_for,
)
from micromacro.core.solver.amg import rigid_modes
from micromacro.core.solver.general import (
    _pinned_scaling,
    _relative,
    _warn_unconverged,
    adjoint_rtol,
)
from micromacro.errors import InputError

__all__ = ["condense_nonsymmetric", "choose_backend", "gmres6", "bicgstab6", "METHOD"]

#: the iteration: "gmres" (restarted, six Arnoldi processes) or "bicgstab"
METHOD = "gmres"
#: Krylov vectors per GMRES cycle (memory: up to (RESTART + 1)·6N·6 doubles) ...
RESTART = 30
#: ... fewer (not below MIN_RESTART) where they would take more than KRYLOV_BYTES
#: (from N ≈ 2.5e5 on)
KRYLOV_BYTES = 2 << 30
MIN_RESTART = 10
#: classical Gram–Schmidt is repeated when it cut the new vector's norm below this
#: fraction, i.e. on severe cancellation only. With the textbook 1/√2
#: (:data:`REORTHOGONALIZE_STRICT`) the pass was repeated on nearly every iteration (31
#: passes for 16 iterations at N = 1e4), with the same iterations and D_e to 2e-14 as
#: with 0.1 (yade-cpm, -noratchet, -cohfrict at R_int/R 1.05 and 1.6): a second read of
#: the whole Krylov basis per iteration saved. The true residual checked at each restart
#: keeps the answer exact whatever orthogonality is lost ...
REORTHOGONALIZE = 0.1
#: ... and a cycle that stalls (:data:`STALL`) is run again with this threshold ("twice is
#: enough", Kahan–Parlett) before the column is given up: hard systems (a chain wrapping
#: the cell inside a lattice) lose the orthogonality their convergence needs
REORTHOGONALIZE_STRICT = 0.7
#: the preconditioned vectors M·v_j of a cycle's first Z_KEPT steps are kept: a cycle that
#: ends within them (the adjoint, started from the forward solution: one step) forms the
#: update of X from them instead of a further V-cycle M·(V·y)
Z_KEPT = 2
#: a column whose true residual falls by less than this factor over one restart cycle
#: (GMRES) or over RESTART iterations (BiCGSTAB) has stalled: no solution
STALL = 0.5

Op = Callable[[np.ndarray], np.ndarray]
#: ``solver="auto"``: the force-based rules' GMRES is preconditioned by sparse LU up to
#: this many particles, by ``"sa"`` above (not re-measured in issue 27.2)
AUTO_DIRECT_MAX = 300


def choose_backend(n: int) -> str:
    """Preconditioner backend for ``solver="auto"``: sparse LU of the reference for tiny
    cells (``n`` ≤ :data:`AUTO_DIRECT_MAX`), ``"sa"`` above."""
    return "direct" if n <= AUTO_DIRECT_MAX else "sa"


def _scale(
    K: sp.bsr_matrix, s: np.ndarray, add_diag: np.ndarray, overwrite: bool, threaded: bool
) -> sp.bsr_matrix:
    """diag(s)·K·diag(s) + diag(add_diag): :func:`~micromacro.core.solver._scaled_bsr`,
    on the threaded Numba pass whatever the size when ``threaded`` (the same bits)."""
    if not threaded or K.blocksize != (6, 6):
        return _scaled_bsr(K, s, add_diag, overwrite)
    from micromacro.core.solver.kernels import scale_symmetric

    data = K.data if overwrite else np.empty_like(K.data)
    if scale_symmetric(K.indptr, K.indices, K.data, s, add_diag, data) != K.shape[0] // 6:
        raise ValueError("every particle must have a diagonal block")
    return sp.bsr_matrix((data, K.indices, K.indptr), shape=K.shape)


class Product(Protocol):
    """x ↦ A·x − y for (6N, 6) arrays (``minus`` y, default 0), into ``out`` when given."""

    def __call__(
        self, x: np.ndarray, minus: np.ndarray | None = None, out: np.ndarray | None = None
    ) -> np.ndarray: ...


def _products(A: sp.bsr_matrix, threaded: bool, transpose: bool) -> Product:
    """x ↦ A·x − y (or Aᵀ·x − y) for (6N, 6) arrays: the threaded block kernel (y and
    ``out`` in the same pass; Aᵀ on A's own blocks, :mod:`.transposed`) or SciPy's."""
    if not threaded:
        M = A.T.tocsr() if transpose else A.tocsr()

        def scipy_mm(
            x: np.ndarray, minus: np.ndarray | None = None, out: np.ndarray | None = None
        ) -> np.ndarray:
            y = M @ x
            if minus is not None:
                y -= minus
            if out is None:
                return y
            out[...] = y
            return out

        return scipy_mm
    from micromacro.core.solver import kernels
    from micromacro.core.solver.sa import Bsr

    B = Bsr.of(A)
    run = kernels.bsr_mm
    if transpose:  # Aᵀ on A's blocks (symmetric pattern), else stored
        from micromacro.core.solver.sa import transpose as bsr_transpose
        from micromacro.core.solver.transposed import gathered_tmm, transpose_order

        order = transpose_order(B.indptr, B.indices, B.ncols)
        if order is None:
            B = bsr_transpose(B)
        else:

            def run(ptr, ind, data, x, alpha, y, beta, out):
                return gathered_tmm(ptr, ind, order, data, x, y, beta, out)

    def mm(
        x: np.ndarray, minus: np.ndarray | None = None, out: np.ndarray | None = None
    ) -> np.ndarray:
        xb = np.ascontiguousarray(x).reshape(-1, 6, 6)
        if out is not None and not out.flags.c_contiguous:
            raise ValueError("out must be C-contiguous")
        res = np.empty_like(xb) if out is None else out.reshape(xb.shape)
        y, beta = xb, 0.0
        if minus is not None:
            y, beta = np.ascontiguousarray(minus).reshape(xb.shape), -1.0
        run(B.indptr, B.indices, B.data, xb, 1.0, y, beta, res)
        return res.reshape(x.shape)

    return mm


def _preconditioner(P: Any, threaded: bool) -> Op:
    """x ↦ P·x for (6N, 6) arrays (the sa V-cycle directly on the six columns)."""
    h = getattr(P, "hierarchy", None)
    if h is not None:
        return lambda x: h.vcycle(np.ascontiguousarray(x).reshape(-1, 6, 6)).reshape(x.shape)
    return lambda x: np.asarray(P.matmat(x)).reshape(x.shape)


def _start(matmul: Op, B: np.ndarray, X0: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    if X0 is None:
        return np.zeros_like(B), B.copy()
    X = X0.copy()
    return X, B - matmul(X)


def _gram_schmidt_numpy(V: np.ndarray, j: int, w: np.ndarray, h: np.ndarray) -> np.ndarray:
    """:func:`.kernels.gram_schmidt` in NumPy."""
    h[: j + 1] = np.einsum("ink,nk->ik", V[: j + 1], w)
    w -= np.einsum("ink,ik->nk", V[: j + 1], h[: j + 1])
    return np.einsum("nk,nk->k", w, w)


class _VectorOps(NamedTuple):
    """The basis operations of :func:`gmres6`: a Gram–Schmidt pass and column dots."""

    gram_schmidt: Callable[[np.ndarray, int, np.ndarray, np.ndarray], np.ndarray]
    dots: Callable[[np.ndarray, np.ndarray], np.ndarray]


def _vector_ops(threaded: bool) -> _VectorOps:
    """The threaded kernels of :mod:`.kernels` (fixed chunks: the same bits on any thread
    count), or NumPy."""
    if threaded:
        from micromacro.core.solver.kernels import column_dots, gram_schmidt

        return _VectorOps(gram_schmidt, column_dots)
    return _VectorOps(_gram_schmidt_numpy, lambda u, v: np.einsum("nk,nk->k", u, v))


def _arnoldi_step(
    matmul: Product,
    precond: Op,
    V: np.ndarray,
    j: int,
    h: np.ndarray,
    ops: _VectorOps,
    live: np.ndarray,
    reorth: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """V[j + 1] ← the next basis vector of every column, in place; its Hessenberg column
    (j + 1 coefficients) and norm per column, and M·v_j.

    w = A·M·v_j − v_j, in the product's pass: M ≈ A⁻¹ makes A·M·v_j nearly v_j, whose
    projection would cancel most of w; v_j's coefficient is 1 + v_jᵀw. The Gram–Schmidt
    pass is repeated when it cut the norm of w below ``reorth`` times its norm before, in
    a ``live`` column.
    """
    w = V[j + 1]
    z = precond(V[j])
    matmul(z, minus=V[j], out=w)
    before = np.sqrt(ops.dots(w, w))
    hn2 = ops.gram_schmidt(V, j, w, h)
    hs = h[: j + 1].copy()
    hs[j] += 1.0
    if np.any(live & (np.sqrt(hn2) < reorth * before)):  # cancellation
        hn2 = ops.gram_schmidt(V, j, w, h)
        hs += h[: j + 1]
    hns = np.sqrt(np.maximum(hn2, 0.0))
    np.divide(w, np.where(hns > 0, hns, 1.0), out=w)
    return hs, hns, z


def _rotate(col: np.ndarray, cs: np.ndarray, sn: np.ndarray, j: int) -> float:
    """Apply the previous Givens rotations (``cs``, ``sn``: one column's) to the new
    Hessenberg column ``col`` (j + 2 entries, in place), then the new rotation j, which
    it stores in ``cs[j]``, ``sn[j]``; returns the new diagonal entry ρ."""
    for i in range(j):
        a, b = col[i], col[i + 1]
        col[i], col[i + 1] = cs[i] * a + sn[i] * b, -sn[i] * a + cs[i] * b
    rho = float(np.hypot(col[j], col[j + 1]))
    cs[j], sn[j] = (col[j] / rho, col[j + 1] / rho) if rho > 0 else (1.0, 0.0)
    col[j], col[j + 1] = rho, 0.0
    return rho


class _Cycle(NamedTuple):
    """One restart cycle of :func:`gmres6`: the basis ``V``, the Gram–Schmidt coefficients
    ``h``, the operations, the columns' targets, their iteration counts ``its`` (updated in
    place) and the re-orthogonalisation threshold."""

    V: np.ndarray
    h: np.ndarray
    ops: _VectorOps
    target: np.ndarray
    its: np.ndarray
    reorth: float

    def run(
        self, matmul: Product, precond: Op, R: np.ndarray, rnorm: np.ndarray, live: np.ndarray
    ) -> np.ndarray:
        """The update M·(V·y) of X from the residual R (norms ``rnorm``) of the ``live``
        columns: up to m Arnoldi steps, each column's Givens rotations, its stop when the
        estimated residual is below target (or a lucky breakdown), the least squares y."""
        k, m = R.shape[1], self.V.shape[0] - 1
        H, g = np.zeros((k, m + 1, m)), np.zeros((k, m + 1))
        cs, sn = np.zeros((k, m)), np.zeros((k, m))
        steps = np.zeros(k, dtype=int)
        np.divide(R, np.where(live, rnorm, 1.0), out=self.V[0])
        g[:, 0] = np.where(live, rnorm, 0.0)
        kept = []
        for j in range(m):
            hs, hns, z = _arnoldi_step(
                matmul, precond, self.V, j, self.h, self.ops, live, self.reorth
            )
            if j < Z_KEPT:
                kept.append(z)
            del z
            for c in np.flatnonzero(live).tolist():
                col = np.r_[hs[:, c], hns[c]]
                rho = _rotate(col, cs[c], sn[c], j)
                H[c, : j + 2, j] = col
                g[c, j + 1] = -sn[c, j] * g[c, j]
                g[c, j] *= cs[c, j]
                steps[c] = j + 1
                self.its[c] += 1
                if hns[c] <= 1e-14 * max(rho, 1e-300) or abs(g[c, j + 1]) <= self.target[c]:
                    live[c] = False  # converged (or a lucky breakdown)
            if not live.any():
                break
        Y = np.zeros((m, k))
        for c in np.flatnonzero(steps).tolist():
            s = steps[c]
            Y[:s, c] = _upper_solve(H[c, :s, :s], g[c, :s])
        return _update(precond, self.V, kept, Y[: int(steps.max())])


def gmres6(
    matmul: Product,
    precond: Op,
    B: np.ndarray,
    rtol: float,
    maxiter: int,
    X0: np.ndarray | None = None,
    restart: int = RESTART,
    threaded: bool = False,
) -> tuple[np.ndarray, np.ndarray, list[int], list[bool]]:
    """Right-preconditioned GMRES(``restart``) on the columns of ``B`` together.

    Each column has its own Arnoldi process, Hessenberg matrix and Givens rotations;
    the products A·(M·V_j) of all columns are one block product, and the classical
    Gram–Schmidt of all columns one pass (:func:`.kernels.gram_schmidt` when
    ``threaded``), repeated when it cancelled (:data:`REORTHOGONALIZE`, stricter after a
    stalled cycle: :data:`REORTHOGONALIZE_STRICT`); each basis vector is built in place
    (:func:`_arnoldi_step`). A column stops
    when its residual is below ``rtol``·‖b‖ (checked on the true residual at each
    restart), or when a cycle reduced it by less than :data:`STALL` (not converged).
    ``maxiter``: restart cycles. Returns X, its residual B − A·X, and the iterations
    and convergence per column.
    """
    ops = _vector_ops(threaded)
    n, k = B.shape
    target = rtol * np.linalg.norm(B, axis=0)
    X, R = _start(matmul, B, X0)
    rnorm = np.linalg.norm(R, axis=0)
    done = rnorm <= target
    its = np.zeros(k, dtype=int)
    m = max(1, min(restart, n, max(MIN_RESTART, KRYLOV_BYTES // (8 * k * n) - 1)))
    reorth = REORTHOGONALIZE  # REORTHOGONALIZE_STRICT after a stalled cycle
    # zero-filled (calloc: pages are committed when first written, so the memory grows
    # with the iterations run), (m + 1, n, k): each V[j] is a block of six columns; the
    # columns of finished solves keep finite values whose products are not used
    V = np.zeros((m + 1, n, k))
    h = np.zeros((m + 1, k))
    for _ in range(maxiter):
        if done.all():
            break
        cycle = _Cycle(V, h, ops, target, its, reorth)
        X += cycle.run(matmul, precond, R, rnorm, ~done)
        R = matmul(X, minus=B)
        np.negative(R, out=R)
        new = np.linalg.norm(R, axis=0)
        ok = new <= target
        stalled = ~done & ~ok & (new > STALL * rnorm)
        if stalled.any() and reorth < REORTHOGONALIZE_STRICT:
            reorth, stalled = REORTHOGONALIZE_STRICT, np.zeros_like(stalled)  # retry strictly
        done = ok | stalled | done
        rnorm = new
    return X, R, its.tolist(), (rnorm <= target).tolist()


def _update(precond: Op, V: np.ndarray, kept: list[np.ndarray], Y: np.ndarray) -> np.ndarray:
    """M·(V·Y) for the ``len(Y)`` steps of a cycle: from the kept M·v_j when it ended within
    them (:data:`Z_KEPT`), else by one more V-cycle."""
    if len(Y) <= len(kept):
        out = kept[0] * Y[0]
        for z, y in zip(kept[1 : len(Y)], Y[1:]):
            out += z * y
        return out
    return precond(np.einsum("ink,ik->nk", V[: len(Y)], Y))


def _upper_solve(U: np.ndarray, b: np.ndarray) -> np.ndarray:
    """U y = b for an upper triangular U (zero pivots: the component dropped)."""
    y = np.zeros_like(b)
    for i in range(len(b) - 1, -1, -1):
        d = U[i, i]
        y[i] = (b[i] - U[i, i + 1 :] @ y[i + 1 :]) / d if d != 0 else 0.0
    return y


def bicgstab6(
    matmul: Op,
    precond: Op,
    B: np.ndarray,
    rtol: float,
    maxiter: int,
    X0: np.ndarray | None = None,
    restart: int = RESTART,
    threaded: bool = False,
) -> tuple[np.ndarray, np.ndarray, list[int], list[bool]]:
    """Right-preconditioned BiCGSTAB on the columns of ``B`` together (two products and
    two preconditioner applications per iteration, shared by the columns). ``maxiter``
    counts blocks of ``restart`` iterations (as GMRES's cycles), after each of which a
    column whose residual fell by less than :data:`STALL` is given up."""
    n, k = B.shape
    target = rtol * np.linalg.norm(B, axis=0)
    X, R = _start(matmul, B, X0)
    Rhat = R.copy()
    rnorm = np.linalg.norm(R, axis=0)
    live = rnorm > target
    its = np.zeros(k, dtype=int)
    rho = alpha = omega = np.ones(k)
    Vv, P = np.zeros_like(B), np.zeros_like(B)
    checkpoint = rnorm.copy()

    def safe(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.where(live & (b != 0), a / np.where(b != 0, b, 1.0), 0.0)

    for it in range(maxiter * restart):
        if not live.any():
            break
        rho_new = np.einsum("ij,ij->j", Rhat, R)
        beta = safe(rho_new, rho) * safe(alpha, omega)
        P = R + beta * (P - omega * Vv)
        Ph = precond(P)
        Vv = matmul(Ph)
        alpha = safe(rho_new, np.einsum("ij,ij->j", Rhat, Vv))
        S = R - alpha * Vv
        Sh = precond(S)
        T = matmul(Sh)
        omega = safe(np.einsum("ij,ij->j", T, S), np.einsum("ij,ij->j", T, T))
        X += alpha * Ph + omega * Sh
        R = S - omega * T
        rho = np.where(live, rho_new, 1.0)
        its += live
        rnorm = np.linalg.norm(R, axis=0)
        live &= rnorm > target
        if (it + 1) % restart == 0:
            live &= rnorm <= STALL * checkpoint
            checkpoint = rnorm.copy()
    R = B - matmul(X)
    return X, R, its.tolist(), (np.linalg.norm(R, axis=0) <= target).tolist()


METHODS = {"gmres": gmres6, "bicgstab": bicgstab6}


def condense_nonsymmetric(
    system: RuleSystem,
    fixed: int,
    reference: sp.bsr_matrix,
    *,
    solver: str = "auto",
    rtol: float = 1e-8,
    shift: float = 1e-8,
    maxiter: int = 50,
    positions: np.ndarray | None = None,
    threads: int | None = None,
    cache: dict | None = None,
    warn: bool = True,
    adjoint: bool = True,
    return_solution: bool = False,
    method: str | None = None,
    overwrite: bool = False,
) -> tuple[np.ndarray, dict]:
    """D_e (6×6, not symmetrised) of a force-based rule and what the solve did.

    The arguments and the record are those of
    :func:`~micromacro.core.solver.general.condense_general` (``name`` ``"gmres"``,
    ``iterations``, ``adjoint_iterations``, ``converged``, ``residuals``,
    ``adjoint_residuals`` (in the scaled norm, see there), ``rtol``, ``adjoint_rtol``,
    ``pinned_dofs``, ``t_setup``, ``t_solve``), plus ``backend`` (the preconditioner), ``method`` and ``threads``.
    ``solver``: a backend of :data:`~micromacro.core.solver.PRECONDITIONERS` for the
    ``gap`` reference (``"dense"`` means ``"direct"``), or ``"auto"``
    (:func:`choose_backend`); ``threads`` and ``cache`` as for
    :func:`micromacro.core.solver.condense` (``"sa"`` only). The adjoint starts from
    the forward solution and is solved to :func:`~.general.adjoint_rtol` ``(rtol)``,
    and only when the forward solve converged (else there is no D_e to correct).
    ``overwrite=True`` scales ``system.K_uu`` and ``reference`` in place (two matrices
    less in memory; neither may be used again).
    """
    t0 = time.perf_counter()
    n = system.n_particles
    backend = choose_backend(n) if solver == "auto" else solver
    backend = "direct" if backend == "dense" else backend
    if backend not in PRECONDITIONERS:
        raise InputError(
            f"unknown solver {solver!r}; choose from auto, dense, {', '.join(PRECONDITIONERS)}"
        )
    iterate = METHODS[method or METHOD]
    s, pinned = _pinned_scaling(system.K_uu, fixed, system.volume)
    free = ~pinned
    with _threads_for(backend, threads, n) as count:
        threaded = backend in NUMBA_PRODUCT
        A = _scale(system.K_uu, s, np.where(pinned, 1.0, 0.0), overwrite, threaded)
        Ms = _scale(reference, s, np.where(pinned, 1.0, shift), overwrite, threaded)
        near_null = None
        if backend in ("amg", "sa"):
            near_null = rigid_modes(positions, n) / np.where(s > 0, s, 1.0)[:, None]
            near_null[pinned] = 0.0
        P = PRECONDITIONERS[backend](Ms, near_null=near_null, cache=cache)
        precond = _preconditioner(P, threaded)
        forward = _products(A, threaded, transpose=False)
        t1 = time.perf_counter()
        rx = s[:, None] * np.where(free[:, None], system.K_uE, 0.0)
        ry = s[:, None] * np.where(free[:, None], system.Eu.T, 0.0)
        yx, res_x, its_x, ok_x = iterate(forward, precond, rx, rtol, maxiter, threaded=threaded)
        yy, res_y, its_y, ok_y = np.zeros_like(ry), ry, [0] * 6, [True] * 6
        solved_adjoint = adjoint and all(ok_x)
        if solved_adjoint:
            backward = _products(A, threaded, transpose=True)
            yy, res_y, its_y, ok_y = iterate(
                backward, precond, ry, adjoint_rtol(rtol), maxiter, X0=yx, threaded=threaded
            )
        elif adjoint:
            ok_y = [False] * 6
    if warn and not all(ok_x + ok_y):
        _warn_unconverged(ok_x, ok_y, rtol)
    # scaled DOFs y = X/s (pinned rows 0, decoupled in A): K_Eu X = ryᵀ y_x,
    # Yᵀ(K_uE − K_uu X) = y_yᵀ r_x, so V·D_e = K_EE − K_Eu X − Yᵀ(K_uE − K_uu X)
    yx[pinned] = 0.0
    yy[pinned] = 0.0
    res_x[pinned] = 0.0
    VD = system.K_EE - ry.T @ yx - yy.T @ res_x
    info = {
        "name": "gmres",
        "method": method or METHOD,
        "backend": backend,
        "threads": count,
        "iterations": its_x,
        "adjoint_iterations": its_y,
        "converged": ok_x + ok_y,
        "residuals": _relative(res_x, rx, free),
        "adjoint_residuals": _relative(res_y, ry, free) if solved_adjoint else [],
        "rtol": rtol,
        "adjoint_rtol": adjoint_rtol(rtol) if adjoint else None,
        "pinned_dofs": int(pinned.sum()),
        "t_setup": t1 - t0,
        "t_solve": time.perf_counter() - t1,
    }
    if return_solution:
        info["solution"] = s[:, None] * yx
    return VD / system.volume, info
