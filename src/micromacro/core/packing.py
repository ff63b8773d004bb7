"""Periodic packings of equal spheres in a cube (the paper's "assembly").

A :class:`Packing` holds N sphere centres wrapped into the periodic cube [0, C)³,
the cube edge C and the common radius R. The plain-text format is the one YADE users
export with ``export.text`` (``x y z r`` per line) plus a ``# cell C`` header line;
other ``#`` lines are comments, ``# key: value`` lines are kept as metadata.

Particles outside [0, C) are wrapped back into the cell with a warning (documented
choice); everything else that is not a valid equal-sphere packing raises
:class:`~micromacro.errors.InputError`.
"""

from __future__ import annotations

import json
import math
import os
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from micromacro.errors import InputError
from micromacro.util import atomic_write

__all__ = ["Packing", "read_packing", "write_packing", "validate_positions"]

#: Two centres closer than this fraction of C are considered coincident.
COINCIDENT_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class Packing:
    """N equal spheres in a periodic cube.

    Attributes
    ----------
    positions : (N, 3) float64 array, centres wrapped into [0, C)
    cell : cube edge C (V = C³)
    radius : sphere radius R
    meta : provenance (seed, protocol, version, source file, ...), JSON-serialisable
    """

    positions: np.ndarray
    cell: float
    radius: float
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        pos = np.ascontiguousarray(self.positions, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] != 3:
            raise InputError(f"positions must have shape (N, 3), got {pos.shape}")
        cell = float(self.cell)
        radius = float(self.radius)
        if not math.isfinite(cell) or cell <= 0:
            raise InputError(f"cell edge C must be a finite positive number, got {self.cell}")
        if not math.isfinite(radius) or radius <= 0:
            raise InputError(f"radius must be a finite positive number, got {self.radius}")
        if not np.all(np.isfinite(pos)):
            raise InputError("positions contain NaN or inf")
        pos = np.mod(pos, cell)
        pos[pos >= cell] = 0.0  # np.mod can round up to exactly C
        pos.setflags(write=False)
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "cell", cell)
        object.__setattr__(self, "radius", radius)

    @property
    def n(self) -> int:
        """Number of particles N."""
        return int(self.positions.shape[0])

    @property
    def volume(self) -> float:
        """Cell volume V = C³."""
        return self.cell**3

    @property
    def packing_fraction(self) -> float:
        """Solid fraction 4πNR³/(3C³) (Fig. 2)."""
        return 4.0 * math.pi * self.n * self.radius**3 / (3.0 * self.volume)

    def translated(self, shift) -> Packing:
        """The same packing rigidly translated by ``shift`` (wrapped back into the cell)."""
        return Packing(
            self.positions + np.asarray(shift, float), self.cell, self.radius, dict(self.meta)
        )

    def __repr__(self) -> str:
        return (
            f"Packing(n={self.n}, cell={self.cell:.6g}, radius={self.radius:.6g}, "
            f"packing_fraction={self.packing_fraction:.4f})"
        )


def validate_positions(packing: Packing) -> None:
    """Raise InputError if two centres coincide (closer than 1e-9·C, minimum image)."""
    if packing.n < 2:
        return
    from micromacro.core.neighbours import periodic_pairs

    tol = COINCIDENT_TOL * packing.cell
    pairs = periodic_pairs(packing.positions, packing.cell, tol)
    if pairs.n:
        i, j = int(pairs.i[0]), int(pairs.j[0])
        raise InputError(
            f"particles {i} and {j} are closer than 1e-9*C ({tol:.3g}): coincident centres "
            f"({pairs.n} such pair(s))"
        )


_FLOAT = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?(?:nan|inf|infinity)"
_CELL_RE = re.compile(
    r"^#\s*cell\s*[:=]?\s*(" + _FLOAT + r")(?:\s+(" + _FLOAT + r")\s+(" + _FLOAT + r"))?\s*$",
    re.IGNORECASE,
)
_META_RE = re.compile(r"^#\s*([A-Za-z_][\w.-]*)\s*:\s*(.*?)\s*$")


