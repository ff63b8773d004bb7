"""Studies: spec validation, result store, resume, failures, engines, tables."""

from __future__ import annotations

import json
import math
import os
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from micromacro import provenance, studies
from micromacro.cli import main
from micromacro.errors import InputError, SingularNetworkError
from micromacro.studies import RESULT_COLUMNS, load_study, parse_study, run_study

# A tiny study: N <= 200, 2 seeds, a 2 x 3 grid of rint_ratio x ks_kn (with both limits)
TINY = """\
[study]
name = "tiny"

[defaults]
seeds = 2

[[sweep]]
name = "grid"
N = [60, 120]
rint_ratio = [1.05, 1.6]
ks_kn = [0, 0.5, inf]
"""
N_POINTS = 2 * 2 * 2 * 3
N_TASKS = 2 * 2 * 2  # (packing, rint_ratio) pairs

VOLATILE = ("time_", "timing_", "worker_", "host", "task")


def stable(df: pd.DataFrame) -> pd.DataFrame:
    cols = [c for c in df.columns if not c.startswith(VOLATILE)]
    return df[cols].reset_index(drop=True)


def write(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


@pytest.fixture(scope="module")
def client():
    """One small process cluster shared by the module (start-up is slow)."""
    from distributed import Client, LocalCluster

    for k, v in studies._WORKER_ENV.items():
        os.environ.setdefault(k, v)
    cluster = LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=50
    )
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.fixture(scope="module")
def full_sync(tmp_path_factory):
    """The tiny study run uninterrupted on the synchronous scheduler."""
    out = tmp_path_factory.mktemp("full")
    spec = parse_study(TINY, source="tiny.toml")
    df = run_study(spec, out, scheduler="synchronous", quiet=True)
    return out, df


# --- engines ---------------------------------------------------------------


def test_tiny_study_runs_and_is_complete(full_sync):
    out, df = full_sync
    run = df.attrs["run"]
    assert run["points"] == N_POINTS and run["complete"] == N_POINTS
    assert run["tasks_run"] == N_TASKS and run["packings_run"] == 4
    assert (df["status"] == "ok").all()
    assert len(df) == N_POINTS
    # the limits: k_S/k_N = inf is k_N = 0 (nu = -1, E in units of k_S); 0 is k_S = 0
    inf = df[df["ks_kn"] == math.inf]
    assert (
        np.allclose(inf["nu_mean"], -1.0, atol=1e-6)
        and (inf["kn"] == 0).all()
        and (inf["units"] == "k_S").all()
    )
    zero = df[df["ks_kn"] == 0]
    assert (zero["ks"] == 0).all() and (zero["kn"] == 1).all()
    # numbers are the real ones: theory of eq. 16 at k_S = 0 is exactly 1/4
    assert np.allclose(zero["nu_theory"], 0.25)
    assert ((df["E_mean"] < df["E_affine"] * (1 + 1e-9)) | (df["kn"] == 0)).all()


def test_local_cluster_gives_identical_numbers(full_sync, client, tmp_path):
    out_sync, df_sync = full_sync
    df = run_study(parse_study(TINY), tmp_path, client=client, quiet=True)
    assert df.attrs["run"]["tasks_run"] == N_TASKS
    assert df.attrs["run"]["scheduler"] == "client"
    a, b = stable(df_sync), stable(df)
    assert list(a.columns) == list(b.columns)
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    # the packings themselves are bit-identical (generated in other processes)
    for p in (out_sync / "store" / "packings").glob("*.txt"):
        body = [ln for ln in p.read_text().splitlines() if not ln.startswith("#")]
        other = [
            ln
            for ln in (tmp_path / "store" / "packings" / p.name).read_text().splitlines()
            if not ln.startswith("#")
        ]
        assert body == other and len(body) in (60, 120)


def test_existing_cluster_by_address(full_sync, client, tmp_path):
    df = run_study(parse_study(TINY), tmp_path, scheduler=client.scheduler.address, quiet=True)
    assert df.attrs["run"]["scheduler"] == client.scheduler.address
    pd.testing.assert_frame_equal(stable(df), stable(full_sync[1]), check_exact=True)
    with pytest.raises(InputError, match="scheduler"):
        run_study(parse_study(TINY), tmp_path, scheduler="nonsense", quiet=True)


