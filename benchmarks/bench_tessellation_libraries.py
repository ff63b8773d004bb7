"""The tessellation library survey of issue 25, re-measured: ours (SciPy qhull), freud, pyvoro2,
pyvoro-mmalahe (``--lib pyvoro``).

Random points, uniform in a periodic cube at unit number density (edge N^(1/3)); for
Laguerre the weights w = r² with r uniform in 0.05-0.15. Each library runs in its own
interpreter (freud and pyvoro2 are not dependencies of micromacro: install each into a
separate venv), times the call that gives every facet with its two cells and its area
(pyvoro2: with the image shifts, the areas from the face vertices; ``call_seconds`` is
its library call alone), imports excluded, and writes the facets to an ``.npz``; ``--compare`` reads those files and reports the facets that each library
has and ours lacks (and vice versa) and the largest area difference.

    python benchmarks/bench_tessellation_libraries.py --lib ours --n 10000 --out /tmp/t
    /venv-freud/bin/python benchmarks/bench_tessellation_libraries.py --lib freud --n 10000 --out /tmp/t
    python benchmarks/bench_tessellation_libraries.py --compare /tmp/t --n 10000
"""

from __future__ import annotations

import argparse
import importlib
import json
import resource
import sys
import time
from pathlib import Path

import numpy as np

#: the library call alone, where the facets need work after it (pyvoro2's areas)
_CALL: dict[str, float] = {}
_MODULES = {"ours": ("scipy.spatial", "micromacro.core.tessellation"), "freud": ("freud",),
            "pyvoro2": ("pyvoro2",), "pyvoro": ("pyvoro",)}  # fmt: skip


def points(n: int, seed: int = 0) -> tuple[np.ndarray, float, np.ndarray]:
    """Centres in [0, L)³ with L = n^(1/3), and the Laguerre weights w = r²."""
    rng = np.random.default_rng(seed)
    L = n ** (1.0 / 3.0)
    x = rng.uniform(0.0, L, (n, 3))
    r = rng.uniform(0.05, 0.15, n)
    return x, L, r * r


def run_ours(x: np.ndarray, L: float, w: np.ndarray | None) -> tuple:
    """micromacro's facets (SciPy qhull): i < j, area, float64."""
    from micromacro.core.cell import Cell
    from micromacro.core.tessellation import facets

    f = facets(x, Cell(L), w)
    return f.i, f.j, f.area


def run_freud(x: np.ndarray, L: float, w: np.ndarray | None) -> tuple:
    """freud.locality.Voronoi: no weights (Voronoi only), areas as nlist weights."""
    import freud

    if w is not None:
        raise SystemExit("freud.locality.Voronoi has no weights (no Laguerre)")
    v = freud.locality.Voronoi()
    v.compute((freud.box.Box.cube(L), x - 0.5 * L))
    nl = v.nlist
    i, j, a = nl.query_point_indices, nl.point_indices, nl.weights
    keep = i < j
    return i[keep], j[keep], a[keep]


def run_pyvoro2(x: np.ndarray, L: float, w: np.ndarray | None) -> tuple:
    """pyvoro2.compute with face shifts; the areas from the face vertices (NumPy per cell)."""
    import pyvoro2

    dom = pyvoro2.OrthorhombicCell(bounds=((0.0, L),) * 3)
    kw = {"mode": "power", "weights": w} if w is not None else {}
    t = time.perf_counter()
    cells = pyvoro2.compute(x, domain=dom, return_face_shifts=True, output="cells", **kw)
    _CALL["pyvoro2"] = time.perf_counter() - t
    out_i, out_j, out_a = [], [], []
    for c in cells:
        V = np.asarray(c["vertices"], float)
        for f in c["faces"]:
            j = f["adjacent_cell"]
            if c["id"] >= j:
                continue
            P = V[f["vertices"]]
            a = 0.5 * np.linalg.norm(np.cross(P[1:-1] - P[0], P[2:] - P[0]).sum(axis=0))
            out_i.append(c["id"])
            out_j.append(j)
            out_a.append(a)
    return np.array(out_i), np.array(out_j), np.array(out_a)


