"""Dense reference backend: minimum-norm solution by eigen-decomposition (small systems only)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["dense_solve"]


def dense_solve(A: sp.sparray | sp.spmatrix, rhs: np.ndarray) -> np.ndarray:
    """Minimum-norm solution X = A⁺·rhs of the PSD system A X = rhs (eigenvalues > 1e-10·max).

    Parameters
    ----------
    A : (n, n) sparse symmetric PSD matrix (converted to dense)
    rhs : (n, k) right-hand sides

    Returns
    -------
    (n, k) array, the exact pseudo-inverse solution (the reference for the other backends).
    """
    a = A.toarray()
    lam, vec = np.linalg.eigh(a)
    keep = lam > 1e-10 * max(lam.max(), 1e-300)
    return vec[:, keep] @ ((vec[:, keep].T @ rhs) / lam[keep, None])
