"""Checks of a study made before any work starts (each names the file, line and key).

- :func:`check_options`: the names in ``packing = {...}`` must be keyword parameters of
  :func:`micromacro.generate.compaction.pack` (or its protocol options,
  :class:`~micromacro.generate.options.PackOptions`), those in ``homogenize = {...}`` of
  :class:`~micromacro.core.homogenization.Homogenizer` / ``homogenize``; what the study
  sets itself (N, seed, radius, k_N, k_S, ...) is refused. :func:`check_merged_packing`
  validates the packing options' values with ``PackOptions``, :func:`check_homogenize_values`
  those of ``homogenize`` (solver, form, rtol, check, fixed).
- :func:`check_cell`: the cell of the smallest N must hold a grading's largest sphere
  (as :func:`micromacro.pack` requires), estimated at packing fraction :data:`PHI_MAX`;
  with a packing ``aspect`` C is the shortest edge. Any R_int fits a cell.
- :func:`check_memory`: one point of N particles must fit in this machine's memory.
- :func:`check_size`: at most :data:`MAX_SEEDS` seeds per sweep and :data:`MAX_POINTS`
  points per study (so ``--check`` stays instant).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING

from micromacro.core.checks import RTOL_MAX
from micromacro.core.network import min_particles as _min_particles
from micromacro.errors import InputError
from micromacro.studies import axes
from micromacro.studies.locate import KeyLines, loc_str, suggest, where
from micromacro.util import physical_memory

if TYPE_CHECKING:
    from micromacro.studies.spec import ResolvedSweep

__all__ = [
    "PHI_MAX",
    "MAX_SEEDS",
    "MAX_POINTS",
    "check_options",
    "check_merged_packing",
    "check_homogenize_values",
    "check_cell",
    "check_memory",
    "check_size",
    "min_particles",
    "memory_per_point",
]

#: packing fraction assumed when checking that the smallest cell can hold R_int
#: (jammed packings reach ≈ 0.645; a denser estimate gives a smaller, safer C)
PHI_MAX = 0.65
#: most seeds (packings per point) of one sweep
MAX_SEEDS = 10_000
#: most points (sum over sweeps) of one study
MAX_POINTS = 1_000_000

#: options the study sets itself, with what sets them
STUDY_SET = {
    "packing": {
        "n": "N",
        "seed": "seeds",
        "radius": "radius",
        "progress": "no bar in workers",
        "threads": "one thread per worker",
        "psd": "the study key psd",
    },
    "homogenize": {
        "net": "rint_ratio",
        "kn": "ks_kn",
        "ks": "ks_kn",
        "positions": "the packing",
        "area": "the study key area",
        "link_rule": "the study key link_rule",
        "network": "the study key network",
        "threads": "one thread per worker",
        "kb_kn": "the study key kb_kn",
        "kt_ks": "the study key kt_ks",
    },
}

#: generous memory estimate of one point, about twice what was measured (peak RSS above
#: the imports: 28 kB/particle at R_int/R = 1.05, 49 kB at 1.6, 144 kB at 2.5 with N = 3000,
#: 1.14 MB at 5.0 with N = 1300; a fit gives ≈ 15 kB per particle + 3.5 kB per link)
BYTES_PER_PARTICLE = 32768
BYTES_PER_LINK = 6144


def _keywords(*functions: Callable) -> tuple[set[str], bool]:
    """Keyword parameter names of ``functions`` and whether one takes ``**kwargs``."""
    names: set[str] = set()
    var_kw = False
    for fn in functions:
        for p in inspect.signature(fn).parameters.values():
            if p.kind is p.VAR_KEYWORD:
                var_kw = True
            elif p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD) and p.name != "self":
                names.add(p.name)
    return names, var_kw


def _pack_option_fields() -> set[str]:
    from micromacro.generate.options import PackOptions

    return set(PackOptions.model_fields)


def valid_keys(table: str) -> list[str]:
    """Option names a study accepts in its ``packing`` or ``homogenize`` tables."""
    if table == "packing":
        from micromacro.generate import compaction

        names, var_kw = _keywords(compaction.pack)
        if var_kw:  # pack(..., **protocol_options)
            names |= _pack_option_fields()
    else:
        from micromacro.core import homogenization

        names, _ = _keywords(homogenization.Homogenizer.__init__, homogenization.homogenize)
    return sorted(k for k in names - set(STUDY_SET[table]) if not k.startswith("_"))


def check_options(table: str, options: dict, parent: tuple, source: str, lines: KeyLines) -> None:
    """Refuse unknown option names (with a suggestion) and options the study sets itself.

    ``parent`` is the key path of the table holding them (``("defaults",)`` or
    ``("sweep", k)``); defaults are also value-checked here.
    """
    known = valid_keys(table)
    for key in options:
        loc = parent + (table, key)
        at = f"{where(source, lines, loc)}{loc_str(loc)}: "
        if key in STUDY_SET[table]:
            raise InputError(
                f"{at}set by the study itself ({STUDY_SET[table][key]}), not a {table} option"
            )
        if key not in known:
            target = "micromacro.pack" if table == "packing" else "micromacro.homogenize"
            raise InputError(
                f"{at}unknown {table} option {key!r} (keyword options of {target})"
                + suggest(key, known)
            )
    if table == "packing" and parent == ("defaults",):
        _check_pack_values(options, parent, source, lines)
    if table == "homogenize" and parent == ("defaults",):
        check_homogenize_values(options, None, parent, source, lines)


def _homogenize_value_error(
    key: str, value: object, n_min: int | None, n_max: int | None = None
) -> str | None:
    """What is wrong with the value of one ``homogenize`` option (None: nothing)."""
    from micromacro.core.solver import DENSE_MAX, PRECONDITIONERS
    from micromacro.core.stiffness import FORMS

    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if key == "solver" and value not in ("auto", "dense", *PRECONDITIONERS):
        return f"choose from auto, dense, {', '.join(PRECONDITIONERS)}"
    if key == "solver" and value == "dense" and (n_max or 0) > DENSE_MAX:
        return (
            f"'dense' is for cells of at most {DENSE_MAX} particles and the largest N here "
            f"is {n_max}: use auto or direct"
        )
    if key == "form" and value not in FORMS:
        return f"choose from {', '.join(FORMS)}"
    if key == "rtol" and not (number and 0 < value <= RTOL_MAX):  # type: ignore[operator]
        return f"must be a number in (0, {RTOL_MAX:g}] (looser: D_e not converged)"
    if key == "check" and not isinstance(value, bool):
        return "must be true or false"
    if key == "fixed" and not (isinstance(value, int) and not isinstance(value, bool)):
        return "must be a particle index >= 0"
    if key == "fixed" and not (0 <= value < (n_min or value + 1)):  # type: ignore[operator]
        return f"must be a particle index in 0..{(n_min or 1) - 1} (the smallest N)"
    return None


def check_homogenize_values(
    options: dict,
    n_min: int | None,
    parent: tuple,
    source: str,
    lines: KeyLines,
    n_max: int | None = None,
) -> None:
    """The values of the ``homogenize`` options (solver, form, rtol, check, fixed < the
    smallest N ``n_min``, ``dense`` only up to ``DENSE_MAX`` ≥ the largest N ``n_max``),
    so a bad one fails the file, not every point of the run."""
    for key, value in options.items():
        problem = _homogenize_value_error(key, value, n_min, n_max)
        if problem:
            loc = parent + ("homogenize", key)
            raise InputError(f"{where(source, lines, loc)}{loc_str(loc)}: {problem}, got {value!r}")


def _check_pack_values(options: dict, parent: tuple, source: str, lines: KeyLines) -> None:
    from pydantic import ValidationError

    from micromacro.generate.options import pack_options

    fields = _pack_option_fields()
    try:
        pack_options(**{k: v for k, v in options.items() if k in fields})
    except InputError as err:
        key: tuple[str, ...] = ()
        cause = err.__cause__
        if isinstance(cause, ValidationError) and cause.errors():
            key = tuple(str(p) for p in cause.errors()[0]["loc"])[:1]
        loc = parent + ("packing",) + key
        raise InputError(f"{where(source, lines, loc)}{loc_str(loc)}: {err}") from err


def check_merged_packing(packing: dict, k: int, source: str, lines: KeyLines) -> None:
    """Validate the values of a sweep's packing options (its own merged with the defaults)."""
    _check_pack_values(packing, ("sweep", k), source, lines)


