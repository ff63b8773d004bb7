"""Statistics over packings (seeds): the one copy of mean, std, sem and the 95 % t-interval.

The spread reported everywhere (study summaries, calibration results, figure error
bars) is that of independent packings of the same N: ``std`` is the sample standard
deviation (ddof = 1), ``sem = std/√n`` the standard error of the mean and ``ci95`` the
half-width of the two-sided 95 % Student-t interval of the mean,
``t_{0.975, n-1}·sem``. With fewer than two finite values ``std``, ``sem`` and
``ci95`` are NaN (undefined), never 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Summary", "summarize", "t95"]


def t95(n: int) -> float:
    """The Student-t factor t_{0.975, n−1} of a two-sided 95 % interval (NaN for n < 2)."""
    if n < 2:
        return math.nan
    from scipy import stats

    return float(stats.t.ppf(0.975, n - 1))


@dataclass(frozen=True)
class Summary:
    """Mean and spread of one quantity over packings (NaN values are left out)."""

    n: int
    mean: float
    std: float
    sem: float
    ci95: float


def summarize(values) -> Summary:
    """:class:`Summary` of the finite entries of ``values``."""
    v = np.asarray(values, float).ravel()
    v = v[np.isfinite(v)]
    n = len(v)
    mean = float(v.mean()) if n else math.nan
    std = float(v.std(ddof=1)) if n > 1 else math.nan
    sem = std / math.sqrt(n) if n > 1 else math.nan
    return Summary(n=n, mean=mean, std=std, sem=sem, ci95=t95(n) * sem if n > 1 else math.nan)
