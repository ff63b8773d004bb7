"""Benchmark of micromacro.generate.compaction.pack: φ, coordination, rattlers, time, peak memory.

    python benchmarks/bench_packing.py            # N = 1e3, 1e4, 1e5
    python benchmarks/bench_packing.py --big      # ... and 1e6 (long: tens of minutes)
    python benchmarks/bench_packing.py --n 1000 20000 --seed 3
    python benchmarks/bench_packing.py --n 10000 --threads 1 2   # 1 vs 2 threads
    python benchmarks/bench_packing.py --n 10000 --psd uniform:0.3      # vs monodisperse
    python benchmarks/bench_packing.py --n 100000 --psd fuller:0.5,2 --no-base
    python benchmarks/bench_packing.py --n 10000 100000 --ref /work/main/src --no-base

With ``--ref SRC`` (the ``src`` folder of another checkout, e.g. of ``main``) every case
runs first with that tree and then with this one, one after the other in the same
invocation; ``tree`` is ``ref`` or ``this``, and ``speed-up`` the ref run's time over
this one's (issue 27.4: the jammed packings at 10⁵ and 10⁶ at least 2× faster).

Each N runs in its own subprocess (one at a time, BLAS limited to one thread) so that
its peak resident memory is its own; times are wall-clock seconds of ``pack()`` (Numba
compilation excluded by a warm-up inside the subprocess) and ratios to the N = 1e3 run
of the same invocation; ``load`` is the 1-minute load average before the run, ``layer``
Numba's threading layer. Targets (issue 3, 2 cores): 1e4 at φ ≥ 0.635 in < 20 s,
1e5 < 4 min, 1e6 < 60 min within 24 GB.

With ``--psd SPEC ...`` every N also runs each grading, and ``x mono`` is its time over
the monodisperse run of the same N in the same invocation (issue 15: ``uniform:0.3``
within 1.3x at 1e4, ``fuller`` with d_max/d_min = 4 within 3x at 1e5); ``--no-base``
skips the N = 1e3 reference run.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

#: the src folder of this checkout (what runs unless ``--ref`` names another)
THIS_SRC = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "src")

CHILD = r"""
import json, os, resource, sys, time
import numba
from micromacro.generate.compaction import pack
from micromacro.generate.quality import quality_report
n, seed, threads = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
psd = sys.argv[4] or None
pack(300, seed=0, progress=False, threads=threads, psd=psd)  # JIT warm-up (cell-list path too)
load = os.getloadavg()[0]
t = time.perf_counter()
p = pack(n, seed=seed, progress=n >= 10_000, threads=threads, psd=psd)  # not the default
dt = time.perf_counter() - t
t = time.perf_counter()
rep = quality_report(p, rint_ratios=(1.05, 1.6))
tq = time.perf_counter() - t
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # MiB (Linux: KiB)
print(json.dumps({"n": n, "phi": rep["packing_fraction"], "z_all": rep["coordination_all"],
                  "z_nr": rep["coordination_nonrattlers"], "rattlers": rep["rattler_fraction"],
                  "overlap": rep["max_overlap_R"], "Q6": rep["crystallinity"]["Q6_global"],
                  "crystal": rep["crystallinity"]["crystal_fraction"],
                  "steps": p.meta["steps"], "rounds": p.meta["rounds"],
                  "time": dt, "time_quality": tq, "peak_mib": peak, "threads": p.meta["threads"],
                  "load": load, "layer": numba.threading_layer(), "psd": psd or "-"}))
"""


def run_one(
    n: int, seed: int, threads: int = 2, psd: str | None = None, src: str | None = None
) -> dict:
    """One packing in a fresh subprocess (``src``: the package tree to import, else this one)."""
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    env["PYTHONPATH"] = src or THIS_SRC
    r = subprocess.run(
        [sys.executable, "-c", CHILD, str(n), str(seed), str(threads), psd or ""],
        env=env,
        stdout=subprocess.PIPE,
        text=True,
        check=True,
    )
    return json.loads(r.stdout.strip().splitlines()[-1])


HEADER = (
    f"{'N':>8} {'tree':>4} {'psd':>16} {'phi':>7} {'z_all':>6} {'z_nr':>6} {'ratt%':>6} {'overlap':>8} "
    f"{'Q6':>6} {'steps':>8} {'time s':>8} {'x1e3':>7} {'x mono':>7} {'speed-up':>8} {'peak MiB':>9} {'thr':>3} "
    f"{'load':>5} layer"
)


def line(row: dict) -> str:
    """One table row."""
    return (
        f"{row['n']:>8} {row['tree']:>4} {row['psd']:>16} {row['phi']:7.4f} {row['z_all']:6.3f} {row['z_nr']:6.3f} "
        f"{100 * row['rattlers']:6.2f} {row['overlap']:8.1e} {row['Q6']:6.3f} {row['steps']:8d} "
        f"{row['time']:8.1f} {row['ratio']:7.1f} {row['ratio_mono']:7.2f} {row['speedup']:8.2f} {row['peak_mib']:9.0f} "
        f"{row['threads']:3d} {row['load']:5.2f} {row['layer']}"
    )


def run_case(args: argparse.Namespace, n: int, threads: int, psd: str | None) -> list[dict]:
    """The rows of one case: this tree, or with ``--ref`` the reference tree, then this one."""
    trees = [("ref", args.ref), ("this", None)] if args.ref else [("this", None)]
    rows = []
    for tree, src in trees:
        row = run_one(n, args.seed, threads, psd, src)
        row["tree"] = tree
        rows.append(row)
    for row in rows:
        row["speedup"] = rows[0]["time"] / row["time"]
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--big", action="store_true", help="also N = 1e6")
    ap.add_argument("--n", type=int, nargs="+", default=None, help="explicit list of N")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, nargs="+", default=[2], help="thread counts to run")
    ap.add_argument("--psd", nargs="+", default=[], help="gradings to run besides equal spheres")
    ap.add_argument("--no-base", action="store_true", help="no N = 1e3 reference run")
    ap.add_argument("--ref", default=None, help="src folder of a reference checkout to compare")
    ap.add_argument("--json", default=None, help="also write the rows as JSON")
    args = ap.parse_args()
    ns = args.n or ([1000, 10_000, 100_000] + ([1_000_000] if args.big else []))
    if 1000 not in ns and not args.no_base:
        ns = [1000] + ns
    rows = []
    print(HEADER, flush=True)
    base = None
    mono: dict[tuple[str, int, int], float] = {}
    for n, threads, psd in [(n, t, g) for n in ns for t in args.threads for g in [None, *args.psd]]:
        for row in run_case(args, n, threads, psd):
            if psd is None:
                mono[row["tree"], n, threads] = row["time"]
            base = row["time"] if n == 1000 and base is None else base
            row["ratio"] = row["time"] / base if base else float("nan")
            row["ratio_mono"] = row["time"] / mono[row["tree"], n, threads]
            rows.append(row)
            print(line(row), flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
