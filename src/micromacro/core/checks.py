"""The validators of the model's parameters, one copy each (a leaf: it imports nothing of
micromacro but :mod:`micromacro.errors`, so the CLI's parsers, the engines' checks and
every stage of the core can use them without loading NumPy or each other).

:func:`check_stiffnesses` (k_N, k_S), :func:`check_moments` (k_B/k_N, k_T/k_S, at most
:data:`MAX_MOMENT_RATIO`) and, re-exported on first use from
:mod:`micromacro.core.network`, :func:`check_rint_ratio` (R_int/R). Each returns the
validated floats or raises :class:`~micromacro.errors.InputError` with a one-line message.
"""

from __future__ import annotations

import math
import numbers
import sys
from typing import TYPE_CHECKING, Any

from micromacro.errors import InputError

if TYPE_CHECKING:
    import numpy as np

    from micromacro.core.network import check_rint_ratio

__all__ = [
    "as_number",
    "check_stiffnesses",
    "check_moments",
    "check_rint_ratio",
    "MAX_MOMENT_RATIO",
    "STIFFNESS_RANGE",
    "check_solve_options",
    "check_positions",
]

#: largest ``kb_kn`` and ``kt_ks`` accepted (the measurement behind it is in
#: :func:`check_moments`): D_e has reached its locked-rotation value long before, and
#: the solves are still accurate
MAX_MOMENT_RATIO = 1e6


#: the range of the larger link stiffness max(k_N, k_S) (each is at most the upper end):
#: K's entries and the residual norms of the solve are products of it, which overflow
#: above (a traceback at 1e308) and underflow below (the isotropic fit's E = 9KG/(3K + G)
#: was 0 at 1e-200); D_e is linear in (k_N, k_S), so a change of unit brings any
#: stiffnesses into it
STIFFNESS_RANGE = (1e-100, 1e100)


def as_number(value: object, name: str) -> float:
    """``value`` as a float, or InputError: a real number (NumPy's scalars too), not a
    string or a bool, which ``float()`` would take ("1.6" as 1.6, True as 1)."""
    if _is_bool(value) or not isinstance(value, numbers.Real):
        raise InputError(f"{name} must be a number, got {value!r}")
    return float(value)


def check_stiffnesses(kn: float, ks: float) -> tuple[float, float]:
    """Validate k_N, k_S: finite, ≥ 0, not both zero, within :data:`STIFFNESS_RANGE`."""
    kn, ks = as_number(kn, "kn"), as_number(ks, "ks")
    low, high = STIFFNESS_RANGE
    for name, v in (("kn", kn), ("ks", ks)):
        if not math.isfinite(v) or v < 0:
            raise InputError(f"{name} must be a finite number >= 0, got {v}")
        if v > high:
            raise InputError(
                f"{name} must be at most {high:g}, got {v:g}: give the stiffnesses in a "
                "larger unit (D_e and E are in the unit of k_N, k_S)"
            )
    if kn == 0 and ks == 0:
        raise InputError("kn and ks are both zero: at least one link stiffness must be positive")
    if max(kn, ks) < low:
        raise InputError(
            f"the larger of kn, ks must be at least {low:g}, got kn = {kn:g}, ks = {ks:g}: give "
            "the stiffnesses in a smaller unit (D_e and E are in the unit of k_N, k_S)"
        )
    return kn, ks


def _is_bool(value: object) -> bool:
    """True for ``bool`` and NumPy's ``bool_`` (without importing NumPy)."""
    np = sys.modules.get("numpy")
    return isinstance(value, bool) or (np is not None and isinstance(value, np.bool_))


#: the loosest ``rtol`` of a solve: looser ones stop CG before D_e has converged
#: (``examples/random500.txt`` at R_int/R = 1.6, k_S/k_N = 0.2, error of E against a direct
#: solve: at 1e-3 8e-7 / 3e-7 / 5e-5 with ``sa`` / ``amg`` / ``jacobi``; at 1e-2 4e-5 /
#: 4e-5 / 3.7e-3, and ``jacobi``'s D_e above the affine bound; at 0.5 +31 % / +17 % /
#: +183 %)
RTOL_MAX = 1e-3


