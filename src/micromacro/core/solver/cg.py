"""Block conjugate gradients: k independent PCG recurrences that share each matrix product."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp

if TYPE_CHECKING:
    import scipy.sparse.linalg as spla

__all__ = ["Unshifted", "multi_pcg"]

#: the smallest error of a condensed entry :func:`multi_pcg` aims at, relative to the
#: largest c_j: V·D_e = K_EE − 2XᵀK_uE + XᵀK_uuX cancels to that level in floating point
#: anyway, and rtol² of a tight rtol (1e-24 at 1e-12) is out of reach (CG ran to maxiter)
_ENERGY_FLOOR = 16 * np.finfo(np.float64).eps


class Unshifted:
    """The operator (A + δI) − δI, for a stored shifted matrix ``As`` = A + δI.

    One matrix stays in memory (the shifted one the preconditioner was built for);
    CG applies the unshifted, consistent system with it.
    """

    def __init__(self, As: sp.bsr_matrix | sp.csr_matrix, shift: float, threaded: bool = False):
        self.As, self.shift, self.shape = As, shift, As.shape
        self.threaded = threaded and isinstance(As, sp.bsr_matrix) and As.blocksize == (6, 6)
        if self.threaded:  # the index types of the compiled kernels
            self._ptr = As.indptr.astype(np.int64)
            self._ind = As.indices.astype(np.int32, copy=False)

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        return self.matmul(x)

    def matmul(self, x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """A·x; ``out`` (same shape, C-contiguous) is written and returned by the threaded
        product, to spare a new array of x's size (ignored otherwise)."""
        if self.threaded and x.ndim == 2 and x.shape[1] == 6:
            from micromacro.core.solver.kernels import bsr_mm

            xb = np.ascontiguousarray(x).reshape(-1, 6, 6)
            y = np.empty_like(xb) if out is None else out.reshape(xb.shape)
            bsr_mm(self._ptr, self._ind, self.As.data, xb, 1.0, xb, -self.shift, y)
            return y.reshape(x.shape)
        return self.As @ x - self.shift * x


class _NumpyOps:
    """The vector updates of :func:`multi_pcg` in NumPy."""

    @staticmethod
    def dots(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.einsum("ij,ij->j", u, v)

    @staticmethod
    def update(X: np.ndarray, R: np.ndarray, P: np.ndarray, AP: np.ndarray, alpha) -> np.ndarray:
        X += alpha * P
        R -= alpha * AP
        return np.linalg.norm(R, axis=0) ** 2

    @staticmethod
    def direction(P: np.ndarray, Z: np.ndarray, beta: np.ndarray) -> np.ndarray:
        return Z + beta * P


class _FusedOps:
    """The same updates as fused, threaded Numba passes (:mod:`.kernels`)."""

    def __init__(self) -> None:
        from micromacro.core.solver import kernels

        self.k = kernels

    def dots(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return self.k.column_dots(u, v)

    def update(self, X: np.ndarray, R: np.ndarray, P: np.ndarray, AP: np.ndarray, alpha):
        return self.k.cg_update(X, R, P, AP, np.ascontiguousarray(alpha, dtype=np.float64))

    def direction(self, P: np.ndarray, Z: np.ndarray, beta: np.ndarray) -> np.ndarray:
        self.k.cg_direction(P, Z, np.ascontiguousarray(beta, dtype=np.float64))
        return P


def multi_pcg(
    A: Unshifted,
    B: np.ndarray,
    M: spla.LinearOperator,
    rtol: float,
    maxiter: int,
    check: bool = True,
    energy: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Preconditioned CG for the k columns of B at once (independent recurrences).

    Each column has its own step lengths; the products A·P and M·R act on all columns
    together, so a BSR product streams the matrix once per iteration, not k times.

    With ``energy`` (the k diagonal entries c_j of the matrix that the columns of B
    condense, K_EE for :func:`~micromacro.core.solver.condense`) a column also needs its
    error in the condensed quadratic form to be small before it stops. The condensed
    entry c_j − b_jᵀA⁺b_j is estimated as c_j − Σ α·rᵀz (CG's own energy decrease) and
    its error, rᵀA⁺r, as rᵀz = rᵀMr; a column stops when ‖r‖ ≤ rtol·‖b‖ **and**
    rᵀz ≤ rtol²·max(max_j(c_j − Σ α·rᵀz), rtol·max_j c_j) (the floor keeps a floppy
    network, whose condensed entries vanish, from running to ``maxiter``), or
    rᵀz ≤ 16ε·max_j c_j (:data:`_ENERGY_FLOOR`, the rounding of the variational D_e). The residual
    test alone bounds the error by ‖r‖²/λ_min, which is loose when the condensed entries
    are much smaller than c_j: near-floppy networks (K_EE ≈ 200·V·D_e), and eq. 20's skew
    shear terms (a rigid rotation in the right-hand side that adds to ‖b‖ but not to
    D_e), where it stopped at a relative error of D_e of 4e-7 (``direct``) to 3e-4
    (``sa``, ``amg``) on a marginally rigid 200-particle cell.

    Returns
    -------
    X : (n, k) solutions
    iterations : (k,) iterations per column
    converged : (k,) bool, ‖B − A X‖ ≤ 10·rtol·‖B‖ per column (one more product;
        ``check=False``: the recurrence's own residuals, for a caller that forms B − A X)
    """
    ops = _FusedOps() if getattr(A, "threaded", False) else _NumpyOps()
    bn = np.linalg.norm(B, axis=0)
    X = np.zeros_like(B)  # the first step is then the best one along M·B
    R = B.copy()
    Z = np.asarray(M.matmat(R))
    P = Z.copy()
    rz = ops.dots(R, Z)
    del Z
    its = np.zeros(B.shape[1], dtype=int)
    done = np.linalg.norm(R, axis=0) <= rtol * bn
    gain = np.zeros(B.shape[1])  # Σ α·rᵀz = bᵀX per column (exact CG)
    AP = None
    for _ in range(maxiter):
        if done.all():
            break
        AP = A.matmul(P, out=AP)  # the previous A·P's memory
        pAp = ops.dots(P, AP)
        ok = ~done & (pAp > 0)
        alpha = np.where(ok, rz / np.where(ok, pAp, 1.0), 0.0)
        rr = ops.update(X, R, P, AP, alpha)
        its += ~done
        gain += alpha * rz
        small = np.sqrt(rr) <= rtol * bn
        Z = np.asarray(M.matmat(R))
        rz_new = ops.dots(R, Z)
        if energy is not None:  # the condensed entries' error (see the docstring)
            scale = max(float(np.max(energy - gain)), rtol * float(np.max(energy)))
            small &= rz_new <= max(rtol**2 * scale, _ENERGY_FLOOR * float(np.max(energy)))
        done |= ~ok | small
        beta = np.where(~done & (rz != 0), rz_new / np.where(rz != 0, rz, 1.0), 0.0)
        P = ops.direction(P, Z, beta)
        del Z  # freed before the next V-cycle makes a new one
        rz = rz_new
    if not check:
        return X, its, done
    converged = np.linalg.norm(B - A @ X, axis=0) <= 10 * rtol * np.maximum(bn, 1e-300)
    return X, its, converged | (bn == 0)
