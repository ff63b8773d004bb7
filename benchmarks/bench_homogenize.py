"""Benchmark of the homogenization core: wall time and peak memory per stage.

Prints a table for N = 1e3, 1e4 (and 1e5 with --big) at rint_ratio 1.6 and 1.05
(and 5.0 where the cell is large enough), split into link search, assembly and
solve, with the solver used. Times are also given as ratios to the N = 1e3,
rint_ratio 1.6 baseline measured in the same run. Packings come from
``micromacro.generate.compaction.pack`` and are cached in ``benchmarks/.cache``.

    python benchmarks/bench_homogenize.py [--big] [--solver auto|direct|amg] [--ns 1000,10000]

Each case runs in a fresh subprocess so that its peak RSS is its own.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

CACHE = Path(__file__).with_name(".cache")


def one_case(n: int, rint: float, solver: str) -> dict:
    import resource

    from threadpoolctl import threadpool_limits

    import micromacro as mm
    from micromacro.core.elastic import isotropic_fit
    from micromacro.core.solver import condense
    from micromacro.core.stiffness import assemble
    from micromacro.generate.compaction import pack

    CACHE.mkdir(exist_ok=True)
    path = CACHE / f"pack_n{n}_s1.txt"
    if path.exists():
        p = mm.read_packing(path)
    else:
        p = pack(n, seed=1, progress=False)
        mm.write_packing(p, path)
    with threadpool_limits(1):
        t0 = time.perf_counter()
        try:
            net = mm.links(p, rint)
        except mm.InputError as exc:
            return {"n": n, "rint": rint, "skipped": str(exc)}
        t1 = time.perf_counter()
        system = assemble(net, 1.0, 0.2)
        t2 = time.perf_counter()
        D, info = condense(system, 0, solver=solver, positions=p.positions)
        t3 = time.perf_counter()
    iso = isotropic_fit(D)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2
    return {
        "n": n,
        "rint": rint,
        "links": net.count,
        "t_links": t1 - t0,
        "t_assemble": t2 - t1,
        "t_solve": t3 - t2,
        "total": t3 - t0,
        "peak_gb": peak,
        "solver": info.solver,
        "iters": max(info.iterations),
        "E": iso["E"],
        "nu": iso["nu"],
    }


def run_cases(ns: list[int], solver: str) -> list[dict]:
    """Every (N, R_int/R) case in a fresh subprocess; cases over 5e6 links are skipped."""
    rows = []
    for n in ns:
        for rint in (1.6, 1.05, 5.0):
            est_links = 4.0 * rint**3 * 0.64 * n  # (2R_int)^3 * phi / 2 per particle
            if est_links > 5e6:
                why = f"about {est_links:.1e} links, > 5e6 (memory)"
                rows.append({"n": n, "rint": rint, "skipped": why})
                continue
            out = subprocess.run(
                [sys.executable, __file__, "--case", f"{n},{rint}", "--solver", solver],
                capture_output=True,
                text=True,
                env={**os.environ, "OMP_NUM_THREADS": "1"},
            )
            if out.returncode != 0:
                print(out.stderr, file=sys.stderr)
                continue
            rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
    return rows


def print_table(rows: list[dict], n0: int) -> None:
    """The table, times also as ratios to the (n0, R_int/R = 1.6) case."""
    base = next(
        (r["total"] for r in rows if r.get("n") == n0 and r.get("rint") == 1.6 and "total" in r),
        None,
    )
    head = (
        f"{'N':>7} {'R_int/R':>7} {'links':>9} {'links s':>8} {'assem s':>8} {'solve s':>8} "
        f"{'total s':>8} {'x base':>7} {'peak GB':>8} {'solver':>7} {'iters':>5} {'E/kN':>7} "
        f"{'nu':>7}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        if "skipped" in r:
            why = r["skipped"] if "links" in r["skipped"] else "cell too small"
            print(f"{r['n']:>7} {r['rint']:>7g}  skipped: {why}")
            continue
        ratio = f"{r['total'] / base:>7.1f}" if base else f"{'n/a':>7}"
        print(
            f"{r['n']:>7} {r['rint']:>7g} {r['links']:>9} {r['t_links']:>8.3f} "
            f"{r['t_assemble']:>8.3f} {r['t_solve']:>8.3f} {r['total']:>8.3f} {ratio} "
            f"{r['peak_gb']:>8.2f} {r['solver']:>7} {r['iters']:>5} {r['E']:>7.4f} {r['nu']:>7.4f}"
        )
    base_text = f"{base:.3f} s" if base else "n/a"
    print(
        f"(k_S/k_N = 0.2; baseline: N = {n0}, R_int/R = 1.6, total {base_text}; "
        "peak = max RSS of the case)"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--big", action="store_true", help="include N = 1e5")
    ap.add_argument("--ns", default=None, help="comma-separated N values (overrides --big)")
    ap.add_argument("--solver", default="auto")
    ap.add_argument("--case", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.case:
        n, rint = args.case.split(",")
        print(json.dumps(one_case(int(n), float(rint), args.solver)))
        return
    ns = [int(x) for x in args.ns.split(",")] if args.ns else [1000, 10000]
    if args.big and not args.ns:
        ns.append(100000)
    print_table(run_cases(ns, args.solver), ns[0])


if __name__ == "__main__":
    main()
