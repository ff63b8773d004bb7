"""Parameter studies: resumable sweeps of packings × R_int/R × k_S/k_N on Dask.

A study file (TOML) names one or more *sweeps*; each sweep is a grid of particle
numbers ``N``, interaction radii ``rint_ratio`` = R_int/R and stiffness ratios
``ks_kn`` = k_S/k_N, repeated over ``seeds`` packings per point::

    [study]
    name = "quick"

    [defaults]                 # inherited by every [[sweep]] (all optional)
    seeds = 2                  # a count (seeds 0..n-1) or a list of seeds
    radius = 1.0
    packing = { protocol = "jam" }      # keyword options of micromacro.compaction.pack
    homogenize = { solver = "auto" }    # keyword options of micromacro.homogenize

    [[sweep]]
    name = "size"              # unique; used by the figures and in the tables
    figures = ["fig2", "fig3"] # default: fig2+fig3 if several N, fig5..fig9 if several ks_kn
    N = [50, 100, 200]
    rint_ratio = [1.6]
    ks_kn = [0.2, 1.0]         # a list (inf allowed: the limit k_N = 0) ...

    [[sweep]]
    name = "ks"
    N = [1000]
    rint_ratio = [1.05, 1.3, 1.6]
    ks_kn = { start = 0.01, stop = 100, num = 17, zero = true, infinity = true }  # ... or a log range

``ks_kn = 0`` is run as k_N = 1, k_S = 0; ``ks_kn = inf`` as k_N = 0, k_S = 1 (then E and
G are in units of k_S, column ``units``); otherwise k_N = 1, k_S = ks_kn. Every sweep
is checked before any work starts: the cell of the smallest N must hold 4·R_int < C
(:func:`micromacro.network.links`), estimated at packing fraction :data:`PHI_MAX`.

Work is split in two kinds of task: a *packing* task per (N, seed, radius, packing
options), and a *link* task per (packing, rint_ratio) that builds the link network
once and homogenizes it for every missing ``ks_kn`` of that pair. Tasks exchange only
small dicts and file paths; workers read packings from the store. Tasks run longest
first; a link task estimated to take far longer than the others (R_int/R = 5: ≈ 35 s
per point) is split into chunks of its ``ks_kn`` list so that the workers stay busy
(each chunk rebuilds the network, which costs < 1 % of one of its solves there).
Workers are single-threaded (BLAS/OpenMP/Numba limited to one thread per worker).

Result store (inside the output folder)::

    OUT/store/packings/<key>.txt    packing (micromacro text format) + <key>.json (its stats)
    OUT/store/results/<key>.json    one point: a flat record, or a failure with its error

Keys are SHA-256 hashes of every input of the stage plus the code version
(:func:`code_version`). Each file is written once, atomically (temporary name, then
rename), by the worker the moment it is computed, so a killed study loses at most the
points in flight; running it again computes only what is missing. A point that fails
with :class:`~micromacro.errors.InputError` (e.g. a singular network) is stored as a
failure and not retried (``retry_failed=True`` retries it); any other error (a lost
worker, a full disk, a bug) is stored as a transient failure and retried next time.

Tables written into the output folder: ``results.csv`` and ``results.parquet`` (one row
per packing × rint_ratio × ks_kn, failures included with ``status`` and ``error``),
``summary.csv`` (mean, standard deviation and 95 % confidence half-width over seeds
per (N, rint_ratio, ks_kn, options)), ``failures.csv``, ``study.json`` (the resolved
study) and ``run.json`` (counts, times, peak worker memory).

The core never imports plotting; :mod:`micromacro.plots` reads these files.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import math
import os
import re
import resource
import socket
import sys
import time
import tomllib
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
import pandas as pd
from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationError,
    field_validator,
    model_validator,
)

from micromacro._version import __version__
from micromacro.core.network import min_particles as _min_particles
from micromacro.errors import InputError
from micromacro.provenance import code_version
from micromacro.util import atomic_write, json_ready, one_blas_thread

__all__ = [
    "StudySpec",
    "Sweep",
    "load_study",
    "parse_study",
    "run_study",
    "code_version",
    "build_tables",
    "PHI_MAX",
    "RESULT_COLUMNS",
]

log = logging.getLogger(__name__)

#: packing fraction assumed when checking that the smallest cell can hold R_int
#: (jammed packings reach ≈ 0.645; a denser estimate gives a smaller, safer C)
PHI_MAX = 0.65

#: columns that results.csv always has (others follow)
RESULT_COLUMNS = [
    "N",
    "seed",
    "packing_fraction",
    "rint_ratio",
    "ks_kn",
    "E_mean",
    "nu_mean",
    "G_mean",
    "dE_E",
    "dnu_nu",
    "dG_G",
    "Delta_D",
    "E_theory",
    "nu_theory",
    "links_per_particle",
]

#: columns that vary from run to run (excluded when comparing tables)
VOLATILE_COLUMNS_PREFIX = ("time_", "timing_", "worker_", "host")


# ---------------------------------------------------------------------------
# Study specification (TOML, validated with pydantic)
# ---------------------------------------------------------------------------


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _as_list(v):
    if isinstance(v, (int, float, str)) and not isinstance(v, bool):
        return [v]
    return v


def _ks_value(v):
    if isinstance(v, str) and v.strip().lower() in ("inf", "+inf", "infinity", "∞"):
        return math.inf
    return v


class KsRange(_Strict):
    """Log-spaced k_S/k_N values ``numpy.geomspace(start, stop, num)`` plus the limits."""

    start: float = Field(gt=0, allow_inf_nan=False)
    stop: float = Field(gt=0, allow_inf_nan=False)
    num: int = Field(ge=1, le=1000)
    zero: bool = False
    infinity: bool = False

    @model_validator(mode="after")
    def _order(self):
        if self.stop < self.start:
            raise ValueError(f"stop ({self.stop}) must not be below start ({self.start})")
        return self

    def values(self) -> list[float]:
        vals = [float(v) for v in np.geomspace(self.start, self.stop, self.num)]
        return ([0.0] if self.zero else []) + vals + ([math.inf] if self.infinity else [])


def _ks_discriminator(v):
    return "range" if isinstance(v, (dict, KsRange)) else "list"


KsGrid = Annotated[
    Annotated[list[float], Tag("list")] | Annotated[KsRange, Tag("range")],
    Discriminator(_ks_discriminator),
]


class Options(BaseModel):
    """Keyword options passed through (to pack / homogenize): scalar values only."""

    model_config = ConfigDict(extra="allow", frozen=True)

    @model_validator(mode="before")
    @classmethod
    def _scalars(cls, data):
        if not isinstance(data, dict):
            raise ValueError(f"must be a table of options, got {type(data).__name__}")
        for k, v in data.items():
            if not isinstance(v, (bool, int, float, str)) and v is not None:
                raise ValueError(
                    f"option {k!r} must be a number, string or boolean, got {type(v).__name__}"
                )
        return data

    def as_dict(self) -> dict:
        return dict(sorted((self.model_extra or {}).items()))


class Defaults(_Strict):
    seeds: int | list[int] = 5
    radius: float = Field(1.0, gt=0, allow_inf_nan=False)
    packing: Options = Field(default_factory=Options)
    homogenize: Options = Field(default_factory=Options)


FIGURES = ("fig2", "fig3", "fig5", "fig6", "fig7", "fig8", "fig9")


class Sweep(_Strict):
    """One grid N × rint_ratio × ks_kn × seeds (unset keys come from [defaults])."""

    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    figures: list[Literal["fig2", "fig3", "fig5", "fig6", "fig7", "fig8", "fig9"]] | None = None
    N: list[int] = Field(min_length=1)
    rint_ratio: list[float] = Field(min_length=1)
    ks_kn: KsGrid
    seeds: int | list[int] | None = None
    radius: float | None = Field(None, gt=0, allow_inf_nan=False)
    packing: Options | None = None
    homogenize: Options | None = None

    @field_validator("N", "rint_ratio", mode="before")
    @classmethod
    def _wrap(cls, v):
        return _as_list(v)

    @field_validator("ks_kn", mode="before")
    @classmethod
    def _ks_before(cls, v):
        v = _as_list(_ks_value(v))
        if isinstance(v, list):
            v = [_ks_value(x) for x in v]
        return v

    @field_validator("N")
    @classmethod
    def _n(cls, v):
        for n in v:
            if n < 2:
                raise ValueError(f"every N must be >= 2, got {n}")
        if len(set(v)) != len(v):
            raise ValueError("N values must be distinct")
        return v

    @field_validator("rint_ratio")
    @classmethod
    def _r(cls, v):
        for r in v:
            if not math.isfinite(r) or r < 1.0:
                raise ValueError(
                    f"every rint_ratio = R_int/R must be a finite number >= 1, got {r}"
                )
        if len(set(v)) != len(v):
            raise ValueError("rint_ratio values must be distinct")
        return v

    @field_validator("ks_kn")
    @classmethod
    def _ks(cls, v):
        if isinstance(v, list):
            if not v:
                raise ValueError("the ks_kn grid is empty")
            for a in v:
                if math.isnan(a) or a < 0:
                    raise ValueError(f"every ks_kn must be >= 0 (or inf), got {a}")
            if len(set(v)) != len(v):
                raise ValueError("ks_kn values must be distinct")
        return v

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v):
        return _check_seeds(v)


def _check_seeds(v):
    if v is None:
        return v
    if isinstance(v, int):
        if v < 1:
            raise ValueError(f"seeds must be a count >= 1 or a list of seeds, got {v}")
    else:
        if not v:
            raise ValueError("the seeds list is empty")
        if any(s < 0 for s in v) or len(set(v)) != len(v):
            raise ValueError("seeds must be distinct integers >= 0")
    return v


class StudyMeta(_Strict):
    name: str = Field("study", min_length=1)
    description: str = ""


class _SpecModel(_Strict):
    study: StudyMeta = Field(default_factory=StudyMeta)
    defaults: Defaults = Field(default_factory=Defaults)
    sweep: list[Sweep] = Field(min_length=1)

    @field_validator("defaults")
    @classmethod
    def _dseeds(cls, v):
        _check_seeds(v.seeds)
        return v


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

    @property
    def n_points(self) -> int:
        return len(self.N) * len(self.rint_ratio) * len(self.ks_kn) * len(self.seeds)

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "description": self.description,
            "figures": list(self.figures),
            "N": list(self.N),
            "rint_ratio": list(self.rint_ratio),
            "ks_kn": [_json_float(a) for a in self.ks_kn],
            "seeds": list(self.seeds),
            "radius": self.radius,
            "packing": self.packing,
            "homogenize": self.homogenize,
        }


@dataclass(frozen=True)
class StudySpec:
    """A validated study: its name and its resolved sweeps (see the module docstring)."""

    name: str
    sweeps: tuple[ResolvedSweep, ...]
    description: str = ""
    source: str | None = None
    text: str | None = None

    @property
    def n_points(self) -> int:
        return len(_points(self))

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "description": self.description,
            "source": self.source,
            "sweeps": [s.as_dict() for s in self.sweeps],
        }


def _json_float(a: float):
    return "inf" if a == math.inf else a


def load_study(path: str | os.PathLike) -> StudySpec:
    """Read and validate a study file; raise InputError (one line, key and line named)."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise InputError(f"{path}: no such study file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read ({exc.__class__.__name__}: {exc})") from None
    return parse_study(text, source=str(path))