def read_packing(path: str | os.PathLike, cell: float | None = None) -> Packing:
    """Read a packing from the ``x y z r`` text format with a ``# cell C`` header.

    ``cell`` gives C for files without a cell line (YADE's ``export.text``); if both
    are present they must agree. Raises :class:`InputError` with a one-line message
    on any problem (missing file, no cell, malformed line, NaN/inf, bad or unequal
    radii, coincident centres). Centres outside [0, C) are wrapped with a warning.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, not a packing file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read ({exc.__class__.__name__}: {exc})") from None

    file_cell = None
    meta: dict = {}
    rows = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            m = _CELL_RE.match(line)
            if m:
                edges = [float(g) for g in m.groups() if g is not None]
                if len(edges) == 3 and not (edges[0] == edges[1] == edges[2]):
                    raise InputError(
                        f"{path}:{lineno}: cell {edges} is not a cube; only cubic cells are supported"
                    )
                file_cell = edges[0]
                continue
            m = _META_RE.match(line)
            if m:
                meta[m.group(1)] = m.group(2)
            continue
        parts = line.split("#", 1)[0].split()
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise InputError(
                f"{path}:{lineno}: expected four numbers 'x y z r', got {raw.strip()!r}"
            ) from None
        if len(values) != 4:
            raise InputError(
                f"{path}:{lineno}: expected four numbers 'x y z r', got {len(values)} value(s)"
            )
        if not all(math.isfinite(v) for v in values):
            raise InputError(f"{path}:{lineno}: NaN or inf in {raw.strip()!r}")
        rows.append(values)

    if file_cell is None and cell is None:
        raise InputError(f"{path}: no '# cell C' line; add one or pass the cell edge (--cell C)")
    if (
        file_cell is not None
        and cell is not None
        and not math.isclose(file_cell, cell, rel_tol=1e-12)
    ):
        raise InputError(f"{path}: file says cell {file_cell} but {cell} was given")
    c = float(cell if cell is not None else file_cell)
    if not math.isfinite(c) or c <= 0:
        raise InputError(f"{path}: cell edge must be a finite positive number, got {c}")
    if not rows:
        raise InputError(f"{path}: no particles")
    data = np.asarray(rows, dtype=np.float64)
    radii = data[:, 3]
    if np.any(radii <= 0):
        k = int(np.argmax(radii <= 0))
        raise InputError(f"{path}: particle {k} has radius {radii[k]} (radii must be positive)")
    r0 = float(radii[0])
    if np.any(np.abs(radii - r0) > 1e-9 * r0):
        raise InputError(
            f"{path}: radii range from {radii.min():g} to {radii.max():g}; "
            "only equal radii are supported yet"
        )
    pos = data[:, :3]
    outside = np.any((pos < 0) | (pos >= c), axis=1)
    if np.any(outside):
        warnings.warn(
            f"{path}: {int(outside.sum())} particle(s) outside [0, C) were wrapped into the cell",
            stacklevel=2,
        )
    meta.setdefault("source", str(path))
    packing = Packing(pos, c, r0, meta)
    validate_positions(packing)
    return packing


def write_packing(packing: Packing, path: str | os.PathLike, header: dict | None = None) -> None:
    """Write ``packing`` as ``x y z r`` text with a ``# cell C`` line, atomically.

    ``header`` (default: ``packing.meta``) is written as ``# key: value`` comments.
    Values round-trip exactly (17 significant digits).
    """
    path = Path(path)
    meta = dict(packing.meta if header is None else header)
    lines = ["# micromacro packing: x y z r", f"# cell {packing.cell!r}", f"# n: {packing.n}"]
    for key, value in meta.items():
        if key in ("n", "source"):
            continue
        if isinstance(value, (dict, list, tuple, bool)) or value is None:
            value = json.dumps(value, sort_keys=True, default=str)
        lines.append(f"# {key}: {value}")
    body = np.empty((packing.n, 4))
    body[:, :3] = packing.positions
    body[:, 3] = packing.radius
    try:
        with atomic_write(path, "w") as fh:
            fh.write("\n".join(lines) + "\n")
            np.savetxt(fh, body, fmt="%.17g")
    except OSError as exc:
        raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None
