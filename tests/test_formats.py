"""Tests of micromacro.io (issue 3, point 5): round trips, LAMMPS diameters,
YADE text with a given cell, atomic writes, bad files."""

import os

import numpy as np
import pytest

import micromacro as mm
from micromacro import read_packing
from micromacro.errors import InputError
from micromacro.generate.compaction import pack
from micromacro.io import read_any, write_any


@pytest.fixture(scope="module")
def packing():
    return pack(80, seed=5, radius=0.75)


needs_vtk = pytest.mark.skipif(
    __import__("importlib").util.find_spec("vtk") is None, reason="vtk not installed"
)
EXTS = [
    ".txt",
    ".dat",
    ".data",
    ".lmp",
    ".dump",
    ".csv",
    ".tsv",
    ".xyz",
    ".vtu",
    pytest.param(".vtp", marks=needs_vtk),
]


@pytest.mark.parametrize("ext", EXTS)
def test_round_trip(packing, tmp_path, ext):
    path = tmp_path / f"p{ext}"
    write_any(packing, path)
    back = read_any(path)
    assert np.array_equal(back.positions, packing.positions)  # bit-exact
    assert back.cell == packing.cell and back.radius == packing.radius
    assert [f.name for f in tmp_path.iterdir()] == [path.name]  # no temporary left


def test_text_header_keeps_provenance(packing, tmp_path):
    path = tmp_path / "p.txt"
    write_any(packing, path)
    meta = read_any(path).meta
    assert (
        meta["seed"] == "5"
        and meta["protocol"] == "jam"
        and meta["version"] == packing.meta["version"]
    )
    assert '"phi_start": 0.7' in meta["options"]


def test_lammps_stores_diameter(packing, tmp_path):
    path = tmp_path / "p.data"
    write_any(packing, path)
    text = path.read_text()
    assert "Atoms # sphere" in text and f"{packing.n} atoms" in text
    rows = [l.split() for l in text.split("Atoms # sphere", 1)[1].strip().splitlines()]
    assert len(rows) == packing.n and all(len(r) == 7 for r in rows)
    assert {float(r[2]) for r in rows} == {2 * packing.radius}  # diameter column


def test_lammps_shifted_box_and_shuffled_ids(tmp_path):
    text = """LAMMPS data file

2 atoms
1 atom types

-5 5 xlo xhi
-5 5 ylo yhi
-5 5 zlo zhi

Atoms # sphere

2 1 2.0 1.0 1.0 0.0 0.0 0 0 0
1 1 2.0 1.0 -2.0 0.0 0.0 0 0 0

Velocities

1 0 0 0 0 0 0
2 0 0 0 0 0 0
"""
    path = tmp_path / "in.lmp"
    path.write_text(text)
    p = read_any(path)
    assert p.cell == 10.0 and p.radius == 1.0
    np.testing.assert_allclose(p.positions, [[3.0, 5.0, 5.0], [6.0, 5.0, 5.0]])


def test_lammps_general_triclinic_data_file(tmp_path):
    """LAMMPS >= 2024 data files may give any cell vectors (avec, bvec, cvec, abc origin)."""
    text = (
        "general\n\n2 atoms\n1 atom types\n\n0 6 0 avec\n-8 0 0 bvec\n1 0 10 cvec\n"
        "1 2 3 abc origin\n\nAtoms # sphere\n\n1 1 1.0 1 2 4 5\n2 1 1.0 1 -2 6 6\n"
    )
    path = tmp_path / "g.data"
    path.write_text(text)
    with pytest.warns(UserWarning, match="wrapped"):  # (-3, 4, 3) is outside
        p = read_any(path)
    assert np.array_equal(p.cell.matrix, [[0, -8, 1], [6, 0, 0], [0, 0, 10]])
    assert np.allclose(p.positions, p.cell.wrap(np.array([[1.0, 2, 2], [-3, 4, 3]])))
    path.write_text(text.replace("1 0 10 cvec\n", ""))
    with pytest.raises(InputError, match="box incomplete"):
        read_any(path)


