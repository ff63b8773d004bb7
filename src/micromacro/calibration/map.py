"""The calibration map: ν and E/k_N vs k_S/k_N for each R_int/R, mean and spread over packings.

A tessellation network (``network="voronoi"`` or ``"laguerre"``, issue 25) has no R_int/R:
its map is one curve, ``rint_ratio`` NaN and its name in the column ``network``.

Computed on demand (:func:`calibration_map`) or read from a stored study
(:func:`calibration_map_from_study`); both summarize the same per-packing table with
:func:`micromacro.stats.summarize` and put eq. (16–17) beside it.
"""

from __future__ import annotations

import math
import os
import sys
import warnings
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from micromacro.calibration.cache import get_packing
from micromacro.calibration.options import (
    DEFAULT_MAP_ALPHAS,
    MIN_STUDY_POINTS,
    MONOTONE_TOL,
    CalibrationWarning,
    calibration_seeds,
    check_model,
    check_n,
)
from micromacro.calibration.relations import ComputedRelation
from micromacro.calibration.study_source import (
    prefactor_rows,
    read_study,
    select_model,
    study_packing_options,
)
from micromacro.conventions import parse_ks_kn
from micromacro.errors import InputError
from micromacro.stats import summarize
from micromacro.theory import nu_of_ratio, shape_of_ratio
from micromacro.util import one_blas_thread, progress_bar

__all__ = ["calibration_map", "calibration_map_from_study", "plot_calibration_map"]

#: quantities summarized per (R_int/R, k_S/k_N)
MAP_COLUMNS = ("nu", "E_kn", "E_ks", "kn_E")


def _record(
    *,
    r: float | None,
    N: int,
    seed: int,
    phi: float,
    a: float,
    nu: float,
    E: float,
    E_in_ks: bool,
    prefactor: float,
    links_per_particle: float,
    dE_E: float,
) -> dict:
    """One per-packing row; ``E`` is in units of k_S when ``E_in_ks`` (k_N = 0), else of k_N."""
    if E_in_ks:
        E_kn, E_ks = math.nan, E
    else:
        E_kn, E_ks = E, (E / a if a > 0 else math.inf)
    return {
        "rint_ratio": math.nan if r is None else r,
        "N": N,
        "seed": seed,
        "packing_fraction": phi,
        "ks_kn": a,
        "nu": nu,
        "E_kn": E_kn,
        "E_ks": E_ks,
        "kn_E": 1.0 / E_kn if E_kn else math.inf,
        "prefactor": prefactor,
        "links_per_particle": links_per_particle,
        "dE_E": dE_E,
    }


def _column_stats(row: dict, col: str, values: np.ndarray) -> None:
    """``col_mean``, ``col_std``, ``col_ci95`` over the finite values; a limit (all ∞) as is."""
    s = summarize(values)
    mean = s.mean if s.n else (float(values[0]) if len(values) else math.nan)
    row[f"{col}_mean"], row[f"{col}_std"], row[f"{col}_ci95"] = mean, s.std, s.ci95


def _summarize_map(raw: Any) -> Any:
    """One row per (rint_ratio, ks_kn) with the statistics and eq. (16–17)."""
    import pandas as pd

    rows = []
    for (r, a), g in raw.groupby(["rint_ratio", "ks_kn"], sort=True, dropna=False):
        row: dict[str, Any] = {
            "rint_ratio": r,
            "ks_kn": a,
            "N": int(g["N"].iloc[0]),
            "n_packings": len(g),
        }
        for col in MAP_COLUMNS:
            _column_stats(row, col, g[col].to_numpy(float))
        same = _same_rint(raw["rint_ratio"], r)
        pv = raw.loc[same, "prefactor"].to_numpy(float) if "prefactor" in raw else np.array([])
        pref = summarize(pv).mean  # mean A·ΣL/3V of the packings at this R_int/R
        row["prefactor"] = pref
        row["nu_theory"] = nu_of_ratio(a)
        row["E_kn_theory"] = pref * shape_of_ratio(a)  # eq. 17; 3·pref as k_S/k_N -> inf
        rows.append(row)
    return pd.DataFrame(rows)


