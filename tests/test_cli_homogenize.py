"""The homogenize command: output, JSON schema and one-line errors for bad input."""

import json
import subprocess
import sys

import numpy as np
import pytest

import micromacro as mm
from micromacro.cli import main

from .lattices import fcc, random_dense, simple_cubic


@pytest.fixture(scope="module")
def packfile(tmp_path_factory):
    path = tmp_path_factory.mktemp("pk") / "pack.txt"
    mm.write_packing(random_dense(300, seed=4), path)
    return path


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_summary_and_json_schema(packfile, tmp_path, capsys):
    js = tmp_path / "out.json"
    code, out, err = run(
        ["homogenize", packfile, "--rint-ratio", 1.6, "--ks-kn", 0.2, "--json", js], capsys
    )
    assert code == 0, err
    assert "D_e" in out and "theory" in out and "anisotropy" in out
    d = json.loads(js.read_text())
    for key in (
        "D",
        "E",
        "nu",
        "G",
        "E_mean",
        "nu_mean",
        "G_mean",
        "anisotropy",
        "isotropic",
        "affine",
        "theory",
        "links",
        "input",
        "timings",
        "version",
    ):
        assert key in d
    assert (
        np.array(d["D"]).shape == (6, 6)
        and len(d["E"]) == 3
        and len(d["nu"]) == 6
        and len(d["G"]) == 3
    )
    assert set(d["anisotropy"]) >= {"dE_E", "dnu_nu", "dG_G", "Delta_D"}
    assert set(d["isotropic"]) >= {"E", "nu", "K", "G"}
    assert set(d["affine"]) >= {"D", "E", "nu"} and set(d["theory"]) >= {"E", "nu"}
    assert set(d["links"]) >= {
        "count",
        "per_particle",
        "particles_with_0",
        "particles_with_1",
        "particles_with_2",
    }
    assert set(d["input"]) >= {"file", "N", "C", "R", "packing_fraction", "rint_ratio", "kn", "ks"}
    assert d["version"] == mm.__version__
    # same numbers as the Python API
    p = mm.read_packing(packfile)
    res = mm.homogenize(mm.links(p, 1.6), 1.0, 0.2, positions=p.positions)  # as the CLI
    assert np.allclose(d["D"], res.D, rtol=1e-12, atol=0)
    # --kn/--ks scales stiffness and leaves nu alone
    js2 = tmp_path / "o2.json"
    code, _, _ = run(
        ["homogenize", packfile, "--rint-ratio", 1.6, "--kn", 3e9, "--ks", 0.6e9, "--json", js2],
        capsys,
    )
    d2 = json.loads(js2.read_text())
    assert code == 0 and d2["E_mean"] == pytest.approx(3e9 * d["E_mean"], rel=1e-9)
    assert d2["nu_mean"] == pytest.approx(d["nu_mean"], rel=1e-9)


def test_kn_zero_works(packfile, tmp_path, capsys):
    js = tmp_path / "inf.json"
    for argv in (["--ks-kn", "inf"], ["--kn", 0, "--ks", 1]):
        code, out, err = run(
            ["homogenize", packfile, "--rint-ratio", 1.3, *argv, "--json", js], capsys
        )
        assert code == 0, err
        d = json.loads(js.read_text())
        assert d["nu_mean"] == pytest.approx(-1.0) and d["input"]["kn"] == 0.0


def write(tmp_path, text, name="p.txt"):
    path = tmp_path / name
    path.write_text(text)
    return path


GOOD_HEAD = "# cell 10\n"


