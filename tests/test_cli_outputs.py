"""Every output of every command is checked before any work (issue 28, items 4 and 10).

``/proc`` is a directory in which no file can be created, not even by root (for whom
``os.access`` says yes): the check must try to create a file there, and it must do so
before the work starts, which is replaced here by a function that fails the test.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from micromacro.cli import main

POLY = str(Path(__file__).parent / "data" / "poly150_uniform03.txt")
STUDY = str(Path(__file__).parents[1] / "examples" / "quick.toml")
CAL = ["calibrate", "--E", "30e9", "--nu", "0.2", "--rint-ratio", "1.5"]
HOM = ["homogenize", POLY, "--rint-ratio", "1.5", "--ks-kn", "0.2"]
UNWRITABLE = Path("/proc")

pytestmark = pytest.mark.skipif(not UNWRITABLE.is_dir(), reason="needs Linux /proc")


def _no_work(*args, **kwargs):
    raise AssertionError("the work started before the output was checked")


@pytest.mark.parametrize(
    "argv, work",
    [
        (["pack", "--n", "50", "-o", "/proc/pk.txt"], "micromacro.generate.compaction.pack"),
        ([*HOM, "--json", "/proc/h.json"], "micromacro.core.network.links"),
        ([*HOM, "--vtk", "/proc/net.vtp"], "micromacro.core.network.links"),
        ([*CAL, "--json", "/proc/c.json"], "micromacro.calibration.calibrate"),
        ([*CAL, "--engine", "yade-cpm", "--engine-out", "/proc/cpm.py"], "micromacro.calibration.calibrate"),
        ([*CAL, "--engine", "table", "--engine-out", "/proc/t"], "micromacro.calibration.calibrate"),
        (["calibrate", "--map", "--rint-ratio", "1.5", "-o", "/proc/m"], "micromacro.calibration.calibration_map"),
        (["study", STUDY, "-o", "/proc/q"], "micromacro.studies.run_study"),
        (["plot", "/proc/q"], "micromacro.plotting.study.plot_study"),
        (["export-yade", POLY, "--rint-ratio", "1.5", "--ks-kn", "0.2", "-o", "/proc/c.py"], "micromacro.engines.check.check_script"),
        (["export-oofem", POLY, "--rint-ratio", "1.5", "--ks-kn", "0.2", "-o", "/proc/c.in"], "micromacro.core.network.links"),
        (["export-lammps", POLY, "--rint-ratio", "1.5", "--ks-kn", "0.2", "-o", "/proc/d"], "micromacro.core.network.links"),
    ],
)  # fmt: skip
def test_unwritable_output_is_refused_before_any_work(monkeypatch, capsys, argv, work):
    monkeypatch.setattr(work, _no_work)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "cannot write" in err and "/proc" in err and err.count("\n") == 1


def test_a_file_where_a_directory_should_be_is_named(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert main([*HOM, "--vtk", str(afile / "x.vtp")]) == 2
    err = capsys.readouterr().err
    assert f"{afile} is a file, not a directory" in err and "does not exist" not in err
    assert main(["pack", "--n", "20", "-o", str(afile / "sub" / "p.txt")]) == 2
    assert f"{afile} is a file, not a directory" in capsys.readouterr().err


def test_check_writable_leaves_nothing(tmp_path):
    from micromacro.util import check_writable

    assert check_writable(tmp_path / "a.json", "--json") == tmp_path / "a.json"
    assert check_writable(tmp_path / "new" / "deeper", "-o", folder=True)
    assert list(tmp_path.iterdir()) == []  # the probe file is removed, no folder is made
    with pytest.raises(ValueError, match="directory .*missing does not exist"):
        check_writable(tmp_path / "missing" / "a.json", "--json")
    with pytest.raises(ValueError, match="is a directory, not a file"):
        check_writable(tmp_path, "--json")
