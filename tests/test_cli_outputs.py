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


_IN_HOM = ["homogenize", "IN", "--rint-ratio", "1.5", "--ks-kn", "0.2"]


@pytest.mark.parametrize(
    "argv, out",
    [
        ([*_IN_HOM, "--json", "OUT"], "--json"),
        (["quality", "IN", "--json", "OUT"], "--json"),
        (["export-yade", "IN", "--rint-ratio", "1.5", "--ks-kn", "0.2", "-o", "OUT"], "-o"),
        (["export-oofem", "IN", "--rint-ratio", "1.5", "--ks-kn", "0.2", "-o", "OUT"], "-o"),
        ([*CAL, "--packing", "IN", "--json", "OUT"], "--json"),
    ],
)
def test_an_output_that_is_the_input_is_refused(tmp_path, capsys, argv, out):
    """Before, ``--json victim.txt`` replaced the packing with its own results (exit 0)."""
    packing = tmp_path / "victim.txt"
    packing.write_text(Path(POLY).read_text())
    link = tmp_path / "link.txt"
    link.symlink_to(packing)  # the same file under another name
    for name in (packing, link):
        names = {"IN": str(packing), "OUT": str(name)}
        assert main([names.get(a, a) for a in argv]) == 2
        err = capsys.readouterr().err
        assert f"{out} {name}: is the input file" in err and err.count("\n") == 1
    assert packing.read_text() == Path(POLY).read_text()


@pytest.mark.parametrize("command", [HOM, ["quality", POLY]])
def test_json_to_standard_output(capsys, command):
    """``--json -``: the JSON alone on stdout (for a pipe), the summary on stderr."""
    import json

    assert main([*command, "--json", "-"]) == 0
    captured = capsys.readouterr()
    record = json.loads(captured.out)
    assert record["input"]["N"] == 150 if "input" in record else record["n"] == 150
    if "input" in record:  # the summary's E(n) line is in the record too
        r = record["E_directions"]
        assert r["min"] <= min(record["E"]) <= max(record["E"]) <= r["max"]
        assert f"min {r['min']:.5g}, max {r['max']:.5g}" in captured.err
    assert "N = 150" in captured.err and "wrote" not in captured.err


def test_json_into_a_named_pipe_keeps_the_pipe(tmp_path):
    """A device or pipe (``/dev/stdout`` is one) is written in place: before, the temporary
    file was renamed over it, which replaced /dev/stdout itself when run as root."""
    import json
    import os
    import stat

    fifo = tmp_path / "results.fifo"
    os.mkfifo(fifo)
    # a reader that never blocks (the JSON, ~5 kB, fits in the pipe's buffer)
    fd = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)
    try:
        assert main([*HOM, "--json", str(fifo), "--quiet"]) == 0
        data = b""
        while chunk := os.read(fd, 1 << 16):
            data += chunk
    finally:
        os.close(fd)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert json.loads(data)["input"]["N"] == 150
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.fifo"]


def test_standard_output_only_where_it_is_an_option(capsys):
    assert main(["export-yade", POLY, "--rint-ratio", "1.5", "--ks-kn", "0.2", "-o", "-"]) == 2
    assert "-o -: standard output is not an option here" in capsys.readouterr().err


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--alphas", "0.1,1"], "--alphas 0.1,1: the k_S/k_N values of --map"),
        (["--cache", "somewhere", "--no-cache"], "--cache somewhere and --no-cache"),
    ],
)
def test_calibrate_options_that_would_be_ignored(monkeypatch, capsys, extra, message):
    """Before, both ran (exit 0): --alphas without --map was ignored, --no-cache won."""
    monkeypatch.setattr("micromacro.calibration.calibrate", _no_work)
    assert main([*CAL, *extra]) == 2
    assert message in capsys.readouterr().err
