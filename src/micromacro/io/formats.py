"""Packing file formats besides the core ``x y z r`` text: LAMMPS data and VTK.

* ``.txt``, ``.dat``, ``.xyzr`` – the core text format (:func:`~micromacro.packing.read_packing`,
  :func:`~micromacro.packing.write_packing`); YADE's ``export.text`` output carries no
  cell line and needs ``cell=C``.
* ``.data``, ``.lmp``, ``.lammps`` – LAMMPS data file, ``atom_style sphere``
  (``Atoms # sphere`` lines ``id type diameter density x y z``: LAMMPS stores the
  *diameter*; density is written as 1). The box must be a cube.
* ``.vtp`` – VTK XML PolyData (points + vertices, point array ``radius``, field array
  ``cell``) for ParaView, through the ``vtk`` package (optional dependency).
* ``.vtu`` – VTK XML UnstructuredGrid of vertex cells through ``meshio`` (point arrays
  ``radius`` and ``cell``, as meshio writes no field data), for when ``vtk`` is missing.

Every writer is atomic: the file appears complete or not at all. Everything read is
validated by :class:`~micromacro.packing.Packing`; problems raise InputError.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from micromacro.core.packing import Packing, read_packing, validate_positions, write_packing
from micromacro.errors import InputError
from micromacro.util import atomic_write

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
]

TEXT = (".txt", ".dat", ".xyzr")
LAMMPS = (".data", ".lmp", ".lammps")
FORMATS = {
    **{e: "text" for e in TEXT},
    **{e: "lammps" for e in LAMMPS},
    ".vtp": "vtp",
    ".vtu": "vtu",
}


def _kind(path: Path) -> str:
    ext = path.suffix.lower()
    if ext not in FORMATS:
        raise InputError(
            f"{path}: unknown packing format {ext or '(no extension)'!r}; "
            f"use one of {', '.join(sorted(FORMATS))}"
        )
    return FORMATS[ext]


def read_any(path: str | os.PathLike, cell: float | None = None) -> Packing:
    """Read a packing, format by extension; ``cell`` for files without a cell (YADE text)."""
    path = Path(path)
    kind = _kind(path)
    if kind == "text":
        return read_packing(path, cell=cell)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    return {"lammps": read_lammps, "vtp": read_vtp, "vtu": read_vtu}[kind](path, cell=cell)


def write_any(packing: Packing, path: str | os.PathLike) -> None:
    """Write ``packing`` atomically, format by extension."""
    path = Path(path)
    kind = _kind(path)
    if kind == "text":
        write_packing(packing, path, header=_flat_meta(packing.meta))
        return
    {"lammps": write_lammps, "vtp": write_vtp, "vtu": write_vtu}[kind](packing, path)


def _flat_meta(meta: dict) -> dict:
    """Header-friendly meta: nested values as compact JSON on one line."""
    out = {}
    for k, v in meta.items():
        out[k] = json.dumps(v, sort_keys=True) if isinstance(v, (dict, list, tuple)) else v
    return out


def _cell_check(path: Path, file_cell: float | None, cell: float | None) -> float:
    if file_cell is None and cell is None:
        raise InputError(f"{path}: no cell edge in the file; pass it (--cell C)")
    if (
        file_cell is not None
        and cell is not None
        and not math.isclose(file_cell, cell, rel_tol=1e-12)
    ):
        raise InputError(f"{path}: file says cell {file_cell} but {cell} was given")
    return float(file_cell if file_cell is not None else cell)


def _packing(path: Path, pos: np.ndarray, radii: np.ndarray, c: float, meta: dict) -> Packing:
    if pos.shape[0] == 0:
        raise InputError(f"{path}: no particles")
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(radii))):
        raise InputError(f"{path}: NaN or inf in positions or radii")
    if np.any(radii <= 0):
        raise InputError(f"{path}: radii must be positive")
    r0 = float(radii[0])
    if np.any(np.abs(radii - r0) > 1e-9 * r0):
        raise InputError(
            f"{path}: radii range from {radii.min():g} to {radii.max():g}; "
            "only equal radii are supported yet"
        )
    meta = dict(meta)
    meta.setdefault("source", str(path))
    p = Packing(pos, c, r0, meta)
    validate_positions(p)
    return p


@contextlib.contextmanager
def _atomic_path(path: Path) -> Iterator[Path]:
    """A temporary file name beside ``path`` (same suffix), renamed onto it on success."""
    directory = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=directory)
    except OSError as exc:
        raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


# ---------------------------------------------------------------------------
# LAMMPS data, atom_style sphere
# ---------------------------------------------------------------------------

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


def write_lammps(packing: Packing, path: str | os.PathLike) -> None:
    """LAMMPS data file, ``atom_style sphere``: ``id type diameter density x y z``."""
    path = Path(path)
    C = packing.cell
    title = "micromacro packing " + json.dumps(
        {
            k: v
            for k, v in packing.meta.items()
            if k in ("seed", "protocol", "version", "packing_fraction")
        },
        sort_keys=True,
    )
    head = [
        title,
        "",
        f"{packing.n} atoms",
        "1 atom types",
        "",
        f"0.0 {C!r} xlo xhi",
        f"0.0 {C!r} ylo yhi",
        f"0.0 {C!r} zlo zhi",
        "",
        "Atoms # sphere",
        "",
    ]
    body = np.empty((packing.n, 7))
    body[:, 0] = np.arange(1, packing.n + 1)
    body[:, 1] = 1
    body[:, 2] = 2.0 * packing.radius
    body[:, 3] = 1.0
    body[:, 4:] = packing.positions
    try:
        with atomic_write(path, "w") as fh:
            fh.write("\n".join(head) + "\n")
            np.savetxt(fh, body, fmt=["%d", "%d", "%.17g", "%.17g", "%.17g", "%.17g", "%.17g"])
    except OSError as exc:
        raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None


def read_lammps(path: str | os.PathLike, cell: float | None = None) -> Packing:
    """Read a LAMMPS data file written with ``atom_style sphere`` (cubic box)."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read ({exc})") from None
    natoms = None
    bounds: dict[str, tuple[float, float]] = {}
    atoms_at = None
    for k, raw in enumerate(lines[1:], start=1):
        line = raw.split("#", 1)[0].strip()
        parts = line.split()
        if not parts:
            continue
        if len(parts) == 2 and parts[1] == "atoms":
            natoms = int(parts[0])
        elif len(parts) == 4 and parts[2] in ("xlo", "ylo", "zlo"):
            bounds[parts[2][0]] = (float(parts[0]), float(parts[1]))
        elif len(parts) >= 6 and parts[3] == "xy":
            if any(float(t) != 0.0 for t in parts[:3]):
                raise InputError(f"{path}: triclinic box; only cubic cells are supported")
        elif parts[0] == "Atoms":
            style = raw.split("#", 1)[1].strip() if "#" in raw else "sphere"
            if style and style != "sphere":
                raise InputError(f"{path}: Atoms section style {style!r}; expected 'sphere'")
            atoms_at = k
            break
    if natoms is None or atoms_at is None:
        raise InputError(f"{path}: not a LAMMPS data file (no 'N atoms' line or no Atoms section)")
    rows = []
    for k in range(atoms_at + 1, len(lines)):
        line = lines[k].split("#", 1)[0].strip()
        if not line:
            if len(rows) >= natoms:
                break
            continue
        if line.split()[0] in _SECTIONS:
            break
        parts = line.split()
        if len(parts) not in (7, 10):
            raise InputError(
                f"{path}:{k + 1}: expected 'id type diameter density x y z [ix iy iz]'"
            )
        try:
            rows.append([float(t) for t in parts[:7]])
        except ValueError:
            raise InputError(f"{path}:{k + 1}: malformed atom line {lines[k].strip()!r}") from None
    if len(rows) != natoms:
        raise InputError(f"{path}: header says {natoms} atoms, Atoms section has {len(rows)}")
    file_cell = None
    origin = np.zeros(3)
    if bounds:
        if set(bounds) != {"x", "y", "z"}:
            raise InputError(f"{path}: box bounds incomplete")
        edges = [bounds[a][1] - bounds[a][0] for a in "xyz"]
        if not (
            math.isclose(edges[0], edges[1], rel_tol=1e-12)
            and math.isclose(edges[0], edges[2], rel_tol=1e-12)
        ):
            raise InputError(f"{path}: box {edges} is not a cube; only cubic cells are supported")
        file_cell = edges[0]
        origin = np.array([bounds[a][0] for a in "xyz"])
    c = _cell_check(path, file_cell, cell)
    data = np.asarray(rows)
    data = data[np.argsort(data[:, 0], kind="stable")]
    return _packing(path, data[:, 4:7] - origin, 0.5 * data[:, 2], c, {"format": "lammps"})


