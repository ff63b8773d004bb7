"""D_e of 24 models (paper rule at R_int/R 1.05, 1.6 and k_S/k_N 0, 0.2, 5; every link rule x area rule on
a polydisperse packing; moment springs) written to a JSON file, to compare two versions of the code:

    (cd ../wt-base && PYTHONPATH=src:. python ../main/benchmarks/compare_versions.py /tmp/D_old.json)
    PYTHONPATH=src:. python benchmarks/compare_versions.py /tmp/D_new.json
    python benchmarks/compare_versions.py --compare /tmp/D_old.json /tmp/D_new.json
"""

import json
import sys

import numpy as np


def main() -> None:
    if sys.argv[1] == "--compare":
        a, b = (json.load(open(f)) for f in sys.argv[2:4])
        worst = max(
            np.abs(np.array(a[k]) - np.array(b[k])).max() / np.abs(np.array(a[k])).max() for k in a
        )
        print(f"{len(a)} models, largest max|dD|/max|D| = {worst:.3g}")
        return
    from tests.lattices import polydisperse  # run from the repository root

    import micromacro as mm

    out = {}
    p = mm.read_packing("examples/random500.txt")
    q = polydisperse(300, seed=3, fuzz=0.3)
    cases = []
    for rint in (1.05, 1.6):
        for ks in (0.0, 0.2, 5.0):
            cases.append(("paper", "min", p, rint, ks, 0, 0))
    for rule in ("paper", "gap", "yade-cpm", "yade-cpm-noratchet", "yade-cohfrict"):
        for area in ("min", "mean", "harmonic"):
            cases.append((rule, area, q, 1.5, 0.2, 0, 0))
    cases.append(("paper", "min", p, 1.6, 0.2, 10.0, 1.0))
    cases.append(("gap", "mean", q, 1.5, 0.2, 3.0, 2.0))
    cases.append(("yade-cpm", "min", q, 1.5, 0.2, 3.0, 2.0))
    for k, (rule, area, pk, rint, ks, kb, kt) in enumerate(cases):
        net = mm.links(pk, rint, area=area, link_rule=rule)
        r = mm.homogenize(
            net,
            1.0,
            ks,
            kb_kn=kb,
            kt_ks=kt,
            rtol=1e-12,
            solver="direct" if rule in ("paper", "gap") else "auto",
        )
        out[k] = r.D.tolist()
    json.dump(out, open(sys.argv[1], "w"))


if __name__ == "__main__":
    main()