def min_particles(rint_ratio: float, phi: float = PHI_MAX) -> int:
    """Smallest N whose cubic cell (at packing fraction ``phi``) holds 4·R_int < C: one
    image per linked pair from there on (as the engines need; smaller cells link pairs at
    several images)."""
    return _min_particles(rint_ratio, phi)


def _fraction(packing: dict) -> float:
    phi = packing.get("fraction")
    if isinstance(phi, (int, float)) and not isinstance(phi, bool) and phi > 0:
        return float(phi)
    return PHI_MAX


def _shortest(packing: dict) -> float:
    """Shortest edge over the cube's edge (1 without an ``aspect``; checked before)."""
    from micromacro.generate.options import shortest_edge

    return shortest_edge(packing.get("aspect"))


def check_cell(sw: ResolvedSweep, k: int, source: str, lines: KeyLines) -> None:
    """A grading's largest sphere must fit the cell of the smallest N (diameter below
    half its shortest edge, as :func:`micromacro.pack` requires). Any R_int fits: a cell
    narrower than 4·R_int links pairs at several images (:func:`micromacro.links`)."""
    phi = _fraction(sw.packing)
    for psd in sw.psd:
        if psd != axes.MONO:
            _check_graded_cell(sw, psd, k, phi, source, lines)


def _check_graded_cell(
    sw: ResolvedSweep, psd: str, k: int, phi: float, source: str, lines: KeyLines
) -> None:
    """4·R_max < C for the radii of the grading ``psd`` at the smallest N."""
    n_small = min(sw.N)
    r_max, cell = axes.max_radius_and_cell(psd, sw.base, n_small, sw.radius, phi)
    cell *= _shortest(sw.packing)
    if 4.0 * r_max >= cell:
        raise InputError(
            f"{where(source, lines, ('sweep', k, 'N'))}sweep[{k}] ({sw.name!r}): "
            f"psd {psd!r} with N = {n_small} gives a cell C ~ {cell:.4g} at packing fraction "
            f"{phi:.3g} but its largest spheres (R_max = {r_max:.4g}) need C > 4*R_max = "
            f"{4 * r_max:.4g}; use a larger N or a narrower grading"
        )


