"""The ``x y z r`` text format (``.txt``, ``.dat``, ``.xyzr``, and any unknown extension).

One sphere per line, ``x y z r``, as YADE's ``export.text`` writes it, plus header
lines: ``# cell C`` (or ``# cell C C C``: a cube) gives the cell edge, ``# n: N`` the
number of spheres (checked when present), other ``# key: value`` lines are kept as
metadata and other ``#`` lines are comments. Files without a cell line need
``cell=C``. Centres outside [0, C) are wrapped into the cell with a warning.
"""

from __future__ import annotations

import json
import math
import os
import re
import warnings
from pathlib import Path

import numpy as np

from micromacro.core.packing import Packing, packing_from_arrays, resolve_cell
from micromacro.errors import InputError
from micromacro.util import atomic_write

__all__ = ["read_text", "write_text"]

_FLOAT = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?(?:nan|inf|infinity)"
_CELL_RE = re.compile(
    r"^#\s*cell\s*[:=]?\s*(" + _FLOAT + r")(?:\s+(" + _FLOAT + r")\s+(" + _FLOAT + r"))?\s*$",
    re.IGNORECASE,
)
#: a line that means to give the cell (``# cell`` then one to three words) but may not parse
_CELL_WORD_RE = re.compile(r"^#\s*cell(?:\s*[:=]\s*|\s+)(\S+(?:\s+\S+){0,2})\s*$", re.IGNORECASE)
_META_RE = re.compile(r"^#\s*([A-Za-z_][\w.-]*)\s*:\s*(.*?)\s*$")

_MISSING_CELL = "no '# cell C' line; add one or pass the cell edge (--cell C)"


class _Header:
    """What the ``#`` lines of a text file say: the cell edge and the metadata."""

    def __init__(self, path: Path):
        self.path = path
        self.cell: float | None = None
        self.cell_line = 0
        self.meta: dict[str, str] = {}

    def add(self, lineno: int, line: str) -> None:
        """Take one ``#`` line: a cell line, a ``key: value`` line or a comment."""
        m = _CELL_RE.match(line)
        if m:
            self._cell(lineno, [float(g) for g in m.groups() if g is not None])
            return
        word = _CELL_WORD_RE.match(line)
        if word:
            raise InputError(
                f"{self.path}:{lineno}: the cell edge {word.group(1)!r} is not a number "
                "(expected '# cell C')"
            )
        m = _META_RE.match(line)
        if m:
            self.meta[m.group(1)] = m.group(2)

    def _cell(self, lineno: int, edges: list[float]) -> None:
        if self.cell is not None:
            raise InputError(
                f"{self.path}:{lineno}: a second '# cell' line (the first is line "
                f"{self.cell_line}); give the cell edge once"
            )
        if len(edges) == 3 and not (edges[0] == edges[1] == edges[2]):
            raise InputError(
                f"{self.path}:{lineno}: cell {edges} is not a cube; only cubic cells are supported"
            )
        self.cell, self.cell_line = edges[0], lineno


def _row(path: Path, lineno: int, raw: str) -> list[float]:
    """The four numbers of one sphere line."""
    parts = raw.split("#", 1)[0].split()
    try:
        values = [float(p) for p in parts]
    except ValueError as err:
        raise InputError(
            f"{path}:{lineno}: expected four numbers 'x y z r', got {raw.strip()!r}"
        ) from err
    if len(values) != 4:
        raise InputError(
            f"{path}:{lineno}: expected four numbers 'x y z r', got {len(values)} value(s)"
        )
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"{path}:{lineno}: NaN or inf in {raw.strip()!r}")
    return values


def _parse(path: Path, text: str) -> tuple[_Header, list[list[float]]]:
    """Header and sphere rows of the file's text."""
    header = _Header(path)
    rows: list[list[float]] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            header.add(lineno, line)
        else:
            rows.append(_row(path, lineno, raw))
    return header, rows


def _check_count(path: Path, meta: dict[str, str], found: int) -> None:
    """A ``# n: N`` header line must match the number of sphere lines."""
    if "n" not in meta:
        return
    try:
        expected = int(meta["n"])
    except ValueError as err:
        raise InputError(f"{path}: '# n: {meta['n']}' is not a whole number") from err
    if expected != found:
        raise InputError(
            f"{path}: the header says n: {expected} but the file has {found} sphere line(s) "
            "(truncated or edited?)"
        )


def read_text(path: str | os.PathLike, cell: float | None = None) -> Packing:
    """Read the ``x y z r`` text format (see the module docstring).

    Raises :class:`InputError` with a one-line message on any problem (unreadable
    file, no, two or a non-numeric cell line, malformed line, NaN/inf, a sphere count
    that differs from ``# n:``, bad radii, coincident centres).
    """
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: cannot read ({err.__class__.__name__}: {err})") from err
    header, rows = _parse(path, text)
    c = resolve_cell(path, header.cell, cell, missing=_MISSING_CELL)
    if not rows:
        raise InputError(f"{path}: no particles")
    _check_count(path, header.meta, len(rows))
    data = np.asarray(rows, dtype=np.float64)
    pos = data[:, :3]
    outside = np.any((pos < 0) | (pos >= c), axis=1)
    if np.any(outside):
        warnings.warn(
            f"{path}: {int(outside.sum())} particle(s) outside [0, C) were wrapped into the cell",
            stacklevel=4,
        )
    return packing_from_arrays(path, pos, data[:, 3], c, header.meta)


def write_text(packing: Packing, path: str | os.PathLike, header: dict | None = None) -> None:
    """Write ``packing`` as ``x y z r`` text with ``# cell C`` and ``# n: N`` lines, atomically.

    ``header`` (default: ``packing.meta``) is written as ``# key: value`` comments,
    nested values as one-line JSON. Values round-trip exactly (17 significant digits).
    """
    path = Path(path)
    meta = dict(packing.meta if header is None else header)
    lines = ["# micromacro packing: x y z r", f"# cell {packing.cell!r}", f"# n: {packing.n}"]
    for key, value in meta.items():
        if key in ("n", "source", "cell"):
            continue
        if isinstance(value, (dict, list, tuple, bool)) or value is None:
            value = json.dumps(value, sort_keys=True, default=str)
        lines.append(f"# {key}: {value}")
    body = np.empty((packing.n, 4))
    body[:, :3] = packing.positions
    body[:, 3] = np.asarray(packing.radii)
    try:
        with atomic_write(path, "w") as fh:
            fh.write("\n".join(lines) + "\n")
            np.savetxt(fh, body, fmt="%.17g")
    except OSError as err:
        raise InputError(f"{path}: cannot write ({err.strerror or err})") from err
