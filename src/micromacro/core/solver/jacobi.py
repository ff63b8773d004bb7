"""Block-Jacobi backend: the inverse of each particle's 6×6 diagonal block as P."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp

if TYPE_CHECKING:
    import scipy.sparse.linalg as spla

__all__ = ["jacobi_preconditioner"]


def jacobi_preconditioner(A: sp.bsr_matrix, **_: Any) -> spla.LinearOperator:
    """Block-Jacobi: inverse of each particle's 6×6 diagonal block (of the shifted matrix).

    Cheapest per iteration; the best choice for large R_int/R, where hundreds of links
    per particle make the system well conditioned and the AMG hierarchy dense.

    Parameters
    ----------
    A : the scaled, shifted BSR matrix A + δI (every diagonal block present)

    Returns
    -------
    LinearOperator applying the block-diagonal inverse.
    """
    import scipy.sparse.linalg as spla

    R = A.blocksize[0]
    nb = A.shape[0] // R
    rows = np.repeat(np.arange(nb), np.diff(A.indptr))
    blocks = A.data[np.flatnonzero(rows == A.indices)]
    inv = np.linalg.inv(blocks)

    def apply(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x)
        shape = x.shape
        y = np.einsum("nij,njk->nik", inv, x.reshape(nb, R, -1))
        return y.reshape(shape)

    return spla.LinearOperator(A.shape, matvec=apply, matmat=apply, dtype=np.float64)
