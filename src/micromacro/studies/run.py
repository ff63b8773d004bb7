"""``run_study``: plan, run and tabulate a study, resuming from its store.

The steps: check the arguments and the output folder (a *different* study's folder is
refused unless ``force``), plan the points still missing (:mod:`.plan`, :mod:`.store`),
write ``study.json``/``study.toml``, run the packing and link tasks on an executor
(:mod:`.executors`) while a :class:`RunTracker` counts them and stores the points that
could not run, then rebuild the tables (:mod:`.tables`) and write ``run.json``.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from micromacro._version import __version__
from micromacro.errors import InputError
from micromacro.provenance import code_version
from micromacro.studies import executors, store
from micromacro.studies.plan import Point, balance, points, tasks
from micromacro.studies.spec import StudySpec, load_study
from micromacro.studies.tables import build_tables
from micromacro.studies.tasks import error_line, failure_status, point_record, task_record
from micromacro.util import atomic_write, json_ready, progress_bar

__all__ = ["run_study", "RunTracker"]

_ADDRESS_RE = re.compile(r"^(tcp|tls|ucx|inproc|ws|wss)://\S+$")


def _note(msg: str, quiet: bool) -> None:
    if not quiet:
        print(f"micromacro: {msg}", file=sys.stderr, flush=True)


def _check_arguments(scheduler: str | None, stop_after: int | None) -> None:
    if scheduler not in (None, "", "local", "synchronous") and not _ADDRESS_RE.match(
        str(scheduler)
    ):
        raise InputError(
            f"--scheduler must be 'local', 'synchronous' or a scheduler address like "
            f"tcp://host:8786, got {scheduler!r}"
        )
    if stop_after is not None and stop_after < 1:
        raise InputError(f"stop_after must be >= 1, got {stop_after}")


def _identity(spec: StudySpec) -> dict:
    """What makes two studies the same (not where the file was, nor the code version)."""
    d = {k: v for k, v in spec.as_dict().items() if k in ("name", "description", "sweeps")}
    return json.loads(json.dumps(json_ready(d, nan_as_none=False), allow_nan=True))


def _claim_folder(out: Path, spec: StudySpec, force: bool) -> None:
    """Refuse to run into the output folder of a different study (unless ``force``)."""
    old = store.read_json(out / "study.json")
    if old is None or force:
        return
    mine = _identity(spec)
    if {k: old.get(k) for k in mine} != mine:
        what = "other sweeps" if old.get("name") == spec.name else f"study {old.get('name')!r}"
        raise InputError(
            f"{out}: holds the results of a different study ({what}); use another output "
            "folder, or --force (force=True) to run this study there (its tables and "
            "study.toml are replaced; stored points are kept and reused)"
        )


def _open_store(out: Path) -> Path:
    st = out / "store"
    try:
        (st / "packings").mkdir(parents=True, exist_ok=True)
        (st / "results").mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(f"{out}: cannot create the output folder ({err.strerror or err})") from err
    return st


@dataclass
class Plan:
    """What a run has to do."""

    points: dict[str, Point]
    cached: int
    todo: list[Point]
    tasks: list[dict]
    pack_jobs: list[dict]


def _plan(spec: StudySpec, st: Path, retry_failed: bool) -> Plan:
    """The points still missing, their link tasks and the packings to generate."""
    pts = points(spec, st)
    todo = [
        pt
        for key, pt in pts.items()
        if not store.is_done(store.read_json(st / "results" / f"{key}.json"), retry_failed)
    ]
    todo_tasks = tasks(todo)
    tag = hashlib.sha256(f"{time.time_ns()}{os.getpid()}".encode()).hexdigest()[:6]
    for t in todo_tasks:
        t |= {"store": str(st), "store_tag": tag, "code_version": code_version("result")}
    todo_tasks.sort(key=lambda t: -t["cost"])  # longest first (load balance)
    jobs = {t["packing"]["key"]: t["packing"] for t in todo_tasks}
    pack_jobs = sorted(
        (j for j in jobs.values() if not store.packing_stored(j["path"])), key=lambda j: -j["N"]
    )
    return Plan(pts, len(pts) - len(todo), todo, todo_tasks, pack_jobs)


def _write_study(out: Path, spec: StudySpec) -> None:
    codes = {
        "code_version": code_version("result"),
        "packing_code_version": code_version("packing"),
    }
    store.write_json(out / "study.json", spec.as_dict() | codes)
    if spec.text is not None:
        with atomic_write(out / "study.toml", "w") as fh:
            fh.write(spec.text)


class RunTracker:
    """Counts what the executor reports, drives the bar, stores the points that could not run."""

    def __init__(self, store_dir: Path, quiet: bool):
        self.store_dir, self.quiet = store_dir, quiet
        self.bar: Any = None
        self.counts = {"packings_run": 0, "tasks_run": 0, "points_run": 0, "points_failed": 0}
        self.tasks = 0
        self.peak_rss_mb = 0.0

    def start(self, todo: list[dict], pack_jobs: list[dict], n_workers: int) -> list[dict]:
        """The balanced link tasks for ``n_workers``; opens the bar over all tasks."""
        balanced = balance(todo, n_workers)
        self.tasks = len(balanced)
        total = len(balanced) + len(pack_jobs)
        self.bar = progress_bar(total, "study", enabled=not self.quiet, unit="task", leave=True)
        return balanced

    @property
    def ran(self) -> int:
        """Tasks ended in this run (packings and link tasks): what the bar counted."""
        return self.counts["packings_run"] + self.counts["tasks_run"]

    def _advance(self, points_run: int, failed: int) -> None:
        self.counts["points_run"] += points_run
        self.counts["points_failed"] += failed
        if self.bar is not None:
            self.bar.set_postfix_str(f"failed points {self.counts['points_failed']}", refresh=False)
            self.bar.update(1)

    def on_pack(self, job: dict) -> None:
        self.counts["packings_run"] += 1
        self._advance(0, 0)

    def on_task(self, task: dict, summary: dict) -> None:
        self.counts["tasks_run"] += 1
        self.peak_rss_mb = max(self.peak_rss_mb, summary.get("worker_peak_rss_mb", 0.0))
        nfail = sum(1 for _, status, _ in summary["points"] if status != "ok")
        self._advance(len(summary["points"]), nfail)

    def on_pack_error(self, task: dict, exc: BaseException) -> None:
        """The packing (or the whole task) failed: store every point of the task."""
        self.counts["tasks_run"] += 1
        base = task_record(task) | {
            "status": failure_status(exc),
            "error": error_line(exc),
            "code_version": code_version("result"),
        }
        for p in task["points"]:
            store.write_json(self.store_dir / "results" / f"{p['key']}.json", point_record(base, p))
        self._advance(len(task["points"]), len(task["points"]))

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _executor_mode(scheduler: str | None, client: Any) -> str:
    if scheduler == "synchronous" and client is None:
        return "synchronous"
    return "client" if client is not None else (scheduler or "local")


def _run_on_dask(client: Any, plan: Plan, tracker: RunTracker, stop_after: int | None) -> None:
    n_workers = max(1, len(client.scheduler_info().get("workers", {})))
    balanced = tracker.start(plan.tasks, plan.pack_jobs, n_workers)
    executors.run_dask(client, plan.pack_jobs, balanced, tracker, stop_after)


def _execute(plan: Plan, tracker: RunTracker, options: dict) -> str | None:
    """Run the plan on the chosen executor; return the dashboard link (if any)."""
    mode, stop_after = options["mode"], options["stop_after"]
    if not plan.tasks:
        return None
    if mode in ("synchronous", "local"):  # this machine: compile before the workers start
        _warm_up(options["quiet"])
    if mode == "synchronous":
        balanced = tracker.start(plan.tasks, plan.pack_jobs, 1)
        executors.run_synchronous(plan.pack_jobs, balanced, tracker, stop_after)
        return None
    if mode == "client":
        _run_on_dask(options["client"], plan, tracker, stop_after)
        return None
    with executors.dask_client(
        options["scheduler"], options["workers"], options["processes"]
    ) as cl:
        link = executors.dashboard(cl)
        nw = len(cl.scheduler_info().get("workers", {}))
        _note(
            f"dask: {nw} worker(s) at {cl.scheduler.address}"
            + (
                f"; dashboard {link}"
                if link
                else "; no dashboard (pip install 'micromacro[dashboard]' for one)"
            ),
            options["quiet"],
        )
        _run_on_dask(cl, plan, tracker, stop_after)
        return link


def _warm_up(quiet: bool) -> None:
    """Compile the kernels once (:mod:`micromacro.warmup`); if that fails, the workers will."""
    from micromacro.warmup import warm_kernels

    try:
        warm_kernels(note=lambda msg: _note(msg, quiet))
    except (RuntimeError, OSError) as err:
        warnings.warn(f"{err}; the workers compile the kernels", stacklevel=2)


def _announce(spec: StudySpec, plan: Plan, quiet: bool) -> None:
    _note(
        f"study {spec.name!r}: {len(plan.points)} points in {len(spec.sweeps)} sweep(s); "
        f"{plan.cached} already stored, {len(plan.todo)} to compute "
        f"({len(plan.pack_jobs)} packing(s) to generate)",
        quiet,
    )


def _tables_after_interrupt(
    out: Path, spec: StudySpec, plan: Plan, tracker: RunTracker, wall: float, options: dict
) -> None:
    """Tables and run.json (``interrupted``) of the points stored before an interrupt."""
    quiet = options["quiet"]
    try:
        df = build_tables(out, spec)
        store.write_json(out / "run.json", _run_record(spec, plan, tracker, df, wall, options))
    except Exception as err:  # noqa: BLE001 - interrupted anyway; say why there are no tables
        warnings.warn(f"no tables of the stored points ({error_line(err)})", stacklevel=2)
    _note(
        f"interrupted: finished points are kept in {out / 'store'}; "
        "run the same command again to resume",
        quiet,
    )


def run_study(
    spec: StudySpec | str | os.PathLike,
    out_dir: str | os.PathLike,
    scheduler: str | None = None,
    quiet: bool = False,
    *,
    workers: int | None = None,
    retry_failed: bool = False,
    stop_after: int | None = None,
    processes: bool = True,
    client: Any = None,
    force: bool = False,
) -> pd.DataFrame:
    """Run (or resume) a study; write the store and tables into ``out_dir``; return results.

    Parameters
    ----------
    spec : StudySpec, str or os.PathLike
        The study (:func:`load_study`) or its TOML file.
    out_dir : str or os.PathLike
        The output folder: the store of packings and results, results.csv /
        results.parquet, summary.csv, failures.csv, run.json, study.json, study.toml.
    scheduler : str, optional
        None/"local" → a LocalCluster with one single-threaded worker per core
        (``workers`` to override); ``"synchronous"`` → everything in this process;
        ``"tcp://host:port"`` → an existing Dask cluster (its workers must see ``out_dir``).
    quiet : bool, optional
        No progress bar or messages on stderr.
    workers : int, optional
        Workers of the LocalCluster (default: one per core).
    retry_failed : bool, optional
        Also recompute points stored as failed with an InputError.
    stop_after : int, optional
        Stop after this many link tasks (testing a killed study; run.json says so).
    processes : bool, optional
        LocalCluster workers as processes (default) or threads of this process.
    client : distributed.Client, optional
        An existing ``distributed.Client`` to use (overrides ``scheduler``).
    force : bool, optional
        Run even if ``out_dir`` holds a different study (InputError otherwise); the
        same study resumes.

    Returns
    -------
    pandas.DataFrame
        The results table, a row per point (also written as results.csv /
        results.parquet); its ``attrs["run"]`` holds the run summary (also run.json).

    Raises
    ------
    InputError
        A bad study file or scheduler, ``stop_after`` < 1, an output folder that cannot
        be created or holds a different study (without ``force``).

    See Also
    --------
    load_study : read and validate a study file.

    Examples
    --------
    A sweep of two k_S/k_N values on one packing of 30 spheres, in this process:

    >>> import os, tempfile
    >>> import micromacro as mm
    >>> folder = tempfile.mkdtemp()
    >>> path = os.path.join(folder, "tiny.toml")
    >>> with open(path, "w") as f:
    ...     _ = f.write(
    ...         '[study]\\nname = "tiny"\\n\\n[[sweep]]\\nname = "ks"\\nN = [30]\\nseeds = 1\\n'
    ...         "rint_ratio = [1.2]\\nks_kn = [0.1, 1.0]\\n"
    ...     )
    >>> res = mm.run_study(path, os.path.join(folder, "out"), scheduler="synchronous", quiet=True)
    >>> res[["N", "rint_ratio", "ks_kn", "E_mean", "nu_mean"]].round(4)
        N  rint_ratio  ks_kn  E_mean  nu_mean
    0  30         1.2    0.1  0.6882   0.2542
    1  30         1.2    1.0  1.3957   0.0184
    >>> sorted(os.listdir(os.path.join(folder, "out")))[:4]
    ['failures.csv', 'results.csv', 'results.parquet', 'run.json']
    """
    if not isinstance(spec, StudySpec):
        spec = load_study(spec)
    _check_arguments(scheduler, stop_after)
    out = Path(out_dir)
    _claim_folder(out, spec, force)
    st = _open_store(out)
    t_start = time.time()
    plan = _plan(spec, st, retry_failed)
    _write_study(out, spec)
    _announce(spec, plan, quiet)
    tracker = RunTracker(st, quiet)
    options = {
        "mode": _executor_mode(scheduler, client),
        "scheduler": scheduler,
        "workers": workers,
        "processes": processes,
        "client": client,
        "stop_after": stop_after,
        "quiet": quiet,
    }
    stopped, link = False, None
    try:
        link = _execute(plan, tracker, options)
    except executors.Stop:
        stopped = True
    except KeyboardInterrupt:
        tracker.close()
        _tables_after_interrupt(out, spec, plan, tracker, time.time() - t_start, options)
        raise
    finally:
        tracker.close()
    return _finish(out, spec, plan, tracker, time.time() - t_start, options, stopped, link)


def _finish(
    out: Path,
    spec: StudySpec,
    plan: Plan,
    tracker: RunTracker,
    wall: float,
    options: dict,
    stopped: bool,
    link: str | None,
) -> pd.DataFrame:
    """Tables, run.json and the console summary."""
    df = build_tables(out, spec)
    failures = df[df["status"] != "ok"] if len(df) else df
    run = _run_record(spec, plan, tracker, df, wall, options, stopped, link)
    store.write_json(out / "run.json", run)
    df.attrs["run"] = run
    if not options["quiet"]:
        print_summary(run, failures, out)
    return df


def _run_record(
    spec: StudySpec,
    plan: Plan,
    tracker: RunTracker,
    df: pd.DataFrame,
    wall: float,
    options: dict,
    stopped: bool | None = None,
    link: str | None = None,
) -> dict:
    """The content of run.json; ``stopped`` None: the run was interrupted (Ctrl-C, SIGTERM)."""
    failures = df[df["status"] != "ok"] if len(df) else df
    return {
        "study": spec.name,
        "scheduler": options["mode"],
        "points": len(plan.points),
        "points_cached": plan.cached,
        "points_todo": len(plan.todo),
        "tasks": tracker.tasks,
        "tasks_run": tracker.counts["tasks_run"],
        "packings": len(plan.pack_jobs),
        "packings_run": tracker.counts["packings_run"],
        "points_run": tracker.counts["points_run"],
        "points_failed_this_run": tracker.counts["points_failed"],
        "points_failed": int(len(failures)),
        "complete": int((df["status"] == "ok").sum()) if len(df) else 0,
        "missing": len(plan.points) - len(df),
        "stopped_early": bool(stopped),
        "interrupted": stopped is None,
        "wall_s": wall,
        "worker_peak_rss_mb": tracker.peak_rss_mb if tracker.counts["tasks_run"] else None,
        "dashboard": link,
        "code_version": code_version("result"),
        "version": __version__,
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }


def print_summary(run: dict, failures: pd.DataFrame, out: Path) -> None:
    """The console summary of a run (stderr)."""
    p = sys.stderr
    ran = run["packings_run"] + run["tasks_run"]
    line = (
        f"micromacro: study {run['study']!r}: {run['complete']}/{run['points']} points ok, "
        f"{run['points_failed']} failed, {run['missing']} missing; ran {ran} task(s) "
        f"({run['packings_run']} packing, {run['tasks_run']} link) in {run['wall_s']:.1f} s"
    )
    if run["worker_peak_rss_mb"] is not None:
        line += f"; worker peak memory {run['worker_peak_rss_mb']:.0f} MB"
    print(line, file=p)
    if run["stopped_early"]:
        print("micromacro: stopped early (stop_after); run again to finish", file=p)
    if len(failures):
        print(f"micromacro: failed points (see {out / 'failures.csv'}):", file=p)
        for _, r in failures.head(20).iterrows():
            print(
                f"  N={r['N']} seed={r['seed']} network={r.get('network', 'cutoff')} "
                f"rint_ratio={r['rint_ratio']:g} "
                f"ks_kn={r['ks_kn']:g}: {r['error']}",
                file=p,
            )
        if len(failures) > 20:
            print(f"  ... and {len(failures) - 20} more", file=p)
    print(f"micromacro: tables in {out}/results.csv, results.parquet, summary.csv", file=p)
