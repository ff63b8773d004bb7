"""Root finding on one relation: the α = k_S/k_N with ν(α) = target.

The relation is scanned on its grid (extended by decades up to :data:`ALPHA_MAX` when it
is computed on demand), checked to decrease monotonically (a :class:`CalibrationWarning`
if not; an error if the target is crossed more than once), and the one bracket is
refined by :func:`scipy.optimize.brentq` in ln α (linearly in α on [0, α₁]).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from micromacro.calibration.options import (
    ALPHA_MAX,
    MONOTONE_TOL,
    XTOL_LN_ALPHA,
    CalibrationWarning,
)
from micromacro.calibration.relations import Relation
from micromacro.errors import InputError

__all__ = ["OutOfReach", "solve_alpha", "out_of_reach_message"]


class OutOfReach(Exception):
    """The target ν is above (``side="above"``) or below the relation's range."""

    def __init__(self, side: str, nu_limit: float, alpha_limit: float) -> None:
        super().__init__(side)
        self.side, self.nu_limit, self.alpha_limit = side, nu_limit, alpha_limit


def solve_alpha(rel: Relation, target: float, xtol: float = XTOL_LN_ALPHA) -> dict:
    """α with ν(α) = ``target`` on one relation.

    Returns
    -------
    dict
        seed, N, packing_fraction, ks_kn (the root), E_kn there, nu_at_root, nu_max
        (ν at the smallest α), bracket, prefactor, evaluations.

    Raises
    ------
    OutOfReach
        The target is outside the relation's range.
    InputError
        The target is crossed more than once (the relation is not monotonic there).
    """
    grid = sorted({float(a) for a in rel.grid if math.isfinite(a)})
    nu0 = rel(grid[0])[0]
    if target > nu0 + 1e-12:  # first thing computed: fail fast
        raise OutOfReach("above", nu0, grid[0])
    if target > nu0:  # above ν(α₀) by at most the 1e-12 accepted: the root is α₀ (k_S = 0)
        lo = hi = alpha = grid[0]
    else:
        nus = _scan(rel, grid, target)
        lo, hi = _bracket(rel, grid, nus, target)
        alpha = _refine(rel, target, lo, hi, xtol)
    # coarse: the bracket spans over half a decade, or (from k_S = 0, where the stored
    # deviation is interpolated linearly) the root lies half a decade below its upper end
    # (stored 0, 0.2, ...: the root 0.0474 came out 0.0500, no warning)
    wide = hi / lo > 10**0.51 if lo > 0 else alpha > 0 and hi / alpha > 10**0.51
    if not rel.can_extend and wide:
        warnings.warn(
            f"the stored relation is coarse around nu = {target:g} (k_S/k_N = {lo:g} … {hi:g} on "
            f"packing seed {rel.seed}): the interpolated answer may be off by a few per cent; "
            "store more k_S/k_N values or compute on demand",
            CalibrationWarning,
            stacklevel=3,
        )
    nu_at, E_kn = rel(alpha)
    return {
        "seed": rel.seed,
        "N": rel.N,
        "packing_fraction": rel.packing_fraction,
        "ks_kn": alpha,
        "E_kn": E_kn,
        "nu_at_root": nu_at,
        "nu_max": nu0,
        "bracket": [lo, hi],
        "prefactor": rel.prefactor,
        "evaluations": rel.evaluations,
    }


def _scan(rel: Relation, grid: list[float], target: float) -> list[float]:
    """ν on the grid (extended in place by decades while above the target); warns on rises."""
    nus = [rel(a)[0] for a in grid]
    if rel.can_extend:
        while nus[-1] > target and grid[-1] < ALPHA_MAX:
            grid.append(grid[-1] * 10.0)
            nus.append(rel(grid[-1])[0])
    rises = [
        (grid[k], grid[k + 1]) for k in range(len(grid) - 1) if nus[k + 1] > nus[k] + MONOTONE_TOL
    ]
    if rises:
        warnings.warn(
            f"ν(k_S/k_N) is not monotonically decreasing on packing seed {rel.seed} "
            f"(rises between k_S/k_N = " + ", ".join(f"{a:g}–{b:g}" for a, b in rises) + ")",
            CalibrationWarning,
            stacklevel=4,
        )
    return nus


