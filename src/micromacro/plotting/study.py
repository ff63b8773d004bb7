"""The paper's figures from a study's output folder (matplotlib, Agg backend).

``plot_study(OUT)`` reads ``OUT/results.parquet`` (or ``results.csv``) and
``OUT/study.json`` and writes into ``OUT/figures/`` (PNG at 300 dpi and PDF):

* ``fig2``  packing fraction vs N (mean ± s.d. over seeds; RCP 0.64 and the paper's 0.625)
* ``fig3``  ΔE/E, Δν/ν, ΔG/G, Δ/D (eq. 26–29) vs N at R_int/R = 1.6, one series per k_S/k_N;
  ``fig3b`` the same ΔE/E vs N for every R_int/R of the sweep (convergence vs R_int)
* ``fig5`` … ``fig8``  E/k_N and ν vs k_S/k_N (semilog x) at R_int/R = 1.05, 1.3, 1.6, 5.0:
  numerical means with error bars, eq. 16–17 as lines (E from the mean A·ΣL/3V of the
  packings); the limits k_S = 0 and k_N = 0 (k_S/k_N → ∞) are drawn at the ends of the
  axis, at ticks labelled 0 and ∞ (E/k_N is not defined at k_N = 0, so that panel stops
  at the largest finite ratio)
* ``fig9``  ν vs k_S/k_N for every R_int/R with the theory line (16)

Which rows feed which figure is decided by the sweeps' ``figures`` lists in study.json.
Error bars are one standard deviation over seeds (``error="ci95"`` for 95 % confidence
half-widths). ``figures/figures.json`` lists, for every figure, panel and series, the
number of plotted points (read back from the drawn artists).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pandas as pd

from micromacro.errors import InputError

__all__ = ["plot_study", "FIG_RINT"]

#: R_int/R of the paper's Figs. 5–8
FIG_RINT = {"fig5": 1.05, "fig6": 1.3, "fig7": 1.6, "fig8": 5.0}
#: R_int/R of Fig. 3
FIG3_RINT = 1.6

_RC = {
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
_MARKERS = "osD^vP*Xh<>"


def _subplots(nrows=1, ncols=1, figsize=(3.5, 2.6), constrained_layout=True, **kw):
    """A figure without pyplot (no global backend switch; rendered with Agg on save)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained" if constrained_layout else None)
    return fig, fig.subplots(nrows, ncols, **kw)


def _load(out: Path) -> tuple[pd.DataFrame, dict]:
    if (out / "results.parquet").exists():
        df = pd.read_parquet(out / "results.parquet")
    elif (out / "results.csv").exists():
        df = pd.read_csv(out / "results.csv")
    else:
        raise InputError(f"{out}: no results.parquet or results.csv (run 'micromacro study' first)")
    study = {}
    if (out / "study.json").exists():
        study = json.loads((out / "study.json").read_text())
    if "ks_kn" in df:
        df["ks_kn"] = df["ks_kn"].map(lambda a: math.inf if a in ("inf", "Infinity") else float(a))
    if "status" in df:
        df = df[df["status"] == "ok"]
    return df.copy(), study


def _select(df: pd.DataFrame, study: dict, fig: str) -> pd.DataFrame:
    sweeps = study.get("sweeps")
    if not sweeps or "sweeps" not in df:
        return df
    names = {s["name"] for s in sweeps if fig in s.get("figures", [])}
    if not names:
        return df.iloc[0:0]
    mask = df["sweeps"].astype(str).str.split(";").map(lambda l: bool(names.intersection(l)))
    return df[mask]


def _stats(df: pd.DataFrame, by: list[str], col: str, error: str) -> pd.DataFrame:
    g = df.groupby(by, sort=True)[col]
    mean = g.mean()
    std = g.std(ddof=1).fillna(0.0)
    n = g.count()
    if error == "ci95":
        from scipy import stats as st

        t = n.map(lambda k: st.t.ppf(0.975, k - 1) if k > 1 else 0.0)
        err = t * std / np.sqrt(n)
    else:
        err = std
    return pd.DataFrame({"mean": mean, "err": err, "n": n}).reset_index()


