"""Calibration: from a material's E and ν (and R_int/R) to the link stiffnesses k_N, k_S.

The paper's dimensional analysis (eq. 9–10) says that, for a large enough dense
packing, E/k_N and ν depend only on α = k_S/k_N and R_int/R. Calibrating a particle
model therefore means inverting that relation:

1. per packing, compute ν(α) and E/k_N(α) on a log-spaced α grid, including the limit
   α = 0 (k_S = 0, where ν is largest); the other limit α → ∞ (k_N = 0) gives ν = −1
   exactly. Check that ν falls monotonically with α (a warning if not; an error if the
   target is crossed more than once, since the answer would be ambiguous);
2. find α with ν(α) = target by a bracketing root finder (:func:`scipy.optimize.brentq`)
   on the *numerical* relation: either computed on demand (``homogenize`` is called
   directly inside the root finder, one link network per packing, reused for every α),
   or interpolated in a stored study (``source=`` a study output folder, see
   :mod:`micromacro.studies`): monotone PCHIP in ln α of the deviation from eq. 16–17,
   which is small and smooth, so a few values per decade suffice;
3. k_N = E / (E/k_N)(α), k_S = α·k_N per packing; the answer is the mean over packings
   and its uncertainty the standard deviation over packings (the scatter of a single
   cell of N particles; ``*_sem`` and ``*_ci95`` give the uncertainty of the mean);
4. **verify** on fresh packings (seeds not used to calibrate): homogenize them with the
   calibrated k_N, k_S and report the achieved E and ν, mean ± std.

The analytical answer, eq. (16) inverted, α = (1 − 4ν)/(1 + ν), and eq. (17) with the
packings' mean A·ΣL/(3V), is reported beside it; it exists only for ν ≤ 1/4.

Defaults (what a researcher usually wants; all can be changed): N = 2000 particles,
5 packings (seeds 0–4) to calibrate, 3 fresh packings (seeds 5–7) to verify, α grid
{0} ∪ {10⁻², 10⁻¹, 1, 10, 10²} (extended by decades up to 10⁸ for ν close to −1).
E and ν are the paper's means of the orthotropic constants (``E_mean``, ``nu_mean``).
The root finder stops when the bracket in ln α is below :data:`XTOL_LN_ALPHA` (1e-6,
i.e. α to a relative 1e-6; ν to ≈ 3·10⁻⁷), far below the scatter between packings.

Packings are generated with :func:`micromacro.compaction.pack` and cached on disk
(default ``$MICROMACRO_CACHE`` or ``~/.cache/micromacro/packings``), keyed by N, seed,
packing options and the version of the packing code.

Every user error (target out of reach, bad numbers, R_int/R outside a study) raises
:class:`~micromacro.errors.InputError` with a one-line message stating the reachable
range. Plotting lives in :mod:`micromacro.calibration_plots` (imported lazily).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from micromacro._version import __version__
from micromacro.core.network import min_particles
from micromacro.errors import InputError
from micromacro.provenance import code_version
from micromacro.util import json_ready, one_blas_thread

__all__ = [
    "Calibration",
    "calibrate",
    "calibration_map",
    "calibration_map_from_study",
    "plot_calibration_map",
    "analytic_inverse",
    "CalibrationWarning",
    "DEFAULT_GRID",
    "DEFAULT_MAP_ALPHAS",
    "XTOL_LN_ALPHA",
    "default_cache_dir",
    "get_packing",
]

#: α grid of the on-demand relation (0 is the limit k_S = 0)
DEFAULT_GRID = (0.0, 1e-2, 1e-1, 1.0, 10.0, 100.0)
#: α values of the calibration map: 0, 17 log-spaced values 10⁻²…10², ∞
DEFAULT_MAP_ALPHAS = (0.0, *np.logspace(-2, 2, 17).tolist(), math.inf)
#: brentq tolerance on ln α (absolute), i.e. relative tolerance on α
XTOL_LN_ALPHA = 1e-6
#: largest α the on-demand bracket search goes to (ν → −1 as α → ∞)
ALPHA_MAX = 1e8
#: ν(α) may rise by this much between grid points before it counts as non-monotonic
MONOTONE_TOL = 1e-6
#: a packing's stored relation is interpolated only if it has at least this many finite
#: α values (0 included), of which at least two are > 0
MIN_STUDY_POINTS = 3


class CalibrationWarning(UserWarning):
    """The numerical relation is not monotonic, or the calibration is otherwise suspect."""


# ---------------------------------------------------------------------------
# Packings (cached)
# ---------------------------------------------------------------------------


def default_cache_dir() -> Path:
    """``$MICROMACRO_CACHE``, else ``$XDG_CACHE_HOME/micromacro/packings`` (``~/.cache/...``)."""
    env = os.environ.get("MICROMACRO_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "micromacro" / "packings"


def _packing_version() -> str:
    return code_version("packing")


def get_packing(
    n: int,
    seed: int,
    cache: str | os.PathLike | bool | None = None,
    pack_options: dict | None = None,
):
    """Jammed packing of ``n`` unit spheres (seed ``seed``), from the cache if stored.

    ``cache``: a folder, None (default folder, :func:`default_cache_dir`) or False (no
    caching). The key hashes N, seed, options and the packing code's version.
    """
    from micromacro.core.packing import read_packing, write_packing
    from micromacro.generate.compaction import pack

    opts = dict(pack_options or {})
    path = None
    if cache is not False:
        folder = default_cache_dir() if cache in (None, True) else Path(cache)
        ver = _packing_version()
        okey = (
            hashlib.sha256(json.dumps(opts, sort_keys=True).encode()).hexdigest()[:8]
            if opts
            else "default"
        )
        path = folder / f"pack-n{int(n)}-seed{int(seed)}-{okey}-{ver}.txt"
        if path.exists():
            try:
                return read_packing(path)
            except InputError:
                pass  # corrupt cache entry: regenerate
    p = pack(int(n), seed=int(seed), progress=False, **opts)
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            write_packing(
                p,
                path,
                header={
                    "seed": int(seed),
                    "packing_version": _packing_version(),
                    "options": json.dumps(opts, sort_keys=True),
                    "packing_fraction": repr(p.packing_fraction),
                },
            )
        except (OSError, InputError) as exc:
            warnings.warn(
                f"cannot cache packing in {path.parent}: {exc}", CalibrationWarning, stacklevel=2
            )
    return p


def _bar(total: int | None, desc: str, progress: bool):
    from tqdm import tqdm

    return tqdm(
        total=total,
        desc=desc,
        file=sys.stderr,
        disable=not progress,
        leave=False,
        dynamic_ncols=True,
    )


# ---------------------------------------------------------------------------
# Numerical relations ν(α), E/k_N(α) of one packing
# ---------------------------------------------------------------------------


class _Relation:
    """ν(α) and E/k_N(α) of one packing; subclasses compute or interpolate."""

    seed: int
    N: int
    packing_fraction: float
    prefactor: float  # A ΣL / (3V): E/k_N of eq. 17 is prefactor·(2+3α)/(4+α)
    grid: tuple[float, ...]
    can_extend: bool = False

    def __init__(self) -> None:
        self.points: dict[float, tuple[float, float]] = {}

    def evaluate(self, alpha: float) -> tuple[float, float]:  # pragma: no cover - abstract
        raise NotImplementedError

    def __call__(self, alpha: float) -> tuple[float, float]:
        alpha = float(alpha)
        if alpha not in self.points:
            self.points[alpha] = self.evaluate(alpha)
        return self.points[alpha]

    @property
    def evaluations(self) -> int:
        return len(self.points)

    def table(self) -> list[dict]:
        return [
            {"seed": self.seed, "N": self.N, "ks_kn": a, "nu": v[0], "E_kn": v[1]}
            for a, v in sorted(self.points.items())
        ]


class _ComputedRelation(_Relation):
    """Homogenize one link network on demand (one network serves every α)."""

    can_extend = True

    def __init__(
        self,
        packing,
        rint_ratio: float,
        seed: int,
        grid: Sequence[float],
        rtol: float,
        solver: str,
        on_eval: Callable[[], None] | None = None,
    ) -> None:
        from micromacro.core.network import links

        super().__init__()
        self.net = links(packing, rint_ratio)
        self.positions = packing.positions
        self.seed, self.N = int(seed), packing.n
        self.packing_fraction = packing.packing_fraction
        self.prefactor = self.net.area * float(self.net.length.sum()) / (3.0 * self.net.volume)
        self.links_per_particle = self.net.count / max(self.net.n_particles, 1)
        self.grid = tuple(grid)
        self.rtol, self.solver, self.on_eval = rtol, solver, on_eval
        self._homogenizer = None

    def homogenize(self, kn: float, ks: float):
        if self._homogenizer is None:
            from micromacro.core.homogenization import Homogenizer

            self._homogenizer = Homogenizer(self.net, positions=self.positions)  # assembles once
        res = self._homogenizer(kn, ks, rtol=self.rtol, solver=self.solver)
        if self.on_eval is not None:
            self.on_eval()
        return res

    def evaluate(self, alpha: float) -> tuple[float, float]:
        if math.isinf(alpha):
            return -1.0, math.nan  # k_N = 0: ν = −1 exactly (K = 0); E/k_N is not defined there
        res = self.homogenize(1.0, alpha)
        return float(res.nu_mean), float(res.E_mean)


def _nu16(a):
    """ν of eq. 16 as a function of α."""
    return (1.0 - a) / (4.0 + a)


def _shape17(a):
    """(2+3α)/(4+α): the α dependence of E/k_N in eq. 17."""
    return (2.0 + 3.0 * a) / (4.0 + a)


class _StudyRelation(_Relation):
    """Interpolate one packing's stored relation.

    What is interpolated is the smooth, small deviation from eq. 16–17:
    δ(α) = ν(α) − ν₁₆(α) and ln[(E/k_N)(α) / ((2+3α)/(4+α))], monotone PCHIP in ln α for
    α > 0 and linear in α between 0 and the smallest stored α > 0. Interpolating ν itself
    over a decade would be off by tens of per cent in α (ν is far from linear in ln α).
    """

    def __init__(
        self, seed: int, N: int, packing_fraction: float, alpha, nu, E_kn, prefactor: float
    ) -> None:
        from scipy.interpolate import PchipInterpolator

        super().__init__()
        self.seed, self.N, self.packing_fraction, self.prefactor = (
            int(seed),
            int(N),
            float(packing_fraction),
            prefactor,
        )
        a = np.asarray(alpha, float)
        order = np.argsort(a)
        a, nu, E_kn = a[order], np.asarray(nu, float)[order], np.asarray(E_kn, float)[order]
        self.data = {float(x): (float(y), float(z)) for x, y, z in zip(a, nu, E_kn)}
        self.has_zero = bool(a[0] == 0.0)
        self._dnu = {float(x): float(y - _nu16(x)) for x, y in zip(a, nu)}
        self._lr = {float(x): float(math.log(z / _shape17(x))) for x, z in zip(a, E_kn)}
        pos = a > 0
        self.a_min, self.a_max = float(a[pos][0]), float(a[pos][-1])
        x = np.log(a[pos])
        self._dnu_i = PchipInterpolator(x, nu[pos] - _nu16(a[pos]), extrapolate=False)
        self._lr_i = PchipInterpolator(x, np.log(E_kn[pos] / _shape17(a[pos])), extrapolate=False)
        self.grid = tuple(float(v) for v in a)
        self.points = dict(self.data)

    def evaluate(self, alpha: float) -> tuple[float, float]:
        if alpha in self.data:
            return self.data[alpha]
        if alpha > self.a_max or alpha < 0 or (alpha < self.a_min and not self.has_zero):
            raise InputError(
                f"k_S/k_N = {alpha:g} is outside the stored relation "
                f"({0 if self.has_zero else self.a_min:g} … {self.a_max:g})"
            )
        if alpha < self.a_min:  # linear in α between 0 and a_min
            t = alpha / self.a_min
            dnu = (1 - t) * self._dnu[0.0] + t * self._dnu[self.a_min]
            lr = (1 - t) * self._lr[0.0] + t * self._lr[self.a_min]
        else:
            x = math.log(alpha)
            dnu, lr = float(self._dnu_i(x)), float(self._lr_i(x))
        return _nu16(alpha) + dnu, _shape17(alpha) * math.exp(lr)

    @property
    def evaluations(self) -> int:
        return 0


# ---------------------------------------------------------------------------
# Root finding on one relation
# ---------------------------------------------------------------------------


class _OutOfReach(Exception):
    def __init__(self, side: str, nu_limit: float, alpha_limit: float) -> None:
        super().__init__(side)
        self.side, self.nu_limit, self.alpha_limit = side, nu_limit, alpha_limit


def _solve_alpha(rel: _Relation, target: float, xtol: float = XTOL_LN_ALPHA) -> dict:
    """α with ν(α) = target on one relation; raises _OutOfReach."""
    from scipy.optimize import brentq

    grid = sorted(set(float(a) for a in rel.grid if math.isfinite(a)))
    nu0 = rel(grid[0])[0]
    if target > nu0 + 1e-12:  # first thing computed: fail fast
        raise _OutOfReach("above", nu0, grid[0])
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
            stacklevel=3,
        )
    g = np.asarray(nus) - target
    if g[-1] > 0:
        raise _OutOfReach("below", nus[-1], grid[-1])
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
    lo, hi = grid[k], grid[k + 1]
    if g[k] == 0:
        alpha = lo
    elif g[k + 1] == 0:
        alpha = hi
    elif lo == 0.0:
        alpha = brentq(
            lambda a: rel(a)[0] - target,
            0.0,
            hi,
            xtol=xtol * hi,
            rtol=4 * np.finfo(float).eps,
            maxiter=200,
        )
    else:
        x = brentq(
            lambda x: rel(math.exp(x))[0] - target,
            math.log(lo),
            math.log(hi),
            xtol=xtol,
            rtol=4 * np.finfo(float).eps,
            maxiter=200,
        )
        alpha = math.exp(x)
    if not rel.can_extend and lo > 0 and hi / lo > 10**0.51:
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


def analytic_inverse(E: float, nu: float, prefactor: float) -> dict:
    """Eq. (16) inverted, α = (1−4ν)/(1+ν), and eq. (17) k_N = E / (prefactor·(2+3α)/(4+α)),
    with ``prefactor`` = A·ΣL/(3V). Defined for −1 < ν ≤ 1/4 (else kn, ks, ks_kn are None)."""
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


# ---------------------------------------------------------------------------
# Result
# ---------------------------------------------------------------------------


def _std(v) -> float:
    v = np.asarray(v, float)
    return float(np.std(v, ddof=1)) if len(v) > 1 else math.nan


def _ci95(v) -> float:
    from scipy import stats

    v = np.asarray(v, float)
    v = v[np.isfinite(v)]
    return (
        float(stats.t.ppf(0.975, len(v) - 1) * np.std(v, ddof=1) / math.sqrt(len(v)))
        if len(v) > 1
        else math.nan
    )


@dataclass(eq=False)
class Calibration:
    """Result of :func:`calibrate`.

    kn, ks, ks_kn : calibrated k_N, k_S (units of E) and α = k_S/k_N: means over packings
        (ks_kn = ks/kn)
    kn_std, ks_std, ks_kn_std : standard deviation over packings (the spread of one cell)
    kn_sem, ks_sem, ks_kn_sem : standard error of the mean (std/√n)
    per_packing : per packing: seed, N, packing_fraction, ks_kn, E_kn, kn, ks, nu_max, …
    verified : E_mean, E_std, nu_mean, nu_std, E_rel_error, nu_error, seeds, per_seed
        (achieved constants on fresh packings; empty values if verify_seeds = 0)
    analytic : kn, ks, ks_kn from eq. 16–17 with the packings' mean A·ΣL/(3V), and the
        relative differences numerical/analytic − 1 (None where ν > 1/4)
    reachable : nu_min, nu_max: the range of ν the relation reaches at this R_int/R
    relation : the relation table used (seed, N, ks_kn, nu, E_kn per evaluated point)
    """

    E: float
    nu: float
    rint_ratio: float
    kn: float
    ks: float
    ks_kn: float
    kn_std: float
    ks_std: float
    ks_kn_std: float
    kn_sem: float
    ks_sem: float
    ks_kn_sem: float
    N: int
    seeds: list[int]
    per_packing: list[dict]
    verified: dict
    analytic: dict
    reachable: dict
    relation: list[dict]
    method: str
    source: str | None = None
    tolerance: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    version: str = __version__

    def relation_frame(self):
        """The relation table as a pandas DataFrame."""
        import pandas as pd

        return pd.DataFrame.from_records(self.relation)

    def to_dict(self) -> dict:
        """JSON-ready dict (non-finite numbers become None)."""
        return json_ready(
            {
                "version": self.version,
                "input": {
                    "E": self.E,
                    "nu": self.nu,
                    "rint_ratio": self.rint_ratio,
                    "N": self.N,
                    "seeds": self.seeds,
                    "method": self.method,
                    "source": self.source,
                },
                "kn": self.kn,
                "ks": self.ks,
                "ks_kn": self.ks_kn,
                "kn_std": self.kn_std,
                "ks_std": self.ks_std,
                "ks_kn_std": self.ks_kn_std,
                "kn_sem": self.kn_sem,
                "ks_sem": self.ks_sem,
                "ks_kn_sem": self.ks_kn_sem,
                "n_packings": len(self.per_packing),
                "per_packing": self.per_packing,
                "verified": self.verified,
                "analytic": self.analytic,
                "reachable": self.reachable,
                "tolerance": self.tolerance,
                "relation": self.relation,
                "timings": self.timings,
            }
        )

    def __repr__(self) -> str:
        return (
            f"Calibration(kn={self.kn:.6g} ± {self.kn_std:.2g}, ks={self.ks:.6g} ± {self.ks_std:.2g}, "
            f"ks_kn={self.ks_kn:.6g}, rint_ratio={self.rint_ratio:g}, N={self.N}, "
            f"packings={len(self.per_packing)})"
        )


# ---------------------------------------------------------------------------
# Input checks
# ---------------------------------------------------------------------------


def _number(name: str, v) -> float:
    if isinstance(v, bool):
        raise InputError(f"{name} must be a number, got {v!r}")
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {v!r}") from None
    if not math.isfinite(x):
        raise InputError(f"{name} must be a finite number, got {v!r}")
    return x


def _seed_list(seeds, name: str = "seeds", allow_empty: bool = False) -> list[int]:
    if isinstance(seeds, (int, np.integer)) and not isinstance(seeds, bool):
        if seeds < (0 if allow_empty else 1):
            raise InputError(f"{name} must be {'>= 0' if allow_empty else '>= 1'}, got {seeds}")
        return list(range(int(seeds)))
    try:
        out = [int(s) for s in seeds]
    except (TypeError, ValueError):
        raise InputError(
            f"{name} must be a count or a list of integer seeds, got {seeds!r}"
        ) from None
    if not out and not allow_empty:
        raise InputError(f"{name}: give at least one seed")
    if len(set(out)) != len(out):
        raise InputError(f"{name}: repeated seeds {out}")
    return out


def _check_targets(E, nu) -> tuple[float, float]:
    E = _number("E", E)
    nu = _number("nu", nu)
    if E <= 0:
        raise InputError(
            f"E must be > 0, got {E:g}: the model gives a positive Young's modulus for any "
            "k_N, k_S >= 0"
        )
    if nu <= -1.0:
        raise InputError(
            f"nu = {nu:g} is out of reach: the model gives -1 < nu (nu -> -1 only in the limit "
            "k_S/k_N -> inf, k_N = 0), up to about 1/4 (large R_int/R) or 0.34 (R_int/R = 1.05)"
        )
    if nu >= 0.5:
        raise InputError(
            f"nu = {nu:g} is out of reach: an isotropic solid has nu < 1/2, and this model at "
            "most about 1/4 (large R_int/R) or 0.34 (R_int/R = 1.05)"
        )
    return E, nu


def _out_of_reach_message(
    exc: _OutOfReach, nu: float, r: float, rel: _Relation, method: str
) -> str:
    where = f"at R_int/R = {r:g} (packing seed {rel.seed}, N = {rel.N}{', ' + method if method else ''})"
    if exc.side == "above":
        zero = (
            "k_S = 0"
            if exc.alpha_limit == 0
            else f"k_S/k_N = {exc.alpha_limit:g}, the smallest stored"
        )
        return (
            f"nu = {nu:g} is out of reach {where}: the largest Poisson ratio the model gives is "
            f"nu({zero}) = {exc.nu_limit:.4f}; reachable range -1 < nu <= {exc.nu_limit:.4f}"
            + (
                "; a smaller R_int/R gives a larger nu (about 0.32-0.34 at R_int/R = 1.05)"
                if r > 1.05
                else ""
            )
        )
    return (
        f"nu = {nu:g} is out of reach {where}: nu(k_S/k_N = {exc.alpha_limit:g}) = {exc.nu_limit:.4f} is "
        f"the smallest value {'computed' if rel.can_extend else 'stored'}; reachable range "
        f"{exc.nu_limit:.4f} <= nu <= {rel(rel.grid[0])[0]:.4f}"
        + (
            ""
            if rel.can_extend
            else "; run without a study source to compute larger k_S/k_N on demand"
        )
    )


# ---------------------------------------------------------------------------
# Study source
# ---------------------------------------------------------------------------


def _read_study(source) -> tuple[Any, Path]:
    import pandas as pd

    path = Path(source)
    csv = path / "results.csv" if path.is_dir() else path
    if not csv.exists():
        raise InputError(
            f"{source}: no results.csv (expected the output folder of 'micromacro study')"
        )
    try:
        df = pd.read_csv(csv)
    except Exception as exc:  # noqa: BLE001 - any parse error is a bad input file
        raise InputError(
            f"{csv}: cannot read ({exc.__class__.__name__}: {exc})".splitlines()[0]
        ) from None
    need = ["N", "seed", "rint_ratio", "ks_kn", "E_mean", "nu_mean"]
    missing = [c for c in need if c not in df]
    if missing:
        raise InputError(f"{csv}: missing column(s) {', '.join(missing)}")
    if "status" in df:
        df = df[df["status"].astype(str) == "ok"]
    df = df.copy()
    df["ks_kn"] = pd.to_numeric(
        df["ks_kn"].replace({"inf": math.inf, "Infinity": math.inf}), errors="coerce"
    )
    df = df[
        np.isfinite(df["E_mean"].astype(float))
        & np.isfinite(df["nu_mean"].astype(float))
        & df["ks_kn"].notna()
    ]
    if not len(df):
        raise InputError(f"{csv}: no successful results")
    return df, csv


def _prefactor_rows(sub) -> np.ndarray:
    """A·ΣL/(3V) per row from theory_prefactor, or from E_theory = pref·(2+3α)/(4+α)."""
    if "theory_prefactor" in sub and sub["theory_prefactor"].notna().all():
        return sub["theory_prefactor"].to_numpy(float)
    if "E_theory" in sub:
        a = sub["ks_kn"].to_numpy(float)
        Et = sub["E_theory"].to_numpy(float)
        with np.errstate(invalid="ignore", divide="ignore"):
            pref = np.where(
                np.isfinite(a), Et * (4.0 + a) / (2.0 + 3.0 * a), math.nan
            )  # k_N = 0: E_theory = 0
        return pref
    return np.full(len(sub), math.nan)


def _sweep_ok(g) -> bool:
    a = g["ks_kn"].to_numpy(float)
    fin = np.isfinite(a)
    return bool(np.sum(fin) >= MIN_STUDY_POINTS and np.sum(fin & (a > 0)) >= 2)


def _study_relations(
    source, rint_ratio: float, n: int | None
) -> tuple[list[_StudyRelation], str, dict]:
    df, csv = _read_study(source)
    rs = np.sort(df["rint_ratio"].astype(float).unique())
    # a R_int/R is usable if it has a k_S/k_N sweep (>= MIN_STUDY_POINTS finite α > 0 per packing)
    usable = sorted(
        {float(r) for (r, _N, _s), g in df.groupby(["rint_ratio", "N", "seed"]) if _sweep_ok(g)}
    )
    if not usable:
        raise InputError(
            f"{csv}: no k_S/k_N sweep (>= {MIN_STUDY_POINTS} finite values, 2 of them > 0, "
            "per packing) to calibrate from"
        )
    thin = [float(x) for x in rs if not any(math.isclose(x, u, rel_tol=1e-9) for u in usable)]
    if any(math.isclose(x, rint_ratio, rel_tol=1e-9) for x in thin):
        raise InputError(
            f"R_int/R = {rint_ratio:g} is in {csv} but without a k_S/k_N sweep (need >= "
            f"{MIN_STUDY_POINTS} finite values, 2 of them > 0, per packing; usable R_int/R: "
            f"{', '.join(f'{r:g}' for r in usable)}); drop --from to compute the relation on demand"
        )
    lo, hi = usable[0], usable[-1]
    if not (lo * (1 - 1e-9) <= rint_ratio <= hi * (1 + 1e-9)):
        raise InputError(
            f"R_int/R = {rint_ratio:g} is outside the range studied in {csv} "
            f"({lo:g} … {hi:g}; studied values {', '.join(f'{r:g}' for r in usable)}); "
            "choose one of them, or drop --from to compute the relation on demand"
        )
    match = [r for r in usable if math.isclose(r, rint_ratio, rel_tol=1e-9)]
    if not match:
        raise InputError(
            f"R_int/R = {rint_ratio:g} was not studied in {csv} (studied values "
            f"{', '.join(f'{r:g}' for r in usable)}; the relation is not interpolated between "
            "R_int/R values): choose one of them, or drop --from to compute it on demand"
        )
    sub = df[np.isclose(df["rint_ratio"].astype(float), match[0], rtol=1e-9)]
    Ns = sorted({int(N_) for (N_, _s), g in sub.groupby(["N", "seed"]) if _sweep_ok(g)})
    if n is not None and n in Ns:
        N = n
    else:
        N = Ns[-1]
        if n is not None:
            warnings.warn(
                f"N = {n} not in the study at R_int/R = {rint_ratio:g}; using N = {N} "
                f"(available: {', '.join(map(str, Ns))})",
                CalibrationWarning,
                stacklevel=3,
            )
    sub = sub[sub["N"].astype(int) == N]
    rels = []
    for seed, g in sub.groupby("seed"):
        g = g.drop_duplicates("ks_kn")
        a = g["ks_kn"].to_numpy(float)
        fin = np.isfinite(a)
        if not _sweep_ok(g):
            continue
        pref = _prefactor_rows(g)
        pref = float(np.nanmean(pref[fin])) if np.any(np.isfinite(pref[fin])) else math.nan
        phi = float(g["packing_fraction"].iloc[0]) if "packing_fraction" in g else math.nan
        rels.append(
            _StudyRelation(
                int(seed),
                N,
                phi,
                a[fin],
                g["nu_mean"].to_numpy(float)[fin],
                g["E_mean"].to_numpy(float)[fin],
                pref,
            )
        )
    seeds_used = sorted(int(s) for s in sub["seed"].unique())
    return rels, str(csv), {"N": N, "all_seeds": seeds_used}


# ---------------------------------------------------------------------------
# calibrate
# ---------------------------------------------------------------------------


def calibrate(
    E: float,
    nu: float,
    rint_ratio: float,
    n: int | None = None,
    seeds=5,
    verify_seeds=3,
    source: str | os.PathLike | None = None,
    *,
    grid: Sequence[float] | None = None,
    seed0: int = 0,
    cache: str | os.PathLike | bool | None = None,
    pack_options: dict | None = None,
    rtol: float = 1e-7,
    solver: str = "auto",
    xtol: float = XTOL_LN_ALPHA,
    progress: bool | None = None,
) -> Calibration:
    """Link stiffnesses k_N, k_S that give Young's modulus ``E`` and Poisson ratio ``nu`` at
    R_int/R = ``rint_ratio``, from the numerical relation, with uncertainty and verification.

    Parameters
    ----------
    E, nu : target macroscopic constants (E in any unit; k_N, k_S come out in the same unit)
    rint_ratio : R_int/R (≥ 1)
    n : particles per packing (default 2000 on demand; with ``source``, the study's N if
        given and present, else the largest N with a k_S/k_N sweep)
    seeds : packings to calibrate on: a count (seeds ``seed0`` … ``seed0+seeds−1``, default 5)
        or a list of seeds; ignored with ``source`` (the study's seeds are used)
    verify_seeds : fresh packings to verify on (a count, default 3: the seeds following the
        calibration seeds, or following the study's largest seed; or a list; 0 skips it)
    source : a study output folder (or its results.csv) to interpolate the relation from,
        instead of computing it
    grid : α values of the on-demand relation (default :data:`DEFAULT_GRID`; 0 is k_S = 0)
    cache : packing cache folder, None (default folder) or False
    pack_options : keyword options of :func:`micromacro.compaction.pack`
    rtol, solver : passed to :func:`micromacro.homogenize`
    xtol : brentq tolerance on ln α (default 1e-6: α to a relative 1e-6)
    progress : tqdm bars on stderr (default: when stderr is a terminal)

    Raises
    ------
    InputError : E ≤ 0, ν ≤ −1, ν ≥ 1/2, ν above ν(k_S = 0) of a packing (the largest value
        the model gives at that R_int/R; the message states the reachable range), R_int/R
        outside the studied range (``source``), N too small for R_int/R, bad seeds.
    """
    t_start = time.perf_counter()
    E, nu = _check_targets(E, nu)
    from micromacro.core.network import check_rint_ratio

    r = check_rint_ratio(rint_ratio)
    xtol = _number("xtol", xtol)
    if progress is None:
        progress = sys.stderr.isatty()
    if grid is None:
        grid = DEFAULT_GRID
    grid = sorted(
        {_number("grid value", a) for a in grid if not (isinstance(a, float) and math.isinf(a))}
    )
    if not grid or grid[0] < 0:
        raise InputError("grid: give k_S/k_N values >= 0")
    method = "study" if source is not None else "on demand"

    if source is not None:
        rels, src, info = _study_relations(source, r, n)
        N = info["N"]
        if not rels:
            raise InputError(f"{src}: no packing has a k_S/k_N sweep at R_int/R = {r:g}, N = {N}")
        cal_seeds = [rel.seed for rel in rels]
        ver = (
            _seed_list(verify_seeds, "verify_seeds", allow_empty=True)
            if not isinstance(verify_seeds, int)
            else list(
                range(max(info["all_seeds"]) + 1, max(info["all_seeds"]) + 1 + int(verify_seeds))
            )
        )
        if isinstance(verify_seeds, int) and verify_seeds < 0:
            raise InputError(f"verify_seeds must be >= 0, got {verify_seeds}")
    else:
        src = None
        N = 2000 if n is None else n
        if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 2:
            raise InputError(f"n must be an integer >= 2, got {N!r}")
        N = int(N)
        need = min_particles(r, 0.65)
        if N < need:
            raise InputError(
                f"N = {N} is too small for R_int/R = {r:g}: the cell needs C > 4 R_int, "
                f"about N >= {need}"
            )
        cal_seeds = (
            [seed0 + s for s in _seed_list(seeds)]
            if isinstance(seeds, (int, np.integer))
            else _seed_list(seeds)
        )
        if isinstance(verify_seeds, (int, np.integer)) and not isinstance(verify_seeds, bool):
            if verify_seeds < 0:
                raise InputError(f"verify_seeds must be >= 0, got {verify_seeds}")
            start = max(cal_seeds) + 1
            ver = list(range(start, start + int(verify_seeds)))
        else:
            ver = _seed_list(verify_seeds, "verify_seeds", allow_empty=True)
        rels = []
    overlap = sorted(set(ver) & set(cal_seeds))
    if overlap:
        raise InputError(
            f"verification seeds {overlap} are also calibration seeds: verify on fresh packings"
        )

    per: list[dict] = []
    used: list[_Relation] = []
    t0 = time.perf_counter()
    with one_blas_thread():
        if source is not None:
            for rel in rels:
                try:
                    per.append(_solve_alpha(rel, nu, xtol))
                except _OutOfReach as exc:
                    raise InputError(
                        _out_of_reach_message(exc, nu, r, rel, f"from {src}")
                    ) from None
                used.append(rel)
        else:
            bar = _bar(len(cal_seeds), f"calibrate R_int/R={r:g} N={N}", progress)
            try:
                for s in cal_seeds:
                    bar.set_postfix_str(f"seed {s}: packing")
                    p = get_packing(N, s, cache, pack_options)
                    bar.set_postfix_str(f"seed {s}: relation")
                    rel = _ComputedRelation(
                        p,
                        r,
                        s,
                        grid,
                        rtol,
                        solver,
                        on_eval=lambda: bar.set_postfix_str(
                            f"seed {s}: {len(rel.points) + 1} solves"
                        ),
                    )
                    try:
                        per.append(_solve_alpha(rel, nu, xtol))
                    except _OutOfReach as exc:
                        raise InputError(_out_of_reach_message(exc, nu, r, rel, "")) from None
                    used.append(rel)
                    bar.update()
            finally:
                bar.close()
    t1 = time.perf_counter()
    for rec in per:
        rec["kn"] = E / rec["E_kn"]
        rec["ks"] = rec["ks_kn"] * rec["kn"]
    kn_i = np.array([p_["kn"] for p_ in per])
    ks_i = np.array([p_["ks"] for p_ in per])
    a_i = np.array([p_["ks_kn"] for p_ in per])
    kn, ks = float(kn_i.mean()), float(ks_i.mean())
    m = len(per)
    sem = (lambda v: _std(v) / math.sqrt(m)) if m > 1 else (lambda v: math.nan)
    pref = float(np.nanmean([rel.prefactor for rel in used])) if used else math.nan
    ana = analytic_inverse(E, nu, pref)
    if ana["kn"] is not None:
        ana["diff"] = {
            "kn": kn / ana["kn"] - 1.0,
            "ks": (ks / ana["ks"] - 1.0) if ana["ks"] else None,
            "ks_kn": (ks / kn) / ana["ks_kn"] - 1.0 if ana["ks_kn"] else None,
        }
    else:
        ana["diff"] = {"kn": None, "ks": None, "ks_kn": None}
    nu_max = float(min(p_["nu_max"] for p_ in per))
    reach = {
        "nu_min": -1.0,
        "nu_max": nu_max,
        "nu_max_mean": float(np.mean([p_["nu_max"] for p_ in per])),
        "nu_max_alpha": float(min(rel.grid[0] for rel in used)),
        "note": "nu_max = nu at the smallest k_S/k_N (k_S = 0 if 0 is on the grid), smallest over packings",
    }
    relation = [row for rel in used for row in rel.table()]

    verified = _verify(E, nu, kn, ks, r, N, ver, cache, pack_options, rtol, solver, progress)
    t2 = time.perf_counter()
    return Calibration(
        E=E,
        nu=nu,
        rint_ratio=r,
        kn=kn,
        ks=ks,
        ks_kn=ks / kn if kn else math.nan,
        kn_std=_std(kn_i),
        ks_std=_std(ks_i),
        ks_kn_std=_std(a_i),
        kn_sem=sem(kn_i),
        ks_sem=sem(ks_i),
        ks_kn_sem=sem(a_i),
        N=N,
        seeds=[int(s) for s in cal_seeds],
        per_packing=per,
        verified=verified,
        analytic=ana,
        reachable=reach,
        relation=relation,
        method=method,
        source=src,
        tolerance={
            "xtol_ln_alpha": xtol,
            "homogenize_rtol": rtol,
            "grid": list(grid),
            "root_finder": "scipy.optimize.brentq"
            + (
                " on the interpolated study (PCHIP in ln alpha of the deviation from eq. 16-17)"
                if source is not None
                else " calling homogenize"
            ),
        },
        timings={"calibrate": t1 - t0, "verify": t2 - t1, "total": t2 - t_start},
    )


def _verify(E, nu, kn, ks, r, N, seeds, cache, pack_options, rtol, solver, progress) -> dict:
    """Homogenize fresh packings with the calibrated k_N, k_S."""
    from micromacro.core.homogenization import homogenize
    from micromacro.core.network import links

    rows = []
    if seeds:
        with one_blas_thread():
            bar = _bar(len(seeds), f"verify N={N}", progress)
            try:
                for s in seeds:
                    p = get_packing(N, s, cache, pack_options)
                    res = homogenize(
                        links(p, r), kn=kn, ks=ks, positions=p.positions, rtol=rtol, solver=solver
                    )
                    rows.append(
                        {
                            "seed": int(s),
                            "N": p.n,
                            "packing_fraction": p.packing_fraction,
                            "E": float(res.E_mean),
                            "nu": float(res.nu_mean),
                            "dE_E": float(res.anisotropy["dE_E"]),
                        }
                    )
                    bar.update()
            finally:
                bar.close()
    Ev = np.array([x["E"] for x in rows])
    nv = np.array([x["nu"] for x in rows])
    E_mean = float(Ev.mean()) if len(rows) else math.nan
    nu_mean = float(nv.mean()) if len(rows) else math.nan
    return {
        "seeds": [int(s) for s in seeds],
        "N": N,
        "E_mean": E_mean,
        "E_std": _std(Ev),
        "nu_mean": nu_mean,
        "nu_std": _std(nv),
        "E_rel_error": E_mean / E - 1.0 if rows else math.nan,
        "nu_error": nu_mean - nu if rows else math.nan,
        "per_seed": rows,
    }


# ---------------------------------------------------------------------------
# Calibration map
# ---------------------------------------------------------------------------


def _summarize_map(raw):
    import pandas as pd

    rows = []
    for (r, a), g in raw.groupby(["rint_ratio", "ks_kn"], sort=True):
        row: dict[str, Any] = {
            "rint_ratio": r,
            "ks_kn": a,
            "N": int(g["N"].iloc[0]),
            "n_packings": len(g),
        }
        for col in ("nu", "E_kn", "E_ks", "kn_E"):
            v = g[col].to_numpy(float)
            fin = v[np.isfinite(v)]
            if len(fin) == 0:
                mean = float(v[0]) if len(v) else math.nan  # all inf or NaN (a limit)
                std = ci = math.nan
            else:
                mean, std, ci = float(fin.mean()), _std(fin), _ci95(fin)
            row[f"{col}_mean"], row[f"{col}_std"], row[f"{col}_ci95"] = mean, std, ci
        pv = (
            raw.loc[raw["rint_ratio"] == r, "prefactor"].to_numpy(float)
            if "prefactor" in raw
            else np.array([])
        )
        pv = pv[np.isfinite(pv)]
        pref = (
            float(pv.mean()) if len(pv) else math.nan
        )  # mean A·ΣL/3V of the packings at this R_int/R
        row["prefactor"] = pref
        if math.isinf(a):
            row["nu_theory"], row["E_kn_theory"] = -1.0, 3.0 * pref  # eq. 17 as k_S/k_N -> inf
        else:
            row["nu_theory"] = (1.0 - a) / (4.0 + a)
            row["E_kn_theory"] = pref * (2.0 + 3.0 * a) / (4.0 + a)
        rows.append(row)
    return pd.DataFrame(rows)


def calibration_map(
    rint_ratios: Iterable[float],
    n: int = 2000,
    seeds=5,
    alphas: Sequence[float] | None = None,
    *,
    seed0: int = 0,
    cache: str | os.PathLike | bool | None = None,
    pack_options: dict | None = None,
    rtol: float = 1e-7,
    solver: str = "auto",
    progress: bool | None = None,
    return_raw: bool = False,
):
    """ν and E/k_N vs k_S/k_N for each R_int/R, with mean, std and 95 % CI over packings.

    Computes, on ``seeds`` packings of ``n`` particles (each packing serves every
    R_int/R; one link network per packing and R_int/R serves every α), ν and E/k_N at
    each α of ``alphas`` (default :data:`DEFAULT_MAP_ALPHAS`: 0, 17 values 10⁻²…10², ∞).
    At α = ∞ (k_N = 0) ν = −1 and E = 0 (the bulk modulus vanishes) in units of k_S
    (column ``E_ks``); E/k_N is not defined there (NaN; it tends to a finite limit,
    3·A·ΣL/3V in eq. 17).

    Returns a DataFrame with a row per (rint_ratio, ks_kn): ``N``, ``n_packings``,
    ``nu_mean/_std/_ci95``, ``E_kn_*`` (E/k_N), ``E_ks_*`` (E/k_S), ``kn_E_*`` (k_N/E),
    ``prefactor`` (mean A·ΣL/3V), ``nu_theory``, ``E_kn_theory`` (eq. 16–17).
    With ``return_raw=True`` also the per-packing table: ``(summary, raw)``.
    """
    import pandas as pd

    rs = sorted({float(x) for x in rint_ratios})
    if not rs:
        raise InputError("give at least one R_int/R")
    from micromacro.core.network import check_rint_ratio

    for r in rs:
        check_rint_ratio(r)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise InputError(f"n must be an integer >= 2, got {n!r}")
    need = min_particles(max(rs), 0.65)
    if n < need:
        raise InputError(
            f"N = {n} is too small for R_int/R = {max(rs):g}: the cell needs C > 4 R_int, "
            f"about N >= {need}"
        )
    cal_seeds = (
        [seed0 + s for s in _seed_list(seeds)]
        if isinstance(seeds, (int, np.integer))
        else _seed_list(seeds)
    )
    al = list(DEFAULT_MAP_ALPHAS if alphas is None else alphas)
    al = sorted(
        {
            math.inf
            if (isinstance(a, str) and a.strip().lower() in ("inf", "infinity"))
            else float(a)
            for a in al
        }
    )
    if not al or al[0] < 0 or any(math.isnan(a) for a in al):
        raise InputError("alphas: give k_S/k_N values >= 0 (inf allowed)")
    if progress is None:
        progress = sys.stderr.isatty()
    recs = []
    with one_blas_thread():
        bar = _bar(len(cal_seeds) * len(rs) * len(al), f"calibration map N={n}", progress)
        try:
            for s in cal_seeds:
                bar.set_postfix_str(f"seed {s}: packing")
                p = get_packing(n, s, cache, pack_options)
                for r in rs:
                    rel = _ComputedRelation(p, r, s, al, rtol, solver)
                    for a in al:
                        bar.set_postfix_str(f"seed {s}, R_int/R {r:g}, k_S/k_N {a:g}")
                        if math.isinf(a):
                            res = rel.homogenize(0.0, 1.0)
                            # k_N = 0: nu = -1, E = 0 (K = 0) in units of k_S; E/k_N undefined
                            nu_, E_kn, E_ks = float(res.nu_mean), math.nan, float(res.E_mean)
                        else:
                            res = rel.homogenize(1.0, a)
                            nu_, E_kn = float(res.nu_mean), float(res.E_mean)
                            E_ks = E_kn / a if a > 0 else math.inf
                        recs.append(
                            {
                                "rint_ratio": r,
                                "N": p.n,
                                "seed": s,
                                "packing_fraction": p.packing_fraction,
                                "ks_kn": a,
                                "nu": nu_,
                                "E_kn": E_kn,
                                "E_ks": E_ks,
                                "kn_E": 1.0 / E_kn if E_kn else math.inf,
                                "prefactor": rel.prefactor,
                                "links_per_particle": rel.links_per_particle,
                                "dE_E": float(res.anisotropy["dE_E"]),
                            }
                        )
                        bar.update()
        finally:
            bar.close()
    raw = pd.DataFrame.from_records(recs)
    summary = _summarize_map(raw)
    _check_map_monotone(summary)
    return (summary, raw) if return_raw else summary


def calibration_map_from_study(
    source,
    rint_ratios: Iterable[float] | None = None,
    n: int | None = None,
    return_raw: bool = False,
):
    """The calibration map of :func:`calibration_map` from a stored study (no computation).

    Uses, for each R_int/R with a k_S/k_N sweep (or those in ``rint_ratios``), the study's
    N ``n`` if present, else its largest N.
    """
    import pandas as pd

    df, csv = _read_study(source)
    recs = []
    avail = sorted(float(x) for x in df["rint_ratio"].unique())
    want = avail if rint_ratios is None else [float(x) for x in rint_ratios]
    for r in want:
        match = [x for x in avail if math.isclose(x, r, rel_tol=1e-9)]
        if not match:
            raise InputError(
                f"R_int/R = {r:g} was not studied in {csv} (studied: {', '.join(f'{x:g}' for x in avail)})"
            )
        sub = df[np.isclose(df["rint_ratio"].astype(float), match[0], rtol=1e-9)]
        counts = sub.groupby("N")["ks_kn"].nunique()
        Ns = sorted(int(k) for k, v in counts.items() if v >= MIN_STUDY_POINTS)
        if not Ns:
            if rint_ratios is None:
                continue
            raise InputError(f"{csv}: no k_S/k_N sweep at R_int/R = {r:g}")
        N = n if n in Ns else Ns[-1]
        sub = sub[sub["N"].astype(int) == N]
        pref = _prefactor_rows(sub)
        units = (
            sub["units"].astype(str).to_numpy() if "units" in sub else np.array(["k_N"] * len(sub))
        )
        for k, (_, row) in enumerate(sub.iterrows()):
            a = float(row["ks_kn"])
            Ev = float(row["E_mean"])
            if math.isinf(a) or units[k] == "k_S":
                E_kn, E_ks = math.nan, Ev
            else:
                E_kn, E_ks = Ev, (Ev / a if a > 0 else math.inf)
            recs.append(
                {
                    "rint_ratio": match[0],
                    "N": N,
                    "seed": int(row["seed"]),
                    "packing_fraction": float(row.get("packing_fraction", math.nan)),
                    "ks_kn": a,
                    "nu": float(row["nu_mean"]),
                    "E_kn": E_kn,
                    "E_ks": E_ks,
                    "kn_E": 1.0 / E_kn if E_kn else math.inf,
                    "prefactor": float(pref[k]),
                    "links_per_particle": float(row.get("links_per_particle", math.nan)),
                    "dE_E": float(row.get("dE_E", math.nan)),
                }
            )
    if not recs:
        raise InputError(f"{csv}: no k_S/k_N sweep to map")
    raw = pd.DataFrame.from_records(recs)
    summary = _summarize_map(raw)
    _check_map_monotone(summary)
    return (summary, raw) if return_raw else summary


def _check_map_monotone(summary) -> None:
    for r, g in summary.groupby("rint_ratio"):
        v = g.sort_values("ks_kn")["nu_mean"].to_numpy(float)
        if np.any(np.diff(v) > MONOTONE_TOL):
            warnings.warn(
                f"mean nu(k_S/k_N) is not monotonically decreasing at R_int/R = {r:g}",
                CalibrationWarning,
                stacklevel=3,
            )


def plot_calibration_map(
    df, out_prefix: str | os.PathLike, formats: Sequence[str] = ("png", "pdf")
) -> list[str]:
    """Figure of a calibration map (see :mod:`micromacro.calibration_plots`); returns the files."""
    from micromacro.plotting.calibration import plot_calibration_map as _plot

    return _plot(df, out_prefix, formats=formats)
