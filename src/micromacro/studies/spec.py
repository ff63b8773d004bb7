"""The study file: its TOML schema (pydantic), validation and resolution into sweeps.

:func:`load_study` / :func:`parse_study` validate a study file completely before any
work starts (unknown keys, wrong types, empty grids, unknown or invalid ``packing`` and
``homogenize`` options, gradings too wide for the cell, studies too large for the store or
for this machine's memory: see :mod:`micromacro.studies.checks`) and return a
:class:`StudySpec` whose :class:`ResolvedSweep` s have their defaults applied and their
k_S/k_N grids expanded.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from micromacro.conventions import format_ks_kn, parse_ks_kn
from micromacro.errors import InputError
from micromacro.studies import axes, checks
from micromacro.studies.locate import KeyLines, format_validation, key_lines, where

__all__ = ["StudySpec", "ResolvedSweep", "Sweep", "KsRange", "load_study", "parse_study"]

Figure = Literal["fig2", "fig3", "fig5", "fig6", "fig7", "fig8", "fig9", "moments"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _as_list(v: Any) -> Any:
    if isinstance(v, (int, float, str)) and not isinstance(v, bool):
        return [v]
    return v


def _no_bools(v: Any) -> Any:
    """Refuse ``true``/``false`` and quoted numbers where numbers are expected (pydantic
    takes them as 1/0 and "100" as 100: a typo in the file would run unnoticed)."""
    items = v if isinstance(v, list) else [v]
    if any(isinstance(x, bool) for x in items):
        raise ValueError("expected numbers, not true/false")
    text = next((x for x in items if isinstance(x, str)), None)
    if text is not None:
        raise ValueError(f"expected numbers, not the text {text!r} (write numbers without quotes)")
    return v


def _ks_value(v: Any) -> Any:
    """Strings ("inf", "0.5") through :func:`~micromacro.conventions.parse_ks_kn`."""
    return parse_ks_kn(v) if isinstance(v, str) else v


class KsRange(_Strict):
    """Log-spaced k_S/k_N values ``numpy.geomspace(start, stop, num)`` plus the limits."""

    start: float = Field(gt=0, allow_inf_nan=False)
    stop: float = Field(gt=0, allow_inf_nan=False)
    num: int = Field(ge=1, le=1000)
    zero: bool = False
    infinity: bool = False

    @model_validator(mode="after")
    def _order(self) -> KsRange:
        if self.stop < self.start:
            raise ValueError(f"stop ({self.stop}) must not be below start ({self.start})")
        return self

    def values(self) -> list[float]:
        """The grid: 0 (if ``zero``), the geometric range, ∞ (if ``infinity``)."""
        vals = [float(v) for v in np.geomspace(self.start, self.stop, self.num)]
        return ([0.0] if self.zero else []) + vals + ([math.inf] if self.infinity else [])


def _ks_discriminator(v: Any) -> str:
    return "range" if isinstance(v, (dict, KsRange)) else "list"


KsGrid = Annotated[
    Annotated[list[float], Tag("list")] | Annotated[KsRange, Tag("range")],
    Discriminator(_ks_discriminator),
]


class Options(BaseModel):
    """Keyword options passed through (to pack / homogenize): scalar values, or a list of
    numbers (``aspect = [1, 1, 2]``).

    Their names (and, for packings, their values) are checked against the functions
    they go to by :func:`micromacro.studies.checks.check_options`.
    """

    model_config = ConfigDict(extra="allow", frozen=True)

    @model_validator(mode="before")
    @classmethod
    def _scalars(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            raise ValueError(f"must be a table of options, got {type(data).__name__}")
        for k, v in data.items():
            numbers = isinstance(v, list) and all(
                isinstance(e, (int, float)) and not isinstance(e, bool) for e in v
            )
            if not isinstance(v, (bool, int, float, str)) and v is not None and not numbers:
                raise ValueError(
                    f"option {k!r} must be a number, string, boolean or list of numbers, "
                    f"got {type(v).__name__}"
                )
        return data

    def as_dict(self) -> dict:
        return dict(sorted((self.model_extra or {}).items()))


def _check_seeds(v: int | list[int] | None) -> int | list[int] | None:
    if v is None:
        return v
    limit = checks.MAX_SEEDS
    if isinstance(v, int):
        if not 1 <= v <= limit:
            raise ValueError(f"seeds must be a count in 1..{limit} or a list of seeds")
        return v
    if not v:
        raise ValueError("the seeds list is empty")
    if len(v) > limit:
        raise ValueError(f"at most {limit} seeds per sweep, got {len(v)}")
    if any(s < 0 for s in v) or len(set(v)) != len(v):
        raise ValueError("seeds must be distinct integers >= 0")
    return v


def _base(info: ValidationInfo) -> str | None:
    """The folder a relative ``sieve:FILE`` is read from (the study file's)."""
    return (info.context or {}).get("base")


class _Axes(_Strict):
    """The model axes ``psd``, ``network``, ``area``, ``link_rule``, ``kb_kn``, ``kt_ks``
    (:mod:`micromacro.studies.axes`)."""

    @field_validator("kb_kn", "kt_ks", mode="before", check_fields=False)
    @classmethod
    def _ratios(cls, v: Any, info: ValidationInfo) -> Any:
        return v if v is None else axes.check_ratios(v, str(info.field_name))

    @field_validator("psd", mode="before", check_fields=False)
    @classmethod
    def _psd(cls, v: Any, info: ValidationInfo) -> Any:
        return v if v is None else axes.check_psd(v, _base(info))

    @field_validator("area", "link_rule", "network", mode="before", check_fields=False)
    @classmethod
    def _choice(cls, v: Any, info: ValidationInfo) -> Any:
        return v if v is None else axes.check_choice(v, str(info.field_name))

    @field_validator("min_area", mode="before", check_fields=False)
    @classmethod
    def _min_area(cls, v: Any) -> Any:
        return v if v is None else axes.check_min_area(v)


class Defaults(_Axes):
    seeds: int | list[int] = 5
    radius: float = Field(default=1.0, gt=0, allow_inf_nan=False)
    psd: list[str] = [axes.MONO]
    network: list[str] = [axes.DEFAULT_NETWORK]
    area: list[str] = [axes.DEFAULT_AREA]
    link_rule: list[str] = [axes.DEFAULT_LINK_RULE]
    kb_kn: list[float] = [0.0]
    kt_ks: list[float] = [0.0]
    min_area: float = axes.DEFAULT_MIN_AREA
    packing: Options = Field(default_factory=lambda: Options())
    homogenize: Options = Field(default_factory=lambda: Options())

    @field_validator("seeds", mode="before")
    @classmethod
    def _seeds_before(cls, v: Any) -> Any:
        return _no_bools(v)

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v: int | list[int]) -> int | list[int] | None:
        return _check_seeds(v)