def test_workers_run_single_threaded_blas(client):
    def blas_threads():
        from threadpoolctl import threadpool_info

        from micromacro.util import one_blas_thread as _one_thread

        with _one_thread():
            return max([i["num_threads"] for i in threadpool_info()] + [1])

    assert client.submit(blas_threads, pure=False).result() == 1


# --- resume ----------------------------------------------------------------


def _mtimes(out: Path) -> dict:
    return {p.name: p.stat().st_mtime_ns for p in (out / "store" / "results").glob("*.json")}


def test_resume_runs_exactly_the_missing_tasks(full_sync, tmp_path):
    spec = parse_study(TINY)
    k = 3
    df1 = run_study(spec, tmp_path, scheduler="synchronous", quiet=True, stop_after=k)
    run1 = df1.attrs["run"]
    assert run1["stopped_early"] and run1["tasks_run"] == k
    stored = _mtimes(tmp_path)
    assert len(stored) == k * 3  # 3 ks_kn values per (packing, rint_ratio) task
    assert run1["missing"] == N_POINTS - k * 3
    assert (
        len(pd.read_csv(tmp_path / "results.csv")) == k * 3
    )  # partial table, nothing half-written

    df2 = run_study(spec, tmp_path, scheduler="synchronous", quiet=True)
    run2 = df2.attrs["run"]
    assert run2["points_cached"] == k * 3
    assert run2["tasks_run"] == N_TASKS - k
    assert run2["points_run"] == N_POINTS - k * 3
    after = _mtimes(tmp_path)
    assert all(after[name] == t for name, t in stored.items())  # nothing recomputed
    pd.testing.assert_frame_equal(stable(df2), stable(full_sync[1]), check_exact=True)

    df3 = run_study(spec, tmp_path, scheduler="synchronous", quiet=True)
    assert df3.attrs["run"]["tasks_run"] == 0 and df3.attrs["run"]["packings_run"] == 0


def test_resume_on_cluster_after_partial_run(full_sync, client, tmp_path):
    spec = parse_study(TINY)
    df1 = run_study(spec, tmp_path, client=client, quiet=True, stop_after=2)
    assert df1.attrs["run"]["stopped_early"]
    import time

    deadline = time.time() + 30  # cancelled tasks already running finish (and store) on their own
    while any(client.processing().values()) and time.time() < deadline:
        time.sleep(0.1)
    n_done = len(_mtimes(tmp_path))
    assert n_done >= 2 * 3
    df2 = run_study(spec, tmp_path, client=client, quiet=True)
    assert df2.attrs["run"]["points_cached"] == n_done
    assert df2.attrs["run"]["points_run"] == N_POINTS - n_done
    pd.testing.assert_frame_equal(stable(df2), stable(full_sync[1]), check_exact=True)


def test_sigkill_and_resume(full_sync, tmp_path):
    """Kill a real study process (SIGKILL) part-way; the rerun computes only the rest."""
    import signal
    import subprocess
    import sys
    import time

    path = write(tmp_path, TINY)
    out = tmp_path / "out"
    cmd = [
        sys.executable,
        "-m",
        "micromacro",
        "study",
        str(path),
        "-o",
        str(out),
        "--scheduler",
        "synchronous",
        "--quiet",
        "--no-plots",
    ]
    proc = subprocess.Popen(cmd)
    results = out / "store" / "results"
    deadline = time.time() + 60
    while time.time() < deadline and proc.poll() is None:
        if results.exists() and len(list(results.glob("*.json"))) >= 6:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the study ended before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = _mtimes(out)
    assert 6 <= len(done) < N_POINTS
    df = run_study(parse_study(TINY), out, scheduler="synchronous", quiet=True)
    assert df.attrs["run"]["points_cached"] == len(done)
    assert df.attrs["run"]["points_run"] == N_POINTS - len(done)
    assert all(_mtimes(out)[k] == v for k, v in done.items())
    pd.testing.assert_frame_equal(stable(df), stable(full_sync[1]), check_exact=True)