def _same_rint(column: Any, r: float) -> np.ndarray:
    """The rows of R_int/R ``r``; NaN (a tessellation network's) matches NaN."""
    values = column.to_numpy(float)
    return np.isnan(values) if math.isnan(r) else values == r


def _map_rints(rint_ratios: Iterable[float] | None, network: str) -> list[float | None]:
    """The sorted R_int/R of a cutoff map (at least one, each ≥ 1); [None] for a tessellation."""
    from micromacro.core.network import check_rint_ratio

    given = sorted({float(x) for x in rint_ratios or ()})
    if network != "cutoff":
        if given:
            raise InputError(f"the {network} network takes no rint_ratio (links are its facets)")
        return [None]
    if not given:
        raise InputError("give at least one R_int/R")
    return [check_rint_ratio(r) for r in given]


def _map_alphas(alphas: Sequence[float | str] | None) -> list[float]:
    values = DEFAULT_MAP_ALPHAS if alphas is None else alphas
    try:
        out = sorted({parse_ks_kn(a) for a in values})
    except ValueError as err:
        raise InputError(f"alphas: give k_S/k_N values >= 0 (inf allowed): {err}") from err
    if not out:
        raise InputError("alphas: give k_S/k_N values >= 0 (inf allowed)")
    return out


def calibration_map(
    rint_ratios: Iterable[float] | None,
    n: int = 2000,
    seeds: int | Sequence[int] = 5,
    alphas: Sequence[float | str] | None = None,
    *,
    seed0: int = 0,
    cache: str | os.PathLike | bool | None = None,
    pack_options: dict | None = None,
    rtol: float = 1e-7,
    solver: str = "auto",
    progress: bool | None = None,
    return_raw: bool = False,
    psd: str | None = None,
    area: str = "min",
    link_rule: str = "paper",
    network: str = "cutoff",
    min_area: float = 0.0,
) -> Any:
    """The calibration map: ν and E/k_N against k_S/k_N for each R_int/R, over packings.

    Computes, on ``seeds`` packings of ``n`` particles (each packing serves every
    R_int/R; one link network per packing and R_int/R serves every α), ν and E/k_N at
    each α of ``alphas`` (default :data:`DEFAULT_MAP_ALPHAS`: 0, 17 values 10⁻²…10², ∞).
    At α = ∞ (k_N = 0) ν = −1 and E = 0 (the bulk modulus vanishes) in units of k_S
    (column ``E_ks``); E/k_N is not defined there (NaN; it tends to a finite limit,
    3·A·ΣL/3V in eq. 17).

    Parameters
    ----------
    rint_ratios : iterable of float or None
        The R_int/R values (each ≥ 1); None or empty for a tessellation ``network``.
    n : int, optional
        Particles per packing (default 2000).
    seeds : int or sequence of int, optional
        A count of packings (seeds ``seed0``, ``seed0 + 1``, …) or the seeds; default 5.
    alphas : sequence of float or str, optional
        The k_S/k_N values (``"inf"`` allowed); default :data:`DEFAULT_MAP_ALPHAS`.
    seed0 : int, optional
        The first seed of a count.
    cache : folder, None or bool, optional
        The packing cache (:func:`get_packing`).
    pack_options : dict, optional
        Keyword options of :func:`micromacro.pack`.
    rtol : float, optional
        Relative tolerance of the solver (default 1e-7).
    solver : str, optional
        Backend of :func:`micromacro.homogenize` (default ``"auto"``).
    progress : bool, optional
        A progress bar on stderr (default: when stderr is a terminal).
    return_raw : bool, optional
        Also return the per-packing table.
    psd : str, optional
        Grading of the packings (:mod:`micromacro.generate.psd`); None: equal spheres.
    area, link_rule : str, optional
        The cross-section and link rules (:mod:`micromacro.core.rules`); defaults
        ``"min"``, ``"paper"``.
    network : {"cutoff", "voronoi", "laguerre"}, optional
        The link network (default ``"cutoff"``); a tessellation network takes
        no ``rint_ratios`` (None or empty): one curve, ``rint_ratio`` NaN.
    min_area : float, optional
        Facets below this fraction of the mean area are dropped (tessellation
        networks only; default 0: every facet).

    Returns
    -------
    pandas.DataFrame or tuple of two DataFrames
        A row per (rint_ratio, ks_kn): ``N``, ``n_packings``, ``nu_mean/_std/_ci95``,
        ``E_kn_*`` (E/k_N), ``E_ks_*`` (E/k_S), ``kn_E_*`` (k_N/E), ``prefactor`` (mean
        A·ΣL/3V), ``nu_theory``, ``E_kn_theory`` (eq. 16–17), and the model's ``psd``,
        ``area``, ``link_rule``, ``network``, ``min_area`` (as in
        :func:`~micromacro.calibration.calibrate`). With ``return_raw=True``
        ``(summary, raw)``, raw the per-packing table.

    Raises
    ------
    InputError
        No R_int/R or one below 1, ``n`` too small for the largest R_int/R, bad seeds,
        α values or model.

    See Also
    --------
    calibration_map_from_study : the same from a stored study.
    micromacro.plotting.plot_calibration_map : its figure.

    Examples
    --------
    >>> from micromacro.calibration import calibration_map
    >>> table = calibration_map([1.2], n=30, seeds=1, alphas=[0.1, 1.0], cache=False,
    ...                         progress=False)
    >>> table[["rint_ratio", "ks_kn", "nu_mean", "E_kn_mean"]].round(4)
       rint_ratio  ks_kn  nu_mean  E_kn_mean
    0         1.2    0.1   0.2542     0.6882
    1         1.2    1.0   0.0184     1.3957
    """
    model = check_model(psd, area, link_rule, network, min_area)
    rs = _map_rints(rint_ratios, model["network"])
    largest = None if rs == [None] else max(r for r in rs if r is not None)
    n = check_n(n, largest, model["psd"], (pack_options or {}).get("aspect"))
    cal_seeds = calibration_seeds(seeds, seed0)
    al = _map_alphas(alphas)
    show = sys.stderr.isatty() if progress is None else bool(progress)
    total = len(cal_seeds) * len(rs) * len(al)
    recs = []
    with one_blas_thread(), progress_bar(total, f"calibration map N={n}", enabled=show) as bar:
        for s in cal_seeds:
            bar.set_postfix_str(f"seed {s}: packing")
            p = get_packing(n, s, cache, pack_options, model["psd"])
            for r in rs:
                rules = {k: model[k] for k in ("area", "link_rule", "network", "min_area")}
                rel = ComputedRelation(p, r, s, al, rtol, solver, **rules)
                where = model["network"] if r is None else f"R_int/R {r:g}"
                for a in al:
                    bar.set_postfix_str(f"seed {s}, {where}, k_S/k_N {a:g}")
                    recs.append(_computed_record(rel, r, a))
                    bar.update()
    return _finished(recs, model, return_raw)


