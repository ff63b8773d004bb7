"""The link network and what it carries as VTK XML PolyData (``.vtp``) for ParaView.

One file, readable by ParaView (and VisIt, PyVista) without plugins, written through
``vtk`` (:mod:`micromacro.io.vtk` imports it quietly):

* **points**: the N particles, then one *image point* per periodic link (the image
  x_j + kC of its far end, eq. 21), so that every link is drawn as its branch vector;
  point arrays ``radius``, ``particle`` (the particle's index; for an image, that of
  particle j), ``image`` (1 for image points), ``degree`` (links per particle) and, per
  load case, ``u_<case>`` (the non-affine displacement) and ``phi_<case>`` (the
  rotation), three components each (image points carry the values of their particle);
* **lines**: one per link, in the order of the :class:`~micromacro.core.network.LinkNetwork`;
  cell arrays ``i``, ``j``, ``periodic`` (1 for a link across a face), ``shift`` (k),
  ``length``, ``area``, ``normal`` and, per load case, ``FN_<case>`` (normal force,
  positive in tension), ``FS_<case>`` (shear force magnitude) and ``FSvec_<case>``
  (shear force vector), all acting on particle i (:mod:`micromacro.core.fields`); with
  moment springs also ``MT_<case>`` (twisting moment n·M, signed), ``MB_<case>``
  (bending moment magnitude) and ``Mvec_<case>`` (the moment M on particle i);
* **polygons** (tessellation networks, ``voronoi`` / ``laguerre``): one per link, its
  facet, after the lines; their vertices are extra points (``image`` = 2, ``particle`` =
  i, ``radius`` 0, the u, phi of particle i), drawn at x_i + (vertex − x_i) on particle
  i's side. The cell arrays run over the lines and then over the polygons (the same values
  for link l: its forces on the facet), with ``facet`` = 0 for a line, 1 for a polygon:
  *Threshold* on ``facet`` shows the facets coloured by ``FN_xx``;
* **field data**: ``cell`` (C, L_x L_y L_z or the 9 numbers of a, b, c) and ``meta`` (JSON: k_N, k_S, the link and area
  rules, R_int/R, the strain of each load case, the solver record).

Load cases are the six unit strains ``xx yy zz yz zx xy`` (engineering shear γ = 1) or
one given strain (arrays ``FN``, ``FS``, ``FSvec``, ``u``, ``phi`` without suffix).
Values are per unit strain and in the units of k_N, k_S and the radii. In ParaView:
*Glyph* (sphere, scale array ``radius``, scale factor 2) for the particles, *Tube* or
colouring the lines by ``FN_xx`` for the force chains, *Threshold* on ``image`` to hide
the image points.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from micromacro.core.cell import Cell
from micromacro.core.fields import NetworkFields, check_positions, network_fields
from micromacro.core.network import LinkNetwork
from micromacro.core.packing import Packing
from micromacro.errors import InputError
from micromacro.io.vtk import _atomic_path, _vtk, add_cell_and_meta, read_polydata

if TYPE_CHECKING:
    from micromacro.core.homogenization import Homogenization

__all__ = [
    "write_network_vtk",
    "read_network_vtk",
    "export_network_vtk",
    "write_result_vtk",
    "NetworkFile",
]


@dataclass(frozen=True)
class NetworkFile:
    """A network ``.vtp`` read back by :func:`read_network_vtk`.

    Each parameter is kept as the attribute of the same name.

    Parameters
    ----------
    points : (P, 3) ndarray
        The particles, then the image points, then the facet vertices (module docstring).
    lines : (m, 2) ndarray of int
        The links, as point indices.
    point_data : dict of str to ndarray
        ``radius``, ``particle``, ``image``, ``degree``, ``u_<case>``, ``phi_<case>``.
    cell_data : dict of str to ndarray
        The arrays of the lines: ``i``, ``j``, ``periodic``, ``shift``, ``length``,
        ``area``, ``normal``, ``FN_<case>``, ``FS_<case>``, ``FSvec_<case>``, ...
    cell : Cell or None
        The periodic cell of the field data.
    meta : dict
        k_N, k_S, the rules, R_int/R, the load cases and their strains, the solver.
    polygons : tuple of two ndarrays or None, optional
        For a tessellation network the facets as (offsets (m + 1,), connectivity) point
        indices; None without.

    See Also
    --------
    read_network_vtk : makes it.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> import micromacro as mm
    >>> from micromacro.io.network_vtk import export_network_vtk, read_network_vtk
    >>> grid = np.indices((3, 3, 3)).reshape(3, -1).T * 2.0
    >>> packing = mm.Packing(grid, cell=6.0, radius=1.0)
    >>> net = mm.links(packing, rint_ratio=1.1)
    >>> path = os.path.join(tempfile.mkdtemp(), "net.vtp")
    >>> _ = export_network_vtk(path, packing, net, kn=1.0, ks=0.5)
    >>> back = read_network_vtk(path)
    >>> back.points.shape, back.lines.shape, back.cell, back.polygons is None
    ((54, 3), (81, 2), Cell(cube 6), True)
    """

    points: np.ndarray
    lines: np.ndarray
    point_data: dict[str, np.ndarray]
    cell_data: dict[str, np.ndarray]
    cell: Cell | None
    meta: dict
    polygons: tuple[np.ndarray, np.ndarray] | None = None


def _suffix(name: str) -> str:
    return f"_{name}" if name else ""


def _geometry(net: LinkNetwork, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points (particles, images, facet vertices), line connectivity (m, 2) and each
    point's particle."""
    positions = check_positions(net, positions)
    per = np.flatnonzero(net.periodic)
    images = positions[net.j[per]] + net.cell.images(net.shift[per])
    points = np.concatenate([positions, images])
    far = net.j.copy()
    far[per] = net.n_particles + np.arange(per.size)
    particle = np.concatenate([np.arange(net.n_particles), net.j[per]])
    if net.polygons is not None:
        verts, offsets = net.polygons
        owner = np.repeat(net.i, np.diff(offsets))  # particle i of each vertex's facet
        points = np.concatenate([points, positions[owner] + verts])
        particle = np.concatenate([particle, owner])
    return points, np.stack([net.i, far], axis=1), particle