def test_a_point_stored_half_way_is_recomputed(tmp_path):
    """A corrupt (truncated) result file counts as missing."""
    spec = parse_study(TINY)
    run_study(spec, tmp_path, scheduler="synchronous", quiet=True, stop_after=1)
    files = sorted((tmp_path / "store" / "results").glob("*.json"))
    files[0].write_text(files[0].read_text()[:50])
    df = run_study(spec, tmp_path, scheduler="synchronous", quiet=True)
    assert df.attrs["run"]["points_cached"] == 2
    assert (df["status"] == "ok").all() and len(df) == N_POINTS


def test_keys_hash_inputs_and_code_version(monkeypatch):
    spec = parse_study(TINY)
    keys = set(studies._points(spec))
    assert len(keys) == N_POINTS
    assert keys == set(studies._points(parse_study(TINY)))
    assert keys.isdisjoint(
        studies._points(parse_study(TINY.replace("seeds = 2", "seeds = [2, 3]")))
    )
    monkeypatch.setattr(provenance, "_CODE_VERSIONS", {"result": "0+other", "packing": "0+other"})
    assert keys.isdisjoint(studies._points(spec))
    monkeypatch.setattr(provenance, "_CODE_VERSIONS", {})
    monkeypatch.setenv("MICROMACRO_CODE_VERSION", "pinned")
    assert studies.code_version() == f"{studies.__version__}+pinned"


def test_long_tasks_are_split_for_load_balance():
    spec = parse_study(
        GOOD_SWEEP.replace("N = [100]", "N = [1300]")
        .replace("[1.6]", "[1.05, 5.0]")
        .replace("ks_kn = [0.2]", "ks_kn = { start = 0.01, stop = 100, num = 15 }")
        + "seeds = 5\n"
    )
    tasks = studies._tasks(studies._points(spec).values())
    assert len(tasks) == 10
    balanced = studies._balance(tasks, 2)
    small = [t for t in balanced if t["rint_ratio"] == 1.05]
    big = [t for t in balanced if t["rint_ratio"] == 5.0]
    assert len(small) == 5 and all(len(t["points"]) == 15 for t in small)  # cheap: never split
    assert len(big) > 5 and sum(len(t["points"]) for t in big) == 75
    assert len({p["key"] for t in big for p in t["points"]}) == 75
    assert max(t["cost"] for t in big) <= sum(t["cost"] for t in tasks) / 8
    assert studies._balance(tasks, 1) == tasks


# --- failures --------------------------------------------------------------


def test_failing_point_is_recorded_and_the_rest_completes(tmp_path, monkeypatch):
    from micromacro.core import homogenization

    real = homogenization.homogenize

    def flaky(net, kn=1.0, ks=0.0, **kw):
        if net.rint_ratio == 1.05 and ks == 0.5:
            raise SingularNetworkError("the link network cannot carry load (test)")
        if net.rint_ratio == 1.6 and ks == 0.5 and net.n_particles == 60:
            raise RuntimeError("transient trouble (test)")
        return real(net, kn=kn, ks=ks, **kw)

    monkeypatch.setattr(homogenization, "homogenize", flaky)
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
    monkeypatch.setattr(homogenization, "homogenize", real)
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


# --- tables ----------------------------------------------------------------


def test_table_schema(full_sync):
    out, df = full_sync
    csv = pd.read_csv(out / "results.csv")
    par = pd.read_parquet(out / "results.parquet")
    for col in RESULT_COLUMNS + [
        "E1",
        "E2",
        "E3",
        "nu12",
        "nu32",
        "G23",
        "G12",
        "D11",
        "D66",
        "D12",
        "E_iso",
        "nu_iso",
        "K_iso",
        "G_iso",
        "E_affine",
        "nu_affine",
        "links_count",
        "links_coordination",
        "links_particles_with_0",
        "sum_length",
        "cell",
        "radius",
        "kn",
        "ks",
        "units",
        "status",
        "error",
        "sweeps",
        "time_links_s",
        "time_homogenize_s",
        "time_packing_s",
        "version",
        "code_version",
        "worker_peak_rss_mb",
        "packing_key",
        "key",
    ]:
        assert col in csv.columns, col
    assert list(csv.columns[: len(RESULT_COLUMNS)]) == RESULT_COLUMNS
    assert len(csv) == len(par) == N_POINTS
    assert list(par.columns) == list(csv.columns)
    for col in RESULT_COLUMNS:
        assert pd.api.types.is_numeric_dtype(par[col]), col
    assert par["N"].dtype.kind == "i" and par["seed"].dtype.kind == "i"
    assert np.isinf(par["ks_kn"]).sum() == 8
    # one row per packing x rint_ratio x ks_kn
    assert not par.duplicated(["N", "seed", "rint_ratio", "ks_kn"]).any()
    # links_per_particle is m/N, E_theory follows eq. 17 from the stored sum of lengths
    assert np.allclose(par["links_per_particle"], par["links_count"] / par["N"])
    fin = par[par["kn"] > 0]
    a = fin["ks_kn"]
    expect = (
        np.pi
        * fin["radius"] ** 2
        * fin["sum_length"]
        / (3 * fin["cell"] ** 3)
        * (2 + 3 * a)
        / (4 + a)
    )
    assert np.allclose(fin["E_theory"], expect, rtol=1e-12)