def _finished(recs: list[dict], model: dict, return_raw: bool) -> Any:
    """The summary (and the per-packing table) of the records, labelled with the model's
    columns psd ("none": equal spheres), area and link_rule; monotonicity checked."""
    import pandas as pd

    label = {"psd": model["psd"] or "none", "area": model["area"]}
    label |= {k: model[k] for k in ("link_rule", "network", "min_area")}
    raw = pd.DataFrame.from_records(recs)
    summary = _summarize_map(raw).assign(**label)
    _check_map_monotone(summary)
    return (summary, raw.assign(**label)) if return_raw else summary


def _computed_record(rel: ComputedRelation, r: float | None, a: float) -> dict:
    """Homogenize at α; at α = ∞ with k_N = 0, k_S = 1 (ν = −1, E in units of k_S)."""
    res = rel.homogenize(0.0, 1.0) if math.isinf(a) else rel.homogenize(1.0, a)
    return _record(
        r=r,
        N=rel.N,
        seed=rel.seed,
        phi=rel.packing_fraction,
        a=a,
        nu=float(res.nu_mean),
        E=float(res.E_mean),
        E_in_ks=math.isinf(a),
        prefactor=rel.prefactor,
        links_per_particle=rel.links_per_particle,
        dE_E=float(res.anisotropy["dE_E"]),
    )


