"""Tests of ``micromacro pack`` (issue 3, points 1, 3, 4, 6, 7)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from micromacro.cli import main
from micromacro.io import read_any


def test_pack_writes_packing_and_quality(tmp_path, capsys):
    out = tmp_path / "pack.txt"
    assert main(["pack", "--n", "300", "--seed", "1", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "packing fraction" in text and "Q6" in text and "rattlers" in text
    p = read_any(out)
    assert p.n == 300 and p.radius == 1.0
    assert p.meta["seed"] == "1" and p.meta["protocol"] == "jam" and "version" in p.meta
    rep = json.loads((tmp_path / "pack.quality.json").read_text())
    assert rep["n"] == 300 and rep["meta"]["seed"] == 1 and rep["meta"]["version"]
    assert 0.63 <= rep["packing_fraction"] <= 0.645
    assert set(rep["links_per_particle"]) == {"1.05", "1.3", "1.6", "5"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pack.quality.json", "pack.txt"]


def test_pack_fraction_radius_lammps_quiet(tmp_path, capsys):
    out = tmp_path / "loose.data"
    assert (
        main(
            [
                "pack",
                "--n",
                "200",
                "--seed",
                "2",
                "--radius",
                "0.5",
                "--fraction",
                "0.6",
                "-o",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    assert capsys.readouterr().out == ""
    p = read_any(out)
    assert p.radius == 0.5 and abs(p.packing_fraction - 0.60) < 1e-9
    rep = json.loads((tmp_path / "loose.quality.json").read_text())
    assert rep["max_overlap_R"] == 0.0


def test_same_seed_same_file(tmp_path):
    for name in ("a.txt", "b.txt"):
        assert (
            main(["pack", "--n", "50", "--seed", "9", "-o", str(tmp_path / name), "--quiet"]) == 0
        )

    def strip(text):
        return [line for line in text.splitlines() if not line.startswith("# time_")]

    assert strip((tmp_path / "a.txt").read_text()) == strip((tmp_path / "b.txt").read_text())


@pytest.mark.parametrize(
    "args, message",
    [
        (["--n", "1"], "--n must be an integer >= 2"),
        (["--n", "-5"], "--n must be an integer >= 2"),
        (["--n", "2.5"], "--n must be an integer >= 2"),
        (["--n", "many"], "--n must be an integer >= 2"),
        (["--n", "20", "--radius", "0"], "--radius must be > 0"),
        (["--n", "20", "--radius", "-1"], "--radius must be > 0"),
        (["--n", "20", "--radius", "abc"], "--radius must be a number"),
        (["--n", "20", "--fraction", "0"], "fraction must be in (0, 0.645]"),
        (["--n", "20", "--fraction", "0.75"], "fraction must be in (0, 0.645]"),
        (["--n", "20", "--fraction", "0.70"], "fraction must be in (0, 0.645]"),
        # issue 14.5: tracebacks and unvalidated options before
        (["--n", "20", "--radius", "1e-300"], "--radius must be a number in [1e-50, 1e+50]"),
        (["--n", "20", "--radius", "1e300"], "--radius must be a number in [1e-50, 1e+50]"),
        (["--n", "20", "--option", "skin=-1"], "option skin: Input should be greater than 0"),
        (["--n", "20", "--option", "dt_max=0"], "option dt_max: Input should be greater than 0"),
        (["--n", "20", "--option", "dt_max=-1"], "option dt_max"),
        (["--n", "20", "--option", "overlap_target=0"], "option overlap_target"),
        (["--n", "20", "--option", "max_overlap=-1"], "option max_overlap"),
        (["--n", "20", "--option", "max_steps=0"], "option max_steps"),
        (["--n", "20", "--option", "max_steps=2.5"], "option max_steps"),
        (["--n", "20", "--option", "skn=0.2"], "did you mean 'skin'"),
        (["--n", "20", "--option", "fraction=0.5"], "use --fraction"),
        (["--n", "100", "--option", "max_steps=10"], "did not converge within max_steps = 10"),
        (["--n", "20", "--option", "phi_start"], "KEY=VALUE"),
        (["--n", "20", "--option", "nonsense=1"], "unknown option"),
        (["--n", "20", "--threads", "3"], "runs on 1 or 2 threads"),  # was capped silently
    ],
)
def test_bad_input_one_line_exit_2(tmp_path, capsys, args, message):
    out = tmp_path / "x.txt"
    assert main(["pack", *args, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("micromacro: error:") and message in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # nothing written


@pytest.mark.parametrize(
    "target, message",
    [
        ("missing/p.txt", "cannot write"),
        ("p.unknown", "unknown packing format"),
        (".", "is a directory"),
    ],
)
def test_unwritable_output_leaves_nothing(tmp_path, capsys, target, message):
    assert main(["pack", "--n", "20", "-o", str(tmp_path / target)]) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_read_only_directory(tmp_path, capsys):
    import os

    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as root: permissions are not enforced")
        assert main(["pack", "--n", "20", "-o", str(ro / "p.txt")]) == 2
        assert "not writable" in capsys.readouterr().err
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o700)


def test_cli_subprocess_no_traceback(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys; from micromacro.cli import main; sys.exit(main())",
            "pack",
            "--n",
            "0",
            "-o",
            str(tmp_path / "p.txt"),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0 and "Traceback" not in r.stderr


def test_pack_checkpoint_is_removed_after_success_and_bad_directory_is_an_error(tmp_path, capsys):
    out = tmp_path / "pack.txt"
    ck = tmp_path / "state.npz"
    assert (
        main(
            [
                "pack",
                "--n",
                "400",
                "--seed",
                "3",
                "-o",
                str(out),
                "--checkpoint",
                str(ck),
                "--quiet",
            ]
        )
        == 0
    )
    assert out.exists() and not ck.exists()
    plain = tmp_path / "plain.txt"
    assert main(["pack", "--n", "400", "--seed", "3", "-o", str(plain), "--quiet"]) == 0
    strip = lambda p: [ln for ln in p.read_text().splitlines() if not ln.startswith("#")]  # noqa: E731
    assert strip(out) == strip(plain)  # checkpointing does not change the packing
    capsys.readouterr()
    assert (
        main(["pack", "--n", "400", "-o", str(out), "--checkpoint", str(tmp_path / "no" / "s.npz")])
        == 2
    )
    err = capsys.readouterr().err
    assert "does not exist" in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_two_thread_pack_exits_when_done(tmp_path):
    """The process ends once the packing is written (issue 14.4: TBB kept it spinning for
    minutes); the bound is a generous subprocess timeout, not a speed claim."""
    out = tmp_path / "p.txt"
    r = subprocess.run(
        [sys.executable, "-m", "micromacro", "pack", "--n", "300", "--threads", "2"]
        + ["-o", str(out), "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert out.exists() and "# threads: 2" in out.read_text()


def _sieve(tmp_path, rows: str) -> str:
    path = tmp_path / "grading.sieve"
    path.write_text(rows)
    return str(path)


@pytest.mark.parametrize(
    "psd, message",
    [
        ("gravel:1", "unknown --psd kind 'gravel'; allowed: uniform:FUZZ (0 <= FUZZ < 1)"),
        ("uniform:1", "--psd uniform: FUZZ must be in [0, 1), got 1"),
        ("uniform:-0.1", "FUZZ must be in [0, 1)"),
        ("uniform:abc", "--psd uniform: not a number in 'abc'; expected uniform:FUZZ"),
        ("uniform:0.1,0.2", "--psd uniform: expected uniform:FUZZ (0 <= FUZZ < 1)"),
        ("lognormal:0", "--psd lognormal: SIGMA must be > 0"),
        ("lognormal:", "--psd lognormal: expected lognormal:SIGMA"),
        ("fuller:2,1", "--psd fuller: need 0 < DMIN < DMAX, got DMIN = 2, DMAX = 1"),
        ("fuller:1,1", "need 0 < DMIN < DMAX"),
        ("fuller:1,4,-1", "--psd fuller: Q must be > 0"),
        ("fuller:1", "--psd fuller: expected fuller:DMIN,DMAX[,Q]"),
        ("bidisperse:0.5,0.5", "--psd bidisperse: expected bidisperse:RATIO,FRACTION_LARGE"),
        ("bidisperse:2,1.5", "RATIO >= 1, 0 <= FRACTION_LARGE <= 1"),
        ("sieve:", "--psd sieve: expected sieve:FILE"),
        ("sieve:SIEVE:1 0\n2 60\n3 50\n", "the passing fraction must not decrease"),
        ("sieve:SIEVE:1 0\n2 60\n3 90\n", "must reach 100 % (1 or 100) at the largest diameter"),
        ("sieve:SIEVE:1 0\n0.5 60\n3 100\n", "diameters must be positive and increasing"),
        ("sieve:SIEVE:1 a\n", ":1: expected two numbers 'diameter passing', got '1 a'"),
        ("", "--psd is empty (''): give a grading such as 'uniform:0.3', or leave --psd out"),
        (" ", "--psd is empty (' ')"),
        ("sieve:/no/such/file", "--psd sieve: no such file"),
        # the largest spheres of these gradings are wider than half the cell of 50 spheres
        ("fuller:1,100", "the largest sphere (diameter"),
        ("lognormal:2.5", "its diameter must be below half the cell: use more spheres"),
    ],
)
def test_bad_psd_one_line_exit_2(tmp_path, capsys, psd, message):
    if psd.startswith("sieve:SIEVE:"):
        psd = "sieve:" + _sieve(tmp_path, psd.removeprefix("sieve:SIEVE:"))
    out = tmp_path / "out" / "x.txt"
    out.parent.mkdir()
    assert main(["pack", "--n", "50", "--psd", psd, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("micromacro: error:") and message in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert list(out.parent.iterdir()) == []  # nothing written


@pytest.mark.parametrize(
    "args, message",
    [
        (["--psd", "fuller:1,2", "--radius", "2"], "leave --radius at 1 (got 2)"),
        (["--psd", "uniform:0.3", "--fraction", "0.75"], "(0, 0.74] for protocol 'jam' with a psd"),
    ],
)
def test_psd_with_radius_or_fraction_out_of_range(tmp_path, capsys, args, message):
    assert main(["pack", "--n", "50", *args, "-o", str(tmp_path / "x.txt")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_pack_psd_writes_radii_psd_and_grading(tmp_path, capsys):
    out = tmp_path / "p.txt"
    assert main(["pack", "--n", "300", "--seed", "2", "--psd", "uniform:0.3", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "psd uniform:0.3" in text and "KS distance" in text and "size class largest " in text
    data = np.loadtxt(out)
    assert data.shape == (300, 4) and 0.7 - 1e-12 <= data[:, 3].min() < data[:, 3].max() <= 1.3
    assert "# psd: uniform:0.3" in out.read_text()
    rep = json.loads((tmp_path / "p.quality.json").read_text())
    assert rep["psd"] == "uniform:0.3" and rep["grading"]["ks_mass"] < 0.02
    assert [c["class"] for c in rep["size_classes"]] == [0, 1, 2, 3]
    assert [c["label"] for c in rep["size_classes"]] == ["smallest", "small", "large", "largest"]
    packing = read_any(out)
    assert not packing.equal_radii and np.allclose(packing.radii, data[:, 3], rtol=0, atol=0)


def test_fraction_above_a_gradings_jamming_claims_no_equal_sphere_fraction(tmp_path, capsys):
    """fuller:0.5,2 jams near 0.68, not at the equal spheres' 0.643: no number is claimed."""
    out = tmp_path / "x.txt"
    argv = ["pack", "--n", "200", "--psd", "fuller:0.5,2", "--fraction", "0.7", "-o", out]
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err
    assert "jams before" in err and "this grading's jammed packing" in err, err
    assert "0.643" not in err and err.count("\n") == 1 and not out.exists()
