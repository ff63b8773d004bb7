"""
Export the link network and its forces to VTK (ParaView)
========================================================

What a DEM modeller looks at first: the particles, the links, and what the links carry.
:func:`micromacro.io.network_vtk.export_network_vtk` solves the periodic cell under the
six unit macroscopic strains (eq. 18–24) and writes one ``.vtp`` file (VTK XML
PolyData) that ParaView opens without plugins: the particles as points with a
``radius``, the links as lines (a periodic link is drawn to the image of its far end and
flagged ``periodic``), per link its ``length``, ``area`` and the normal and shear force
under each unit strain (``FN_xx``, ``FS_xx``, ``FSvec_xx``, … for xx yy zz yz zx xy;
eq. 3–4, tension positive), per particle the non-affine displacement ``u_xx`` … and the
rotation ``phi_xx`` …. See :mod:`micromacro.core.fields` for the equations.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from micromacro import homogenize, links, pack
from micromacro.conventions import VOIGT_COLS, VOIGT_ROWS
from micromacro.io.network_vtk import export_network_vtk, read_network_vtk

packing = pack(300, seed=1, threads=1)
net = links(packing, rint_ratio=1.6)
out = Path(tempfile.mkdtemp()) / "network.vtp"
fields = export_network_vtk(out, packing, net, kn=1.0, ks=0.2)
print(
    f"{out.name}: {out.stat().st_size / 1e3:.0f} kB, {net.count} links "
    f"({int(net.periodic.sum())} periodic), {packing.n} particles"
)

# %%
# The file read back: the image points follow the particles, the line arrays follow the
# links of the :class:`~micromacro.LinkNetwork`.

back = read_network_vtk(out)
print("points", back.points.shape, "lines", back.lines.shape)
print("point arrays", sorted(back.point_data))
print("cell arrays ", sorted(back.cell_data))
np.set_printoptions(precision=4, suppress=True)
print("FN_xx of the first links", back.cell_data["FN_xx"][:5])
print("u_xx of particle 0      ", back.point_data["u_xx"][0])

# %%
# A check anyone can redo on the file: the Love–Weber stress
# σ = (1/V) Σ sym(f ⊗ l) of the link forces under the unit strain xx is the first column
# of D_e computed by :func:`micromacro.homogenize`.

lines = back.lines
branch = back.points[lines[:, 1]] - back.points[lines[:, 0]]
normal = branch / back.cell_data["length"][:, None]
force = back.cell_data["FN_xx"][:, None] * normal + back.cell_data["FSvec_xx"]
s = force.T @ branch / packing.volume
sigma = 0.5 * (s + s.T)[VOIGT_ROWS, VOIGT_COLS]
D = homogenize(net, kn=1.0, ks=0.2).D
print("Love-Weber sigma under E_xx = 1:", sigma)
print("D_e[:, 0]                      :", D[:, 0])

# %%
# The distribution of the normal link forces under uniaxial strain, normalised by their
# mean: in ParaView, colour the lines by ``FN_xx`` to see the same forces as chains.

fn = back.cell_data["FN_xx"]
fig, ax = plt.subplots(figsize=(4.5, 3), layout="constrained")
ax.hist(fn / fn.mean(), bins=40, color="0.4")
ax.set_xlabel(r"$f_N / \langle f_N \rangle$ under $E_{xx} = 1$")
ax.set_ylabel("links")
plt.show()
