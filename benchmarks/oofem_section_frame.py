"""Why OOFEM's D_e differs from micromacro's with moment springs on facet polygons
(docs/oofem.md): the frame of OOFEM's ``lattice3d`` section.

OOFEM (``Lattice3d::computeCrossSectionProperties``) finds the principal angle
θ = ½ atan2(−2 I_st, I_ss − I_tt) of the polygon in its frame (s, t) and then rotates the
frame by ``rotationChange`` = [[1, 0, 0], [0, cos θ, −sin θ], [0, sin θ, cos θ]] applied
to the rows (n, s, t): its axis 2 is cos θ s − sin θ t, the principal axis mirrored
(the principal axis of I_1 is cos θ s + sin θ t). This script runs one OOFEM deck (a
Voronoi network of 200 spheres in an orthorhombic cell, k_S/k_N = 0.3, kb_kn = 0.4) and
compares OOFEM's D_e with micromacro's for the true principal axes and for OOFEM's
mirrored ones. Needs ``pip install 'micromacro[oofem]'`` (CPython 3.11)::

    python benchmarks/oofem_section_frame.py
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests.lattices


def oofem_frame(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """OOFEM's first in-plane frame (s, t): s = ref × n (ref = z, or y near z), t = n × s."""
    ref = np.tile([0.0, 0.0, 1.0], (len(n), 1))
    ref[np.abs(n[:, 2]) > 0.99] = [0.0, 1.0, 0.0]
    s = np.cross(ref, n)
    s /= np.linalg.norm(s, axis=1)[:, None]
    return s, np.cross(n, s)


def mirrored(net):
    """The network with each section's principal axes mirrored as OOFEM's are."""
    from micromacro.core.tessellation import Section

    s, t = oofem_frame(net.normal)
    e1 = net.section.axes[:, 0]
    c, si = np.einsum("mk,mk->m", e1, s), np.einsum("mk,mk->m", e1, t)
    e1m = c[:, None] * s - si[:, None] * t
    axes = np.stack([e1m, np.cross(net.normal, e1m)], axis=1)
    return dataclasses.replace(net, section=Section(net.section.inertia, axes))


def main() -> None:
    from tests.lattices import random_dense

    from micromacro import homogenize, links
    from micromacro.core.packing import Packing
    from micromacro.engines.oofem import OofemModel, oofem_deck, remeasure

    cube = random_dense(200, seed=1)
    stretch = np.array([1.0, 1.1, 0.9])
    p = Packing(cube.positions * stretch, np.diag(cube.cell.matrix) * stretch, 1.0)
    net = links(p, network="voronoi", link_rule="facet")
    model = OofemModel(1.0, 0.3, 0.4, 0.4 / 0.3)
    with tempfile.TemporaryDirectory() as tmp:
        deck = Path(tmp) / "case.in"
        deck.write_text(oofem_deck(p, net, model, str(Path(tmp) / "case.out")))
        D_oofem = np.array(remeasure(p, net, model, str(deck))["D_oofem"])
    kw = dict(kn=1.0, ks=0.3, kb_kn=0.4, kt_ks=0.4 / 0.3)
    scale = np.abs(D_oofem).max()
    for label, nv in (("principal axes (micromacro)", net), ("mirrored (OOFEM)", mirrored(net))):
        d = np.abs(homogenize(nv, **kw).D - D_oofem).max() / scale
        print(f"{label:30s} max|D - D_oofem|/max|D_oofem| = {d:.2e}")


if __name__ == "__main__":
    main()
