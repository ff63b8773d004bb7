r"""Which DOFs the condensation pins to zero: a supported particle and zero-diagonal DOFs.

A DOF whose diagonal entry of K_uu is zero carries no stiffness (a rattler, the rotations
of a particle whose links have k_S = 0) and is pinned. "Zero" is relative: translation
diagonals have the unit of k_N·ℓ (force per length) and rotation diagonals that of
k_N·ℓ³, so the two kinds are compared in one unit, the rotations divided by ℓ², with
ℓ = (V/N)^{1/3} the mean particle spacing. Then the test does not depend on the length
unit: a packing of radius 1e-7 m is pinned like the same packing of radius 1 (comparing
both kinds against one maximum pinned every rotation below R ≈ 1e-6 and every
translation above R ≈ 1e7).
"""

from __future__ import annotations

import numpy as np

__all__ = ["PIN_RTOL", "pinned_dofs"]

#: a DOF is pinned when its diagonal is at most this fraction of the largest (in one unit)
PIN_RTOL = 1e-14


def pinned_dofs(diag: np.ndarray, fixed: int, volume: float) -> np.ndarray:
    """The DOFs to pin (a boolean mask of the 6N DOFs, (u_x, u_y, u_z, φ_x, φ_y, φ_z) per
    particle).

    Parameters
    ----------
    diag : (6N,) ndarray
        The diagonal of K_uu.
    fixed : int
        The supported particle, whose translations are pinned (-1: none).
    volume : float
        The cell volume V; ℓ = (V/N)^{1/3} converts rotation diagonals to the unit of
        the translation ones.

    Returns
    -------
    (6N,) ndarray of bool
        True where the DOF is pinned: diagonal ≤ :data:`PIN_RTOL` times the largest
        diagonal (rotations scaled by 1/ℓ²), and the translations of ``fixed``.
    """
    n = diag.shape[0] // 6
    pinned = np.zeros(diag.shape[0], dtype=bool)
    if n == 0:
        return pinned
    length2 = (volume / n) ** (2.0 / 3.0) if volume > 0 else 1.0
    d = diag.reshape(n, 6)
    ref = max(float(d[:, :3].max()), float(d[:, 3:].max()) / length2)
    ref = ref if ref > 0 else 1.0
    unit = np.array([1.0, 1.0, 1.0, length2, length2, length2])
    pinned[:] = (d <= PIN_RTOL * ref * unit).ravel()
    if 0 <= fixed < n:
        pinned[6 * fixed : 6 * fixed + 3] = True
    return pinned
