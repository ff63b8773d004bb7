"""LAMMPS data files, ``atom_style sphere`` (``.data``, ``.lmp``, ``.lammps``).

``Atoms # sphere`` lines are ``id type diameter density x y z [ix iy iz]``: LAMMPS
stores the *diameter*; density is written as 1. Also read: ``Atoms # bpm/sphere``
(``id molecule type diameter density x y z``, what LAMMPS's BPM models and
``micromacro export-lammps`` use) and LIGGGHTS's ``Atoms # granular`` (as ``sphere``). The box is orthorhombic (a cube is one)
or triclinic with an ``xy xz yz`` tilt line: cell vectors a = (l_x, 0, 0),
b = (xy, l_y, 0), c = (xz, yz, l_z), LAMMPS's restricted form; or general triclinic
(``ax ay az avec``, ``bvec``, ``cvec`` and ``ox oy oz abc origin`` lines, LAMMPS ≥ 2024:
any cell vectors, read only). A shifted origin is moved to 0. Atoms are sorted by id.
A cell not in the restricted form (rotate it with
:meth:`~micromacro.core.packing.Packing.transformed` first) cannot be written.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from micromacro.core.cell import Cell
from micromacro.core.packing import Packing, packing_from_arrays, resolve_cell
from micromacro.errors import InputError
from micromacro.util import atomic_write

__all__ = ["read_lammps", "write_lammps", "check_restricted"]

_SECTIONS = {
    "Atoms",
    "Velocities",
    "Masses",
    "Bonds",
    "Angles",
    "Dihedrals",
    "Impropers",
    "Ellipsoids",
    "Lines",
    "Triangles",
    "Bodies",
    "Pair",
    "PairIJ",
}

#: atom styles with a diameter per atom -> (columns, diameter, density, x) column indices
STYLES: dict[str, tuple[int, int, int, int]] = {
    "sphere": (7, 2, 3, 4),
    "granular": (7, 2, 3, 4),  # LIGGGHTS
    "bpm/sphere": (8, 3, 4, 5),
}
_COLUMNS = {
    "sphere": "id type diameter density x y z",
    "granular": "id type diameter density x y z",
    "bpm/sphere": "id molecule type diameter density x y z",
}

#: meta keys written into the title line
_TITLE_KEYS = ("seed", "protocol", "version", "packing_fraction")


def write_lammps(packing: Packing, path: str | os.PathLike) -> None:
    """LAMMPS data file, ``atom_style sphere``: ``id type diameter density x y z``."""
    path = Path(path)
    title = "micromacro packing " + json.dumps(
        {k: v for k, v in packing.meta.items() if k in _TITLE_KEYS}, sort_keys=True
    )
    head = [title, "", f"{packing.n} atoms", "1 atom types", ""]
    head += _box_lines(path, packing.cell)
    head += ["", "Atoms # sphere", ""]
    body = np.empty((packing.n, 7))
    body[:, 0] = np.arange(1, packing.n + 1)
    body[:, 1] = 1
    body[:, 2] = 2.0 * np.asarray(packing.radii)
    body[:, 3] = 1.0
    body[:, 4:] = packing.positions
    try:
        with atomic_write(path, "w") as fh:
            fh.write("\n".join(head) + "\n")
            np.savetxt(fh, body, fmt=["%d", "%d", "%.17g", "%.17g", "%.17g", "%.17g", "%.17g"])
    except OSError as err:
        raise InputError(f"{path}: cannot write ({err.strerror or err})") from err


def check_restricted(path: Path, cell: Cell) -> np.ndarray:
    """H of ``cell`` if it is in LAMMPS's restricted form (upper triangular), else an
    InputError: the writers of data and dump files need it."""
    H = cell.matrix
    if H[1, 0] != 0 or H[2, 0] != 0 or H[2, 1] != 0:
        raise InputError(
            f"{path}: LAMMPS boxes have a = (lx, 0, 0), b = (xy, ly, 0), c = (xz, yz, lz); "
            f"this cell ({cell.describe()}) is not in that form: rotate the packing first "
            "(Packing.transformed)"
        )
    return H


def _box_lines(path: Path, cell: Cell) -> list[str]:
    """The box lines of ``cell``: bounds from 0, and the tilt line of a triclinic cell."""
    H = check_restricted(path, cell)
    lines = [f"0.0 {float(H[k, k])!r} {a}lo {a}hi" for k, a in enumerate("xyz")]
    if cell.kind == "triclinic":
        lines.append(f"{float(H[0, 1])!r} {float(H[0, 2])!r} {float(H[1, 2])!r} xy xz yz")
    return lines


def _tilt(path: Path, k: int, parts: list[str]) -> tuple[float, float, float] | None:
    """The (xy, xz, yz) of a tilt line, None for other lines; InputError if malformed."""
    if not {"xy", "xz", "yz"} & set(parts):
        return None
    if len(parts) != 6 or parts[3:] != ["xy", "xz", "yz"]:
        raise InputError(
            f"{path}:{k + 1}: tilt line must be 'XY XZ YZ xy xz yz', got {' '.join(parts)!r}"
        )
    try:
        values = tuple(float(t) for t in parts[:3])
    except ValueError as err:
        raise InputError(f"{path}:{k + 1}: tilt factors must be numbers, got {parts[:3]}") from err
    return values  # type: ignore[return-value]


#: the general-triclinic box lines (LAMMPS >= 2024): ``ax ay az avec`` ... ``ox oy oz abc origin``
_GENERAL = {("avec",): "a", ("bvec",): "b", ("cvec",): "c", ("abc", "origin"): "o"}


def _general(parts: list[str]) -> tuple[str, tuple[float, float, float]] | None:
    """("a" | "b" | "c" | "o", vector) of a general-triclinic box line, None otherwise."""
    for words, key in _GENERAL.items():
        if len(parts) == 3 + len(words) and tuple(parts[3:]) == words:
            return key, (float(parts[0]), float(parts[1]), float(parts[2]))
    return None


def _header(
    path: Path, lines: list[str]
) -> tuple[int, dict[str, tuple], tuple[float, float, float] | None, int, str]:
    """Atom count, box bounds (``x y z`` -> (lo, hi); or ``a b c o`` -> vector for a
    general triclinic box), tilt factors (or None), the index of the ``Atoms`` line and
    the atom style (:data:`STYLES`)."""
    natoms = None
    tilt = None
    bounds: dict[str, tuple] = {}
    for k, raw in enumerate(lines[1:], start=1):
        parts = raw.split("#", 1)[0].split()
        if not parts:
            continue
        if len(parts) == 2 and parts[1] == "atoms":
            natoms = int(parts[0])
        elif len(parts) == 4 and parts[2] in ("xlo", "ylo", "zlo"):
            bounds[parts[2][0]] = (float(parts[0]), float(parts[1]))
        elif _general(parts) is not None:
            key, vector = _general(parts)  # type: ignore[misc]
            bounds[key] = vector
        elif _tilt(path, k, parts) is not None:
            tilt = _tilt(path, k, parts)
        elif parts[0] == "Atoms":
            style = (raw.split("#", 1)[1].strip() if "#" in raw else "") or "sphere"
            if style not in STYLES:
                raise InputError(
                    f"{path}: Atoms section style {style!r}; read are the styles with a "
                    f"diameter per atom: {', '.join(STYLES)}"
                )
            if natoms is not None:
                return natoms, bounds, tilt, k, style
            break
    raise InputError(f"{path}: not a LAMMPS data file (no 'N atoms' line or no Atoms section)")


def _atoms(path: Path, lines: list[str], start: int, natoms: int, style: str) -> np.ndarray:
    """``(natoms, 5)`` id, diameter, x, y, z of the Atoms section, sorted by id."""
    ncol, dcol, rhocol, xcol = STYLES[style]
    rows: list[list[float]] = []
    for k in range(start + 1, len(lines)):
        line = lines[k].split("#", 1)[0].strip()
        if not line:
            if len(rows) >= natoms:
                break
            continue
        parts = line.split()
        if parts[0] in _SECTIONS:
            break
        if len(parts) not in (ncol, ncol + 3):
            bpm = style == "sphere" and len(parts) in (8, 11)
            hint = " (an 'Atoms # bpm/sphere' file without its comment?)" if bpm else ""
            raise InputError(
                f"{path}:{k + 1}: expected '{_COLUMNS[style]} [ix iy iz]' (atom_style "
                f"{style}){hint}"
            )
        try:
            row = [float(parts[c]) for c in (0, dcol, xcol, xcol + 1, xcol + 2, rhocol)]
        except ValueError as err:
            raise InputError(f"{path}:{k + 1}: malformed atom line {lines[k].strip()!r}") from err
        if not row[5] > 0:  # LAMMPS: "Invalid density in Atoms section of data file"
            raise InputError(
                f"{path}:{k + 1}: density {parts[rhocol]} (column {rhocol + 1} of "
                f"'{_COLUMNS[style]}'); atom_style {style} needs density > 0: is this file "
                "of another atom style (a charge or molecule id in that column)?"
            )
        rows.append(row[:5])
    if len(rows) != natoms:
        raise InputError(f"{path}: header says {natoms} atoms, Atoms section has {len(rows)}")
    data = np.asarray(rows).reshape(-1, 5)
    return data[np.argsort(data[:, 0], kind="stable")]


def _box(
    path: Path, bounds: dict[str, tuple], tilt: tuple[float, float, float] | None
) -> tuple[Cell | None, np.ndarray]:
    """The cell (None without bounds) and the origin of the box."""
    if not bounds:
        if tilt is not None:
            raise InputError(f"{path}: a tilt line but no box bounds")
        return None, np.zeros(3)
    if set(bounds) == {"a", "b", "c", "o"} and tilt is None:  # general triclinic
        H = np.array([bounds[v] for v in "abc"]).T
        origin = np.array(bounds["o"])
    elif set(bounds) == {"x", "y", "z"}:
        lx, ly, lz = (bounds[a][1] - bounds[a][0] for a in "xyz")
        xy, xz, yz = tilt if tilt is not None else (0.0, 0.0, 0.0)
        H = np.array([[lx, xy, xz], [0.0, ly, yz], [0.0, 0.0, lz]])
        origin = np.array([bounds[a][0] for a in "xyz"])
    else:
        raise InputError(
            f"{path}: box incomplete: need xlo xhi, ylo yhi, zlo zhi [xy xz yz], or the "
            "general triclinic avec, bvec, cvec and abc origin lines"
        )
    try:
        cell = Cell(H)
    except InputError as err:
        raise InputError(f"{path}: box: {err}") from err
    return cell, origin


def read_lammps(path: str | os.PathLike, cell: object | None = None) -> Packing:
    """Read a LAMMPS data file written with ``atom_style sphere`` (any box, see the module)."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: cannot read ({err})") from err
    try:
        natoms, bounds, tilt, atoms_at, style = _header(path, lines)
    except ValueError as err:
        if isinstance(err, InputError):
            raise
        raise InputError(f"{path}: malformed header line ({err})") from err
    file_cell, origin = _box(path, bounds, tilt)
    c = resolve_cell(path, file_cell, cell)
    data = _atoms(path, lines, atoms_at, natoms, style)
    meta = {"format": "lammps"} if style == "sphere" else {"format": "lammps", "atom_style": style}
    return packing_from_arrays(path, data[:, 2:5] - origin, 0.5 * data[:, 1], c, meta)