def _bracket(
    rel: Relation, grid: list[float], nus: list[float], target: float
) -> tuple[float, float]:
    """The one grid interval where ν − target changes sign."""
    g = np.asarray(nus) - target
    if g[-1] > 0:
        raise OutOfReach("below", nus[-1], grid[-1])
    crossings = [
        k for k in range(len(grid) - 1) if g[k] >= 0 >= g[k + 1] and not (g[k] == 0 and k > 0)
    ]
    if len(crossings) > 1:
        raise InputError(
            f"ν = {target:g} is reached at several k_S/k_N on packing seed {rel.seed} (brackets "
            + ", ".join(f"{grid[k]:g}–{grid[k + 1]:g}" for k in crossings)
            + "): the numerical relation is not monotonic there; use more packings or a larger N"
        )
    k = crossings[0]
    return grid[k], grid[k + 1]


def _refine(rel: Relation, target: float, lo: float, hi: float, xtol: float) -> float:
    """brentq in ln α on [lo, hi] (in α when lo = 0), to ``xtol`` in ln α."""
    from scipy.optimize import brentq

    nu_lo, nu_hi = rel(lo)[0], rel(hi)[0]
    if nu_lo == target:
        return lo
    if nu_hi == target:
        return hi
    rtol = 4 * np.finfo(float).eps
    if lo == 0.0:
        return float(
            brentq(lambda a: rel(a)[0] - target, 0.0, hi, xtol=xtol * hi, rtol=rtol, maxiter=200)
        )
    x = brentq(
        lambda x: rel(math.exp(x))[0] - target,
        math.log(lo),
        math.log(hi),
        xtol=xtol,
        rtol=rtol,
        maxiter=200,
    )
    return math.exp(x)


def out_of_reach_message(
    exc: OutOfReach,
    nu: float,
    rint_ratio: float | None,
    rel: Relation,
    method: str,
    network: str = "cutoff",
) -> str:
    """The one-line error for a target outside a packing's relation, with the reachable range."""
    from micromacro.calibration.options import model_label

    d = _digits(nu, exc.nu_limit)
    where = (
        f"at {model_label(network, rint_ratio)} (packing seed {rel.seed}, N = {rel.N}"
        f"{', ' + method if method else ''})"
    )
    if exc.side == "above":
        zero = (
            "k_S = 0"
            if exc.alpha_limit == 0
            else f"k_S/k_N = {exc.alpha_limit:g}, the smallest stored"
        )
        smaller = (
            "; a smaller R_int/R gives a larger nu (about 0.32-0.34 at R_int/R = 1.05)"
            if rint_ratio is not None and rint_ratio > 1.05
            else ""
        )
        return (
            f"nu = {float(nu)} is out of reach {where}: the largest Poisson ratio the model gives "
            f"is nu({zero}) = {exc.nu_limit:.{d}f}; reachable range -1 < nu <= "
            f"{exc.nu_limit:.{d}f}" + smaller
        )
    hint = (
        "" if rel.can_extend else "; run without a study source to compute larger k_S/k_N on demand"
    )
    return (
        f"nu = {float(nu)} is out of reach {where}: nu(k_S/k_N = {exc.alpha_limit:g}) = "
        f"{exc.nu_limit:.{d}f} is the smallest value {'computed' if rel.can_extend else 'stored'}; "
        f"reachable range {exc.nu_limit:.{d}f} <= nu <= {rel(rel.grid[0])[0]:.4f}" + hint
    )


def _digits(target: float, limit: float) -> int:
    """Decimals that tell the target from the limit apart (4, more when they agree to 4:
    nu = -0.9999999999 against nu(1e8) = -0.99999999 was 'nu = -1 ... -1.0000 <= nu')."""
    d = 4
    while d < 15 and f"{target:.{d}f}" == f"{limit:.{d}f}":
        d += 1
    return d
