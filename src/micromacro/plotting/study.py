"""The paper's figures from a study's output folder (matplotlib, Agg renderer).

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
* ``moments``  ν vs k_S/k_N per R_int/R for every moment-spring ratio k_B/k_N, k_T/k_S
  (issue 18; :mod:`micromacro.plotting.moments`)

Which rows feed which figure is decided by the sweeps' ``figures`` lists in study.json.
A study of several models (columns ``psd``, ``area``, ``link_rule``) gets one set of
figures per model, in ``figures/<psd>_<area>_<link_rule>/`` (``uniform0.3_min_paper``,
``sieve-sand_min_yade-cpm`` for ``sieve:sand.csv``; manifest names prefixed so), each
figure titled with its model: the means over seeds never mix two models. Moment-spring ratios (columns ``kb_kn``,
``kt_ks``) that vary split the paper's figures the same way (folder names get them only
then), while the ``moments`` figure compares them within one model.
Error bars are one standard deviation over seeds (``error="ci95"`` for 95 % confidence
half-widths), from :func:`micromacro.stats.summarize`; a point of a single seed has no
spread and so no bar. ``figures/figures.json`` lists, for every figure, panel and series,
the number of plotted points (read back from the drawn artists), and its title.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from micromacro.columns import option_columns, option_of_column
from micromacro.conventions import parse_ks_kn
from micromacro.errors import InputError
from micromacro.plotting.common import (
    Output,
    close_to,
    error_name,
    errorbar,
    save_figure,
    seed_stats,
    select_rows,
)
from micromacro.plotting.moments import moments_figure
from micromacro.plotting.style import MARKERS, AlphaAxis, style, subplots
from micromacro.theory import nu_of_ratio, shape_of_ratio
from micromacro.util import atomic_write

__all__ = ["plot_study", "FIG_RINT"]

#: R_int/R of the paper's Figs. 5–8
FIG_RINT = {"fig5": 1.05, "fig6": 1.3, "fig7": 1.6, "fig8": 5.0}
#: R_int/R of Fig. 3
FIG3_RINT = 1.6


#: the model columns of a study table (:mod:`micromacro.studies.axes`)
MODEL_COLUMNS = ("psd", "area", "link_rule")
#: the moment-spring columns (they split the paper's figures only where they vary)
MOMENT_COLUMNS = ("kb_kn", "kt_ks")


def _models(df: pd.DataFrame, moments: bool = True) -> list[tuple[str, str, pd.DataFrame]]:
    """(folder name, title, rows) per model; one unnamed group when the study has one model.
    ``moments``: the varying moment-spring columns count as model columns too; the
    ``network`` column (issue 25) counts where it varies."""
    varying = [c for c in MOMENT_COLUMNS if moments and c in df and df[c].nunique() > 1]
    network = ["network"] if "network" in df and df["network"].nunique() > 1 else []
    # packing/homogenize options that differ between sweeps (e.g. two packing fractions);
    # a sweep without the option has NaN there, its own group ("default")
    model = [c for c in MODEL_COLUMNS if c in df] + network + varying
    cells = {
        c: df[c].map(lambda v: "default" if pd.isna(v) else str(v))
        for c in model + option_columns(df.columns)
    }
    cols = model + [c for c in option_columns(df.columns) if cells[c].nunique() > 1]
    if not cols or len(pd.DataFrame({c: cells[c] for c in cols}).drop_duplicates()) <= 1:
        return [("", "", df)]
    out = []
    for keys, rows in df.groupby([cells[c] for c in cols], sort=True):
        values = {c: str(k) for c, k in zip(cols, keys if isinstance(keys, tuple) else (keys,))}
        out.append((_model_folder(values), _model_title(values), rows))
    return out


def _model_folder(values: dict[str, str]) -> str:
    """A readable folder name: ``uniform0.3_min_paper``, ``sieve-sand_min_yade-cpm``
    (a sieve file by its stem), ``none_min_paper_kb10`` (moment ratios only if they vary)."""
    parts = []
    for col, v in values.items():
        if col == "psd":
            kind, _, arg = v.partition(":")
            v = f"sieve-{Path(arg).stem}" if kind == "sieve" else kind + arg.replace(",", "-")
        elif col in MOMENT_COLUMNS:
            v = ("kb" if col == "kb_kn" else "kt") + f"{float(v):g}"
        elif col not in MODEL_COLUMNS and col != "network":  # an option column
            v = f"{option_of_column(col)[1]}{'-' if v == 'default' else ''}{v}"
        parts.append("".join(ch if ch.isalnum() or ch in ".-" else "-" for ch in v))
    return "_".join(parts)


def _model_title(values: dict[str, str]) -> str:
    """The model as a title line: ``psd uniform:0.3, area min, link rule paper``."""
    names = {"psd": "psd", "area": "area", "link_rule": "link rule", "network": "network"}
    parts = []
    for col, v in values.items():
        if col in MOMENT_COLUMNS:
            ratio = "$k_B/k_N$" if col == "kb_kn" else "$k_T/k_S$"
            parts.append(f"{ratio} = {float(v):g}")
        elif col not in names:  # an option column
            parts.append(f"{option_of_column(col)[1]} {v}")
        else:
            parts.append("equal spheres" if col == "psd" and v == "none" else f"{names[col]} {v}")
    return ", ".join(parts)


def _check_dpi(dpi: object) -> int:
    """``dpi`` as a positive integer (a whole float is accepted), else :class:`InputError`."""
    message = f"dpi must be a positive integer, got {dpi!r}"
    if isinstance(dpi, bool) or not isinstance(dpi, (int, float, np.integer, np.floating)):
        raise InputError(message)
    value = float(dpi)
    if not (math.isfinite(value) and value.is_integer() and value >= 1):
        raise InputError(message)
    return int(value)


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
        try:
            df["ks_kn"] = df["ks_kn"].map(parse_ks_kn)
        except ValueError as err:
            raise InputError(f"{out}: column ks_kn: {err}") from err
    if "status" in df:
        df = df[df["status"] == "ok"]
    return df.copy(), study


def _seeds(n: int) -> str:
    return f"{n} seed" if n == 1 else f"{n} seeds"


def _fmt_alpha(a: float) -> str:
    if a == 0:
        return "0"
    if a == math.inf:
        return r"\infty"
    return f"{a:g}"


def _facet_network(d: pd.DataFrame) -> str | None:
    """The tessellation network of rows without R_int (``voronoi``, ``laguerre``), or None."""
    if "network" in d and len(d) and d["rint_ratio"].isna().all():
        return str(d["network"].iloc[0])
    return None


def _by_rint(d: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    """(label, rows) per R_int/R; one series for a tessellation network (no R_int)."""
    facet = _facet_network(d)
    if facet is not None:
        return [(f"{facet} network", d)]
    rints = sorted(d["rint_ratio"].dropna().unique())
    return [(f"$R_{{int}}/R = {r:g}$", d[close_to(d["rint_ratio"], r)]) for r in rints]


def _fig2(df: pd.DataFrame, study: dict, out: Output) -> None:
    d = select_rows(df, study, "fig2")
    if not len(d):
        return out.skip("fig2", "no sweep tagged fig2")
    packs = (
        d.drop_duplicates("packing_key") if "packing_key" in d else d.drop_duplicates(["N", "seed"])
    )
    s = seed_stats(packs, "N", "packing_fraction", out.error)
    fig, ax = subplots(figsize=(3.5, 2.6))
    label = f"jammed packings (mean ± {error_name(out.error)}, {_seeds(int(s['n'].max()))})"
    errorbar(ax, s, s["N"], "o-", ms=4, lw=0.8, label=label)
    ax.axhline(0.64, color="0.35", ls="--", lw=0.8, label="random close packing 0.64")
    ax.axhline(0.625, color="0.35", ls=":", lw=0.8, label="paper, large $N$: 0.625")
    ax.set_xscale("log")
    ax.set_xlabel("number of particles $N$")
    ax.set_ylabel(r"packing fraction $4\pi N R^3/3C^3$")
    ax.legend(loc="upper right")
    save_figure(fig, "fig2", out)


def _fig3(df: pd.DataFrame, study: dict, out: Output) -> None:
    d = select_rows(df, study, "fig3")
    if not len(d):
        return out.skip("fig3", "no sweep tagged fig3")
    facet = _facet_network(d)
    rints = sorted(d["rint_ratio"].dropna().unique())
    r0 = FIG3_RINT if any(close_to(rints, FIG3_RINT)) or not rints else rints[0]
    d3 = d if facet else d[close_to(d["rint_ratio"], r0)]
    at = f"of the {facet} network" if facet else f"at $R_{{int}}/R = {r0:g}$"
    measures = [
        ("dE_E", r"$\Delta E/E$"),
        ("dnu_nu", r"$\Delta\nu/\nu$"),
        ("dG_G", r"$\Delta G/G$"),
        ("Delta_D", r"$\Delta/D$"),
    ]
    fig, axes = subplots(2, 2, figsize=(7.0, 5.0), sharex=True)
    for ax, (col, lab) in zip(axes.flat, measures):
        # k_S/k_N = inf (k_N = 0) is left out: nu = -1 and E = 0 exactly there
        for k, a in enumerate(a for a in sorted(d3["ks_kn"].unique()) if a < math.inf):
            sub = d3[close_to(d3["ks_kn"], a)]
            sub = sub[np.isfinite(sub[col].astype(float))]
            if not len(sub):
                continue
            s = seed_stats(sub, "N", col, out.error)
            fmt = MARKERS[k % len(MARKERS)] + "-"
            errorbar(ax, s, s["N"], fmt, lw=0.8, label=f"$k_S/k_N = {_fmt_alpha(a)}$")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylabel(lab)
    for ax in axes[-1]:
        ax.set_xlabel("number of particles $N$")
    axes.flat[0].legend(loc="best", ncol=1)
    fig.suptitle(
        f"Relative anisotropy (eq. 26–29) {at} (mean ± {error_name(out.error)} over seeds)",
        fontsize=10,
    )
    save_figure(fig, "fig3", out)
    _fig3b(d, out)


def _fig3b(d: pd.DataFrame, out: Output) -> None:
    """ΔE/E vs N for every R_int/R (convergence is faster at larger R_int/R)."""
    finite = [a for a in sorted(d["ks_kn"].unique()) if 0 < a < math.inf]
    if not finite:
        return
    a0 = min(finite, key=lambda a: abs(math.log(a / 0.2)))
    fig, ax = subplots(figsize=(3.5, 2.8))
    for k, (label, rows) in enumerate(_by_rint(d)):
        sub = rows[close_to(rows["ks_kn"], a0)]
        sub = sub[np.isfinite(sub["dE_E"].astype(float))]
        if not len(sub):
            continue
        s = seed_stats(sub, "N", "dE_E", out.error)
        fmt = MARKERS[k % len(MARKERS)] + "-"
        errorbar(ax, s, s["N"], fmt, lw=0.8, label=label)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("number of particles $N$")
    ax.set_ylabel(r"$\Delta E/E$")
    ax.set_title(f"$k_S/k_N = {a0:g}$", fontsize=9)
    ax.legend(loc="best")
    save_figure(fig, "fig3b", out)


def _prefactor(sub: pd.DataFrame, fin: pd.DataFrame) -> float:
    """Mean A·ΣL/(3V) of the packings (from theory_prefactor, else E_theory / eq. 17 shape)."""
    if "theory_prefactor" in sub:
        return float(sub.drop_duplicates("packing_key")["theory_prefactor"].mean())
    return float(np.nanmean(fin["E_theory"] / shape_of_ratio(fin["ks_kn"].to_numpy(float))))


def _theory_limits(ax: Any, ax_a: AlphaAxis) -> None:
    """Eq. (16) at the limits 0 and ∞ of the axis, as short bars."""
    lim = [x for x, ok in ((0.0, ax_a.has0), (math.inf, ax_a.hasinf)) if ok]
    if lim:
        ax.plot(
            ax_a.x(lim), nu_of_ratio(lim), "_", ms=12, mew=1.4, color="k", label="_theory_limits"
        )


def _series_ks(
    axes: tuple[Any, Any], ax_a: AlphaAxis, sub: pd.DataFrame, k: int, many: bool, error: str
) -> None:
    """One N of figs. 5–8: numerical E/k_N and ν with error bars, eq. (17) for E."""
    axE, axn = axes
    n = sub["N"].iloc[0]
    nseed = _seeds(sub["seed"].nunique())
    lab = f"numerical, $N = {n}$ ({nseed})" if many else f"numerical ($N = {n}$, {nseed})"
    m, color = MARKERS[k % len(MARKERS)], f"C{k}"
    fin = sub[sub["ks_kn"] < math.inf]
    sE = seed_stats(fin, "ks_kn", "E_mean", error)
    errorbar(axE, sE, ax_a.x(sE["ks_kn"]), m, color=color, mfc="none", label=lab)
    sn = seed_stats(sub, "ks_kn", "nu_mean", error)
    errorbar(axn, sn, ax_a.x(sn["ks_kn"]), m, color=color, mfc="none", label=lab)
    # theory E: eq. (17) with the mean A·ΣL/(3V) of these packings at this R_int
    pref = _prefactor(sub, fin)
    line = color if many else "k"
    tl = f"theory, eq. (17), $N = {n}$" if many else "theory, eq. (17)"
    dense = ax_a.dense()
    axE.plot(dense, pref * shape_of_ratio(dense), "-", color=line, lw=1.0, label=tl)
    if ax_a.has0:
        E0 = pref * shape_of_ratio(0.0)
        axE.plot([ax_a.x0], [E0], "_", ms=12, mew=1.4, color=line, label="_theory0")


def _fig_ks(df: pd.DataFrame, study: dict, out: Output, name: str, r: float | None) -> None:
    """Figs. 5–8 at R_int/R = ``r``; ``r`` None: ``fig_ks`` of a tessellation network (the
    rows of the sweeps tagged with any of figs. 5–8)."""
    if r is None:
        d = pd.concat([select_rows(df, study, f) for f in FIG_RINT])
        d = d.drop_duplicates("key") if "key" in d else d.drop_duplicates()
    else:
        d = select_rows(df, study, name)
        d = d[close_to(d["rint_ratio"], r)] if len(d) else d
    if not len(d):
        where = f"at rint_ratio {r:g} " if r is not None else ""
        return out.skip(name, f"no data {where}in a sweep tagged {name}")
    ax_a = AlphaAxis(d["ks_kn"].unique())
    fig, (axE, axn) = subplots(2, 1, figsize=(3.5, 4.6), sharex=False)
    Ns = sorted(d["N"].unique())
    for k, n in enumerate(Ns):
        _series_ks((axE, axn), ax_a, d[d["N"] == n], k, len(Ns) > 1, out.error)
    dense = ax_a.dense()
    axn.plot(dense, nu_of_ratio(dense), "-", color="k", lw=1.0, label="theory, eq. (16)")
    _theory_limits(axn, ax_a)
    ax_a.setup(axE, show_inf=False)
    ax_a.setup(axn, show_inf=True)
    axE.set_ylabel(r"$E/k_N$")
    axn.set_ylabel(r"Poisson ratio $\nu$")
    for ax in (axE, axn):
        ax.set_xlabel(r"$k_S/k_N$")
    axn.axhline(0.25, color="0.6", lw=0.5, ls=":")
    axE.legend(loc="upper left")
    axn.legend(loc="lower left")
    at = f"$R_{{int}}/R = {r:g}$" if r is not None else f"the {_facet_network(d)} network"
    fig.suptitle(f"{at} (mean ± {error_name(out.error)} over seeds)", fontsize=10)
    save_figure(fig, name, out)


def _fig9(df: pd.DataFrame, study: dict, out: Output) -> None:
    d = select_rows(df, study, "fig9")
    if not len(d):
        return out.skip("fig9", "no sweep tagged fig9")
    ax_a = AlphaAxis(d["ks_kn"].unique())
    fig, ax = subplots(figsize=(3.5, 3.0))
    for k, (at, sub) in enumerate(_by_rint(d)):
        n = int(sub["N"].max())  # the largest cell at this R_int
        s = seed_stats(sub[sub["N"] == n], "ks_kn", "nu_mean", out.error)
        fmt, color = MARKERS[k % len(MARKERS)], f"C{k}"
        label = f"{at} ($N = {n}$)"
        errorbar(ax, s, ax_a.x(s["ks_kn"]), fmt, color=color, mfc="none", label=label)
        fin = s[(s["ks_kn"] > 0) & (s["ks_kn"] < math.inf)]
        ax.plot(fin["ks_kn"], fin["mean"], "-", color=color, lw=0.6, label="_line")
    dense = ax_a.dense()
    ax.plot(dense, nu_of_ratio(dense), "-", color="k", lw=1.0, label="theory, eq. (16)")
    _theory_limits(ax, ax_a)
    ax_a.setup(ax)
    ax.set_xlabel(r"$k_S/k_N$")
    ax.set_ylabel(r"Poisson ratio $\nu$")
    ax.legend(loc="lower left")
    save_figure(fig, "fig9", out)


def _figures(df: pd.DataFrame, study: dict, out: Output) -> None:
    """Every figure of one model's rows."""
    _fig2(df, study, out)
    _fig3(df, study, out)
    facet = _facet_network(df)
    for name, r in FIG_RINT.items():
        if facet is None:
            _fig_ks(df, study, out, name, r)
        else:
            out.skip(name, f"the {facet} network has no R_int: see fig_ks")
    if facet is not None:  # E/k_N and nu against k_S/k_N of the lattice model
        _fig_ks(df, study, out, "fig_ks", None)
    _fig9(df, study, out)


