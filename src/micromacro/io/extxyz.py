"""Extended XYZ (``.xyz``, ``.extxyz``): what OVITO and ASE write, with the cell on line 2.

A frame is a count line, a comment line of ``key=value`` pairs and one line per particle::

    500
    Lattice="ax ay az bx by bz cx cy cz" Properties=species:S:1:pos:R:3:radius:R:1 pbc="T T T"
    X 1.04745 1.40034 1.07398 1

``Lattice`` holds the cell vectors a, b, c one after another (as this package's 9-number
cells); ``Origin`` (OVITO) is moved to 0; ``pbc`` must be ``T T T`` when given.
``Properties`` names the columns as ``name:type:count`` triples: the centre ``pos`` (or
``Position``, ``positions``), the size ``radius`` (``Radius``, ``radii``) or ``diameter``;
others are skipped. A file of several frames (a trajectory) gives its **last** one. Files
without ``Lattice`` need ``cell=`` (``--cell``). The writer writes one frame, species ``X``
(ASE's dummy atom), ``pos`` and ``radius`` at 17 significant digits.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from micromacro.core.packing import Packing, packing_from_arrays, resolve_cell
from micromacro.errors import InputError
from micromacro.io.text import read_utf8
from micromacro.util import atomic_write

__all__ = ["read_extxyz", "write_extxyz"]

#: ``key=value``, ``key="a b c"`` or ``key={a b c}`` on the comment line
_PAIR_RE = re.compile(r'(\w+)\s*=\s*(?:"([^"]*)"|\{([^}]*)\}|(\S+))')
_POSITION = ("pos", "position", "positions")
_SIZE = {"radius": 1.0, "radii": 1.0, "diameter": 0.5}


def _frames(path: Path, lines: list[str]) -> tuple[int, int]:
    """(line index of the last frame's count line, its particle count)."""
    k, last = 0, None
    while k < len(lines):
        if not lines[k].strip():
            k += 1
            continue
        try:
            n = int(lines[k].split()[0])
        except ValueError:
            raise InputError(
                f"{path}:{k + 1}: expected a particle count (extended XYZ), got "
                f"{lines[k].strip()[:60]!r}"
            ) from None
        if n < 1 or k + 2 + n > len(lines):
            raise InputError(f"{path}:{k + 1}: {n} particles announced, the file ends first")
        last, k = (k, n), k + 2 + n
    if last is None:
        raise InputError(f"{path}: no frame (an empty file?)")
    return last


def _comment(path: Path, line: str, lineno: int) -> dict[str, str]:
    """The comment line's ``key=value`` pairs, keys in lower case."""
    pairs = {}
    for m in _PAIR_RE.finditer(line):
        value = next(g for g in m.groups()[1:] if g is not None)
        pairs[m.group(1).lower()] = value.strip()
    if "pbc" in pairs and pairs["pbc"].upper().split() not in (["T"] * 3, ["TRUE"] * 3, ["1"] * 3):
        raise InputError(
            f"{path}:{lineno}: pbc={pairs['pbc']!r}: micromacro needs a periodic cell, 'T T T'"
        )
    return pairs


def _columns(path: Path, spec: str, lineno: int) -> tuple[int, int, float, int]:
    """(first column of the centre, the size column, its factor to a radius, the count of
    columns) from a ``Properties`` value."""
    parts = spec.split(":")
    if len(parts) % 3:
        raise InputError(f"{path}:{lineno}: Properties={spec!r} is not name:type:count triples")
    column, pos, size, factor = 0, None, None, 1.0
    for name, _kind, count in zip(parts[::3], parts[1::3], parts[2::3]):
        key, width = name.lower(), int(count)
        if key in _POSITION and width == 3:
            pos = column
        elif key in _SIZE and width == 1:
            size, factor = column, _SIZE[key]
        column += width
    if pos is None or size is None:
        missing = "pos:R:3" if pos is None else "radius:R:1 (or diameter)"
        raise InputError(f"{path}:{lineno}: Properties={spec!r} has no {missing} column")
    return pos, size, factor, column


def _rows(path: Path, lines: list[str], start: int, n: int, width: int) -> list[list[str]]:
    """The words of the frame's particle lines (each ``width`` long)."""
    rows = []
    for k in range(start, start + n):
        words = lines[k].split()
        if len(words) != width:
            raise InputError(f"{path}:{k + 1}: {len(words)} columns where Properties gives {width}")
        rows.append(words)
    return rows


def read_extxyz(path: str | os.PathLike, cell: object | None = None) -> Packing:
    """Read the last frame of an extended XYZ file (see the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.xyz`` or ``.extxyz`` file.
    cell : float, sequence of 3 or 9 numbers, (3, 3) array or Cell, optional
        The cell of a file without ``Lattice``; if both are given they must agree.

    Returns
    -------
    Packing
        The particles of the last frame, in the file's order.

    Raises
    ------
    InputError
        One line naming the file and line: no frame, a count the file does not hold, a
        non-periodic ``pbc``, no position or size column, a line of the wrong width or
        that is not numbers, no cell.

    Examples
    --------
    >>> import os, tempfile
    >>> from micromacro.io.extxyz import read_extxyz
    >>> path = os.path.join(tempfile.mkdtemp(), "pair.xyz")
    >>> _ = open(path, "w").write(
    ...     '2\\nLattice="5 0 0 0 5 0 0 0 5" Properties=species:S:1:pos:R:3:Radius:R:1 '
    ...     'pbc="T T T"\\nX 0 0 0 1\\nX 2.5 2.5 2.5 1\\n'
    ... )
    >>> read_extxyz(path)
    Packing(n=2, cell=cube 5, radius=1, packing_fraction=0.0670)
    """
    path = Path(path)
    lines = read_utf8(path).splitlines()
    at, n = _frames(path, lines)
    pairs = _comment(path, lines[at + 1] if at + 1 < len(lines) else "", at + 2)
    spec = pairs.get("properties", "species:S:1:pos:R:3")
    pos, size, factor, width = _columns(path, spec, at + 2)
    rows = _rows(path, lines, at + 2, n, width)
    try:
        x = np.array([[float(r[c]) for c in (pos, pos + 1, pos + 2)] for r in rows])
        radii = factor * np.array([float(r[size]) for r in rows])
        file_cell = [float(v) for v in pairs["lattice"].split()] if "lattice" in pairs else None
        origin = [float(v) for v in pairs.get("origin", "0 0 0").split()]
    except ValueError as err:
        raise InputError(f"{path}: a number that does not parse ({err})") from None
    if file_cell is not None and len(file_cell) != 9:
        raise InputError(f"{path}:{at + 2}: Lattice has {len(file_cell)} numbers, not 9")
    c = resolve_cell(path, file_cell, cell)
    meta = {"format": "extxyz"}
    return packing_from_arrays(path, x - np.asarray(origin[:3]), radii, c, meta)


def write_extxyz(packing: Packing, path: str | os.PathLike) -> None:
    """Write ``packing`` as one extended XYZ frame (OVITO and ASE read it), atomically.

    Parameters
    ----------
    packing : Packing
        The spheres.
    path : str or os.PathLike
        The file.

    Returns
    -------
    None
    """
    path = Path(path)
    lattice = " ".join(repr(float(v)) for v in packing.cell.matrix.T.ravel())
    head = (
        f'{packing.n}\nLattice="{lattice}" Properties=species:S:1:pos:R:3:radius:R:1 pbc="T T T"\n'
    )
    body = np.column_stack([packing.positions, packing.radii])
    try:
        with atomic_write(path, "w") as fh:
            fh.write(head)
            fh.writelines("X " + " ".join(f"{v:.17g}" for v in row) + "\n" for row in body)
    except OSError as err:
        raise InputError(f"{path}: cannot write ({err.strerror or err})") from err