def _distinct(v: list, what: str) -> list:
    if len(set(v)) != len(v):
        raise ValueError(f"{what} values must be distinct")
    return v


class Sweep(_Axes):
    """One grid N × psd × network × rint_ratio × area × link_rule × ks_kn × seeds (unset
    keys come from [defaults]; rint_ratio may be omitted without a cutoff network)."""

    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    figures: list[Figure] | None = None
    N: list[int] = Field(min_length=1)
    rint_ratio: list[float] | None = Field(None, min_length=1)
    ks_kn: KsGrid
    seeds: int | list[int] | None = None
    radius: float | None = Field(None, gt=0, allow_inf_nan=False)
    psd: list[str] | None = None
    network: list[str] | None = None
    area: list[str] | None = None
    link_rule: list[str] | None = None
    kb_kn: list[float] | None = None
    kt_ks: list[float] | None = None
    min_area: float | None = None
    packing: Options | None = None
    homogenize: Options | None = None

    @field_validator("N", "rint_ratio", mode="before")
    @classmethod
    def _wrap(cls, v: Any) -> Any:
        return _no_bools(_as_list(v))

    @field_validator("seeds", mode="before")
    @classmethod
    def _seeds_before(cls, v: Any) -> Any:
        return _no_bools(v)

    @field_validator("ks_kn", mode="before")
    @classmethod
    def _ks_before(cls, v: Any) -> Any:
        v = _as_list(_ks_value(v))
        return _no_bools([_ks_value(x) for x in v] if isinstance(v, list) else v)

    @field_validator("N")
    @classmethod
    def _n(cls, v: list[int]) -> list[int]:
        for n in v:
            if n < 2:
                raise ValueError(f"every N must be >= 2, got {n}")
        return _distinct(v, "N")

    @field_validator("rint_ratio")
    @classmethod
    def _r(cls, v: list[float] | None) -> list[float] | None:
        if v is None:
            return v
        for r in v:
            if not math.isfinite(r) or r < 1.0:
                raise ValueError(
                    f"every rint_ratio = R_int/R must be a finite number >= 1, got {r}"
                )
        return _distinct(v, "rint_ratio")

    @field_validator("ks_kn")
    @classmethod
    def _ks(cls, v: Any) -> Any:
        if isinstance(v, list):
            if not v:
                raise ValueError("the ks_kn grid is empty")
            for a in v:
                if math.isnan(a) or a < 0:
                    raise ValueError(f"every ks_kn must be >= 0 (or inf), got {a}")
            _distinct(v, "ks_kn")
        return v

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v: int | list[int] | None) -> int | list[int] | None:
        return _check_seeds(v)


