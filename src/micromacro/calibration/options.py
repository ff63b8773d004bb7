"""Defaults, tolerances and input checks of the calibration (one-line :class:`InputError`)."""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from micromacro.errors import InputError

if TYPE_CHECKING:
    from micromacro.core.packing import Packing

__all__ = [
    "CalibrationWarning",
    "DEFAULT_GRID",
    "DEFAULT_MAP_ALPHAS",
    "XTOL_LN_ALPHA",
    "ALPHA_MAX",
    "MONOTONE_TOL",
    "MIN_STUDY_POINTS",
    "E_RANGE",
    "model_label",
    "check_rint",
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
#: the target E accepted: k_N = E/(E/k_N) and k_S = α·k_N must lie within the stiffness
#: range of ``homogenize`` (:data:`micromacro.core.checks.STIFFNESS_RANGE`, 1e-100 … 1e100),
#: E/k_N being of order 0.1 … 10 and α up to 1e8; 1e-90 … 1e90 leaves that margin. Outside,
#: E = 1e300 failed in the verification after the whole calibration, and without it gave
#: k_N with a std of None (overflow); E = 1e-300 a std of 0 (underflow), 5e-324 k_S = 0
E_RANGE = (1e-90, 1e90)
#: a packing's stored relation is interpolated only if it has at least this many finite
#: α values (0 included), of which at least two are > 0
MIN_STUDY_POINTS = 3


class CalibrationWarning(UserWarning):
    """The numerical relation is not monotonic, or the calibration is otherwise suspect.

    See Also
    --------
    micromacro.calibrate : issues it.

    Examples
    --------
    >>> import warnings
    >>> from micromacro.calibration import CalibrationWarning
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("error", CalibrationWarning)  # make it an error
    ...     issubclass(CalibrationWarning, UserWarning)
    True
    """


def number(name: str, value: object) -> float:
    """``value`` as a finite float, else :class:`InputError` naming ``name``."""
    if isinstance(value, bool):
        raise InputError(f"{name} must be a number, got {value!r}")
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as err:
        raise InputError(f"{name} must be a number, got {value!r}") from err
    if not math.isfinite(x):
        raise InputError(f"{name} must be a finite number, got {value!r}")
    return x


def seed_list(seeds: object, name: str = "seeds", allow_empty: bool = False) -> list[int]:
    """Seeds from a count (0 … count−1) or an iterable of distinct integers."""
    if isinstance(seeds, (int, np.integer)) and not isinstance(seeds, bool):
        if seeds < (0 if allow_empty else 1):
            raise InputError(f"{name} must be {'>= 0' if allow_empty else '>= 1'}, got {seeds}")
        return list(range(int(seeds)))
    try:
        out = [int(s) for s in seeds]  # type: ignore[attr-defined]
    except (TypeError, ValueError) as err:
        raise InputError(
            f"{name} must be a count or a list of integer seeds, got {seeds!r}"
        ) from err
    if not out and not allow_empty:
        raise InputError(f"{name}: give at least one seed")
    if len(set(out)) != len(out):
        raise InputError(f"{name}: repeated seeds {out}")
    return out


def calibration_seeds(seeds: object, seed0: int) -> list[int]:
    """A count gives ``seed0 … seed0 + seeds − 1``; a list is used as it is."""
    if isinstance(seeds, (int, np.integer)):
        return [seed0 + s for s in seed_list(seeds)]
    return seed_list(seeds)


def fresh_seeds(verify_seeds: object, after: Iterable[int]) -> list[int]:
    """Verification seeds: a count gives the seeds following ``max(after)``; or a list."""
    if isinstance(verify_seeds, (int, np.integer)) and not isinstance(verify_seeds, bool):
        if verify_seeds < 0:
            raise InputError(f"verify_seeds must be >= 0, got {verify_seeds}")
        start = max(after) + 1
        return list(range(start, start + int(verify_seeds)))
    return seed_list(verify_seeds, "verify_seeds", allow_empty=True)


def check_n(
    n: object, rint_ratio: float | None, psd: str | None = None, aspect: object = None
) -> int:
    """A particle count ≥ 2 whose cell holds the largest sphere of the grading ``psd``
    (diameter below half the cell at φ ≈ 0.65, from the radii it gives seed 0; with an
    ``aspect``, :func:`~micromacro.generate.options.parse_aspect`, its shortest edge), as
    :func:`micromacro.pack` requires. Any ``rint_ratio`` fits: a cell narrower than
    4·R_int links pairs at several images (:func:`micromacro.links`)."""
    from micromacro.generate.options import shortest_edge

    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise InputError(f"n must be an integer >= 2, got {n!r}")
    if rint_ratio is None or psd is None:
        return int(n)
    from micromacro.generate.psd import sample_radii

    short = shortest_edge(aspect)
    edge = "C" if short == 1.0 else "its shortest edge"
    r = sample_radii(psd, int(n), 0)
    cell = short * (4.0 * math.pi * float(np.sum(r**3)) / (3.0 * 0.65)) ** (1.0 / 3.0)
    if 4.0 * float(r.max()) >= cell:
        raise InputError(
            f"N = {n} is too small for psd {psd!r}: the cell ({edge} ~ {cell:.4g}) needs "
            f"{edge} > 4 R_max = {4.0 * float(r.max()):.4g}"
        )
    return int(n)


def check_model(
    psd: object, area: object, link_rule: object, network: str = "cutoff", min_area: object = 0.0
) -> dict:
    """The grading, the network and the rules, validated before any work (one-line errors
    naming the allowed values): ``{"psd": spec or None, "area", "link_rule", "network",
    "min_area"}``.

    A tessellation ``network`` (``voronoi``, ``laguerre``) takes the facet rules: the
    sphere default ``paper`` becomes ``facet``, and ``area`` is ``"facet"`` (the facet area);
    ``min_area`` (in [0, 1), :func:`micromacro.core.network.links`) drops its facets below
    that fraction of the mean area, and is refused (unless 0) by the cutoff network.
    """
    from micromacro.core.network import check_network
    from micromacro.core.rules import check_network_rule, check_rule
    from micromacro.core.tessellation import check_min_area
    from micromacro.generate.psd import parse_psd

    if psd is not None and not isinstance(psd, str):
        raise InputError(f"psd must be a grading spec such as 'uniform:0.3', got {psd!r}")
    grading = parse_psd(psd.strip() if psd else None)
    network = check_network(str(network))
    facets_kept = check_min_area(min_area)
    if facets_kept and network == "cutoff":
        raise InputError("min_area is for the voronoi and laguerre networks (facet areas)")
    if network != "cutoff":
        rule = check_rule("facet" if link_rule == "paper" else str(link_rule))[0]
        area_rule = "facet"
    else:
        rule, area_rule = check_rule(str(link_rule), str(area))
    check_network_rule(network, rule)
    return {
        "psd": None if grading is None else psd.strip(),  # type: ignore[union-attr]
        "area": area_rule,
        "link_rule": rule,
        "network": network,
        "min_area": facets_kept,
    }


def model_label(network: str, rint_ratio: float | None) -> str:
    """``R_int/R = 1.6`` for a cutoff network, ``the voronoi network`` for a tessellation."""
    return f"R_int/R = {rint_ratio:g}" if network == "cutoff" else f"the {network} network"


def check_rint(network: str, rint_ratio: object) -> float | None:
    """R_int/R of a cutoff network (required, ≥ 1); None for a tessellation (refused)."""
    from micromacro.core.network import check_rint_ratio

    if network == "cutoff":
        if rint_ratio is None:
            raise InputError("the cutoff network needs rint_ratio (R_int/R >= 1)")
        return check_rint_ratio(rint_ratio)  # type: ignore[arg-type]
    if rint_ratio is not None:
        raise InputError(f"the {network} network takes no rint_ratio (links are its facets)")
    return None


def check_targets(E: object, nu: object) -> tuple[float, float]:
    """The target E > 0 and −1 < ν < 1/2, else a one-line error with the model's range."""
    E_, nu_ = number("E", E), number("nu", nu)
    if E_ <= 0:
        raise InputError(
            f"E must be > 0, got {E_:g}: the model gives a positive Young's modulus for any "
            "k_N, k_S >= 0"
        )
    low, high = E_RANGE
    if not low <= E_ <= high:
        raise InputError(
            f"E = {E_:g} is outside {low:g} … {high:g}: give it in another unit (k_N, k_S come "
            "out in the unit of E; homogenize takes stiffnesses within 1e-100 … 1e100)"
        )
    if nu_ <= -1.0:
        raise InputError(
            f"nu = {nu_:g} is out of reach: the model gives -1 < nu (nu -> -1 only in the limit "
            "k_S/k_N -> inf, k_N = 0), up to about 1/4 (large R_int/R) or 0.34 (R_int/R = 1.05)"
        )
    if nu_ >= 0.5:
        raise InputError(
            f"nu = {nu_:g} is out of reach: an isotropic solid has nu < 1/2, and this model at "
            "most about 1/4 (large R_int/R) or 0.34 (R_int/R = 1.05)"
        )
    return E_, nu_


def check_grid(grid: Iterable[object] | None) -> list[float]:
    """The sorted α grid of the on-demand relation (∞ is dropped: ν = −1 there)."""
    values = DEFAULT_GRID if grid is None else grid
    out = sorted({number("grid value", a) for a in values if not _is_inf_float(a)})
    if not out or out[0] < 0:
        raise InputError("grid: give k_S/k_N values >= 0")
    return out


def _is_inf_float(a: object) -> bool:
    return isinstance(a, float) and math.isinf(a)


def packing_options(
    pack_options: dict | None,
    fraction: object,
    psd: str | None,
    source: object,
    aspect: object = None,
) -> dict:
    """The options of the generated packings: ``pack_options``, the packing ``fraction``
    F (None: jammed) and the box ``aspect`` (None: the cube; 1:1:1 is left out, so the
    cube's cache keys stay), checked by
    :class:`~micromacro.generate.options.PackOptions` before any work."""
    from micromacro.generate.options import CUBE, parse_aspect
    from micromacro.generate.options import pack_options as check_pack_options

    options = dict(pack_options or {})
    given = {"fraction": fraction, "aspect": aspect}
    if source is not None:
        for key, value in given.items():
            if value is not None:
                raise InputError(
                    f"{key} = {value!r}: a study source brings its own packings; give no {key}"
                )
    if fraction is not None:
        F = number("fraction", fraction)
        if options.get("fraction", F) != F:
            raise InputError(
                f"fraction = {F:g} and pack_options fraction = {options['fraction']!r}"
            )
        options["fraction"] = F
    if aspect is not None:
        ratios = parse_aspect(aspect)
        options.pop("aspect", None)
        if ratios != CUBE:
            options["aspect"] = list(ratios)
    if fraction is not None or aspect is not None:
        check_pack_options(**(options | {"psd": psd}))
    return options


def given_packings(
    packings: Sequence[Packing | str | os.PathLike] | Packing | str | os.PathLike | None,
    source: object,
    options: dict,
    psd: str | None,
) -> tuple[tuple[Packing, ...], list[str]]:
    """The user's own packings (objects or files, read now) and their names; ``()``, ``[]``
    without them. They exclude a study ``source``, packing options and a ``psd``."""
    from micromacro.core.packing import Packing
    from micromacro.io import read_packing

    if packings is None:
        return (), []
    if source is not None:
        raise InputError("give either packings or a study source, not both")
    if options:
        raise InputError(f"packing options {options}: the given packings are used as they are")
    if psd is not None:
        raise InputError(f"psd {psd!r}: the given packings have their own radii; give no psd")
    if isinstance(packings, (str, os.PathLike, Packing)):
        packings = [packings]
    out, names = [], []
    for i, p in enumerate(packings):
        if isinstance(p, (str, os.PathLike)):
            out.append(read_packing(p))
            names.append(str(p))
        elif isinstance(p, Packing):
            out.append(p)
            names.append(f"packing {i} (N = {p.n})")
        else:
            raise InputError(f"packings: expected Packing objects or files, got {p!r}")
    if not out:
        raise InputError("packings: give at least one packing")
    sizes = sorted({p.n for p in out})
    if len(sizes) > 1:  # the report said "N = " the first's, the mean mixed sizes
        raise InputError(
            f"packings: the given packings have N = {', '.join(map(str, sizes))}; calibrate on "
            "packings of one size (their spread is the scatter from cell to cell at that N; "
            "run one calibration per size to see the size effect)"
        )
    return tuple(out), names
