"""Planning a study: its distinct points, their store keys, and the tasks that compute them.

A *point* is one (packing, network, rint_ratio, area, link_rule, ks_kn, kb_kn, kt_ks,
homogenize options; a tessellation ``network`` has rint_ratio None); a
*packing job* one (N, seed, radius, psd, packing options). Keys are SHA-256 hashes of every input of the
stage plus :func:`micromacro.provenance.code_version` of that stage, so an edit of the
code that computes a stage invalidates exactly that stage's stored files.

The model axes at their defaults (equal spheres, ``network = "cutoff"``, ``area = "min"``,
``link_rule = "paper"``)
add nothing to the keys (:mod:`micromacro.studies.axes`): a study without them keeps
its store. Points are grouped into *link tasks*, one per (packing, rint_ratio, area,
link_rule, homogenize options):
the link network is built once and homogenized for every (k_S/k_N, k_B/k_N, k_T/k_S) of the
group; non-zero moment ratios enter the result key and the task's point entries only then.
:func:`balance` splits the k_S/k_N list of tasks estimated far longer than the others.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from micromacro.generate.options import CUBE, parse_aspect
from micromacro.provenance import code_version
from micromacro.studies import axes
from micromacro.studies.spec import ResolvedSweep, StudySpec

__all__ = [
    "PackingJob",
    "Point",
    "stiffnesses",
    "points",
    "count_points",
    "tasks",
    "balance",
    "SPLIT_MIN_COST",
]


def key_hash(obj: dict) -> str:
    """24 hex digits of SHA-256 over the canonical JSON of ``obj``."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:24]


def stiffnesses(ks_kn: float) -> tuple[float, float, str]:
    """(kn, ks, units of E and G) run for a k_S/k_N value (0 and inf are the limits)."""
    if ks_kn == math.inf:
        return 0.0, 1.0, "k_S"
    return 1.0, float(ks_kn), "k_N"


@dataclass(frozen=True)
class PackingJob:
    """One packing of the store: its key, inputs and path (``<key>.txt``)."""

    key: str
    N: int
    seed: int
    radius: float
    options: dict
    path: str
    #: the grading as written (``"none"``: equal spheres) and what ``pack`` gets
    psd: str = axes.MONO
    psd_argument: str | None = None

    def as_dict(self) -> dict:
        return {
            "key": self.key,
            "N": self.N,
            "seed": self.seed,
            "radius": self.radius,
            "options": self.options,
            "path": self.path,
            "psd": self.psd,
            "psd_argument": self.psd_argument,
        }


@dataclass
class Point:
    """One result of the store and the sweeps that ask for it."""

    key: str
    packing: PackingJob
    rint_ratio: float | None
    ks_kn: float
    homogenize: dict
    sweeps: list = field(default_factory=list)
    area: str = axes.DEFAULT_AREA
    link_rule: str = axes.DEFAULT_LINK_RULE
    kb_kn: float = 0.0
    kt_ks: float = 0.0
    network: str = axes.DEFAULT_NETWORK
    #: a tessellation's facets below this fraction of the mean area dropped (0: all kept)
    min_area: float = axes.DEFAULT_MIN_AREA

    def moment_entries(self) -> dict[str, float]:
        """The non-zero moment ratios (what keys and task entries hold)."""
        return {k: v for k, v in (("kb_kn", self.kb_kn), ("kt_ks", self.kt_ks)) if v}


def _packing_key(
    n: int, seed: int, radius: float, options: dict, code: str, psd: str | None = None
) -> str:
    """Key of a packing; ``psd`` (:func:`~micromacro.studies.axes.psd_key`) only if graded,
    an ``aspect`` only if it is not the cube's (1:1:1 keeps the cube's keys), as its
    ratios over the smallest (``"1:1:2"``, ``[2, 2, 4]`` give one key)."""
    if "aspect" in options:
        aspect = parse_aspect(options["aspect"])
        options = {k: v for k, v in options.items() if k != "aspect"}
        if aspect != CUBE:
            options["aspect"] = list(aspect)
    inputs = {
        "stage": "packing",
        "N": n,
        "seed": seed,
        "radius": radius,
        "options": options,
        "code": code,
    }
    return key_hash(inputs if psd is None else inputs | {"psd": psd})


