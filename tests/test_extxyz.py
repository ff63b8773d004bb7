"""Extended XYZ files (micromacro.io.extxyz): OVITO's and ASE's, last frame, errors."""

from __future__ import annotations

import numpy as np
import pytest

import micromacro as mm
from micromacro import InputError
from micromacro.io import read_any


@pytest.fixture(scope="module")
def packing():
    return mm.pack(40, seed=2)


def _frame(p, props="species:S:1:pos:R:3:radius:R:1", extra="", origin=(0.0, 0.0, 0.0), size=1.0):
    lattice = " ".join(repr(float(v)) for v in p.cell.matrix.T.ravel())
    o = " ".join(map(repr, origin))
    lines = [str(p.n), f'Lattice="{lattice}" Properties={props} Origin="{o}" pbc="T T T" {extra}']
    for k, (x, r) in enumerate(zip(p.positions + np.asarray(origin), p.radii)):
        ids = f"{k + 1} " if "id:I:1" in props else ""
        lines.append(ids + "Si " + " ".join(map(repr, (*x.tolist(), size * float(r)))))
    return "\n".join(lines) + "\n"


def test_an_ovito_style_frame_with_origin_ids_and_capitalised_names(packing, tmp_path):
    path = tmp_path / "ovito.xyz"
    text = _frame(
        packing, "id:I:1:species:S:1:Position:R:3:Radius:R:1", "Time=5.0", (-3.0, 1.0, 2.0)
    )
    path.write_text(text)
    back = read_any(path)
    assert back.cell == packing.cell
    assert np.allclose(back.positions, packing.positions, rtol=0, atol=1e-12)
    assert np.array_equal(back.radii, packing.radii)


def test_the_last_frame_of_a_trajectory_and_diameters(packing, tmp_path):
    moved = packing.translated([1.0, 0.0, 0.0])
    first = _frame(packing)
    last = _frame(moved, "species:S:1:pos:R:3:diameter:R:1", size=2.0)
    path = tmp_path / "traj.extxyz"
    path.write_text(first + last)
    back = read_any(path)
    assert np.allclose(back.positions, moved.positions, rtol=0, atol=1e-12)
    assert np.allclose(back.radii, moved.radii)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "no frame"),
        ("3\ncomment\nX 0 0 0 1\n", "3 particles announced"),
        ("one\n", "expected a particle count"),
        ('1\nLattice="5 0 0 0 5 0 0 0 5" pbc="T T F"\nX 0 0 0\n', "needs a periodic cell"),
        ('1\nLattice="5 0 0 0 5 0 0 0 5"\nX 0 0 0\n', r"no radius:R:1 \(or diameter\) column"),
        (
            '1\nLattice="5 0 0 0 5 0 0 0 5" Properties=species:S:1:pos:R:3:radius:R:1\nX 0 0 0\n',
            "4 columns where Properties gives 5",
        ),
        (
            '1\nLattice="5 0 0 5" Properties=species:S:1:pos:R:3:radius:R:1\nX 0 0 0 1\n',
            "Lattice has 4",
        ),
        ("1\nProperties=species:S:1:pos:R:3:radius:R:1\nX 0 0 0 1\n", "no '# cell' line|cell"),
    ],
)
def test_bad_files_are_one_line_errors(tmp_path, text, message):
    path = tmp_path / "bad.xyz"
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        read_any(path)


def test_a_plain_xyz_of_spheres_takes_the_cell_from_the_command_line(packing, tmp_path):
    lines = [str(packing.n), "spheres"]
    lines += [
        f"X {x!r} {y!r} {z!r} {float(r)!r}"
        for (x, y, z), r in zip(packing.positions.tolist(), packing.radii)
    ]
    path = tmp_path / "plain.xyz"
    path.write_text(
        "\n".join(lines).replace("spheres", "Properties=species:S:1:pos:R:3:radius:R:1") + "\n"
    )
    assert read_any(path, cell=packing.cell).n == packing.n
