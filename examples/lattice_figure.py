"""The figure of docs/lattice.md: E/k_N and ν against k_S/k_N for lattice and cutoff networks.

One set of polydisperse packings (N = 500, grading ``uniform:0.3``, jammed), four link
networks on each: the cutoff networks at R_int/R = f = 1.05 and 1.6 (L ≤ f (R_i + R_j),
rule ``paper``) and the Voronoi and Laguerre facet networks (rule ``facet``), against
eq. 16-17 (:mod:`micromacro.theory`; E with each network's own Σ A L / 3V, which is 1
for a tessellation), and the anisotropy Δ_D (eq. 29) of each network against N = 200,
400, 800 at k_S/k_N = 0.2. Writes docs/figures/lattice.png and prints the numbers.

    PYTHONPATH=src python examples/lattice_figure.py [--n 500] [--seeds 2]

About a minute on one core at the defaults.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import micromacro as mm
from micromacro.core.homogenization import Homogenizer
from micromacro.theory import nu_of_ratio, prefactor, shape_of_ratio

#: (label, links() arguments) of the four networks
NETWORKS = {
    "cutoff 1.05": {"rint_ratio": 1.05},
    "cutoff 1.6": {"rint_ratio": 1.6},
    "Voronoi": {"network": "voronoi"},
    "Laguerre": {"network": "laguerre"},
}
ALPHAS = np.geomspace(1e-2, 1e2, 9)
OUT = Path(__file__).resolve().parents[1] / "docs" / "figures" / "lattice.png"


def relation(packing: mm.Packing, kwargs: dict) -> tuple[np.ndarray, np.ndarray, float]:
    """(E/k_N, ν) over :data:`ALPHAS` of one network, and its Σ A L / 3V."""
    net = mm.links(packing, **kwargs)
    h = Homogenizer(net, positions=packing.positions)
    res = [h(1.0, float(a)) for a in ALPHAS]
    pref = prefactor(net.area, net.length, net.volume)
    return np.array([r.E_mean for r in res]), np.array([r.nu_mean for r in res]), pref


def compute(n: int, seeds: int) -> dict[str, dict]:
    """Mean and spread over ``seeds`` packings of each network's relation."""
    packings = [mm.pack(n, seed=s, psd="uniform:0.3", threads=1) for s in range(seeds)]
    out = {}
    for label, kwargs in NETWORKS.items():
        rows = [relation(p, kwargs) for p in packings]
        E, nu = np.array([r[0] for r in rows]), np.array([r[1] for r in rows])
        out[label] = {
            "E": E.mean(0),
            "E_std": E.std(0),
            "nu": nu.mean(0),
            "nu_std": nu.std(0),
            "prefactor": float(np.mean([r[2] for r in rows])),
        }
    return out


#: cell sizes of the anisotropy panel, and its k_S/k_N
SIZES = (200, 400, 800)
ANISOTROPY_RATIO = 0.2


def anisotropy(sizes: tuple[int, ...], seeds: int) -> dict[str, np.ndarray]:
    """Mean over ``seeds`` packings of Δ_D (eq. 29) at k_S/k_N = 0.2, per network and N."""
    out = {label: np.zeros(len(sizes)) for label in NETWORKS}
    for k, n in enumerate(sizes):
        packings = [mm.pack(n, seed=s, psd="uniform:0.3", threads=1) for s in range(seeds)]
        for label, kwargs in NETWORKS.items():
            values = [
                mm.homogenize(mm.links(p, **kwargs), 1.0, ANISOTROPY_RATIO).anisotropy["Delta_D"]
                for p in packings
            ]
            out[label][k] = float(np.mean(values))
    return out


def plot(
    data: dict[str, dict], aniso: dict[str, np.ndarray], n: int, seeds: int, path: Path
) -> None:
    """Three panels: E/k_N and ν against k_S/k_N (markers numerical, lines eq. 16-17), and
    the anisotropy Δ_D against N."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_e, ax_nu, ax_a) = plt.subplots(1, 3, figsize=(15, 4.2))
    for (label, values), marker in zip(aniso.items(), "osD^"):
        ax_a.plot(SIZES, values, marker + "-", ms=5, label=label)
    ax_a.set(xscale="log", yscale="log", xlabel="N", ylabel="$\\Delta_D$ (eq. 29)")
    ax_a.set_title(f"anisotropy at $k_S/k_N$ = {ANISOTROPY_RATIO:g}, mean of {seeds}", fontsize=9)
    fine = np.geomspace(ALPHAS[0], ALPHAS[-1], 200)
    for (label, d), marker in zip(data.items(), "osD^"):
        line = ax_e.errorbar(ALPHAS, d["E"], d["E_std"], fmt=marker, ms=5, label=label)
        ax_e.plot(
            fine, d["prefactor"] * shape_of_ratio(fine), "-", lw=0.8, color=line[0].get_color()
        )
        ax_nu.errorbar(ALPHAS, d["nu"], d["nu_std"], fmt=marker, ms=5, label=label)
    ax_nu.plot(fine, nu_of_ratio(fine), "k-", lw=1.0, label="eq. 16")
    ax_e.set(xscale="log", yscale="log", xlabel="$k_S/k_N$", ylabel="$E/k_N$")
    ax_e.set_title("E (lines: eq. 17 with each network's $\\Sigma AL/3V$)", fontsize=9)
    ax_nu.set(xscale="log", xlabel="$k_S/k_N$", ylabel="$\\nu$")
    ax_nu.set_title(f"N = {n}, psd uniform:0.3, {seeds} packings (mean ± std)", fontsize=9)
    for ax in (ax_e, ax_nu, ax_a):
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)


def report(data: dict[str, dict]) -> None:
    """The numbers behind the figure (stdout)."""
    for label, d in data.items():
        print(f"{label}: sum(A L)/3V = {d['prefactor']:.4f}")
        for a, E, nu in zip(ALPHAS, d["E"], d["nu"]):
            print(
                f"  k_S/k_N = {a:8.3g}: E/k_N = {E:.4f} (eq. 17 {d['prefactor'] * shape_of_ratio(a):.4f})"
                f", nu = {nu:+.4f} (eq. 16 {nu_of_ratio(a):+.4f})"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=500)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("-o", "--out", type=Path, default=OUT)
    args = ap.parse_args()
    t0 = time.perf_counter()
    data = compute(args.n, args.seeds)
    aniso = anisotropy(SIZES, args.seeds)
    plot(data, aniso, args.n, args.seeds, args.out)
    report(data)
    for label, values in aniso.items():
        print(f"{label}: Delta_D at N = {SIZES}: " + ", ".join(f"{v:.4f}" for v in values))
    print(f"wrote {args.out} in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