class StudyMeta(_Strict):
    name: str = Field(default="study", min_length=1)
    description: str = ""


class _SpecModel(_Strict):
    study: StudyMeta = Field(default_factory=lambda: StudyMeta())
    defaults: Defaults = Field(default_factory=lambda: Defaults())
    sweep: list[Sweep] = Field(min_length=1)


def _known_keys(parent: tuple) -> list[str]:
    """Keys allowed in the table at ``parent`` (for "did you mean")."""
    if parent == ():
        return list(_SpecModel.model_fields)
    if parent[0] == "sweep":
        return list(Sweep.model_fields) if len(parent) == 2 else list(KsRange.model_fields)
    if parent == ("defaults",):
        return list(Defaults.model_fields)
    if parent == ("study",):
        return list(StudyMeta.model_fields)
    return []


@dataclass(frozen=True)
class ResolvedSweep:
    """A sweep with its defaults applied and its k_S/k_N grid expanded."""

    name: str
    figures: tuple[str, ...]
    N: tuple[int, ...]
    rint_ratio: tuple[float, ...]
    ks_kn: tuple[float, ...]
    seeds: tuple[int, ...]
    radius: float
    packing: dict
    homogenize: dict
    description: str = ""
    psd: tuple[str, ...] = (axes.MONO,)
    network: tuple[str, ...] = (axes.DEFAULT_NETWORK,)
    area: tuple[str, ...] = (axes.DEFAULT_AREA,)
    link_rule: tuple[str, ...] = (axes.DEFAULT_LINK_RULE,)
    kb_kn: tuple[float, ...] = (0.0,)
    kt_ks: tuple[float, ...] = (0.0,)
    #: the tessellation networks drop facets below this fraction of the mean area
    min_area: float = axes.DEFAULT_MIN_AREA
    #: folder of the study file (a relative ``sieve:FILE`` is read from there)
    base: str | None = None

    @property
    def n_points(self) -> int:
        axes_size = len(self.psd) * len(self.link_models()) * len(self.moments)
        return len(self.N) * len(self.ks_kn) * len(self.seeds) * axes_size

    def link_models(self) -> list[tuple[str, float | None, str, str]]:
        """The (network, rint_ratio, area, link_rule) of the grid (:func:`.axes.link_models`)."""
        return axes.link_models(self.network, self.rint_ratio, self.area, self.link_rule)

    @property
    def moments(self) -> list[tuple[float, float]]:
        """The (kb_kn, kt_ks) pairs of the sweep's grid."""
        return [(b, t) for b in self.kb_kn for t in self.kt_ks]

    def model_axes(self) -> dict:
        """The non-default model axes (a study without them keeps its identity)."""
        out: dict[str, list] = {}
        for name, default in (
            ("psd", axes.MONO),
            ("network", axes.DEFAULT_NETWORK),
            ("area", axes.DEFAULT_AREA),
            ("link_rule", axes.DEFAULT_LINK_RULE),
            *((k, 0.0) for k in axes.MOMENT_AXES),
        ):
            values = list(getattr(self, name))
            if values != [default]:
                out[name] = values
        return out | ({"min_area": self.min_area} if self.min_area else {})

    def as_dict(self) -> dict:
        return self.model_axes() | {
            "name": self.name,
            "description": self.description,
            "figures": list(self.figures),
            "N": list(self.N),
            "rint_ratio": list(self.rint_ratio),
            "ks_kn": [format_ks_kn(a) for a in self.ks_kn],
            "seeds": list(self.seeds),
            "radius": self.radius,
            "packing": self.packing,
            "homogenize": self.homogenize,
        }