# ---------------------------------------------------------------------------
# VTK
# ---------------------------------------------------------------------------


def _vtk():
    try:
        from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
        from vtkmodules.vtkCommonCore import vtkDoubleArray, vtkPoints, vtkStringArray
        from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
        from vtkmodules.vtkIOXML import vtkXMLPolyDataReader, vtkXMLPolyDataWriter
    except ImportError:
        raise InputError(
            ".vtp needs the 'vtk' package (pip install vtk); or write .vtu, which uses meshio"
        ) from None
    return dict(
        numpy_to_vtk=numpy_to_vtk,
        vtk_to_numpy=vtk_to_numpy,
        vtkDoubleArray=vtkDoubleArray,
        vtkPoints=vtkPoints,
        vtkStringArray=vtkStringArray,
        vtkCellArray=vtkCellArray,
        vtkPolyData=vtkPolyData,
        reader=vtkXMLPolyDataReader,
        writer=vtkXMLPolyDataWriter,
    )


def write_vtp(packing: Packing, path: str | os.PathLike) -> None:
    """VTK XML PolyData: one vertex per sphere, point array ``radius``, field ``cell``."""
    path = Path(path)
    v = _vtk()
    pos = np.ascontiguousarray(packing.positions, dtype=np.float64)
    pts = v["vtkPoints"]()
    pts.SetDataTypeToDouble()
    pts.SetData(v["numpy_to_vtk"](pos, deep=True))
    n = packing.n
    from vtkmodules.util.numpy_support import numpy_to_vtkIdTypeArray

    verts = v["vtkCellArray"]()  # one vertex cell per sphere: offsets 0..n, connectivity 0..n-1
    verts.SetData(
        numpy_to_vtkIdTypeArray(np.arange(n + 1, dtype=np.int64), deep=True),
        numpy_to_vtkIdTypeArray(np.arange(n, dtype=np.int64), deep=True),
    )
    poly = v["vtkPolyData"]()
    poly.SetPoints(pts)
    poly.SetVerts(verts)
    rad = v["numpy_to_vtk"](np.full(n, packing.radius), deep=True)
    rad.SetName("radius")
    poly.GetPointData().AddArray(rad)
    poly.GetPointData().SetActiveScalars("radius")
    cell = v["vtkDoubleArray"]()
    cell.SetName("cell")
    cell.InsertNextValue(packing.cell)
    poly.GetFieldData().AddArray(cell)
    meta = v["vtkStringArray"]()
    meta.SetName("meta")
    meta.InsertNextValue(json.dumps(packing.meta, sort_keys=True, default=str))
    poly.GetFieldData().AddArray(meta)
    w = v["writer"]()
    w.SetInputData(poly)
    w.SetDataModeToBinary()
    w.SetWriteToOutputString(True)
    if not w.Write():
        raise InputError(f"{path}: VTK writer failed")
    text = w.GetOutputString()
    try:
        with atomic_write(path, "w") as fh:
            fh.write(text)
    except OSError as exc:
        raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None