def test_lammps_reads_orthorhombic_and_rejects_bad_diameters(tmp_path):
    base = "t\n\n1 atoms\n\n0 4 xlo xhi\n0 4 ylo yhi\n0 {z} zlo zhi\n\nAtoms # sphere\n\n1 1 {d} 1 1 1 1\n"
    bad = tmp_path / "a.data"
    bad.write_text(base.format(z=5, d=2))
    p = read_any(bad)
    assert p.cell.kind == "orthorhombic" and p.volume == 80.0
    bad.write_text(base.format(z=4, d=-2))
    with pytest.raises(InputError, match="positive"):
        read_any(bad)


@pytest.mark.parametrize("density", ["0", "-1", "nan"])
def test_lammps_density_must_be_positive(tmp_path, density):
    """LAMMPS refuses a sphere of density <= 0 ("Invalid density in Atoms section"); such a
    column is a charge or a molecule id of another atom style (an 'Atoms' line without its
    '# style' hint, e.g. full: id mol type q x y z), which was read as diameters and gave a
    result of the wrong radii with exit status 0."""
    path = tmp_path / "full.data"
    path.write_text(
        "t\n\n2 atoms\n\n0 4 xlo xhi\n0 4 ylo yhi\n0 4 zlo zhi\n\nAtoms\n\n"
        f"1 1 1 {density} 1 1 1\n2 1 1 {density} 3 3 3\n"
    )
    with pytest.raises(InputError, match=r"full.data:11: density .*atom_style sphere"):
        read_any(path)


def test_diameters_in_the_radius_column_are_named(packing, tmp_path):
    """A text file of another tool with x y z d: the heavy-overlap error says the radii may
    be diameters (it only asked whether the cell was the packing's own)."""
    path = tmp_path / "d.txt"
    write_any(packing, path)
    lines = [
        l if l.startswith("#") else " ".join(l.split()[:3] + [repr(2 * float(l.split()[3]))])
        for l in path.read_text().splitlines()
    ]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match="overlap heavily.*are the radii diameters"):
        read_any(path)


def test_yade_text_needs_cell(tmp_path):
    path = tmp_path / "yade.txt"
    path.write_text("#format x_y_z_r\n1.0 1.0 1.0 1.0\n4.0 4.0 4.0 1.0\n6.5 1.0 1.0 1.0\n")
    with pytest.raises(InputError, match="--cell"):
        read_any(path)
    p = read_any(path, cell=8.0)
    assert p.n == 3 and p.cell == 8.0 and p.radius == 1.0
    with pytest.raises(InputError, match="but"):
        write_any(p, tmp_path / "with_cell.txt")
        read_any(tmp_path / "with_cell.txt", cell=9.0)


def _point_vtu(path, points, **point_data):
    """A .vtu of vertex cells at ``points`` with these point arrays (no cell array)."""
    import meshio

    cells = [("vertex", np.arange(len(points))[:, None])]
    meshio.write(path, meshio.Mesh(points, cells, point_data=point_data), file_format="vtu")


def test_vtu_without_cell_needs_cell(packing, tmp_path):
    path = tmp_path / "plain.vtu"
    _point_vtu(path, packing.positions, radius=np.full(packing.n, packing.radius))
    with pytest.raises(InputError, match="cell"):
        read_any(path)
    assert read_any(path, cell=packing.cell).n == packing.n


def test_unknown_extension_and_missing_file(packing, tmp_path):
    with pytest.raises(InputError, match="unknown packing format"):
        write_any(packing, tmp_path / "p.bin")
    with pytest.raises(InputError, match="no such file"):
        read_any(tmp_path / "missing.data")
    with pytest.raises(InputError, match="cannot write"):
        write_any(packing, tmp_path / "no" / "dir" / "p.data")