@pytest.mark.parametrize(
    "body,message",
    [
        ("1 1 1 1\n2 2 2\n", "expected 'x y z r'"),
        ("1 1 1 1\n2 2 x 1\n", "expected 'x y z r'"),
        ("1 1 1 1\n2 2 nan 1\n", "NaN or inf"),
        ("1 1 1 1\n2 2 inf 1\n", "NaN or inf"),
        ("1 1 1 0\n5 5 5 0\n", "radius"),
        ("1 1 1 -1\n5 5 5 -1\n", "radius"),
        ("1 1 1 1\n1 1 1.000000000001 1\n", "closer than 1e-9"),
        ("", "no particles"),
    ],
)
def test_bad_packing_files(tmp_path, capsys, body, message):
    path = write(tmp_path, GOOD_HEAD + body)
    code, out, err = run(["homogenize", path, "--rint-ratio", 1.05, "--ks-kn", 0.2], capsys)
    assert code == 2
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_missing_unreadable_and_no_cell(tmp_path, capsys):
    code, _, err = run(
        ["homogenize", tmp_path / "nope.txt", "--rint-ratio", 1.05, "--ks-kn", 0.2], capsys
    )
    assert code == 2 and "no such file" in err
    code, _, err = run(["homogenize", tmp_path, "--rint-ratio", 1.05, "--ks-kn", 0.2], capsys)
    assert code == 2 and "directory" in err
    path = write(tmp_path, "1 1 1 1\n5 5 5 1\n")
    code, _, err = run(["homogenize", path, "--rint-ratio", 1.05, "--ks-kn", 0.2], capsys)
    assert code == 2 and "no '# cell' line" in err


def test_outside_particles_are_wrapped_with_warning(tmp_path, capsys):
    p = simple_cubic(3)
    lines = [GOOD_HEAD.replace("10", "6")] + [f"{x + 6} {y} {z - 6} 1\n" for x, y, z in p.positions]
    path = write(tmp_path, "".join(lines))
    with pytest.warns(UserWarning, match="outside the cell were wrapped"):
        q = mm.read_packing(path)
    assert np.allclose(np.sort(q.positions, axis=0), np.sort(p.positions, axis=0))


def test_a_cell_narrower_than_4_rint_is_solved_and_says_so(tmp_path, capsys, packfile):
    """300 spheres at R_int/R = 5 (cell 15 R < 20 R): pairs link at several images; the
    summary names it, and the JSON has D_e (the tiling invariance is tested in test_cells)."""
    out = tmp_path / "r.json"
    argv = ["homogenize", packfile, "--rint-ratio", 5.0, "--ks-kn", 0.2, "--json", out]
    code, text, err = run(argv, capsys)
    assert code == 0, err
    assert "several images" in text
    assert len(json.loads(out.read_text())["D"]) == 6


def test_two_spheres_in_a_cell_of_3_radii(tmp_path, capsys):
    """Each sphere touches its own images (L = 3 <= 2·1.5) and the other's: a network."""
    path = write(tmp_path, "# cell 3\n0 0 0 1\n1.5 1.5 1.5 1\n")
    code, text, err = run(["homogenize", path, "--rint-ratio", 1.5, "--ks-kn", 0.2], capsys)
    assert code == 0, err
    assert "several images" in text


@pytest.mark.parametrize(
    "argv,message",
    [
        (["--rint-ratio", 0.9, "--ks-kn", 0.2], "rint_ratio"),
        (["--rint-ratio", 1.3, "--ks-kn", -0.1], "--ks-kn"),
        (["--rint-ratio", 1.3, "--ks-kn", "nan"], "--ks-kn"),
        (["--rint-ratio", 1.3, "--ks-kn", "abc"], "--ks-kn"),
        (["--rint-ratio", 1.3, "--kn", -1, "--ks", 1], "kn must be"),
        (["--rint-ratio", 1.3, "--kn", 1, "--ks", -1], "ks must be"),
        (["--rint-ratio", 1.3, "--kn", 0, "--ks", 0], "both zero"),
        # beyond 1e100 the solve overflowed (a LinAlgError traceback at 1e308); below
        # 1e-100 the isotropic fit's 9KG underflowed to E = 0 with exit status 0
        (["--rint-ratio", 1.3, "--kn", 1e308, "--ks", 1e308], "kn must be at most 1e+100"),
        (["--rint-ratio", 1.3, "--kn", 1, "--ks-kn", 1e120], "ks must be at most 1e+100"),
        (["--rint-ratio", 1.3, "--kn", 1e-200, "--ks", 2e-201], "at least 1e-100"),
        (["--rint-ratio", 1.3, "--kn", 1], "give --ks-kn"),
    ],
)
def test_bad_parameters(packfile, capsys, argv, message):
    code, _, err = run(["homogenize", packfile, *argv], capsys)
    assert code == 2 and message in err and "Traceback" not in err


