"""The link network in VTK (io/network_vtk.py) and the fields behind it (core/fields.py).

The file is read back with plain ``vtk`` and its force arrays are checked against what
the solver must satisfy: equilibrium of every particle, the Love–Weber stress equal to
the columns of D_e from :func:`micromacro.homogenize`, and linearity in the strain.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

from micromacro import homogenize, links, pack, read_packing
from micromacro.conventions import VOIGT, VOIGT_COLS, VOIGT_ROWS
from micromacro.core.assembly import assemble
from micromacro.core.fields import love_weber, network_fields, parse_strain
from micromacro.core.rules import link_arms
from micromacro.core.solver import condense
from micromacro.errors import InputError
from micromacro.io.network_vtk import (
    export_network_vtk,
    read_network_vtk,
    write_network_vtk,
    write_result_vtk,
)

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "random500.txt"
KN, KS = 1.0, 0.2
STRAIN = np.array([1e-3, -2e-4, 0.0, 5e-4, 0.0, -3e-4])


def _read(path: Path) -> dict:
    """Points, line connectivity and every array of a .vtp, by plain vtk."""
    r = vtkXMLPolyDataReader()
    r.SetFileName(str(path))
    r.Update()
    poly = r.GetOutput()
    out = {
        "points": vtk_to_numpy(poly.GetPoints().GetData()),
        "lines": vtk_to_numpy(poly.GetLines().GetConnectivityArray()).reshape(-1, 2),
        "n_lines": poly.GetNumberOfLines(),
        "n_cells": poly.GetNumberOfCells(),
    }
    for data in (poly.GetPointData(), poly.GetCellData()):
        for k in range(data.GetNumberOfArrays()):
            out[data.GetArrayName(k)] = vtk_to_numpy(data.GetArray(k))
    return out


@pytest.fixture(scope="module")
def mono(tmp_path_factory):
    packing = read_packing(EXAMPLE)
    net = links(packing, 1.6)
    path = tmp_path_factory.mktemp("vtk") / "net.vtp"
    export_network_vtk(path, packing, net, KN, KS)
    return packing, net, _read(path)


@pytest.fixture(scope="module")
def poly_packing():
    return pack(300, seed=2, psd="uniform:0.3", threads=1)


def _forces(f: dict, case: str) -> tuple[np.ndarray, np.ndarray]:
    """Link force vectors (on i) of a load case and the link normals, from the file alone."""
    a, b = f["lines"][:, 0], f["lines"][:, 1]
    d = f["points"][b] - f["points"][a]
    n = d / np.linalg.norm(d, axis=1)[:, None]
    return f[f"FN_{case}"][:, None] * n + f[f"FSvec_{case}"], d


def test_geometry_and_link_arrays(mono):
    packing, net, f = mono
    N, per = packing.n, net.periodic
    assert f["n_lines"] == f["n_cells"] == net.count
    assert len(f["points"]) == N + per.sum()
    np.testing.assert_array_equal(f["radius"][:N], packing.radii)
    np.testing.assert_array_equal(f["image"], np.arange(len(f["points"])) >= N)
    np.testing.assert_array_equal(f["periodic"].astype(bool), per)
    np.testing.assert_array_equal(f["lines"][:, 0], net.i)
    np.testing.assert_array_equal(f["lines"][~per, 1], net.j[~per])
    far = f["lines"][per, 1]
    assert np.all(far >= N)  # periodic links end at their image point
    np.testing.assert_array_equal(f["particle"][far], net.j[per])
    d = f["points"][f["lines"][:, 1]] - f["points"][f["lines"][:, 0]]
    np.testing.assert_allclose(d, net.d, atol=1e-12 * packing.cell.edge)
    np.testing.assert_array_equal(f["length"], net.length)
    np.testing.assert_array_equal(f["area"], net.area)
    for case in VOIGT:
        np.testing.assert_allclose(f[f"FS_{case}"], np.linalg.norm(f[f"FSvec_{case}"], axis=1))
        np.testing.assert_array_equal(f[f"u_{case}"][far], f[f"u_{case}"][net.j[per]])
        assert f[f"phi_{case}"].shape == (len(f["points"]), 3)


def _check_equilibrium(net, f: dict, fixed: int) -> None:
    """Σ forces and Σ torques (rule's torque arms) ≈ 0 on every particle but the supported one."""
    r = np.asarray(net.radii)
    arms = link_arms(net.link_rule, net.length, r[net.i], r[net.j])
    N = net.n_particles
    for case in VOIGT:
        force, d = _forces(f, case)
        n = d / np.linalg.norm(d, axis=1)[:, None]
        torque = np.cross(n, force)
        net_f = np.zeros((N, 3))
        net_t = np.zeros((N, 3))
        np.add.at(net_f, net.i, force)
        np.add.at(net_f, net.j, -force)
        np.add.at(net_t, net.i, arms.t_i[:, None] * torque)
        np.add.at(net_t, net.j, arms.t_j[:, None] * torque)
        if f"Mvec_{case}" in f:  # moment springs: M on i, −M on j
            np.add.at(net_t, net.i, f[f"Mvec_{case}"])
            np.add.at(net_t, net.j, -f[f"Mvec_{case}"])
        scale = np.abs(force).max()
        assert scale > 0
        free = np.arange(N) != fixed
        assert np.abs(net_f[free]).max() < 1e-7 * scale, case
        assert np.abs(net_t).max() < 1e-7 * scale * net.length.max(), case


def _check_love_weber(net, f: dict, D: np.ndarray) -> None:
    """(1/V) Σ sym(f ⊗ l) under unit strain c is column c of D_e."""
    rows, cols = VOIGT_ROWS, VOIGT_COLS
    for c, case in enumerate(VOIGT):
        force, d = _forces(f, case)
        s = force.T @ d / net.volume
        sigma = 0.5 * (s + s.T)[rows, cols]
        np.testing.assert_allclose(sigma, D[:, c], rtol=0, atol=1e-8 * np.abs(D).max())


def test_equilibrium_and_love_weber_paper(mono):
    _, net, f = mono
    _check_equilibrium(net, f, int(np.argmax(net.degree)))
    _check_love_weber(net, f, homogenize(net, KN, KS).D)


@pytest.mark.parametrize("rule", ["yade-cpm", "yade-cohfrict", "gap"])
def test_equilibrium_and_love_weber_polydisperse(poly_packing, rule, tmp_path):
    net = links(poly_packing, 1.5, link_rule=rule, area="min")
    path = tmp_path / "poly.vtp"
    export_network_vtk(path, poly_packing, net, KN, 0.3)
    f = _read(path)
    np.testing.assert_array_equal(f["radius"][: poly_packing.n], poly_packing.radii)
    np.testing.assert_array_equal(f["area"], net.area)
    _check_equilibrium(net, f, int(np.argmax(net.degree)))
    _check_kinematics(net, f, KN, 0.3)
    res = homogenize(net, KN, 0.3)
    if rule != "gap":
        assert res.asymmetry > 1e-6  # a non-symmetric D_e: the columns are what is checked
    _check_love_weber(net, f, res.D)


@pytest.mark.parametrize("rule", ["paper", "yade-cohfrict"])
def test_moment_springs(poly_packing, rule, tmp_path):
    net = links(poly_packing, 1.5, link_rule=rule)
    path = tmp_path / "moments.vtp"
    export_network_vtk(path, poly_packing, net, KN, KS, kb_kn=0.5, kt_ks=2.0)
    f = _read(path)
    assert "MT_xx" in f and "MB_xx" in f and "Mvec_xx" in f
    n = net.normal
    twist = np.sum(f["Mvec_yz"] * n, axis=1)
    np.testing.assert_allclose(f["MT_yz"], twist)
    np.testing.assert_allclose(
        f["MB_yz"], np.linalg.norm(f["Mvec_yz"] - twist[:, None] * n, axis=1)
    )
    _check_equilibrium(net, f, int(np.argmax(net.degree)))
    D = homogenize(net, KN, KS, kb_kn=0.5, kt_ks=2.0).D
    assert np.abs(D - homogenize(net, KN, KS).D).max() > 1e-3 * np.abs(D).max()
    _check_love_weber(net, f, D)


@pytest.mark.parametrize("rule", ["paper", "yade-cpm"])
def test_one_strain_is_the_combination_of_unit_cases(poly_packing, rule, tmp_path):
    net = links(poly_packing, 1.5, link_rule=rule)
    unit = tmp_path / "unit.vtp"
    one = tmp_path / "one.vtp"
    export_network_vtk(unit, poly_packing, net, KN, KS)
    export_network_vtk(one, poly_packing, net, KN, KS, strain=",".join(map(str, STRAIN)))
    fu, f1 = _read(unit), _read(one)
    assert "FN_xx" not in f1 and "FN" in f1
    for name in ("FN", "FSvec", "u", "phi"):
        combo = sum(e * fu[f"{name}_{case}"] for e, case in zip(STRAIN, VOIGT))
        scale = np.abs(combo).max()
        np.testing.assert_allclose(f1[name], combo, rtol=0, atol=1e-7 * scale, err_msg=name)
    np.testing.assert_allclose(f1["FS"], np.linalg.norm(f1["FSvec"], axis=1))


def test_reader_and_meta(mono, tmp_path):
    packing, net, _ = mono
    fields = network_fields(net, KN, KS, STRAIN, positions=packing.positions)
    path = tmp_path / "one.vtp"
    write_network_vtk(path, net, fields, packing.positions, meta={"source": "test"})
    back = read_network_vtk(path)
    assert back.cell == packing.cell
    assert back.meta["link_rule"] == "paper" and back.meta["source"] == "test"
    np.testing.assert_array_equal(back.meta["strains"][0], STRAIN)
    np.testing.assert_array_equal(back.cell_data["FN"], fields.normal_force[0])
    sigma = love_weber(net, fields)[0]
    D = homogenize(net, KN, KS).D
    np.testing.assert_allclose(sigma, D @ STRAIN, rtol=0, atol=1e-8 * np.abs(D @ STRAIN).max())


def test_bad_input(mono, tmp_path):
    packing, net, _ = mono
    fields = network_fields(net, KN, KS, STRAIN, positions=packing.positions)
    with pytest.raises(InputError, match="positions must be"):
        write_network_vtk(tmp_path / "x.vtp", net, fields, packing.positions[:-1])
    with pytest.raises(InputError, match="cannot write|VTK writer"):
        write_network_vtk(tmp_path / "missing" / "x.vtp", net, fields, packing.positions)
    for bad in ("1,2,3", "a,0,0,0,0,0", "0,0,0,0,0,0", "nan,0,0,0,0,0"):
        with pytest.raises(InputError, match="six"):
            parse_strain(bad)
    with pytest.raises(InputError, match="not a readable"):
        (tmp_path / "junk.vtp").write_text("junk")
        read_network_vtk(tmp_path / "junk.vtp")


def _check_kinematics(net, f: dict, kn: float, ks: float) -> None:
    """The forces again from the file's u, φ and points: Δ = M_β w + b_i n×φ_i + b_j n×φ_j.

    w is the relative displacement of the line's end points, the affine ε(E)·x of each
    (image points included) plus the non-affine u (eq. 3–4, rules.py).
    """
    r = np.asarray(net.radii)
    arms = link_arms(net.link_rule, net.length, r[net.i], r[net.j])
    a, b = f["lines"][:, 0], f["lines"][:, 1]
    for c, case in enumerate(VOIGT):
        e = np.eye(6)[c]
        eps = np.array([[e[0], e[5] / 2, e[4] / 2], [e[5] / 2, e[1], e[3] / 2]])
        eps = np.vstack([eps, [e[4] / 2, e[3] / 2, e[2]]])
        total = f["points"] @ eps.T + f[f"u_{case}"]
        force, d = _forces(f, case)
        n = d / np.linalg.norm(d, axis=1)[:, None]
        w = total[b] - total[a]
        wn = np.sum(w * n, axis=1)[:, None]
        phi = f[f"phi_{case}"]
        delta = wn * n + arms.beta[:, None] * (w - wn * n)
        delta += np.cross(n, arms.b_i[:, None] * phi[a] + arms.b_j[:, None] * phi[b])
        dn = np.sum(delta * n, axis=1)[:, None]
        rebuilt = (net.area / net.length)[:, None] * (kn * dn * n + ks * (delta - dn * n))
        np.testing.assert_allclose(rebuilt, force, rtol=0, atol=1e-9 * np.abs(force).max())
        # ũ is periodic: no affine part left (the total displacement has slope 1)
        x = f["points"][: net.n_particles]
        fit = np.linalg.lstsq(np.c_[x, np.ones(len(x))], f[f"u_{case}"][: len(x)], rcond=None)
        assert np.abs(fit[0][:3]).max() < 0.1, case


def test_displacements_give_the_forces(mono):
    _, net, f = mono
    _check_kinematics(net, f, KN, KS)


def test_condense_solution_is_opt_in_and_changes_nothing(mono):
    _, net, _ = mono
    system = assemble(net, KN, KS)
    D0, info0 = condense(system, 3)
    D1, info1 = condense(system, 3, return_solution=True)
    np.testing.assert_array_equal(D0, D1)
    assert info0.solution is None and info1.solution is not None
    X = info1.solution
    assert X.shape == (6 * net.n_particles, 6)
    free = np.ones(6 * net.n_particles, bool)
    free[18:21] = False  # particle 3 is supported
    res = system.K_uu @ X - system.K_uE
    assert np.abs(res[free]).max() < 1e-4 * np.abs(system.K_uE).max()


def test_cli_vtk_and_write_result_vtk_write_what_the_library_writes(mono, tmp_path):
    from micromacro.cli import main

    packing, net, ref = mono
    out = tmp_path / "cli.vtp"
    argv = ["homogenize", str(EXAMPLE), "--rint-ratio", "1.6", "--ks-kn", "0.2", "--quiet"]
    assert main([*argv, "--vtk", str(out)]) == 0
    got = _read(out)
    for name in ("radius", "length", "area", "FN_xx", "FS_yz", "u_zx", "phi_xy"):
        assert np.allclose(got[name], ref[name], rtol=1e-7, atol=1e-9 * np.abs(ref[name]).max())
    one = tmp_path / "one.vtp"
    assert main([*argv, "--vtk", str(one), "--strain=1e-3,-2e-4,0,5e-4,0,-3e-4"]) == 0
    single = _read(one)
    combo = sum(s * ref[f"FN_{c}"] for s, c in zip(STRAIN, VOIGT))
    assert np.allclose(single["FN"], combo, rtol=1e-6, atol=1e-9 * np.abs(combo).max())
    res = homogenize(net, KN, KS)
    method = tmp_path / "method.vtp"
    write_result_vtk(method, res, packing, net)
    assert np.allclose(_read(method)["FN_xx"], ref["FN_xx"], rtol=1e-7, atol=1e-12)
    with pytest.raises(InputError, match="not the network"):
        write_result_vtk(method, res, packing, links(packing, 1.3))


def test_cli_vtk_extension_in_capitals(tmp_path, capsys):
    """The packing formats take their extensions in any case (.TXT, .VTP), so does --vtk
    (it refused NET.VTP with 'use .vtp')."""
    from micromacro.cli import main

    out = tmp_path / "NET.VTP"
    argv = ["homogenize", str(EXAMPLE), "--rint-ratio", "1.6", "--ks-kn", "0.2", "--quiet"]
    assert main([*argv, "--vtk", str(out)]) == 0, capsys.readouterr().err
    assert _read(out)["FN_xx"].size > 0


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--strain", "1,0,0,0,0,0"], "--strain needs --vtk"),
        (["--vtk", "x.vtu"], "use .vtp"),
        (["--vtk", "/no/such/dir/x.vtp"], "does not exist"),
        (["--vtk", "x.vtp", "--strain", "1,2"], "six"),
    ],
)
def test_cli_vtk_bad_input(tmp_path, capsys, extra, words, monkeypatch):
    from micromacro.cli import main

    monkeypatch.chdir(tmp_path)
    argv = ["homogenize", str(EXAMPLE), "--rint-ratio", "1.6", "--ks-kn", "0.2", *extra]
    assert main(argv) == 2
    assert words in capsys.readouterr().err
    assert not (tmp_path / "x.vtp").exists()