def read_vtp(path: str | os.PathLike, cell: float | None = None) -> Packing:
    """Read a .vtp point cloud with a ``radius`` point array (and ``cell`` field)."""
    path = Path(path)
    v = _vtk()
    r = v["reader"]()
    if not r.CanReadFile(str(path)):
        raise InputError(f"{path}: not a readable VTK PolyData file")
    r.SetFileName(str(path))
    r.Update()
    poly = r.GetOutput()
    if poly is None or poly.GetPoints() is None:
        raise InputError(f"{path}: no points")
    pos = np.array(v["vtk_to_numpy"](poly.GetPoints().GetData()), dtype=np.float64)
    arr = poly.GetPointData().GetArray("radius")
    if arr is None:
        raise InputError(f"{path}: no 'radius' point array")
    radii = np.array(v["vtk_to_numpy"](arr), dtype=np.float64)
    fc = poly.GetFieldData().GetAbstractArray("cell")
    file_cell = float(fc.GetValue(0)) if fc is not None else None
    meta = {"format": "vtp"}
    m = poly.GetFieldData().GetAbstractArray("meta")
    if m is not None:
        with contextlib.suppress(ValueError):
            meta.update(json.loads(m.GetValue(0)))
    return _packing(path, pos, radii, _cell_check(path, file_cell, cell), meta)


def write_vtu(packing: Packing, path: str | os.PathLike) -> None:
    """VTK XML UnstructuredGrid of vertex cells via meshio (``radius``, field ``cell``)."""
    import meshio

    path = Path(path)
    mesh = meshio.Mesh(
        np.asarray(packing.positions, dtype=np.float64),
        [("vertex", np.arange(packing.n, dtype=np.int64)[:, None])],
        # meshio's vtu writer drops field data: C goes in a constant point array
        point_data={
            "radius": np.full(packing.n, packing.radius),
            "cell": np.full(packing.n, packing.cell),
        },
    )
    try:
        with _atomic_path(path) as tmp:
            meshio.write(tmp, mesh, file_format="vtu", binary=True, compression=None)
    except OSError as exc:
        raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None


def read_vtu(path: str | os.PathLike, cell: float | None = None) -> Packing:
    """Read a .vtu point cloud written by :func:`write_vtu` (or any with ``radius``)."""
    import meshio

    path = Path(path)
    try:
        mesh = meshio.read(path, file_format="vtu")
    except Exception as exc:  # meshio raises many types on malformed files
        raise InputError(f"{path}: cannot read as .vtu ({exc.__class__.__name__})") from None
    if "radius" not in mesh.point_data:
        raise InputError(f"{path}: no 'radius' point array")
    fc = mesh.point_data.get("cell", mesh.field_data.get("cell"))
    file_cell = float(np.ravel(fc)[0]) if fc is not None and np.size(fc) else None
    return _packing(
        path,
        np.asarray(mesh.points, dtype=np.float64),
        np.asarray(mesh.point_data["radius"], dtype=np.float64).ravel(),
        _cell_check(path, file_cell, cell),
        {"format": "vtu"},
    )