def _first_vertex(net: LinkNetwork) -> int:
    """Index of the first facet-vertex point (after the particles and the images)."""
    return net.n_particles + int(net.periodic.sum())


def _point_arrays(net: LinkNetwork, fields: NetworkFields, particle: np.ndarray) -> dict:
    """Point arrays: radius, particle, image, degree, u_<case>, phi_<case>."""
    kind = (np.arange(particle.size) >= net.n_particles).astype(np.uint8)
    radius = np.asarray(net.radii, dtype=np.float64)[particle]
    kind[_first_vertex(net) :] = 2  # facet vertices: no sphere drawn
    radius[_first_vertex(net) :] = 0.0
    out: dict[str, np.ndarray] = {
        "radius": radius,
        "particle": particle.astype(np.int64),
        "image": kind,
        "degree": net.degree[particle].astype(np.int64),
    }
    for c, name in enumerate(fields.names):
        out["u" + _suffix(name)] = fields.u[c][particle]
        out["phi" + _suffix(name)] = fields.phi[c][particle]
    return out


def _cell_arrays(net: LinkNetwork, fields: NetworkFields) -> dict:
    """Line arrays: i, j, periodic, shift, length, area, normal, FN/FS/FSvec_<case>."""
    out: dict[str, np.ndarray] = {
        "i": net.i.astype(np.int64),
        "j": net.j.astype(np.int64),
        "periodic": net.periodic.astype(np.uint8),
        "shift": net.shift.astype(np.int8),
        "length": net.length,
        "area": net.area,
        "normal": net.normal,
    }
    shear = fields.shear_magnitude
    for c, name in enumerate(fields.names):
        out["FN" + _suffix(name)] = fields.normal_force[c]
        out["FS" + _suffix(name)] = shear[c]
        out["FSvec" + _suffix(name)] = fields.shear_force[c]
        if fields.moment is not None:
            twist = np.einsum("mk,mk->m", fields.moment[c], net.normal)
            out["MT" + _suffix(name)] = twist
            out["MB" + _suffix(name)] = np.linalg.norm(
                fields.moment[c] - twist[:, None] * net.normal, axis=1
            )
            out["Mvec" + _suffix(name)] = fields.moment[c]
    if net.polygons is None:
        return out
    out = {k: np.concatenate([a, a]) for k, a in out.items()}  # lines, then polygons
    out["facet"] = np.repeat(np.array([0, 1], dtype=np.uint8), net.count)
    return out