@dataclass(frozen=True)
class StudySpec:
    """A validated study: its name and its resolved sweeps (see :mod:`micromacro.studies`).

    Made by :func:`load_study` and :func:`parse_study`; each parameter is kept as the
    attribute of the same name.

    Parameters
    ----------
    name : str
        The ``[study]`` name.
    sweeps : tuple of ResolvedSweep
        The ``[[sweep]]`` tables with the ``[defaults]`` filled in.
    description : str, optional
        The ``[study]`` description.
    source : str, optional
        The study file.
    text : str, optional
        The TOML text it was read from.

    Attributes
    ----------
    n_points : int
        Number of distinct points (packing × rint_ratio × ks_kn × model options).

    See Also
    --------
    load_study, parse_study : make it.
    micromacro.run_study : runs it.

    Examples
    --------
    >>> from micromacro.studies import parse_study
    >>> spec = parse_study(
    ...     '[study]\\nname = "ks"\\n[[sweep]]\\nname = "ks"\\nN = [30, 60]\\nseeds = 2\\n'
    ...     'rint_ratio = [1.2]\\nks_kn = [0.1, 1.0]\\n'
    ... )
    >>> spec.name, [s.name for s in spec.sweeps], spec.n_points
    ('ks', ['ks'], 8)
    """

    name: str
    sweeps: tuple[ResolvedSweep, ...]
    description: str = ""
    source: str | None = None
    text: str | None = None

    @property
    def n_points(self) -> int:
        """Number of distinct points (a point shared by two sweeps counts once)."""
        from micromacro.studies.plan import count_points

        return count_points(self)

    def as_dict(self) -> dict:
        """The resolved study as a JSON-ready dict (what ``study.json`` holds).

        Returns
        -------
        dict
            ``name``, ``description``, ``source`` and ``sweeps``, one dict per resolved
            sweep.

        Examples
        --------
        >>> from micromacro.studies import parse_study
        >>> spec = parse_study(
        ...     '[study]\\nname = "ks"\\n[[sweep]]\\nname = "ks"\\nN = [30, 60]\\nseeds = 2\\n'
        ...     'rint_ratio = [1.2]\\nks_kn = [0.1, 1.0]\\n'
        ... )
        >>> record = spec.as_dict()
        >>> sorted(record), record["sweeps"][0]["N"]
        (['description', 'name', 'source', 'sweeps'], [30, 60])
        """
        return {
            "name": self.name,
            "description": self.description,
            "source": self.source,
            "sweeps": [s.as_dict() for s in self.sweeps],
        }


