r"""Particle size distributions (grading curves) for polydisperse packings.

A grading is given as a spec string, the same in ``micromacro pack --psd``, TOML studies
and :func:`micromacro.calibrate`:

======================================  ================================================
``uniform:FUZZ``                        radii uniform in R·(1 ± FUZZ), 0 ≤ FUZZ < 1
                                        (YADE's ``rRelFuzz``)
``lognormal:SIGMA``                     log-normal radii, standard deviation SIGMA of ln R
``fuller:DMIN,DMAX[,Q]``                Fuller/Talbot grading by mass, passing
                                        P(d) = (d/DMAX)^Q (Q = 0.5 by default),
                                        truncated at DMIN (no spheres below DMIN)
``sieve:FILE``                          a table of diameters and cumulative passing
                                        fraction **by mass** (YADE's ``psdSizes``,
                                        ``psdCumm``), linear within each bin;
                                        whitespace-, comma-, semicolon- or
                                        tab-separated, one header line allowed
``bidisperse:RATIO,FRACTION_LARGE``     two sizes, d_large/d_small = RATIO, volume
                                        fraction FRACTION_LARGE of the large ones
======================================  ================================================

The relative kinds (uniform, lognormal, bidisperse) are scaled so that the number-mean
radius is the packing's ``radius``; ``fuller`` and ``sieve`` give absolute diameters (in the
units of the cell). Mass and volume fractions are the same thing for spheres of one
density: the passing fraction by mass is

.. math::

    P(d) = \frac{\sum_{d_i \le d} d_i^3}{\sum_i d_i^3}.

Sampling is deterministic from the seed and gives exactly N radii: N stratified
quantiles :math:`u_k = (k + U_k)/N` of the *number* distribution (density
:math:`\propto p(d)/d^3` for a mass density :math:`p = dP/dd`), shuffled, so the realised
distribution follows the requested one to within about 1/N (Kolmogorov–Smirnov distance of
the number distribution). The radii use their own random stream: equal-radius packings
are unchanged by this module.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from micromacro.errors import InputError

__all__ = ["Grading", "parse_psd", "sample_radii", "grading_report", "KINDS"]

#: the spec kinds and their parameters, for error messages
KINDS = {
    "uniform": "uniform:FUZZ (0 <= FUZZ < 1)",
    "lognormal": "lognormal:SIGMA (SIGMA > 0)",
    "fuller": "fuller:DMIN,DMAX[,Q] (0 < DMIN < DMAX, Q > 0, default 0.5)",
    "sieve": "sieve:FILE (diameters and cumulative passing by mass, to 100 %)",
    "bidisperse": "bidisperse:RATIO,FRACTION_LARGE (RATIO >= 1, 0 <= FRACTION_LARGE <= 1)",
}
_STREAM = 0x707364  # "psd": the radii's random stream, apart from the positions' one


@dataclass(frozen=True)
class Grading:
    """A parsed grading: ``kind``, its numeric ``params`` and, for ``sieve``, the table.

    ``sizes`` and ``passing`` hold the mass-passing curve for ``fuller`` and ``sieve``
    (diameters, cumulative fraction from 0 to 1), renormalised to the retained sizes.
    """

    spec: str
    kind: str
    params: tuple[float, ...] = ()
    sizes: np.ndarray = field(default_factory=lambda: np.zeros(0))
    passing: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def absolute(self) -> bool:
        """True when the grading fixes the diameters (``fuller``, ``sieve``)."""
        return self.kind in ("fuller", "sieve")

    def __str__(self) -> str:
        return self.spec


def _numbers(kind: str, text: str, count: tuple[int, int]) -> tuple[float, ...]:
    parts = [p.strip() for p in text.split(",")] if text.strip() else []
    if not count[0] <= len(parts) <= count[1]:
        raise InputError(f"--psd {kind}: expected {KINDS[kind]}, got {kind}:{text}")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError as err:
        raise InputError(f"--psd {kind}: not a number in {text!r}; expected {KINDS[kind]}") from err
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"--psd {kind}: parameters must be finite, got {text!r}")
    return values


def parse_psd(spec: str | Grading | None, base: str | os.PathLike | None = None) -> Grading | None:
    """Parse a grading spec (see the module docstring); ``None`` (or ``"none"``, as study
    files write it) means equal radii.

    ``base`` is the folder a relative ``sieve:FILE`` is read from (default: the working
    directory). Raises :class:`InputError` naming what is wrong and the allowed kinds; an
    empty spec is one (``--psd ""`` from a script whose variable was not set), not equal
    radii.
    """
    if spec is None or isinstance(spec, Grading):
        return spec
    if not isinstance(spec, str):
        raise InputError(f"--psd must be a string such as 'uniform:0.3', got {spec!r}")
    if not spec.strip():
        raise InputError(
            f"--psd is empty ({spec!r}): give a grading such as 'uniform:0.3', or leave "
            "--psd out for equal spheres"
        )
    if spec.strip().lower() == "none":  # a study's psd axis spells equal spheres so
        return None
    kind, _, rest = spec.strip().partition(":")
    kind = kind.strip().lower()
    if kind not in KINDS:
        raise InputError(f"unknown --psd kind {kind!r}; allowed: " + "; ".join(KINDS.values()))
    if kind == "sieve":
        return _sieve(spec.strip(), rest.strip(), base)
    if kind == "uniform":
        (fuzz,) = _numbers(kind, rest, (1, 1))
        if not 0.0 <= fuzz < 1.0:
            raise InputError(f"--psd uniform: FUZZ must be in [0, 1), got {fuzz:g}")
        return Grading(spec.strip(), kind, (fuzz,))
    if kind == "lognormal":
        (sigma,) = _numbers(kind, rest, (1, 1))
        if not sigma > 0:
            raise InputError(f"--psd lognormal: SIGMA must be > 0, got {sigma:g}")
        return Grading(spec.strip(), kind, (sigma,))
    if kind == "bidisperse":
        ratio, frac = _numbers(kind, rest, (2, 2))
        if ratio < 1 or not 0 <= frac <= 1:
            raise InputError(f"--psd bidisperse: expected {KINDS[kind]}, got {rest}")
        return Grading(spec.strip(), kind, (ratio, frac))
    return _fuller(spec.strip(), _numbers(kind, rest, (2, 3)))


def _fuller(spec: str, values: tuple[float, ...]) -> Grading:
    dmin, dmax = values[0], values[1]
    q = values[2] if len(values) == 3 else 0.5
    if not 0 < dmin < dmax:
        raise InputError(
            f"--psd fuller: need 0 < DMIN < DMAX, got DMIN = {dmin:g}, DMAX = {dmax:g}"
        )
    if not q > 0:
        raise InputError(f"--psd fuller: Q must be > 0, got {q:g}")
    return Grading(spec, "fuller", (dmin, dmax, q))


def _sieve(spec: str, name: str, base: str | os.PathLike | None) -> Grading:
    if not name:
        raise InputError(f"--psd sieve: expected {KINDS['sieve']}")
    path = Path(name) if base is None or Path(name).is_absolute() else Path(base) / name
    table, lines = _read_sieve_table(path)
    d, p = table[:, 0], table[:, 1]
    if d[0] <= 0 or np.any(np.diff(d) <= 0):
        at = lines[0] if d[0] <= 0 else lines[int(np.argmax(np.diff(d) <= 0)) + 1]
        raise InputError(f"--psd sieve: {path}:{at}: diameters must be positive and increasing")
    if np.any(np.diff(p) < 0) or p[0] < 0:
        at = lines[0] if p[0] < 0 else lines[int(np.argmax(np.diff(p) < 0)) + 1]
        raise InputError(f"--psd sieve: {path}:{at}: the passing fraction must not decrease")
    top = 100.0 if p[-1] > 1.0 + 1e-9 else 1.0
    if abs(p[-1] - top) > 1e-6 * top:
        raise InputError(
            f"--psd sieve: {path}: the passing fraction must reach 100 % (1 or 100) at the "
            f"largest diameter, got {p[-1]:g}"
        )
    p = p / top
    if p[-1] - p[0] <= 0:
        raise InputError(f"--psd sieve: {path}: no mass between the smallest and largest sieve")
    return Grading(spec, "sieve", (), d.copy(), (p - p[0]) / (p[-1] - p[0]))


def _read_sieve_table(path: Path) -> tuple[np.ndarray, list[int]]:
    """The (diameter, passing) rows of a sieve table and their line numbers.

    Columns are separated by commas, semicolons, tabs or whitespace (a spreadsheet's CSV
    or tab export as well as a plain table); ``#`` starts a comment; a UTF-8 BOM, CRLF
    line ends, empty trailing fields and one header line of column names (the first
    line that is not a comment) are accepted. Anything else is an InputError naming
    ``file:line``.
    """
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except FileNotFoundError as err:
        raise InputError(f"--psd sieve: no such file: {path}") from err
    except UnicodeDecodeError as err:
        raise InputError(f"--psd sieve: {path}: not a UTF-8 text table") from err
    except OSError as err:
        raise InputError(f"--psd sieve: {path}: cannot read ({err.strerror or err})") from err
    rows: list[tuple[float, float]] = []
    lines: list[int] = []
    header_allowed = True  # one line of column names, before the first row
    for number, raw in enumerate(text.splitlines(), start=1):
        fields = _sieve_fields(raw)
        if not fields:
            continue
        values = [_number(f) for f in fields]
        if header_allowed and all(v is None for v in values):
            header_allowed = False
            continue
        header_allowed = False
        nums = [v for v in values if v is not None and math.isfinite(v)]
        if len(values) != 2 or len(nums) != 2:
            comma = "," in raw and len(fields) > 2
            hint = " (decimal commas are read with ';' or tab separators only)"
            raise InputError(
                f"--psd sieve: {path}:{number}: expected two numbers 'diameter passing', "
                f"got {raw.strip()!r}" + (hint if comma else "")
            )
        rows.append((nums[0], nums[1]))
        lines.append(number)
    if len(rows) < 2:
        raise InputError(f"--psd sieve: {path}: need >= 2 lines of 'diameter passing'")
    return np.array(rows), lines


def _sieve_fields(line: str) -> list[str]:
    """The fields of one table line: comment dropped, split at tabs, semicolons or commas
    (the first of these the line has) or else at whitespace, quotes around a field and
    trailing empty fields dropped; with tabs or semicolons a decimal comma is read as a
    point (as :mod:`micromacro.io.csv_table` reads them)."""
    body = line.split("#", 1)[0].strip()
    if not body:
        return []
    sep = next((c for c in "\t;," if c in body), None)
    fields = [f.strip().strip("\"'").strip() for f in body.split(sep)]
    if sep in ("\t", ";"):  # a spreadsheet's export in a decimal-comma locale: 0,5;12,5
        fields = [f.replace(",", ".") if "." not in f else f for f in fields]
    while fields and not fields[-1]:
        fields.pop()
    return fields


def _number(field: str) -> float | None:
    """``float(field)``, or None if it is not a number."""
    try:
        return float(field)
    except ValueError:
        return None


# ---------------------------------------------------------------------------
# The number distribution (what is sampled) and the mass-passing curve (what is asked)
# ---------------------------------------------------------------------------


def _lognormal_mu(sigma: float, radius: float) -> float:
    return math.log(radius) - 0.5 * sigma * sigma  # number-mean radius = radius


def _bidisperse_radii(g: Grading, radius: float) -> tuple[float, float, float]:
    """Small and large radius and the number fraction of large ones (number mean = radius)."""
    ratio, frac = g.params
    big = frac / ratio**3
    x_large = big / (big + (1.0 - frac)) if big + (1.0 - frac) > 0 else 1.0
    small = radius / (1.0 - x_large + x_large * ratio)
    return small, small * ratio, x_large


def _table_quantile(g: Grading, u: np.ndarray) -> np.ndarray:
    """Radii at number quantiles u for a mass-passing table linear within bins (sieve)."""
    d0, d1 = g.sizes[:-1], g.sizes[1:]
    dens = np.diff(g.passing) / (d1 - d0)  # mass density, constant within a bin
    inv0, inv1 = d0**-2.0, d1**-2.0
    weight = dens * (inv0 - inv1)  # number weight of each bin (∝ ∫ p(d)/d³)
    cum = np.concatenate([[0.0], np.cumsum(weight)]) / weight.sum()
    k = np.clip(np.searchsorted(cum, u, side="right") - 1, 0, len(d0) - 1)
    while np.any(weight[k] == 0):  # an empty bin owns no quantile: move to the next
        k = np.where(weight[k] == 0, k + 1, k)
    t = (u - cum[k]) / (cum[k + 1] - cum[k])
    return 0.5 * (inv0[k] - np.clip(t, 0, 1) * (inv0[k] - inv1[k])) ** -0.5


def _fuller_quantile(g: Grading, u: np.ndarray) -> np.ndarray:
    dmin, dmax, q = g.params
    e = q - 3.0  # number density ∝ d^(Q-4) = d^(e-1)
    if abs(e) < 1e-12:
        return 0.5 * dmin * (dmax / dmin) ** u
    return 0.5 * (dmin**e + u * (dmax**e - dmin**e)) ** (1.0 / e)


def _number_quantile(g: Grading, u: np.ndarray, radius: float) -> np.ndarray:
    """Radii at number quantiles ``u`` in (0, 1) of grading ``g``."""
    from scipy.special import ndtri

    if g.kind == "uniform":
        return radius * (1.0 - g.params[0] + 2.0 * g.params[0] * u)
    if g.kind == "lognormal":
        sigma = g.params[0]
        return np.exp(_lognormal_mu(sigma, radius) + sigma * ndtri(u))
    if g.kind == "bidisperse":
        small, large, x_large = _bidisperse_radii(g, radius)
        return np.where(u < 1.0 - x_large, small, large)
    if g.kind == "fuller":
        return _fuller_quantile(g, u)
    return _table_quantile(g, u)


def mass_passing(g: Grading, r, radius: float = 1.0) -> np.ndarray:
    """Requested cumulative mass (volume) fraction of spheres with radius ≤ ``r``."""
    from scipy.special import ndtr

    r = np.asarray(r, float)
    if g.kind == "uniform":
        lo, hi = radius * (1 - g.params[0]), radius * (1 + g.params[0])
        if hi == lo:
            return (r >= lo).astype(float)
        return np.clip((r**4 - lo**4) / (hi**4 - lo**4), 0.0, 1.0)
    if g.kind == "lognormal":
        sigma = g.params[0]
        with np.errstate(divide="ignore"):
            return ndtr((np.log(r) - _lognormal_mu(sigma, radius) - 3 * sigma**2) / sigma)
    if g.kind == "bidisperse":
        small, large, _ = _bidisperse_radii(g, radius)
        return np.where(r >= large, 1.0, np.where(r >= small, 1.0 - g.params[1], 0.0))
    if g.kind == "fuller":
        dmin, dmax, q = g.params
        d = np.clip(2.0 * r, dmin, dmax)
        return (d**q - dmin**q) / (dmax**q - dmin**q)
    return np.interp(2.0 * r, g.sizes, g.passing, left=0.0, right=1.0)


def sample_radii(
    grading: Grading | str | None, n: int, seed: int, radius: float = 1.0
) -> np.ndarray:
    """Exactly ``n`` radii of the grading, deterministic from ``seed``, in random order.

    ``grading=None`` gives ``n`` equal radii ``radius``. For the relative kinds
    ``radius`` is the number-mean radius; ``fuller`` and ``sieve`` fix the diameters.
    """
    g = parse_psd(grading)
    if g is None:
        return np.full(n, float(radius))
    rng = np.random.default_rng([int(seed), _STREAM])
    u = (np.arange(n) + rng.random(n)) / n  # stratified: one quantile per 1/n
    r = _number_quantile(g, u, float(radius))
    return r[rng.permutation(n)]


# ---------------------------------------------------------------------------
# Requested against realised
# ---------------------------------------------------------------------------

_PERCENTILES = (0.10, 0.50, 0.90)


def _realised_passing(r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unique sorted radii and the empirical mass passing just below and at each."""
    v = np.sort(r)
    values, idx = np.unique(v, return_index=True)
    cum = np.cumsum(v**3) / np.sum(v**3)
    after = np.concatenate([cum[idx[1:] - 1], [1.0]])
    before = np.concatenate([[0.0], cum[idx[1:] - 1]])
    return values, before, after


