"""
A small k_S/k_N sweep against eq. 16–17
=======================================

:class:`micromacro.Homogenizer` assembles a network once and solves it for many
stiffness ratios α = k_S/k_N (the system is linear in k_N and k_S). The analytical
relation of the paper, eq. 16–17 (:mod:`micromacro.theory`), is the isotropic projection
of the affine bound: ν = (1 − α)/(4 + α) and
E/k_N = (A ΣL / 3V)(2 + 3α)/(4 + α). It overestimates E, the more so the smaller
R_int/R, because the particles' non-affine displacements and rotations relax the cell.
"""

import matplotlib.pyplot as plt
import numpy as np

from micromacro import Homogenizer, links, pack
from micromacro.theory import nu_of_ratio

packing = pack(300, seed=1, threads=1)
ratios = np.array([0.0, 0.1, 0.3, 1.0, 3.0])
rows = {}
for rint_ratio in (1.3, 1.6):
    h = Homogenizer(links(packing, rint_ratio=rint_ratio))
    rows[rint_ratio] = [h(kn=1.0, ks=a) for a in ratios]

print(" R_int/R  k_S/k_N    E/k_N  eq.17    nu      eq.16")
for rint_ratio, results in rows.items():
    for a, r in zip(ratios, results):
        print(
            f"{rint_ratio:8.2f} {a:8.2f} {r.E_mean:8.4f} {r.theory['E']:6.4f} "
            f"{r.nu_mean:7.4f} {r.theory['nu']:7.4f}"
        )

# %%
# The same numbers drawn as the paper's Fig. 5 and 6 (ν and E/k_N against k_S/k_N).

fig, (ax_nu, ax_E) = plt.subplots(1, 2, figsize=(8, 3.2), layout="constrained")
fine = np.linspace(0, 3, 61)
ax_nu.plot(fine, nu_of_ratio(fine), "k-", lw=1, label="eq. 16")
for rint_ratio, results in rows.items():
    ax_nu.plot(ratios, [r.nu_mean for r in results], "o", label=f"R_int/R = {rint_ratio}")
    line = ax_E.plot(ratios, [r.E_mean for r in results], "o", label=f"R_int/R = {rint_ratio}")
    ax_E.plot(ratios, [r.theory["E"] for r in results], "--", color=line[0].get_color())
ax_nu.set(xlabel="k_S/k_N", ylabel="ν")
ax_E.set(xlabel="k_S/k_N", ylabel="E/k_N (dashed: eq. 17)")
ax_nu.legend(fontsize=8)
plt.show()
