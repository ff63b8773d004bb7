"""D_e of YADE's own runs (YADE 2023.02a, benchmarks/yade) against micromacro's link rules.

The packing (172 spheres, radii 0.7-1.3, YADE's randomPeriPack) and the D_e that YADE
measured by damped relaxation under six cell strains of 1e-5 are stored in tests/data/yade;
benchmarks/yade/README.md says how they were made. Each YADE law is one micromacro rule
(area ``min``, f = 1.5); YADE's measurement error is ~1e-10 (strain step), micromacro's
solver tolerance well below that.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from micromacro import homogenize, links, read_packing

DATA = Path(__file__).parent / "data" / "yade"
RUNS = json.loads((DATA / "reference_D.json").read_text())

#: YADE law and avoidGranularRatcheting -> the micromacro rule that models it
RULE = {
    ("cpm", True): "yade-cpm",
    ("cpm", False): "yade-cpm-noratchet",
    ("cohfrict", True): "yade-cohfrict",
    ("cohfrict", False): "gap",
}


@pytest.fixture(scope="module")
def packing():
    return read_packing(DATA / "packing.txt")


@pytest.mark.parametrize("name", sorted(RUNS))
def test_each_yade_law_is_one_rule(packing, name):
    run = RUNS[name]
    rule = RULE[(run["law"], run["avoidGranularRatcheting"])]
    net = links(packing, run["interactionDetectionFactor"], area="min", link_rule=rule)
    kn = run["kn"]
    res = homogenize(net, kn, run["ks_kn"] * kn, rtol=1e-10)
    D_yade = np.asarray(run["D"])
    err = np.abs(res.D - D_yade).max() / np.abs(D_yade).max()
    assert err < 1e-7, f"{rule}: |D - D_yade|/|D_yade| = {err:.2e}"
    # and the paper's rule is a different model, measurably so
    other = homogenize(links(packing, 1.5, area="min", link_rule="paper"), kn, run["ks_kn"] * kn)
    assert np.abs(other.D - D_yade).max() / np.abs(D_yade).max() > 1e-4
