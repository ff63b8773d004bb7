"""
Homogenize a packing and print its elastic constants
====================================================

The three lines of the API: a packing, its link network at R_int/R = 1.6 (every pair with
centre distance L ≤ 2 R_int, eq. 1 and 21), and the macroscopic stiffness D_e of the
periodic cell under the six unit strains (eq. 18–24), with the orthotropic constants of
eq. 25 and the anisotropy measures of eq. 26–29. See :doc:`/model`.
"""

import numpy as np

from micromacro import homogenize, links, pack

packing = pack(300, seed=1, threads=1)
net = links(packing, rint_ratio=1.6)
res = homogenize(net, kn=1.0, ks=0.2)
print(res)

# %%
# D_e in Voigt order xx, yy, zz, yz, zx, xy with engineering shear strains, in the units
# of ``kn`` (here the paper's E/k_N).

np.set_printoptions(precision=4, suppress=True)
print(res.D)

# %%
# The orthotropic constants (eq. 25), their anisotropy (eq. 26–29), the isotropic
# projection, the affine bound (eq. 11) and the theory of eq. 16–17 over the same links.
# 300 particles is a small cell: the anisotropy falls with N (see :doc:`/paper`).

print("E   (E_1, E_2, E_3)       ", res.E)
print("nu  (12, 13, 21, 23, 31, 32)", res.nu)
print("G   (G_23, G_31, G_12)    ", res.G)
print("anisotropy", {k: round(v, 4) for k, v in res.anisotropy.items()})
print("isotropic ", {k: round(v, 4) for k, v in res.isotropic.items()})
print("affine     E = {E:.4f}, nu = {nu:.4f}".format(**res.affine))
print("eq. 16-17  E = {E:.4f}, nu = {nu:.4f}".format(**res.theory))
print("links", res.links)
