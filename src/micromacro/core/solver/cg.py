"""Block conjugate gradients: k independent PCG recurrences that share each matrix product."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["Unshifted", "multi_pcg"]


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
        if self.threaded and x.ndim == 2 and x.shape[1] == 6:
            from micromacro.core.solver.kernels import bsr_mm

            xb = np.ascontiguousarray(x).reshape(-1, 6, 6)
            y = xb * -self.shift
            return bsr_mm(self._ptr, self._ind, self.As.data, xb, y, 1.0, y).reshape(x.shape)
        return self.As @ x - self.shift * x


def multi_pcg(
    A: Unshifted, B: np.ndarray, M: spla.LinearOperator, rtol: float, maxiter: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Preconditioned CG for the k columns of B at once (independent recurrences).

    Each column has its own step lengths; the products A·P and M·R act on all columns
    together, so a BSR product streams the matrix once per iteration, not k times.

    Returns
    -------
    X : (n, k) solutions
    iterations : (k,) iterations per column
    converged : (k,) bool, ‖B − A X‖ ≤ 10·rtol·‖B‖ per column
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
