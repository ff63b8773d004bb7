r"""The analytical micro–macro relation of the paper (eq. 16–17), forward and inverse.

For any set of link directions the isotropic projection of the affine stiffness
(eq. 11, computed per link by :func:`micromacro.core.stiffness.affine_stiffness`) is

.. math::

    \nu = \frac{k_N - k_S}{4k_N + k_S}, \qquad
    E = \frac{\sum_l A_l L_l}{3V}\, k_N \frac{2k_N + 3k_S}{4k_N + k_S}
      = \frac{\sum_l A_l L_l}{3V}\, k_N \frac{2 + 3\alpha}{4 + \alpha},

with :math:`\alpha = k_S/k_N`; :math:`\sum_l A_l L_l = A \sum L` for equal spheres
(the paper's form, computed so), per-link cross-sections A_l otherwise. Inverted: :math:`\alpha = (1 - 4\nu)/(1 + \nu)`,
defined for :math:`-1 < \nu \le 1/4`. This module is the one copy of these formulas.

Eq. 16–17 do not cover moment springs on the links (``kb_kn``, ``kt_ks``;
:mod:`micromacro.core.rules`, "Moment springs"): they act on relative rotations, which
the affine field (u = εx, φ = 0) does not have, so they add nothing to the affine
stiffness these formulas project, while they do stiffen D_e (moving it towards the
affine value). Use the computed D_e for models with moment springs.
"""

from __future__ import annotations

import math

import numpy as np

from micromacro.errors import InputError

__all__ = [
    "theory",
    "nu_of_ratio",
    "shape_of_ratio",
    "prefactor",
    "analytic_inverse",
    "area_length",
]


def area_length(area, length) -> float:
    """Σ_l A_l·L_l of eq. (17).

    ``area`` is the common cross-section A (a number) or the per-link areas A_l;
    ``length`` is ΣL (a number) or the per-link lengths L_l. Equal areas give A·ΣL,
    the paper's form (bit-identical); unequal per-link areas need per-link lengths.
    """
    a = np.asarray(area, dtype=np.float64)
    if a.ndim == 0 or (a.size and np.all(a == a.flat[0])):
        return float(a.flat[0] if a.ndim else a) * float(np.sum(length))
    if a.size == 0:
        return 0.0
    lengths = np.asarray(length, dtype=np.float64)
    if lengths.shape != a.shape:
        raise InputError(
            f"per-link areas {a.shape} need the per-link lengths of the same shape, "
            f"got {lengths.shape} (pass net.length, not its sum)"
        )
    return float(np.sum(a * lengths))


def theory(kn: float, ks: float, sum_length, area, volume: float) -> dict:
    """Eq. (16–17): E (in the units of k_N, k_S) and ν; NaN when k_N = k_S = 0.

    ``area``·``sum_length`` is Σ A_l L_l (:func:`area_length`): pass A and ΣL for
    equal areas, or the per-link arrays ``net.area`` and ``net.length``.
    """
    denom = 4.0 * kn + ks
    if denom == 0:
        return {"E": math.nan, "nu": math.nan}
    nu = (kn - ks) / denom
    E = area_length(area, sum_length) / (3.0 * volume) * kn * (2.0 * kn + 3.0 * ks) / denom
    return {"E": E, "nu": nu}


def nu_of_ratio(ks_kn):
    """Eq. (16) as a function of α = k_S/k_N: (1 − α)/(4 + α); −1 at α = ∞, NaN for α < 0
    (no stiffness ratio)."""
    a = np.asarray(ks_kn, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(np.isinf(a), -1.0, (1.0 - a) / (4.0 + a))
        out = np.where(a < 0, np.nan, out)
    return float(out) if out.ndim == 0 else out


def shape_of_ratio(ks_kn):
    """The α-dependence of eq. (17): E/(k_N·prefactor) = (2 + 3α)/(4 + α); 3 at α = ∞,
    NaN for α < 0."""
    a = np.asarray(ks_kn, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(np.isinf(a), 3.0, (2.0 + 3.0 * a) / (4.0 + a))
        out = np.where(a < 0, np.nan, out)
    return float(out) if out.ndim == 0 else out


def prefactor(area, sum_length, volume: float) -> float:
    """Σ A_l L_l/(3V) (A·ΣL/(3V) for equal areas), the geometric factor of eq. (17).

    ``area`` and ``sum_length`` as in :func:`area_length`.
    """
    return area_length(area, sum_length) / (3.0 * volume)


def analytic_inverse(E: float, nu: float, prefactor: float) -> dict:
    """Eq. (16–17) inverted: the k_N, k_S that give a target E and ν.

    Parameters
    ----------
    E, nu : float
        Target Young's modulus and Poisson's ratio.
    prefactor : float
        A·ΣL/(3V) of the packing (see :func:`prefactor`).

    Returns
    -------
    dict
        ``kn``, ``ks``, ``ks_kn``, ``E_kn``, ``prefactor`` and ``note``; outside
        −1 < ν ≤ 1/4 the stiffnesses are ``None`` and ``note`` says why.

    Examples
    --------
    α = (1 − 4ν)/(1 + ν) = 1/6 for ν = 0.2:

    >>> from micromacro.theory import analytic_inverse
    >>> out = analytic_inverse(1.0, 0.2, prefactor=1.0)
    >>> round(out["ks_kn"], 6), round(out["kn"], 6), round(out["E_kn"], 6)
    (0.166667, 1.666667, 0.6)
    >>> analytic_inverse(1.0, 0.3, prefactor=1.0)["note"]
    'eq. 16 gives -1 < nu <= 1/4 only (nu = 0.3)'
    """
    if not (-1.0 < nu <= 0.25):
        return {
            "kn": None,
            "ks": None,
            "ks_kn": None,
            "E_kn": None,
            "prefactor": prefactor,
            "note": f"eq. 16 gives -1 < nu <= 1/4 only (nu = {nu:g})",
        }
    alpha = (1.0 - 4.0 * nu) / (1.0 + nu)
    E_kn = prefactor * (2.0 + 3.0 * alpha) / (4.0 + alpha)
    kn = E / E_kn
    return {
        "kn": kn,
        "ks": alpha * kn,
        "ks_kn": alpha,
        "E_kn": E_kn,
        "prefactor": prefactor,
        "note": "",
    }
