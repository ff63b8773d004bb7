"""Calibration: from a material's E and ν (and R_int/R) to the link stiffnesses k_N, k_S.

The paper's dimensional analysis (eq. 9–10) says that, for a large enough dense
packing, E/k_N and ν depend only on α = k_S/k_N and R_int/R. Calibrating a particle
model therefore means inverting that relation:

1. per packing, compute ν(α) and E/k_N(α) on a log-spaced α grid, including the limit
   α = 0 (k_S = 0, where ν is largest); the other limit α → ∞ (k_N = 0) gives ν = −1
   exactly. Check that ν falls monotonically with α (a warning if not; an error if the
   target is crossed more than once, since the answer would be ambiguous);
2. find α with ν(α) = target by a bracketing root finder (:func:`scipy.optimize.brentq`)
   on the *numerical* relation: either computed on demand (``homogenize`` is called
   directly inside the root finder, one link network per packing, reused for every α),
   or interpolated in a stored study (``source=`` a study output folder, see
   :mod:`micromacro.studies`): monotone PCHIP in ln α of the deviation from eq. 16–17,
   which is small and smooth, so a few values per decade suffice;
3. k_N = E / (E/k_N)(α), k_S = α·k_N per packing; the answer is the mean over packings
   and its uncertainty the standard deviation over packings (the scatter of a single
   cell of N particles; ``*_sem`` and ``*_ci95`` give the uncertainty of the mean);
4. **verify** on fresh packings (seeds not used to calibrate): homogenize them with the
   calibrated k_N, k_S and report the achieved E and ν, mean ± std.

The analytical answer, eq. (16) inverted, α = (1 − 4ν)/(1 + ν), and eq. (17) with the
packings' mean A·ΣL/(3V), is reported beside it; it exists only for ν ≤ 1/4.

Defaults (what a researcher usually wants; all can be changed): N = 2000 particles,
5 packings (seeds 0–4) to calibrate, 3 fresh packings (seeds 5–7) to verify, α grid
{0} ∪ {10⁻², 10⁻¹, 1, 10, 10²} (extended by decades up to 10⁸ for ν close to −1).
E and ν are the paper's means of the orthotropic constants (``E_mean``, ``nu_mean``).
The root finder stops when the bracket in ln α is below :data:`XTOL_LN_ALPHA` (1e-6,
i.e. α to a relative 1e-6; ν to ≈ 3·10⁻⁷), far below the scatter between packings.

Packings are generated with :func:`micromacro.generate.compaction.pack` and cached on disk
(default ``$MICROMACRO_CACHE`` or ``~/.cache/micromacro/packings``), keyed by N, seed,
packing options and :func:`micromacro.provenance.code_version` ``("packing")``.

Every user error (target out of reach, bad numbers, R_int/R outside a study) raises
:class:`~micromacro.errors.InputError` with a one-line message stating the reachable
range. Plotting lives in :mod:`micromacro.plotting.calibration` (imported lazily).

Modules: :mod:`~.options` (defaults, tolerances, input checks), :mod:`~.cache` (the
packing cache), :mod:`~.relations` (computed and stored ν(α), E/k_N(α)), :mod:`~.roots`
(bracketing and brentq on one relation), :mod:`~.solve` (:func:`calibrate` and the
verification), :mod:`~.result` (:class:`Calibration`), :mod:`~.study_source` (reading a
study's table), :mod:`~.map` (the calibration map). Eq. 16–17 come from
:mod:`micromacro.theory`, statistics from :mod:`micromacro.stats`.
"""

from __future__ import annotations

from micromacro.calibration.cache import default_cache_dir, get_packing
from micromacro.calibration.map import (
    calibration_map,
    calibration_map_from_study,
)
from micromacro.calibration.map import plot_calibration_map as plot_calibration_map
from micromacro.calibration.options import (
    DEFAULT_GRID,
    DEFAULT_MAP_ALPHAS,
    XTOL_LN_ALPHA,
    CalibrationWarning,
)
from micromacro.calibration.result import Calibration
from micromacro.calibration.solve import calibrate
from micromacro.theory import analytic_inverse

__all__ = [
    "Calibration",
    "calibrate",
    "calibration_map",
    "calibration_map_from_study",
    "analytic_inverse",
    "CalibrationWarning",
    "DEFAULT_GRID",
    "DEFAULT_MAP_ALPHAS",
    "XTOL_LN_ALPHA",
    "default_cache_dir",
    "get_packing",
]
