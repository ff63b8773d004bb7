"""Reading a study's ``results.csv`` as the source of stored relations ν(α), E/k_N(α).

A R_int/R is usable when its packings have a k_S/k_N sweep: at least
:data:`~micromacro.calibration.options.MIN_STUDY_POINTS` finite α per packing, two of
them > 0. The relation is not interpolated between R_int/R values. Only the rows of the
model asked for are used (columns ``psd``, ``network``, ``area``, ``link_rule`` and
``min_area``; a table without them is of equal spheres, ``cutoff``, ``min``, ``paper``,
0). A tessellation network (``voronoi``, ``laguerre``, issue 25) has no R_int/R: its
rows (``rint_ratio`` empty) make one relation per packing.
"""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from micromacro.calibration.options import MIN_STUDY_POINTS, CalibrationWarning, model_label
from micromacro.calibration.relations import StudyRelation
from micromacro.columns import option_columns, option_of_column
from micromacro.conventions import parse_ks_kn
from micromacro.errors import InputError
from micromacro.theory import shape_of_ratio

__all__ = [
    "read_study",
    "prefactor_rows",
    "study_relations",
    "select_model",
    "study_packing_options",
]

#: columns a study table must have
NEED = ("N", "seed", "rint_ratio", "ks_kn", "E_mean", "nu_mean")
#: the model columns and the value of a table without them
MODEL_DEFAULTS = {"psd": "none", "area": "min", "link_rule": "paper", "network": "cutoff"}
#: the numeric model columns (moment ratios, the facets' min_area) and their defaults
NUMERIC_DEFAULTS = {"kb_kn": 0.0, "kt_ks": 0.0, "min_area": 0.0}


def select_model(df: Any, csv: Path, model: dict | None) -> Any:
    """The rows of ``df`` computed with the model ``{"psd", "network", "area",
    "link_rule"}`` (psd None: equal spheres) and its numeric entries (:func:`_select_numbers`);
    an error listing the models the study has if none is."""
    want = {k: (model or {}).get(k) or v for k, v in MODEL_DEFAULTS.items()}
    cols = {k: (df[k].astype(str) if k in df else None) for k in MODEL_DEFAULTS}
    mask = np.ones(len(df), bool)
    for k, col in cols.items():
        mask &= (col == want[k]).to_numpy() if col is not None else want[k] == MODEL_DEFAULTS[k]
    if not mask.any():
        have = sorted(
            {
                tuple(str(row.get(k, MODEL_DEFAULTS[k])) for k in MODEL_DEFAULTS)
                for row in df.to_dict("records")
            }
        )
        listed = "; ".join(
            ", ".join(f"{k}={v}" for k, v in zip(MODEL_DEFAULTS, row)) for row in have
        )
        asked = ", ".join(f"{k}={v}" for k, v in want.items())
        raise InputError(f"{csv}: no results for {asked} (the study has: {listed})")
    return _select_numbers(df[mask], csv, model or {})


def _select_numbers(df: Any, csv: Path, model: dict) -> Any:
    """The rows with the model's moment ratios kb_kn, kt_ks and facets' min_area
    (:data:`NUMERIC_DEFAULTS` where a table has none)."""
    mask = np.ones(len(df), bool)
    want = {k: float(model.get(k) or v) for k, v in NUMERIC_DEFAULTS.items()}
    for k, v in want.items():
        have = df[k].fillna(NUMERIC_DEFAULTS[k]).to_numpy(float) if k in df else np.zeros(len(df))
        mask &= np.isclose(have, v, rtol=1e-12, atol=0.0)
    if not mask.any():
        asked = ", ".join(f"{k}={v:g}" for k, v in want.items())
        raise InputError(
            f"{csv}: no results with {asked} for this model (study keys kb_kn, kt_ks, min_area)"
        )
    return df[mask]


def _ratio_or_nan(value: object) -> float:
    """k_S/k_N of a table cell (any spelling of ∞); NaN for what is not a ratio."""
    try:
        return parse_ks_kn(value)
    except ValueError:
        return math.nan


