"""Compare micromacro's link rules with the D_e that YADE measured (benchmarks/yade/data).

Run from the repository root:  .venv/bin/python benchmarks/yade/compare.py [DATA_DIR]

For every saved YADE run (data/yade_*.json) the packing (data/packing.txt) is linked
exactly as YADE linked it (L <= f (R_i + R_j), checked against YADE's own link list),
and D_e is computed with every micromacro rule (area ``min``: A = pi min(R)^2, k_N = 1,
the run's k_S/k_N) through ``assemble_rule`` + ``condense_general``. Printed per rule:
the relative max difference of D_e (max |D - D_yade| / max |D_yade|), the largest
relative difference of E_i and the largest absolute difference of nu_ij (eq. 25 on the raw,
unsymmetrised D_e), and the asymmetry max |D - D^T| / max |D| of both.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from micromacro import read_packing
from micromacro.core.elastic import orthotropic
from micromacro.core.neighbours import periodic_pairs
from micromacro.core.rule_stiffness import assemble_rule
from micromacro.core.rules import LINK_RULES, link_areas, link_arms
from micromacro.core.solver.general import condense_general
from micromacro.core.stiffness import strain_map

HERE = Path(__file__).resolve().parent


def network(path: Path, f: float) -> dict:
    """Links L <= f (R_i + R_j) of the packing, as arrays (like tests/test_rules.py)."""
    p = read_packing(path)
    x, r, cell = p.positions, np.asarray(p.radii), p.cell.edge
    pairs = periodic_pairs(x, cell, 2.0 * f * r.max(), sort=True)
    length = np.linalg.norm(pairs.d, axis=1)
    keep = length <= f * (r[pairs.i] + r[pairs.j])
    d, length = pairs.d[keep], length[keep]
    return dict(
        x=x,
        r=r,
        cell=cell,
        n=len(r),
        i=pairs.i[keep],
        j=pairs.j[keep],
        shift=pairs.shift[keep].astype(np.int64),
        length=length,
        normal=d / length[:, None],
    )


def same_links(net: dict, yade_links: list) -> bool:
    """YADE's (id1, id2, cellDist) equal micromacro's (i, j, k) as sets (i < j)."""
    ours = {(int(a), int(b), *map(int, k)) for a, b, k in zip(net["i"], net["j"], net["shift"])}
    theirs = set()
    for a, b, *k in yade_links:
        if a > b:
            a, b, k = b, a, [-v for v in k]
        theirs.add((a, b, *k))
    return ours == theirs


def rule_system(net: dict, rule: str, kn: float, ks: float, area: str = "min"):
    r_i, r_j = net["r"][net["i"]], net["r"][net["j"]]
    factor = link_areas(area, r_i, r_j) / net["length"]
    arms = link_arms(rule, net["length"], r_i, r_j)
    G = strain_map(net["shift"] * net["cell"], "symmetric")
    return assemble_rule(
        net["n"], net["i"], net["j"], net["normal"], factor, arms, G, kn, ks, net["cell"] ** 3
    )


def micromacro_D(net: dict, rule: str, kn: float, ks: float, area: str = "min") -> np.ndarray:
    degree = np.bincount(net["i"], minlength=net["n"]) + np.bincount(net["j"], minlength=net["n"])
    fixed = int(np.argmax(degree))
    ref = rule_system(net, "gap", kn, ks, area)
    system = rule_system(net, rule, kn, ks, area)
    D, _ = condense_general(system, fixed, ref.K_uu, positions=net["x"], rtol=1e-12)
    return D


def asym(D: np.ndarray) -> float:
    return float(np.abs(D - D.T).max() / np.abs(D).max())


def compare(D: np.ndarray, Dy: np.ndarray) -> dict:
    a, b = orthotropic(D), orthotropic(Dy)
    return {
        "dD": float(np.abs(D - Dy).max() / np.abs(Dy).max()),
        "dE": float(np.max(np.abs(a["E"] / b["E"] - 1.0))),
        "dnu": float(np.max(np.abs(a["nu"] - b["nu"]))),
        "E": float(np.mean(a["E"])),
        "nu": float(np.mean(a["nu"])),
        "asym": asym(D),
    }


def main(data: Path = HERE / "data") -> None:
    runs = sorted(data.glob("yade_*.json"))
    if not runs:
        raise SystemExit(f"no yade_*.json in {data}")
    nets: dict[tuple[str, float], dict] = {}
    summary = []
    for run in runs:
        y = json.loads(run.read_text())
        f = y["interactionDetectionFactor"]
        key = (y["packing"], f)
        if key not in nets:
            nets[key] = network(data / y["packing"], f)
        net = nets[key]
        Dy = np.array(y["D"])
        kn, ks = y["kn"], y["kn"] * y["ks_kn"]
        b = orthotropic(Dy)
        print(
            f"\n{run.name}: YADE {y['yade_version']} {y['law']} on {y['packing']}, "
            f"avoidGranularRatcheting={y['avoidGranularRatcheting']} k_S/k_N={y['ks_kn']} f={f} "
            f"eps={y['eps']:g}; N={net['n']}, {len(net['i'])} links "
            f"(same as YADE's: {same_links(net, y['links'])})"
        )
        print(
            f"  YADE: mean E {np.mean(b['E']):.6f}, mean nu {np.mean(b['nu']):.6f}, "
            f"asym {asym(Dy):.2e}"
        )
        print(
            f"  {'rule':20s} {'|dD|/|D|':>10s} {'max dE/E':>10s} {'max dnu':>10s} "
            f"{'mean E':>10s} {'mean nu':>10s} {'asym':>9s}"
        )
        best = None
        for rule in LINK_RULES:
            c = compare(micromacro_D(net, rule, kn, ks), Dy)
            print(
                f"  {rule:20s} {c['dD']:10.2e} {c['dE']:10.2e} {c['dnu']:10.2e} "
                f"{c['E']:10.6f} {c['nu']:10.6f} {c['asym']:9.2e}"
            )
            if best is None or c["dD"] < best[1]["dD"]:
                best = (rule, c)
        rule, c = best
        for area in ("mean", "harmonic"):  # the cross-section YADE does not use
            Da = micromacro_D(net, rule, kn, ks, area)
            print(f"  {rule} with area {area!r}: |dD|/|D| {compare(Da, Dy)['dD']:.2e}")
        summary.append((run.stem[5:], rule, c["dD"], c["dE"], c["dnu"], asym(Dy), c["asym"]))
    print("\nsummary: the closest micromacro rule (area 'min') for each YADE run")
    print(
        f"  {'run':32s} {'rule':20s} {'|dD|/|D|':>9s} {'dE/E':>9s} {'dnu':>9s} "
        f"{'asym YADE':>9s} {'asym mm':>9s}"
    )
    for name, rule, dD, dE, dnu, ay, am in summary:
        print(f"  {name:32s} {rule:20s} {dD:9.1e} {dE:9.1e} {dnu:9.1e} {ay:9.2e} {am:9.2e}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE / "data")
