"""Task functions run on the workers; their arguments and results are small dicts.

:func:`packing_task` generates and stores one packing; :func:`link_task` builds the
link network of one (packing, rint_ratio) once (eq. 1, 21) and homogenizes it for
every k_S/k_N of the task (eq. 24: D_e; eq. 25-29: the constants), storing each point
the moment it is done, as a flat record (:func:`flatten`).

A point that fails with :class:`~micromacro.errors.InputError` (e.g. a singular
network) is stored as ``failed`` (the user's input: not retried unless asked); any
other error is stored as ``error`` and retried on the next run. A packing that cannot
be read from the store is regenerated in the worker (and, if that fails too, an
``error``), never a ``failed`` point.
"""

from __future__ import annotations

import json
import logging
import math
import resource
import socket
import sys
import time
import traceback
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from micromacro._version import __version__
from micromacro.columns import option_column
from micromacro.core.elastic import directional_range
from micromacro.errors import InputError
from micromacro.provenance import code_version
from micromacro.studies import store
from micromacro.studies.axes import (
    DEFAULT_AREA,
    DEFAULT_LINK_RULE,
    DEFAULT_MIN_AREA,
    DEFAULT_NETWORK,
    MONO,
)
from micromacro.studies.plan import stiffnesses
from micromacro.util import one_blas_thread

__all__ = [
    "packing_task",
    "link_task",
    "flatten",
    "failure_status",
    "task_record",
    "option_fields",
]

log = logging.getLogger(__name__)

#: packing statistics copied from the packing's meta into each result (packing_meta_*)
_PACKING_META = ("steps", "rounds", "max_overlap", "mean_overlap", "contacts", "z", "rattlers")
#: radius statistics of the result's input (number- and volume-weighted means, R_max/R_min)
_RADIUS_STATS = ("R_number_mean", "R_volume_mean", "size_ratio")


def peak_rss_mb() -> float:
    """Peak resident memory of this process (MB)."""
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r / 1024.0 if sys.platform != "darwin" else r / 2**20


def failure_status(exc: BaseException) -> str:
    """``failed`` for the user's input (InputError), ``error`` for anything else."""
    return "failed" if isinstance(exc, InputError) else "error"


def error_line(exc: BaseException) -> str:
    """``Type: message`` on one line (at most 500 characters)."""
    return f"{exc.__class__.__name__}: {exc}".splitlines()[0][:500]


