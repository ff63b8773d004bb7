"""
Calibrate k_N and k_S to E = 30 GPa, ν = 0.2
============================================

:func:`micromacro.calibrate` solves the inverse problem at one R_int/R: it computes
ν(k_S/k_N) on fresh packings, brackets the root of ν(α) = 0.2 (``brentq``), takes
k_N = E/(E/k_N)(α) and k_S = α·k_N with their spread over packings, verifies the result
on packings not used to calibrate and prints the analytical answer of eq. 16–17 beside it
(see :doc:`/calibration`).

The defaults (N = 2000, 5 + 3 packings) take minutes; this example uses two packings of
300 spheres, one fresh packing to verify and a coarse α grid, so its spread is large.
"""

from micromacro import calibrate

cal = calibrate(
    E=30e9,
    nu=0.2,
    rint_ratio=1.6,
    n=300,
    seeds=2,
    verify_seeds=1,
    grid=[0.0, 0.05, 0.1, 0.2, 0.4],
    cache=False,
    progress=False,
)
print(f"k_N = {cal.kn:.4g} ± {cal.kn_std:.2g}  (units of E: Pa)")
print(f"k_S = {cal.ks:.4g} ± {cal.ks_std:.2g}")
print(f"k_S/k_N = {cal.ks_kn:.4f}")

# %%
# What the calibrated stiffnesses give on a packing not used to calibrate, and the
# analytical answer of eq. 16–17 (which ignores the non-affine relaxation).

v = cal.verified
print(f"verified: E = {v['E_mean']:.4g} Pa, nu = {v['nu_mean']:.4f}")
print(
    "analytic (eq. 16-17):", {k: v for k, v in cal.analytic.items() if k in ("kn", "ks", "ks_kn")}
)
