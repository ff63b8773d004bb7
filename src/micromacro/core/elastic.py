"""Elastic constants from the macroscopic stiffness D_e (eq. 11–17, 25–29).

Voigt order xx, yy, zz, yz, zx, xy with engineering shear strains, so that
σ = D_e·E and the strain energy density is ½ Eᵀ D_e E.

* Orthotropic constants from C_e = D_e⁻¹ (eq. 25): E_i = 1/C_ii,
  ν_ij = −C_ji/C_ii (so that ε_j = −ν_ij σ_i/E_i; eq. 25's entries in row 3, columns 1
  and 2, are typos for −ν13/E1 and −ν23/E2), G_23 = 1/C_44, G_31 = 1/C_55,
  G_12 = 1/C_66. The six ν_ij are ordered 12, 13, 21, 23, 31, 32.
* Anisotropy measures (eq. 26–29). Eq. 27 divides by ν_mean; we divide by abs(ν_mean)
  so that the measure stays a non-negative relative deviation when ν < 0. Δ/D is the
  largest abs(D_ij) over the entries that vanish for an isotropic material (normal–shear
  coupling and off-diagonal shear entries), divided by E_mean.
* Directional Young's modulus E(n) = 1/(n⊗n : C_e : n⊗n), the stiffness of a bar of
  the material cut along n (:func:`directional_young`): E_1, E_2, E_3 along the axes, a
  constant for an isotropic material, and its spread over all directions a measure of
  anisotropy that does not depend on how the cell's axes lie.
* Isotropic best fit: projection onto the isotropic basis, K = C_iijj/9,
  G = (C_ijij − C_iijj/3)/10, then E = 9KG/(3K+G), ν = (3K−2G)/(2(3K+G)).
* Theory of eq. (16–17): ν = (k_N − k_S)/(4k_N + k_S),
  E = (Σ A_l L_l/3V)·k_N(2k_N + 3k_S)/(4k_N + k_S); it is the isotropic projection of the
  affine stiffness of eq. (11) for any set of link directions. Moment springs on the links
  (``kb_kn``, ``kt_ks``) are not in it: affine rotations are zero (:mod:`micromacro.theory`).

The limit k_S/k_N → ∞ is k_N = 0: then uniform expansion costs no energy, D_e is
singular along (1,1,1,0,0,0), and the exact limits are E_i = 0, ν_ij = −1, with the
shear moduli from the inverse of D_e on the complement of that direction.
"""

from __future__ import annotations

import math

import numpy as np

from micromacro.conventions import NU_ORDER, VOIGT
from micromacro.theory import theory

__all__ = [
    "orthotropic",
    "anisotropy",
    "directional_young",
    "directional_range",
    "isotropic_fit",
    "theory",
    "VOIGT",
    "NU_ORDER",
]
_NU_IJ = ((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1))
_VOLUMETRIC = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]) / math.sqrt(3.0)


def orthotropic(D: np.ndarray, volumetric_null: bool = False) -> dict:
    """E (3,), nu (6,) and G (3,) from C_e = D_e⁻¹ (eq. 25).

    ``volumetric_null=True`` (k_N = 0) uses the exact limit described in the module
    docstring instead of inverting the singular D_e.
    """
    D = np.asarray(D, dtype=np.float64)
    if volumetric_null:
        v = _VOLUMETRIC[:, None]
        Q = np.linalg.svd(np.eye(6) - v @ v.T)[0][:, :5]  # orthonormal complement of v
        C = Q @ np.linalg.inv(Q.T @ D @ Q) @ Q.T
        E = np.zeros(3)
        nu = -np.ones(6)
    else:
        C = np.linalg.inv(D)
        E = 1.0 / np.diag(C)[:3]
        nu = np.array([-C[j, i] / C[i, i] for i, j in _NU_IJ])
    G = 1.0 / np.diag(C)[3:]
    return {"E": E, "nu": nu, "G": G}


#: a mean Poisson's ratio of at most this size is round-off (ν is dimensionless; at
#: k_S = k_N, ν = 0 by eq. 17): Δν/ν is then undefined (NaN, printed n/a)
NU_ROUNDOFF = 1e-9