def test_summary_over_seeds(full_sync):
    out, df = full_sync
    summ = pd.read_csv(out / "summary.csv")
    assert len(summ) == N_POINTS // 2
    for col in (
        "E_mean",
        "E_mean_std",
        "E_mean_ci95",
        "nu_mean_ci95",
        "dE_E_std",
        "E_theory",
        "n_seeds",
        "n_failed",
        "packing_fraction",
        "links_per_particle",
    ):
        assert col in summ.columns, col
    assert (summ["n_seeds"] == 2).all() and (summ["n_failed"] == 0).all()
    from scipy import stats

    row = summ[
        (summ["N"] == 120) & np.isclose(summ["rint_ratio"], 1.6) & np.isclose(summ["ks_kn"], 0.5)
    ].iloc[0]
    v = df[(df["N"] == 120) & (df["rint_ratio"] == 1.6) & (df["ks_kn"] == 0.5)]["E_mean"].to_numpy()
    assert row["E_mean"] == pytest.approx(v.mean(), rel=1e-12)
    assert row["E_mean_std"] == pytest.approx(v.std(ddof=1), rel=1e-9)
    assert row["E_mean_ci95"] == pytest.approx(
        stats.t.ppf(0.975, 1) * v.std(ddof=1) / np.sqrt(2), rel=1e-9
    )
    run = json.loads((out / "run.json").read_text())
    assert run["points"] == N_POINTS and run["worker_peak_rss_mb"] > 10


# --- study files -----------------------------------------------------------


def test_ks_range_and_defaults(tmp_path):
    spec = load_study(
        write(
            tmp_path,
            """\
        [defaults]
        seeds = 3
        packing = { protocol = "jam" }

        [[sweep]]
        name = "ks"
        N = 300
        rint_ratio = 1.3
        ks_kn = { start = 0.01, stop = 100, num = 17, zero = true, infinity = true }

        [[sweep]]
        name = "size"
        N = [50, 100]
        rint_ratio = [1.05]
        ks_kn = ["inf", 0.2]
        seeds = [7, 8]
        """,
        )
    )
    ks, size = spec.sweeps
    assert ks.ks_kn[0] == 0 and ks.ks_kn[-1] == math.inf and len(ks.ks_kn) == 19
    assert np.allclose(ks.ks_kn[1:-1], np.logspace(-2, 2, 17))
    assert ks.seeds == (0, 1, 2) and size.seeds == (7, 8)
    assert ks.packing == {"protocol": "jam"}
    assert ks.figures == ("fig5", "fig6", "fig7", "fig8", "fig9") and size.figures == (
        "fig2",
        "fig3",
        "fig5",
        "fig6",
        "fig7",
        "fig8",
        "fig9",
    )
    assert size.ks_kn == (math.inf, 0.2)
    assert spec.n_points == 19 * 3 + 2 * 2 * 2


def _error(tmp_path, text) -> str:
    path = write(tmp_path, text)
    with pytest.raises(InputError) as exc:
        load_study(path)
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


GOOD_SWEEP = """\
[[sweep]]
name = "a"
N = [100]
rint_ratio = [1.6]
ks_kn = [0.2]
"""


def test_unknown_key_names_key_and_line(tmp_path):
    msg = _error(tmp_path, GOOD_SWEEP + "rint_ratios = [1.3]\n")
    assert (
        "study.toml:6" in msg
        and "rint_ratios" in msg
        and "unknown key" in msg
        and "rint_ratio" in msg
    )
    msg = _error(tmp_path, "[defaults]\nseed = 3\n\n" + GOOD_SWEEP)
    assert "study.toml:2" in msg and "'seed'" in msg and "seeds" in msg


