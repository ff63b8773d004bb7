"""VTK point clouds: ``.vtp`` (XML PolyData, through ``vtk``) and ``.vtu`` (through ``meshio``).

* ``.vtp``: points + vertices, point array ``radius``, field arrays ``cell`` and
  ``meta`` (JSON), for ParaView; needs the optional ``vtk`` package.
* ``.vtu``: UnstructuredGrid of vertex cells, point arrays ``radius`` and ``cell``
  (meshio writes no field data), for when ``vtk`` is missing.

Foreign libraries stay quiet: VTK's error output is switched off while reading (our
checks give the one-line message), and a reader that calls ``sys.exit`` (meshio
does, on some malformed files) becomes an :class:`~micromacro.errors.InputError`.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import warnings
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from micromacro.core.cell import Cell
from micromacro.core.packing import Packing, packing_from_arrays, resolve_cell
from micromacro.errors import InputError
from micromacro.util import atomic_write, process_umask

__all__ = ["read_vtp", "write_vtp", "read_vtu", "write_vtu"]

#: point arrays holding the radius: this package's, and YADE's VTKRecorder's ("spheres")
RADIUS_ARRAYS = ("radius", "radii")
#: the message when a file has no cell (YADE's VTKRecorder writes none with the spheres)
NO_CELL = (
    "no cell in the file (YADE's VTKRecorder writes it into the pericell file: record "
    "'pericell' too, beside 'spheres'); pass it: --cell C, LX,LY,LZ or the cell vectors "
    "a, b, c one after another (the columns of O.cell.hSize, not the rows YADE prints)"
)


def _vtk() -> Any:
    """The ``vtkmodules`` pieces used here (one import, one error if vtk is missing)."""
    try:
        from vtkmodules.util import numpy_support
        from vtkmodules.vtkCommonCore import vtkDoubleArray, vtkObject, vtkPoints, vtkStringArray
        from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
        from vtkmodules.vtkIOXML import vtkXMLPolyDataReader, vtkXMLPolyDataWriter
    except ImportError as err:
        raise InputError(
            ".vtp needs the 'vtk' package (pip install vtk); or write .vtu, which uses meshio"
        ) from err
    return SimpleNamespace(
        np=numpy_support,
        DoubleArray=vtkDoubleArray,
        Object=vtkObject,
        Points=vtkPoints,
        StringArray=vtkStringArray,
        CellArray=vtkCellArray,
        PolyData=vtkPolyData,
        Reader=vtkXMLPolyDataReader,
        Writer=vtkXMLPolyDataWriter,
    )


@contextlib.contextmanager
def _vtk_quiet(v: Any) -> Iterator[None]:
    """Switch VTK's error and warning output off (restored afterwards)."""
    was = v.Object.GetGlobalWarningDisplay()
    v.Object.GlobalWarningDisplayOff()
    try:
        yield
    finally:
        v.Object.SetGlobalWarningDisplay(was)


def _poly(v: Any, packing: Packing) -> Any:
    """vtkPolyData of the packing: one vertex per sphere, ``radius``, ``cell``, ``meta``."""
    n = packing.n
    pts = v.Points()
    pts.SetDataTypeToDouble()
    pts.SetData(v.np.numpy_to_vtk(np.ascontiguousarray(packing.positions), deep=True))
    verts = v.CellArray()  # one vertex cell per sphere: offsets 0..n, connectivity 0..n-1
    verts.SetData(
        v.np.numpy_to_vtkIdTypeArray(np.arange(n + 1, dtype=np.int64), deep=True),
        v.np.numpy_to_vtkIdTypeArray(np.arange(n, dtype=np.int64), deep=True),
    )
    poly = v.PolyData()
    poly.SetPoints(pts)
    poly.SetVerts(verts)
    rad = v.np.numpy_to_vtk(np.asarray(packing.radii, dtype=np.float64), deep=True)
    rad.SetName("radius")
    poly.GetPointData().AddArray(rad)
    poly.GetPointData().SetActiveScalars("radius")
    add_cell_and_meta(v, poly, packing.cell, json.dumps(packing.meta, sort_keys=True, default=str))
    return poly


def add_cell_and_meta(v: Any, poly: Any, cell: Cell, meta: str) -> None:
    """Field data ``cell`` and ``meta`` (a JSON string) of a PolyData.

    ``cell`` holds the numbers of a text file's cell line: C (cube), L_x L_y L_z
    (orthorhombic) or the 9 numbers of the cell vectors a, b, c (the columns of H).
    """
    arr = v.DoubleArray()
    arr.SetName("cell")
    for value in cell.header_values():
        arr.InsertNextValue(value)
    poly.GetFieldData().AddArray(arr)
    text = v.StringArray()
    text.SetName("meta")
    text.InsertNextValue(meta)
    poly.GetFieldData().AddArray(text)


