"""The tables of a study, rebuilt from its store.

``results.csv`` and ``results.parquet``: one row per packing × network (with its
``min_area``) × rint_ratio ×
area × link_rule × ks_kn (failures included, with ``status`` and ``error``); the model
axes ``psd``, ``network``, ``area``, ``link_rule`` are columns (records stored before they
existed get their defaults ``none``, ``cutoff``, ``min``, ``paper``, which is what they were computed with), with
the radius statistics ``R_number_mean``, ``R_volume_mean``, ``size_ratio`` and the
relative asymmetry of D_e ``asymmetry`` (non-zero for the force-based ``yade-*`` rules);
``summary.csv``: per (N, psd, network, rint_ratio, area, link_rule, ks_kn, options) the mean, standard deviation and 95 % confidence
half-width over seeds of :data:`SUMMARY_METRICS` (:func:`micromacro.stats.summarize`:
NaN spread with fewer than two seeds); ``failures.csv``: the rows that are not ok.
``E_rel_theory`` and ``nu_minus_theory`` compare with eq. 16-17.
"""

from __future__ import annotations

import os
from pathlib import Path

import pandas as pd

from micromacro import stats
from micromacro.columns import option_columns
from micromacro.studies import axes, store
from micromacro.studies.plan import points
from micromacro.studies.spec import StudySpec
from micromacro.studies.tasks import option_fields
from micromacro.util import atomic_write

__all__ = ["RESULT_COLUMNS", "SUMMARY_METRICS", "build_tables", "summary_table"]

#: columns that results.csv always has (others follow)
RESULT_COLUMNS = [
    "N",
    "seed",
    "psd",
    "packing_fraction",
    "network",
    "min_area",
    "rint_ratio",
    "area",
    "link_rule",
    "ks_kn",
    "kb_kn",
    "kt_ks",
    "E_mean",
    "nu_mean",
    "G_mean",
    "dE_E",
    "dnu_nu",
    "dG_G",
    "Delta_D",
    "dE_E_directions",
    "E_theory",
    "nu_theory",
    "links_per_particle",
    "asymmetry",
    "R_number_mean",
    "R_volume_mean",
    "size_ratio",
]

#: the model axes and the value of records stored without them
MODEL_AXES = {
    "psd": axes.MONO,
    "network": axes.DEFAULT_NETWORK,
    "area": axes.DEFAULT_AREA,
    "link_rule": axes.DEFAULT_LINK_RULE,
}

#: quantities summarised over seeds in summary.csv
SUMMARY_METRICS = [
    "packing_fraction",
    "E_mean",
    "nu_mean",
    "G_mean",
    "dE_E",
    "dnu_nu",
    "dG_G",
    "Delta_D",
    "dE_E_directions",
    "E_iso",
    "nu_iso",
    "K_iso",
    "G_iso",
    "E_affine",
    "nu_affine",
    "E_theory",
    "nu_theory",
    "E_rel_theory",
    "nu_minus_theory",
    "links_per_particle",
    "links_coordination",
    "sum_length",
    "theory_prefactor",
    "asymmetry",
    "R_number_mean",
    "R_volume_mean",
    "size_ratio",
    "time_homogenize_s",
]

_TEXT_COLUMNS = ("status", "error", "sweeps", *MODEL_AXES)
_FAILURE_COLUMNS = (
    "N",
    "seed",
    "psd",
    "network",
    "min_area",
    "rint_ratio",
    "area",
    "link_rule",
    "ks_kn",
    "kb_kn",
    "kt_ks",
    "sweeps",
    "status",
    "error",
    "key",
)
#: the order of the rows
_SORT = [
    "N",
    "psd",
    "seed",
    "network",
    "min_area",
    "rint_ratio",
    "area",
    "link_rule",
    "ks_kn",
    "kb_kn",
    "kt_ks",
]


def _records(store_dir: Path, spec: StudySpec | None) -> list[dict]:
    """Stored records: the study's points (with their sweeps), or every stored result."""
    results = store_dir / "results"
    if spec is None:
        found = (store.read_json(p) for p in sorted(results.glob("*.json")))
        return [r for r in found if r]
    recs = []
    for key, pt in points(spec, store_dir).items():
        rec = store.read_json(results / f"{key}.json")
        if rec is not None:
            rec["sweeps"] = ";".join(pt.sweeps)
            # the options as the spec has them (records stored before packing_fraction_target
            # existed had the requested fraction overwritten by the measured one)
            rec |= option_fields(pt.packing.options, pt.homogenize)
            recs.append(rec)
    return recs


