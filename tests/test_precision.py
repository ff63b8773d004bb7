"""Coordinates written with few digits (LAMMPS's default dump format, YADE's export.text:
6): links at the touching distance are decided by the rounding, and links() says so."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import micromacro as mm
from micromacro.core.packing import coordinate_digits


@pytest.fixture(scope="module")
def jammed():
    return mm.read_packing("examples/random500.txt")


def _write(p, path, fmt):
    lines = [f"# cell {p.cell.edge:{fmt}}"]
    lines += [" ".join(f"{v:{fmt}}" for v in (*x, r)) for x, r in zip(p.positions, p.radii)]
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize(("fmt", "digits"), [(".6g", 6), (".7g", 7), (".8g", 8), (".17g", None)])
def test_the_digits_of_a_file_are_recorded(jammed, tmp_path, fmt, digits):
    path = tmp_path / "p.txt"
    _write(jammed, path, fmt)
    assert mm.read_packing(path).meta.get("coordinate_digits") == digits


def test_six_digits_at_rint_ratio_1_warn_and_full_precision_does_not(jammed, tmp_path):
    """At f = 1 the 6-digit file keeps 784 of the 1465 links (and cannot carry load)."""
    path = tmp_path / "six.txt"
    _write(jammed, path, ".6g")
    six = mm.read_packing(path)
    with pytest.warns(UserWarning, match="written with 6 significant digits") as record:
        net = mm.links(six, 1.0)
    assert net.count < 0.9 * mm.links(jammed, 1.0).count
    suggested = float(str(record[0].message).split("use rint_ratio >= ")[1].split()[0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        far = mm.links(six, suggested * 1.0001)  # beyond the rounding: no warning
        mm.links(jammed, 1.0)  # full precision: none
    # the contacts are kept; a pair near the cutoff may still flip, as at any rint_ratio
    full = mm.links(jammed, suggested * 1.0001)
    assert abs(far.count - full.count) <= 0.005 * full.count
    E = [mm.homogenize(n, 1.0, 0.2).E_mean for n in (far, full)]
    assert E[0] == pytest.approx(E[1], rel=1e-2)


def test_a_lattice_written_with_short_decimals_is_not_rounded(tmp_path):
    grid = np.indices((4, 4, 4)).reshape(3, -1).T * 2.0 + 0.5
    path = tmp_path / "sc.txt"
    _write(mm.Packing(grid, 8.0, 1.0), path, "g")
    p = mm.read_packing(path)
    assert "coordinate_digits" not in p.meta
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert mm.links(p, 1.0).count == 3 * 64


def test_float32_centres_of_a_vtu_count_as_7_digits(jammed, tmp_path):
    meshio = pytest.importorskip("meshio")
    path = tmp_path / "yade-spheres.vtu"
    points = jammed.positions.astype(np.float32)
    cells = [("vertex", np.arange(jammed.n).reshape(-1, 1))]
    radii = np.asarray(jammed.radii, dtype=np.float32)
    meshio.Mesh(points, cells, point_data={"radii": radii}).write(path)
    p = mm.read_packing(path, cell=jammed.cell)
    assert p.meta["coordinate_digits"] == 7
    with pytest.warns(UserWarning, match="7 significant digits"):
        mm.links(p, 1.0)


def test_digits_of_values_needing_fewer_are_not_rounded_output():
    assert coordinate_digits(np.array([[1.5, 2.25, 0.125]])) is None  # 2-4 digits: None
    rng = np.random.default_rng(0)
    x = np.round(rng.uniform(1, 10, (100, 3)), 5)  # 6 significant digits
    assert coordinate_digits(x) == 6


def test_homogenize_json_keeps_the_warnings_it_printed(jammed, tmp_path, capsys):
    import json

    from micromacro.cli import main

    path, out = tmp_path / "six.txt", tmp_path / "out.json"
    _write(jammed, path, ".6g")
    argv = ["homogenize", str(path), "--rint-ratio", "1.00005", "--ks-kn", "0.2", "--quiet"]
    assert main([*argv, "--json", str(out)]) in (None, 0)
    kept = json.loads(out.read_text())["warnings"]
    assert len(kept) == 1 and "6 significant digits" in kept[0]
    assert kept[0] in capsys.readouterr().err
    full = tmp_path / "full.txt"
    mm.write_packing(jammed, full)
    argv[1] = str(full)
    assert main([*argv, "--json", str(out)]) in (None, 0)
    assert json.loads(out.read_text())["warnings"] == []
