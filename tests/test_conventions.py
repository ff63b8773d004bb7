"""The conventions written once: the Voigt index pairs and the paper = gap mapping."""

from __future__ import annotations

import numpy as np

from micromacro.conventions import VOIGT, VOIGT_COLS, VOIGT_PAIRS, VOIGT_ROWS
from micromacro.engines.model import yade_rule


def test_voigt_pairs_are_xx_yy_zz_yz_zx_xy():
    assert VOIGT == ("xx", "yy", "zz", "yz", "zx", "xy")
    assert VOIGT_PAIRS == ((0, 0), (1, 1), (2, 2), (1, 2), (2, 0), (0, 1))
    assert VOIGT_ROWS == (0, 1, 2, 1, 2, 0) and VOIGT_COLS == (0, 1, 2, 2, 0, 1)
    S = np.array([[11.0, 12, 13], [12, 22, 23], [13, 23, 33]])
    assert S[VOIGT_ROWS, VOIGT_COLS].tolist() == [11, 22, 33, 23, 13, 12]


def test_paper_is_gap_for_equal_spheres_only():
    assert yade_rule("paper", True) == "gap"
    assert yade_rule("paper", False) == "paper"
    for rule in ("gap", "yade-cpm", "yade-cpm-noratchet", "yade-cohfrict"):
        assert yade_rule(rule, True) == yade_rule(rule, False) == rule