def _requested_percentiles(g: Grading, r: np.ndarray, radius: float) -> list[float]:
    """Diameters d10, d50, d90 of the requested mass-passing curve."""
    lo, hi = float(r.min()), float(r.max())
    if g.kind == "fuller":
        lo, hi = 0.5 * g.params[0], 0.5 * g.params[1]
    elif g.kind == "sieve":
        lo, hi = 0.5 * g.sizes[0], 0.5 * g.sizes[-1]
    grid = np.geomspace(lo * 0.5, hi * 2.0, 8193)
    passing = mass_passing(g, grid, radius)
    out = []
    for p in _PERCENTILES:
        k = int(np.searchsorted(passing, p, side="left"))
        out.append(2.0 * float(grid[min(k, len(grid) - 1)]))
    return out


def grading_report(grading: Grading | str | None, radii, radius: float = 1.0) -> dict:
    """Sizes of a packing and, for a grading, requested against realised.

    Returns number- and volume-weighted mean radius, the size ratio r_max/r_min and, with
    a grading, the volume-weighted percentiles d10, d50, d90 requested and realised and
    the Kolmogorov–Smirnov distance between the two mass-passing curves.
    """
    r = np.asarray(radii, float)
    out: dict = {
        "psd": str(grading) if grading is not None else None,
        "radius_mean": float(r.mean()),
        "radius_mean_volume": float(np.sum(r**4) / np.sum(r**3)),
        "radius_min": float(r.min()),
        "radius_max": float(r.max()),
        "size_ratio": float(r.max() / r.min()),
    }
    g = parse_psd(grading)
    if g is None:
        return out
    values, before, after = _realised_passing(r)
    below = mass_passing(g, values * (1.0 - 1e-12), radius)
    at = mass_passing(g, values, radius)
    ks = float(max(np.max(np.abs(after - at)), np.max(np.abs(before - below))))
    realised = [
        2.0 * float(values[min(int(np.searchsorted(after, p - 1e-12)), len(values) - 1)])
        for p in _PERCENTILES
    ]
    requested = _requested_percentiles(g, r, radius)
    out.update(
        {"d10_d50_d90_requested": requested, "d10_d50_d90_realised": realised, "ks_mass": ks}
    )
    return out