def _meta(net: LinkNetwork, fields: NetworkFields, extra: dict | None) -> str:
    meta = {
        "kn": fields.kn,
        "ks": fields.ks,
        "kb_kn": fields.kb_kn,
        "kt_ks": fields.kt_ks,
        "link_rule": net.link_rule,
        "area_rule": net.area_rule,
        "rint_ratio": net.rint_ratio,
        "network": net.network,
        "load_cases": list(fields.names),
        "strains": fields.strains.tolist(),
        "solver": fields.solver,
        **(extra or {}),
    }
    return json.dumps(meta, sort_keys=True, default=str)


def _add(v: Any, data: Any, arrays: dict[str, np.ndarray]) -> None:
    for name, values in arrays.items():
        arr = v.np.numpy_to_vtk(np.ascontiguousarray(values), deep=True)
        arr.SetName(name)
        data.AddArray(arr)


def _polydata(v: Any, net: LinkNetwork, fields: NetworkFields, positions, extra) -> Any:
    """vtkPolyData of the network: points, lines, point/cell arrays, field data."""
    points, lines, particle = _geometry(net, positions)
    pts = v.Points()
    pts.SetDataTypeToDouble()
    pts.SetData(v.np.numpy_to_vtk(points, deep=True))
    cells = v.CellArray()
    cells.SetData(
        v.np.numpy_to_vtkIdTypeArray(np.arange(0, 2 * net.count + 1, 2, dtype=np.int64), deep=True),
        v.np.numpy_to_vtkIdTypeArray(lines.ravel().astype(np.int64), deep=True),
    )
    poly = v.PolyData()
    poly.SetPoints(pts)
    poly.SetLines(cells)
    if net.polygons is not None:
        offsets = net.polygons[1].astype(np.int64)
        facets = v.CellArray()
        facets.SetData(
            v.np.numpy_to_vtkIdTypeArray(offsets, deep=True),
            v.np.numpy_to_vtkIdTypeArray(_first_vertex(net) + np.arange(offsets[-1]), deep=True),
        )
        poly.SetPolys(facets)
    _add(v, poly.GetPointData(), _point_arrays(net, fields, particle))
    _add(v, poly.GetCellData(), _cell_arrays(net, fields))
    poly.GetPointData().SetActiveScalars("radius")
    add_cell_and_meta(v, poly, net.cell, _meta(net, fields, extra))
    return poly


def write_network_vtk(
    path: str | os.PathLike,
    net: LinkNetwork,
    fields: NetworkFields,
    positions: np.ndarray,
    *,
    meta: dict | None = None,
) -> None:
    """Write the network, its forces and the particle fields as ``.vtp`` (module docstring).

    The file appears complete or not at all.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.vtp`` file.
    net : LinkNetwork
        The links.
    fields : NetworkFields
        Their forces and the particle fields, from
        :func:`micromacro.core.fields.network_fields`.
    positions : (N, 3) ndarray
        The particle centres of the packing of ``net``.
    meta : dict, optional
        Entries added to the JSON ``meta`` field.

    Returns
    -------
    None

    Raises
    ------
    InputError
        A file that cannot be written.

    See Also
    --------
    export_network_vtk : solves the fields and writes them.
    read_network_vtk : the inverse.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> import micromacro as mm
    >>> from micromacro.io.network_vtk import read_network_vtk, write_network_vtk
    >>> grid = np.indices((3, 3, 3)).reshape(3, -1).T * 2.0
    >>> packing = mm.Packing(grid, cell=6.0, radius=1.0)
    >>> net = mm.links(packing, rint_ratio=1.1)
    >>> path = os.path.join(tempfile.mkdtemp(), "net.vtp")
    >>> from micromacro.core.fields import network_fields
    >>> fields = network_fields(net, 1.0, 0.5, positions=packing.positions)
    >>> write_network_vtk(path, net, fields, packing.positions, meta={"note": "simple cubic"})
    >>> read_network_vtk(path).meta["note"]
    'simple cubic'
    """
    path = Path(path)
    v = _vtk()
    w = v.Writer()
    w.SetInputData(_polydata(v, net, fields, positions, meta))
    w.SetDataModeToAppended()
    w.EncodeAppendedDataOff()  # raw binary: smaller and faster than base64
    try:
        with _atomic_path(path) as tmp:
            w.SetFileName(str(tmp))
            if not w.Write():
                raise InputError(f"{path}: VTK writer failed")
    except OSError as err:
        raise InputError(f"{path}: cannot write ({err.strerror or err})") from err