@pytest.mark.parametrize("network", ["voronoi", "laguerre"])
def test_facets_as_polygons(tmp_path, poly_packing, network):
    """A tessellation network's file holds one polygon per link: its facet, of its area."""
    net = links(poly_packing, network=network)
    path = tmp_path / "facets.vtp"
    fields = export_network_vtk(path, poly_packing, net, KN, KS)
    f = read_network_vtk(path)
    assert f.polygons is not None and f.meta["network"] == network
    offsets, ids = f.polygons
    assert len(offsets) == net.count + 1 and len(f.lines) == net.count
    area = np.zeros(net.count)
    for l in range(net.count):
        P = f.points[ids[offsets[l] : offsets[l + 1]]]
        o = P.mean(axis=0)
        area[l] = 0.5 * np.linalg.norm(np.cross(P - o, np.roll(P, -1, axis=0) - o).sum(axis=0))
        assert np.abs((P - P[0]) @ net.normal[l]).max() < 1e-9  # planar, perpendicular to n
    assert np.abs(area - net.area).max() < 1e-10 * net.area.max()
    raw = _read(path)
    assert raw["n_cells"] == 2 * net.count and raw["n_lines"] == net.count
    assert np.array_equal(raw["facet"], np.repeat([0, 1], net.count))
    assert np.array_equal(raw["FN_xx"][net.count :], fields.normal_force[0])
    assert np.array_equal(f.cell_data["FN_xx"], fields.normal_force[0])
    vert = f.point_data["image"] == 2
    assert vert.sum() == len(ids) and np.all(f.point_data["radius"][vert] == 0)


def test_cutoff_network_has_no_polygons(mono, tmp_path):
    packing, net, raw = mono
    assert "facet" not in raw and raw["n_cells"] == net.count
