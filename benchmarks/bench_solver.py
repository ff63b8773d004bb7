"""Benchmark of the solver backends at 1e4–1e6 particles (issue 16): one table, ratios to
the old default (``amg``) measured in the same run.

Each case runs ``micromacro.homogenize`` (k_S/k_N = 0.2) on a packing from
``benchmarks/.cache`` in a fresh subprocess, so its peak RSS is its own, and prints
one row: N, R_int/R, backend, threads, set-up s, CG iterations, solve s (set-up
included), total s (read + links + assembly + solve + constants), peak RSS after each
stage, and |ΔD|/|D| = max|D − D_ref|/max|D_ref| against the case's reference.

    python benchmarks/bench_solver.py                    # the standard set (about 15 min)
    python benchmarks/bench_solver.py --cases 1e4:1.6:sa:2:ref,1e4:1.6:amg:1=1e4:1.6:sa:2:ref
    python benchmarks/bench_solver.py --repeat 3 --cases 1e5:1.6:amg:1,1e5:1.6:sa:2

A case is ``N:R_int/R:backend[:threads[:option]]``; N = ``8e5t`` is the 1e5 packing
tiled 2×2×2 (:meth:`Packing.tile`), whose D_e must equal the 1e5 one (``1e6t``: the
1.25e5 packing tiled), N = ``1e6q`` a packing compacted to φ = 0.6 only
(``micromacro pack --fraction 0.6``, file ``pack_nN_f0.6_s1.txt``); option ``h``
runs a :class:`~micromacro.Homogenizer` over k_S/k_N = 0.1, 0.2, 0.5 and reports the
first and the later calls; option ``ref`` solves to rtol 1e-10 (the reference).
Packings: ``micromacro pack --n N --seed 1 -o benchmarks/.cache/pack_nN_s1.txt``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

CACHE = Path(__file__).with_name(".cache")
#: the standard set: (case, reference case whose D it is compared with)
STANDARD = [
    ("1e5:1.6:sa:2:ref", None),
    ("1e5:1.6:amg:1", "1e5:1.6:sa:2:ref"),
    ("1e5:1.6:sa:1", "1e5:1.6:sa:2:ref"),
    ("1e5:1.6:sa:2", "1e5:1.6:sa:2:ref"),
    ("1e5:1.05:amg:1", None),
    ("1e5:1.05:sa:2", "1e5:1.05:amg:1"),
    ("1e4:5:jacobi:1", None),
    ("1e4:5:sa:2", "1e4:5:jacobi:1"),
    ("1e5:1.6:sa:2:h", None),
    ("8e5t:1.6:sa:2", "1e5:1.6:sa:2:ref"),
    ("1.25e5:1.6:sa:2:ref", None),
    ("1e6t:1.6:sa:2", "1.25e5:1.6:sa:2:ref"),
    ("1e6:1.6:sa:2", None),
    ("1e6q:1.6:sa:2", None),
]


def _peak_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2


def _packing(label: str):
    import micromacro as mm

    p = mm.read_packing(_packing_file(label))
    return p.tile(2) if label.endswith("t") else p


def one_case(case: str) -> dict:
    """Run one case (in this process) and return its row."""
    import micromacro as mm

    label, rint, solver, *rest = case.split(":")
    threads = int(rest[0]) if rest else None
    option = rest[1] if len(rest) > 1 else ""
    t0 = time.perf_counter()
    p = _packing(label)
    net = mm.links(p, float(rint))
    t_links, rss = time.perf_counter() - t0, {"links": _peak_gb()}
    kw = dict(solver=solver, positions=p.positions, threads=threads)
    if option == "ref":
        kw["rtol"] = 1e-10
    if option == "h":
        return _homogenizer_case(case, net, p, kw)
    res = mm.homogenize(net, 1.0, 0.2, **kw)
    rss["solve"] = _peak_gb()
    sv = res.solver
    return {
        "case": case,
        "n": p.n,
        "rint": float(rint),
        "links": net.count,
        "solver": sv["name"],
        "threads": sv.get("threads", 1),
        "setup": sv.get("t_setup", 0.0),
        "iterations": max(sv["iterations"]),
        "solve": res.timings["solve"],
        "assemble": res.timings["assemble"],
        "total": time.perf_counter() - t0,
        "t_links": t_links,
        "rss": rss,
        "D": res.D.tolist(),
    }


def _homogenizer_case(case: str, net, p, kw: dict) -> dict:
    """A Homogenizer over three ratios: the first call and the mean of the later ones."""
    import micromacro as mm

    h = mm.Homogenizer(net, positions=p.positions)
    times, setups = [], []
    for ratio in (0.2, 0.1, 0.5):
        t = time.perf_counter()
        res = h(1.0, ratio, solver=kw["solver"], threads=kw["threads"])
        times.append(time.perf_counter() - t)
        setups.append(res.solver.get("t_setup", 0.0))
    return {
        "case": case,
        "n": p.n,
        "rint": float(case.split(":")[1]),
        "solver": res.solver["name"],
        "threads": res.solver.get("threads", 1),
        "homogenizer": {"first": times[0], "later": float(np.mean(times[1:]))},
        "setup_first": setups[0],
        "setup_later": float(np.mean(setups[1:])),
        "rss": {"solve": _peak_gb()},
    }


def _packing_file(label: str) -> Path:
    if label.endswith("q"):  # not jammed: compacted to phi = 0.6 (--fraction 0.6)
        return CACHE / f"pack_n{int(float(label[:-1]))}_f0.6_s1.txt"
    n = int(float(label[:-1]) / 8) if label.endswith("t") else int(float(label))
    return CACHE / f"pack_n{n}_s1.txt"


def run(case: str) -> dict | None:
    """One case in a fresh subprocess (its own peak RSS); None if it failed or its
    packing is missing (the command that makes it is printed)."""
    path = _packing_file(case.split(":")[0])
    if not path.exists():
        n = path.name.split("_")[1][1:]
        frac = " --fraction 0.6" if "_f0.6_" in path.name else ""
        print(f"{case}: skipped, no {path} (micromacro pack --n {n}{frac} --seed 1 -o {path})")
        return None
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    out = subprocess.run(
        [sys.executable, __file__, "--one", case], capture_output=True, text=True, env=env
    )
    if out.returncode != 0:
        print(f"{case}: failed\n{out.stderr[-2000:]}", file=sys.stderr)
        return None
    return json.loads(out.stdout.strip().splitlines()[-1])


def _rel(D: list, ref: list) -> float:
    a, b = np.asarray(D), np.asarray(ref)
    return float(np.abs(a - b).max() / np.abs(b).max())


def _old(rows: dict, row: dict) -> dict | None:
    """The amg row of the same N and R_int/R (the old default), if it ran."""
    for r in rows.values():
        if r.get("solver") == "amg" and r["n"] == row["n"] and r["rint"] == row["rint"]:
            return r
    return None


def print_table(rows: dict, refs: dict) -> None:
    """The table of every case that ran (ratios: the amg row's time / this row's)."""
    head = (
        f"{'N':>8} {'R/R':>5} {'backend':>7} {'thr':>3} {'setup s':>8} {'its':>4} "
        f"{'solve s':>8} {'total s':>8} {'old/this':>8} {'RSS links':>9} {'RSS peak':>8} "
        f"{'|dD|/|D|':>9}  reference"
    )
    print(head)
    print("-" * len(head))
    for case, r in rows.items():
        if "homogenizer" in r:
            continue
        old = _old(rows, r)
        ratio = f"{old['total'] / r['total']:>8.2f}" if old else f"{'':>8}"
        ref = refs.get(case)
        dd = f"{_rel(r['D'], rows[ref]['D']):>9.1e}" if ref in rows else f"{'':>9}"
        print(
            f"{r['n']:>8} {r['rint']:>5g} {r['solver']:>7} {r['threads']:>3} {r['setup']:>8.2f} "
            f"{r['iterations']:>4} {r['solve']:>8.2f} {r['total']:>8.2f} {ratio} "
            f"{r['rss']['links']:>7.2f}GB {r['rss']['solve']:>6.2f}GB {dd}  {ref or ''}"
        )
    for case, r in rows.items():
        if "homogenizer" in r:
            h = r["homogenizer"]
            print(
                f"Homogenizer {case}: first call {h['first']:.2f} s (set-up {r['setup_first']:.2f}"
                f" s), later ratios {h['later']:.2f} s each (set-up {r['setup_later']:.2f} s)"
            )
    print(
        "(k_S/k_N = 0.2; total = read + links + assembly + solve + constants; solve includes "
        "the set-up; old/this = total of amg at the same N, R_int/R over this total)"
    )


def _planned(text: str) -> tuple[str, str | None]:
    """``CASE`` or ``CASE=REFERENCE`` (the reference must run earlier in the same list)."""
    case, _, ref = text.partition("=")
    return case, ref or None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=None, help="comma-separated cases (see the docstring)")
    ap.add_argument(
        "--repeat",
        type=int,
        default=1,
        help="run the list K times, interleaved; each row is the run with the median total",
    )
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(one_case(args.one)))
        return
    plan = [_planned(c) for c in args.cases.split(",")] if args.cases else STANDARD
    print(f"machine: {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f} at start", flush=True)
    runs: dict[str, list] = {}
    refs = {}
    for k in range(args.repeat):
        for case, ref in plan:
            row = run(case)
            if row is not None:
                runs.setdefault(case, []).append(row)
                refs[case] = ref
                print(f"  done {case} ({k + 1}): {row.get('total', row.get('homogenizer'))}")
    print(f"load {os.getloadavg()[0]:.2f} at the end")
    rows = {case: _median_run(r) for case, r in runs.items()}
    if args.repeat > 1:
        for case, r in runs.items():
            totals = ", ".join(f"{x['total']:.2f}" for x in r if "total" in x)
            print(f"  {case}: totals {totals} s")
    print_table(rows, refs)


def _median_run(rows: list) -> dict:
    """The run whose total is the median (the lower middle one for an even count)."""
    if "total" not in rows[0]:
        return rows[0]
    return sorted(rows, key=lambda r: r["total"])[(len(rows) - 1) // 2]


if __name__ == "__main__":
    main()