def write_vtp(packing: Packing, path: str | os.PathLike) -> None:
    """VTK XML PolyData: one vertex per sphere, point array ``radius``, field ``cell``."""
    path = Path(path)
    v = _vtk()
    w = v.Writer()
    w.SetInputData(_poly(v, packing))
    w.SetDataModeToBinary()
    w.SetWriteToOutputString(True)
    if not w.Write():
        raise InputError(f"{path}: VTK writer failed")
    try:
        with atomic_write(path, "w") as fh:
            fh.write(w.GetOutputString())
    except OSError as err:
        raise InputError(f"{path}: cannot write ({err.strerror or err})") from err


def _vtp_meta(path: Path, poly: Any) -> dict:
    """The ``meta`` field array (JSON) with ``format``; unreadable JSON is warned about."""
    meta: dict = {"format": "vtp"}
    m = poly.GetFieldData().GetAbstractArray("meta")
    if m is not None:
        try:
            meta.update(json.loads(m.GetValue(0)))
        except ValueError as err:
            warnings.warn(f"{path}: 'meta' field is not JSON ({err}); ignored", stacklevel=4)
    return meta


#: significant digits recorded for float32 centres (2^-24 ≈ 6e-8: about 7)
FLOAT32_DIGITS = 7


def read_polydata(path: Path) -> tuple[Any, Any]:
    """(vtk namespace, vtkPolyData) of an XML PolyData file, VTK's own logging silenced."""
    v = _vtk()
    r = v.Reader()
    with _vtk_quiet(v):
        if not r.CanReadFile(str(path)):
            raise InputError(f"{path}: not a readable VTK PolyData file")
        r.SetFileName(str(path))
        r.Update()
    return v, r.GetOutput()


def read_vtp(path: str | os.PathLike, cell: object | None = None) -> Packing:
    """Read a .vtp point cloud with a ``radius`` (or ``radii``) point array and a ``cell``
    field (or ``cell``)."""
    path = Path(path)
    v, poly = read_polydata(path)
    if poly is None or poly.GetPoints() is None:
        raise InputError(f"{path}: no points (empty or damaged VTK PolyData file)")
    raw = v.np.vtk_to_numpy(poly.GetPoints().GetData())
    pos = np.array(raw, dtype=np.float64)
    data = poly.GetPointData()
    names = [data.GetArrayName(k) for k in range(data.GetNumberOfArrays())]
    arr = data.GetArray(_radius_array(path, names))
    radii = np.array(v.np.vtk_to_numpy(arr), dtype=np.float64)
    fc = poly.GetFieldData().GetAbstractArray("cell")
    file_cell = None
    if fc is not None:
        file_cell = _cell_numbers(
            path, [float(fc.GetValue(k)) for k in range(fc.GetNumberOfValues())]
        )
    c = resolve_cell(path, file_cell, cell, NO_CELL)
    meta = _vtp_meta(path, poly)
    if raw.dtype == np.float32:
        meta["coordinate_digits"] = FLOAT32_DIGITS
    return packing_from_arrays(path, pos, radii, c, meta)


@contextlib.contextmanager
def _atomic_path(path: Path) -> Iterator[Path]:
    """A temporary file name beside ``path`` (same suffix), renamed onto it on success.

    For writers that take a file name, not a file object (meshio); the final file gets
    the mode the umask allows, as :func:`micromacro.util.atomic_write` gives.
    """
    directory = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=directory)
    except OSError as err:
        raise InputError(f"{path}: cannot write ({err.strerror or err})") from err
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~process_umask())  # mkstemp makes 0600; give the mode open() would
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def yade_pericell(path: Path) -> np.ndarray | None:
    """H of the cell YADE's VTKRecorder wrote beside a spheres file, or None.

    ``VTKRecorder(recorders=['spheres', 'pericell'])`` writes ``<prefix>spheres.<iter>.vtu``
    and ``<prefix>pericell.<iter>.vtu``, a hexahedron whose corners are hSize·(0,0,1),
    hSize·(0,1,1), hSize·(1,1,1), hSize·(1,0,1), 0, hSize·(0,1,0), hSize·(1,1,0),
    hSize·(1,0,0): the cell vectors are corners 7, 5 and 0 (float32, as its points)."""
    import meshio.vtu

    if "spheres" not in path.name:
        return None
    sibling = path.with_name(path.name.replace("spheres", "pericell", 1))
    if not sibling.is_file():
        return None
    try:
        P = np.asarray(meshio.vtu.read(str(sibling)).points, dtype=np.float64)
    except (Exception, SystemExit) as err:
        raise InputError(f"{sibling}: cannot read YADE's pericell file ({err})") from err
    if P.shape != (8, 3):
        raise InputError(f"{sibling}: a YADE pericell file has 8 corners, this one {len(P)}")
    H = np.column_stack([P[7], P[5], P[0]]) - P[4][:, None]
    corners = np.array(
        [[0, 0, 1], [0, 1, 1], [1, 1, 1], [1, 0, 1], [0, 0, 0], [0, 1, 0]] + [[1, 1, 0], [1, 0, 0]]
    )
    if not np.allclose(P - P[4], corners @ H.T, rtol=0, atol=1e-6 * np.abs(H).max()):
        raise InputError(f"{sibling}: its 8 points are not the corners of YADE's cell hSize")
    return H


