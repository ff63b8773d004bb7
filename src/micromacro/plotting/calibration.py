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

import numpy as np

from micromacro.errors import InputError
from micromacro.util import atomic_write

__all__ = ["plot_calibration_map"]

_RC = {
    "font.size": 9,
    "axes.labelsize": 10,
    "axes.titlesize": 10,
    "legend.fontsize": 7.5,
    "xtick.labelsize": 8.5,
    "ytick.labelsize": 8.5,
    "lines.linewidth": 1.2,
    "lines.markersize": 3.5,
    "axes.grid": True,
    "grid.alpha": 0.25,
    "grid.linewidth": 0.5,
    "legend.frameon": False,
    "savefig.bbox": "tight",
    "pdf.fonttype": 42,
    "font.family": "DejaVu Sans",
    "mathtext.fontset": "dejavusans",
}
_MARKERS = "osD^vP*Xh<>"


class _Axis:
    """Log α axis with the limits 0 and ∞ placed at the ends."""

    def __init__(self, alphas) -> None:
        a = np.asarray([x for x in alphas if np.isfinite(x) and x > 0], float)
        self.lo = float(a.min()) if len(a) else 1e-2
        self.hi = float(a.max()) if len(a) else 1e2
        self.x0 = self.lo / 10**0.75
        self.xinf = self.hi * 10**0.75

    def x(self, a):
        a = np.asarray(a, float)
        return np.where(a == 0, self.x0, np.where(np.isinf(a), self.xinf, a))

    def setup(self, ax, show_inf: bool) -> None:
        from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator

        ax.set_xscale("log")
        dec = np.arange(math.floor(math.log10(self.lo)), math.ceil(math.log10(self.hi)) + 1)
        ticks = [self.x0, *(10.0**dec)] + ([self.xinf] if show_inf else [])
        ax.xaxis.set_major_locator(FixedLocator(ticks))
        ax.xaxis.set_minor_locator(NullLocator())

        def fmt(v, _pos):
            if math.isclose(v, self.x0):
                return "0"
            if math.isclose(v, self.xinf):
                return "∞"
            e = round(math.log10(v))
            return f"$10^{{{e}}}$" if e not in (0, 1) else f"{10**e:g}"

        ax.xaxis.set_major_formatter(FuncFormatter(fmt))
        ax.set_xlim(self.x0 / 10**0.25, (self.xinf if show_inf else self.hi) * 10**0.25)


def _band(ax, x, y, err, color, horizontal=False):
    err = np.asarray(err, float)
    ok = np.isfinite(err) & np.isfinite(y) & np.isfinite(x)
    if ok.sum() < 2:
        return
    if horizontal:
        ax.fill_betweenx(y[ok], x[ok] - err[ok], x[ok] + err[ok], color=color, alpha=0.22, lw=0)
    else:
        ax.fill_between(x[ok], y[ok] - err[ok], y[ok] + err[ok], color=color, alpha=0.22, lw=0)


