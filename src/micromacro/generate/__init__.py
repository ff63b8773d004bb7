"""Packing generation: random dense periodic sphere packings by simulated compaction.

:func:`pack` is the public entry point; :func:`quality_report` describes what it made.
"""

from micromacro.generate.compaction import pack

__all__ = ["pack"]
