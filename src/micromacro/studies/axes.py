"""The model axes of a study: the grading ``psd``, the cross-section ``area`` and the
``link_rule`` (issue 15; :mod:`micromacro.generate.psd`, :mod:`micromacro.core.rules`).

Each is a sweep-level key (or a ``[defaults]`` key), a value or a list of values; a list
is a grid axis like ``rint_ratio``. They are axes, not entries of ``packing = {...}`` or
``homogenize = {...}``, because a study compares them: every value gets its own column
(``psd``, ``area``, ``link_rule`` in ``results.csv``), its own summary rows and, for the
grading, its own packings (the packing key includes it), while one packing serves every
area and link rule (they only change the links built on it).

``psd = "none"`` (the default) means equal spheres. A relative ``sieve:FILE`` is read from
the study file's folder, and the packing key holds the SHA-256 of the table, so an edited
sieve file gives new packings. Defaults (``none``, ``min``, ``paper``) add nothing to the
store keys: a study without these keys keeps the keys it had.

The moment-spring ratios ``kb_kn`` = k_B/k_N and ``kt_ks`` = k_T/k_S (issue 18,
:mod:`micromacro.core.rules`) are numeric axes of the same kind: a number or a list of
distinct numbers ≥ 0, columns of ``results.csv``, in a result key only when non-zero (0,
the default, is the paper's model and keeps existing stores valid).

``network`` (issue 25, :func:`micromacro.core.network.links`) is ``"cutoff"`` (the default:
links within R_int, one point per ``rint_ratio``), ``"voronoi"`` or ``"laguerre"`` (one link
per facet of the periodic tessellation). A tessellation network has no R_int and no area
rule: the grid gives it **one** point per (packing, link rule, k_S/k_N, moments), whatever
the ``rint_ratio`` list, with ``rint_ratio`` empty (NaN) and ``area = "facet"`` in the
tables; a sweep of tessellation networks only may omit ``rint_ratio``. The ``link_rule``
axis may list the facet rules (``facet``, ``oofem-lattice``) next to the sphere rules:
each network takes the rules that fit it, a tessellation ``facet`` when none listed fits.
``cutoff`` adds nothing to the keys.

``min_area`` (a number in [0, 1), default 0: every facet kept) drops the facets of the
tessellation networks below that fraction of the mean facet area (``links(...,
min_area=)``); it is a sweep-level (or ``[defaults]``) scalar, a column of the tables
(0 for the cutoff network), and enters the keys of the tessellation points only when
non-zero.
"""

from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path

import numpy as np

from micromacro.core.checks import MAX_MOMENT_RATIO
from micromacro.core.rules import AREA_RULES, FACET_RULES, LINK_RULES, NETWORKS, RULES
from micromacro.errors import InputError

__all__ = [
    "MONO",
    "DEFAULT_AREA",
    "DEFAULT_LINK_RULE",
    "DEFAULT_NETWORK",
    "DEFAULT_FACET_RULE",
    "FACET_AREA",
    "link_models",
    "check_psd",
    "check_choice",
    "check_ratios",
    "check_min_area",
    "MOMENT_AXES",
    "DEFAULT_MIN_AREA",
    "psd_argument",
    "psd_key",
    "max_radius_and_cell",
]

#: the ``psd`` value of equal spheres
MONO = "none"
DEFAULT_AREA = "min"
DEFAULT_LINK_RULE = "paper"
DEFAULT_NETWORK = "cutoff"
#: the rule of a tessellation network when the link_rule axis lists no facet rule
DEFAULT_FACET_RULE = "facet"
#: the ``area`` recorded for a tessellation network (its links' area is the facet area)
FACET_AREA = "facet"
#: the moment-spring axes and their defaults (no moment springs)
MOMENT_AXES = {"kb_kn": 0.0, "kt_ks": 0.0}
#: facets kept by default: every one (``min_area`` of :func:`micromacro.core.network.links`)
DEFAULT_MIN_AREA = 0.0


def _as_list(v: object) -> object:
    return [v] if isinstance(v, str) else v


def check_choice(v: object, what: str) -> list[str]:
    """``area``, ``link_rule`` or ``network``: a name or a list of distinct names of the
    allowed ones (``link_rule``: the sphere and the facet rules)."""
    allowed = {"area": tuple(AREA_RULES), "network": NETWORKS}.get(what, tuple(RULES))
    values = _as_list(v)
    if not isinstance(values, list) or not values or not all(isinstance(x, str) for x in values):
        raise ValueError(f"{what} must be a name or a list of names of: {', '.join(allowed)}")
    for x in values:
        if x not in allowed:
            raise ValueError(f"unknown {what} {x!r}; allowed: {', '.join(allowed)}")
    if len(set(values)) != len(values):
        raise ValueError(f"{what} values must be distinct")
    return values


def check_ratios(v: object, what: str) -> list[float]:
    """``kb_kn`` or ``kt_ks``: a number or a list of distinct numbers in [0, 1e6]
    (:data:`~micromacro.core.checks.MAX_MOMENT_RATIO`)."""
    values = v if isinstance(v, list) else [v]
    ok = values and all(
        isinstance(x, (int, float)) and not isinstance(x, bool) and 0 <= x <= MAX_MOMENT_RATIO
        for x in values
    )
    if not ok:
        raise ValueError(
            f"{what} must be a finite number >= 0 and <= {MAX_MOMENT_RATIO:g}, "
            f"or a list of them, got {v!r}"
        )
    out = [float(x) for x in values if isinstance(x, (int, float))]
    if len(set(out)) != len(out):
        raise ValueError(f"{what} values must be distinct")
    return out