def plot_calibration_map(
    df, out_prefix: str | os.PathLike, formats: Sequence[str] = ("png", "pdf")
) -> list[str]:
    """Draw the calibration map ``df`` and write ``out_prefix.png`` and ``.pdf``; returns the paths."""
    import matplotlib
    from matplotlib.figure import Figure

    need = {
        "rint_ratio",
        "ks_kn",
        "nu_mean",
        "nu_ci95",
        "E_kn_mean",
        "E_kn_ci95",
        "kn_E_mean",
        "kn_E_ci95",
    }
    missing = sorted(need - set(df.columns))
    if missing:
        raise InputError(f"calibration map table lacks column(s) {', '.join(missing)}")
    if not len(df):
        raise InputError("calibration map table is empty")
    out_prefix = Path(out_prefix)
    out_prefix.parent.mkdir(parents=True, exist_ok=True)
    with matplotlib.rc_context(_RC):
        fig = Figure(figsize=(7.2, 5.6), layout="constrained")
        (a1, a2), (a3, a4) = fig.subplots(2, 2)
        ax_alpha = _Axis(df["ks_kn"].to_numpy(float))
        has_inf = bool(np.isinf(df["ks_kn"].to_numpy(float)).any())
        colors = [
            matplotlib.colormaps["tab10"](k % 10) for k in range(max(df["rint_ratio"].nunique(), 1))
        ]
        # theory of eq. 16 (independent of R_int)
        at = np.logspace(math.log10(ax_alpha.lo), math.log10(ax_alpha.hi), 200)
        a1.plot(at, (1 - at) / (4 + at), color="k", lw=0.8, ls="--", label="eq. 16", zorder=1)
        nut = (1 - at) / (4 + at)
        a3.plot(nut, at, color="k", lw=0.8, ls="--", label="eq. 16", zorder=1)
        for k, (r, g) in enumerate(df.groupby("rint_ratio", sort=True)):
            g = g.sort_values("ks_kn")
            c, mk = colors[k], _MARKERS[k % len(_MARKERS)]
            lab = f"$R_{{int}}/R$ = {r:g}"
            a = g["ks_kn"].to_numpy(float)
            nu, nu_ci = g["nu_mean"].to_numpy(float), g["nu_ci95"].to_numpy(float)
            E, E_ci = g["E_kn_mean"].to_numpy(float), g["E_kn_ci95"].to_numpy(float)
            knE, knE_ci = g["kn_E_mean"].to_numpy(float), g["kn_E_ci95"].to_numpy(float)
            x = ax_alpha.x(a)
            # (a) nu vs alpha
            a1.plot(x, nu, marker=mk, color=c, label=lab, zorder=3)
            _band(a1, x, nu, nu_ci, c)
            # (b) E/kN vs alpha (finite alpha only)
            fin = np.isfinite(a) & np.isfinite(E)
            a2.plot(x[fin], E[fin], marker=mk, color=c, label=lab, zorder=3)
            _band(a2, x[fin], E[fin], E_ci[fin], c)
            if "E_kn_theory" in g:
                Et = g["E_kn_theory"].to_numpy(float)
                a2.plot(x[fin], Et[fin], color=c, lw=0.7, ls="--", zorder=2)
            # (c) alpha vs nu (alpha > 0 finite)
            pos = np.isfinite(a) & (a > 0)
            a3.plot(nu[pos], a[pos], marker=mk, color=c, label=lab, zorder=3)
            _band(a3, nu[pos], a[pos], nu_ci[pos], c, horizontal=True)
            if np.any(a == 0):
                a3.axvline(nu[a == 0][0], color=c, lw=0.6, ls=":", zorder=1)
            # (d) kN/E vs nu
            fk = np.isfinite(knE) & (knE > 0)
            a4.plot(nu[fk], knE[fk], marker=mk, color=c, label=lab, zorder=3)
            _band(a4, nu[fk], knE[fk], knE_ci[fk], c, horizontal=False)
        ax_alpha.setup(a1, show_inf=has_inf)
        ax_alpha.setup(a2, show_inf=False)
        a1.set_xlabel("$k_S/k_N$")
        a1.set_ylabel(r"$\nu$")
        a1.set_title("(a) Poisson ratio", loc="left")
        a2.set_yscale("log")
        a2.set_xlabel("$k_S/k_N$")
        a2.set_ylabel("$E/k_N$")
        a2.set_title("(b) Young's modulus (dashed: eq. 17)", loc="left")
        a3.set_yscale("log")
        a3.set_xlabel(r"$\nu$ (target)")
        a3.set_ylabel("$k_S/k_N$")
        a3.set_title(r"(c) inverse: $k_S/k_N$ for a target $\nu$", loc="left")
        a4.set_yscale("log")
        a4.set_xlabel(r"$\nu$ (target)")
        a4.set_ylabel("$k_N/E$")
        a4.set_title(r"(d) inverse: $k_N = E \times (k_N/E)$", loc="left")
        a1.legend(loc="lower left")
        a3.legend(loc="lower left")
        N = sorted({int(v) for v in df["N"]}) if "N" in df else []
        npk = sorted({int(v) for v in df["n_packings"]}) if "n_packings" in df else []
        fig.suptitle(
            f"Calibration map: N = {', '.join(map(str, N))}, {', '.join(map(str, npk))} packings "
            "per point; bands: 95 % confidence of the mean",
            fontsize=9,
        )
        files = []
        for fmt in formats:
            path = out_prefix.with_name(out_prefix.name + f".{fmt}")
            with atomic_write(path, "wb") as fh:  # never a half-written figure
                fig.savefig(fh, format=fmt, dpi=300 if fmt == "png" else None)
            files.append(str(path))
    return files