def _result_key(
    pkey: str,
    rint_ratio: float | None,
    ks_kn: float,
    homogenize: dict,
    code: str,
    rules: tuple[str, str] = (axes.DEFAULT_AREA, axes.DEFAULT_LINK_RULE),
    moments: dict[str, float] | None = None,
    network: str = axes.DEFAULT_NETWORK,
    min_area: float = axes.DEFAULT_MIN_AREA,
) -> str:
    """Key of a point; the (area, link_rule) ``rules``, the ``network`` and ``min_area``
    only where they are not the default, the ``moments`` (non-zero kb_kn, kt_ks) only
    when given."""
    kn, ks, _ = stiffnesses(ks_kn)
    inputs = {
        "stage": "result",
        "packing": pkey,
        "rint_ratio": rint_ratio,
        "kn": kn,
        "ks": ks,
        "homogenize": homogenize,
        "code": code,
    }
    if rules[0] != axes.DEFAULT_AREA:
        inputs["area"] = rules[0]
    if rules[1] != axes.DEFAULT_LINK_RULE:
        inputs["link_rule"] = rules[1]
    if network != axes.DEFAULT_NETWORK:
        inputs["network"] = network
    if min_area != axes.DEFAULT_MIN_AREA:
        inputs["min_area"] = min_area
    return key_hash(inputs | (moments or {}))


def _packing_jobs(sw: ResolvedSweep, store: Path, code: str) -> list[PackingJob]:
    """The packings of one sweep: N × seeds × psd."""
    psd_keys = {p: axes.psd_key(p, sw.base) for p in sw.psd}
    jobs = []
    for n in sw.N:
        for seed in sw.seeds:
            for psd in sw.psd:
                pkey = _packing_key(n, seed, sw.radius, sw.packing, code, psd_keys[psd])
                path = str(store / "packings" / f"{pkey}.txt")
                arg = axes.psd_argument(psd, sw.base)
                jobs.append(PackingJob(pkey, n, seed, sw.radius, dict(sw.packing), path, psd, arg))
    return jobs


def points(spec: StudySpec, store: Path | None = None) -> dict[str, Point]:
    """All distinct points of the study, keyed by their result key (insertion-ordered)."""
    store = Path(store) if store is not None else Path("store")
    pcode, rcode = code_version("packing"), code_version("result")
    out: dict[str, Point] = {}
    packings: dict[str, PackingJob] = {}
    for sw in spec.sweeps:
        models = sw.link_models()
        for job in _packing_jobs(sw, store, pcode):
            pj = packings.setdefault(job.key, job)
            grid = itertools.product(models, sw.ks_kn, sw.moments)
            for (net, r, ar, lr), a, (kb, kt) in grid:  # the order of nested loops
                fa = _min_area(sw, net)
                pt = Point("", pj, r, a, dict(sw.homogenize), [], ar, lr, kb, kt, net, fa)
                _add_point(out, pt, sw.name, rcode)
    return out


def _min_area(sw: ResolvedSweep, network: str) -> float:
    """The sweep's ``min_area`` for a tessellation network; the default for the cutoff."""
    return axes.DEFAULT_MIN_AREA if network == axes.DEFAULT_NETWORK else sw.min_area


def _add_point(out: dict[str, Point], pt: Point, sweep: str, rcode: str) -> None:
    """Add ``pt`` (keyed here) to ``out``, or the sweep to the equal point already there."""
    rules = (pt.area, pt.link_rule)
    key = _result_key(
        pt.packing.key,
        pt.rint_ratio,
        pt.ks_kn,
        pt.homogenize,
        rcode,
        rules,
        pt.moment_entries(),
        pt.network,
        pt.min_area,
    )
    pt = out.setdefault(key, dataclasses.replace(pt, key=key))
    if sweep not in pt.sweeps:
        pt.sweeps.append(sweep)