def parse_study(text: str, source: str = "<study>") -> StudySpec:
    """Validate the TOML ``text`` of a study (see :func:`load_study`)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{source}: not valid TOML: {exc}") from None
    try:
        model = _SpecModel.model_validate(data)
    except ValidationError as exc:
        raise InputError(_format_validation(exc, text, source, data)) from None
    lines = _key_lines(text)
    defaults = model.defaults
    sweeps = []
    names = set()
    for k, sw in enumerate(model.sweep):
        where = _where(source, lines, ("sweep", k, "name"))
        if sw.name in names:
            raise InputError(f"{where}sweep[{k}].name: duplicate sweep name {sw.name!r}")
        names.add(sw.name)
        seeds = sw.seeds if sw.seeds is not None else defaults.seeds
        seeds = tuple(range(seeds)) if isinstance(seeds, int) else tuple(int(s) for s in seeds)
        ks = tuple(
            sw.ks_kn.values() if isinstance(sw.ks_kn, KsRange) else (float(a) for a in sw.ks_kn)
        )
        if len(set(ks)) != len(ks):
            raise InputError(
                f"{_where(source, lines, ('sweep', k, 'ks_kn'))}sweep[{k}].ks_kn: values must be distinct"
            )
        packing = dict(defaults.packing.as_dict())
        packing.update(sw.packing.as_dict() if sw.packing is not None else {})
        homog = dict(defaults.homogenize.as_dict())
        homog.update(sw.homogenize.as_dict() if sw.homogenize is not None else {})
        for bad in ("n", "seed", "radius", "progress"):
            if bad in packing:
                raise InputError(
                    f"{_where(source, lines, ('sweep', k, 'packing'))}packing.{bad}: "
                    f"set by the study itself ({'N' if bad == 'n' else bad}), not a packing option"
                )
        for bad in ("kn", "ks", "net"):
            if bad in homog:
                raise InputError(
                    f"{_where(source, lines, ('sweep', k, 'homogenize'))}homogenize.{bad}: "
                    "set by the study itself (from ks_kn), not a homogenize option"
                )
        figures = sw.figures
        if figures is None:
            figures = (["fig2", "fig3"] if len(sw.N) > 1 else []) + (
                ["fig5", "fig6", "fig7", "fig8", "fig9"] if len(ks) > 1 else []
            )
        radius = sw.radius if sw.radius is not None else defaults.radius
        rs = ResolvedSweep(
            name=sw.name,
            figures=tuple(figures),
            N=tuple(int(n) for n in sw.N),
            rint_ratio=tuple(float(r) for r in sw.rint_ratio),
            ks_kn=ks,
            seeds=seeds,
            radius=float(radius),
            packing=dict(sorted(packing.items())),
            homogenize=dict(sorted(homog.items())),
            description=sw.description,
        )
        _check_cell(rs, k, source, lines, packing)
        sweeps.append(rs)
    return StudySpec(
        name=model.study.name,
        description=model.study.description,
        sweeps=tuple(sweeps),
        source=source,
        text=text,
    )


def min_particles(rint_ratio: float, phi: float = PHI_MAX) -> int:
    """Smallest N whose cubic cell (at packing fraction ``phi``) holds 4·R_int < C."""
    return _min_particles(rint_ratio, phi)


def _check_cell(sw: ResolvedSweep, k: int, source: str, lines: dict, packing: dict) -> None:
    phi = packing.get("fraction")
    phi = (
        float(phi)
        if isinstance(phi, (int, float)) and not isinstance(phi, bool) and phi > 0
        else PHI_MAX
    )
    n_small = min(sw.N)
    for r in sorted(sw.rint_ratio, reverse=True):
        need = min_particles(r, phi)
        if n_small < need:
            cell = (4.0 * math.pi * n_small / (3.0 * phi)) ** (1.0 / 3.0)
            where = _where(source, lines, ("sweep", k, "N"))
            raise InputError(
                f"{where}sweep[{k}] ({sw.name!r}): rint_ratio {r:g} needs a cell C > 4*R_int = {4 * r:g} R, "
                f"but N = {n_small} gives C ~ {cell:.3g} R at packing fraction {phi:.3g}; "
                f"use N >= {need} for this rint_ratio (or put it in its own [[sweep]])"
            )


# --- error messages naming the key and the line ----------------------------

_TABLE_RE = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
_KEY_RE = re.compile(r"^\s*([A-Za-z0-9_\-\"'. ]+?)\s*=")


def _key_lines(text: str) -> dict[tuple, int]:
    """Map key paths, e.g. ('sweep', 1, 'ks_kn'), to their 1-based line numbers."""
    out: dict[tuple, int] = {}
    counters: dict[tuple, int] = {}
    table: tuple = ()
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0] if '"' not in raw and "'" not in raw else raw
        m = _TABLE_RE.match(line)
        if m:
            parts = tuple(p.strip().strip("\"'") for p in m.group(2).split("."))
            if m.group(1) == "[[":
                idx = counters.get(parts, -1) + 1
                counters[parts] = idx
                table = parts + (idx,)
            elif parts[:1] in counters:  # [sweep.packing] belongs to the last [[sweep]]
                table = parts[:1] + (counters[parts[:1]],) + parts[1:]
            else:
                table = parts
            out.setdefault(table, lineno)
            continue
        m = _KEY_RE.match(line)
        if m:
            key = tuple(p.strip().strip("\"'") for p in m.group(1).split("."))
            out.setdefault(table + key, lineno)
    return out


def _where(source: str, lines: dict, loc: tuple) -> str:
    loc = tuple(loc)
    while loc:
        if loc in lines:
            return f"{source}:{lines[loc]}: "
        loc = loc[:-1]
    return f"{source}: "


_BRANCH_TAGS = {"list", "range"}


def _loc_str(loc: Iterable) -> str:
    out = ""
    for p in loc:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += ("." if out else "") + str(p)
    return out


def _format_validation(exc: ValidationError, text: str, source: str, data: dict) -> str:
    lines = _key_lines(text)
    msgs = []
    for err in exc.errors():
        loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p in _BRANCH_TAGS))
        etype = err["type"]
        msg = err["msg"]
        if etype == "extra_forbidden":
            msg = f"unknown key {loc[-1]!r}" + _suggest(loc, data)
        elif etype == "missing":
            msg = "required key is missing"
        elif msg.startswith("Value error, "):
            msg = msg[len("Value error, ") :]
        inp = err.get("input")
        if etype not in ("extra_forbidden", "missing") and not isinstance(inp, (dict, list)):
            msg += f" (got {inp!r})"
        msgs.append(f"{_where(source, lines, loc)}{_loc_str(loc)}: {msg}")
    first = msgs[0]
    if len(msgs) > 1:
        first += (
            f" (and {len(msgs) - 1} more problem{'s' if len(msgs) > 2 else ''}: "
            + "; ".join(m.split(": ", 1)[-1] for m in msgs[1:4])
            + (" ..." if len(msgs) > 4 else "")
            + ")"
        )
    return first


def _suggest(loc: tuple, data: dict) -> str:
    import difflib

    parent = loc[:-1]
    if parent == ():
        known = list(_SpecModel.model_fields)
    elif parent[0] == "sweep":
        known = list(Sweep.model_fields) if len(parent) == 2 else list(KsRange.model_fields)
    elif parent == ("defaults",):
        known = list(Defaults.model_fields)
    elif parent == ("study",):
        known = list(StudyMeta.model_fields)
    else:
        known = []
    close = difflib.get_close_matches(str(loc[-1]), known, n=1)
    return (
        f"; did you mean {close[0]!r}?"
        if close
        else f"; known keys: {', '.join(known)}"
        if known
        else ""
    )


# ---------------------------------------------------------------------------
# Keys, code version, points and tasks
# ---------------------------------------------------------------------------


def _hash(obj: dict) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:24]


def stiffnesses(ks_kn: float) -> tuple[float, float, str]:
    """(kn, ks, units of E and G) run for a k_S/k_N value (0 and inf are the limits)."""
    if ks_kn == math.inf:
        return 0.0, 1.0, "k_S"
    return 1.0, float(ks_kn), "k_N"


@dataclass(frozen=True)
class PackingJob:
    key: str
    N: int
    seed: int
    radius: float
    options: dict
    path: str

    def as_dict(self) -> dict:
        return {
            "key": self.key,
            "N": self.N,
            "seed": self.seed,
            "radius": self.radius,
            "options": self.options,
            "path": self.path,
        }


@dataclass
class Point:
    key: str
    packing: PackingJob
    rint_ratio: float
    ks_kn: float
    homogenize: dict
    sweeps: list = field(default_factory=list)


def _points(spec: StudySpec, store: Path | None = None) -> dict[str, Point]:
    """All distinct points of the study, keyed by their result key (insertion-ordered)."""
    store = Path(store) if store is not None else Path("store")
    pcode, rcode = code_version("packing"), code_version("result")
    points: dict[str, Point] = {}
    packings: dict[str, PackingJob] = {}
    for sw in spec.sweeps:
        for n in sw.N:
            for seed in sw.seeds:
                pin = {
                    "stage": "packing",
                    "N": n,
                    "seed": seed,
                    "radius": sw.radius,
                    "options": sw.packing,
                    "code": pcode,
                }
                pkey = _hash(pin)
                pj = packings.get(pkey)
                if pj is None:
                    pj = PackingJob(
                        pkey,
                        n,
                        seed,
                        sw.radius,
                        dict(sw.packing),
                        str(store / "packings" / f"{pkey}.txt"),
                    )
                    packings[pkey] = pj
                for r in sw.rint_ratio:
                    for a in sw.ks_kn:
                        kn, ks, _ = stiffnesses(a)
                        rin = {
                            "stage": "result",
                            "packing": pkey,
                            "rint_ratio": r,
                            "kn": kn,
                            "ks": ks,
                            "homogenize": sw.homogenize,
                            "code": rcode,
                        }
                        key = _hash(rin)
                        pt = points.get(key)
                        if pt is None:
                            pt = Point(key, pj, r, a, dict(sw.homogenize))
                            points[key] = pt
                        if sw.name not in pt.sweeps:
                            pt.sweeps.append(sw.name)
    return points


def _tasks(points: Iterable[Point]) -> list[dict]:
    """Group points into link tasks: one per (packing, rint_ratio, homogenize options)."""
    groups: dict[tuple, dict] = {}
    for pt in points:
        gk = (pt.packing.key, pt.rint_ratio, json.dumps(pt.homogenize, sort_keys=True))
        task = groups.get(gk)
        if task is None:
            task = {
                "id": _hash({"p": pt.packing.key, "r": pt.rint_ratio, "h": pt.homogenize})[:16],
                "packing": pt.packing.as_dict(),
                "rint_ratio": pt.rint_ratio,
                "homogenize": pt.homogenize,
                "points": [],
            }
            groups[gk] = task
        task["points"].append({"key": pt.key, "ks_kn": pt.ks_kn, "sweeps": list(pt.sweeps)})
    tasks = list(groups.values())
    for t in tasks:
        t["points"].sort(key=lambda p: p["ks_kn"])
        t["cost"] = _cost(t["packing"]["N"], t["rint_ratio"], len(t["points"]))
    return tasks


def _cost(n: int, rint_ratio: float, n_points: int) -> float:
    """Rough relative cost of a link task (links ∝ N·R_int³; solves ∝ links).

    One unit is about 2e-4 s on one core of the 2-core test machine (N = 1300 at
    R_int/R = 5 takes ≈ 35 s per k_S/k_N)."""
    return n * rint_ratio**3 * (1.0 + n_points)


#: link tasks estimated above this cost (≈ 40 s) may be split for load balance
SPLIT_MIN_COST = 2e5


def _balance(tasks: list[dict], n_workers: int, min_cost: float = SPLIT_MIN_COST) -> list[dict]:
    """Split the k_S/k_N list of very long link tasks so that no task exceeds about
    1/8 of a worker's share: rebuilding the network for a chunk costs far less than
    one solve at the sizes where this applies. Small tasks are never split."""
    if n_workers <= 1 or not tasks:
        return tasks
    total = sum(t["cost"] for t in tasks)
    limit = max(total / (8.0 * n_workers), min_cost)
    out = []
    for t in tasks:
        npts = len(t["points"])
        if t["cost"] <= limit or npts < 2:
            out.append(t)
            continue
        chunks = min(npts, math.ceil(t["cost"] / limit))
        size = math.ceil(npts / chunks)
        for k in range(0, npts, size):
            part = dict(t, points=t["points"][k : k + size], id=f"{t['id']}.{k // size}")
            part["cost"] = _cost(t["packing"]["N"], t["rint_ratio"], len(part["points"]))
            out.append(part)
    out.sort(key=lambda t: -t["cost"])
    return out


# ---------------------------------------------------------------------------
# Task functions (run on the workers; arguments and results are small dicts)
# ---------------------------------------------------------------------------


def _peak_rss_mb() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r / 1024.0 if sys.platform != "darwin" else r / 2**20


def _write_json(path: Path, obj: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, "w") as fh:
        json.dump(json_ready(obj, nan_as_none=False), fh, indent=1, allow_nan=True)


def _read_json(path: Path) -> dict | None:
    try:
        with open(path) as fh:
            return json.load(fh)
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def packing_task(job: dict) -> str:
    """Generate and store one packing (if not stored yet); return its path."""
    path = Path(job["path"])
    if path.exists() and path.with_suffix(".json").exists():
        return str(path)
    import warnings

    from micromacro.core.packing import write_packing
    from micromacro.generate import compaction

    t0 = time.perf_counter()
    with one_blas_thread(), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        p = compaction.pack(
            job["N"],
            seed=job["seed"],
            radius=job["radius"],
            progress=False,
            threads=1,
            **job["options"],
        )  # one worker per core already
    elapsed = time.perf_counter() - t0
    notes = sorted({str(w.message).splitlines()[0] for w in caught})
    path.parent.mkdir(parents=True, exist_ok=True)
    header = {
        "key": job["key"],
        "seed": job["seed"],
        "options": json.dumps(job["options"], sort_keys=True),
        "packing_fraction": repr(p.packing_fraction),
    }
    header.update(
        {k: v for k, v in p.meta.items() if isinstance(v, (int, float, str)) and k not in header}
    )
    write_packing(p, path, header=header)
    info = {
        "key": job["key"],
        "N": p.n,
        "seed": job["seed"],
        "radius": p.radius,
        "cell": p.cell,
        "packing_fraction": p.packing_fraction,
        "options": job["options"],
        "time_packing_s": elapsed,
        "code_version": code_version("packing"),
        "version": __version__,
        "meta": {
            k: v for k, v in p.meta.items() if isinstance(v, (int, float, str, bool, type(None)))
        },
        "warnings": notes,
        "worker_peak_rss_mb": _peak_rss_mb(),
        "host": socket.gethostname(),
    }
    _write_json(path.with_suffix(".json"), info)  # written last: marks the packing complete
    return str(path)


def _flatten(res, kn: float, ks: float) -> dict:
    """Flat record of a Homogenization (E, G in units of k_N, or of k_S when k_N = 0)."""
    rec: dict[str, Any] = {}
    rec["E_mean"], rec["nu_mean"], rec["G_mean"] = (
        float(res.E_mean),
        float(res.nu_mean),
        float(res.G_mean),
    )
    for name, v in zip(("E1", "E2", "E3"), res.E):
        rec[name] = float(v)
    for name, v in zip(("nu12", "nu13", "nu21", "nu23", "nu31", "nu32"), res.nu):
        rec[name] = float(v)
    for name, v in zip(("G23", "G31", "G12"), res.G):
        rec[name] = float(v)
    for k in ("dE_E", "dnu_nu", "dG_G", "Delta_D"):
        rec[k] = float(res.anisotropy.get(k, math.nan))
    for k, v in res.anisotropy.items():
        if k not in rec and isinstance(v, (int, float)):
            rec[f"anisotropy_{k}"] = float(v)
    D = np.asarray(res.D, float)
    for a in range(6):
        for b in range(a, 6):
            rec[f"D{a + 1}{b + 1}"] = float(D[a, b])
    for k in ("E", "nu", "K", "G"):
        rec[f"{k}_iso"] = float(res.isotropic.get(k, math.nan))
    rec["E_affine"] = float(res.affine.get("E", math.nan))
    rec["nu_affine"] = float(res.affine.get("nu", math.nan))
    rec["E_theory"] = float(res.theory.get("E", math.nan))
    rec["nu_theory"] = float(res.theory.get("nu", math.nan))
    for k, v in (res.timings or {}).items():
        rec[f"timing_{k}_s"] = float(v)
    sol = getattr(res, "solver", None) or {}
    if "name" in sol:
        rec["solver"] = str(sol["name"])
    if "iterations" in sol:
        it = sol["iterations"]
        rec["solver_iterations"] = int(np.max(it)) if np.size(it) else 0
    rec["version"] = str(getattr(res, "version", __version__))
    return rec


def link_task(task: dict, packing_path: str | None = None) -> dict:
    """Build the link network of one (packing, rint_ratio) and homogenize it for every
    point of the task; store each point the moment it is done. Returns a small summary."""
    from micromacro.core.network import links
    from micromacro.core.packing import read_packing

    pj = task["packing"]
    path = Path(packing_path or pj["path"])
    info_path = path.with_suffix(".json")
    results_dir = Path(task["store"]) / "results"
    base = {
        "N": pj["N"],
        "seed": pj["seed"],
        "radius": pj["radius"],
        "rint_ratio": task["rint_ratio"],
        "packing_key": pj["key"],
        "task": task["id"],
        "host": socket.gethostname(),
    }
    for k, v in pj["options"].items():
        base[f"packing_{k}"] = v
    for k, v in task["homogenize"].items():
        base[f"homogenize_{k}"] = v
    done = []
    with one_blas_thread():
        t0 = time.perf_counter()
        try:
            packing = read_packing(path)
            pinfo = _read_json(info_path) or {}
            base["cell"] = packing.cell
            base["packing_fraction"] = packing.packing_fraction
            base["time_packing_s"] = pinfo.get("time_packing_s", math.nan)
            base["packing_warnings"] = "; ".join(pinfo.get("warnings") or [])
            for k in (
                "steps",
                "rounds",
                "max_overlap",
                "mean_overlap",
                "contacts",
                "z",
                "rattlers",
            ):
                v = (pinfo.get("meta") or {}).get(k)
                if isinstance(v, (int, float)) and not isinstance(v, bool):
                    base[f"packing_meta_{k}"] = v
            net = links(packing, task["rint_ratio"])
            homogenize = _homogenizer(net, task["homogenize"], packing.positions)
            stats = net.stats()
            net_error = None
        except Exception as exc:  # noqa: BLE001 - recorded per point
            net, stats, net_error = None, {}, exc
        t_links = time.perf_counter() - t0
        base["time_links_s"] = t_links
        for k, v in stats.items():
            base[f"links_{k}"] = v
        if stats:
            base["links_per_particle"] = stats["per_particle"]
            base["sum_length"] = stats["sum_length"]
            base["theory_prefactor"] = net.area * stats["sum_length"] / (3.0 * net.volume)
        for pt in task["points"]:
            kn, ks, units = stiffnesses(pt["ks_kn"])
            rec = dict(base, ks_kn=pt["ks_kn"], kn=kn, ks=ks, units=units, key=pt["key"])
            t1 = time.perf_counter()
            try:
                if net_error is not None:
                    raise net_error
                res = homogenize(kn, ks)
                rec.update(_flatten(res, kn, ks))
                rec["status"] = "ok"
                rec["error"] = ""
            except Exception as exc:  # noqa: BLE001 - recorded, the study goes on
                rec["status"] = "failed" if isinstance(exc, InputError) else "error"
                rec["error"] = f"{exc.__class__.__name__}: {exc}".splitlines()[0][:500]
                if rec["status"] == "error":
                    rec["traceback"] = "".join(traceback.format_exception(exc))[-4000:]
            rec["time_homogenize_s"] = time.perf_counter() - t1
            rec["worker_peak_rss_mb"] = _peak_rss_mb()
            rec["code_version"] = task.get("code_version") or code_version("result")
            _write_json(results_dir / f"{pt['key']}.json", rec)
            done.append((pt["key"], rec["status"], rec["error"]))
    return {"task": task["id"], "points": done, "worker_peak_rss_mb": _peak_rss_mb()}


def _homogenizer(net, options: dict, positions) -> Callable:
    """homogenize(kn, ks) for one network: assembled once when the task has several points."""
    from micromacro.core.homogenization import Homogenizer

    opts = dict(options)
    h = Homogenizer(net, form=opts.pop("form", "symmetric"), positions=positions)
    return lambda kn, ks: h(kn, ks, **opts)


# ---------------------------------------------------------------------------
# Engines
# ---------------------------------------------------------------------------

_WORKER_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
}


def machine_cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover
        return max(1, os.cpu_count() or 1)


class _Progress:
    def __init__(self, total: int, quiet: bool, desc: str):
        self.failures = 0
        self.done = 0
        self.bar = None
        if not quiet and total:
            from tqdm import tqdm

            self.bar = tqdm(
                total=total,
                desc=desc,
                unit="task",
                file=sys.stderr,
                dynamic_ncols=True,
                smoothing=0.1,
            )

    def update(self, failures: int = 0) -> None:
        self.done += 1
        self.failures += failures
        if self.bar is not None:
            self.bar.set_postfix_str(f"failed points {self.failures}", refresh=False)
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


class _Stop(Exception):
    pass


def _note(msg: str, quiet: bool) -> None:
    if not quiet:
        print(f"micromacro: {msg}", file=sys.stderr, flush=True)


def _run_synchronous(pack_jobs, tasks, on_task, on_pack, on_pack_error, stop_after):
    """Run everything in this process, in order (debugging; no Dask)."""
    failed_packings: dict[str, BaseException] = {}
    for job in pack_jobs:
        try:
            packing_task(job)
        except Exception as exc:  # noqa: BLE001
            failed_packings[job["key"]] = exc
        on_pack(job)
    n = 0
    for t in tasks:
        exc = failed_packings.get(t["packing"]["key"])
        if exc is not None:
            on_pack_error(t, exc)
        else:
            on_task(t, link_task(t))
        n += 1
        if stop_after is not None and n >= stop_after:
            raise _Stop()


@contextlib.contextmanager
def _dask_client(scheduler: str | None, workers: int | None, quiet: bool, processes: bool = True):
    from distributed import Client, LocalCluster

    if scheduler in (None, "", "local"):
        n = workers or machine_cores()
        old = {k: os.environ.get(k) for k in _WORKER_ENV}
        os.environ.update(_WORKER_ENV)  # inherited by the worker processes
        try:
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=processes,
                dashboard_address=":0",
                silence_logs=logging.ERROR,
            )
        finally:
            for k, v in old.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
            cluster.close()
    else:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"cannot connect to the Dask scheduler {scheduler!r}: {exc}") from None
        try:
            yield client
        finally:
            client.close()


def _dashboard(client) -> str | None:
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return None
    with contextlib.suppress(Exception):
        return client.dashboard_link
    return None


def _run_dask(client, pack_jobs, tasks, on_task, on_pack, on_pack_error, stop_after):
    from distributed import as_completed

    pack_futs = {}
    top = max([t["cost"] for t in tasks] + [1.0])
    for job in pack_jobs:
        pack_futs[job["key"]] = client.submit(
            packing_task, job, key=f"pack-{job['key']}", pure=False, priority=int(1e6 + job["N"])
        )
    pack_of = {f: j for j, f in zip(pack_jobs, pack_futs.values())}
    futs = {}
    for t in tasks:
        dep = pack_futs.get(t["packing"]["key"])
        prio = int(1e6 * t["cost"] / top)
        fut = client.submit(
            link_task,
            t,
            dep,
            key=f"links-{t['id']}-{t['store_tag']}",
            pure=False,
            priority=prio,
            retries=1,
        )
        futs[fut] = t
    n = 0
    try:
        for fut in as_completed(list(futs) + list(pack_of)):
            if fut in pack_of:
                on_pack(pack_of[fut])  # a failure shows up in the link tasks that need it
                continue
            t = futs[fut]
            if fut.status == "finished":
                on_task(t, fut.result())
            else:
                exc = fut.exception()
                on_pack_error(t, exc)
            n += 1
            if stop_after is not None and n >= stop_after:
                raise _Stop()
    except BaseException:
        for f in list(futs) + list(pack_futs.values()):
            f.cancel()
        raise


# ---------------------------------------------------------------------------
# run_study
# ---------------------------------------------------------------------------


def run_study(
    spec: StudySpec | str | os.PathLike,
    out_dir: str | os.PathLike,
    scheduler: str | None = None,
    quiet: bool = False,
    *,
    workers: int | None = None,
    retry_failed: bool = False,
    stop_after: int | None = None,
    processes: bool = True,
    client=None,
) -> pd.DataFrame:
    """Run (or resume) a study; write the store and tables into ``out_dir``; return results.

    scheduler : None/"local" → a LocalCluster with one single-threaded worker per core
        (``workers`` to override); ``"synchronous"`` → everything in this process;
        ``"tcp://host:port"`` → an existing Dask cluster (its workers must see ``out_dir``).
    quiet : no progress bar or messages on stderr.
    retry_failed : also recompute points stored as failed with an InputError.
    stop_after : stop after this many link tasks (testing a killed study; run.json says so).
    client : an existing ``distributed.Client`` to use (overrides ``scheduler``).

    Returns the results table (also written as results.csv / results.parquet); its
    ``attrs["run"]`` holds the run summary (also run.json).
    """
    if not isinstance(spec, StudySpec):
        spec = load_study(spec)
    if scheduler not in (None, "", "local", "synchronous") and not re.match(
        r"^(tcp|tls|ucx|inproc|ws|wss)://\S+$", str(scheduler)
    ):
        raise InputError(
            f"--scheduler must be 'local', 'synchronous' or a scheduler address like "
            f"tcp://host:8786, got {scheduler!r}"
        )
    if stop_after is not None and stop_after < 1:
        raise InputError(f"stop_after must be >= 1, got {stop_after}")
    out = Path(out_dir)
    store = out / "store"
    try:
        (store / "packings").mkdir(parents=True, exist_ok=True)
        (store / "results").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(
            f"{out}: cannot create the output folder ({exc.strerror or exc})"
        ) from None
    t_start = time.time()
    points = _points(spec, store)
    todo = []
    cached = 0
    for key, pt in points.items():
        rec = _read_json(store / "results" / f"{key}.json")
        if rec is not None and (
            rec.get("status") == "ok" or (rec.get("status") == "failed" and not retry_failed)
        ):
            cached += 1
            continue
        todo.append(pt)
    tasks = _tasks(todo)
    tag = hashlib.sha256(f"{time.time_ns()}{os.getpid()}".encode()).hexdigest()[:6]
    for t in tasks:
        t["store"] = str(store)
        t["store_tag"] = tag
        t["code_version"] = code_version("result")
    tasks.sort(key=lambda t: -t["cost"])  # longest first (load balance)
    pack_jobs = {}
    for t in tasks:
        pack_jobs.setdefault(t["packing"]["key"], t["packing"])
    pack_jobs = sorted(
        (
            j
            for j in pack_jobs.values()
            if not (Path(j["path"]).exists() and Path(j["path"]).with_suffix(".json").exists())
        ),
        key=lambda j: -j["N"],
    )
    _write_json(
        out / "study.json",
        spec.as_dict()
        | {"code_version": code_version("result"), "packing_code_version": code_version("packing")},
    )
    if spec.text is not None:
        with atomic_write(out / "study.toml", "w") as fh:
            fh.write(spec.text)

    _note(
        f"study {spec.name!r}: {len(points)} points in {len(spec.sweeps)} sweep(s); {cached} already stored, "
        f"{len(todo)} to compute ({len(pack_jobs)} packing(s) to generate)",
        quiet,
    )
    progress = None
    stats = {
        "packings_run": 0,
        "tasks_run": 0,
        "points_run": 0,
        "points_failed": 0,
        "worker_peak_rss_mb": 0.0,
    }

    def on_task(t, summary):
        stats["tasks_run"] += 1
        nfail = sum(1 for _, st, _ in summary["points"] if st != "ok")
        stats["points_run"] += len(summary["points"])
        stats["points_failed"] += nfail
        stats["worker_peak_rss_mb"] = max(
            stats["worker_peak_rss_mb"], summary.get("worker_peak_rss_mb", 0.0)
        )
        progress.update(nfail)

    def on_pack(job):
        stats["packings_run"] += 1
        progress.update(0)

    def on_pack_error(t, exc):
        # the packing (or the whole task) failed: record every point of the task
        stats["tasks_run"] += 1
        status = "failed" if isinstance(exc, InputError) else "error"
        msg = f"{exc.__class__.__name__}: {exc}".splitlines()[0][:500]
        pj = t["packing"]
        for p in t["points"]:
            kn, ks, units = stiffnesses(p["ks_kn"])
            rec = {
                "N": pj["N"],
                "seed": pj["seed"],
                "radius": pj["radius"],
                "rint_ratio": t["rint_ratio"],
                "ks_kn": p["ks_kn"],
                "kn": kn,
                "ks": ks,
                "units": units,
                "key": p["key"],
                "packing_key": pj["key"],
                "task": t["id"],
                "status": status,
                "error": msg,
                "code_version": code_version("result"),
            }
            for k, v in pj["options"].items():
                rec[f"packing_{k}"] = v
            for k, v in t["homogenize"].items():
                rec[f"homogenize_{k}"] = v
            _write_json(store / "results" / f"{p['key']}.json", rec)
        stats["points_run"] += len(t["points"])
        stats["points_failed"] += len(t["points"])
        progress.update(len(t["points"]))

    stopped = False
    dashboard = None
    mode = (
        "synchronous"
        if scheduler == "synchronous"
        else ("client" if client is not None else (scheduler or "local"))
    )

    def start(n_workers: int) -> list[dict]:
        nonlocal progress
        balanced = _balance(tasks, n_workers)
        stats["tasks"] = len(balanced)
        progress = _Progress(len(balanced) + len(pack_jobs), quiet, desc="study")
        return balanced

    def on_dask(cl):
        nw = max(1, len(cl.scheduler_info().get("workers", {})))
        return _run_dask(cl, pack_jobs, start(nw), on_task, on_pack, on_pack_error, stop_after)

    try:
        if not tasks:
            pass
        elif scheduler == "synchronous" and client is None:
            _run_synchronous(pack_jobs, start(1), on_task, on_pack, on_pack_error, stop_after)
        elif client is not None:
            on_dask(client)
        else:
            with _dask_client(scheduler, workers, quiet, processes=processes) as cl:
                dashboard = _dashboard(cl)
                nw = len(cl.scheduler_info().get("workers", {}))
                _note(
                    f"dask: {nw} worker(s) at {cl.scheduler.address}"
                    + (
                        f"; dashboard {dashboard}"
                        if dashboard
                        else "; no dashboard (pip install 'micromacro[dashboard]' for one)"
                    ),
                    quiet,
                )
                on_dask(cl)
    except _Stop:
        stopped = True
    except KeyboardInterrupt:
        if progress is not None:
            progress.close()
        with contextlib.suppress(Exception):  # tables of what is stored so far
            build_tables(out, spec)
        _note(
            f"interrupted: finished points are kept in {store}; run the same command again to resume",
            quiet,
        )
        raise
    finally:
        if progress is not None:
            progress.close()

    df = build_tables(out, spec)
    wall = time.time() - t_start
    failures = df[df["status"] != "ok"] if len(df) else df
    run = {
        "study": spec.name,
        "scheduler": mode,
        "points": len(points),
        "points_cached": cached,
        "points_todo": len(todo),
        "tasks": stats.get("tasks", 0),
        "tasks_run": stats["tasks_run"],
        "packings": len(pack_jobs),
        "packings_run": stats["packings_run"],
        "points_run": stats["points_run"],
        "points_failed_this_run": stats["points_failed"],
        "points_failed": int(len(failures)),
        "complete": int((df["status"] == "ok").sum()) if len(df) else 0,
        "missing": len(points) - len(df),
        "stopped_early": stopped,
        "wall_s": wall,
        "worker_peak_rss_mb": _peak_memory(df, stats),
        "dashboard": dashboard,
        "code_version": code_version("result"),
        "version": __version__,
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }
    _write_json(out / "run.json", run)
    df.attrs["run"] = run
    if not quiet:
        _print_summary(run, failures, out)
    return df


def _peak_memory(df: pd.DataFrame, stats: dict) -> float:
    vals = [stats.get("worker_peak_rss_mb", 0.0)]
    if len(df) and "worker_peak_rss_mb" in df:
        vals.append(float(np.nanmax(df["worker_peak_rss_mb"].to_numpy(float))))
    return float(max(vals))


def _print_summary(run: dict, failures: pd.DataFrame, out: Path) -> None:
    p = sys.stderr
    print(
        f"micromacro: study {run['study']!r}: {run['complete']}/{run['points']} points ok, "
        f"{run['points_failed']} failed, {run['missing']} missing; ran {run['tasks_run']} task(s) "
        f"in {run['wall_s']:.1f} s; worker peak memory {run['worker_peak_rss_mb']:.0f} MB",
        file=p,
    )
    if run["stopped_early"]:
        print("micromacro: stopped early (stop_after); run again to finish", file=p)
    if len(failures):
        print(f"micromacro: failed points (see {out / 'failures.csv'}):", file=p)
        for _, r in failures.head(20).iterrows():
            print(
                f"  N={r['N']} seed={r['seed']} rint_ratio={r['rint_ratio']:g} ks_kn={r['ks_kn']:g}: "
                f"{r['error']}",
                file=p,
            )
        if len(failures) > 20:
            print(f"  ... and {len(failures) - 20} more", file=p)
    print(f"micromacro: tables in {out}/results.csv, results.parquet, summary.csv", file=p)


# ---------------------------------------------------------------------------
# Tables
# ---------------------------------------------------------------------------

#: quantities summarised over seeds in summary.csv
SUMMARY_METRICS = [
    "packing_fraction",
    "E_mean",
    "nu_mean",
    "G_mean",
    "dE_E",
    "dnu_nu",
    "dG_G",
    "Delta_D",
    "E_iso",
    "nu_iso",
    "K_iso",
    "G_iso",
    "E_affine",
    "nu_affine",
    "E_theory",
    "nu_theory",
    "E_rel_theory",
    "nu_minus_theory",
    "links_per_particle",
    "links_coordination",
    "sum_length",
    "theory_prefactor",
    "time_homogenize_s",
]


def build_tables(out_dir: str | os.PathLike, spec: StudySpec | None = None) -> pd.DataFrame:
    """(Re)write results.csv/.parquet, summary.csv and failures.csv from the store.

    With ``spec`` only the study's points are included (the store may hold more);
    without it, every stored result.
    """
    out = Path(out_dir)
    store = out / "store"
    if spec is not None:
        pts = _points(spec, store)
        recs = []
        for key, pt in pts.items():
            rec = _read_json(store / "results" / f"{key}.json")
            if rec is not None:
                rec["sweeps"] = ";".join(pt.sweeps)
                recs.append(rec)
    else:
        recs = [r for r in (_read_json(p) for p in sorted((store / "results").glob("*.json"))) if r]
    df = pd.DataFrame.from_records(recs)
    if len(df):
        if "traceback" in df:
            df = df.drop(columns=["traceback"])
        df["ks_kn"] = df["ks_kn"].map(lambda a: math.inf if a in ("inf", "Infinity") else float(a))
        if "E_mean" in df and "E_theory" in df:
            df["E_rel_theory"] = df["E_mean"] / df["E_theory"] - 1.0
            df["nu_minus_theory"] = df["nu_mean"] - df["nu_theory"]
        lead = [
            c
            for c in RESULT_COLUMNS + ["sweeps", "status", "error", "units", "kn", "ks"]
            if c in df
        ]
        df = df[lead + sorted(c for c in df.columns if c not in lead)]
        df = df.sort_values(["N", "seed", "rint_ratio", "ks_kn"], kind="stable").reset_index(
            drop=True
        )
    for c in RESULT_COLUMNS + ["status", "error", "sweeps"]:
        if c not in df:
            df[c] = pd.Series(dtype=float if c not in ("status", "error", "sweeps") else object)
    _write_df(df, out / "results.csv")
    with atomic_write(out / "results.parquet", "wb") as fh:
        df.to_parquet(fh, index=False)
    _write_df(summarize(df), out / "summary.csv")
    fail_cols = [
        c
        for c in ("N", "seed", "rint_ratio", "ks_kn", "sweeps", "status", "error", "key")
        if c in df
    ]
    _write_df(df.loc[df["status"] != "ok", fail_cols], out / "failures.csv")
    return df


def _write_df(df: pd.DataFrame, path: Path) -> None:
    with atomic_write(path, "w", newline="") as fh:
        df.to_csv(fh, index=False)


def _group_columns(df: pd.DataFrame) -> list[str]:
    return (
        ["N", "rint_ratio", "ks_kn"]
        + sorted(
            c
            for c in df.columns
            if c.startswith(("packing_", "homogenize_"))
            and not c.startswith(
                ("packing_key", "packing_fraction", "packing_warnings", "packing_meta_")
            )
        )
        + ["units"]
    )


def summarize(df: pd.DataFrame) -> pd.DataFrame:
    """Means, standard deviations and 95 % confidence half-widths (Student t) over seeds."""
    from scipy import stats as st

    if not len(df):
        return pd.DataFrame(columns=["N", "rint_ratio", "ks_kn", "n_seeds", "n_failed"])
    gcols = [c for c in _group_columns(df) if c in df]
    rows = []
    g = df.copy()
    for c in gcols:
        g[c] = g[c].fillna("")  # options absent in some sweeps
    for keys, grp in g.groupby(gcols, sort=True, dropna=False):
        ok = grp[grp["status"] == "ok"]
        row = dict(zip(gcols, keys if isinstance(keys, tuple) else (keys,)))
        row["sweeps"] = ";".join(sorted(set(";".join(grp["sweeps"].astype(str)).split(";")) - {""}))
        row["n_seeds"] = int(len(ok))
        row["n_failed"] = int(len(grp) - len(ok))
        row["failed_seeds"] = " ".join(str(int(s)) for s in grp.loc[grp["status"] != "ok", "seed"])
        for m in SUMMARY_METRICS:
            if m not in ok:
                continue
            v = ok[m].to_numpy(float)
            v = v[np.isfinite(v)]
            k = len(v)
            mean = float(v.mean()) if k else math.nan
            std = float(v.std(ddof=1)) if k > 1 else (0.0 if k == 1 else math.nan)
            ci = float(st.t.ppf(0.975, k - 1) * std / math.sqrt(k)) if k > 1 else math.nan
            row[m] = mean
            row[f"{m}_std"] = std
            row[f"{m}_ci95"] = ci
        rows.append(row)
    return pd.DataFrame(rows)