def _close(a, b) -> np.ndarray:
    return np.isclose(np.asarray(a, float), b, rtol=1e-9, atol=1e-12)


_DPI = {"dpi": 300}


def _save(fig, figdir: Path, name: str, formats, manifest: dict) -> None:
    from matplotlib.container import ErrorbarContainer

    panels = {}
    for k, ax in enumerate(fig.axes):
        series = {}
        for c in ax.containers:
            if (
                isinstance(c, ErrorbarContainer)
                and c.get_label()
                and not c.get_label().startswith("_")
            ):
                series[c.get_label()] = int(
                    np.count_nonzero(np.isfinite(np.asarray(c.lines[0].get_ydata(), float)))
                )
        for line in ax.get_lines():
            lab = line.get_label()
            if lab and not lab.startswith("_") and lab not in series:
                series[lab] = int(
                    np.count_nonzero(np.isfinite(np.asarray(line.get_ydata(), float)))
                )
        panels[ax.get_ylabel() or f"axes{k}"] = series
    files = []
    for fmt in formats:
        path = figdir / f"{name}.{fmt}"
        tmp = figdir / f".{name}.tmp.{fmt}"
        fig.savefig(tmp, dpi=_DPI["dpi"] if fmt == "png" else None, format=fmt)
        os.replace(tmp, path)
        files.append(str(path))
    manifest[name] = {"files": files, "panels": panels}


def _note_empty(manifest: dict, name: str, why: str) -> None:
    manifest[name] = {"files": [], "panels": {}, "skipped": why}


def _fig2(df, study, figdir, formats, manifest, error):
    d = _select(df, study, "fig2")
    if not len(d):
        return _note_empty(manifest, "fig2", "no sweep tagged fig2")
    packs = (
        d.drop_duplicates("packing_key") if "packing_key" in d else d.drop_duplicates(["N", "seed"])
    )
    s = _stats(packs, ["N"], "packing_fraction", error)
    fig, ax = _subplots(figsize=(3.5, 2.6), constrained_layout=True)
    ax.errorbar(
        s["N"],
        s["mean"],
        yerr=s["err"],
        fmt="o-",
        ms=4,
        lw=0.8,
        label=f"jammed packings (mean ± {_errname(error)}, {_seeds(int(s['n'].max()))})",
    )
    ax.axhline(0.64, color="0.35", ls="--", lw=0.8, label="random close packing 0.64")
    ax.axhline(0.625, color="0.35", ls=":", lw=0.8, label="paper, large $N$: 0.625")
    ax.set_xscale("log")
    ax.set_xlabel("number of particles $N$")
    ax.set_ylabel(r"packing fraction $4\pi N R^3/3C^3$")
    ax.legend(loc="upper right")
    _save(fig, figdir, "fig2", formats, manifest)


def _seeds(n: int) -> str:
    return f"{n} seed" if n == 1 else f"{n} seeds"


def _errname(error: str) -> str:
    return "95 % CI" if error == "ci95" else "s.d."


def _fmt_alpha(a: float) -> str:
    if a == 0:
        return "0"
    if a == math.inf:
        return r"\infty"
    return f"{a:g}"