def count_points(spec: StudySpec) -> int:
    """Number of distinct points, without hashing (same inputs as the keys)."""
    seen: set[tuple] = set()
    for sw in spec.sweeps:
        pack = json.dumps(sw.packing, sort_keys=True)
        homog = json.dumps(sw.homogenize, sort_keys=True)
        model = [
            (p, *lm, _min_area(sw, lm[0]), m)
            for p in sw.psd
            for lm in sw.link_models()
            for m in sw.moments
        ]
        for n in sw.N:
            for seed in sw.seeds:
                seen.update(
                    (n, seed, sw.radius, pack, a, homog, *m) for a in sw.ks_kn for m in model
                )
    return len(seen)


def tasks(todo: Iterable[Point]) -> list[dict]:
    """Group points into link tasks: one per (packing, network, rint_ratio, area,
    link_rule, homogenize options)."""
    groups: dict[tuple, dict] = {}
    for pt in todo:
        rules = (pt.area, pt.link_rule)
        homog = json.dumps(pt.homogenize, sort_keys=True)
        gk = (pt.packing.key, pt.network, pt.rint_ratio, *rules, homog, pt.min_area)
        task = groups.get(gk)
        if task is None:
            ident: dict[str, object] = {"p": pt.packing.key, "r": pt.rint_ratio}
            ident["h"] = pt.homogenize
            if rules != (axes.DEFAULT_AREA, axes.DEFAULT_LINK_RULE):
                ident["rules"] = list(rules)
            if pt.network != axes.DEFAULT_NETWORK:
                ident["network"] = pt.network
            if pt.min_area != axes.DEFAULT_MIN_AREA:
                ident["min_area"] = pt.min_area
            task = groups[gk] = {
                "id": key_hash(ident)[:16],
                "packing": pt.packing.as_dict(),
                "network": pt.network,
                "min_area": pt.min_area,
                "rint_ratio": pt.rint_ratio,
                "area": pt.area,
                "link_rule": pt.link_rule,
                "homogenize": pt.homogenize,
                "points": [],
            }
        entry = {"key": pt.key, "ks_kn": pt.ks_kn, "sweeps": list(pt.sweeps)}
        task["points"].append(entry | pt.moment_entries())
    out = list(groups.values())
    for t in out:
        t["points"].sort(key=lambda p: (p["ks_kn"], p.get("kb_kn", 0.0), p.get("kt_ks", 0.0)))
        t["cost"] = cost(t["packing"]["N"], t["rint_ratio"], len(t["points"]))
    return out


#: the R_int/R that stands for a tessellation network in the cost and memory estimates
#: (≈ 7.7 links per particle, more than the cutoff network at 1.6: a generous estimate)
TESSELLATION_RINT = 1.6


def cost(n: int, rint_ratio: float | None, n_points: int) -> float:
    """Rough relative cost of a link task (links ∝ N·R_int³; solves ∝ links; a
    tessellation network, ``rint_ratio`` None, as :data:`TESSELLATION_RINT`).

    One unit is about 2e-4 s on one core of the 2-core test machine (N = 1300 at
    R_int/R = 5 takes ≈ 35 s per k_S/k_N)."""
    r = TESSELLATION_RINT if rint_ratio is None else rint_ratio
    return n * r**3 * (1.0 + n_points)


#: link tasks estimated above this cost (≈ 40 s) may be split for load balance
SPLIT_MIN_COST = 2e5


def balance(todo: list[dict], n_workers: int, min_cost: float = SPLIT_MIN_COST) -> list[dict]:
    """Split the k_S/k_N list of very long link tasks so that no task exceeds about
    1/8 of a worker's share: rebuilding the network for a chunk costs far less than
    one solve at the sizes where this applies. Small tasks are never split."""
    if n_workers <= 1 or not todo:
        return todo
    limit = max(sum(t["cost"] for t in todo) / (8.0 * n_workers), min_cost)
    out = []
    for t in todo:
        npts = len(t["points"])
        if t["cost"] <= limit or npts < 2:
            out.append(t)
            continue
        size = math.ceil(npts / min(npts, math.ceil(t["cost"] / limit)))
        for k in range(0, npts, size):
            part = dict(t, points=t["points"][k : k + size], id=f"{t['id']}.{k // size}")
            part["cost"] = cost(t["packing"]["N"], t["rint_ratio"], len(part["points"]))
            out.append(part)
    out.sort(key=lambda t: -t["cost"])
    return out