def read_study(source: str | os.PathLike) -> tuple[Any, Path]:
    """The successful rows of a study's table (a folder or its results.csv) and the CSV path."""
    import pandas as pd

    path = Path(source)
    csv = path / "results.csv" if path.is_dir() else path
    if not csv.exists():
        raise InputError(
            f"{source}: no results.csv (expected the output folder of 'micromacro study')"
        )
    try:
        df = pd.read_csv(csv)
    except Exception as exc:  # noqa: BLE001 - any parse error is a bad input file
        raise InputError(
            f"{csv}: cannot read ({exc.__class__.__name__}: {exc})".splitlines()[0]
        ) from exc
    missing = [c for c in NEED if c not in df]
    if missing:
        raise InputError(f"{csv}: missing column(s) {', '.join(missing)}")
    if "status" in df:
        df = df[df["status"].astype(str) == "ok"]
    df = df.copy()
    df["ks_kn"] = df["ks_kn"].map(_ratio_or_nan).astype(float)
    df = df[
        np.isfinite(df["E_mean"].astype(float))
        & np.isfinite(df["nu_mean"].astype(float))
        & df["ks_kn"].notna()
    ]
    if not len(df):
        raise InputError(f"{csv}: no successful results")
    return df, csv


def prefactor_rows(sub: Any) -> np.ndarray:
    """A·ΣL/(3V) per row: ``theory_prefactor``, or E_theory / shape of eq. (17)."""
    if "theory_prefactor" in sub and sub["theory_prefactor"].notna().all():
        return sub["theory_prefactor"].to_numpy(float)
    if "E_theory" in sub:
        a = sub["ks_kn"].to_numpy(float)
        with np.errstate(invalid="ignore", divide="ignore"):
            # k_N = 0 (α = ∞): E_theory is 0 in units of k_S, no prefactor there
            return np.where(
                np.isfinite(a), sub["E_theory"].to_numpy(float) / shape_of_ratio(a), math.nan
            )
    return np.full(len(sub), math.nan)


def sweep_ok(g: Any) -> bool:
    """Whether one packing's rows make a k_S/k_N sweep that can be interpolated."""
    a = g["ks_kn"].to_numpy(float)
    fin = np.isfinite(a)
    return bool(np.sum(fin) >= MIN_STUDY_POINTS and np.sum(fin & (a > 0)) >= 2)


def _matching_rint(df: Any, csv: Path, rint_ratio: float) -> float:
    """The studied R_int/R equal to ``rint_ratio``, else an error listing the usable ones."""
    rs = np.sort(df["rint_ratio"].astype(float).unique())
    usable = sorted(
        {float(r) for (r, _N, _s), g in df.groupby(["rint_ratio", "N", "seed"]) if sweep_ok(g)}
    )
    if not usable:
        raise InputError(
            f"{csv}: no k_S/k_N sweep (>= {MIN_STUDY_POINTS} finite values, 2 of them > 0, "
            "per packing) to calibrate from"
        )
    listed = ", ".join(f"{r:g}" for r in usable)
    thin = [float(x) for x in rs if not any(math.isclose(x, u, rel_tol=1e-9) for u in usable)]
    if any(math.isclose(x, rint_ratio, rel_tol=1e-9) for x in thin):
        raise InputError(
            f"R_int/R = {rint_ratio:g} is in {csv} but without a k_S/k_N sweep (need >= "
            f"{MIN_STUDY_POINTS} finite values, 2 of them > 0, per packing; usable R_int/R: "
            f"{listed}); drop --from to compute the relation on demand"
        )
    lo, hi = usable[0], usable[-1]
    if not (lo * (1 - 1e-9) <= rint_ratio <= hi * (1 + 1e-9)):
        raise InputError(
            f"R_int/R = {rint_ratio:g} is outside the range studied in {csv} "
            f"({lo:g} … {hi:g}; studied values {listed}); "
            "choose one of them, or drop --from to compute the relation on demand"
        )
    match = [r for r in usable if math.isclose(r, rint_ratio, rel_tol=1e-9)]
    if not match:
        raise InputError(
            f"R_int/R = {rint_ratio:g} was not studied in {csv} (studied values {listed}; the "
            "relation is not interpolated between R_int/R values): choose one of them, or drop "
            "--from to compute it on demand"
        )
    return match[0]