def run_pyvoro(x: np.ndarray, L: float, w: np.ndarray | None) -> tuple:
    """pyvoro-mmalahe (``import pyvoro``): Python lists, no image shifts; radical with radii √w."""
    import pyvoro

    kw = {"radii": np.sqrt(w).tolist()} if w is not None else {}
    t = time.perf_counter()
    cells = pyvoro.compute_voronoi(x.tolist(), [[0.0, L]] * 3, 2.0, periodic=[True] * 3, **kw)
    _CALL["pyvoro"] = time.perf_counter() - t
    out_i, out_j, out_a = [], [], []
    for i, c in enumerate(cells):
        V = np.asarray(c["vertices"], float)
        for f in c["faces"]:
            j = f["adjacent_cell"]
            if i >= j:
                continue
            P = V[f["vertices"]]
            out_i.append(i)
            out_j.append(j)
            out_a.append(0.5 * np.linalg.norm(np.cross(P[1:-1] - P[0], P[2:] - P[0]).sum(axis=0)))
    return np.array(out_i), np.array(out_j), np.array(out_a)


def measure(lib: str, n: int, network: str, out: Path) -> dict:
    """Time, peak RSS and the facets of one library on one point set."""
    x, L, w = points(n)
    weights = w if network == "laguerre" else None
    runs = {"ours": run_ours, "freud": run_freud, "pyvoro2": run_pyvoro2, "pyvoro": run_pyvoro}
    run = runs[lib]
    for name in _MODULES[lib]:  # imports outside the timing
        importlib.import_module(name)
    t = time.perf_counter()
    i, j, a = run(x, L, weights)
    t = time.perf_counter() - t
    np.savez(out / f"{lib}-{network}-{n}.npz", i=i, j=j, area=a)
    return {
        "lib": lib,
        "network": network,
        "N": n,
        "facets": int(len(a)),
        "seconds": round(t, 3),
        "call_seconds": round(_CALL.get(lib, t), 3),
        "peak_rss_MB": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "area_dtype": str(np.asarray(a).dtype),
        "area_min": float(np.min(a)),
    }


def compare(folder: Path, n: int, network: str) -> list[dict]:
    """Facets of each library against ours: missing, extra, max |ΔA| (unit density)."""
    ours = np.load(folder / f"ours-{network}-{n}.npz")
    key = dict(zip(zip(ours["i"].tolist(), ours["j"].tolist()), ours["area"]))
    rows = []
    for lib in ("freud", "pyvoro2", "pyvoro"):
        path = folder / f"{lib}-{network}-{n}.npz"
        if not path.exists():
            continue
        f = np.load(path)
        other = dict(zip(zip(f["i"].tolist(), f["j"].tolist()), f["area"]))
        missing = [key[k] for k in key.keys() - other.keys()]
        common = key.keys() & other.keys()
        rows.append({
            "lib": lib,
            "network": network,
            "N": n,
            "missing": len(missing),
            "largest_missing_area": float(max(missing, default=0.0)),
            "extra": len(other.keys() - key.keys()),
            "max_area_diff": float(max(abs(float(key[k]) - float(other[k])) for k in common)),
        })  # fmt: skip
    return rows


def main(argv: list[str] | None = None) -> int:
    """Command line: one measurement (--lib) or the comparison (--compare)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lib", choices=["ours", "freud", "pyvoro2", "pyvoro"])
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--network", choices=["voronoi", "laguerre"], default="voronoi")
    ap.add_argument("--out", type=Path, default=Path("."))
    ap.add_argument("--compare", type=Path, default=None, metavar="FOLDER")
    a = ap.parse_args(argv)
    if a.compare is not None:
        for row in compare(a.compare, a.n, a.network):
            print(json.dumps(row))
        return 0
    if a.lib is None:
        ap.error("give --lib or --compare")
    a.out.mkdir(parents=True, exist_ok=True)
    print(json.dumps(measure(a.lib, a.n, a.network, a.out)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
