"""Study runs: failures, the verified store, the CLI's exit status and console summary,
an output folder that holds another study, warnings instead of silent excepts."""

from __future__ import annotations

import importlib
import json
import re
import sys
import types
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from micromacro.cli import main
from micromacro.errors import InputError, SingularNetworkError
from micromacro.studies import executors, parse_study, plan, run_study, store, tasks
from micromacro.studies.store import StoreWarning

from .studies_helpers import (
    N_POINTS,
    TINY,
    stable,
    write,
)

#: one packing (N = 60, seed 0), two link tasks, six points
SMALL = TINY.replace("N = [60, 120]", "N = [60]").replace("seeds = 2", "seeds = 1")
STUDY = ["--scheduler", "synchronous", "--quiet", "--no-plots"]


def test_failing_point_is_recorded_and_the_rest_completes(tmp_path, monkeypatch):
    from micromacro.core import homogenization

    real = homogenization.Homogenizer.__call__

    def flaky(self, kn=1.0, ks=0.0, **kw):
        net = self.net
        if net.rint_ratio == 1.05 and ks == 0.5:
            raise SingularNetworkError("the link network cannot carry load (test)")
        if net.rint_ratio == 1.6 and ks == 0.5 and net.n_particles == 60:
            raise RuntimeError("transient trouble (test)")
        return real(self, kn=kn, ks=ks, **kw)

    monkeypatch.setattr(homogenization.Homogenizer, "__call__", flaky)
    df = run_study(parse_study(TINY), tmp_path, scheduler="synchronous", quiet=True)
    bad = df[df["status"] != "ok"]
    assert len(bad) == 4 + 2
    assert set(bad.loc[bad["status"] == "failed", "rint_ratio"]) == {1.05}
    assert bad.loc[bad["status"] == "failed", "error"].str.contains("SingularNetworkError").all()
    assert bad.loc[bad["status"] == "error", "error"].str.contains("transient trouble").all()
    assert bad["E_mean"].isna().all()
    assert (df["status"] == "ok").sum() == N_POINTS - 6
    assert np.isfinite(df.loc[df["status"] == "ok", "E_mean"]).all()
    fails = pd.read_csv(tmp_path / "failures.csv")
    assert len(fails) == 6 and "error" in fails
    summ = pd.read_csv(tmp_path / "summary.csv")
    row = summ[
        (summ["N"] == 60) & np.isclose(summ["rint_ratio"], 1.05) & np.isclose(summ["ks_kn"], 0.5)
    ]
    assert int(row["n_failed"].iloc[0]) == 2 and int(row["n_seeds"].iloc[0]) == 0
    assert df.attrs["run"]["points_failed"] == 6

    # next run: only the transient errors are retried
    monkeypatch.setattr(homogenization.Homogenizer, "__call__", real)
    df2 = run_study(parse_study(TINY), tmp_path, scheduler="synchronous", quiet=True)
    assert df2.attrs["run"]["points_run"] == 2
    assert (df2["status"] != "ok").sum() == 4
    # --retry-failed recomputes the recorded failures too
    df3 = run_study(
        parse_study(TINY), tmp_path, scheduler="synchronous", quiet=True, retry_failed=True
    )
    assert df3.attrs["run"]["points_run"] == 4 and (df3["status"] == "ok").all()


def test_failing_packing_fails_its_points_only(tmp_path, monkeypatch):
    from micromacro.generate import compaction

    real = compaction.pack

    def bad_pack(n, seed=0, **kw):
        if seed == 1 and n == 60:
            raise InputError("cannot pack (test)")
        return real(n, seed=seed, **kw)

    monkeypatch.setattr(compaction, "pack", bad_pack)
    df = run_study(parse_study(TINY), tmp_path, scheduler="synchronous", quiet=True)
    bad = df[df["status"] != "ok"]
    assert len(bad) == 6 and (bad["N"] == 60).all() and (bad["seed"] == 1).all()
    assert bad["error"].str.contains("cannot pack").all()
    assert (df["status"] == "ok").sum() == N_POINTS - 6


