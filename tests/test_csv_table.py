"""CSV tables of spheres (micromacro.io.csv_table): named columns, separators, errors."""

from __future__ import annotations

import numpy as np
import pytest

from micromacro import InputError
from micromacro.generate.compaction import pack
from micromacro.io import read_any, write_any


@pytest.fixture(scope="module")
def packing():
    return pack(30, seed=4, radius=0.5)


def _rows(p, fmt=repr):
    return [[fmt(float(v)) for v in (*x, r)] for x, r in zip(p.positions, p.radii)]


def _same(a, b):
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.radii, b.radii)
    assert a.cell == b.cell


def test_named_columns_in_any_order_with_units_and_diameters(packing, tmp_path):
    """PFC's or a spreadsheet's export: id first, units in brackets, diameters."""
    lines = ['"ID","Diameter [mm]","Z [mm]","pos_x","Y"']
    for k, (x, y, z, r) in enumerate(_rows(packing)):
        lines.append(f"{k + 7},{2 * float(r)!r},{z},{x},{y}")
    path = tmp_path / "balls.csv"
    path.write_text("\n".join(lines) + "\n")
    _same(read_any(path, cell=packing.cell), packing)


def test_semicolons_and_tabs_with_decimal_commas(packing, tmp_path):
    for sep, ext in ((";", ".csv"), ("\t", ".tsv")):
        body = [sep.join(v.replace(".", ",") for v in row) for row in _rows(packing)]
        path = tmp_path / f"eu{ext}"
        path.write_text(sep.join(["x", "y", "z", "r"]) + "\n" + "\n".join(body) + "\n")
        _same(read_any(path, cell=packing.cell), packing)


def test_without_a_header_row_the_columns_are_x_y_z_r(packing, tmp_path):
    path = tmp_path / "plain.csv"
    cell = " ".join(map(repr, packing.cell.header_values()))
    body = "\n".join(",".join(row) + "," for row in _rows(packing))  # trailing commas
    path.write_text(f"# cell {cell}\n# n: {packing.n}\n{body}\n")
    _same(read_any(path), packing)
    path.write_text("\n".join("1," + ",".join(row) for row in _rows(packing)))
    with pytest.raises(InputError, match=r"plain.csv:1: 5 column\(s\) and no header row"):
        read_any(path, cell=packing.cell)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("id,px,py,pz,radius\n1,0,0,0,1\n", r":1: no column for x, y, z in the header"),
        ("x,y,z\n1,1,1\n", r":1: no column for radius"),
        ("x,y,z,r,diameter\n1,1,1,1,2\n", r":1: both a radius and a diameter column"),
        ("x,X,y,z,r\n1,1,1,1,1\n", r":1: two columns give x"),
        ("x,y,z,r\n1,1,1,1\n2,2,two,1\n", r":3: expected numbers in the x, y, z and size"),
        ("x,y,z,r\n1,1,1\n", r":2: expected numbers"),
        ("x,y,z,r\n1,1,nan,1\n", r":2: NaN or inf"),
        ("# n: 3\nx,y,z,r\n1,1,1,1\n", r"says n: 3 but the file has 1"),
        ("x,y,z,r\n", r"no particles"),
        ("1 1 1 1\n", r":1: no tab, ';' or ',' in the first row"),
        ("# cell 10\n# cell 10\nx,y,z,r\n", r":2: a second '# cell' line"),
    ],
)
def test_bad_tables_are_one_line_errors(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        read_any(path, cell=10.0)


def test_no_cell_is_an_error_naming_the_ways_to_give_one(tmp_path):
    path = tmp_path / "nocell.csv"
    path.write_text("x,y,z,r\n1,1,1,1\n")
    with pytest.raises(InputError, match="no '# cell' line"):
        read_any(path)


def test_written_table_is_a_plain_csv_with_comment_lines(packing, tmp_path):
    for ext, sep in ((".csv", ","), (".tsv", "\t")):
        path = tmp_path / f"w{ext}"
        write_any(packing, path)
        lines = path.read_text().splitlines()
        data = [line for line in lines if not line.startswith("#")]
        assert data[0] == sep.join("xyzr") and len(data) == packing.n + 1
        values = np.array([[float(v) for v in line.split(sep)] for line in data[1:]])
        assert np.array_equal(values[:, :3], packing.positions)
        assert read_any(path).meta["seed"] == "4"


def test_cli_reads_a_csv_as_it_reads_the_text_file(packing, tmp_path, capsys):
    from micromacro.cli import main

    results = []
    for ext in (".txt", ".csv"):
        write_any(packing, tmp_path / f"p{ext}")
        out = tmp_path / f"p{ext}.json"
        args = ["homogenize", str(tmp_path / f"p{ext}"), "--rint-ratio", "1.6", "--ks-kn", "0.2"]
        assert main([*args, "--json", str(out), "--quiet"]) in (None, 0)
        results.append(__import__("json").loads(out.read_text())["D"])
    assert np.array_equal(results[0], results[1])