def _fig3(df, study, figdir, formats, manifest, error):
    d = _select(df, study, "fig3")
    if not len(d):
        return _note_empty(manifest, "fig3", "no sweep tagged fig3")
    rints = sorted(d["rint_ratio"].unique())
    r0 = FIG3_RINT if any(_close(rints, FIG3_RINT)) else rints[0]
    d3 = d[_close(d["rint_ratio"], r0)]
    measures = [
        ("dE_E", r"$\Delta E/E$"),
        ("dnu_nu", r"$\Delta\nu/\nu$"),
        ("dG_G", r"$\Delta G/G$"),
        ("Delta_D", r"$\Delta/D$"),
    ]
    fig, axes = _subplots(2, 2, figsize=(7.0, 5.0), constrained_layout=True, sharex=True)
    for ax, (col, lab) in zip(axes.flat, measures):
        # k_S/k_N = inf (k_N = 0) is left out: nu = -1 and E = 0 exactly there
        for k, a in enumerate(a for a in sorted(d3["ks_kn"].unique()) if a < math.inf):
            sub = d3[_close(d3["ks_kn"], a)]
            sub = sub[np.isfinite(sub[col].astype(float))]
            if not len(sub) or sub["N"].nunique() < 1:
                continue
            s = _stats(sub, ["N"], col, error)
            ax.errorbar(
                s["N"],
                s["mean"],
                yerr=s["err"],
                fmt=_MARKERS[k % len(_MARKERS)] + "-",
                lw=0.8,
                label=f"$k_S/k_N = {_fmt_alpha(a)}$",
            )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylabel(lab)
    for ax in axes[-1]:
        ax.set_xlabel("number of particles $N$")
    axes.flat[0].legend(loc="best", ncol=1)
    fig.suptitle(
        f"Relative anisotropy (eq. 26–29) at $R_{{int}}/R = {r0:g}$ "
        f"(mean ± {_errname(error)} over seeds)",
        fontsize=10,
    )
    _save(fig, figdir, "fig3", formats, manifest)

    # fig3b: ΔE/E vs N for every R_int/R (convergence is faster at larger R_int/R)
    finite = [a for a in sorted(d["ks_kn"].unique()) if 0 < a < math.inf]
    if not finite:
        return
    a0 = min(finite, key=lambda a: abs(math.log(a / 0.2)))
    fig, ax = _subplots(figsize=(3.5, 2.8), constrained_layout=True)
    for k, r in enumerate(rints):
        sub = d[_close(d["rint_ratio"], r) & _close(d["ks_kn"], a0)]
        sub = sub[np.isfinite(sub["dE_E"].astype(float))]
        if not len(sub):
            continue
        s = _stats(sub, ["N"], "dE_E", error)
        ax.errorbar(
            s["N"],
            s["mean"],
            yerr=s["err"],
            fmt=_MARKERS[k % len(_MARKERS)] + "-",
            lw=0.8,
            label=f"$R_{{int}}/R = {r:g}$",
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("number of particles $N$")
    ax.set_ylabel(r"$\Delta E/E$")
    ax.set_title(f"$k_S/k_N = {a0:g}$", fontsize=9)
    ax.legend(loc="best")
    _save(fig, figdir, "fig3b", formats, manifest)


class _AlphaAxis:
    """Semilog k_S/k_N axis with the limits 0 and ∞ drawn at its two ends."""

    def __init__(self, alphas):
        finite = sorted(a for a in alphas if 0 < a < math.inf)
        self.lo = finite[0] if finite else 1e-2
        self.hi = finite[-1] if finite else 1e2
        if self.hi <= self.lo:
            self.lo, self.hi = self.lo / 10, self.hi * 10
        span = math.log10(self.hi / self.lo)
        self.gap = max(0.12 * span, 0.4)
        self.x0 = self.lo / 10**self.gap
        self.xinf = self.hi * 10**self.gap
        self.has0 = any(a == 0 for a in alphas)
        self.hasinf = any(a == math.inf for a in alphas)

    def x(self, a):
        a = np.asarray(a, float)
        return np.where(a == 0, self.x0, np.where(np.isinf(a), self.xinf, a))

    def setup(self, ax, show_inf=True):
        ax.set_xscale("log")
        left = self.x0 / 10 ** (0.25 * self.gap) if self.has0 else self.lo / 10 ** (0.25 * self.gap)
        right = (
            self.xinf * 10 ** (0.25 * self.gap)
            if (self.hasinf and show_inf)
            else self.hi * 10 ** (0.25 * self.gap)
        )
        ax.set_xlim(left, right)
        decades = [
            10.0**k
            for k in range(math.floor(math.log10(self.lo)), math.ceil(math.log10(self.hi)) + 1)
            if self.lo / 1.001 <= 10.0**k <= self.hi * 1.001
        ]
        ticks, labels = [], []
        if self.has0:
            ticks.append(self.x0)
            labels.append("0")
            ax.axvline(math.sqrt(self.x0 * self.lo), color="0.6", lw=0.6, ls=(0, (2, 2)))
        for t in decades:
            ticks.append(t)
            labels.append(f"$10^{{{int(round(math.log10(t)))}}}$")
        if self.hasinf and show_inf:
            ticks.append(self.xinf)
            labels.append(r"$\infty$")
            ax.axvline(math.sqrt(self.xinf * self.hi), color="0.6", lw=0.6, ls=(0, (2, 2)))
        ax.set_xticks(ticks)
        ax.set_xticklabels(labels)
        ax.xaxis.set_minor_locator(__import__("matplotlib").ticker.NullLocator())


def _theory_nu(a):
    a = np.asarray(a, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(np.isinf(a), -1.0, (1.0 - a) / (4.0 + a))


def _theory_E(a, pref):
    a = np.asarray(a, float)
    return pref * (2.0 + 3.0 * a) / (4.0 + a)


def _point_means(sub: pd.DataFrame, col: str, error: str) -> pd.DataFrame:
    return _stats(sub, ["ks_kn"], col, error)


def _fig_ks(df, study, figdir, formats, manifest, error, name, r):
    d = _select(df, study, name)
    d = d[_close(d["rint_ratio"], r)] if len(d) else d
    if not len(d):
        return _note_empty(manifest, name, f"no data at rint_ratio {r:g} in a sweep tagged {name}")
    ax_a = _AlphaAxis(d["ks_kn"].unique())
    fig, (axE, axn) = _subplots(2, 1, figsize=(3.5, 4.6), constrained_layout=True, sharex=False)
    Ns = sorted(d["N"].unique())
    dense = np.geomspace(ax_a.lo, ax_a.hi, 200)
    for k, n in enumerate(Ns):
        sub = d[d["N"] == n]
        nseed = _seeds(sub["seed"].nunique())
        lab = (
            f"numerical, $N = {n}$ ({nseed})" if len(Ns) > 1 else f"numerical ($N = {n}$, {nseed})"
        )
        m = _MARKERS[k % len(_MARKERS)]
        color = f"C{k}"
        fin = sub[sub["ks_kn"] < math.inf]
        sE = _point_means(fin, "E_mean", error)
        axE.errorbar(
            ax_a.x(sE["ks_kn"]),
            sE["mean"],
            yerr=sE["err"],
            fmt=m,
            color=color,
            mfc="none",
            label=lab,
        )
        sn = _point_means(sub, "nu_mean", error)
        axn.errorbar(
            ax_a.x(sn["ks_kn"]),
            sn["mean"],
            yerr=sn["err"],
            fmt=m,
            color=color,
            mfc="none",
            label=lab,
        )
        # theory E: eq. (17) with the mean A·ΣL/(3V) of these packings at this R_int
        pref = (
            float(sub.drop_duplicates("packing_key")["theory_prefactor"].mean())
            if "theory_prefactor" in sub
            else float(np.nanmean(fin["E_theory"] / ((2 + 3 * fin["ks_kn"]) / (4 + fin["ks_kn"]))))
        )
        tl = "theory, eq. (17)" if len(Ns) == 1 else f"theory, eq. (17), $N = {n}$"
        axE.plot(
            dense,
            _theory_E(dense, pref),
            "-",
            color=color if len(Ns) > 1 else "k",
            lw=1.0,
            label=tl,
        )
        if ax_a.has0:
            axE.plot(
                [ax_a.x0],
                [_theory_E(0.0, pref)],
                "_",
                ms=12,
                mew=1.4,
                color=color if len(Ns) > 1 else "k",
                label="_theory0",
            )
    axn.plot(dense, _theory_nu(dense), "-", color="k", lw=1.0, label="theory, eq. (16)")
    lim = [x for x, ok in ((0.0, ax_a.has0), (math.inf, ax_a.hasinf)) if ok]
    if lim:
        axn.plot(
            ax_a.x(lim), _theory_nu(lim), "_", ms=12, mew=1.4, color="k", label="_theory_limits"
        )
    ax_a.setup(axE, show_inf=False)
    ax_a.setup(axn, show_inf=True)
    axE.set_ylabel(r"$E/k_N$")
    axn.set_ylabel(r"Poisson ratio $\nu$")
    for ax in (axE, axn):
        ax.set_xlabel(r"$k_S/k_N$")
    axn.axhline(0.25, color="0.6", lw=0.5, ls=":")
    axE.legend(loc="upper left")
    axn.legend(loc="lower left")
    fig.suptitle(f"$R_{{int}}/R = {r:g}$ (mean ± {_errname(error)} over seeds)", fontsize=10)
    _save(fig, figdir, name, formats, manifest)


def _fig9(df, study, figdir, formats, manifest, error):
    d = _select(df, study, "fig9")
    if not len(d):
        return _note_empty(manifest, "fig9", "no sweep tagged fig9")
    ax_a = _AlphaAxis(d["ks_kn"].unique())
    fig, ax = _subplots(figsize=(3.5, 3.0), constrained_layout=True)
    for k, r in enumerate(sorted(d["rint_ratio"].unique())):
        sub = d[_close(d["rint_ratio"], r)]
        n = int(sub["N"].max())  # the largest cell at this R_int
        sub = sub[sub["N"] == n]
        s = _point_means(sub, "nu_mean", error)
        ax.errorbar(
            ax_a.x(s["ks_kn"]),
            s["mean"],
            yerr=s["err"],
            fmt=_MARKERS[k % len(_MARKERS)],
            color=f"C{k}",
            mfc="none",
            label=f"$R_{{int}}/R = {r:g}$ ($N = {n}$)",
        )
        fin = s[(s["ks_kn"] > 0) & (s["ks_kn"] < math.inf)]
        ax.plot(fin["ks_kn"], fin["mean"], "-", color=f"C{k}", lw=0.6, label="_line")
    dense = np.geomspace(ax_a.lo, ax_a.hi, 200)
    ax.plot(dense, _theory_nu(dense), "-", color="k", lw=1.0, label="theory, eq. (16)")
    lim = [x for x, ok in ((0.0, ax_a.has0), (math.inf, ax_a.hasinf)) if ok]
    if lim:
        ax.plot(
            ax_a.x(lim), _theory_nu(lim), "_", ms=12, mew=1.4, color="k", label="_theory_limits"
        )
    ax_a.setup(ax)
    ax.set_xlabel(r"$k_S/k_N$")
    ax.set_ylabel(r"Poisson ratio $\nu$")
    ax.legend(loc="lower left")
    _save(fig, figdir, "fig9", formats, manifest)


def plot_study(
    out_dir: str | os.PathLike, formats=("png", "pdf"), error: str = "std", dpi: int = 300
) -> dict:
    """Write the paper's figures into ``out_dir/figures``; return the manifest.

    The manifest maps each figure name to its files and, per panel (y label), the
    number of points of every plotted series; it is also written as figures.json.
    """
    import matplotlib

    if error not in ("std", "ci95"):
        raise InputError(f"error must be 'std' or 'ci95', got {error!r}")
    _DPI["dpi"] = int(dpi)
    out = Path(out_dir)
    if not out.is_dir():
        raise InputError(f"{out}: no such study output folder")
    df, study = _load(out)
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    manifest: dict = {}
    with matplotlib.rc_context(_RC):
        if not len(df):
            for name in ("fig2", "fig3", *FIG_RINT, "fig9"):
                _note_empty(manifest, name, "no successful results")
        else:
            _fig2(df, study, figdir, formats, manifest, error)
            _fig3(df, study, figdir, formats, manifest, error)
            for name, r in FIG_RINT.items():
                _fig_ks(df, study, figdir, formats, manifest, error, name, r)
            _fig9(df, study, figdir, formats, manifest, error)
    from micromacro.util import atomic_write

    with atomic_write(figdir / "figures.json", "w") as fh:
        json.dump(manifest, fh, indent=1)
    return manifest
