"""Options of :func:`micromacro.generate.compaction.pack`: one validated model.

:class:`PackOptions` is the single description of what ``pack`` accepts besides N, seed,
radius and the run controls (threads, progress, checkpoint): the protocol, the target
fraction and the protocol's numerical options. The Python API (``pack(...)`` validates
through it), the CLI (``micromacro pack --option key=value``) and study TOML files
(``packing = {...}``) all use it, so an option means the same everywhere and a value that
makes no sense (a non-positive time step, a tolerance that can never be met, a step
budget of zero) is refused before any work starts, with a one-line :class:`InputError`.

This module imports only pydantic: a study can validate its options without loading
Numba.
"""

from __future__ import annotations

import difflib
import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from micromacro.errors import InputError
from micromacro.generate.limits import REACHABLE, REACHABLE_PSD
from micromacro.util import with_value

__all__ = [
    "PackOptions",
    "pack_options",
    "protocol_defaults",
    "check_radius",
    "RADIUS_RANGE",
    "MAX_FRACTION",
    "OVERLAP_TOLERANCE",
    "REACHABLE",
    "REACHABLE_PSD",
    "SKIN_MAX",
    "CUBE",
    "parse_aspect",
    "box_edges",
    "shortest_edge",
]

#: Kepler's bound: no packing of equal spheres is denser than π/√18.
MAX_FRACTION = math.pi / math.sqrt(18.0)
#: largest overlap left in a jammed packing, in units of R (issue 3).
OVERLAP_TOLERANCE = 1e-4
#: largest Verlet skin / R (the adaptation of the skin to the motion stops here)
SKIN_MAX = 1.0

#: options that are not protocol options (they have their own argument or flag)
_NOT_PROTOCOL = ("protocol", "fraction", "psd", "aspect")
#: the cube's edge ratios (the default aspect)
CUBE = (1.0, 1.0, 1.0)
#: largest ratio of the longest to the shortest edge of ``aspect``
MAX_ASPECT = 1e6


def _finite(**kw: Any) -> Any:
    return Field(allow_inf_nan=False, **kw)


