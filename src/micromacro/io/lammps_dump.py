"""LAMMPS dump files (``.dump``, ``.lammpstrj``): the spheres of a ``dump custom`` snapshot.

What a LAMMPS (or LIGGGHTS) run leaves: ``dump 1 all custom N out.dump id type x y z
radius``. The **last** snapshot of the file is read. The ``ITEM: ATOMS`` line names the
columns: ``id`` (optional; atoms are sorted by it), the centre as ``x y z`` (wrapped or
not), ``xu yu zu`` (unwrapped) or ``xs ys zs`` / ``xsu ysu zsu`` (scaled: fractions of
the cell vectors), and ``radius`` or ``diameter``; other columns are ignored.

The box must be periodic along all three axes (``pp pp pp``). Boxes:

- orthogonal, ``ITEM: BOX BOUNDS pp pp pp`` and ``lo hi`` per axis;
- LAMMPS's restricted triclinic, ``ITEM: BOX BOUNDS xy xz yz pp pp pp`` and ``lo_bound
  hi_bound tilt`` per axis: the bounds are those of the box's bounding box,
  xlo_bound = xlo + min(0, xy, xz, xy + xz), xhi_bound = xhi + max(0, xy, xz, xy + xz),
  ylo_bound = ylo + min(0, yz), yhi_bound = yhi + max(0, yz); the cell vectors are
  a = (xhi − xlo, 0, 0), b = (xy, yhi − ylo, 0), c = (xz, yz, zhi − zlo);
- general triclinic (``dump_modify triclinic/general yes``), ``ITEM: BOX BOUNDS abc
  origin pp pp pp`` and ``ax ay az origin_x``, ``bx by bz origin_y``, ``cx cy cz
  origin_z``: any right-handed cell vectors.

The origin is moved to 0. The writer writes one snapshot, ``id type x y z radius``, in the
restricted form (a cell with a, b, c not in that form is refused, as by the data files).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from micromacro.core.cell import Cell
from micromacro.core.packing import Packing, packing_from_arrays, resolve_cell
from micromacro.errors import InputError
from micromacro.io.lammps import check_restricted
from micromacro.util import atomic_write

__all__ = ["read_dump", "write_dump"]

#: centre columns, in order of preference: (names, scaled)
_CENTRES = ((("x", "y", "z"), False), (("xu", "yu", "zu"), False))
_SCALED = ((("xs", "ys", "zs"), True), (("xsu", "ysu", "zsu"), True))


def write_dump(packing: Packing, path: str | os.PathLike) -> None:
    """One ``dump custom`` snapshot: ``id type x y z radius`` (restricted triclinic box)."""
    path = Path(path)
    H = check_restricted(path, packing.cell)
    xy, xz, yz = float(H[0, 1]), float(H[0, 2]), float(H[1, 2])
    tri = packing.cell.kind == "triclinic"
    lo = np.zeros(3)
    hi = np.diag(H).astype(float)
    if tri:  # the bounding box of the tilted cell
        lo += [min(0.0, xy, xz, xy + xz), min(0.0, yz), 0.0]
        hi += [max(0.0, xy, xz, xy + xz), max(0.0, yz), 0.0]
    flags = ("xy xz yz " if tri else "") + "pp pp pp"
    tilt = (xy, xz, yz)
    box = [
        f"{float(lo[k])!r} {float(hi[k])!r}" + (f" {tilt[k]!r}" if tri else "") for k in range(3)
    ]
    head = ["ITEM: TIMESTEP", "0", "ITEM: NUMBER OF ATOMS", str(packing.n)]
    head += [f"ITEM: BOX BOUNDS {flags}", *box, "ITEM: ATOMS id type x y z radius"]
    body = np.empty((packing.n, 6))
    body[:, 0] = np.arange(1, packing.n + 1)
    body[:, 1] = 1
    body[:, 2:5] = packing.positions
    body[:, 5] = packing.radii
    try:
        with atomic_write(path, "w") as fh:
            fh.write("\n".join(head) + "\n")
            np.savetxt(fh, body, fmt=["%d", "%d", "%.17g", "%.17g", "%.17g", "%.17g"])
    except OSError as err:
        raise InputError(f"{path}: cannot write ({err.strerror or err})") from err


def _last_snapshot(path: Path) -> list[str]:
    """The lines of the file's last snapshot (from its ``ITEM: TIMESTEP`` line on)."""
    try:
        with open(path, "rb") as fh:
            start, pos = None, 0
            for raw in fh:
                if raw.startswith(b"ITEM: TIMESTEP"):
                    start = pos
                pos += len(raw)
            if start is None:
                raise InputError(f"{path}: not a LAMMPS dump file (no 'ITEM: TIMESTEP' line)")
            fh.seek(start)
            return fh.read().decode().splitlines()
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: cannot read ({err})") from err


