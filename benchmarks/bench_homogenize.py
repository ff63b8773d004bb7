"""Benchmark of the homogenization core: wall time and peak memory per stage.

Prints a table for N = 1e3, 1e4 (and 1e5 with --big) at rint_ratio 1.6 and 1.05
(and 5.0 where the cell is large enough), split into link search, assembly and
solve, with the solver used. Times are also given as ratios to the N = 1e3,
rint_ratio 1.6 baseline measured in the same run. Packings come from
``micromacro.generate.compaction.pack`` and are cached in ``benchmarks/.cache``.

    python benchmarks/bench_homogenize.py [--big] [--solver auto|direct|amg] [--ns 1000,10000]

Each case runs in a fresh subprocess so that its peak RSS is its own.

``--rules PACKING[,PACKING...]`` instead times :func:`micromacro.homogenize` for every
link rule (issue 15) on the same network of each packing (f = ``--rint``, default 1.5;
k_S/k_N = 0.2), as ratios to ``paper`` in the same run, and for ``yade-cpm`` compares
the adjoint-corrected GMRES D_e with the plain one at tighter rtol (error against a
reference solved to rtol 1e-12).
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


RULES = ("paper", "gap", "yade-cpm", "yade-cpm-noratchet", "yade-cohfrict")


def rules_case(path: str, rint: float, rules: tuple[str, ...] = RULES, study: bool = True) -> dict:
    """Every link rule on one network: times, iterations, E, ν, asymmetry; adjoint study."""
    from dataclasses import replace

    from threadpoolctl import threadpool_limits

    import micromacro as mm

    p = mm.read_packing(path)
    rows = []
    with threadpool_limits(1):
        base = mm.links(p, rint)
        for rule in rules:
            net = replace(base, link_rule=rule)
            t0 = time.perf_counter()
            res = mm.homogenize(net, 1.0, 0.2, positions=p.positions)
            t = time.perf_counter() - t0
            its = res.solver["iterations"]
            adj = res.solver.get("adjoint_iterations", [])
            rows.append(
                {
                    "rule": rule,
                    "assemble": res.timings["assemble"],
                    "solve": res.timings["solve"],
                    "total": t,
                    "solver": res.solver["name"],
                    "iters": f"{max(its)}" + (f"+{max(adj)}" if adj else ""),
                    "E": res.E_mean,
                    "nu": res.nu_mean,
                    "asym": res.asymmetry,
                }
            )
        adjoint = adjoint_study(replace(base, link_rule="yade-cpm"), p.positions) if study else []
    return {
        "n": p.n,
        "links": base.count,
        "size_ratio": p.radii.max() / p.radii.min(),
        "rows": rows,
        "adjoint": adjoint,
    }


def adjoint_study(net, positions) -> list[dict]:
    """yade-cpm: GMRES with and without the adjoint correction, D_e error and time."""
    import numpy as np

    from micromacro.core.link_systems import rule_system
    from micromacro.core.solver.general import condense_general

    fixed = int(np.argmax(net.degree))
    rule = rule_system(net, 1.0, 0.2, "symmetric")
    ref = rule_system(net, 1.0, 0.2, "symmetric", "gap").K_uu
    D_ref, _ = condense_general(rule, fixed, ref, rtol=1e-12, positions=positions)
    out = []
    for adjoint, rtol in (
        (True, 1e-6),
        (True, 1e-8),
        (False, 1e-8),
        (False, 1e-10),
        (False, 1e-12),
    ):
        t0 = time.perf_counter()
        D, info = condense_general(
            rule, fixed, ref, rtol=rtol, positions=positions, adjoint=adjoint
        )
        err = float(np.abs(D - D_ref).max() / np.abs(D_ref).max())
        its = sum(info["iterations"]) + sum(info["adjoint_iterations"])
        out.append(
            {
                "adjoint": adjoint,
                "rtol": rtol,
                "time": time.perf_counter() - t0,
                "error": err,
                "iters": its,
            }
        )
    return out


def print_rules(case: dict) -> None:
    """The per-rule table of one packing, times as ratios to ``paper``."""
    rows = case["rows"]
    base = rows[0]["total"]
    print(
        f"N = {case['n']}, {case['links']} links, R_max/R_min = {case['size_ratio']:.3f}, "
        "k_S/k_N = 0.2, one thread"
    )
    head = (
        f"{'rule':>19} {'assem s':>8} {'solve s':>8} {'total s':>8} {'x paper':>7} "
        f"{'solver':>6} {'iters':>7} {'E/kN':>8} {'nu':>7} {'asym':>8}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        print(
            f"{r['rule']:>19} {r['assemble']:>8.3f} {r['solve']:>8.3f} {r['total']:>8.3f} "
            f"{r['total'] / base:>7.2f} {r['solver']:>6} {r['iters']:>7} {r['E']:>8.5f} "
            f"{r['nu']:>7.4f} {r['asym']:>8.1e}"
        )
    if case["adjoint"]:
        print("yade-cpm condensation: adjoint correction vs a plain GMRES at tighter rtol")
    for a in case["adjoint"]:
        print(
            f"  adjoint {'yes' if a['adjoint'] else 'no ':3} rtol {a['rtol']:.0e}: "
            f"{a['time']:7.3f} s, {a['iters']:4d} GMRES iterations, D_e error {a['error']:.1e}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--big", action="store_true", help="include N = 1e5")
    ap.add_argument("--ns", default=None, help="comma-separated N values (overrides --big)")
    ap.add_argument("--solver", default="auto")
    ap.add_argument("--case", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--rules", default=None, help="packing files: every link rule on each")
    ap.add_argument("--rint", type=float, default=1.5, help="f for --rules (default 1.5)")
    ap.add_argument("--only", default=",".join(RULES), help="link rules for --rules")
    ap.add_argument("--no-study", action="store_true", help="--rules without the adjoint study")
    ap.add_argument("--rules-case", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.rules_case:
        rules = tuple(args.only.split(","))
        print(json.dumps(rules_case(args.rules_case, args.rint, rules, not args.no_study)))
        return
    if args.rules:
        for path in args.rules.split(","):
            out = subprocess.run(
                [sys.executable, __file__, "--rules-case", path, "--rint", str(args.rint)]
                + ["--only", args.only]
                + (["--no-study"] if args.no_study else []),
                capture_output=True,
                text=True,
                env={**os.environ, "OMP_NUM_THREADS": "1"},
            )
            if out.returncode != 0:
                print(out.stderr, file=sys.stderr)
                continue
            print_rules(json.loads(out.stdout.strip().splitlines()[-1]))
        return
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
