"""Direct backend: sparse LU (SciPy SuperLU, symmetric mode) of the shifted matrix as P."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp

if TYPE_CHECKING:
    import scipy.sparse.linalg as spla

__all__ = ["direct_preconditioner"]


def direct_preconditioner(As: sp.bsr_matrix, **_: Any) -> spla.LinearOperator:
    """P = (A + δI)⁻¹ exactly, by SuperLU in symmetric mode (MMD on AᵀA + A ordering).

    Parameters
    ----------
    As : the scaled, shifted matrix A + δI (positive definite)

    Returns
    -------
    LinearOperator applying the LU solve to vectors and blocks of vectors.
    """
    import scipy.sparse.linalg as spla

    csc = As.tocsc()
    lu = spla.splu(
        csc, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
    )
    return spla.LinearOperator(csc.shape, matvec=lu.solve, matmat=lu.solve, dtype=np.float64)