def _items(path: Path, lines: list[str]) -> dict[str, tuple[list[str], int]]:
    """``ITEM:`` name (``NUMBER OF ATOMS``, ``BOX BOUNDS``, ``ATOMS``) -> (its words
    after the name, index of its first data line)."""
    items: dict[str, tuple[list[str], int]] = {}
    for k, line in enumerate(lines):
        if not line.startswith("ITEM:"):
            continue
        text = line[5:].strip()
        for name in ("TIMESTEP", "NUMBER OF ATOMS", "BOX BOUNDS", "ATOMS"):
            if text.startswith(name):
                items[name] = (text[len(name) :].split(), k + 1)
                break
    missing = [n for n in ("NUMBER OF ATOMS", "BOX BOUNDS", "ATOMS") if n not in items]
    if missing:
        raise InputError(f"{path}: last snapshot has no 'ITEM: {missing[0]}' section")
    return items


def _numbers(path: Path, lines: list[str], k: int, count: int) -> list[float]:
    """The ``count`` numbers of line ``k``; InputError naming the line otherwise."""
    parts = lines[k].split() if k < len(lines) else []
    try:
        values = [float(t) for t in parts]
    except ValueError:
        values = []
    if len(values) != count:
        raise InputError(
            f"{path}: line {lines[k] if k < len(lines) else ''!r} of the box "
            f"bounds: expected {count} numbers"
        )
    return values


def _box(path: Path, lines: list[str], words: list[str], at: int) -> tuple[Cell, np.ndarray]:
    """The cell and its origin from the ``BOX BOUNDS`` item (see the module)."""
    flags = [w for w in words if w not in ("xy", "xz", "yz", "abc", "origin")]
    if flags and flags != ["pp", "pp", "pp"]:
        raise InputError(
            f"{path}: box boundaries {' '.join(flags)}: a periodic cell needs 'pp pp pp' "
            "(boundary p p p in LAMMPS)"
        )
    if "abc" in words:
        rows = np.array([_numbers(path, lines, at + k, 4) for k in range(3)])
        H, origin = rows[:, :3].T, rows[:, 3]
    else:
        tri = "xy" in words
        rows = np.array([_numbers(path, lines, at + k, 3 if tri else 2) for k in range(3)])
        xy, xz, yz = rows[:, 2] if tri else (0.0, 0.0, 0.0)
        lo = rows[:, 0] - [min(0.0, xy, xz, xy + xz), min(0.0, yz), 0.0]
        hi = rows[:, 1] - [max(0.0, xy, xz, xy + xz), max(0.0, yz), 0.0]
        H = np.array([[hi[0] - lo[0], xy, xz], [0.0, hi[1] - lo[1], yz], [0.0, 0.0, hi[2] - lo[2]]])
        origin = lo
    try:
        return Cell(H), origin
    except InputError as err:
        raise InputError(f"{path}: box: {err}") from err


def _columns(path: Path, names: list[str]) -> tuple[list[int], bool, int, float]:
    """Indices of the centre columns, whether they are scaled, the radius column and its
    factor (1 for ``radius``, 1/2 for ``diameter``)."""
    found = next((g for g in _CENTRES + _SCALED if all(c in names for c in g[0])), None)
    if found is None:
        raise InputError(
            f"{path}: the ATOMS columns ({' '.join(names)}) hold no centres: need x y z, "
            "xu yu zu, xs ys zs or xsu ysu zsu"
        )
    centre, scaled = [names.index(c) for c in found[0]], found[1]
    for name, factor in (("radius", 1.0), ("diameter", 0.5)):
        if name in names:
            return centre, scaled, names.index(name), factor
    raise InputError(
        f"{path}: the ATOMS columns ({' '.join(names)}) hold no radius: dump custom ... "
        "radius (or diameter)"
    )


def read_dump(path: str | os.PathLike, cell: object | None = None) -> Packing:
    """Read the last snapshot of a LAMMPS ``dump custom`` file (see the module)."""
    path = Path(path)
    lines = _last_snapshot(path)
    items = _items(path, lines)
    try:
        natoms = int(lines[items["NUMBER OF ATOMS"][1]].split()[0])
    except (IndexError, ValueError) as err:
        raise InputError(f"{path}: malformed 'ITEM: NUMBER OF ATOMS' section") from err
    file_cell, origin = _box(path, lines, *items["BOX BOUNDS"])
    c = resolve_cell(path, file_cell, cell)
    names, at = items["ATOMS"]
    centre, scaled, rcol, factor = _columns(path, names)
    data = _atom_rows(path, [r for r in lines[at:] if r.strip()], len(names), natoms)
    if "id" in names:
        data = data[np.argsort(data[:, names.index("id")], kind="stable")]
    x = data[:, centre]
    x = x @ file_cell.matrix.T if scaled else x - origin
    return packing_from_arrays(path, x, factor * data[:, rcol], c, {"format": "lammps-dump"})


def _atom_rows(path: Path, rows: list[str], ncol: int, natoms: int) -> np.ndarray:
    """(natoms, ncol) array of the ATOMS lines; InputError on a short or malformed one."""
    if len(rows) != natoms:
        raise InputError(f"{path}: NUMBER OF ATOMS says {natoms}, the snapshot has {len(rows)}")
    try:
        data = np.array([r.split() for r in rows], dtype=float)
    except ValueError as err:
        raise InputError(f"{path}: malformed ATOMS line ({err})") from err
    if data.ndim != 2 or data.shape[1] != ncol:
        raise InputError(f"{path}: ATOMS lines must have the {ncol} columns the header names")
    return data