@pytest.mark.slow  # 8 s (issue 27.5)
def test_cli_study_end_to_end(tmp_path, capsys):
    path = write(
        tmp_path, TINY.replace("N = [60, 120]", "N = [60]").replace("seeds = 2", "seeds = 1")
    )
    out = tmp_path / "out"
    assert main(["study", str(path), "-o", str(out), "--scheduler", "synchronous", "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    for name in (
        "results.csv",
        "results.parquet",
        "summary.csv",
        "failures.csv",
        "study.json",
        "run.json",
        "figures/fig5.png",
        "figures/fig9.pdf",
    ):
        assert (out / name).stat().st_size > 0, name
    assert len(pd.read_csv(out / "results.csv")) == 6
    assert main(["study", str(path), "-o", str(out), "--check"]) == 0
    assert "6 distinct points" in capsys.readouterr().out

    summ = pd.read_csv(out / "summary.csv")
    assert (summ["n_seeds"] == 1).all() and summ["E_mean_std"].isna().all()  # one seed: no spread


def _bodies(folder: Path) -> dict[str, list[str]]:
    """Coordinate lines of the stored packings, by file name."""
    return {
        p.name: [ln for ln in p.read_text().splitlines() if not ln.startswith("#")]
        for p in folder.glob("*.txt")
    }


# --- the store verifies what it reads (issues 13, 14.3) ----------------------------


def _one_task(st: Path) -> dict:
    """The link task of SMALL at rint_ratio 1.05 (three points), not run yet."""
    pts = [p for p in plan.points(parse_study(SMALL), st).values() if p.rint_ratio == 1.05]
    (task,) = plan.tasks(pts)
    return task | {"store": str(st)}


def test_worker_regenerates_a_packing_missing_from_the_store(tmp_path):
    task = _one_task(tmp_path / "store")
    path = Path(task["packing"]["path"])
    assert not path.exists()
    summary = tasks.link_task(task)  # before: InputError 'no such file', stored as 'failed'
    assert [status for _, status, _ in summary["points"]] == ["ok"] * 3
    info = json.loads(path.with_suffix(".json").read_text())
    assert info["sha256"] == store.file_sha256(path)
    body = _bodies(path.parent)
    path.write_text(path.read_text()[:-30])  # cut in mid-line
    with pytest.warns(StoreWarning, match="does not match its hash"):
        summary = tasks.link_task(task)
    assert [status for _, status, _ in summary["points"]] == ["ok"] * 3
    assert _bodies(path.parent) == body  # regenerated: the same coordinates


def test_damaged_packings_in_the_store_are_regenerated(full_sync, tmp_path):
    spec = parse_study(TINY)
    run_study(spec, tmp_path, scheduler="synchronous", quiet=True, stop_after=1)
    folder = tmp_path / "store" / "packings"
    body = _bodies(folder)
    assert len(body) == 4  # all generated; only the first task (N = 120) ran
    small = [
        p.with_suffix(".txt")
        for p in sorted(folder.glob("*.json"))
        if json.loads(p.read_text())["N"] == 60
    ]
    cut, short = small
    cut.write_text(cut.read_text()[:-30])  # before: a permanent 'failed' point
    short.write_text("\n".join(short.read_text().splitlines()[:-5]) + "\n")  # before: N = 55
    with pytest.warns(StoreWarning, match="does not match its hash"):
        df = run_study(spec, tmp_path, scheduler="synchronous", quiet=True)
    assert (df["status"] == "ok").all() and len(df) == N_POINTS
    assert _bodies(folder) == body
    pd.testing.assert_frame_equal(stable(df), stable(full_sync[1]), check_exact=True)


# --- exit status, output folder, console summary (issue 14.2, 14.9) ----------------


def test_cli_exits_nonzero_when_points_fail(tmp_path, monkeypatch, capsys):
    from micromacro.core import homogenization

    real = homogenization.Homogenizer.__call__

    def singular_at_half(self, kn=1.0, ks=0.0, **kw):
        if ks == 0.5:
            raise SingularNetworkError("the link network cannot carry load (test)")
        return real(self, kn=kn, ks=ks, **kw)

    monkeypatch.setattr(homogenization.Homogenizer, "__call__", singular_at_half)
    out = tmp_path / "out"
    assert main(["study", str(write(tmp_path, SMALL)), "-o", str(out)] + STUDY) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("micromacro: error:")
    assert "2 of 6 points failed" in err[0] and str(out / "failures.csv") in err[0]
    assert len(pd.read_csv(out / "failures.csv")) == 2


def test_a_different_study_in_the_same_folder_is_refused_unless_forced(tmp_path, capsys):
    a = write(tmp_path, SMALL, "a.toml")
    b = write(tmp_path, SMALL.replace("ks_kn = [0, 0.5, inf]", "ks_kn = [0.5]"), "b.toml")
    out = tmp_path / "out"
    assert main(["study", str(a), "-o", str(out)] + STUDY) == 0
    same = write(tmp_path, SMALL, "copy-of-a.toml")
    assert main(["study", str(same), "-o", str(out)] + STUDY) == 0  # same study: resumes
    toml = (out / "study.toml").read_text()
    capsys.readouterr()
    assert main(["study", str(b), "-o", str(out)] + STUDY) == 2
    err = capsys.readouterr().err
    assert "different study" in err and "--force" in err and str(out) in err
    assert (out / "study.toml").read_text() == toml and len(pd.read_csv(out / "results.csv")) == 6
    assert main(["study", str(b), "-o", str(out), "--force"] + STUDY) == 0
    assert (
        len(pd.read_csv(out / "results.csv")) == 2 and "[0.5]" in (out / "study.toml").read_text()
    )
    with pytest.raises(InputError, match="different study"):
        run_study(parse_study(SMALL), out, scheduler="synchronous", quiet=True)


def test_summary_counts_what_the_bar_counted(tmp_path, capsys):
    df = run_study(parse_study(SMALL), tmp_path, scheduler="synchronous")
    err = capsys.readouterr().err
    run = df.attrs["run"]
    done, total = re.findall(r"(\d+)/(\d+) \[", err)[-1]
    ran = re.search(r"ran (\d+) task\(s\)", err)
    assert ran is not None and run["packings_run"] == 1 and run["tasks_run"] == 2
    assert int(done) == int(total) == int(ran.group(1)) == 3  # before: 'ran 2' with 3 on the bar
    assert "worker peak memory" in err and run["worker_peak_rss_mb"] > 10
    df = run_study(parse_study(SMALL), tmp_path, scheduler="synchronous")
    err = capsys.readouterr().err
    assert "ran 0 task(s)" in err and "worker peak memory" not in err
    assert df.attrs["run"]["worker_peak_rss_mb"] is None


# --- no silent excepts (issue 13) ------------------------------------------------------


def test_a_dashboard_that_fails_is_reported(monkeypatch):
    class Client:
        @property
        def dashboard_link(self):
            raise RuntimeError("no http server (test)")

    monkeypatch.setitem(sys.modules, "bokeh", types.ModuleType("bokeh"))
    with pytest.warns(UserWarning, match="no http server"):
        assert executors.dashboard(Client()) is None


def test_tables_that_fail_after_an_interrupt_are_reported(tmp_path, monkeypatch):
    run_module = importlib.import_module("micromacro.studies.run")

    def interrupted(*args):
        raise KeyboardInterrupt

    def disk_full(*args):
        raise OSError("disk full (test)")

    monkeypatch.setattr(executors, "run_synchronous", interrupted)
    monkeypatch.setattr(run_module, "build_tables", disk_full)
    with pytest.raises(KeyboardInterrupt), pytest.warns(UserWarning, match="disk full"):
        run_study(parse_study(SMALL), tmp_path, scheduler="synchronous", quiet=True)


def test_tables_rebuilt_from_the_store_alone(tmp_path):
    """build_tables(out) without the spec: every stored result, no sweep names (a NaN
    column that used to raise a TypeError in the summary)."""
    from micromacro.studies import build_tables

    run_study(parse_study(SMALL), tmp_path, scheduler="synchronous", quiet=True)
    with_spec = pd.read_csv(tmp_path / "summary.csv")
    df = build_tables(tmp_path)
    summary = pd.read_csv(tmp_path / "summary.csv")
    assert (df["status"] == "ok").all() and len(summary) == len(with_spec)
    assert summary["n_seeds"].tolist() == with_spec["n_seeds"].tolist()


# --- packing options that differ between sweeps (audit) --------------------------------

#: one packing per seed jammed, one stopped at phi = 0.55: same N, seeds, rint_ratio, ks_kn
TWO_FRACTIONS = """\
[study]
name = "fractions"

[defaults]
seeds = 1

[[sweep]]
name = "jammed"
N = [60]
rint_ratio = [1.6]
ks_kn = [0.0, 0.2, 1.0]

[[sweep]]
name = "loose"
N = [60]
rint_ratio = [1.6]
ks_kn = [0.0, 0.2, 1.0]
packing = { fraction = 0.55 }
"""


def test_sweeps_at_two_packing_fractions_are_not_averaged_together(tmp_path):
    """The requested fraction has its own column (the measured packing_fraction used to
    overwrite it), so summary.csv keeps one row per fraction and the figures one set each."""
    from micromacro.plotting.study import plot_study

    df = run_study(parse_study(TWO_FRACTIONS), tmp_path, scheduler="synchronous", quiet=True)
    assert len(df) == 6 and (df["status"] == "ok").all()
    loose = df["sweeps"] == "loose"
    assert df.loc[loose, "packing_fraction_target"].tolist() == [0.55] * 3
    assert df.loc[~loose, "packing_fraction_target"].isna().all()
    assert np.allclose(df.loc[loose, "packing_fraction"], 0.55)  # the measured value
    summ = pd.read_csv(tmp_path / "summary.csv")
    assert len(summ) == 6 and (summ["n_seeds"] == 1).all()
    for sweep in ("jammed", "loose"):
        row = summ[(summ["sweeps"] == sweep) & (summ["ks_kn"] == 0.2)]
        ref = df[(df["sweeps"] == sweep) & (df["ks_kn"] == 0.2)]
        assert row["E_mean"].tolist() == ref["E_mean"].tolist()
    manifest = plot_study(tmp_path, formats=["png"], dpi=30)
    drawn = [k for k, v in manifest.items() if k.endswith("fig7") and v.get("files")]
    assert len(drawn) == 2, manifest.keys()
    points = [manifest[k]["panels"]["$E/k_N$"] for k in drawn]
    assert all(sum(v for s, v in p.items() if s.startswith("numerical")) == 3 for p in points)


def test_sigterm_stops_a_study_as_ctrl_c_does(tmp_path, monkeypatch, capsys):
    """A batch system's SIGTERM (a job's time limit) used to kill the study without the
    tables of the points already stored or a word on resuming; now it is an interrupt
    (exit status 143) and the same command resumes."""
    import os
    import signal
    import time

    real = executors.run_synchronous

    def terminated(pack_jobs, tasks_, tracker, stop_after):
        real(pack_jobs, tasks_[:1], tracker, stop_after)  # one link task stored, then TERM
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler interrupts this
        raise AssertionError("SIGTERM was not handled")

    def not_handled(signum, frame):  # without this, an unhandled TERM ends pytest itself
        raise AssertionError("SIGTERM reached the test, not the command")

    monkeypatch.setattr(executors, "run_synchronous", terminated)
    before = signal.signal(signal.SIGTERM, not_handled)
    try:
        path = write(tmp_path, SMALL)
        out = tmp_path / "out"
        assert main(["study", str(path), "-o", str(out), "--scheduler", "synchronous"]) == 143
        assert signal.getsignal(signal.SIGTERM) is not_handled  # restored after the command
    finally:
        signal.signal(signal.SIGTERM, before)
    err = capsys.readouterr().err
    assert "interrupted: finished points are kept" in err and "terminated (SIGTERM)" in err
    assert len(pd.read_csv(out / "results.csv")) == 3  # the first link task's points


def test_an_interrupted_run_writes_its_own_run_json(tmp_path, monkeypatch):
    """run.json of an earlier, complete run stayed in place after an interrupted one
    (18/18 points ok while results.csv held another study's first points)."""
    run_study(parse_study(SMALL), tmp_path, scheduler="synchronous", quiet=True)
    assert json.loads((tmp_path / "run.json").read_text())["missing"] == 0
    real = executors.run_synchronous

    def interrupted(pack_jobs, tasks_, tracker, stop_after):
        real(pack_jobs, tasks_[:1], tracker, stop_after)
        raise KeyboardInterrupt

    monkeypatch.setattr(executors, "run_synchronous", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_study(parse_study(TINY), tmp_path, scheduler="synchronous", quiet=True, force=True)
    run = json.loads((tmp_path / "run.json").read_text())
    done = len(pd.read_csv(tmp_path / "results.csv"))
    assert run["interrupted"] is True and run["points"] == N_POINTS
    assert run["complete"] == done < N_POINTS and run["missing"] == N_POINTS - done


def test_cli_names_the_figures_it_skipped_and_why(tmp_path, monkeypatch, capsys):
    """`micromacro study` says which figures it drew and which it skipped, with the reason
    (as `micromacro plot` does): a user missing fig6 learns that it needs R_int/R = 1.3."""
    import micromacro.plotting.study as plotting

    def fake_plot_study(out, reuse=False):
        return {
            "fig5": {"files": ["figures/fig5.png"], "panels": {}},
            "fig6": {"files": [], "panels": {}, "skipped": "needs R_int/R = 1.3"},
        }

    monkeypatch.setattr(plotting, "plot_study", fake_plot_study)
    out = tmp_path / "out"
    argv = ["study", str(write(tmp_path, SMALL)), "-o", str(out), "--scheduler", "synchronous"]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "figures fig5 in" in err and "skipped: fig6 (needs R_int/R = 1.3)" in err
