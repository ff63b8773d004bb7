"""Benchmark of any-cell support (issue 24): one table, ratios measured in the same run.

Rows (each case in a fresh subprocess, so its peak RSS is its own):

* ``neighbours``: pairs within 2·1.6·R of N unit spheres, cube (periodic cKDTree) and
  triclinic (the same points sheared by 0.2: ghost images + cKDTree), and freud's
  ``AABBQuery`` on the cube when freud is importable (it is not a dependency);
* ``homogenize``: links + assembly + ``sa`` solve (paper rule, R_int/R = 1.6,
  k_S/k_N = 0.2, 2 threads) of a cube packing and of the same packing sheared by 0.2
  (a triclinic cell), of the cube's own lattice described by the triclinic cell vectors
  a, a + b, c (the same links, D_e and solve: the cost of the triclinic cell alone), and of
  the cube with the code of ``--baseline`` (a checkout of the commit before the cell work,
  e.g. ``git worktree add ../wt-base a5d568d``).

    python benchmarks/bench_cells.py --packing benchmarks/.cache/pack_n12500_s1.txt --tile 2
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

SHEAR = [[1.0, 0.2, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]


def _peak_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2


def _neighbours(n: int, kind: str) -> dict:
    """Time the pair search of n random unit spheres at φ = 0.6 in a cube or sheared cell."""
    import numpy as np

    from micromacro.core.neighbours import periodic_pairs

    L = (n / 0.6 * 4.0 / 3.0 * np.pi) ** (1.0 / 3.0)
    x = np.random.default_rng(0).random((n, 3)) * L
    t0 = time.perf_counter()
    if kind == "freud":
        import freud

        box = freud.box.Box.cube(L)
        xf = (x - 0.5 * L).astype(np.float32)
        nl = freud.locality.AABBQuery(box, xf).query(xf, {"r_max": 3.2, "exclude_ii": True})
        count = int(
            np.sum(nl.toNeighborList().query_point_indices < nl.toNeighborList().point_indices)
        )
    elif kind == "cube":
        count = periodic_pairs(x, L, 3.2).n
    else:
        from micromacro.core.cell import Cell

        cell = Cell(np.array(SHEAR) * L)
        count = periodic_pairs(cell.wrap(x @ np.array(SHEAR).T), cell, 3.2).n
    return {"pairs": count, "time_s": time.perf_counter() - t0}


def _homogenize(path: str, tile: int, kind: str) -> dict:
    """links + homogenize of the packing (tiled), cube or sheared."""
    import numpy as np

    import micromacro as mm

    p = mm.read_packing(path)
    if tile > 1:
        p = p.tile(tile)
    if kind == "triclinic":
        p = mm.Packing(p.positions @ np.array(SHEAR).T, np.array(SHEAR) @ p.cell.matrix, p.radius)
    elif kind == "same-lattice":  # the cube's lattice by the cell vectors a, a + b, c
        p = mm.Packing(
            p.positions, p.cell.matrix @ np.array([[1, 1, 0], [0, 1, 0], [0, 0, 1]]), p.radius
        )
    t0 = time.perf_counter()
    net = mm.links(p, 1.6)
    t1 = time.perf_counter()
    res = mm.homogenize(net, 1.0, 0.2, solver="sa", threads=2)
    t2 = time.perf_counter()
    return {
        "n": p.n,
        "links": net.count,
        "links_s": t1 - t0,
        "homogenize_s": t2 - t1,
        "E": res.E_mean,
    }


def _child(args: argparse.Namespace) -> None:
    if args.what == "neighbours":
        out = _neighbours(args.n, args.kind)
    else:
        out = _homogenize(args.packing, args.tile, args.kind)
    out["peak_gb"] = _peak_gb()
    print(json.dumps(out))


def _run(extra: list[str], src: Path, repeat: int = 1) -> dict | None:
    """The case in fresh subprocesses, ``repeat`` times (the first compiles Numba's
    kernels into that code's cache): the fastest run."""
    env = {**os.environ, "PYTHONPATH": str(src), "OMP_NUM_THREADS": "2"}
    best = None
    for _ in range(repeat):
        proc = subprocess.run(
            [sys.executable, __file__, "--child", *extra], capture_output=True, text=True, env=env
        )
        if proc.returncode:
            print(f"  ({' '.join(extra)} failed: {proc.stderr.strip().splitlines()[-1:]})")
            return None
        r = json.loads(proc.stdout.strip().splitlines()[-1])
        key = "time_s" if "time_s" in r else "homogenize_s"
        best = r if best is None or r[key] < best[key] else best
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--what", default="homogenize")
    ap.add_argument("--kind", default="cube")
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--packing", default="benchmarks/.cache/pack_n12500_s1.txt")
    ap.add_argument("--tile", type=int, default=2)
    ap.add_argument("--baseline", default="../wt-base/src", help="src of the code before")
    ap.add_argument("--sizes", default="100000,1000000")
    ap.add_argument("--repeat", type=int, default=2, help="runs per homogenize case (fastest)")
    args = ap.parse_args()
    if args.child:
        _child(args)
        return
    here = Path(__file__).resolve().parents[1] / "src"
    print("neighbour search (random unit spheres, phi 0.6, cutoff 3.2)")
    print(f"{'N':>8} {'cell':>10} {'pairs':>9} {'time s':>7} {'ratio':>6} {'peak GB':>7}")
    for n in (int(v) for v in args.sizes.split(",")):
        base = None
        for kind in ("cube", "triclinic", "freud"):
            r = _run(["--what", "neighbours", "--kind", kind, "--n", str(n)], here)
            if r is None:
                continue
            base = base or r["time_s"]
            print(
                f"{n:>8} {kind:>10} {r['pairs']:>9} {r['time_s']:>7.2f} "
                f"{r['time_s'] / base:>6.2f} {r['peak_gb']:>7.2f}",
                flush=True,
            )
    print("\nhomogenize (paper rule, R_int/R 1.6, sa, 2 threads)")
    print(
        f"{'code':>9} {'cell':>10} {'N':>7} {'links':>8} {'links s':>7} {'solve s':>7} {'ratio':>6} "
        f"{'peak GB':>7} {'mem ratio':>9} {'E/kN':>9}"
    )
    rows = [
        ("before", "cube", Path(args.baseline)),
        ("now", "cube", here),
        ("now", "triclinic", here),
        ("now", "same-lattice", here),
    ]
    base = None
    for code, kind, src in rows:
        extra = ["--kind", kind, "--packing", args.packing, "--tile", str(args.tile)]
        r = _run(extra, src, args.repeat)
        if r is None:
            continue
        total = r["links_s"] + r["homogenize_s"]
        base = base or (total, r["peak_gb"])
        print(
            f"{code:>9} {kind:>10} {r['n']:>7} {r['links']:>8} {r['links_s']:>7.2f} {r['homogenize_s']:>7.2f} "
            f"{total / base[0]:>6.2f} {r['peak_gb']:>7.2f} {r['peak_gb'] / base[1]:>9.2f} "
            f"{r['E']:>9.6f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