def load_study(path: str | os.PathLike) -> StudySpec:
    """Read and validate a study file; raise InputError (one line, key and line named).

    Parameters
    ----------
    path : str or os.PathLike
        The study's TOML file (:mod:`micromacro.studies`: ``[study]``, ``[defaults]``,
        ``[[sweep]]`` tables).

    Returns
    -------
    StudySpec
        The validated study: its name and its resolved sweeps.

    Raises
    ------
    InputError
        No such file, bad TOML, an unknown or missing key, a bad value: one line naming
        the file, line and key (and how many more problems there are).

    See Also
    --------
    run_study : runs it.

    Examples
    --------
    >>> import os, tempfile
    >>> import micromacro as mm
    >>> path = os.path.join(tempfile.mkdtemp(), "tiny.toml")
    >>> with open(path, "w") as f:
    ...     _ = f.write(
    ...         '[study]\\nname = "tiny"\\n\\n[[sweep]]\\nname = "ks"\\nN = [50]\\nseeds = 1\\n'
    ...         "rint_ratio = [1.5]\\nks_kn = [0.1, 1.0]\\n"
    ...     )
    >>> spec = mm.load_study(path)
    >>> spec.name, spec.n_points, [s.name for s in spec.sweeps]
    ('tiny', 2, ['ks'])
    >>> with open(path, "w") as f:
    ...     _ = f.write('[study]\\nname = "bad"\\n[[sweep]]\\nname = "x"\\nN = [1]\\n')
    >>> mm.load_study(path)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    micromacro.errors.InputError: ...tiny.toml:5: sweep[0].N: every N must be >= 2, got 1 ...
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError as err:
        raise InputError(f"{path}: no such study file") from err
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: cannot read ({err.__class__.__name__}: {err})") from err
    return parse_study(text, source=str(path))


def parse_study(text: str, source: str = "<study>") -> StudySpec:
    """Validate the TOML ``text`` of a study (see :func:`load_study`).

    Parameters
    ----------
    text : str
        The TOML of a study file (:mod:`micromacro.studies`).
    source : str, optional
        Its file name, for messages and to find ``sieve:FILE`` gradings beside it.

    Returns
    -------
    StudySpec
        The validated study.

    Raises
    ------
    InputError
        Not TOML, an unknown or bad key (its line named), duplicate sweep names, a
        grading too wide for the cell, a study too large.

    See Also
    --------
    load_study : the same for a file.

    Examples
    --------
    >>> from micromacro.studies import parse_study
    >>> spec = parse_study(
    ...     '[study]\\nname = "ks"\\n[[sweep]]\\nname = "ks"\\nN = [30, 60]\\nseeds = 2\\n'
    ...     'rint_ratio = [1.2]\\nks_kn = [0.1, 1.0]\\n'
    ... )
    >>> spec.sweeps[0].rint_ratio
    (1.2,)
    >>> parse_study('[study]\\nname = "x"\\n[[sweep]]\\nname = "a"\\nN = [30]\\n', "x.toml")
    Traceback (most recent call last):
    ...
    micromacro.errors.InputError: x.toml:3: sweep[0].ks_kn: required key is missing
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{source}: not valid TOML: {err}") from err
    base = str(Path(source).parent) if source and not source.startswith("<") else None
    try:
        model = _SpecModel.model_validate(data, context={"base": base})
    except ValidationError as err:
        raise InputError(format_validation(err, text, source, _known_keys)) from err
    lines = key_lines(text)
    defaults = model.defaults
    for table in ("packing", "homogenize"):
        checks.check_options(
            table, getattr(defaults, table).as_dict(), ("defaults",), source, lines
        )
    sweeps: list[ResolvedSweep] = []
    for k, sw in enumerate(model.sweep):
        if sw.name in {s.name for s in sweeps}:
            raise InputError(
                f"{where(source, lines, ('sweep', k, 'name'))}sweep[{k}].name: "
                f"duplicate sweep name {sw.name!r}"
            )
        sweeps.append(_resolve(sw, k, defaults, source, lines, base))
    checks.check_size(sweeps, source)
    return StudySpec(
        name=model.study.name,
        description=model.study.description,
        sweeps=tuple(sweeps),
        source=source,
        text=text,
    )


def _merged(default: Options, own: Options | None) -> dict:
    out = default.as_dict() | (own.as_dict() if own is not None else {})
    return dict(sorted(out.items()))


