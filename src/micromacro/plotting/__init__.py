"""Figures: the paper's figures from a study (:mod:`.study`), the calibration map
(:mod:`.calibration`), the directional Young's modulus of one D_e (:mod:`.directional`),
and their shared style and k_S/k_N axis (:mod:`.style`).

matplotlib is imported only when a figure is drawn.
"""

from __future__ import annotations

from micromacro.plotting.calibration import plot_calibration_map
from micromacro.plotting.directional import plot_directional_young
from micromacro.plotting.study import plot_study

__all__ = ["plot_study", "plot_calibration_map", "plot_directional_young"]
