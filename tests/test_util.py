"""Shared helpers: atomic writes keep the umask's mode and name the folder they cannot write."""

from __future__ import annotations

import os
import stat

import pytest

from micromacro import conventions, provenance, stats, theory
from micromacro.util import atomic_write


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o077])
def test_atomic_write_gives_the_mode_the_umask_allows(tmp_path, mask):
    old = os.umask(mask)
    try:
        with atomic_write(tmp_path / "a.txt") as fh:
            fh.write("x")
        with open(tmp_path / "b.txt", "w") as fh:  # what a plain open() gives
            fh.write("x")
    finally:
        os.umask(old)
    mode = stat.S_IMODE(os.stat(tmp_path / "a.txt").st_mode)
    assert mode == stat.S_IMODE(os.stat(tmp_path / "b.txt").st_mode) == 0o666 & ~mask


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "t.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_write(target) as fh:
        fh.write("new")
        raise RuntimeError("boom")
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["t.txt"]


@pytest.mark.skipif(os.geteuid() == 0, reason="running as root: permissions are not enforced")
def test_unwritable_folder_is_named(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        with pytest.raises(PermissionError, match=f"cannot write to {folder}"):
            with atomic_write(folder / "x.txt") as fh:
                fh.write("x")
    finally:
        folder.chmod(0o700)


def test_ks_kn_parsing_and_theory_limits():
    assert conventions.parse_ks_kn("Infinity") == float("inf") == conventions.parse_ks_kn("∞")
    assert conventions.parse_ks_kn("0.2") == 0.2
    for bad in ("-1", "nan", "abc", True):
        with pytest.raises(ValueError):
            conventions.parse_ks_kn(bad)
    assert theory.nu_of_ratio(0.0) == 0.25 and theory.nu_of_ratio(float("inf")) == -1.0
    assert theory.nu_of_ratio(1.0) == 0.0 and theory.shape_of_ratio(float("inf")) == 3.0
    # eq. 16-17 inverted and forward agree
    inv = theory.analytic_inverse(30e9, 0.2, prefactor=0.9)
    fwd = theory.theory(inv["kn"], inv["ks"], sum_length=2.7, area=1.0, volume=1.0)
    assert fwd["E"] == pytest.approx(30e9) and fwd["nu"] == pytest.approx(0.2)
    assert theory.analytic_inverse(1.0, 0.3, 1.0)["kn"] is None  # nu > 1/4 is out of reach


def test_summary_statistics():
    s = stats.summarize([1.0, 2.0, 3.0, float("nan")])
    assert (s.n, s.mean, s.std) == (3, 2.0, 1.0)
    assert s.ci95 == pytest.approx(4.302652729911275 / 3**0.5)  # t_0.975,2 = 4.3027
    one = stats.summarize([5.0])
    assert one.mean == 5.0 and all(v != v for v in (one.std, one.sem, one.ci95))


def test_code_version_follows_the_stage_sources(monkeypatch):
    files = {p.name for p in provenance.stage_files("packing")}
    assert "compaction.py" in files and "homogenization.py" not in files
    result = {p.name for p in provenance.stage_files("result")}
    assert "homogenization.py" in result
    # the study-table vocabulary is outside: editing it keeps every stored result's key
    assert "columns.py" not in result and "tables.py" not in result
    monkeypatch.setattr(provenance, "_CODE_VERSIONS", {})
    monkeypatch.setenv("MICROMACRO_CODE_VERSION", "pinned")
    assert provenance.code_version("result").endswith("+pinned")
    with pytest.raises(ValueError):
        provenance.code_version("plots")


def test_native_stdout_goes_to_the_log(tmp_path, capfd):
    """What compiled code writes to file descriptor 1 (an engine's console output) lands in
    the log, not on the terminal, and fd 1 is the terminal again afterwards."""
    from micromacro.util import native_stdout_to

    log = tmp_path / "deck.in.log"
    print("before", flush=True)
    with native_stdout_to(log):
        os.write(1, b"Solving step 1\n")
    os.write(1, b"after\n")
    assert capfd.readouterr().out == "before\nafter\n"
    assert log.read_text() == "Solving step 1\n"


# --- progress bars in logs (stderr not a terminal) ---------------------------------------


def test_progress_bar_in_a_log_prints_plain_rate_limited_lines(capsys):
    from micromacro.util import progress_bar

    with progress_bar(200, "work", unit="task") as bar:  # capsys: stderr is not a tty
        for k in range(200):
            bar.set_postfix_str(f"item {k}")  # forces a refresh in tqdm: rate-limited here
            bar.update(1)
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert "\r" not in err and err.endswith("\n")
    assert len(lines) == 2, lines  # the first state and the last, not 400 redraws
    assert lines[0].startswith("work:") and "0/200" in lines[0]
    assert "200/200" in lines[1] and "item 199" in lines[1]


def test_progress_bar_in_a_log_prints_a_line_per_interval(capsys, monkeypatch):
    import micromacro.util as util

    monkeypatch.setattr(util, "LOG_INTERVAL", 0.0)
    with util.progress_bar(3, "work", mininterval=0, miniters=1) as bar:
        for _ in range(3):
            bar.update(1)
    lines = capsys.readouterr().err.splitlines()
    assert [line.split("|")[0].split()[-1] for line in lines] == ["0%", "33%", "67%", "100%"]


def test_progress_bar_left_in_a_log_ends_with_its_last_state(capsys):
    from micromacro.util import progress_bar

    with progress_bar(2, "study", unit="task", leave=True) as bar:
        bar.update(2)
    err = capsys.readouterr().err
    assert err.count("\n") == 2 and "\n\n" not in err  # no empty line after the last state
    assert "0/2" in err.splitlines()[0] and "2/2" in err.splitlines()[1]


def test_disabled_progress_bar_prints_nothing(capsys):
    from micromacro.util import progress_bar

    with progress_bar(3, "work", enabled=False) as bar:
        bar.update(3)
    assert capsys.readouterr().err == ""
