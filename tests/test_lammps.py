"""export-lammps: the files, the refusals, and (marked ``lammps``) D_e re-measured by LAMMPS."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
import types

import numpy as np
import pytest

from micromacro import links, read_packing
from micromacro.cli import main
from micromacro.core.packing import Packing
from micromacro.engines.lammps import bond_coefficients, check_lammps, lammps_files, remeasure
from micromacro.errors import InputError
from micromacro.io import write_packing
from tests.lattices import random_dense
from tests.test_engines import POLY

needs_lammps = pytest.mark.skipif(
    importlib.util.find_spec("lammps") is None, reason="the lammps package is not installed"
)


@pytest.fixture(scope="module")
def cube():
    return random_dense(200, seed=1)


@pytest.fixture(scope="module")
def poly():
    return read_packing(POLY)


def test_bond_coefficients_by_hand(poly):
    net = links(poly, 1.3, link_rule="paper")
    c = bond_coefficients(net, 2.0, 0.5, 0.3, 0.7)
    A, L = net.area[0], net.length[0]
    I = A * A / (4 * math.pi)  # πr⁴/4 with A = πr²
    assert c[0] == pytest.approx([2.0 * A, 0.5 * A, 0.7 * 0.5 * 2 * I / L, 0.3 * 2.0 * I / L])


def test_files(poly, tmp_path):
    net = links(poly, 1.3, link_rule="paper")
    data, script = lammps_files(poly, net, 1.0, 0.2, 0.0, 0.0, tmp_path)
    text = data.read_text()
    assert f"{poly.n} atoms" in text and f"{net.count} bonds" in text
    assert "Atoms # bpm/sphere" in text and "0.0 0.0 0.0 xy xz yz" in text
    types = len(np.unique(net.area))  # no moments: one type per cross-section
    assert f"{types} bond types" in text
    inp = script.read_text()
    assert inp.count("bond_coeff ") == types and "normalize yes" in inp
    assert "break no smooth no" in inp and "comm_modify vel yes cutoff" in inp


def test_refusals(cube, poly):
    H = np.diag(cube.cell.matrix) * np.eye(3)
    H[1, 0] = 1.0  # a not along x: not LAMMPS's triclinic form
    cases = [
        (links(poly, 1.3, link_rule="yade-cpm"), "--link-rule paper"),
        (links(poly, 1.3, link_rule="gap"), "--link-rule paper"),
        (links(poly, network="voronoi"), "--link-rule paper"),
        (links(Packing(cube.positions @ (H / H[0, 0]).T, H, 1.0), 1.3), "upper triangular"),
        # upper triangular but a_x, b_y < 0: the data file's box "0 -C xlo xhi" (was written)
        (
            links(Packing(cube.positions, np.diag([-1.0, -1.0, 1.0]) @ H.T, 1.0), 1.3),
            "a_x, b_y, c_z > 0",
        ),
    ]
    for net, remedy in cases:
        with pytest.raises(InputError, match=remedy) as err:
            check_lammps(net)
        assert "\n" not in str(err.value)


def test_missing_lammps_gives_the_install_command(poly, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "lammps", None)
    argv = ["export-lammps", str(POLY), "--rint-ratio", "1.3", "--ks-kn", "0.2", "--run"]
    assert main([*argv, "-o", str(tmp_path / "out")]) == 2
    assert "pip install 'micromacro[lammps]'" in capsys.readouterr().err
    assert (tmp_path / "out" / "data.bpm").exists()


def _fake_lammps(monkeypatch, error: BaseException) -> None:
    """A ``lammps`` module whose LAMMPS fails: at start-up (OSError) or on the files."""

    class Lammps:
        def __init__(self, cmdargs=None):
            if isinstance(error, OSError):
                raise error

        def file(self, path):
            raise error

        def close(self):
            pass

    module = types.ModuleType("lammps")
    module.lammps = Lammps  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "lammps", module)


@pytest.mark.parametrize(
    "error, said",
    [
        # pip install lammps without the MPICH wheel (NOTES-engines.md)
        (OSError("libmpi.so.12: cannot open shared object file: No such file or directory"),
         "pip install 'micromacro[lammps]'"),
        # a LAMMPS built without the BPM package
        (Exception("ERROR: Unrecognized atom style 'bpm/sphere' (src/atom.cpp:764)\n"
                   "Last input line: atom_style bpm/sphere"),
         "LAMMPS failed on the files in "),
    ],
)  # fmt: skip
def test_a_failing_lammps_is_one_line(tmp_path, monkeypatch, capsys, error, said):
    """A LAMMPS that cannot start (exit 1, 'OSError: libmpi.so.12 ...' without the
    install command) or that fails on the files (a traceback) is one line, exit 2."""
    _fake_lammps(monkeypatch, error)
    argv = ["export-lammps", str(POLY), "--rint-ratio", "1.3", "--ks-kn", "0.2", "--run"]
    assert main([*argv, "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("micromacro: error: ") and said in err
    assert str(error).splitlines()[0] in err
    assert not (tmp_path / "out" / "result.json").exists()


@pytest.mark.lammps
@needs_lammps
def test_lammps_remeasures_unequal_radii(poly, tmp_path):
    net = links(poly, 1.3, link_rule="paper")
    lammps_files(poly, net, 1.0, 0.2, 0.0, 0.0, tmp_path)
    k = {"kn": 1.0, "ks": 0.2, "kb_kn": 0.0, "kt_ks": 0.0}
    assert remeasure(poly, net, k, tmp_path)["relative_difference"] < 1e-4


@pytest.mark.lammps
@needs_lammps
def test_cli_run_with_moment_springs(cube, tmp_path, capsys):
    path = tmp_path / "cube.txt"
    write_packing(cube, path)
    argv = ["export-lammps", str(path), "--rint-ratio", "1.3", "--ks-kn", "0.2",
            "--kb-kn", "0.5", "--kt-ks", "0.3", "-o", str(tmp_path / "out"), "--run"]  # fmt: skip
    assert main(argv) == 0
    assert "max|D - D_micromacro| / max|D_micromacro| = " in capsys.readouterr().out
    result = json.loads((tmp_path / "out" / "result.json").read_text())
    assert np.array(result["D_lammps"]).shape == (6, 6) and result["relative_difference"] < 1e-4


@pytest.mark.lammps
@needs_lammps
def test_lammps_remeasures_a_triclinic_cell(cube, tmp_path):
    F = np.eye(3)
    F[0, 1], F[0, 2], F[1, 2] = 0.2, 0.1, -0.15  # H = F C: LAMMPS's upper-triangular form
    tri = Packing(cube.positions @ F.T, F @ cube.cell.matrix, 1.0)
    net = links(tri, 1.2)
    lammps_files(tri, net, 1.0, 0.3, 0.0, 0.0, tmp_path)
    k = {"kn": 1.0, "ks": 0.3, "kb_kn": 0.0, "kt_ks": 0.0}
    assert remeasure(tri, net, k, tmp_path)["relative_difference"] < 1e-4


def test_calibrate_engine_lammps_prints_the_coefficients():
    from micromacro.engines import EngineModel, engine_parameters

    out = engine_parameters("lammps-bpm", EngineModel(2.0, 0.4, 1.3, kb_kn=0.5), warn=False)
    assert out.mismatch is None and "normalize yes" in out.text
    assert "Kr = 2.0*A" in out.text and "Kb = 1.0*A^2/(4*pi*L)" in out.text
    bad = engine_parameters(
        "lammps-bpm", EngineModel(2.0, 0.4, 1.3, link_rule="gap", psd="u"), warn=False
    )
    assert "different model" in bad.mismatch


def test_export_lammps_data_file_reads_back(poly, tmp_path):
    """data.bpm (atom_style bpm/sphere, the name LAMMPS's convention gives) was read as
    x y z r text and refused; it is the packing, found by content and read by its style."""
    net = links(poly, 1.3, link_rule="paper")
    data, _ = lammps_files(poly, net, 1.0, 0.2, 0.0, 0.0, tmp_path)
    back = read_packing(data)
    assert back.meta["atom_style"] == "bpm/sphere" and back.cell == poly.cell
    assert np.allclose(back.positions, poly.positions, rtol=0, atol=1e-12)
    assert np.array_equal(back.radii, poly.radii)