def check_min_area(v: object) -> float:
    """``min_area``: a number in [0, 1) (ValueError, for the study's validation)."""
    from micromacro.core.tessellation import check_min_area as check

    try:
        return check(v)
    except InputError as err:
        raise ValueError(str(err)) from err


def _parse(spec: str, base: str | os.PathLike | None):
    """:func:`micromacro.generate.psd.parse_psd` with the study's wording (no ``--psd``)."""
    from micromacro.generate.psd import parse_psd

    try:
        return parse_psd(spec, base=base)
    except InputError as err:
        raise ValueError(str(err).replace("--psd ", "psd ")) from err


def check_psd(v: object, base: str | os.PathLike | None) -> list[str]:
    """``psd``: a grading spec or a list of distinct ones (``"none"``: equal spheres)."""
    values = _as_list(v)
    if not isinstance(values, list) or not values or not all(isinstance(x, str) for x in values):
        raise ValueError(
            "psd must be a grading spec such as 'uniform:0.3' (or 'none'), or a list of them"
        )
    out = [x.strip() for x in values]
    for x in out:
        if x.lower() != MONO:
            _parse(x, base)
    if len(set(out)) != len(out):
        raise ValueError("psd values must be distinct")
    return [MONO if x.lower() == MONO else x for x in out]


def _sieve_path(spec: str, base: str | os.PathLike | None) -> Path:
    name = Path(spec.partition(":")[2].strip())
    return name if base is None or name.is_absolute() else Path(base) / name


def psd_argument(spec: str, base: str | os.PathLike | None) -> str | None:
    """What :func:`micromacro.pack` gets as ``psd=``: None for equal spheres, a sieve
    file as an absolute path (workers may run elsewhere), otherwise the spec."""
    if spec == MONO:
        return None
    if spec.partition(":")[0].strip().lower() == "sieve":
        return f"sieve:{_sieve_path(spec, base).resolve()}"
    return spec


def psd_key(spec: str, base: str | os.PathLike | None) -> str | None:
    """The grading's part of the packing key: None for equal spheres (no key change),
    the canonical spec (kind and parameters as numbers), or for ``sieve`` the SHA-256
    of the table's bytes."""
    if spec == MONO:
        return None
    g = _parse(spec, base)
    if g.kind == "sieve":
        digest = hashlib.sha256(_sieve_path(spec, base).read_bytes()).hexdigest()
        return f"sieve:sha256={digest}"
    return f"{g.kind}:" + ",".join(repr(float(p)) for p in g.params)


def max_radius_and_cell(
    spec: str, base: str | os.PathLike | None, n: int, radius: float, phi: float
) -> tuple[float, float]:
    """Largest radius and the cell edge C of ``n`` spheres of the grading at fraction ``phi``
    (for the check 2·f·R_max < C/2 before any work), from the radii of seed 0."""
    if spec == MONO:
        return radius, (4.0 * math.pi * n / (3.0 * phi)) ** (1.0 / 3.0) * radius
    from micromacro.generate.psd import sample_radii

    r = sample_radii(_parse(spec, base), n, 0, radius)
    volume = 4.0 * math.pi * float(np.sum(r**3)) / 3.0
    return float(np.max(r)), (volume / phi) ** (1.0 / 3.0)


def link_models(
    network: tuple[str, ...],
    rint_ratio: tuple[float, ...],
    area: tuple[str, ...],
    link_rule: tuple[str, ...],
) -> list[tuple[str, float | None, str, str]]:
    """The (network, rint_ratio, area, link_rule) combinations of a sweep's grid.

    ``cutoff`` takes every rint_ratio × area × sphere rule; a tessellation network one
    point per facet rule listed (``facet`` when none is), rint_ratio None, area
    :data:`FACET_AREA`. Raises ValueError when a listed rule fits none of the networks.
    """
    sphere = [r for r in link_rule if r in LINK_RULES]
    facet = [r for r in link_rule if r in FACET_RULES] or [DEFAULT_FACET_RULE]
    tessellations = [n for n in network if n != DEFAULT_NETWORK]
    if DEFAULT_NETWORK in network and not sphere:
        raise ValueError(
            f"the cutoff network needs a sphere link_rule ({', '.join(LINK_RULES)}); "
            f"got {', '.join(link_rule)}"
        )
    if not tessellations and set(link_rule) & set(FACET_RULES):
        raise ValueError(
            "link_rule facet and oofem-lattice need a tessellation network "
            "(network = 'voronoi' or 'laguerre')"
        )
    out: list[tuple[str, float | None, str, str]] = []
    if DEFAULT_NETWORK in network:
        out += [(DEFAULT_NETWORK, r, a, lr) for r in rint_ratio for a in area for lr in sphere]
    out += [(n, None, FACET_AREA, lr) for n in tessellations for lr in facet]
    return out
