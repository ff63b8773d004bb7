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

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from micromacro.errors import InputError

__all__ = [
    "PackOptions",
    "pack_options",
    "protocol_defaults",
    "MAX_FRACTION",
    "OVERLAP_TOLERANCE",
    "REACHABLE",
    "SKIN_MAX",
]

#: Kepler's bound: no packing of equal spheres is denser than π/√18.
MAX_FRACTION = math.pi / math.sqrt(18.0)
#: largest overlap left in a jammed packing, in units of R (issue 3).
OVERLAP_TOLERANCE = 1e-4
#: highest target fraction each protocol can stop at (its quench jams above ≈ 0.64)
REACHABLE = {"jam": 0.645}
#: largest Verlet skin / R (the adaptation of the skin to the motion stops here)
SKIN_MAX = 1.0

#: options that are not protocol options (they have their own argument or flag)
_NOT_PROTOCOL = ("protocol", "fraction")


def _finite(**kw: Any) -> Any:
    return Field(allow_inf_nan=False, **kw)


class PackOptions(BaseModel):
    """Protocol, target fraction and numerical options of :func:`pack` (lengths in R).

    Every field is checked against its meaning; see :func:`pack` for what each does.
    ``fraction=None`` asks for the jammed packing (φ ≈ 0.643); a number F stops the
    compaction at φ = F with zero overlaps and must lie in (0, ``REACHABLE[protocol]``]
    (F above the Kepler bound π/√18 ≈ 0.7405 is impossible for any protocol).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)

    protocol: Literal["jam"] = "jam"
    fraction: float | None = _finite(default=None, gt=0.0)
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
    #: final FIRE stop: max |F| < ftol_rel * overlap_target
    ftol_rel: float = _finite(default=1e-2, gt=0.0, le=1.0)
    #: FIRE stop in the search rounds, relative to the aimed overlap
    ftol_search: float = _finite(default=1e-2, gt=0.0, le=1.0)
    #: FIRE stop of the first minimisation, relative to 3e-2
    ftol_start: float = _finite(default=1e-2, gt=0.0, le=1.0)
    #: ... or when rms |F| < rms_start * 3e-2 (0: max criterion only)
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

    @model_validator(mode="after")
    def _reachable(self) -> PackOptions:
        f = self.fraction
        if f is not None and f > MAX_FRACTION:
            raise ValueError(
                f"target fraction must be in (0, {MAX_FRACTION:.4f}] (Kepler bound), got {f}"
            )
        if f is not None and f > REACHABLE[self.protocol]:
            raise ValueError(
                f"target fraction {f} is above what protocol {self.protocol!r} reaches "
                f"(it jams at phi ~ 0.64; at most {REACHABLE[self.protocol]}); omit it for "
                "the jammed packing"
            )
        return self

    def protocol_options(self) -> dict[str, Any]:
        """The numerical options of the protocol, sorted by name (what ``meta`` records)."""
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
    if not key:
        return msg
    if first["type"] == "literal_error":
        return f"unknown protocol {first['input']!r}; choose one of {', '.join(REACHABLE)}"
    return f"option {key}: {msg}, got {first['input']!r}"


def pack_options(**options: Any) -> PackOptions:
    """:class:`PackOptions` from keyword options, or a one-line :class:`InputError`."""
    try:
        return PackOptions(**options)
    except ValidationError as err:
        raise InputError(_message(err)) from err