def anisotropy(D: np.ndarray, E: np.ndarray, nu: np.ndarray, G: np.ndarray) -> dict:
    """ΔE/E, Δν/ν, ΔG/G and Δ/D of eq. (26–29).

    NaN where a denominator is zero, and Δν/ν where abs(mean ν) ≤ :data:`NU_ROUNDOFF`.
    """
    E_mean, nu_mean = float(np.mean(E)), float(np.mean(nu))

    def rel(dev: float, ref: float, tiny: float = 0.0) -> float:
        return dev / abs(ref) if abs(ref) > tiny else math.nan

    G_ref = E_mean / (2.0 * (1.0 + nu_mean)) if nu_mean != -1.0 else math.nan
    mask = np.ones((6, 6), dtype=bool)
    mask[:3, :3] = False
    mask[np.arange(6), np.arange(6)] = False
    return {
        "dE_E": rel(float(np.max(np.abs(E - E_mean))), E_mean),
        "dnu_nu": rel(float(np.max(np.abs(nu - nu_mean))), nu_mean, NU_ROUNDOFF),
        "dG_G": rel(float(np.max(np.abs(G - G_ref))), G_ref) if math.isfinite(G_ref) else math.nan,
        "Delta_D": rel(float(np.max(np.abs(D[mask]))), E_mean),
    }


def directional_young(D: np.ndarray, n: np.ndarray | list) -> float | np.ndarray:
    r"""Young's modulus along each direction n: the uniaxial stiffness of eq. 25's C_e.

    .. math::

        \frac{1}{E(\mathbf n)} = \mathbf a^\mathsf{T} C_e \mathbf a, \qquad
        \mathbf a = (n_1^2, n_2^2, n_3^2, n_2 n_3, n_3 n_1, n_1 n_2),

    with C_e = D_e⁻¹ in the Voigt order xx, yy, zz, yz, zx, xy and engineering shear:
    a uniaxial stress σ n⊗n has the Voigt stress a, and the strain along n is
    ε : n⊗n = aᵀ ε (engineering shears times n_i n_j once). Along the axes E(e_i) = E_i.

    Parameters
    ----------
    D : (6, 6) array_like
        D_e (any units: E has them).
    n : (3,) or (k, 3) array_like
        Directions; normalised here (a zero vector is an error).

    Returns
    -------
    float or (k,) ndarray
        E(n); 0 where D_e is singular along the uniaxial stress (k_N = 0: every direction).

    Examples
    --------
    >>> import numpy as np
    >>> from micromacro.core.elastic import directional_young
    >>> lam, mu = 1.0, 1.0  # isotropic: E = mu (3 lam + 2 mu) / (lam + mu) = 2.5
    >>> D = np.diag([mu] * 6) + np.pad(lam * np.ones((3, 3)) + mu * np.eye(3), (0, 3))
    >>> directional_young(D, [[1, 0, 0], [1, 1, 1], [0, 3, 4]]).round(12).tolist()
    [2.5, 2.5, 2.5]
    """
    n = np.asarray(n, dtype=np.float64)
    single = n.ndim == 1
    n = np.atleast_2d(n)
    norm = np.linalg.norm(n, axis=1)
    if n.shape[1] != 3 or not np.all(norm > 0):
        raise ValueError("directions must be nonzero 3-vectors")
    n = n / norm[:, None]
    a = np.column_stack([n**2, n[:, 1] * n[:, 2], n[:, 2] * n[:, 0], n[:, 0] * n[:, 1]])
    D = np.asarray(D, dtype=np.float64)
    # the strain of the stress a: D e = a (D_e as it is, also for the non-symmetric D_e of
    # a force-based rule, as eq. 25); no such e where a is not in D's range (k_N = 0)
    e, *_ = np.linalg.lstsq(D, a.T, rcond=1e-12)
    resid = np.linalg.norm(D @ e - a.T, axis=0)
    compliance = np.einsum("ik,ki->i", a, e)
    with np.errstate(divide="ignore"):
        E = np.where(resid > 1e-9 * np.linalg.norm(a, axis=1), 0.0, 1.0 / compliance)
    return float(E[0]) if single else E


