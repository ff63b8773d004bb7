"""Benchmark of every solver backend on small cells (issue 27.2): what ``solver="auto"``
should pick from N = 100 to 10⁴ (:func:`micromacro.core.solver.choose_solver`).

For each N and R_int/R, ``homogenize(net, 1, 0.2, solver=...)`` is called twice on the
same network and the second (warm: Numba kernels loaded, imports done) call is timed,
``repeat`` times, the backends interleaved within each repetition; the table gives the
median total time of each backend and its ratio to the fastest of the row, and the
backend ``auto`` picks. A backend is skipped where it cannot pay: ``dense`` above
:data:`DENSE_MAX` particles (an eigen-decomposition of 6N × 6N), ``direct`` above
:data:`DIRECT_MAX` (SuperLU fill-in), and an R_int/R whose links would reach across
half the cell (``micromacro.links`` raises).

    python benchmarks/bench_small.py                        # the standard table (~5 min)
    python benchmarks/bench_small.py --n 1000 --rint 1.6 --repeat 5

Packings: ``micromacro pack --n N --seed 1 -o benchmarks/.cache/pack_nN_s1.txt`` (made
here if missing). Run with OMP_NUM_THREADS=1, as ``make test`` does.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

CACHE = Path(__file__).with_name(".cache")
BACKENDS = ("dense", "direct", "amg", "sa", "jacobi")
SIZES = (100, 300, 1000, 3000, 10000)
RATIOS = (1.05, 1.6, 5.0)
#: largest cell on which the dense backend is timed
DENSE_MAX = 300
#: largest cell on which SuperLU is timed
DIRECT_MAX = 3000


def packing(n: int) -> Path:
    """The seed-1 packing of ``n`` particles (made with the CLI if missing)."""
    path = CACHE / f"pack_n{n}_s1.txt"
    if not path.exists():
        CACHE.mkdir(exist_ok=True)
        cmd = [sys.executable, "-m", "micromacro", "pack", "--n", str(n), "--seed", "1"]
        subprocess.run([*cmd, "-o", str(path)], check=True, stdout=subprocess.DEVNULL)
    return path


def backends_for(n: int, only: tuple[str, ...] = BACKENDS) -> list[str]:
    return [
        b
        for b in only
        if not (b == "dense" and n > DENSE_MAX) and not (b == "direct" and n > DIRECT_MAX)
    ]


#: a backend whose cold call takes longer than this (s) is timed once, not ``repeat`` times
CAP = 15.0


def timed(net, solver: str) -> tuple[float, float]:
    """Wall time of one ``homogenize`` call and the solve's share (``timings["solve"]``)."""
    import micromacro as mm

    t0 = time.perf_counter()
    res = mm.homogenize(net, 1.0, 0.2, solver=solver, threads=1 if solver == "sa" else None)
    return time.perf_counter() - t0, res.timings["solve"]


def row(n: int, rint: float, repeat: int, only: tuple[str, ...] = BACKENDS) -> dict | None:
    import micromacro as mm

    p = mm.read_packing(packing(n))
    try:
        net = mm.links(p, rint)
    except Exception as exc:  # noqa: BLE001 - the cell does not allow this R_int/R
        return {"n": n, "rint": rint, "skip": str(exc).splitlines()[0][:60]}
    names = backends_for(n, only)
    times: dict[str, list[tuple[float, float]]] = {b: [] for b in names}
    cold = {b: timed(net, b) for b in names}  # imports, Numba, PyAMG set-up code
    for _ in range(repeat):
        for b in names:
            if cold[b][0] <= CAP:
                times[b].append(timed(net, b))
    for b in names:
        times[b] = times[b] or [cold[b]]
    med = {b: statistics.median(t for t, _ in times[b]) for b in names}
    solve = {b: statistics.median(s for _, s in times[b]) for b in names}
    auto = mm.homogenize(net, 1.0, 0.2).solver["name"]
    return {
        "n": n,
        "rint": rint,
        "med": med,
        "solve": solve,
        "auto": auto,
    }


def print_row(r: dict) -> None:
    if "skip" in r:
        print(f"{r['n']:>6} {r['rint']:>5}  skipped: {r['skip']}", flush=True)
        return
    best = min(r["med"].values())
    cells = []
    for b in BACKENDS:
        t = r["med"].get(b)
        cells.append(f"{'-':>14}" if t is None else f"{t:7.3f} ({t / best:4.1f}×)")
    fastest = min(r["med"], key=r["med"].get)
    print(
        f"{r['n']:>6} {r['rint']:>5}  "
        + " ".join(cells)
        + f"  {fastest:>7} {r['solve'][fastest]:6.3f}  {r['auto']:>7}",
        flush=True,
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="*", default=list(SIZES))
    ap.add_argument("--rint", type=float, nargs="*", default=list(RATIOS))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--backends", default=",".join(BACKENDS), help="comma-separated subset")
    args = ap.parse_args(argv)
    load = os.getloadavg()[0]
    print(
        f"homogenize(net, 1, 0.2, solver=...), warm, median of {args.repeat}; "
        f"total s (ratio to the row's fastest); load {load:.1f}, "
        f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}"
    )
    print(
        f"{'N':>6} {'Rint':>5}  "
        + " ".join(f"{b:>14}" for b in BACKENDS)
        + f"  {'fastest':>7} {'solve':>6}  {'auto':>7}"
    )
    for n in args.n:
        for rint in args.rint:
            r = row(n, rint, args.repeat, tuple(args.backends.split(",")))
            if r is not None:
                print_row(r)
    return 0


if __name__ == "__main__":
    sys.exit(main())
