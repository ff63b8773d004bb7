# ruff: noqa: F821
"""Polydisperse periodic packing from YADE's randomPeriPack, exported as x y z r + cell.

Run: yade -n -x -j1 yade_packing.py OUT.txt [INIT_SIZE] [SEED] [RADIUS] [FUZZ]
Radii uniform in RADIUS (1 +- FUZZ): default 0.7..1.3 (radius 1, rRelFuzz 0.3). The cell is
cubic.
"""

import sys

from yade import pack

out = sys.argv[1]
init = float(sys.argv[2]) if len(sys.argv) > 2 else 14.0
seed = int(sys.argv[3]) if len(sys.argv) > 3 else 1
radius = float(sys.argv[4]) if len(sys.argv) > 4 else 1.0
fuzz = float(sys.argv[5]) if len(sys.argv) > 5 else 0.3
sp = pack.randomPeriPack(
    radius=radius, initSize=Vector3(init, init, init), rRelFuzz=fuzz, seed=seed
)
cell = sp.cellSize
assert abs(cell[0] - cell[1]) < 1e-12 * cell[0] and abs(cell[0] - cell[2]) < 1e-12 * cell[0], cell
c = cell[0]
rows = []
for centre, r in sp:
    x = [centre[k] % c for k in range(3)]
    rows.append((x[0], x[1], x[2], r))
with open(out, "w") as fh:
    fh.write("# micromacro packing: x y z r\n")
    fh.write(f"# cell {c!r}\n")
    fh.write(f"# n: {len(rows)}\n")
    fh.write(f"# generator: yade {version} pack.randomPeriPack(radius={radius}, rRelFuzz={fuzz}, ")
    fh.write(f"initSize={init}, seed={seed})\n")
    for row in rows:
        fh.write(" ".join(repr(float(v)) for v in row) + "\n")
vs = sum(4.0 / 3.0 * 3.141592653589793 * r**3 for *_, r in rows)
print(
    f"n {len(rows)} cell {c} fraction {vs / c**3:.4f} rmin {min(r[3] for r in rows):.3f} rmax {max(r[3] for r in rows):.3f}"
)