def _arrays(v: Any, data: Any) -> dict[str, np.ndarray]:
    out = {}
    for k in range(data.GetNumberOfArrays()):
        arr = data.GetArray(k)
        out[arr.GetName()] = np.array(v.np.vtk_to_numpy(arr))
    return out


def _cell_matrix(arr: Any) -> Cell | None:
    """The :class:`~micromacro.core.cell.Cell` of a ``cell`` field array (None without)."""
    if arr is None:
        return None
    values = [float(arr.GetValue(k)) for k in range(arr.GetNumberOfValues())]
    return Cell(values if len(values) > 1 else values[0])


def read_network_vtk(path: str | os.PathLike) -> NetworkFile:
    """Read a file of :func:`write_network_vtk` back (points, lines, arrays, ``meta``).

    Parameters
    ----------
    path : str or os.PathLike
        A network ``.vtp`` file.

    Returns
    -------
    NetworkFile
        Its points, lines, point and line arrays, cell, ``meta`` and facets.

    Raises
    ------
    InputError
        No such file, not a VTK PolyData file, or one without points or lines.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> import micromacro as mm
    >>> from micromacro.io.network_vtk import export_network_vtk, read_network_vtk
    >>> grid = np.indices((3, 3, 3)).reshape(3, -1).T * 2.0
    >>> packing = mm.Packing(grid, cell=6.0, radius=1.0)
    >>> net = mm.links(packing, rint_ratio=1.1)
    >>> path = os.path.join(tempfile.mkdtemp(), "net.vtp")
    >>> _ = export_network_vtk(path, packing, net, kn=1.0, ks=0.5)
    >>> back = read_network_vtk(path)
    >>> round(float(back.cell_data["FN_xx"].max()), 4), back.meta["kn"]
    (3.1416, 1.0)
    >>> read_network_vtk(path + ".missing")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    micromacro.errors.InputError: ...
    """
    path = Path(path)
    v, poly = read_polydata(path)
    if poly is None or poly.GetPoints() is None or poly.GetLines() is None:
        raise InputError(f"{path}: no points or lines (not a network file?)")
    conn = v.np.vtk_to_numpy(poly.GetLines().GetConnectivityArray())
    field = poly.GetFieldData()
    cell, meta = field.GetAbstractArray("cell"), field.GetAbstractArray("meta")
    lines = np.asarray(conn, dtype=np.int64).reshape(-1, 2)
    cell_data = _arrays(v, poly.GetCellData())
    polygons = None
    if poly.GetNumberOfPolys():
        cells = poly.GetPolys()
        offsets = np.asarray(v.np.vtk_to_numpy(cells.GetOffsetsArray()), dtype=np.int64)
        ids = np.asarray(v.np.vtk_to_numpy(cells.GetConnectivityArray()), dtype=np.int64)
        polygons = (offsets, ids)
        cell_data = {k: a[: len(lines)] for k, a in cell_data.items()}  # those of the lines
    return NetworkFile(
        points=np.array(v.np.vtk_to_numpy(poly.GetPoints().GetData()), dtype=np.float64),
        lines=lines,
        point_data=_arrays(v, poly.GetPointData()),
        cell_data=cell_data,
        cell=_cell_matrix(cell),
        meta=json.loads(meta.GetValue(0)) if meta is not None else {},
        polygons=polygons,
    )