def test_no_links_and_singular_network(tmp_path, capsys):
    sparse = mm.Packing(np.array([[1.0, 1, 1], [5, 5, 5], [1, 5, 8]]), 10.0, 1.0)
    path = tmp_path / "sparse.txt"
    mm.write_packing(sparse, path)
    code, _, err = run(["homogenize", path, "--rint-ratio", 1.05, "--ks-kn", 0.2], capsys)
    assert code == 2 and "no links" in err and "are the radii in the units" in err
    halved = tmp_path / "halved.txt"  # a dense packing whose radius column holds R/2
    dense = random_dense(200, seed=1)
    mm.write_packing(mm.Packing(dense.positions, dense.cell, 0.5 * dense.radius), halved)
    code, _, err = run(["homogenize", halved, "--rint-ratio", 1.6, "--ks-kn", 0.2], capsys)
    assert code == 2 and "packing fraction 0.0" in err and "not halved" in err
    loose = tmp_path / "loose.txt"
    mm.write_packing(random_dense(200, seed=1, fraction=0.3), loose)
    code, _, err = run(["homogenize", loose, "--rint-ratio", 1.0, "--ks-kn", 0.2], capsys)
    assert code == 2 and "cannot carry load" in err and "larger rint_ratio" in err


def test_entry_point_has_version_and_no_traceback(tmp_path):
    exe = [sys.executable, "-m", "micromacro"]
    out = subprocess.run([*exe, "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and mm.__version__ in out.stdout
    out = subprocess.run(
        [
            *exe,
            "homogenize",
            str(tmp_path / "missing.txt"),
            "--rint-ratio",
            "1.3",
            "--ks-kn",
            "0.2",
        ],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2 and "Traceback" not in out.stderr and "no such file" in out.stderr


def test_reads_lammps_data(tmp_path, capsys):
    from micromacro.io import write_any

    p = random_dense(200, seed=6)
    write_any(p, tmp_path / "p.data")
    mm.write_packing(p, tmp_path / "p.txt")
    outs = []
    for name in ("p.data", "p.txt"):
        js = tmp_path / f"{name}.json"
        code, _, err = run(
            ["homogenize", tmp_path / name, "--rint-ratio", 1.3, "--ks-kn", 0.3, "--json", js],
            capsys,
        )
        assert code == 0, err
        outs.append(json.loads(js.read_text())["D"])
    assert np.allclose(outs[0], outs[1], rtol=1e-10, atol=1e-14)


def test_json_into_a_missing_folder_is_refused_before_any_work(packfile, tmp_path, capsys):
    js = tmp_path / "missing" / "dir" / "out.json"
    code, out, err = run(
        ["homogenize", packfile, "--rint-ratio", 1.6, "--ks-kn", 0.2, "--json", js], capsys
    )
    assert code == 2 and out == "" and "does not exist" in err and err.count("\n") == 1
    assert not (tmp_path / "missing").exists()


def test_solver_flag_has_help(capsys):
    with pytest.raises(SystemExit):
        main(["homogenize", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--solver {auto,direct,amg,sa,jacobi,dense} linear solver" in text
    assert "--threads THREADS threads of the sa solver" in text


def test_dnu_nu_of_round_off_poisson_ratio_is_na(tmp_path, capsys):
    """k_S = k_N on an FCC lattice: nu = 0 up to round-off; dnu/nu is n/a, not 40."""
    path = tmp_path / "fcc.txt"
    mm.write_packing(fcc(3), path)
    code, out, err = run(["homogenize", path, "--rint-ratio", 1.05, "--ks-kn", 1], capsys)
    assert code == 0, err
    assert "dnu/nu = n/a" in out and "dE/E = " in out and "dE/E = n/a" not in out


def test_foreign_readers_give_one_line(tmp_path, capsys):
    bad = tmp_path / "notvtk.vtu"
    bad.write_bytes(np.random.default_rng(2).bytes(3000))
    code, out, err = run(["homogenize", bad, "--rint-ratio", 1.3, "--ks-kn", 0.2], capsys)
    assert code == 2 and out == "" and err.count("\n") == 1 and "cannot read as .vtu" in err


def test_area_and_link_rule_flags(tmp_path, capsys):
    """--area and --link-rule reach the result, its JSON and the summary."""
    from .lattices import polydisperse

    path = tmp_path / "poly.txt"
    mm.write_packing(polydisperse(300, seed=2), path)
    js = tmp_path / "out.json"
    argv = ["homogenize", path, "--rint-ratio", 1.5, "--ks-kn", 0.5, "--json", js]
    code, out, err = run(argv + ["--area", "mean", "--link-rule", "yade-cpm"], capsys)
    assert code == 0, err
    d = json.loads(js.read_text())
    assert d["input"]["area"] == "mean" and d["input"]["link_rule"] == "yade-cpm"
    assert d["input"]["size_ratio"] > 1.5 and d["asymmetry"] > 1e-7
    assert d["solver"]["name"] == "gmres" and "link rule yade-cpm, area rule mean" in out
    assert "size ratio R_max/R_min" in out and "relative asymmetry" in out
    code, out, err = run(argv, capsys)
    d0 = json.loads(js.read_text())
    assert d0["input"]["area"] == "min" and d0["input"]["link_rule"] == "paper"
    assert d0["asymmetry"] == 0.0 and d0["E_mean"] != d["E_mean"]


@pytest.mark.parametrize(
    "flag, value, allowed",
    [("--area", "max", "min, mean, harmonic"), ("--link-rule", "cpm", "paper, gap, yade-cpm")],
)
def test_bad_rule_flags(packfile, capsys, flag, value, allowed):
    argv = ["homogenize", packfile, "--rint-ratio", 1.5, "--ks-kn", 0.5, flag, value]
    code, out, err = run(argv, capsys)
    assert code == 2 and err.count("\n") == 1 and allowed in err and repr(value) in err


def test_gmres_solver_line_reports_the_forward_and_the_adjoint_residual_apart(
    packfile, tmp_path, capsys
):
    """The adjoint is solved only to √rtol: its residual is not the forward solve's."""
    js = tmp_path / "y.json"
    argv = ["homogenize", packfile, "--rint-ratio", 1.5, "--ks-kn", 0.2, "--json", js]
    code, out, err = run([*argv, "--link-rule", "yade-cpm"], capsys)
    assert code == 0, err
    sv = json.loads(js.read_text())["solver"]
    assert sv["rtol"] == 1e-6 and sv["adjoint_rtol"] == pytest.approx(1e-3)
    forward, adjoint = max(sv["residuals"]), max(sv["adjoint_residuals"])
    assert forward <= sv["rtol"] < adjoint  # the case that misled: adjoint ≫ rtol
    (line,) = [s for s in out.splitlines() if s.startswith("solver:")]
    head, _, tail = line.partition("; adjoint")
    assert f"max residual {forward:.1e}" in head and f"{adjoint:.1e}" not in head
    assert f"iterations {sv['adjoint_iterations']}, max residual {adjoint:.1e}" in tail


def test_a_closed_stdout_pipe_is_a_quiet_exit(tmp_path):
    """``micromacro homogenize ... | head`` with the reader gone before the summary: no
    'error: BrokenPipeError' and no 'Exception ignored' at exit, status 141 (SIGPIPE)."""
    path = tmp_path / "p.txt"
    mm.write_packing(simple_cubic(3), path)
    argv = [sys.executable, "-m", "micromacro", "homogenize", str(path)]
    proc = subprocess.Popen(
        [*argv, "--rint-ratio", "1.05", "--ks-kn", "0.2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    proc.stdout.close()  # the reader leaves before anything is written
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 141 and "Error" not in err and "Traceback" not in err, err


def test_the_summary_names_a_force_based_rules_affine_stiffness(tmp_path, capsys):
    """yade-cpm's ``affine`` is its own β-scaled stiffness, not eq. 11's bound: the
    summary said 'affine bound (eq. 11)' for it too."""
    path = tmp_path / "p.txt"
    mm.write_packing(random_dense(100, seed=1), path)
    argv = ["homogenize", path, "--rint-ratio", 1.3, "--ks-kn", 0.2]
    code, out, _ = run([*argv, "--link-rule", "yade-cpm"], capsys)
    assert code == 0 and "the rule's own" in out and "not a bound" in out
    assert "affine bound (eq. 11)" not in out
    code, out, _ = run(argv, capsys)
    assert code == 0 and "affine bound (eq. 11):" in out