def _radius_array(path: Path, names: list[str]) -> str:
    """The name of the radius point array among ``names``; InputError if there is none."""
    for name in RADIUS_ARRAYS:
        if name in names:
            return name
    raise InputError(
        f"{path}: no 'radius' (or YADE's 'radii') point array; it has "
        f"{', '.join(repr(n) for n in names) or 'none'}"
    )


def _cell_numbers(path: Path, values: list[float]) -> object:
    """The cell of a ``cell`` array's numbers (1, 3 or 9); InputError otherwise."""
    if len(values) not in (1, 3, 9):
        raise InputError(f"{path}: 'cell' array has {len(values)} values; expected 1, 3 or 9")
    return values[0] if len(values) == 1 else values


def _cell_points(packing: Packing) -> np.ndarray:
    """The ``cell`` point array of a .vtu: (N,) C for a cube, (N, 3) or (N, 9) otherwise."""
    values = packing.cell.header_values()
    if len(values) == 1:
        return np.full(packing.n, values[0])
    return np.tile(np.asarray(values), (packing.n, 1))


def write_vtu(packing: Packing, path: str | os.PathLike) -> None:
    """VTK XML UnstructuredGrid of vertex cells via meshio (``radius``, ``cell``)."""
    import meshio

    path = Path(path)
    mesh = meshio.Mesh(
        np.asarray(packing.positions, dtype=np.float64),
        [("vertex", np.arange(packing.n, dtype=np.int64)[:, None])],
        # meshio's vtu writer drops field data: the cell goes in a constant point array
        point_data={
            "radius": np.asarray(packing.radii, dtype=np.float64),
            "cell": _cell_points(packing),
        },
    )
    try:
        with _atomic_path(path) as tmp:
            meshio.write(tmp, mesh, file_format="vtu", binary=True, compression=None)
    except OSError as err:
        raise InputError(f"{path}: cannot write ({err.strerror or err})") from err


def read_vtu(path: str | os.PathLike, cell: object | None = None) -> Packing:
    """Read a .vtu point cloud written by :func:`write_vtu`, or any with a ``radius`` point
    array (``radii``: YADE's VTKRecorder; its cell comes from the ``pericell`` file beside
    the ``spheres`` one, :func:`yade_pericell`, or from ``cell``)."""
    import meshio.vtu

    path = Path(path)
    try:
        # meshio.read prints and calls sys.exit on some damaged files; its vtu reader raises
        mesh = meshio.vtu.read(str(path))
    except (Exception, SystemExit) as err:  # meshio raises many types on malformed files
        why = f"{err.__class__.__name__}: {err}" if str(err) else err.__class__.__name__
        raise InputError(f"{path}: cannot read as .vtu ({why})") from err
    radius = _radius_array(path, list(mesh.point_data))
    meta: dict[str, object] = {"format": "vtu"}
    fc = mesh.point_data.get("cell", mesh.field_data.get("cell"))
    file_cell = None
    if fc is not None and np.size(fc):
        fc = np.asarray(fc, dtype=np.float64)
        file_cell = _cell_numbers(
            path, (fc if fc.ndim == 1 else fc[0]).ravel()[: 1 if fc.ndim == 1 else None].tolist()
        )
    if file_cell is None and cell is None:
        file_cell = yade_pericell(path)
        if file_cell is not None:
            meta["cell_from"] = str(path.name.replace("spheres", "pericell", 1))
    if np.asarray(mesh.points).dtype == np.float32:  # YADE's VTKRecorder: 24-bit mantissa
        meta["coordinate_digits"] = FLOAT32_DIGITS
    return packing_from_arrays(
        path,
        np.asarray(mesh.points, dtype=np.float64),
        np.asarray(mesh.point_data[radius], dtype=np.float64).ravel(),
        resolve_cell(path, file_cell, cell, NO_CELL),
        meta,
    )
