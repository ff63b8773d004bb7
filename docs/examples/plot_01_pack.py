"""
Pack a periodic packing and read its quality report
===================================================

:func:`micromacro.pack` makes a random dense periodic packing of equal spheres by
simulated compaction (FIRE soft-sphere jamming, see :doc:`/packings`); the same ``n``,
``seed``, options and code version give the same coordinates bit for bit.
:func:`micromacro.quality_report` says what came out: packing fraction, contact
coordination with and without rattlers, links per particle at a few R_int/R, the largest
overlap, the fabric eigenvalues and the bond-orientational order.
"""

import tempfile
from pathlib import Path

from micromacro import pack, quality_report, read_packing, write_packing

packing = pack(300, seed=1, threads=1)
print(f"N = {packing.n}, cell edge C = {packing.cell.edge:.4f} R, phi = {packing.packing_fraction:.4f}")

# %%
# The quality report is a JSON-ready dict (``micromacro pack -o X.txt`` writes it to
# ``X.quality.json``).

report = quality_report(packing)
for key in (
    "packing_fraction",
    "contacts",
    "coordination_all",
    "coordination_nonrattlers",
    "isostatic_nonrattlers",
    "rattler_fraction",
    "max_overlap_R",
    "fabric_eigenvalues",
):
    print(f"{key:26s} {report[key]}")
print("links per particle by R_int/R:", report["links_per_particle"])
print("crystallinity:", report["crystallinity"])

# %%
# A packing is written and read back in any of the formats of :doc:`/formats`, here the
# plain ``x y z r`` text with its ``# cell C`` line.

with tempfile.TemporaryDirectory() as tmp:
    path = Path(tmp) / "pack300.txt"
    write_packing(packing, path)
    again = read_packing(path)
    print(path.read_text().splitlines()[0])
    print("largest difference:", abs(again.positions - packing.positions).max())
