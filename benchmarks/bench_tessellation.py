"""Benchmark of the tessellation networks (issue 25): build time, peak memory, homogenize.

For N = 1e4 (and 1e5 with --big) builds the Voronoi and the Laguerre network of a
jittered FCC packing (centres displaced by up to 0.1 of the neighbour distance, radii
uniform in 0.30-0.45 of it, no overlaps), each in a fresh subprocess so that its peak
RSS is its own, and times ``homogenize`` (k_S/k_N = 0.3) on the Voronoi network and on
a cutoff network of the same packing with about the same number of links (rint_ratio
chosen by bisection), as a ratio in the same run.

    python benchmarks/bench_tessellation.py [--big] [--ns 10000]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time


def jittered_fcc(n: int, seed: int = 1):
    """About n centres of a jittered FCC lattice with polydisperse radii (no overlaps)."""
    import numpy as np

    import micromacro as mm

    cells = max(2, round((n / 4) ** (1 / 3)))
    a = np.sqrt(2.0)  # neighbour distance 1
    base = np.array([[0, 0, 0], [0, 0.5, 0.5], [0.5, 0, 0.5], [0.5, 0.5, 0]])
    g = np.stack(np.meshgrid(*[np.arange(cells)] * 3, indexing="ij"), -1).reshape(-1, 3)
    rng = np.random.default_rng(seed)
    x = ((g[:, None, :] + base[None]) * a).reshape(-1, 3)
    x += rng.uniform(-0.1, 0.1, x.shape) / np.sqrt(3.0)
    radii = rng.uniform(0.30, 0.45, len(x))
    return mm.Packing(x, cells * a, radii=radii)


def build_case(network: str, n: int) -> dict:
    """Time and peak RSS of ``links(packing, network=...)`` (run in a subprocess)."""
    import resource

    import micromacro as mm

    p = jittered_fcc(n)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t = time.perf_counter()
    net = mm.links(p, network=network)
    t = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {
        "network": network,
        "N": p.n,
        "links": net.count,
        "build_s": t,
        "peak_rss_MB": peak / 1024,
        "rss_before_MB": before / 1024,
        "geometry_ratio": net.geometry_ratio,
    }


def homogenize_case(n: int) -> dict:
    """homogenize on the Voronoi network and on a cutoff network with about its link count."""
    import micromacro as mm

    p = jittered_fcc(n)
    facet = mm.links(p, network="voronoi")
    lo, hi = 1.0, 2.5
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if mm.links(p, mid).count < facet.count else (lo, mid)
    cutoff = mm.links(p, hi)
    out = {"N": p.n, "facet_links": facet.count, "cutoff_links": cutoff.count, "rint": hi}
    for name, net in (("cutoff", cutoff), ("facet", facet), ("cutoff2", cutoff)):
        t = time.perf_counter()
        mm.homogenize(net, 1.0, 0.3, positions=p.positions)
        out[f"{name}_s"] = time.perf_counter() - t
    out["ratio"] = out["facet_s"] / min(out["cutoff_s"], out["cutoff2_s"])
    return out


def _child(args: list[str]) -> dict:
    cmd = [sys.executable, __file__, "--child", *args]
    res = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--big", action="store_true", help="also N = 1e5 (build only)")
    ap.add_argument("--ns", default="10000", help="comma-separated N of the full cases")
    ap.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        kind, n = args.child[0], int(args.child[1])
        rec = homogenize_case(n) if kind == "homogenize" else build_case(kind, n)
        print(json.dumps(rec))
        return
    ns = [int(v) for v in args.ns.split(",")] + ([100_000] if args.big else [])
    for n in ns:
        for network in ("voronoi", "laguerre"):
            r = _child([network, str(n)])
            print(
                f"{network:8s} N={r['N']:7d} links={r['links']:8d} build {r['build_s']:7.2f} s "
                f"peak RSS {r['peak_rss_MB']:7.0f} MB  sum(AL)/3V = {r['geometry_ratio']:.15f}",
                flush=True,
            )
    for n in [int(v) for v in args.ns.split(",")]:
        r = _child(["homogenize", str(n)])
        print(
            f"homogenize N={r['N']}: facet {r['facet_links']} links {r['facet_s']:.2f} s, "
            f"cutoff (rint {r['rint']:.4f}) {r['cutoff_links']} links "
            f"{min(r['cutoff_s'], r['cutoff2_s']):.2f} s; ratio {r['ratio']:.2f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