#: the axes, face and body diagonals of the cell: the extrema of E(n) of a cubic medium
SYMMETRY_DIRECTIONS = np.array(
    [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 1, 1], [0, 1, -1], [1, 0, 1], [-1, 0, 1]]
    + [[1, 1, 0], [1, -1, 0], [1, 1, 1], [1, 1, -1], [1, -1, 1], [-1, 1, 1]],
    dtype=float,
)


def directional_range(D: np.ndarray, points: int = 2000) -> dict:
    """Least, largest and mean E(n) over the sphere, and the spread (max − min)/mean: an
    anisotropy measure that, unlike eq. 26–29, does not depend on how the cell's axes lie.

    The mean is over ``points`` directions spread evenly (a Fibonacci lattice on a
    hemisphere: E(n) = E(−n)); the least and largest are refined from the best of those
    and of :data:`SYMMETRY_DIRECTIONS` by a shrinking local search (the lattice alone
    missed the axes: E_1 = 0.7854 of a simple cubic lattice, against a largest sampled
    0.7826). NaN spread when E = 0 everywhere (k_N = 0).
    """
    k = np.arange(points) + 0.5
    z = k / points  # uniform in z on (0, 1): equal areas
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    r = np.sqrt(1.0 - z * z)
    n = np.column_stack([r * np.cos(phi), r * np.sin(phi), z])
    E = np.asarray(directional_young(D, n))
    mean = float(E.mean())
    n = np.vstack([n, SYMMETRY_DIRECTIONS / np.linalg.norm(SYMMETRY_DIRECTIONS, axis=1)[:, None]])
    E = np.concatenate([E, np.asarray(directional_young(D, n[points:]))])
    order = np.argsort(E)
    sign = np.repeat([-1.0, 1.0], 4)
    found = _refined_extrema(D, n[np.concatenate([order[:4], order[-4:]])], sign)
    lo, hi = float(found[:4].min()), float(found[4:].max())
    return {
        "min": lo,
        "max": hi,
        "mean": mean,
        "spread": (hi - lo) / mean if mean > 0 else math.nan,
    }


def _refined_extrema(D: np.ndarray, starts: np.ndarray, sign: np.ndarray, rounds: int = 40):
    """sign·E(n) maximised near each unit vector of ``starts`` (``sign`` +1: the largest
    E, −1: the least), all at once: a pattern search on each start's tangent plane, its
    step halved when no neighbour improves. Returns the (k,) values of E reached."""
    grid = [(a, b) for a in (-1, 0, 1) for b in (-1, 0, 1) if a or b]
    offsets = np.array(grid, dtype=float)  # (8, 2)
    n = starts.copy()
    value = sign * np.asarray(directional_young(D, n))
    step = np.full(len(n), 0.05)
    for _ in range(rounds):
        helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        u = np.cross(n, helper)
        u /= np.linalg.norm(u, axis=1)[:, None]
        w = np.cross(n, u)
        trial = n[:, None] + step[:, None, None] * (
            offsets[None, :, :1] * u[:, None] + offsets[None, :, 1:] * w[:, None]
        )
        trial /= np.linalg.norm(trial, axis=2)[..., None]
        values = np.asarray(directional_young(D, trial.reshape(-1, 3))).reshape(len(n), -1)
        values *= sign[:, None]
        pick = values.argmax(axis=1)
        better = values[np.arange(len(n)), pick] > value
        n[better] = trial[better, pick[better]]
        value[better] = values[better, pick[better]]
        step[~better] *= 0.5
    return sign * value


def isotropic_fit(D: np.ndarray) -> dict:
    """Bulk and shear moduli of the isotropic projection of D, and E, ν from them."""
    D = np.asarray(D, dtype=np.float64)
    iijj = float(D[:3, :3].sum())
    ijij = float(np.trace(D[:3, :3]) + 2.0 * np.trace(D[3:, 3:]))
    K = iijj / 9.0
    G = (ijij - iijj / 3.0) / 10.0
    denom = 3.0 * K + G
    E = 9.0 * K * G / denom if denom else math.nan
    nu = (3.0 * K - 2.0 * G) / (2.0 * denom) if denom else math.nan
    return {"E": E, "nu": nu, "K": K, "G": G}
