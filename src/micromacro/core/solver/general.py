r"""Condensation for the force-based link rules, whose K = Tᵀ W B is not symmetric.

.. math::

    V D_e = K_{EE} - K_{Eu} X, \qquad K_{uu} X = K_{uE}.

The system is pinned and scaled as in :func:`micromacro.core.solver.condense` (one particle
supported, zero-diagonal DOFs pinned, diag^(-1/2) on both sides), then solved with
restarted GMRES for each strain component, preconditioned by a V-cycle (or, for small
cells, a sparse LU) of a *symmetric* positive semidefinite reference: the energy-based
``gap`` rule on the same links, which differs from the force-based rules only by the
β-scaling of the shear translation and the torque arms. The adjoint problem
:math:`K_{uu}^T Y = K_{Eu}^T` is solved too and D_e is evaluated as

.. math::

    V D_e = K_{EE} - K_{Eu} X - Y^T K_{uE} + Y^T K_{uu} X,

whose error is second order in the two residuals (the non-symmetric analogue of the
variational evaluation). Right and left null spaces of K_uu differ for these rules
(particles with one or two links); the system stays consistent because the left null
vectors have T y = 0, and D_e does not depend on the null components of X, Y.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import replace
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from micromacro.conventions import VOIGT
from micromacro.core.rule_stiffness import RuleSystem
from micromacro.core.solver import _scaled_bsr
from micromacro.core.solver.pinning import pinned_dofs

__all__ = ["condense_general"]

#: sparse LU of the reference below this many particles, AMG V-cycle above
DIRECT_MAX = 300


def _pinned_scaling(K: sp.bsr_matrix, fixed: int, volume: float) -> tuple[np.ndarray, np.ndarray]:
    """diag^(-1/2) (0 where pinned) and the pinned DOFs (:func:`.pinning.pinned_dofs`)."""
    diag = K.diagonal()
    pinned = pinned_dofs(diag, fixed, volume)
    s = np.where(pinned, 0.0, 1.0 / np.sqrt(np.where(pinned, 1.0, diag)))
    return s, pinned


def _scaled(K: sp.bsr_matrix, s: np.ndarray, pinned: np.ndarray, shift: float) -> sp.bsr_matrix:
    """diag(s)·K·diag(s) + diag(pinned ? 1 : shift), kept in 6×6 BSR form (no CSR copy)."""
    return _scaled_bsr(K, s, np.where(pinned, 1.0, shift))


def _preconditioner(
    ref: sp.bsr_matrix, s: np.ndarray, pinned: np.ndarray, positions: Any, shift: float
) -> spla.LinearOperator:
    """Symmetric preconditioner: LU (small) or AMG (large) of the scaled, shifted reference."""
    Ms = _scaled(ref, s, pinned, shift)
    n = Ms.shape[0] // 6
    if n <= DIRECT_MAX:
        lu = spla.splu(Ms.tocsc())
        return spla.LinearOperator(Ms.shape, matvec=lu.solve, dtype=np.float64)
    from micromacro.core.solver.amg import amg_preconditioner, rigid_modes

    near_null = rigid_modes(positions, n) / np.where(s > 0, s, 1.0)[:, None]
    near_null[pinned] = 0.0
    return amg_preconditioner(Ms, near_null=near_null)


def _gmres_columns(
    A: sp.spmatrix,
    rhs: np.ndarray,
    P: spla.LinearOperator,
    rtol: float,
    maxiter: int,
    x0: np.ndarray | None = None,
) -> tuple[np.ndarray, list[int], list[bool]]:
    """GMRES(40) for each column of ``rhs`` (starting from the columns of ``x0``, if given)."""
    out = np.zeros_like(rhs)
    its, ok = [], []
    for c in range(rhs.shape[1]):
        count = [0]

        def tick(_: Any, count: list[int] = count) -> None:
            count[0] += 1

        b = rhs[:, c]
        if not np.any(b):
            its.append(0)
            ok.append(True)
            continue
        x, info = spla.gmres(
            A,
            b,
            M=P,
            x0=None if x0 is None else x0[:, c],
            rtol=rtol,
            atol=0.0,
            restart=40,
            maxiter=maxiter,
            callback=tick,
            callback_type="pr_norm",
        )
        out[:, c] = x
        its.append(count[0])
        ok.append(info == 0)
    return out, its, ok


def condense_general(
    system: RuleSystem,
    fixed: int,
    reference: sp.bsr_matrix,
    *,
    rtol: float = 1e-8,
    shift: float = 1e-8,
    maxiter: int = 50,
    positions: np.ndarray | None = None,
    warn: bool = True,
    adjoint: bool = True,
    return_solution: bool = False,
) -> tuple[np.ndarray, dict]:
    """D_e (6×6, not symmetrised) of a force-based rule and what the solve did.

    Parameters
    ----------
    system : the assembled :class:`~micromacro.core.rule_stiffness.RuleSystem`
    fixed : the supported particle
    reference : K_uu of the energy-based ``gap`` rule on the same links (preconditioner)
    rtol : GMRES relative residual; maxiter : restarts (of 40 iterations each)
    warn : warn when GMRES does not reach ``rtol`` (the caller may raise instead: the
        record has ``converged`` per solve, the forward ``residuals`` and
        ``adjoint_residuals`` and their targets ``rtol`` and ``adjoint_rtol``; residuals
        are relative in the diagonally scaled norm ‖S(K·X − b)‖/‖S·b‖, S = diag(K_uu)^(-1/2)
        over the free DOFs, whose rows all have the unit of √energy: it does not depend on
        the length unit, where the plain norm adds forces to moments)
    adjoint : solve the adjoint problem too; ``False`` gives V·D_e = K_EE − K_Eu X, first
        order in the residual (for benchmarks). The D_e error is e_Yᵀ K_uu e_X (the product
        of the two solution errors), so the adjoint, started from the forward solution
        (K is nearly symmetric), is solved only to :func:`adjoint_rtol` ``(rtol)`` =
        √rtol (at most 1e-3): the error stays ~rtol^1.5, far below the first-order rtol,
        at a fraction of a second solve.
    return_solution : keep X (6N × 6, unscaled DOFs, pinned DOFs 0) of K_uu X = K_uE in
        the record as ``"solution"`` (the particle DOFs under a strain E are u = −X·E)
    """
    if system.K_Eu is None:  # a symmetric system: K_Eu = K_uEᵀ
        system = replace(system, K_Eu=system.Eu.copy())
    assert system.K_Eu is not None
    t0 = time.perf_counter()
    s, pinned = _pinned_scaling(system.K_uu, fixed, system.volume)
    A = _scaled(system.K_uu, s, pinned, 0.0)
    P = _preconditioner(reference, s, pinned, positions, shift)
    t1 = time.perf_counter()
    free = ~pinned
    rx = s[:, None] * np.where(free[:, None], system.K_uE, 0.0)
    ry = s[:, None] * np.where(free[:, None], system.K_Eu.T, 0.0)
    yx, its_x, ok_x = _gmres_columns(A, rx, P, rtol, maxiter)
    yy, its_y, ok_y = np.zeros_like(ry), [0] * 6, [True] * 6
    if adjoint:
        # K^T is close to K: the forward solution is a good start (measured: ~40 % fewer iterations)
        yy, its_y, ok_y = _gmres_columns(A.T, ry, P, adjoint_rtol(rtol), maxiter, x0=yx)
    if warn and not all(ok_x + ok_y):
        _warn_unconverged(ok_x, ok_y, rtol)
    X, Y = s[:, None] * yx, s[:, None] * yy
    KX = system.K_uu @ X
    VD = system.K_EE - system.K_Eu @ X - Y.T @ system.K_uE + Y.T @ KX
    info = {
        "name": "gmres",
        "iterations": its_x,
        "adjoint_iterations": its_y,
        "converged": ok_x + ok_y,
        "residuals": _relative(s[:, None] * (KX - system.K_uE), rx, free),
        "adjoint_residuals": (
            _relative(s[:, None] * (system.K_uu.T @ Y - system.K_Eu.T), ry, free) if adjoint else []
        ),
        "rtol": rtol,
        "adjoint_rtol": adjoint_rtol(rtol) if adjoint else None,
        "pinned_dofs": int(pinned.sum()),
        "t_setup": t1 - t0,
        "t_solve": time.perf_counter() - t1,
    }
    if return_solution:
        info["solution"] = X
    return VD / system.volume, info


def adjoint_rtol(rtol: float) -> float:
    """Tolerance of the adjoint solve: √rtol, at most 1e-3, never below ``rtol``."""
    return max(rtol, min(1e-3, rtol**0.5))


def _warn_unconverged(ok_x: list[bool], ok_y: list[bool], rtol: float) -> None:
    """RuntimeWarning naming the strain components whose forward or adjoint solve failed."""
    bad = [VOIGT[c] for c in range(len(ok_x)) if not (ok_x[c] and ok_y[c])]
    warnings.warn(
        f"GMRES did not reach rtol {rtol:g} for {', '.join(bad)}; D_e may be inaccurate",
        RuntimeWarning,
        stacklevel=3,
    )


def _relative(residual: np.ndarray, rhs: np.ndarray, free: np.ndarray) -> list[float]:
    """Per column ‖residual‖/‖rhs‖ over the free DOFs (0 for a zero rhs, inf for NaN);
    both scaled by S = diag(K_uu)^(-1/2), so that the ratio has no unit."""
    return _norm_ratio(np.linalg.norm(residual[free], axis=0), np.linalg.norm(rhs[free], axis=0))


def _norm_ratio(res: np.ndarray, scale: np.ndarray) -> list[float]:
    """res/scale per column (0 where scale is 0, inf for NaN)."""
    out = np.where(scale > 0, res / np.where(scale > 0, scale, 1.0), 0.0)
    return np.nan_to_num(out, nan=np.inf).tolist()
