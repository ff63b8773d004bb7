"""What the study figures share (:mod:`micromacro.plotting.study`, the paper's figures,
and :mod:`micromacro.plotting.moments`): where a ``plot_study`` call writes
(:class:`Output`), the rows a figure draws (:func:`select_rows`), means and error bars
over seeds (:func:`seed_stats`, :func:`errorbar`) and the saving of a figure with its
manifest entry (:func:`save_figure`). Both figure modules import it; it imports neither.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from micromacro.plotting.style import save
from micromacro.stats import summarize

__all__ = [
    "Output",
    "select_rows",
    "seed_stats",
    "close_to",
    "panels",
    "save_figure",
    "error_name",
    "errorbar",
]


@dataclass
class Output:
    """Where and how one ``plot_study`` call writes (no module-level state)."""

    figdir: Path
    formats: tuple[str, ...]
    dpi: int
    error: str
    manifest: dict = field(default_factory=dict)
    #: the model's folder below ``figures`` ("" for a study of one model)
    model: str = ""
    #: the model as a figure title line ("" for a study of one model)
    title: str = ""

    @property
    def folder(self) -> Path:
        return self.figdir / self.model if self.model else self.figdir

    def entry(self, name: str) -> str:
        return f"{self.model}/{name}" if self.model else name

    def skip(self, name: str, why: str) -> None:
        """Record a figure that was not drawn, and why."""
        self.manifest[self.entry(name)] = {"files": [], "panels": {}, "skipped": why}


def select_rows(df: pd.DataFrame, study: dict, fig: str) -> pd.DataFrame:
    sweeps = study.get("sweeps")
    if not sweeps or "sweeps" not in df:
        return df
    names = {s["name"] for s in sweeps if fig in s.get("figures", [])}
    if not names:
        return df.iloc[0:0]
    tagged = (
        df["sweeps"].astype(str).str.split(";").map(lambda tags: bool(names.intersection(tags)))
    )
    return df[tagged]


def seed_stats(df: pd.DataFrame, by: str, col: str, error: str) -> pd.DataFrame:
    """Mean, error bar (std or ci95; NaN, i.e. no bar, for one seed) and count per ``by``."""
    rows = []
    for key, values in df.groupby(by, sort=True)[col]:
        s = summarize(values.to_numpy(float))
        rows.append(
            {by: key, "mean": s.mean, "err": s.ci95 if error == "ci95" else s.std, "n": s.n}
        )
    return pd.DataFrame(rows, columns=[by, "mean", "err", "n"])


def close_to(a: Any, b: float) -> np.ndarray:
    return np.isclose(np.asarray(a, float), b, rtol=1e-9, atol=1e-12)


def _count_finite(y: Any) -> int:
    return int(np.count_nonzero(np.isfinite(np.asarray(y, float))))


def panels(fig: Any) -> dict:
    """Per axes (by y label): the number of finite points of each labelled series."""
    from matplotlib.container import ErrorbarContainer

    panels = {}
    for k, ax in enumerate(fig.axes):
        series = {}
        for c in ax.containers:
            lab = c.get_label()
            if isinstance(c, ErrorbarContainer) and lab and not lab.startswith("_"):
                series[lab] = _count_finite(c.lines[0].get_ydata())
        for line in ax.get_lines():
            lab = line.get_label()
            if lab and not lab.startswith("_") and lab not in series:
                series[lab] = _count_finite(line.get_ydata())
        panels[ax.get_ylabel() or f"axes{k}"] = series
    return panels


def save_figure(fig: Any, name: str, out: Output) -> None:
    """Write ``name`` in every format and record its panels in the manifest."""
    if out.title:  # a study of several models: which one, in every figure
        own = fig.get_suptitle()
        fig.suptitle(f"{out.title}\n{own}" if own else out.title, fontsize=10)
    drawn = panels(fig)
    out.folder.mkdir(parents=True, exist_ok=True)
    files = save(fig, out.folder / name, out.formats, out.dpi)
    out.manifest[out.entry(name)] = {"files": files, "panels": drawn, "title": fig.get_suptitle()}


def error_name(error: str) -> str:
    return "95 % CI" if error == "ci95" else "s.d."


def errorbar(ax: Any, s: pd.DataFrame, x: Any, fmt: str, **kw: Any) -> None:
    ax.errorbar(x, s["mean"], yerr=s["err"], fmt=fmt, **kw)