def packing_task(job: dict) -> str:
    """Generate and store one packing (unless a verified copy is stored); return its path."""
    path = Path(job["path"])
    if store.packing_stored(path):
        return str(path)
    from micromacro.generate import compaction
    from micromacro.io import write_packing

    t0 = time.perf_counter()
    graded = {"psd": job["psd_argument"]} if job.get("psd_argument") else {}
    with one_blas_thread(), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        p = compaction.pack(
            job["N"],
            seed=job["seed"],
            radius=job["radius"],
            progress=False,
            threads=1,  # one worker per core already
            **job["options"],
            **graded,
        )
    elapsed = time.perf_counter() - t0
    header = {
        "key": job["key"],
        "seed": job["seed"],
        "options": json.dumps(job["options"], sort_keys=True),
        "packing_fraction": repr(p.packing_fraction),
    }
    if graded:
        header["psd"] = job["psd"]
    header |= {
        k: v for k, v in p.meta.items() if isinstance(v, (int, float, str)) and k not in header
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    write_packing(p, path, header=header)
    info = {
        "key": job["key"],
        "N": p.n,
        "seed": job["seed"],
        "radius": p.radius,
        "cell": p.cell.to_json(),
        "packing_fraction": p.packing_fraction,
        "options": job["options"],
        "psd": job.get("psd", MONO),
        "sha256": store.file_sha256(path),
        "time_packing_s": elapsed,
        "code_version": code_version("packing"),
        "version": __version__,
        "meta": {
            k: v for k, v in p.meta.items() if isinstance(v, (int, float, str, bool, type(None)))
        },
        "warnings": sorted({str(w.message).splitlines()[0] for w in caught}),
        "worker_peak_rss_mb": peak_rss_mb(),
        "host": socket.gethostname(),
    }
    store.write_json(path.with_suffix(".json"), info)  # written last: marks it complete
    return str(path)


def task_record(task: dict) -> dict[str, Any]:
    """The fields every point of a link task shares (its inputs)."""
    pj = task["packing"]
    rec: dict[str, Any] = {
        "N": pj["N"],
        "seed": pj["seed"],
        "radius": pj["radius"],
        "psd": pj.get("psd", MONO),
        "network": task.get("network", DEFAULT_NETWORK),
        "min_area": task.get("min_area", DEFAULT_MIN_AREA),
        "rint_ratio": task["rint_ratio"],
        "area": task.get("area", DEFAULT_AREA),
        "link_rule": task.get("link_rule", DEFAULT_LINK_RULE),
        "packing_key": pj["key"],
        "task": task["id"],
    }
    return rec | option_fields(pj["options"], task["homogenize"])


def option_fields(packing: dict, homogenize: dict) -> dict[str, Any]:
    """The ``packing = {…}`` and ``homogenize = {…}`` options of a point as table cells,
    under their columns (:func:`micromacro.conventions.option_column`)."""
    tables = (("packing", packing), ("homogenize", homogenize))
    return {option_column(t, k): _column_value(v) for t, opts in tables for k, v in opts.items()}


def _column_value(value: Any) -> Any:
    """An option as a table cell: a list of numbers (``aspect``) as ``1:1:2``."""
    if isinstance(value, (list, tuple)):
        return ":".join(f"{float(v):g}" for v in value)
    return value


def point_record(base: dict, point: dict) -> dict[str, Any]:
    """``base`` plus the point's k_S/k_N, stiffnesses, units, moment ratios and key."""
    kn, ks, units = stiffnesses(point["ks_kn"])
    moments = {"kb_kn": point.get("kb_kn", 0.0), "kt_ks": point.get("kt_ks", 0.0)}
    return dict(base, ks_kn=point["ks_kn"], kn=kn, ks=ks, units=units, key=point["key"]) | moments


def _stored_packing(pj: dict, path: Path):
    """Read the task's packing from the store; regenerate it once if missing or damaged."""
    try:
        return store.load_packing(path)
    except store.StoreError as err:
        log.warning("%s; regenerating it in this worker", err)
    packing_task(dict(pj, path=str(path)))
    return store.load_packing(path)  # a second StoreError: an 'error' point, retried


def _packing_fields(packing, pinfo: dict) -> dict[str, Any]:
    rec: dict[str, Any] = {
        "cell": packing.cell.to_json(),
        "packing_fraction": packing.packing_fraction,
        "time_packing_s": pinfo.get("time_packing_s", math.nan),
        "packing_warnings": "; ".join(pinfo.get("warnings") or []),
    }
    meta = pinfo.get("meta") or {}
    for k in _PACKING_META:
        v = meta.get(k)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            rec[f"packing_meta_{k}"] = v
    return rec


def _network(task: dict, path: Path, base: dict) -> Callable:
    """Build the task's network (filling ``base``) and return homogenize(kn, ks)."""
    from micromacro.core.network import links

    packing, pinfo = _stored_packing(task["packing"], path)
    base.update(_packing_fields(packing, pinfo))
    network = task.get("network", DEFAULT_NETWORK)
    cutoff = network == DEFAULT_NETWORK  # a tessellation takes the facet areas
    net = links(
        packing,
        task["rint_ratio"],
        network=network,
        area=task.get("area", DEFAULT_AREA) if cutoff else None,
        link_rule=task.get("link_rule", DEFAULT_LINK_RULE),
        min_area=task.get("min_area", DEFAULT_MIN_AREA),
    )
    homogenize = _homogenizer(net, task["homogenize"], packing.positions)
    stats = net.stats()
    base |= {f"links_{k}": v for k, v in stats.items()}
    base["links_per_particle"] = stats["per_particle"]
    base["sum_length"] = stats["sum_length"]
    base["theory_prefactor"] = net.geometry_ratio  # Σ A_l L_l/3V, eq. 17 (1 for facets)
    return homogenize


def _homogenizer(net, options: dict, positions) -> Callable:
    """homogenize(kn, ks, kb_kn, kt_ks) for one network, assembled once for all its points."""
    from micromacro.core import homogenization

    opts: dict[str, Any] = {**options, "threads": 1}  # one task per core already (STUDY_SET)
    h = homogenization.Homogenizer(net, form=opts.pop("form", "symmetric"), positions=positions)
    return lambda kn, ks, kb_kn=0.0, kt_ks=0.0: h(kn, ks, kb_kn=kb_kn, kt_ks=kt_ks, **opts)


def _solve_point(rec: dict, homogenize: Callable | None, net_error: Exception | None) -> None:
    """Homogenize one point into ``rec`` (or record why it failed)."""
    t1 = time.perf_counter()
    try:
        if net_error is not None:
            raise net_error
        assert homogenize is not None
        rec.update(flatten(homogenize(rec["kn"], rec["ks"], rec["kb_kn"], rec["kt_ks"])))
        rec["status"], rec["error"] = "ok", ""
    except Exception as exc:  # noqa: BLE001 - recorded, the study goes on
        rec["status"], rec["error"] = failure_status(exc), error_line(exc)
        if rec["status"] == "error":
            rec["traceback"] = "".join(traceback.format_exception(exc))[-4000:]
    rec["time_homogenize_s"] = time.perf_counter() - t1


def link_task(task: dict, packing_path: str | None = None) -> dict:
    """Build the link network of one (packing, rint_ratio) and homogenize it for every
    point of the task; store each point the moment it is done. Returns a small summary."""
    path = Path(packing_path or task["packing"]["path"])
    results = Path(task["store"]) / "results"
    base = task_record(task) | {"host": socket.gethostname()}
    done = []
    with one_blas_thread():
        t0 = time.perf_counter()
        homogenize, net_error = None, None
        try:
            homogenize = _network(task, path, base)
        except Exception as exc:  # noqa: BLE001 - recorded per point
            net_error = exc
        base["time_links_s"] = time.perf_counter() - t0
        for pt in task["points"]:
            rec = point_record(base, pt)
            _solve_point(rec, homogenize, net_error)
            rec["worker_peak_rss_mb"] = peak_rss_mb()
            rec["code_version"] = task.get("code_version") or code_version("result")
            store.write_json(results / f"{pt['key']}.json", rec)
            done.append((pt["key"], rec["status"], rec["error"]))
    return {"task": task["id"], "points": done, "worker_peak_rss_mb": peak_rss_mb()}


def flatten(res) -> dict:
    """Flat record of a Homogenization (E, G in units of k_N, or of k_S when k_N = 0)."""
    rec: dict[str, Any] = {
        "E_mean": float(res.E_mean),
        "nu_mean": float(res.nu_mean),
        "G_mean": float(res.G_mean),
    }
    for names, values in (
        (("E1", "E2", "E3"), res.E),
        (("nu12", "nu13", "nu21", "nu23", "nu31", "nu32"), res.nu),
        (("G23", "G31", "G12"), res.G),
    ):
        rec |= {name: float(v) for name, v in zip(names, values)}
    for k in ("dE_E", "dnu_nu", "dG_G", "Delta_D"):
        rec[k] = float(res.anisotropy.get(k, math.nan))
    for k, v in res.anisotropy.items():
        if k not in rec and isinstance(v, (int, float)):
            rec[f"anisotropy_{k}"] = float(v)
    D = np.asarray(res.D, float)
    # (max − min)/mean of E(n) over all directions: the anisotropy the axes can miss
    rec["dE_E_directions"] = float(directional_range(D)["spread"])
    rec |= {f"D{a + 1}{b + 1}": float(D[a, b]) for a in range(6) for b in range(a, 6)}
    rec |= {f"{k}_iso": float(res.isotropic.get(k, math.nan)) for k in ("E", "nu", "K", "G")}
    rec["asymmetry"] = float(getattr(res, "asymmetry", 0.0))  # ‖D − Dᵀ‖/‖D‖, force-based rules
    rec |= {k: float(res.input.get(k, math.nan)) for k in _RADIUS_STATS}
    rec["E_affine"] = float(res.affine.get("E", math.nan))
    rec["nu_affine"] = float(res.affine.get("nu", math.nan))
    rec["E_theory"] = float(res.theory.get("E", math.nan))
    rec["nu_theory"] = float(res.theory.get("nu", math.nan))
    rec |= {f"timing_{k}_s": float(v) for k, v in (res.timings or {}).items()}
    sol = getattr(res, "solver", None) or {}
    if "name" in sol:
        rec["solver"] = str(sol["name"])
    if "iterations" in sol:
        it = sol["iterations"]
        rec["solver_iterations"] = int(np.max(it)) if np.size(it) else 0
    rec["version"] = str(getattr(res, "version", __version__))
    return rec
