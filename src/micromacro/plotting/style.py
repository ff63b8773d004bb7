"""The shared look of micromacro's figures, the k_S/k_N axis with its 0 and ∞ ends, and saving.

matplotlib is imported only inside the functions (figures are drawn with the Agg
renderer on save, never through pyplot, so no global backend is switched).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from micromacro.util import atomic_write

__all__ = ["RC", "MARKERS", "style", "subplots", "AlphaAxis", "save"]

#: rcParams of every figure (sizes for a 3.5-inch column)
RC: dict[str, Any] = {
    "font.size": 9,
    "axes.labelsize": 10,
    "axes.titlesize": 10,
    "legend.fontsize": 8,
    "xtick.labelsize": 8.5,
    "ytick.labelsize": 8.5,
    "lines.linewidth": 1.2,
    "lines.markersize": 4.5,
    "errorbar.capsize": 2.5,
    "axes.grid": True,
    "grid.alpha": 0.25,
    "grid.linewidth": 0.5,
    "legend.frameon": False,
    "savefig.bbox": "tight",
    "pdf.fonttype": 42,
    "font.family": "DejaVu Sans",
    "mathtext.fontset": "dejavusans",
}
#: marker cycle of the series
MARKERS = "osD^vP*Xh<>"


@contextmanager
def style(overrides: dict[str, Any] | None = None) -> Iterator[None]:
    """:data:`RC` (updated by ``overrides``) for the figures drawn inside the block."""
    import matplotlib

    with matplotlib.rc_context(RC | dict(overrides or {})):  # type: ignore[arg-type]
        yield


def subplots(nrows: int = 1, ncols: int = 1, figsize: tuple[float, float] = (3.5, 2.6), **kw: Any):
    """A constrained-layout figure and its axes, without pyplot."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.subplots(nrows, ncols, **kw)


def save(fig: Any, prefix: Path, formats: Sequence[str], dpi: int) -> list[str]:
    """Write ``prefix.<fmt>`` for each format atomically (PNG at ``dpi``); return the paths."""
    files = []
    for fmt in formats:
        path = prefix.with_name(f"{prefix.name}.{fmt}")
        with atomic_write(path, "wb") as fh:  # never a half-written figure
            fig.savefig(fh, format=fmt, dpi=dpi if fmt == "png" else None)
        files.append(str(path))
    return files


class AlphaAxis:
    """Semilog k_S/k_N axis with the limits 0 and ∞ drawn at its two ends.

    The finite ratios α > 0 are placed at their values; α = 0 (k_S = 0) at ``x0`` a gap
    to the left of the smallest, α = ∞ (k_N = 0) at ``xinf`` a gap to the right of the
    largest, at ticks labelled 0 and ∞ and set off by thin dashed lines.
    """

    def __init__(self, alphas: Iterable[float]) -> None:
        values = [float(a) for a in alphas]
        finite = sorted(a for a in values if 0 < a < math.inf)
        self.lo = finite[0] if finite else 1e-2
        self.hi = finite[-1] if finite else 1e2
        if self.hi <= self.lo:
            self.lo, self.hi = self.lo / 10, self.hi * 10
        self.gap = max(0.12 * math.log10(self.hi / self.lo), 0.4)  # in decades
        self.x0 = self.lo / 10**self.gap
        self.xinf = self.hi * 10**self.gap
        self.has0 = any(a == 0 for a in values)
        self.hasinf = any(a == math.inf for a in values)

    def x(self, a: Any) -> np.ndarray:
        """Axis positions of the ratios ``a`` (0 at ``x0``, ∞ at ``xinf``)."""
        a = np.asarray(a, float)
        return np.where(a == 0, self.x0, np.where(np.isinf(a), self.xinf, a))

    def dense(self, num: int = 200) -> np.ndarray:
        """``num`` log-spaced ratios spanning the finite ones (for theory lines)."""
        return np.geomspace(self.lo, self.hi, num)

    def setup(self, ax: Any, show_inf: bool = True) -> None:
        """Log scale, limits and the ticks 0, 10^k … and (if ``show_inf``) ∞ on ``ax``."""
        from matplotlib.ticker import NullLocator

        inf = self.hasinf and show_inf
        ax.set_xscale("log")
        margin = 10 ** (0.25 * self.gap)
        ax.set_xlim(
            (self.x0 if self.has0 else self.lo) / margin, (self.xinf if inf else self.hi) * margin
        )
        decades = [
            10.0**k
            for k in range(math.floor(math.log10(self.lo)), math.ceil(math.log10(self.hi)) + 1)
            if self.lo / 1.001 <= 10.0**k <= self.hi * 1.001
        ]
        ticks = [float(t) for t in decades]
        labels = [f"$10^{{{int(round(math.log10(t)))}}}$" for t in decades]
        if self.has0:
            ticks.insert(0, self.x0)
            labels.insert(0, "0")
            ax.axvline(math.sqrt(self.x0 * self.lo), color="0.6", lw=0.6, ls=(0, (2, 2)))
        if inf:
            ticks.append(self.xinf)
            labels.append(r"$\infty$")
            ax.axvline(math.sqrt(self.xinf * self.hi), color="0.6", lw=0.6, ls=(0, (2, 2)))
        ax.set_xticks(ticks)
        ax.set_xticklabels(labels)
        ax.xaxis.set_minor_locator(NullLocator())