def memory_per_point(n: int, rint_ratio: float, phi: float = PHI_MAX) -> float:
    """Generous estimate (bytes) of one worker's memory for one point.

    Links per particle ≈ ½·(links within 2·R_int of a particle) = 4·φ·(R_int/R)³
    (eq. 21 counts pairs at L ≤ 2·R_int), at least 4 (a jammed packing's z/2 + rattlers).
    """
    per_particle = max(4.0, 4.0 * phi * rint_ratio**3)
    return float(n) * (BYTES_PER_PARTICLE + BYTES_PER_LINK * per_particle)


def check_memory(sw: ResolvedSweep, k: int, source: str, lines: KeyLines) -> None:
    """Refuse a sweep whose largest point cannot fit in this machine's memory."""
    total = physical_memory()
    if total is None:
        return
    phi = _fraction(sw.packing)
    from micromacro.studies.plan import TESSELLATION_RINT

    ratios = [*sw.rint_ratio, *([TESSELLATION_RINT] if set(sw.network) - {"cutoff"} else [])]
    for n in sorted(sw.N, reverse=True):
        for r in ratios:
            need = memory_per_point(n, r, phi)
            if need > total:
                raise InputError(
                    f"{where(source, lines, ('sweep', k, 'N'))}sweep[{k}] ({sw.name!r}): "
                    f"N = {n} at rint_ratio {r:g} needs about {need / 2**30:.3g} GiB of memory "
                    f"per point (estimated {need / n / 1024:.0f} kB per particle), more than "
                    f"this machine has ({total / 2**30:.3g} GiB); use a smaller N"
                )


def check_size(sweeps: Iterable[ResolvedSweep], source: str) -> None:
    """At most :data:`MAX_POINTS` points in the whole study."""
    total = sum(sw.n_points for sw in sweeps)
    if total > MAX_POINTS:
        raise InputError(
            f"{source}: the study has {total:,} points, more than the {MAX_POINTS:,} one "
            "study can hold; split it into several studies or use fewer seeds"
        )