def results_table(recs: list[dict]) -> pd.DataFrame:
    """The results table of stored records: lead columns first, sorted rows."""
    df = pd.DataFrame.from_records(recs)
    if len(df):
        if "traceback" in df:
            df = df.drop(columns=["traceback"])
        df["ks_kn"] = df["ks_kn"].map(store.as_ks_kn)
        numeric = axes.MOMENT_AXES | {"min_area": axes.DEFAULT_MIN_AREA}
        for col, default in (MODEL_AXES | numeric).items():
            df[col] = df[col].fillna(default) if col in df else default
        if "E_mean" in df and "E_theory" in df:
            df["E_rel_theory"] = df["E_mean"] / df["E_theory"] - 1.0
            df["nu_minus_theory"] = df["nu_mean"] - df["nu_theory"]
        extra = ["sweeps", "status", "error", "units", "kn", "ks"]
        lead = [c for c in RESULT_COLUMNS + extra if c in df]
        df = df[lead + sorted(c for c in df.columns if c not in lead)]
        df = df.sort_values(_SORT, kind="stable")
        df = df.reset_index(drop=True)
    for c in RESULT_COLUMNS + list(_TEXT_COLUMNS):
        if c not in df:
            df[c] = pd.Series(dtype=object if c in _TEXT_COLUMNS else float)
    return df


def build_tables(out_dir: str | os.PathLike, spec: StudySpec | None = None) -> pd.DataFrame:
    """(Re)write results.csv/.parquet, summary.csv and failures.csv from the store.

    Parameters
    ----------
    out_dir : str or os.PathLike
        A study output folder (its ``store/results``).
    spec : StudySpec, optional
        Include only the study's points (the store may hold more); default: every
        stored result.

    Returns
    -------
    pandas.DataFrame
        The results table (one row per packing × rint_ratio × ks_kn, failures with their
        ``status`` and ``error``), as written to ``results.csv``.

    See Also
    --------
    micromacro.run_study : writes the same tables at the end of a run.

    Examples
    --------
    >>> import os, tempfile
    >>> import micromacro as mm
    >>> from micromacro.studies import build_tables
    >>> folder = tempfile.mkdtemp()
    >>> path = os.path.join(folder, "tiny.toml")
    >>> with open(path, "w") as f:
    ...     _ = f.write('[study]\\nname = "tiny"\\n[[sweep]]\\nname = "ks"\\nN = [30]\\n'
    ...                 'seeds = 1\\nrint_ratio = [1.2]\\nks_kn = [0.1]\\n')
    >>> _ = mm.run_study(path, os.path.join(folder, "out"), scheduler="synchronous", quiet=True)
    >>> os.remove(os.path.join(folder, "out", "summary.csv"))
    >>> table = build_tables(os.path.join(folder, "out"), mm.load_study(path))
    >>> table[["N", "ks_kn", "status"]]
        N  ks_kn status
    0  30    0.1     ok
    >>> os.path.exists(os.path.join(folder, "out", "summary.csv"))
    True
    """
    out = Path(out_dir)
    df = results_table(_records(out / "store", spec))
    _write_csv(df, out / "results.csv")
    with atomic_write(out / "results.parquet", "wb") as fh:
        df.to_parquet(fh, index=False)
    _write_csv(summary_table(df), out / "summary.csv")
    fail_cols = [c for c in _FAILURE_COLUMNS if c in df]
    _write_csv(df.loc[df["status"] != "ok", fail_cols], out / "failures.csv")
    return df


def _write_csv(df: pd.DataFrame, path: Path) -> None:
    with atomic_write(path, "w", newline="") as fh:
        df.to_csv(fh, index=False)


def _group_columns(df: pd.DataFrame) -> list[str]:
    """N, the model axes, rint_ratio, ks_kn, the option columns and the units: one summary
    row each."""
    options = option_columns(df.columns)
    lead = ["N", "psd", "network", "min_area", "rint_ratio", "area", "link_rule", "ks_kn"]
    lead += ["kb_kn", "kt_ks"]
    return [c for c in lead + options + ["units"] if c in df]


def _summary_row(keys: tuple, gcols: list[str], grp: pd.DataFrame) -> dict:
    ok = grp[grp["status"] == "ok"]
    row = dict(zip(gcols, keys))
    sweeps = set(";".join(grp["sweeps"].fillna("").astype(str)).split(";")) - {""}
    row["sweeps"] = ";".join(sorted(sweeps))
    row["n_seeds"] = int(len(ok))
    row["n_failed"] = int(len(grp) - len(ok))
    row["failed_seeds"] = " ".join(str(int(s)) for s in grp.loc[grp["status"] != "ok", "seed"])
    for m in SUMMARY_METRICS:
        if m in ok:
            s = stats.summarize(ok[m].to_numpy(float))
            row[m], row[f"{m}_std"], row[f"{m}_ci95"] = s.mean, s.std, s.ci95
    return row


def summary_table(df: pd.DataFrame) -> pd.DataFrame:
    """Means, standard deviations and 95 % confidence half-widths (Student t) over seeds."""
    if not len(df):
        return pd.DataFrame(columns=["N", "rint_ratio", "ks_kn", "n_seeds", "n_failed"])
    gcols = _group_columns(df)
    g = df.copy()
    for c in gcols:
        if not pd.api.types.is_numeric_dtype(g[c]):  # numbers keep NaN (dropna=False)
            g[c] = g[c].fillna("")  # options absent in some sweeps; no rint_ratio: NaN
    rows = [
        _summary_row(keys if isinstance(keys, tuple) else (keys,), gcols, grp)
        for keys, grp in g.groupby(gcols, sort=True, dropna=False)
    ]
    return pd.DataFrame(rows)
