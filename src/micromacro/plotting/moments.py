"""The ``moments`` figure (issue 18): ν against k_S/k_N for several moment-spring ratios.

Like the paper's Fig. 9, one column per R_int/R of the rows tagged ``moments``: on top the
mean ν (error bars over seeds) for every k_B/k_N (k_T/k_S = 0, filled markers) and every
k_T/k_S (k_B/k_N = 0, open markers, dashed), the model without moment springs in black,
the affine ν_aff (eq. 11; moment springs do not change it, affine rotations being zero)
dotted and eq. 16 as a grey line; below, ν − ν(no moment springs) on the same packings
(seed by seed) and ν_aff − ν(no moment springs). Rows with both ratios non-zero are drawn
as their own series. The limits k_S = 0 and k_N = 0 sit at the ends of the axis (:class:`AlphaAxis`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from micromacro.plotting.common import (
    Output,
    close_to,
    error_name,
    errorbar,
    save_figure,
    seed_stats,
    select_rows,
)
from micromacro.plotting.style import MARKERS, AlphaAxis, subplots
from micromacro.theory import nu_of_ratio

__all__ = ["moments_figure", "moment_series"]


def moment_series(df: pd.DataFrame) -> list[tuple[float, float]]:
    """The (kb_kn, kt_ks) pairs of the rows, the model without moments first."""
    kb = df["kb_kn"] if "kb_kn" in df else pd.Series(0.0, index=df.index)
    kt = df["kt_ks"] if "kt_ks" in df else pd.Series(0.0, index=df.index)
    pairs = {(float(b), float(t)) for b, t in zip(kb.fillna(0.0), kt.fillna(0.0))}
    return sorted(pairs, key=lambda p: (p != (0.0, 0.0), p[1] > 0, p))


def _label(kb: float, kt: float) -> str:
    if kb == 0 and kt == 0:
        return "no moment springs"
    parts = [f"$k_B/k_N = {kb:g}$" if kb else "", f"$k_T/k_S = {kt:g}$" if kt else ""]
    return ", ".join(p for p in parts if p)


def _rows(d: pd.DataFrame, b: float, t: float) -> pd.DataFrame:
    kb = d["kb_kn"].fillna(0.0) if "kb_kn" in d else pd.Series(0.0, index=d.index)
    kt = d["kt_ks"].fillna(0.0) if "kt_ks" in d else pd.Series(0.0, index=d.index)
    return d[np.isclose(kb, b) & np.isclose(kt, t)]


def _shift(rows: pd.DataFrame, base: pd.DataFrame, col: str) -> pd.DataFrame:
    """``col`` of ``rows`` minus ν of the same packing and k_S/k_N without moment springs."""
    on = ["seed", "N", "ks_kn"]
    m = rows[on + [col]].merge(base[on + ["nu_mean"]], on=on, suffixes=("", "_base"))
    return m.assign(shift=m[col] - m["nu_mean" + ("_base" if col == "nu_mean" else "")])


def _panel(axes: Any, d: pd.DataFrame, ax_a: AlphaAxis, error: str) -> None:
    """One R_int/R: a series per (kb_kn, kt_ks), the affine ν and eq. 16; their shifts."""
    top, low = axes
    base = _rows(d, 0.0, 0.0)
    offset = 1 if len(base) else 0
    for k, (b, t) in enumerate(moment_series(d)):
        rows = _rows(d, b, t)
        color = "k" if (b, t) == (0.0, 0.0) else f"C{k - offset}"
        fmt = MARKERS[k % len(MARKERS)] + ("--" if t and not b else "-")
        kw = {"color": color, "lw": 0.8, "ms": 4, "label": _label(b, t)}
        kw |= {"mfc": "none"} if t else {}
        s = seed_stats(rows, "ks_kn", "nu_mean", error)
        errorbar(top, s, ax_a.x(s["ks_kn"]), fmt, **kw)
        if len(base) and (b, t) != (0.0, 0.0):
            s = seed_stats(_shift(rows, base, "nu_mean"), "ks_kn", "shift", error)
            errorbar(low, s, ax_a.x(s["ks_kn"]), fmt, **kw)
    fin = d[d["ks_kn"] < math.inf]
    aff = seed_stats(fin, "ks_kn", "nu_affine", error)
    top.plot(ax_a.x(aff["ks_kn"]), aff["mean"], ":", color="k", lw=1.2, label="affine")
    if len(base):
        s = seed_stats(
            _shift(base[base["ks_kn"] < math.inf], base, "nu_affine"), "ks_kn", "shift", error
        )
        low.plot(ax_a.x(s["ks_kn"]), s["mean"], ":", color="k", lw=1.2, label="affine")
    dense = ax_a.dense()
    top.plot(dense, nu_of_ratio(dense), "-", color="0.6", lw=0.8, label="eq. (16)")
    low.axhline(0.0, color="0.6", lw=0.5)


def moments_figure(df: pd.DataFrame, study: dict, out: Output, name: str = "moments") -> None:
    """Draw the figure from the rows of sweeps tagged ``moments`` (skipped if none)."""
    d = select_rows(df, study, name)
    if not len(d):
        return out.skip(name, f"no sweep tagged {name}")
    rints = sorted(d["rint_ratio"].unique())
    fig, axs = subplots(2, len(rints), figsize=(3.6 * len(rints), 5.6), sharey="row", squeeze=False)
    ax_a = AlphaAxis(d["ks_kn"].unique())
    for c, r in enumerate(rints):
        sub = d[close_to(d["rint_ratio"], r)]
        n = int(sub["N"].max())
        _panel((axs[0][c], axs[1][c]), sub[sub["N"] == n], ax_a, out.error)
        for ax in (axs[0][c], axs[1][c]):
            ax_a.setup(ax)
            ax.set_xlabel(r"$k_S/k_N$")
        axs[0][c].set_title(f"$R_{{int}}/R = {r:g}$ ($N = {n}$)", fontsize=9)
    axs[0][0].set_ylabel(r"Poisson ratio $\nu$")
    axs[1][0].set_ylabel(r"$\nu - \nu$(no moment springs)")
    axs[0][-1].legend(loc="lower left", fontsize=7)
    fig.suptitle(f"moment springs (mean ± {error_name(out.error)} over seeds)", fontsize=10)
    save_figure(fig, name, out)
