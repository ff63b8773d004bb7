"""Figure of a calibration map (:func:`micromacro.calibration.calibration_map`).

Four panels, one series per R_int/R, numerical means with 95 % confidence bands over
packings, eq. 16–17 as thin lines:

(a) ν vs k_S/k_N (semilog x); the limits k_S = 0 and k_N = 0 (k_S/k_N → ∞, ν = −1)
    are drawn at the ends of the axis, at ticks labelled 0 and ∞;
(b) E/k_N vs k_S/k_N (log–log; k_S = 0 at the tick labelled 0);
(c) the inverse: k_S/k_N vs ν (semilog y) — read off the α that gives a target ν;
(d) k_N/E vs ν (semilog y) — multiply by the target E to get k_N.

matplotlib is imported only when a figure is drawn (Agg, no pyplot).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from micromacro.errors import InputError
from micromacro.plotting.style import MARKERS, AlphaAxis, save, style, subplots
from micromacro.theory import nu_of_ratio

__all__ = ["plot_calibration_map"]

#: the map's denser panels use smaller legends and markers than the study figures
_RC = {"legend.fontsize": 7.5, "lines.markersize": 3.5}
#: columns the map table must have
_NEED = (
    "rint_ratio",
    "ks_kn",
    "nu_mean",
    "nu_ci95",
    "E_kn_mean",
    "E_kn_ci95",
    "kn_E_mean",
    "kn_E_ci95",
)
#: panel titles and axis labels: (title, x label, y label)
_PANELS = (
    ("(a) Poisson ratio", "$k_S/k_N$", r"$\nu$"),
    ("(b) Young's modulus (dashed: eq. 17)", "$k_S/k_N$", "$E/k_N$"),
    (r"(c) inverse: $k_S/k_N$ for a target $\nu$", r"$\nu$ (target)", "$k_S/k_N$"),
    (r"(d) inverse: $k_N = E \times (k_N/E)$", r"$\nu$ (target)", "$k_N/E$"),
)


def _band(ax: Any, x: Any, y: Any, err: Any, color: Any, horizontal: bool = False) -> None:
    """A shaded ±err band (across x when ``horizontal``), where at least two points have one."""
    err = np.asarray(err, float)
    ok = np.isfinite(err) & np.isfinite(y) & np.isfinite(x)
    if ok.sum() < 2:
        return
    if horizontal:
        ax.fill_betweenx(y[ok], x[ok] - err[ok], x[ok] + err[ok], color=color, alpha=0.22, lw=0)
    else:
        ax.fill_between(x[ok], y[ok] - err[ok], y[ok] + err[ok], color=color, alpha=0.22, lw=0)


def _check_table(df: Any) -> None:
    missing = sorted(set(_NEED) - set(df.columns))
    if missing:
        raise InputError(f"calibration map table lacks column(s) {', '.join(missing)}")
    if not len(df):
        raise InputError("calibration map table is empty")


def _theory(axes: Any, ax_alpha: AlphaAxis) -> None:
    """Eq. (16), independent of R_int: ν(α) in (a) and its inverse in (c)."""
    at = np.logspace(math.log10(ax_alpha.lo), math.log10(ax_alpha.hi), 200)
    nut = nu_of_ratio(at)
    axes[0].plot(at, nut, color="k", lw=0.8, ls="--", label="eq. 16", zorder=1)
    axes[2].plot(nut, at, color="k", lw=0.8, ls="--", label="eq. 16", zorder=1)


def _series(axes: Any, ax_alpha: AlphaAxis, g: Any, color: Any, marker: str, label: str) -> None:
    """One R_int/R in the four panels."""
    a1, a2, a3, a4 = axes
    g = g.sort_values("ks_kn")
    kw = {"marker": marker, "color": color, "label": label, "zorder": 3}
    a = g["ks_kn"].to_numpy(float)
    nu, nu_ci = g["nu_mean"].to_numpy(float), g["nu_ci95"].to_numpy(float)
    E, E_ci = g["E_kn_mean"].to_numpy(float), g["E_kn_ci95"].to_numpy(float)
    knE, knE_ci = g["kn_E_mean"].to_numpy(float), g["kn_E_ci95"].to_numpy(float)
    x = ax_alpha.x(a)
    a1.plot(x, nu, **kw)  # (a) nu vs alpha
    _band(a1, x, nu, nu_ci, color)
    fin = np.isfinite(a) & np.isfinite(E)  # (b) E/kN vs alpha (finite alpha only)
    a2.plot(x[fin], E[fin], **kw)
    _band(a2, x[fin], E[fin], E_ci[fin], color)
    if "E_kn_theory" in g:
        Et = g["E_kn_theory"].to_numpy(float)
        a2.plot(x[fin], Et[fin], color=color, lw=0.7, ls="--", zorder=2)
    pos = np.isfinite(a) & (a > 0)  # (c) alpha vs nu (alpha > 0 finite)
    a3.plot(nu[pos], a[pos], **kw)
    _band(a3, nu[pos], a[pos], nu_ci[pos], color, horizontal=True)
    if np.any(a == 0):
        a3.axvline(nu[a == 0][0], color=color, lw=0.6, ls=":", zorder=1)
    fk = np.isfinite(knE) & (knE > 0)  # (d) kN/E vs nu
    a4.plot(nu[fk], knE[fk], **kw)
    _band(a4, nu[fk], knE[fk], knE_ci[fk], color)


def _decorate(fig: Any, axes: Any, ax_alpha: AlphaAxis, df: Any) -> None:
    """Axes scales, labels, titles, legends and the figure title."""
    ax_alpha.setup(axes[0], show_inf=True)
    ax_alpha.setup(axes[1], show_inf=False)
    for k, (ax, (title, xlabel, ylabel)) in enumerate(zip(axes, _PANELS)):
        if k > 0:
            ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(title, loc="left")
    axes[0].legend(loc="lower left")
    axes[2].legend(loc="lower left")
    N = sorted({int(v) for v in df["N"]}) if "N" in df else []
    npk = sorted({int(v) for v in df["n_packings"]}) if "n_packings" in df else []
    fig.suptitle(
        f"Calibration map: N = {', '.join(map(str, N))}, {', '.join(map(str, npk))} packings "
        "per point; bands: 95 % confidence of the mean",
        fontsize=9,
    )


def plot_calibration_map(
    df: Any, out_prefix: str | os.PathLike, formats: Sequence[str] = ("png", "pdf")
) -> list[str]:
    """Draw the calibration map ``df`` and write ``out_prefix.png`` and ``.pdf``.

    Parameters
    ----------
    df : pandas.DataFrame
        The summary of :func:`micromacro.calibration.calibration_map` (or ``_from_study``).
    out_prefix : path
        The files are ``out_prefix.<format>``; missing parent folders are created.
    formats : sequence of str
        File formats (PNG at 300 dpi).

    Returns
    -------
    list of str
        The files written.

    Raises
    ------
    InputError
        A table without the columns of a calibration map.

    Examples
    --------
    A map of three points at R_int/R = 1.2 (the columns of
    :func:`~micromacro.calibration.calibration_map`; drawing takes about 2 s, most of it
    matplotlib's text layout):

    >>> import os, tempfile
    >>> import pandas as pd
    >>> from micromacro.plotting import plot_calibration_map
    >>> table = pd.DataFrame({
    ...     "rint_ratio": 1.2, "ks_kn": [0.1, 0.3, 1.0], "nu_mean": [0.254, 0.184, 0.018],
    ...     "E_kn_mean": [0.688, 0.898, 1.396], "kn_E_mean": [1.453, 1.113, 0.716],
    ...     "nu_ci95": 0.0, "E_kn_ci95": 0.0, "kn_E_ci95": 0.0})
    >>> prefix = os.path.join(tempfile.mkdtemp(), "map")
    >>> [os.path.basename(f) for f in plot_calibration_map(table, prefix, formats=["svg"])]
    ['map.svg']
    >>> plot_calibration_map(table.drop(columns="nu_ci95"), prefix)
    Traceback (most recent call last):
    ...
    micromacro.errors.InputError: calibration map table lacks column(s) nu_ci95
    """
    import matplotlib

    _check_table(df)
    prefix = Path(out_prefix)
    prefix.parent.mkdir(parents=True, exist_ok=True)
    with style(_RC):
        fig, grid = subplots(2, 2, figsize=(7.2, 5.6))
        axes = tuple(grid.flat)
        ax_alpha = AlphaAxis(df["ks_kn"].to_numpy(float))
        _theory(axes, ax_alpha)
        cmap = matplotlib.colormaps["tab10"]
        for k, (r, g) in enumerate(df.groupby("rint_ratio", sort=True, dropna=False)):
            # a tessellation network has no R_int (NaN): its name labels the curve
            label = f"$R_{{int}}/R$ = {r:g}" if r == r else f"{g['network'].iloc[0]} network"
            _series(axes, ax_alpha, g, cmap(k % 10), MARKERS[k % len(MARKERS)], label)
        _decorate(fig, axes, ax_alpha, df)
        return save(fig, prefix, formats, dpi=300)
