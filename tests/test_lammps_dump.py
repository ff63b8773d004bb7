"""LAMMPS dump files (micromacro.io.lammps_dump): boxes, columns, snapshots, bad files,
and (marked ``lammps``) dumps written by LAMMPS itself, restricted and general triclinic,
against the general-triclinic data file LAMMPS read them from."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

import micromacro as mm
from micromacro.cli import main
from micromacro.errors import InputError
from micromacro.io import read_any, write_any
from tests.test_engines import POLY

needs_lammps = pytest.mark.skipif(
    importlib.util.find_spec("lammps") is None, reason="the lammps package is not installed"
)

ATOMS = "1 1 1.0 1.0 1.0 0.5\n2 1 3.0 3.0 3.0 0.5\n"


def _dump(box: str, atoms: str = ATOMS, columns: str = "id type x y z radius", n: int = 2):
    return (
        f"ITEM: TIMESTEP\n100\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS {box}\n"
        f"ITEM: ATOMS {columns}\n{atoms}"
    )


def _write(tmp_path, text, name="p.dump"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def poly():
    return mm.read_packing(POLY)


def test_orthogonal_box_with_an_origin(tmp_path):
    path = _write(tmp_path, _dump("pp pp pp\n-2 4\n0 8\n1 11", columns="id type x y z radius"))
    p = read_any(path)
    assert p.cell.kind == "orthorhombic" and np.array_equal(np.diag(p.cell.matrix), [6, 8, 10])
    assert np.allclose(p.positions, [[3, 1, 0], [5, 3, 2]]) and np.all(p.radii == 0.5)


def test_restricted_triclinic_bounds_are_the_bounding_box(tmp_path):
    # a = (6, 0, 0), b = (2, 8, 0), c = (-1, 3, 10), origin 0: xlo_bound = min(0, 2, -1, 1)
    box = "xy xz yz pp pp pp\n-1 8 2\n0 11 -1\n0 10 3"  # lo_bound hi_bound, then xy, xz, yz
    p = read_any(_write(tmp_path, _dump(box)))
    assert np.array_equal(p.cell.matrix, [[6, 2, -1], [0, 8, 3], [0, 0, 10]])
    assert np.allclose(p.positions, [[1, 1, 1], [3, 3, 3]])


def test_general_triclinic_box(tmp_path):
    box = "abc origin pp pp pp\n0 6 0 1\n-8 0 0 2\n0 0 10 3"  # a along y, b along -x
    atoms = "1 1 2 3 4 0.5\n2 1 -1 5 6 0.5\n"
    with pytest.warns(UserWarning, match="wrapped"):  # (-2, 3, 3) is outside
        p = read_any(_write(tmp_path, _dump(box, atoms)))
    assert np.array_equal(p.cell.matrix, [[0, -8, 0], [6, 0, 0], [0, 0, 10]])
    expected = p.cell.wrap(np.array([[1.0, 1, 1], [-2, 3, 3]]))
    assert np.allclose(p.positions, expected)


def test_scaled_centres_diameters_and_shuffled_ids(tmp_path):
    box = "xy xz yz pp pp pp\n0 12 2\n0 8 0\n0 10 0"
    atoms = "7 0.75 0.5 0.5 2.0 1\n3 0.25 0.25 0.1 1.0 1\n"
    p = read_any(_write(tmp_path, _dump(box, atoms, "id xs ys zs diameter type")))
    H = np.array([[10.0, 2, 0], [0, 8, 0], [0, 0, 10]])
    assert np.array_equal(p.cell.matrix, H)
    assert np.allclose(p.positions, [H @ [0.25, 0.25, 0.1], H @ [0.75, 0.5, 0.5]])
    assert np.array_equal(p.radii, [0.5, 1.0])  # id 3 first, radius = diameter / 2


def test_the_last_snapshot_is_read(tmp_path):
    first = _dump("pp pp pp\n0 10\n0 10\n0 10")
    last = _dump("pp pp pp\n0 12\n0 12\n0 12", "1 1 2 2 2 0.5\n2 1 6 6 6 0.5\n3 1 9 9 9 0.5\n", n=3)
    p = read_any(_write(tmp_path, first + last))
    assert p.n == 3 and p.cell.kind == "cube" and float(p.cell.matrix[0, 0]) == 12


def test_unwrapped_centres_are_wrapped(tmp_path):
    atoms = "1 1 11.0 -1.0 1.0 0.5\n2 1 3.0 3.0 3.0 0.5\n"
    with pytest.warns(UserWarning):
        p = read_any(
            _write(tmp_path, _dump("pp pp pp\n0 10\n0 10\n0 10", atoms, "id type xu yu zu radius"))
        )
    assert np.allclose(p.positions[0], [1, 9, 1])


@pytest.mark.parametrize(
    ("box", "columns", "atoms", "n", "match"),
    [
        ("pp ff pp\n0 10\n0 10\n0 10", "id x y z radius", None, 2, "pp pp pp"),
        ("pp pp pp\n0 10\n0 10\n0 10", "id type x y z", None, 2, "no radius"),
        ("pp pp pp\n0 10\n0 10\n0 10", "id type vx vy vz radius", None, 2, "no centres"),
        ("pp pp pp\n0 10\n0 10\n0 10", "id type x y z radius", None, 3, "says 3"),
        ("pp pp pp\n0 10\n0 10\n0 10", "id type x y z radius", None, 1, "says 1"),
        ("pp pp pp\n0 10\n0 ten\n0 10", "id type x y z radius", None, 2, "expected 2 numbers"),
        (
            "pp pp pp\n0 10\n0 10\n0 10",
            "id type x y z radius",
            "1 1 1 1 1 0.5\n2 1 3 3\n",
            2,
            "malformed",
        ),
    ],
)
def test_bad_dumps_are_one_line_errors(tmp_path, box, columns, atoms, n, match):
    text = _dump(box, ATOMS if atoms is None else atoms, columns, n)
    with pytest.raises(InputError, match=match) as err:
        read_any(_write(tmp_path, text))
    assert "\n" not in str(err.value)


def test_a_file_without_snapshots(tmp_path):
    with pytest.raises(InputError, match="no 'ITEM: TIMESTEP'"):
        read_any(_write(tmp_path, "1 2 3 4\n"))


def test_write_refuses_a_cell_lammps_cannot_hold(poly, tmp_path):
    Q = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])  # a along y
    with pytest.raises(InputError, match="rotate the packing"):
        write_any(poly.transformed(Q), tmp_path / "p.dump")


def test_cli_reads_a_dump(poly, tmp_path, capsys):
    write_any(poly, tmp_path / "p.dump")
    assert (
        main(["homogenize", str(tmp_path / "p.dump"), "--rint-ratio", "1.3", "--ks-kn", "0.2"]) == 0
    )
    out = capsys.readouterr().out
    D = mm.homogenize(mm.links(poly, rint_ratio=1.3), kn=1.0, ks=0.2).D
    assert f"{D[0, 0]:.5g}" in out


def _lammps_dumps(poly, tmp_path):
    """LAMMPS reads a general-triclinic data file of ``poly`` (cell sheared and rotated)
    and writes it back as dumps: restricted x y z, scaled xs ys zs, general abc."""
    from scipy.spatial.transform import Rotation

    from micromacro.engines.lammps import _lammps

    H = poly.cell.matrix @ np.array([[1.0, 0.3, -0.2], [0, 1, 0.25], [0, 0, 1]])
    Q = Rotation.from_euler("xyz", [20, -35, 50], degrees=True).as_matrix()
    G, origin = Q @ H, np.array([1.0, -2.0, 0.5])
    frac = poly.cell.fractional(poly.positions) % 1.0
    x = frac @ G.T + origin
    lines = ["general", "", f"{poly.n} atoms", "1 atom types", ""]
    lines += [" ".join(repr(float(v)) for v in G[:, k]) + f" {a}vec" for k, a in enumerate("abc")]
    lines += [" ".join(repr(float(v)) for v in origin) + " abc origin", "", "Atoms # sphere", ""]
    lines += [
        f"{i + 1} 1 {float(2 * poly.radii[i])!r} 1.0 " + " ".join(repr(float(v)) for v in x[i])
        for i in range(poly.n)
    ]
    (tmp_path / "g.data").write_text("\n".join(lines) + "\n")
    lmp = _lammps()(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    fmt = "modify format float %.17g"
    try:
        for cmd in (
            "atom_style sphere",
            "boundary p p p",
            f"read_data {tmp_path / 'g.data'}",
            f"write_dump all custom {tmp_path / 'r.dump'} id type x y z radius {fmt}",
            f"write_dump all custom {tmp_path / 's.lammpstrj'} id xs ys zs diameter {fmt}",
            f"write_dump all custom {tmp_path / 'g.dump'} id x y z radius {fmt} triclinic/general yes",
        ):
            lmp.command(cmd)
    finally:
        lmp.close()
    return frac, H, G


@needs_lammps
@pytest.mark.lammps
def test_dumps_written_by_lammps(poly, tmp_path):
    frac, H, G = _lammps_dumps(poly, tmp_path)
    D = mm.homogenize(mm.links(mm.Packing(frac @ H.T, cell=H, radii=poly.radii), 1.4), 1.0, 0.3).D
    for name, cell in (("r.dump", None), ("s.lammpstrj", None), ("g.dump", G), ("g.data", G)):
        p = read_any(tmp_path / name)
        if cell is not None:  # the general frame: the cell vectors as given
            assert np.allclose(p.cell.matrix, cell, rtol=0, atol=1e-12)
        else:  # LAMMPS's restricted form of the same cell: the same lengths and angles
            assert np.allclose(p.cell.matrix.T @ p.cell.matrix, H.T @ H, rtol=1e-12, atol=1e-10)
        d = (p.cell.fractional(p.positions) - frac + 0.5) % 1.0 - 0.5
        assert np.abs(d).max() < 1e-12 and np.allclose(p.radii, poly.radii, rtol=1e-15)
        Dp = mm.homogenize(mm.links(p, 1.4), 1.0, 0.3)
        if cell is None:  # the same frame up to LAMMPS's rotation: compare invariants
            assert np.isclose(
                Dp.E_mean,
                mm.homogenize(
                    mm.links(mm.Packing(frac @ H.T, cell=H, radii=poly.radii), 1.4), 1.0, 0.3
                ).E_mean,
                rtol=1e-9,
            )
        else:
            Q = G @ np.linalg.inv(H)
            ref = mm.Packing(frac @ H.T, cell=H, radii=poly.radii).transformed(Q)
            assert np.allclose(
                Dp.D,
                mm.homogenize(mm.links(ref, 1.4), 1.0, 0.3).D,
                rtol=0,
                atol=1e-9 * np.abs(D).max(),
            )