def _default_figures(n: Sequence[int], ks: Sequence[float]) -> list[str]:
    return (["fig2", "fig3"] if len(n) > 1 else []) + (
        ["fig5", "fig6", "fig7", "fig8", "fig9"] if len(ks) > 1 else []
    )


def _resolve(
    sw: Sweep, k: int, defaults: Defaults, source: str, lines: KeyLines, base: str | None
) -> ResolvedSweep:
    """Apply the defaults to one sweep, expand its grids and check it (before any work)."""
    for table in ("packing", "homogenize"):
        own = getattr(sw, table)
        if own is not None:
            checks.check_options(table, own.as_dict(), ("sweep", k), source, lines)
    seeds = sw.seeds if sw.seeds is not None else defaults.seeds
    ks = tuple(sw.ks_kn.values() if isinstance(sw.ks_kn, KsRange) else (float(a) for a in sw.ks_kn))
    if len(set(ks)) != len(ks):
        raise InputError(
            f"{where(source, lines, ('sweep', k, 'ks_kn'))}sweep[{k}].ks_kn: "
            "values must be distinct"
        )
    packing = _merged(defaults.packing, sw.packing)
    network = tuple(sw.network if sw.network is not None else defaults.network)
    _check_models(sw, k, network, defaults, source, lines)
    rs = ResolvedSweep(
        name=sw.name,
        figures=tuple(sw.figures if sw.figures is not None else _default_figures(sw.N, ks)),
        N=tuple(int(n) for n in sw.N),
        rint_ratio=tuple(float(r) for r in sw.rint_ratio or ()),
        ks_kn=ks,
        seeds=tuple(range(seeds)) if isinstance(seeds, int) else tuple(int(s) for s in seeds),
        radius=float(sw.radius if sw.radius is not None else defaults.radius),
        packing=packing,
        homogenize=_merged(defaults.homogenize, sw.homogenize),
        description=sw.description,
        psd=tuple(sw.psd if sw.psd is not None else defaults.psd),
        network=network,
        area=tuple(sw.area if sw.area is not None else defaults.area),
        link_rule=tuple(sw.link_rule if sw.link_rule is not None else defaults.link_rule),
        kb_kn=tuple(sw.kb_kn if sw.kb_kn is not None else defaults.kb_kn),
        kt_ks=tuple(sw.kt_ks if sw.kt_ks is not None else defaults.kt_ks),
        min_area=float(sw.min_area if sw.min_area is not None else defaults.min_area),
        base=base,
    )
    checks.check_merged_packing(packing, k, source, lines)
    checks.check_homogenize_values(
        rs.homogenize, min(rs.N), ("sweep", k), source, lines, n_max=max(rs.N)
    )
    checks.check_cell(rs, k, source, lines)
    checks.check_memory(rs, k, source, lines)
    return rs


def _check_models(
    sw: Sweep, k: int, network: tuple[str, ...], defaults: Defaults, source: str, lines: KeyLines
) -> None:
    """rint_ratio given for a cutoff network; each listed link rule fits some network."""
    if axes.DEFAULT_NETWORK in network and sw.rint_ratio is None:
        raise InputError(
            f"{where(source, lines, ('sweep', k))}sweep[{k}] ({sw.name!r}): rint_ratio is "
            "required for the cutoff network (only voronoi/laguerre sweeps may omit it)"
        )
    min_area = sw.min_area if sw.min_area is not None else defaults.min_area
    if min_area and set(network) <= {axes.DEFAULT_NETWORK}:
        key = ("sweep", k, "min_area") if sw.min_area is not None else ("defaults", "min_area")
        raise InputError(
            f"{where(source, lines, key)}sweep[{k}] ({sw.name!r}): min_area is for the "
            "voronoi and laguerre networks (network = ['voronoi', ...])"
        )
    rules = sw.link_rule if sw.link_rule is not None else defaults.link_rule
    try:
        axes.link_models(network, (1.0,), ("min",), tuple(rules))
    except ValueError as err:
        raise InputError(
            f"{where(source, lines, ('sweep', k, 'link_rule'))}sweep[{k}] ({sw.name!r}): {err}"
        ) from err
