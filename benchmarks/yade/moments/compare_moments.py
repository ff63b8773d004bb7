"""Compare micromacro's moment springs with YADE's CohFrict moment law (data/yade_moments_*.json).

Run from the repository root:  .venv/bin/python benchmarks/yade/moments/compare_moments.py

For every saved run: the packing ``benchmarks/yade/data/packing.txt`` linked as YADE linked
it (checked against YADE's link list), D_e from ``micromacro.homogenize`` with the rule
YADE's kinematics correspond to (``yade-cohfrict`` for avoidGranularRatcheting=True,
``gap`` for False; area ``min``, k_N = 1) and the run's kb_kn, kt_ks; printed: max|dD|/max|D|,
the largest relative difference of E_i, the largest absolute one of nu_ij, and the same
against micromacro *without* moment springs (how much the moments matter).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from micromacro import homogenize, links, read_packing
from micromacro.core.elastic import orthotropic

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from compare import network, same_links  # noqa: E402


def differences(D: np.ndarray, Dy: np.ndarray) -> tuple[float, float, float]:
    a, b = orthotropic(D), orthotropic(Dy)
    dD = float(np.abs(D - Dy).max() / np.abs(Dy).max())
    return dD, float(np.max(np.abs(a["E"] / b["E"] - 1))), float(np.max(np.abs(a["nu"] - b["nu"])))


def main(data: Path) -> None:
    packing_path = HERE.parent / "data" / "packing.txt"
    packing = read_packing(packing_path)
    print(
        f"{'run':44s} {'rule':14s} {'|dD|/|D|':>9s} {'dE/E':>9s} {'dnu':>9s}   no moments: |dD|/|D|"
    )
    for run in sorted(data.glob("yade_moments_*.json")):
        y = json.loads(run.read_text())
        assert same_links(network(packing_path, 1.5), y["links"]), run
        rule = "yade-cohfrict" if y["avoidGranularRatcheting"] else "gap"
        net = links(packing, 1.5, area="min", link_rule=rule)
        ks, moments = y["ks_kn"], {"kb_kn": y["kb_kn"], "kt_ks": y["kt_ks"]}
        D = homogenize(net, 1.0, ks, rtol=1e-12, **moments).D
        D0 = homogenize(net, 1.0, ks, rtol=1e-12).D
        Dy = np.array(y["D"])
        dD, dE, dnu = differences(D, Dy)
        print(
            f"{run.stem:44s} {rule:14s} {dD:9.1e} {dE:9.1e} {dnu:9.1e}   {differences(D0, Dy)[0]:9.1e}"
        )


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE / "data")