class PackOptions(BaseModel):
    """Protocol, target fraction and numerical options of :func:`pack`.

    Every field is checked against its meaning (a value outside its range is an error
    naming the option). Lengths in units of R, forces in k·R. Each parameter is kept as
    the attribute of the same name; the instance is frozen.

    Parameters
    ----------
    protocol : {"jam"}, default "jam"
        FIRE soft-sphere jamming (O'Hern et al. 2003).
    aspect : tuple of 3 float or str, default (1, 1, 1)
        Edge ratios L_x : L_y : L_z of the orthorhombic box (three positive numbers, or
        ``"LX:LY:LZ"``), divided by the smallest (``2:2:4`` is ``1:1:2``); the volume
        follows from N and φ as for the cube, the compaction keeps the ratios. The
        default is a cube.
    fraction : float or None, default None
        None: the jammed packing, φ ≈ 0.643. A number F in
        (0, ``REACHABLE[protocol]``] = (0, 0.645]: the compaction stops at φ = F
        exactly, with zero overlaps (an InputError if it jams before F). With a
        ``psd`` the limit is ``REACHABLE_PSD`` = 0.74 (polydisperse spheres jam higher,
        at a fraction that depends on the grading: the quench says if it jams first).
    psd : str or None, default None
        None (equal spheres) or a grading spec (``uniform:FUZZ``,
        ``lognormal:SIGMA``, ``fuller:DMIN,DMAX[,Q]``, ``sieve:FILE``,
        ``bidisperse:RATIO,FRACTION_LARGE``; :mod:`micromacro.generate.psd`), checked
        by :func:`~micromacro.generate.psd.parse_psd`. Lengths and tolerances are then
        in units of the smallest radius.
    phi_start : float, default 0.70
        Fraction of the random start, above jamming. It moves the
        final φ a little: 0.67 / 0.68 / 0.70 gave 0.6412 / 0.6425 / 0.6436 (N = 3000,
        one seed): a harder initial squeeze leaves a denser jammed state. Below ≈ 0.65
        the start may be unjammed; φ is then raised by 1 % steps until it jams.
    overlap_target : float, default 5e-6
        Mean contact overlap at which the search stops (accepted
        within a factor 3). The final φ lies above the zero-pressure jamming point
        by ≈ 1.5·overlap_target (Δφ ≈ 1e-5, negligible); smaller values cost steps.
    max_overlap : float, default 1e-4
        Overlap tolerance: if the largest overlap exceeds 0.9 of it,
        all radii are shrunk uniformly so that it becomes half the tolerance
        (meta ``radius_shrink``, typically 0; lowers φ by 1.5·shrink/R relative).
    fraction_margin : float, default 1e-6
        Fraction mode: relative diameter inflation during the
        relaxation, so the true spheres keep strictly positive gaps.
    decompress : float, default 0.1
        Each search round aims at this fraction of the current mean
        overlap (gradual unloading; 0.03 or 0.2 needed 1.6–2.6× more FIRE steps).
        Does not move φ measurably.
    skin, skin_jammed : float, default 0.3, 0.15
        Smallest Verlet skins for the first minimisation
        and for the search: each list's skin is adapted to how fast the previous one
        expired (up to SKIN_MAX = 1 R); speed only.
    dt_max : float, default 0.5
        Largest FIRE step in √(m/k), at most 1 (1.0 is already unstable); speed only.
    ftol_rel, ftol_search : float, default 1e-2 each
        FIRE stops when max ‖F‖ is below this
        fraction of the aimed mean overlap (final / search rounds). Looser values
        (0.03–0.1) are faster but leave fewer contacts equilibrated (z 5.85–5.93
        among non-rattlers, more rattlers) and φ ≈ 0.001 lower.
    ftol_start, rms_start : float, default 1e-2 each
        The first minimisation at phi_start stops
        when max ‖F‖ < ftol_start·3e-2 or rms ‖F‖ < rms_start·3e-2 (3e-2: its typical
        overlap). The rms stop (0 turns it off) saved 17 % of the time at N = 3e4
        (3 seeds; ≈ 2.5x fewer steps in that round) and lowers φ by ≈ 7e-4; looser
        max-force stops (0.03, 0.1) saved nothing overall.
    ftol_share : float, default 1e-3
        In the search and final rounds FIRE stops once all but
        floor(ftol_share·N) particles are below that tolerance, and all of them below
        FTOL_CAP = 10 times it (N < 1000: the max criterion). The last particles to
        converge are mostly near-rattlers (1–4 contacts, sliding along floppy
        directions): waiting for them cost 2/3 of all FIRE steps at N = 1e5 (72.7k →
        24.7k steps, seed 1; 83.1k → 25.0k, seed 2), more at larger N, with the same
        φ (0.6433–0.6435), z = 6.00 among non-rattlers; the largest residual left is
        2–9 % of a mean contact force. 0 restores the max criterion; speed only.
    max_steps : int, default 2e6
        FIRE steps per minimisation (>= 1; a minimisation that does not converge
        within them is an InputError: its state cannot tell jammed from unjammed).
    max_rounds : int, default 60
        Rounds of the jamming search.

    Raises
    ------
    pydantic.ValidationError
        A value out of its range or an unknown option (:func:`pack_options` turns it
        into a one-line :class:`InputError`).

    See Also
    --------
    micromacro.pack : takes these options as keywords.

    Examples
    --------
    >>> from micromacro.generate import PackOptions
    >>> opts = PackOptions(fraction=0.6, aspect="1:1:2")
    >>> opts.fraction, opts.aspect, opts.max_rounds
    (0.6, (1.0, 1.0, 2.0), 60)
    >>> PackOptions(fraction=0.7)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    pydantic_core._pydantic_core.ValidationError: 1 validation error for PackOptions
    ...
    """

    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)

    protocol: Literal["jam"] = "jam"
    aspect: tuple[float, float, float] = CUBE
    fraction: float | None = _finite(default=None)
    psd: str | None = None
    #: initial random fraction (must exceed jamming)
    phi_start: float = _finite(default=0.70, gt=0.0, lt=MAX_FRACTION)
    #: target mean contact overlap / R at the end
    overlap_target: float = _finite(default=5e-6, gt=0.0, lt=1e-2)
    #: overlap tolerance / R of the jammed packing
    max_overlap: float = _finite(default=OVERLAP_TOLERANCE, gt=0.0, lt=1e-1)
    #: diameter inflation of the zero-overlap fraction mode
    fraction_margin: float = _finite(default=1e-6, gt=0.0, lt=1e-2)
    #: each search round aims at this factor times the current overlap
    decompress: float = _finite(default=0.1, gt=0.0, lt=1.0)
    #: Verlet skin / R of the first minimisation
    skin: float = _finite(default=0.3, gt=0.0, le=SKIN_MAX)
    #: Verlet skin / R near jamming
    skin_jammed: float = _finite(default=0.15, gt=0.0, le=SKIN_MAX)
    #: largest FIRE time step (units sqrt(m/k)); 1 is already unstable
    dt_max: float = _finite(default=0.5, gt=0.0, le=1.0)
    #: final FIRE stop: max ‖F‖ < ftol_rel * overlap_target
    ftol_rel: float = _finite(default=1e-2, gt=0.0, le=1.0)
    #: FIRE stop in the search rounds, relative to the aimed overlap
    ftol_search: float = _finite(default=1e-2, gt=0.0, le=1.0)
    #: FIRE stop of the first minimisation, relative to 3e-2
    ftol_start: float = _finite(default=1e-2, gt=0.0, le=1.0)
    #: ... or when rms ‖F‖ < rms_start * 3e-2 (0: max criterion only)
    rms_start: float = _finite(default=1e-2, ge=0.0, le=1.0)
    #: ... except for at most this share of N (below FTOL_CAP * ftol)
    ftol_share: float = _finite(default=1e-3, ge=0.0, lt=1.0)
    #: FIRE steps per minimisation
    max_steps: int = Field(default=2_000_000, ge=1)
    #: rescale/re-minimise rounds in the search of jamming
    max_rounds: int = Field(default=60, ge=1)

    @model_validator(mode="before")
    @classmethod
    def _no_booleans(cls, data: Any) -> Any:
        if isinstance(data, dict):
            for key, value in data.items():
                if isinstance(value, bool):
                    raise ValueError(f"{key} must be a number, got {value!r}")
        return data

    @field_validator("aspect", mode="before")
    @classmethod
    def _aspect(cls, value: Any) -> Any:
        return parse_aspect(value)

    @field_validator("psd", mode="before")
    @classmethod
    def _grading(cls, value: Any) -> Any:
        from micromacro.generate.psd import parse_psd

        grading = parse_psd(value)  # InputError: a one-line message naming the kinds
        return None if grading is None else grading.spec

    @model_validator(mode="after")
    def _reachable(self) -> PackOptions:
        most = REACHABLE[self.protocol] if self.psd is None else REACHABLE_PSD
        if self.fraction is not None and not 0.0 < self.fraction <= most:
            raise ValueError(
                f"target fraction must be in (0, {most}] for protocol {self.protocol!r}"
                f"{' with a psd' if self.psd else ''}, got {self.fraction} (omit it for the "
                f"jammed packing, phi ~ {'0.643' if self.psd is None else '0.64-0.70'})"
            )
        return self

    def protocol_options(self) -> dict[str, Any]:
        """The numerical options of the protocol, sorted by name (what ``meta`` records).

        Returns
        -------
        dict
            Every option but ``protocol``, ``fraction``, ``psd`` and ``aspect``.

        Examples
        --------
        >>> from micromacro.generate import PackOptions
        >>> options = PackOptions(max_rounds=10).protocol_options()
        >>> options["max_rounds"], list(options)[:3]
        (10, ['decompress', 'dt_max', 'fraction_margin'])
        """
        return {k: v for k, v in sorted(self.model_dump().items()) if k not in _NOT_PROTOCOL}


