"""Former home of the format registry; kept for the imports of this round (see :mod:`micromacro.io`).

Shim: ``read_any``, ``write_any``, ``FORMATS`` and ``_kind`` (now :func:`micromacro.io.kind_of`)
and the per-format readers and writers, re-exported.
"""

from __future__ import annotations

from micromacro.io import FORMATS, read_any, write_any
from micromacro.io import kind_of as _kind
from micromacro.io.lammps import read_lammps, write_lammps
from micromacro.io.vtk import read_vtp, read_vtu, write_vtp, write_vtu

__all__ = [
    "read_any",
    "write_any",
    "read_lammps",
    "write_lammps",
    "read_vtp",
    "write_vtp",
    "read_vtu",
    "write_vtu",
    "FORMATS",
    "_kind",
]
