"""Studies: executors, resume after a stop or a kill, keys, load balance, tables."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pandas as pd
import pytest

from micromacro import provenance, studies
from micromacro.errors import InputError
from micromacro.studies import RESULT_COLUMNS, executors, parse_study, plan, run_study
from micromacro.studies.store import StoreWarning
from micromacro.studies.tables import MODEL_AXES

from .studies_helpers import (  # noqa: F401 - fixtures
    GOOD_SWEEP,
    N_POINTS,
    N_TASKS,
    TINY,
    mtimes,
    pinned_code_fixture,
    stable,
    write,
)


@pytest.fixture(scope="module")
def client():
    """One small process cluster shared by the module (start-up is slow)."""
    from distributed import Client, LocalCluster

    for k, v in executors.WORKER_ENV.items():
        os.environ.setdefault(k, v)
    cluster = LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=50
    )
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


# --- executors ---------------------------------------------------------------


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


@pytest.mark.slow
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


@pytest.mark.slow
def test_existing_cluster_by_address(full_sync, client, tmp_path):
    df = run_study(parse_study(TINY), tmp_path, scheduler=client.scheduler.address, quiet=True)
    assert df.attrs["run"]["scheduler"] == client.scheduler.address
    pd.testing.assert_frame_equal(stable(df), stable(full_sync[1]), check_exact=True)
    with pytest.raises(InputError, match="scheduler"):
        run_study(parse_study(TINY), tmp_path, scheduler="nonsense", quiet=True)


@pytest.mark.slow
def test_workers_run_single_threaded_blas(client):
    def blas_threads():
        from threadpoolctl import threadpool_info

        from micromacro.util import one_blas_thread as _one_thread

        with _one_thread():
            return max([i["num_threads"] for i in threadpool_info()] + [1])

    assert client.submit(blas_threads, pure=False).result() == 1


# --- resume ----------------------------------------------------------------


def test_resume_runs_exactly_the_missing_tasks(full_sync, tmp_path):
    spec = parse_study(TINY)
    k = 3
    df1 = run_study(spec, tmp_path, scheduler="synchronous", quiet=True, stop_after=k)
    run1 = df1.attrs["run"]
    assert run1["stopped_early"] and run1["tasks_run"] == k
    stored = mtimes(tmp_path)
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
    after = mtimes(tmp_path)
    assert all(after[name] == t for name, t in stored.items())  # nothing recomputed
    pd.testing.assert_frame_equal(stable(df2), stable(full_sync[1]), check_exact=True)

    df3 = run_study(spec, tmp_path, scheduler="synchronous", quiet=True)
    assert df3.attrs["run"]["tasks_run"] == 0 and df3.attrs["run"]["packings_run"] == 0


@pytest.mark.slow
def test_resume_on_cluster_after_partial_run(full_sync, client, tmp_path):
    spec = parse_study(TINY)
    df1 = run_study(spec, tmp_path, client=client, quiet=True, stop_after=2)
    assert df1.attrs["run"]["stopped_early"]
    import time

    # cancelled tasks already running finish (and store) on their own, and the scheduler no
    # longer lists them: wait until no task is listed and the store has not grown for 2 s
    deadline, last, since = time.time() + 60, -1, time.time()
    while time.time() < deadline:
        count = len(mtimes(tmp_path))
        if count != last:
            last, since = count, time.time()
        elif not any(client.processing().values()) and time.time() - since > 2.0:
            break
        time.sleep(0.1)
    n_done = len(mtimes(tmp_path))
    assert n_done >= 2 * 3
    df2 = run_study(spec, tmp_path, client=client, quiet=True)
    assert df2.attrs["run"]["points_cached"] == n_done
    assert df2.attrs["run"]["points_run"] == N_POINTS - n_done
    pd.testing.assert_frame_equal(stable(df2), stable(full_sync[1]), check_exact=True)


#: TINY with five seeds: 60 points in 20 link tasks, long enough to be killed part-way
LONGER = TINY.replace("seeds = 2", "seeds = 5")
N_LONGER = N_POINTS * 5 // 2


@pytest.mark.slow
def test_sigkill_and_resume(tmp_path, pinned_code):
    """Kill a real study process (SIGKILL) at its first stored point; the rerun computes
    only the rest, and the tables equal those of an uninterrupted run."""
    import signal
    import subprocess
    import sys
    import time

    path = write(tmp_path, LONGER)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "micromacro", "study", str(path), "-o", str(out)]
    proc = subprocess.Popen(cmd + ["--scheduler", "synchronous", "--quiet", "--no-plots"])
    results = out / "store" / "results"
    deadline = time.time() + 300  # start-up (imports, Numba cache) is slow under load
    while time.time() < deadline and proc.poll() is None:
        if results.exists() and any(results.glob("*.json")):
            break
        time.sleep(0.01)
    assert proc.poll() is None, "the study ended before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = mtimes(out)
    assert 1 <= len(done) < N_LONGER
    spec = parse_study(LONGER)
    df = run_study(spec, out, scheduler="synchronous", quiet=True)
    assert df.attrs["run"]["points_cached"] == len(done)
    assert df.attrs["run"]["points_run"] == N_LONGER - len(done)
    assert all(mtimes(out)[k] == v for k, v in done.items())
    ref = run_study(spec, tmp_path / "ref", scheduler="synchronous", quiet=True)
    assert (ref["status"] == "ok").all() and len(ref) == N_LONGER
    pd.testing.assert_frame_equal(stable(df), stable(ref), check_exact=True)


def test_a_point_stored_half_way_is_recomputed(tmp_path):
    """A corrupt (truncated) result file counts as missing."""
    spec = parse_study(TINY)
    run_study(spec, tmp_path, scheduler="synchronous", quiet=True, stop_after=1)
    files = sorted((tmp_path / "store" / "results").glob("*.json"))
    files[0].write_text(files[0].read_text()[:50])
    with pytest.warns(StoreWarning, match="damaged store file"):  # before: silently missing
        df = run_study(spec, tmp_path, scheduler="synchronous", quiet=True)
    assert df.attrs["run"]["points_cached"] == 2
    assert (df["status"] == "ok").all() and len(df) == N_POINTS


def test_keys_hash_inputs_and_code_version(monkeypatch):
    spec = parse_study(TINY)
    keys = set(plan.points(spec))
    assert len(keys) == N_POINTS
    assert keys == set(plan.points(parse_study(TINY)))
    assert keys.isdisjoint(plan.points(parse_study(TINY.replace("seeds = 2", "seeds = [2, 3]"))))
    monkeypatch.setattr(provenance, "_CODE_VERSIONS", {"result": "0+other", "packing": "0+other"})
    assert keys.isdisjoint(plan.points(spec))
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
    tasks = plan.tasks(plan.points(spec).values())
    assert len(tasks) == 10
    balanced = plan.balance(tasks, 2)
    small = [t for t in balanced if t["rint_ratio"] == 1.05]
    big = [t for t in balanced if t["rint_ratio"] == 5.0]
    assert len(small) == 5 and all(len(t["points"]) == 15 for t in small)  # cheap: never split
    assert len(big) > 5 and sum(len(t["points"]) for t in big) == 75
    assert len({p["key"] for t in big for p in t["points"]}) == 75
    assert max(t["cost"] for t in big) <= sum(t["cost"] for t in tasks) / 8
    assert plan.balance(tasks, 1) == tasks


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
        if col in MODEL_AXES:  # text: the grading, the area and link rules (their defaults)
            assert (par[col] == MODEL_AXES[col]).all(), col
        else:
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