def protocol_defaults() -> dict[str, dict[str, Any]]:
    """``{protocol: {option: default}}`` (the numerical options only)."""
    return {"jam": PackOptions().protocol_options()}


def _message(err: ValidationError) -> str:
    """One line for the first problem pydantic found."""
    first = err.errors()[0]
    key = ".".join(str(p) for p in first["loc"])
    if first["type"] == "extra_forbidden":
        close = difflib.get_close_matches(key, PackOptions.model_fields, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        return f"unknown option {key!r}{hint}; options: {', '.join(PackOptions.model_fields)}"
    msg = first["msg"].removeprefix("Value error, ")
    if not key or key in ("psd", "aspect"):
        return msg
    if first["type"] == "literal_error":
        return f"unknown protocol {first['input']!r}; choose one of {', '.join(REACHABLE)}"
    return with_value(f"option {key}: {msg}", first["input"])


def parse_aspect(value: Any) -> tuple[float, float, float]:
    """Edge ratios (L_x, L_y, L_z) / their smallest, from three numbers or ``"LX:LY:LZ"``
    (None: the cube); a one-line :class:`InputError` for anything else."""
    if value is None:
        return CUBE
    text = value if isinstance(value, str) else None
    parts: Any = value.split(":") if isinstance(value, str) else value
    bad = InputError(
        f"aspect must be three positive ratios LX:LY:LZ (e.g. 1:1:2), got {text or value!r}"
    )
    try:
        ratios = [float(v) for v in parts]
    except (TypeError, ValueError) as err:
        raise bad from err
    if len(ratios) != 3 or any(isinstance(v, bool) for v in parts):
        raise bad
    if not all(math.isfinite(v) and v > 0.0 for v in ratios):
        raise bad
    lo = min(ratios)
    if max(ratios) / lo > MAX_ASPECT:
        raise InputError(
            f"aspect {text or value!r}: the longest edge may be at most {MAX_ASPECT:g} times "
            "the shortest"
        )
    x, y, z = (v / lo for v in ratios)
    return (x, y, z)


def box_edges(volume: float, aspect: tuple[float, float, float]) -> tuple[float, float, float]:
    """Edges (L_x, L_y, L_z) of the box of ``volume`` with the ``aspect`` ratios.

    L_k = a_k (V / (a_x a_y a_z))^(1/3): for the cube exactly V^(1/3), the edge of
    earlier versions (the same bits)."""
    ax, ay, az = aspect
    base = (volume / (ax * ay * az)) ** (1.0 / 3.0)
    return (ax * base, ay * base, az * base)


def shortest_edge(aspect: Any) -> float:
    """Shortest edge of a box with the ``aspect`` ratios (any form :func:`parse_aspect`
    takes) over the edge of the cube of the same volume: 1 for the cube, 2^(-1/3) for
    1:1:2. Checks that a cell holds a grading's largest sphere scale the cube's edge by it."""
    return min(box_edges(1.0, parse_aspect(aspect)))


def aspect_text(aspect: tuple[float, float, float]) -> str:
    """``1:1:2`` (what messages and the summary show)."""
    return ":".join(f"{v:g}" for v in aspect)


#: radii pack accepts: R³ and the cell volume must stay normal floating-point numbers
RADIUS_RANGE = (1e-50, 1e50)


def check_radius(radius: Any) -> float:
    """The sphere radius as a float, or a one-line :class:`InputError`."""
    try:
        value = float(radius)
    except (TypeError, ValueError) as err:
        raise InputError(f"radius must be a positive number, got {radius!r}") from err
    lo, hi = RADIUS_RANGE
    if isinstance(radius, bool) or not (lo <= value <= hi):
        raise InputError(
            f"radius must be a number in [{lo:g}, {hi:g}] (R³ and the cell volume must be "
            f"representable), got {radius!r}"
        )
    return value


def pack_options(**options: Any) -> PackOptions:
    """:class:`PackOptions` from keyword options, or a one-line :class:`InputError`."""
    try:
        return PackOptions(**options)
    except ValidationError as err:
        raise InputError(_message(err)) from err