def test_wrong_type_names_key_and_line(tmp_path):
    msg = _error(tmp_path, GOOD_SWEEP.replace("N = [100]", 'N = ["many"]'))
    assert "study.toml:3" in msg and "sweep[0].N" in msg and "many" in msg
    msg = _error(
        tmp_path,
        GOOD_SWEEP
        + GOOD_SWEEP.replace('"a"', '"b"').replace(
            "ks_kn = [0.2]", "ks_kn = { start = 1, num = 3 }"
        ),
    )
    assert "sweep[1].ks_kn.stop" in msg and "study.toml:10" in msg


def test_empty_grid(tmp_path):
    msg = _error(tmp_path, GOOD_SWEEP.replace("ks_kn = [0.2]", "ks_kn = []"))
    assert "sweep[0].ks_kn" in msg and "empty" in msg and "study.toml:5" in msg
    msg = _error(tmp_path, GOOD_SWEEP.replace("N = [100]", "N = []"))
    assert "sweep[0].N" in msg and "study.toml:3" in msg
    msg = _error(tmp_path, "[study]\nname = 'x'\n")
    assert "sweep" in msg and "missing" in msg


def test_bad_values(tmp_path):
    assert "ks_kn" in _error(tmp_path, GOOD_SWEEP.replace("[0.2]", "[-1]"))
    assert "rint_ratio" in _error(tmp_path, GOOD_SWEEP.replace("[1.6]", "[0.5]"))
    assert "duplicate sweep name" in _error(tmp_path, GOOD_SWEEP + GOOD_SWEEP)
    assert "not valid TOML" in _error(tmp_path, GOOD_SWEEP + "N = \n")
    assert "packing.seed" in _error(tmp_path, GOOD_SWEEP + "packing = { seed = 3 }\n")


def test_rint_too_large_for_smallest_n_fails_before_any_work(tmp_path, monkeypatch):
    from micromacro.generate import compaction

    def boom(*a, **k):
        raise AssertionError("no work may start")

    monkeypatch.setattr(compaction, "pack", boom)
    text = GOOD_SWEEP.replace("N = [100]", "N = [200, 2000]").replace("[1.6]", "[1.6, 5.0]")
    msg = _error(tmp_path, text)
    assert "rint_ratio 5" in msg and "N = 200" in msg and "N >= 12" in msg and "study.toml:3" in msg
    out = tmp_path / "out"
    code = main(
        [
            "study",
            str(tmp_path / "study.toml"),
            "-o",
            str(out),
            "--scheduler",
            "synchronous",
            "--quiet",
        ]
    )
    assert code == 2 and not out.exists()
    assert studies.min_particles(5.0) > 1200 and studies.min_particles(1.6) < 60


def test_cli_error_is_one_line(tmp_path, capsys):
    path = write(tmp_path, GOOD_SWEEP + "bogus = 1\n")
    assert main(["study", str(path), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("micromacro: error:") and "bogus" in err[0]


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


def test_example_studies_are_valid():
    root = Path(__file__).resolve().parents[1] / "examples"
    paper = load_study(root / "paper.toml")
    figs = {f for s in paper.sweeps for f in s.figures}
    assert figs >= {"fig2", "fig3", "fig5", "fig6", "fig7", "fig8", "fig9"}
    fig2_n = {n for s in paper.sweeps if "fig2" in s.figures for n in s.N}
    assert min(fig2_n) <= 50 and max(fig2_n) >= 10_000
    for name, r in (("fig5", 1.05), ("fig6", 1.3), ("fig7", 1.6), ("fig8", 5.0)):
        ks = [a for s in paper.sweeps if name in s.figures and r in s.rint_ratio for a in s.ks_kn]
        fin = [a for a in ks if 0 < a < math.inf]
        assert (
            len(set(fin)) >= 15
            and min(fin) <= 0.01
            and max(fin) >= 100
            and 0 in ks
            and math.inf in ks
        )
    assert all(len(s.seeds) == 5 for s in paper.sweeps)
    load_study(root / "quick.toml")