def check_solve_options(rtol: object, fixed: object, check: object) -> tuple[float, int | None]:
    """Validate the solve options of ``homogenize``: ``rtol`` a number in (0, RTOL_MAX],
    ``fixed`` None or a particle index (an integer >= 0; its upper end is checked against
    the network), ``check`` True or False. Returns (rtol, fixed)."""
    # numbers.Real and Integral cover NumPy's scalars without importing NumPy (a leaf)
    bad = f"rtol must be a number in (0, {RTOL_MAX:g}], got {rtol!r}"
    if _is_bool(rtol) or not isinstance(rtol, numbers.Real):
        raise InputError(bad)
    if not 0.0 < float(rtol) <= RTOL_MAX:
        raise InputError(
            bad + ("" if not float(rtol) > RTOL_MAX else ": a looser tolerance stops the "
                   "solve before D_e has converged (E off by 0.4 % at 1e-2, 180 % at 0.5)")
        )  # fmt: skip
    if fixed is not None and (_is_bool(fixed) or not isinstance(fixed, numbers.Integral)):
        raise InputError(f"fixed must be a particle index (an integer >= 0) or None, got {fixed!r}")
    if not _is_bool(check):
        raise InputError(f"check must be True or False, got {check!r}")
    return float(rtol), None if fixed is None else int(fixed)


def check_positions(positions: object, n: int) -> np.ndarray | None:
    """Validate the ``positions`` option of ``homogenize`` (the AMG near-null space):
    None, or the (n, 3) finite particle centres, returned as a float64 array."""
    import numpy as np

    if positions is None:
        return None
    try:
        x = np.asarray(positions, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(
            f"positions must be the ({n}, 3) particle centres or None, got {positions!r:.60}"
        ) from err
    if x.shape != (n, 3):
        raise InputError(
            f"positions must be the ({n}, 3) particle centres or None, got shape {x.shape}"
        )
    if not np.all(np.isfinite(x)):
        raise InputError("positions must be finite (NaN or inf among the particle centres)")
    return x


def check_moments(kb_kn: float = 0.0, kt_ks: float = 0.0) -> tuple[float, float]:
    """Validate the moment-spring ratios k_B/k_N, k_T/k_S: finite, ≥ 0, ≤ 1e6.

    The upper limit :data:`MAX_MOMENT_RATIO` = 1e6 comes from a
    measurement (N = 300, radii 0.7–1.3, R_int/R = 1.05 and 1.5, k_S/k_N = 0.2, kb_kn or
    kt_ks or both = 1e0 … 1e18): the ``direct`` solve agrees with a ``dense`` one to
    ≤ 3.4e-9 (relative, max |D_ij|) up to 1e6, to 1.5e-7 at 1e7 and 3e-6 at 1e8, and E
    has reached its locked-rotation value to 5 digits from 1e4 on, so nothing is lost
    below the limit. From about 3e14 the solvers' zero-diagonal test
    (:func:`~micromacro.core.solver.pinning.pinned_dofs`) pins translations as well (87
    pinned DOFs instead of 3 on 150 spheres at 3e14, 450 at 1e15) and D_e exceeds the
    affine bound it cannot exceed (E = 1.45 and 6.4 against 0.87). Such a D_e is caught anyway (:data:`micromacro.core.homogenization.BOUND_RTOL`).

    Raises
    ------
    InputError
        If a ratio is not a number, is NaN, negative, infinite or above the limit.
    """
    out = []
    for name, v in (("kb_kn", kb_kn), ("kt_ks", kt_ks)):
        x = as_number(v, name)
        if not math.isfinite(x) or x < 0:
            raise InputError(f"{name} must be a finite number >= 0, got {v!r}")
        if x > MAX_MOMENT_RATIO:
            raise InputError(
                f"{name} must be at most {MAX_MOMENT_RATIO:g} (beyond it the solve loses "
                f"accuracy; rotations are locked from about 1e4), got {x:g}"
            )
        out.append(x)
    return out[0], out[1]


def __getattr__(name: str) -> Any:
    # check_rint_ratio stays in core/network.py (its one definition), named here on first use
    if name == "check_rint_ratio":
        from micromacro.core.network import check_rint_ratio

        return check_rint_ratio
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