@pytest.mark.parametrize("ext", [".data", ".vtu", ".txt"])
def test_failed_write_leaves_nothing(packing, tmp_path, monkeypatch, ext):
    path = tmp_path / f"p{ext}"
    path.write_text("old content")

    def boom(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savetxt", boom)
    import meshio

    monkeypatch.setattr(meshio, "write", boom)
    with pytest.raises((InputError, OSError)):
        write_any(packing, path)
    assert path.read_text() == "old content"  # previous file intact
    assert sorted(os.listdir(tmp_path)) == [path.name]  # no temporary left


# ---------------------------------------------------------------------------
# issue 14: damaged or ambiguous files give one clear error
# ---------------------------------------------------------------------------

GOOD_BODY = "1 1 1 1\n4 4 4 1\n"


def _write(tmp_path, text, name="p.txt"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("n", [1, 3, 2000])
def test_text_sphere_count_must_match_the_header(tmp_path, n):
    import micromacro as mm

    path = _write(tmp_path, f"# cell 8\n# n: {n}\n" + GOOD_BODY)
    with pytest.raises(InputError, match=f"header says n: {n} but the file has 2 sphere"):
        mm.read_packing(path)
    ok = _write(tmp_path, "# cell 8\n# n: 2\n" + GOOD_BODY, "ok.txt")
    assert mm.read_packing(ok).n == 2


def test_text_two_cell_lines_are_refused(tmp_path):
    path = _write(tmp_path, "# cell 8\n# cell 9\n" + GOOD_BODY)
    with pytest.raises(
        InputError, match=r"p.txt:2: a second '# cell' line \(the first is line 1\)"
    ):
        read_any(path)


@pytest.mark.parametrize("line", ["# cell abc", "# cell: abc", "# cell = 8x", "# CELL 1 2 z"])
def test_text_cell_that_is_not_a_number(tmp_path, line):
    path = _write(tmp_path, line + "\n" + GOOD_BODY)
    with pytest.raises(InputError, match="is not a number"):
        read_any(path)


def test_text_comment_starting_with_cell_is_still_a_comment(tmp_path):
    path = _write(tmp_path, "# cell list built with skin 0.3 R\n# cell 8\n" + GOOD_BODY)
    assert read_any(path).cell == 8.0


@pytest.mark.parametrize("head", ["# cell 8\r\n", ""])
def test_text_with_a_utf8_byte_order_mark_is_read(tmp_path, head):
    """Windows editors and spreadsheets save "UTF-8" with a byte-order mark (as the
    sieve files of --psd, which are read so); the first line is then still a line."""
    import micromacro as mm

    path = tmp_path / "bom.txt"
    path.write_bytes(("\ufeff" + head + GOOD_BODY.replace("\n", "\r\n")).encode("utf-8"))
    plain = _write(tmp_path, "# cell 8\n" + GOOD_BODY, "plain.txt")
    back, ref = mm.read_packing(path, cell=None if head else 8.0), mm.read_packing(plain)
    assert back.cell == ref.cell and np.array_equal(back.positions, ref.positions)


@pytest.mark.parametrize("cell", ["1e300", "inf", "nan", "0", "-3"])
def test_text_absurd_cell_is_a_one_line_error(tmp_path, cell):
    path = _write(tmp_path, f"# cell {cell}\n1 1 1 1\n5e299 5e299 5e299 1\n")
    with pytest.raises(InputError, match="cell edge must be a positive number"):
        read_any(path)


@pytest.mark.parametrize("ext", [".data", ".vtu", pytest.param(".vtp", marks=needs_vtk)])
def test_read_packing_reads_every_format(packing, tmp_path, ext):
    import micromacro as mm

    path = tmp_path / f"p{ext}"
    write_any(packing, path)
    back = mm.read_packing(path)
    assert np.array_equal(back.positions, packing.positions) and back.cell == packing.cell


def test_random_bytes_as_vtu_give_an_input_error_not_sys_exit(tmp_path, capfd):
    path = tmp_path / "notvtk.vtu"
    path.write_bytes(np.random.default_rng(3).bytes(2000))
    with pytest.raises(InputError, match="cannot read as .vtu"):
        read_any(path)
    out, err = capfd.readouterr()
    assert out == "" and err == ""


@needs_vtk
def test_empty_xml_vtp_is_quiet(tmp_path, capfd):
    path = _write(
        tmp_path, '<?xml version="1.0"?>\n<VTKFile type="PolyData">\n</VTKFile>\n', "e.vtp"
    )
    with pytest.raises(InputError, match="no points"):
        read_any(path)
    out, err = capfd.readouterr()
    assert out == "" and err == ""


@pytest.mark.parametrize(
    "cell, radius", [(1e300, 1.0), (10.0, 1e-300), (1e120, 1e110), (float("nan"), 1.0)]
)
def test_packing_with_overflowing_volume_or_underflowing_radius_is_refused(cell, radius):
    """Issue 14.5/14.3: C³ or R³ that overflow or underflow gave tracebacks further on."""
    import micromacro as mm

    with pytest.raises(InputError, match="must be"):
        mm.Packing(np.array([[0.1, 0.2, 0.3]]), cell, radius)


@pytest.mark.parametrize("ext", EXTS)
def test_round_trip_keeps_per_particle_radii(tmp_path, ext):
    """Polydisperse packings: every format keeps the radii (bit-exact)."""
    from micromacro import Packing

    rng = np.random.default_rng(2)
    radii = rng.uniform(0.5, 1.5, 40)
    grid = np.stack(np.meshgrid(*[np.arange(4.0)] * 3, indexing="ij"), -1).reshape(-1, 3)[:40]
    p = Packing(5.0 * grid + rng.uniform(0, 1.0, (40, 3)), 20.0, radii=radii)
    path = tmp_path / f"p{ext}"
    write_any(p, path)
    back = read_any(path)
    assert not back.equal_radii
    assert np.array_equal(back.radii, p.radii) and back.radius == p.radius
    assert np.array_equal(back.positions, p.positions)


@pytest.mark.parametrize("ext", [".data", ".lmp", ".vtu", pytest.param(".vtp", marks=needs_vtk)])
def test_write_packing_writes_the_format_read_packing_reads(packing, tmp_path, ext):
    """write_packing(p, "p.vtu") wrote x y z r text into the .vtu file, which
    read_packing (by extension) then could not read: both now go by the extension."""
    import micromacro as mm

    path = tmp_path / f"p{ext}"
    mm.write_packing(packing, path)
    back = mm.read_packing(path)
    assert np.array_equal(back.positions, packing.positions) and back.cell == packing.cell
    assert not path.read_bytes().startswith(b"# micromacro packing")


def test_write_packing_header_is_for_the_text_format(packing, tmp_path):
    import micromacro as mm

    with pytest.raises(InputError, match="header"):
        mm.write_packing(packing, tmp_path / "p.data", header={"note": "x"})
    assert not (tmp_path / "p.data").exists()


@pytest.mark.parametrize("value", ["two\nlines", "one\r\n1 2 3 4", "x\n# cell 3"])
def test_text_header_value_with_a_line_break_reads_back(packing, tmp_path, value):
    """A header value with a line break wrote a file read_packing refused (or, with
    '1 2 3 4' on the next line, one more sphere): it is written as one JSON line."""
    import json

    import micromacro as mm

    path = tmp_path / "p.txt"
    mm.write_packing(packing, path, header={"note": value})
    back = mm.read_packing(path)
    assert back.n == packing.n and back.cell == packing.cell
    assert json.loads(back.meta["note"]) == value


@pytest.mark.parametrize("key", ["two words", "a\nb", "", "1st"])
def test_text_header_key_that_cannot_be_read_back_is_refused(packing, tmp_path, key):
    import micromacro as mm

    with pytest.raises(InputError, match="header key"):
        mm.write_packing(packing, tmp_path / "p.txt", header={key: 1})
    assert not (tmp_path / "p.txt").exists()


@pytest.mark.parametrize(
    "call",
    [
        lambda mm, p, path: mm.write_packing(path, p),  # arguments swapped
        lambda mm, p, path: mm.write_packing(p.positions, path),
        lambda mm, p, path: write_any(p.positions, path),
        lambda mm, p, path: mm.write_packing(p, path, header=[("a", 1)]),
        lambda mm, p, path: mm.read_packing(5),
    ],
)
def test_io_misuse_names_the_argument(packing, tmp_path, call):
    import micromacro as mm

    with pytest.raises(InputError, match="packing|header|path"):
        call(mm, packing, tmp_path / "p.txt")


# --- YADE's VTKRecorder: 'radii', float32 points, unwrapped centres, no cell --------------

H_YADE = np.array([[10.0, 2, 0], [0, 10, 1], [0, 0, 10]])  # O.cell.hSize: columns a, b, c


def _yade_like_vtu(path, packing):
    """A .vtu as YADE's VTKRecorder writes one: point array 'radii', float32 points
    (unwrapped: shifted by a cell vector here), no cell."""
    x = packing.positions + packing.cell.matrix[:, 1]  # one image over, along b
    _point_vtu(path, x.astype(np.float32), radii=np.asarray(packing.radii))


def test_yade_vtkrecorder_spheres_need_the_cell(packing, tmp_path):
    import micromacro as mm

    p = mm.Packing(
        packing.cell.fractional(packing.positions) @ H_YADE.T, cell=H_YADE, radius=packing.radius
    )
    path = tmp_path / "out-spheres.100.vtu"
    _yade_like_vtu(path, p)
    with pytest.raises(InputError, match="VTKRecorder.*columns of O.cell.hSize"):
        read_any(path)
    with pytest.warns(UserWarning, match="wrapped"):
        back = read_any(path, cell=H_YADE.T.ravel().tolist())  # a, b, c one after another
    d = (back.cell.fractional(back.positions) - p.cell.fractional(p.positions) + 0.5) % 1 - 0.5
    assert np.abs(d).max() < 1e-5 and np.array_equal(back.radii, p.radii)  # float32 points


def test_a_vtu_without_a_radius_array_names_what_it_has(packing, tmp_path):
    path = tmp_path / "p.vtu"
    _point_vtu(path, packing.positions, mass=np.ones(packing.n))
    with pytest.raises(InputError, match="no 'radius' .*'mass'"):
        read_any(path, cell=packing.cell)


def _pericell(path, H):
    """A pericell file as YADE's VTKRecorder writes it: hSize times the unit cube's corners."""
    import meshio

    corners = np.array(
        [[0, 0, 1], [0, 1, 1], [1, 1, 1], [1, 0, 1], [0, 0, 0], [0, 1, 0], [1, 1, 0], [1, 0, 0]]
    )
    points = (corners @ H.T).astype(np.float32)
    meshio.write(path, meshio.Mesh(points, [("hexahedron", np.arange(8)[None])]), file_format="vtu")


def test_yade_pericell_file_gives_the_cell(packing, tmp_path):
    import micromacro as mm

    p = mm.Packing(
        packing.cell.fractional(packing.positions) @ H_YADE.T, cell=H_YADE, radius=packing.radius
    )
    _yade_like_vtu(tmp_path / "out-spheres.7.vtu", p)
    _pericell(tmp_path / "out-pericell.7.vtu", H_YADE)
    with pytest.warns(UserWarning, match="wrapped"):
        back = read_any(tmp_path / "out-spheres.7.vtu")
    assert (
        np.array_equal(back.cell.matrix, H_YADE) and back.meta["cell_from"] == "out-pericell.7.vtu"
    )
    d = (back.cell.fractional(back.positions) - p.cell.fractional(p.positions) + 0.5) % 1 - 0.5
    assert np.abs(d).max() < 1e-5
    import meshio

    m = meshio.read(tmp_path / "out-pericell.7.vtu")
    m.points[2] += 1.0  # not a parallelepiped
    meshio.write(tmp_path / "out-pericell.7.vtu", m, file_format="vtu")
    with pytest.raises(InputError, match="not the corners"):
        read_any(tmp_path / "out-spheres.7.vtu")


@pytest.mark.yade
@pytest.mark.skipif(__import__("shutil").which("yade") is None, reason="yade is not on PATH")
def test_yade_vtkrecorder_output_is_read(tmp_path):
    """YADE itself records a sheared periodic cell (spheres and pericell): read alone, the
    spheres file gives the cell and the spheres of YADE's own text export of the scene."""
    import subprocess

    script = tmp_path / "rec.py"
    script.write_text(
        f"""from yade import pack, export
sp = pack.SpherePack()
sp.makeCloud(Vector3(0, 0, 0), Vector3(10, 10, 10), rMean=1.0, rRelFuzz=0.2, periodic=True,
             seed=1, hSize=Matrix3(10, 2, 0, 0, 10, 1, 0, 0, 10))
sp.toSimulation()
O.cell.hSize = Matrix3(10, 2, 0, 0, 10, 1, 0, 0, 10)  # toSimulation does not keep it
O.engines = [VTKRecorder(fileName='{tmp_path}/out-', recorders=['spheres', 'pericell'], iterPeriod=1)]
O.run(1, True)
export.text('{tmp_path}/spheres.txt')
print(*[O.cell.hSize.col(k)[i] for k in range(3) for i in range(3)], sep=',',
      file=open('{tmp_path}/cell.txt', 'w'))
"""
    )
    subprocess.run(["yade", "-n", "-x", str(script)], check=True, capture_output=True, timeout=300)
    cell = (tmp_path / "cell.txt").read_text().strip()
    assert cell == "10.0,0.0,0.0,2.0,10.0,0.0,0.0,1.0,10.0"
    vtu = read_any(tmp_path / "out-spheres.0.vtu")
    assert np.array_equal(vtu.cell.matrix, H_YADE)
    text = read_any(tmp_path / "spheres.txt", cell=[float(v) for v in cell.split(",")])
    # export.text writes 6 significant digits, VTKRecorder float32 points
    assert vtu.n == text.n and np.allclose(vtu.radii, text.radii, rtol=1e-5)
    d = (vtu.cell.fractional(vtu.positions) - vtu.cell.fractional(text.positions) + 0.5) % 1
    assert np.abs(d - 0.5).max() < 1e-5


_ATOMS = {
    "sphere": "1 1 2.0 1.0 1.0 1.0 1.0\n2 1 2.0 1.0 3.5 3.5 3.5 0 0 1\n",
    "granular": "1 1 2.0 1.0 1.0 1.0 1.0\n2 1 2.0 1.0 3.5 3.5 3.5\n",
    "bpm/sphere": "1 0 1 2.0 1.0 1.0 1.0 1.0\n2 0 1 2.0 1.0 3.5 3.5 3.5 0 0 1\n",
}


def _data_file(style: str, atoms: str) -> str:
    return f"title\n\n2 atoms\n1 atom types\n\n0 5 xlo xhi\n0 5 ylo yhi\n0 5 zlo zhi\n\nAtoms # {style}\n\n{atoms}"


@pytest.mark.parametrize("style", sorted(_ATOMS))
@pytest.mark.parametrize("name", ["p.data", "data.granite", "p.lmp"])
def test_lammps_atom_styles_with_diameters_and_data_dot_names(tmp_path, style, name):
    path = tmp_path / name
    path.write_text(_data_file(style, _ATOMS[style]))
    p = read_packing(path)
    assert p.n == 2 and p.radius == 1.0 and p.cell == mm.Cell(5.0)
    assert p.positions.tolist() == [[1.0, 1.0, 1.0], [3.5, 3.5, 3.5]]


@pytest.mark.parametrize(
    ("style", "atoms", "message"),
    [
        (
            "atomic",
            "1 1 1 1 1\n2 1 3 3 3\n",
            r"style 'atomic'; read are the styles with a diameter",
        ),
        ("hybrid", "1 1 1 1 1 2 1 0\n2 1 3 3 3 2 1 0\n", r"style 'hybrid'"),
        ("", _ATOMS["bpm/sphere"], r"bpm/sphere' file without its comment"),
        ("bpm/sphere", _ATOMS["sphere"], r"expected 'id molecule type diameter density x y z"),
    ],
)
def test_lammps_styles_without_diameters_are_refused_by_name(tmp_path, style, atoms, message):
    path = tmp_path / "p.data"
    path.write_text(_data_file(style, atoms).replace("Atoms # \n", "Atoms\n"))
    with pytest.raises(InputError, match=message):
        read_packing(path)


def test_unknown_extensions_are_sniffed(packing, tmp_path):
    """LAMMPS's data.NAME and dump.NAME; any other unknown extension stays text."""
    write_any(packing, tmp_path / "p.dump")
    (tmp_path / "dump.run1").write_bytes((tmp_path / "p.dump").read_bytes())
    write_any(packing, tmp_path / "p.data")
    (tmp_path / "data.run1").write_bytes((tmp_path / "p.data").read_bytes())
    write_any(packing, tmp_path / "p.txt")
    (tmp_path / "p.spheres").write_bytes((tmp_path / "p.txt").read_bytes())
    for name in ("dump.run1", "data.run1", "p.spheres"):
        back = read_packing(tmp_path / name)
        assert np.allclose(back.positions, packing.positions, rtol=0, atol=1e-12)


@pytest.mark.parametrize("start", [0, 1])
def test_an_id_column_first_is_named_not_read_as_x(packing, tmp_path, start):
    """'id x y z r' with whole radii: r was taken for YADE's clump id and the ids for x."""
    path = tmp_path / "ids.txt"
    rows = [
        f"{k + start} {x!r} {y!r} {z!r} 1" for k, (x, y, z) in enumerate(packing.positions.tolist())
    ]
    path.write_text(f"# cell {packing.cell.edge!r}\n" + "\n".join(rows) + "\n")
    with pytest.raises(
        InputError, match=rf"first column counts {start}, {start + 1}, .*particle ids"
    ):
        read_any(path)
