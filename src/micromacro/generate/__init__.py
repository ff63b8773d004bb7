"""Packing generation: random dense periodic sphere packings by simulated compaction.

:func:`pack` is the public entry point (:mod:`.compaction`); :class:`PackOptions`
(:mod:`.options`) validates its options for the API, the CLI and study files;
:func:`~micromacro.generate.quality.quality_report` describes what it made. The
machinery: :mod:`.kernels` (Numba forces and FIRE), :mod:`.cells` (Verlet pair lists),
:mod:`.system` (one minimisation), :mod:`.protocols` (jamming search, fraction quench),
:mod:`.checkpoint`, :mod:`.threads`. Measurements behind the choices:
``docs/dev/compaction.md``.
"""

from __future__ import annotations

from typing import Any

__all__ = ["pack", "PackOptions"]


def __getattr__(name: str) -> Any:
    """Lazy: ``micromacro.generate.options`` can be imported without loading Numba."""
    if name == "pack":
        from micromacro.generate.compaction import pack

        return pack
    if name == "PackOptions":
        from micromacro.generate.options import PackOptions

        return PackOptions
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