def calibration_map_from_study(
    source: str | os.PathLike,
    rint_ratios: Iterable[float] | None = None,
    n: int | None = None,
    return_raw: bool = False,
    psd: str | None = None,
    area: str = "min",
    link_rule: str = "paper",
    network: str = "cutoff",
    min_area: float = 0.0,
) -> Any:
    """The calibration map of :func:`calibration_map` from a stored study (no computation).

    Uses, for each R_int/R with a k_S/k_N sweep (or those in ``rint_ratios``), the study's
    N ``n`` if present, else its largest N, and only its rows of the model ``psd``,
    ``area``, ``link_rule``, ``network``, ``min_area`` (a tessellation network:
    its rows, one curve, no ``rint_ratios``).

    Parameters
    ----------
    source : str or os.PathLike
        A study output folder (:func:`micromacro.run_study`) or its ``results.csv``.
    rint_ratios : iterable of float, optional
        The R_int/R to map (each must have been studied); default: every one with a
        k_S/k_N sweep of at least three values.
    n : int, optional
        The N to use where it was swept; default the largest.
    return_raw : bool, optional
        Also return the per-packing table.
    psd : str, optional
        Grading of the packings (:mod:`micromacro.generate.psd`); None: equal spheres.
    area, link_rule : str, optional
        The cross-section and link rules (:mod:`micromacro.core.rules`); defaults
        ``"min"``, ``"paper"``.
    network : {"cutoff", "voronoi", "laguerre"}, optional
        The link network of the rows to use (default ``"cutoff"``).
    min_area : float, optional
        The ``min_area`` of the rows to use (tessellation networks; default 0).

    Returns
    -------
    pandas.DataFrame or tuple of two DataFrames
        As :func:`calibration_map`.

    Raises
    ------
    InputError
        No study at ``source``, an R_int/R not studied, no k_S/k_N sweep, no rows of
        the model.

    See Also
    --------
    calibration_map : computes the map.

    Examples
    --------
    >>> import os, tempfile
    >>> import micromacro as mm
    >>> from micromacro.calibration import calibration_map_from_study
    >>> folder = tempfile.mkdtemp()
    >>> path = os.path.join(folder, "ks.toml")
    >>> with open(path, "w") as f:
    ...     _ = f.write('[study]\\nname = "ks"\\n[[sweep]]\\nname = "ks"\\nN = [30]\\n'
    ...                 'seeds = 1\\nrint_ratio = [1.2]\\nks_kn = [0.1, 0.3, 1.0]\\n')
    >>> _ = mm.run_study(path, os.path.join(folder, "out"), scheduler="synchronous", quiet=True)
    >>> table = calibration_map_from_study(os.path.join(folder, "out"))
    >>> table[["rint_ratio", "ks_kn", "nu_mean", "E_kn_mean"]].round(4)
       rint_ratio  ks_kn  nu_mean  E_kn_mean
    0         1.2    0.1   0.2542     0.6882
    1         1.2    0.3   0.1836     0.8984
    2         1.2    1.0   0.0184     1.3957
    >>> calibration_map_from_study(os.path.join(folder, "out"), [1.6])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    micromacro.errors.InputError: R_int/R = 1.6 was not studied in ...results.csv (studied: 1.2)
    """
    model = check_model(psd, area, link_rule, network, min_area)
    df, csv = read_study(source)
    df = select_model(df, csv, model)
    if model["network"] != "cutoff":
        _map_rints(rint_ratios, model["network"])  # none may be given
        recs = _study_records(df, csv, None, n, required=True)
        return _finished(recs, model, return_raw)
    avail = sorted(float(x) for x in df["rint_ratio"].unique())
    want = avail if rint_ratios is None else [float(x) for x in rint_ratios]
    recs = []
    for r in want:
        match = [x for x in avail if math.isclose(x, r, rel_tol=1e-9)]
        if not match:
            raise InputError(
                f"R_int/R = {r:g} was not studied in {csv} "
                f"(studied: {', '.join(f'{x:g}' for x in avail)})"
            )
        recs += _study_records(df, csv, match[0], n, required=rint_ratios is not None)
    if not recs:
        raise InputError(f"{csv}: no k_S/k_N sweep to map")
    return _finished(recs, model, return_raw)