def _tessellation_rows(df: Any, csv: Path, network: str) -> Any:
    """The rows of a tessellation network (selected by :func:`select_model`), if they
    hold a k_S/k_N sweep; else the one-line error."""
    if not any(sweep_ok(g) for _, g in df.groupby(["N", "seed"])):
        raise InputError(
            f"{csv}: the {network} network has no k_S/k_N sweep (>= {MIN_STUDY_POINTS} finite "
            "values, 2 of them > 0, per packing) to calibrate from"
        )
    return df


def _choose_n(sub: Any, rint_ratio: float | None, n: int | None) -> int:
    """``n`` if it has a sweep, else the largest N that has one (with a warning if n was given)."""
    Ns = sorted({int(N_) for (N_, _s), g in sub.groupby(["N", "seed"]) if sweep_ok(g)})
    if n is not None and n in Ns:
        return n
    if n is not None:
        at = "" if rint_ratio is None else f" at R_int/R = {rint_ratio:g}"
        warnings.warn(
            f"N = {n} not in the study{at}; using N = {Ns[-1]} "
            f"(available: {', '.join(map(str, Ns))})",
            CalibrationWarning,
            stacklevel=4,
        )
    return Ns[-1]


def _relation(seed: int, N: int, g: Any) -> StudyRelation:
    """One packing's stored relation (its finite α)."""
    a = g["ks_kn"].to_numpy(float)
    fin = np.isfinite(a)
    pref = prefactor_rows(g)
    pref_mean = float(np.nanmean(pref[fin])) if np.any(np.isfinite(pref[fin])) else math.nan
    phi = float(g["packing_fraction"].iloc[0]) if "packing_fraction" in g else math.nan
    return StudyRelation(
        int(seed),
        N,
        phi,
        a[fin],
        g["nu_mean"].to_numpy(float)[fin],
        g["E_mean"].to_numpy(float)[fin],
        pref_mean,
    )


def study_relations(
    source: str | os.PathLike, rint_ratio: float | None, n: int | None, model: dict | None = None
) -> tuple[list[StudyRelation], str, dict]:
    """The stored relations at ``rint_ratio`` (one per packing) of the ``model``
    (:func:`select_model`; a tessellation ``network``: ``rint_ratio`` None, its rows), the
    CSV path, and ``{"N": the N used, "all_seeds": every seed stored at that N}``."""
    df, csv = read_study(source)
    df = select_model(df, csv, model)
    network = (model or {}).get("network") or "cutoff"
    if rint_ratio is None:
        sub = _tessellation_rows(df, csv, network)
    else:
        r = _matching_rint(df, csv, rint_ratio)
        sub = df[np.isclose(df["rint_ratio"].astype(float), r, rtol=1e-9)]
    N = _choose_n(sub, rint_ratio, n)
    sub = sub[sub["N"].astype(int) == N]
    options = study_packing_options(sub, csv, f"at {model_label(network, rint_ratio)}, N = {N}")
    rels = []
    for seed, g in sub.groupby("seed"):
        g = g.drop_duplicates("ks_kn")
        if sweep_ok(g):
            rels.append(_relation(int(seed), N, g))
    seeds_used = sorted(int(s) for s in sub["seed"].unique())
    return rels, str(csv), {"N": N, "all_seeds": seeds_used, "pack_options": options}


def study_packing_options(sub: Any, csv: Path, where: str) -> dict | None:
    """The ``packing = {…}`` options the rows' packings were made with (None: the
    defaults), from the option columns (:func:`~micromacro.conventions.option_column`);
    an error if the rows mix packings made with different options (e.g. two fractions)."""
    cols = [c for c in option_columns(sub.columns) if option_of_column(c)[0] == "packing"]
    sets: dict[str, dict] = {}
    for row in sub[cols].to_dict("records"):
        opts = {option_of_column(c)[1]: v for c, v in row.items() if not _blank(v)}
        sets[", ".join(f"{k}={v}" for k, v in sorted(opts.items())) or "default"] = opts
    if len(sets) > 1:
        raise InputError(
            f"{csv}: the rows {where} come from packings made with different packing options "
            f"({'; '.join(sorted(sets))}): calibrate from a study of one kind of packing, or "
            "drop --from to compute the relation on demand (--fraction, --aspect)"
        )
    return next(iter(sets.values()), None) or None


def _blank(value: object) -> bool:
    """An empty table cell (an option a sweep left unset)."""
    return value is None or value == "" or (isinstance(value, float) and math.isnan(value))