def export_network_vtk(
    path: str | os.PathLike,
    packing: Packing,
    net: LinkNetwork,
    kn: float,
    ks: float,
    *,
    strain: np.ndarray | str | None = None,
    solver: str = "auto",
    kb_kn: float = 0.0,
    kt_ks: float = 0.0,
) -> NetworkFields:
    """Solve the fields of ``net`` (six unit strains, or ``strain``) and write them to ``path``.

    The one call behind ``micromacro homogenize … --vtk FILE [--strain …]``.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.vtp`` file.
    packing : Packing
        The packing of ``net`` (its positions).
    net : LinkNetwork
        The links.
    kn, ks : float
        The link stiffnesses k_N, k_S (eq. 3–4).
    strain : (6,) array_like or str, optional
        One strain exx, eyy, ezz, gyz, gzx, gxy (engineering shear; a string of six
        numbers separated by commas); default: the six unit strains.
    solver : str, optional
        The backend of :func:`micromacro.homogenize` (default ``"auto"``).
    kb_kn, kt_ks : float, optional
        The moment springs (default 0).

    Returns
    -------
    NetworkFields
        The fields written (:class:`~micromacro.core.fields.NetworkFields`).

    Raises
    ------
    InputError
        A bad strain or stiffness, a file that cannot be written.

    See Also
    --------
    write_result_vtk : the same with the stiffnesses of a result.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> import micromacro as mm
    >>> from micromacro.io.network_vtk import export_network_vtk, read_network_vtk
    >>> grid = np.indices((3, 3, 3)).reshape(3, -1).T * 2.0
    >>> packing = mm.Packing(grid, cell=6.0, radius=1.0)
    >>> net = mm.links(packing, rint_ratio=1.1)
    >>> path = os.path.join(tempfile.mkdtemp(), "net.vtp")
    >>> fields = export_network_vtk(path, packing, net, kn=1.0, ks=0.5, strain="0.001,0,0,0,0,0")
    >>> sorted(read_network_vtk(path).cell_data)[:4]
    ['FN', 'FS', 'FSvec', 'area']
    """
    positions = np.asarray(packing.positions)
    fields = network_fields(
        net, kn, ks, strain, positions=positions, solver=solver, kb_kn=kb_kn, kt_ks=kt_ks
    )
    write_network_vtk(path, net, fields, positions)
    return fields


def write_result_vtk(
    path: str | os.PathLike,
    result: Homogenization,
    packing: Packing,
    net: LinkNetwork,
    *,
    strain: np.ndarray | str | None = None,
    solver: str = "auto",
) -> NetworkFields:
    """Write the link network with its forces under ``result``'s k_N, k_S to ``path``.

    :func:`export_network_vtk` with the stiffnesses (and moment springs) of a result.
    The fields (link forces FN_xx, FS_xx, ..., particle non-affine displacements and
    rotations) are those of the six unit strains, or of ``strain``.
    ``micromacro homogenize … --vtk FILE`` calls it.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.vtp`` file.
    result : Homogenization
        The result whose k_N, k_S are used.
    packing : Packing
        The packing ``result`` was computed from.
    net : LinkNetwork
        The network ``result`` was computed from.
    strain : (6,) array_like or str, optional
        One strain exx, eyy, ezz, gyz, gzx, gxy; default the six unit strains.
    solver : str, optional
        The backend (default ``"auto"``).

    Returns
    -------
    NetworkFields
        The fields written.

    Raises
    ------
    InputError
        ``net`` is not the network of ``result``; as :func:`export_network_vtk`.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> import micromacro as mm
    >>> from micromacro.io.network_vtk import read_network_vtk, write_result_vtk
    >>> grid = np.indices((3, 3, 3)).reshape(3, -1).T * 2.0
    >>> packing = mm.Packing(grid, cell=6.0, radius=1.0)
    >>> net = mm.links(packing, rint_ratio=1.1)
    >>> path = os.path.join(tempfile.mkdtemp(), "net.vtp")
    >>> result = mm.homogenize(net, kn=1.0, ks=0.5)
    >>> _ = write_result_vtk(path, result, packing, net)
    >>> read_network_vtk(path).meta["ks"]
    0.5
    >>> write_result_vtk(path, result, packing, mm.links(packing, rint_ratio=1.45))
    Traceback (most recent call last):
    ...
    micromacro.errors.InputError: write_result_vtk: net is not the network this result was computed from
    """
    if net.count != result.links.get("count") or net.n_particles != result.input.get("N"):
        raise InputError("write_result_vtk: net is not the network this result was computed from")
    return export_network_vtk(
        path,
        packing,
        net,
        float(result.input["kn"]),
        float(result.input["ks"]),
        strain=strain,
        solver=solver,
        kb_kn=float(result.input.get("kb_kn", 0.0)),
        kt_ks=float(result.input.get("kt_ks", 0.0)),
    )
