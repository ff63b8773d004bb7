"""Executors that run a study's tasks: Dask (a LocalCluster or a running scheduler) or
synchronous (in this process, in order; for debugging).

Both call back a *tracker* (:class:`Tracker`) as tasks end: ``on_pack(job)`` when a
packing task ends, ``on_task(task, summary)`` when a link task returns and
``on_pack_error(task, exc)`` when a link task could not run (its packing failed, or
the task itself was lost). Workers are single-threaded: BLAS/OpenMP/Numba limited to
one thread per worker (:data:`WORKER_ENV`).
"""

from __future__ import annotations

import contextlib
import logging
import os
import warnings
from collections.abc import Iterator
from typing import Any, Protocol

from micromacro.errors import InputError
from micromacro.studies.tasks import link_task, packing_task

__all__ = ["WORKER_ENV", "Stop", "Tracker", "machine_cores", "run_synchronous", "run_dask"]

log = logging.getLogger(__name__)

#: environment of the local worker processes: one thread each
WORKER_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
}


class Tracker(Protocol):
    """What the executors report to (see the module docstring)."""

    def on_pack(self, job: dict) -> None: ...

    def on_task(self, task: dict, summary: dict) -> None: ...

    def on_pack_error(self, task: dict, exc: BaseException) -> None: ...


class Stop(Exception):
    """Raised by an executor after ``stop_after`` link tasks (a simulated kill)."""


def machine_cores() -> int:
    """Cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def run_synchronous(
    pack_jobs: list[dict], tasks: list[dict], tracker: Tracker, stop_after: int | None
) -> None:
    """Run everything in this process, in order (debugging; no Dask)."""
    failed_packings: dict[str, BaseException] = {}
    for job in pack_jobs:
        try:
            packing_task(job)
        except Exception as exc:  # noqa: BLE001 - recorded in the points that need it
            failed_packings[job["key"]] = exc
        tracker.on_pack(job)
    for n, t in enumerate(tasks, start=1):
        failure = failed_packings.get(t["packing"]["key"])
        if failure is not None:
            tracker.on_pack_error(t, failure)
        else:
            tracker.on_task(t, link_task(t))
        if stop_after is not None and n >= stop_after:
            raise Stop()


@contextlib.contextmanager
def _worker_environment() -> Iterator[None]:
    """:data:`WORKER_ENV` set while the local worker processes start (they inherit it)."""
    old = {k: os.environ.get(k) for k in WORKER_ENV}
    os.environ.update(WORKER_ENV)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextlib.contextmanager
def dask_client(
    scheduler: str | None, workers: int | None, processes: bool = True
) -> Iterator[Any]:
    """A ``distributed.Client``: of a new LocalCluster, or connected to ``scheduler``."""
    from distributed import Client, LocalCluster

    if scheduler not in (None, "", "local"):
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as err:
            raise InputError(f"cannot connect to the Dask scheduler {scheduler!r}: {err}") from err
        try:
            yield client
        finally:
            client.close()
        return
    with _worker_environment():
        cluster = LocalCluster(
            n_workers=workers or machine_cores(),
            threads_per_worker=1,
            processes=processes,
            dashboard_address=":0",
            silence_logs=logging.ERROR,
        )
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def dashboard(client: Any) -> str | None:
    """The dashboard link (None without bokeh, or if the scheduler does not give one)."""
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return None
    try:
        return client.dashboard_link
    except Exception as err:  # noqa: BLE001 - the link is optional; say why it is missing
        warnings.warn(f"no Dask dashboard link ({err.__class__.__name__}: {err})", stacklevel=2)
        return None


def _submit(client: Any, pack_jobs: list[dict], tasks: list[dict]) -> tuple[dict, dict]:
    """Submit every packing and link task (longest first); return futures → job / task."""
    top = max([t["cost"] for t in tasks] + [1.0])
    pack_futs = {
        job["key"]: client.submit(
            packing_task, job, key=f"pack-{job['key']}", pure=False, priority=int(1e6 + job["N"])
        )
        for job in pack_jobs
    }
    link_futs = {}
    for t in tasks:
        fut = client.submit(
            link_task,
            t,
            pack_futs.get(t["packing"]["key"]),
            key=f"links-{t['id']}-{t['store_tag']}",
            pure=False,
            priority=int(1e6 * t["cost"] / top),
            retries=1,
        )
        link_futs[fut] = t
    return {f: j for j, f in zip(pack_jobs, pack_futs.values())}, link_futs


def run_dask(
    client: Any,
    pack_jobs: list[dict],
    tasks: list[dict],
    tracker: Tracker,
    stop_after: int | None,
) -> None:
    """Run the tasks on a Dask cluster; report each as it ends."""
    from distributed import as_completed

    pack_of, link_futs = _submit(client, pack_jobs, tasks)
    n = 0
    try:
        for fut in as_completed(list(link_futs) + list(pack_of)):
            if fut in pack_of:
                tracker.on_pack(pack_of[fut])  # a failure shows in the link tasks that need it
                continue
            t = link_futs[fut]
            if fut.status == "finished":
                tracker.on_task(t, fut.result())
            else:
                tracker.on_pack_error(t, fut.exception())
            n += 1
            if stop_after is not None and n >= stop_after:
                raise Stop()
    except BaseException:
        for f in list(link_futs) + list(pack_of):
            f.cancel()
        raise