def _moment_figures(df: pd.DataFrame, study: dict, out: Output) -> None:
    """The ``moments`` figure per model (psd, area, link_rule), if a sweep is tagged so."""
    tagged = any("moments" in s.get("figures", []) for s in study.get("sweeps", []))
    for model, title, rows in _models(df, moments=False) if len(df) and tagged else []:
        out.model, out.title = model, title
        moments_figure(rows, study, out)


def plot_study(
    out_dir: str | os.PathLike,
    formats: tuple[str, ...] | list[str] = ("png", "pdf"),
    error: str = "std",
    dpi: int = 300,
    reuse: bool = False,
) -> dict:
    """Write the paper's figures into ``out_dir/figures``; return the manifest.

    Parameters
    ----------
    out_dir : path
        A study's output folder (``results.parquet`` or ``results.csv``, ``study.json``).
    formats : sequence of str
        File formats (``png``, ``pdf``, ``svg``).
    error : {"std", "ci95"}
        Error bars: standard deviation over seeds, or the 95 % t-interval of the mean.
    dpi : int
        Resolution of PNG files (a positive integer); applies to this call only.
    reuse : bool
        Keep the figures of an earlier call when its tables, study, options and plotting
        code were the same (``figures/inputs.sha256``; what ``micromacro study`` does on a
        rerun that computed nothing new); default: always draw.

    Returns
    -------
    dict
        Each figure name to its files and, per panel (y label), the number of points of
        every plotted series; also written as ``figures.json``.

    Raises
    ------
    InputError
        No such folder, no results in it, a bad ``error`` or ``dpi``.

    Examples
    --------
    A k_S/k_N sweep at R_int/R = 1.2 makes Fig. 9 (the paper's figures at other R_int/R
    are skipped, with the reason):

    >>> import os, tempfile
    >>> import micromacro as mm
    >>> folder = tempfile.mkdtemp()
    >>> path = os.path.join(folder, "ks.toml")
    >>> with open(path, "w") as f:
    ...     _ = f.write('[study]\\nname = "ks"\\n[[sweep]]\\nname = "ks"\\nN = [30]\\n'
    ...                 'seeds = 1\\nrint_ratio = [1.2]\\nks_kn = [0.1, 0.3, 1.0]\\n')
    >>> _ = mm.run_study(path, os.path.join(folder, "out"), scheduler="synchronous", quiet=True)
    >>> from micromacro.plotting import plot_study
    >>> manifest = plot_study(os.path.join(folder, "out"), formats=["png"], dpi=30)
    >>> [os.path.basename(f) for f in manifest["fig9"]["files"]], manifest["fig5"]["skipped"]
    (['fig9.png'], 'no data at rint_ratio 1.05 in a sweep tagged fig5')
    """
    if error not in ("std", "ci95"):
        raise InputError(f"error must be 'std' or 'ci95', got {error!r}")
    dpi = _check_dpi(dpi)
    root = Path(out_dir)
    if not root.is_dir():
        raise InputError(f"{root}: no such study output folder")
    key = _inputs_key(root, tuple(formats), error, dpi)
    stamp = root / "figures" / "inputs.sha256"
    if reuse and stamp.exists() and stamp.read_text() == key:
        manifest = json.loads((root / "figures" / "figures.json").read_text())
        if all(Path(f).exists() for v in manifest.values() for f in v.get("files", ())):
            return manifest
    df, study = _load(root)
    out = Output(root / "figures", tuple(formats), dpi, error)
    out.figdir.mkdir(parents=True, exist_ok=True)
    stamp.unlink(missing_ok=True)
    with style():
        if not len(df):
            for name in ("fig2", "fig3", *FIG_RINT, "fig9"):
                out.skip(name, "no successful results")
        for model, title, rows in _models(df) if len(df) else []:
            out.model, out.title = model, title
            _figures(rows, study, out)
        _moment_figures(df, study, out)
    with atomic_write(out.figdir / "figures.json", "w") as fh:
        json.dump(out.manifest, fh, indent=1)
    with atomic_write(stamp, "w") as fh:
        fh.write(key)
    return out.manifest


def _inputs_key(root: Path, formats: tuple[str, ...], error: str, dpi: int) -> str:
    """SHA-256 of what the figures are drawn from: the tables, study.json, the options and
    the plotting code (this package and the modules it draws with)."""
    pkg = Path(__file__).resolve().parents[1]
    h = hashlib.sha256(repr((formats, error, dpi)).encode())
    for src in sorted(pkg.joinpath("plotting").glob("*.py")) + [
        pkg / name for name in ("conventions.py", "stats.py", "theory.py")
    ]:
        h.update(src.read_bytes())
    for name in ("results.parquet", "results.csv", "study.json"):
        path = root / name
        h.update(name.encode() + (path.read_bytes() if path.exists() else b"-"))
    return h.hexdigest()