def _study_records(df: Any, csv: Any, r: float | None, n: int | None, required: bool) -> list[dict]:
    """Per-packing rows at R_int/R = ``r`` (None: every row, a tessellation network's;
    N = ``n`` if swept, else the largest swept N)."""
    sub = df if r is None else df[np.isclose(df["rint_ratio"].astype(float), r, rtol=1e-9)]
    counts = sub.groupby("N")["ks_kn"].nunique()
    Ns = sorted(int(k) for k, v in counts.items() if v >= MIN_STUDY_POINTS)
    if not Ns:
        if not required:
            return []
        at = "for this network" if r is None else f"at R_int/R = {r:g}"
        raise InputError(f"{csv}: no k_S/k_N sweep {at}")
    N = n if n in Ns else Ns[-1]
    sub = sub[sub["N"].astype(int) == N]
    at = "of the network" if r is None else f"at R_int/R = {r:g}"
    study_packing_options(sub, csv, f"{at}, N = {N}")  # one kind of packing per curve
    pref = prefactor_rows(sub)
    units = sub["units"].astype(str).to_numpy() if "units" in sub else ["k_N"] * len(sub)
    recs = []
    for k, (_, row) in enumerate(sub.iterrows()):
        a = float(row["ks_kn"])
        recs.append(
            _record(
                r=r,
                N=int(N),
                seed=int(row["seed"]),
                phi=float(row.get("packing_fraction", math.nan)),
                a=a,
                nu=float(row["nu_mean"]),
                E=float(row["E_mean"]),
                E_in_ks=math.isinf(a) or units[k] == "k_S",
                prefactor=float(pref[k]),
                links_per_particle=float(row.get("links_per_particle", math.nan)),
                dE_E=float(row.get("dE_E", math.nan)),
            )
        )
    return recs


def _check_map_monotone(summary: Any) -> None:
    for r, g in summary.groupby("rint_ratio", dropna=False):
        v = g.sort_values("ks_kn")["nu_mean"].to_numpy(float)
        if np.any(np.diff(v) > MONOTONE_TOL):
            at = f"R_int/R = {r:g}" if r == r else f"the {g['network'].iloc[0]} network"
            warnings.warn(
                f"mean nu(k_S/k_N) is not monotonically decreasing at {at}",
                CalibrationWarning,
                stacklevel=3,
            )


def plot_calibration_map(
    df: Any, out_prefix: str | os.PathLike, formats: Sequence[str] = ("png", "pdf")
) -> list[str]:
    """Figure of a calibration map (see :mod:`micromacro.plotting.calibration`); returns the files."""
    from micromacro.plotting.calibration import plot_calibration_map as _plot

    return _plot(df, out_prefix, formats=formats)
