"""The result of :func:`micromacro.calibration.calibrate` and the statistics over packings.

The spread reported is that of independent packings (cells) of the same N, from
:func:`micromacro.stats.summarize`: ``*_std`` is the scatter of one cell, ``*_sem`` the
standard error of the mean; both NaN for a single packing.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from micromacro._version import __version__
from micromacro.stats import summarize
from micromacro.util import json_ready

if TYPE_CHECKING:
    from micromacro.core.packing import Packing
    from micromacro.engines import EngineParameters

__all__ = ["Calibration", "stiffness_statistics"]


def stiffness_statistics(per_packing: Sequence[dict]) -> dict[str, float]:
    """kn, ks (means over packings), ks_kn = ks/kn, and the std and sem of kn, ks, ks_kn."""
    out: dict[str, float] = {}
    for key in ("kn", "ks", "ks_kn"):
        s = summarize([p[key] for p in per_packing])
        out[key], out[f"{key}_std"], out[f"{key}_sem"] = s.mean, s.std, s.sem
    out["ks_kn"] = out["ks"] / out["kn"] if out["kn"] else float("nan")
    return out


@dataclass(eq=False)
class Calibration:
    """Result of :func:`calibrate`: k_N, k_S for a target E and ν, and their record.

    Made by :func:`calibrate`; each parameter is kept as the attribute of the same name
    (see Attributes for their meaning and units).

    Parameters
    ----------
    E, nu, rint_ratio, kn, ks, ks_kn : float
        The targets, R_int/R and the calibrated stiffnesses.
    kn_std, ks_std, ks_kn_std, kn_sem, ks_sem, ks_kn_sem : float
        Their spread over packings.
    N : int
        Particles per packing.
    seeds : list of int
        The calibration packings' seeds.
    per_packing, relation : list of dict
        Per packing; the relation table.
    verified, analytic, reachable, tolerance, timings : dict
        The verification, eq. 16–17, the reachable ν, the tolerances, the times.
    method : str
        ``"on demand"`` or ``"study"``.
    source : str, optional
        The study folder of ``method="study"``.
    psd, area, link_rule, network : str, optional
        The model calibrated.
    min_area : float, optional
        Facets dropped below this fraction of the mean area (tessellation networks).
    pack_options : dict, optional
        Options of the generated packings.
    packings : list of str, optional
        The user's own packings.
    version : str, optional
        The micromacro version.

    Attributes
    ----------
    E, nu : float
        The targets: Young's modulus E (any stress unit; k_N and k_S come out in it) and
        Poisson's ratio ν, the means of the orthotropic constants (eq. 25).
    rint_ratio : float or None
        R_int/R (the f of L ≤ f·(R_i + R_j)); None for a tessellation network.
    kn, ks, ks_kn : float
        Calibrated k_N, k_S (units of E) and α = k_S/k_N: means over packings
        (``ks_kn = ks/kn``).
    kn_std, ks_std, ks_kn_std : float
        Standard deviation over packings (the spread of one cell).
    kn_sem, ks_sem, ks_kn_sem : float
        Standard error of the mean (std/√n).
    N : int
        Particles per packing.
    seeds : list of int
        The seeds of the calibration packings.
    per_packing : list of dict
        Per packing: seed, N, packing_fraction, ks_kn, E_kn, kn, ks, nu_max, …
    verified : dict
        E_mean, E_std, nu_mean, nu_std, E_rel_error, nu_error, seeds, per_seed: the
        achieved constants on fresh packings (empty values if ``verify_seeds = 0``).
    analytic : dict
        kn, ks, ks_kn from eq. 16–17 with the packings' mean A·ΣL/(3V), and the relative
        differences numerical/analytic − 1 (None where ν > 1/4).
    reachable : dict
        nu_min, nu_max: the range of ν the relation reaches at this R_int/R (and the
        moment ratios held fixed).
    relation : list of dict
        The relation table used (seed, N, ks_kn, nu, E_kn per evaluated point).
    method : str
        ``"on demand"`` (homogenized inside the root finder) or ``"study"``
        (interpolated in a stored study).
    source : str or None
        The study folder of ``method="study"``.
    tolerance : dict
        The tolerances of the root finder and the solver.
    timings : dict
        Seconds per stage.
    psd, area, link_rule : str or None
        The model calibrated: the packings' grading (None: equal spheres), the
        cross-section and link rules (:mod:`micromacro.core.rules`).
    network : str
        ``"cutoff"`` (at rint_ratio), ``"voronoi"`` or ``"laguerre"``.
    min_area : float
        The tessellation network's facet cut, relative to the mean area (0: none).
    pack_options : dict or None
        Options of the generated packings, e.g. ``{"fraction": 0.625}`` (None: jammed).
    packings : list of str or None
        The user's own packings calibrated on (``calibrate(packings=...)``; then there is
        no verification), None for generated packings.
    version : str
        The micromacro version that computed it.

    See Also
    --------
    calibrate : makes it.

    Examples
    --------
    >>> import micromacro as mm
    >>> cal = mm.calibrate(1.0, 0.2, rint_ratio=1.2, packings=[mm.pack(30, seed=0)],
    ...                    grid=[0.1, 0.2, 0.5], progress=False, cache=False)
    >>> cal
    Calibration(kn=1.17717 ± nan, ks=0.291973 ± nan, ks_kn=0.24803, rint_ratio=1.2, N=30, psd=None, area=min, link_rule=paper, packings=1)
    >>> round(cal.reachable["nu_max"], 4), round(cal.analytic["ks_kn"], 4)
    (0.2542, 0.1667)
    """

    E: float
    nu: float
    rint_ratio: float | None
    kn: float
    ks: float
    ks_kn: float
    kn_std: float
    ks_std: float
    ks_kn_std: float
    kn_sem: float
    ks_sem: float
    ks_kn_sem: float
    N: int
    seeds: list[int]
    per_packing: list[dict]
    verified: dict
    analytic: dict
    reachable: dict
    relation: list[dict]
    method: str
    source: str | None = None
    tolerance: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    psd: str | None = None
    area: str = "min"
    link_rule: str = "paper"
    #: the link network: ``cutoff`` (at rint_ratio), ``voronoi`` or ``laguerre`` (rint_ratio None)
    network: str = "cutoff"
    #: a tessellation network's facets below this fraction of the mean area were dropped
    min_area: float = 0.0
    #: options of the generated packings (``fraction``, ...), None: the defaults (jammed)
    pack_options: dict | None = None
    #: the user's own packings calibrated on (files, or "packing i (N = n)"), None: generated
    packings: list[str] | None = None
    version: str = __version__

    def relation_frame(self):
        """The relation table as a pandas DataFrame.

        Returns
        -------
        pandas.DataFrame
            One row per evaluated point: ``seed``, ``N``, ``ks_kn`` (α = k_S/k_N),
            ``nu`` (ν) and ``E_kn`` (E/k_N).

        Examples
        --------
        >>> import micromacro as mm
        >>> cal = mm.calibrate(1.0, 0.2, rint_ratio=1.2, packings=[mm.pack(30, seed=0)],
        ...                    grid=[0.1, 0.2, 0.5], progress=False, cache=False)
        >>> cal.relation_frame().iloc[[0, -1]].round(4)
           seed   N  ks_kn      nu    E_kn
        0     0  30    0.1  0.2542  0.6882
        7     0  30    0.5  0.1281  1.0653
        """
        import pandas as pd

        return pd.DataFrame.from_records(self.relation)

    def to_dict(self) -> dict:
        """The calibration as a JSON-ready dict (non-finite numbers become None).

        Returns
        -------
        dict
            ``input`` (targets, model, seeds), the stiffnesses and their spreads,
            ``per_packing``, ``verified``, ``analytic``, ``reachable``, ``relation``,
            ``tolerance``, ``timings`` and ``version``.

        Examples
        --------
        >>> import json
        >>> import micromacro as mm
        >>> cal = mm.calibrate(1.0, 0.2, rint_ratio=1.2, packings=[mm.pack(30, seed=0)],
        ...                    grid=[0.1, 0.2, 0.5], progress=False, cache=False)
        >>> record = cal.to_dict()
        >>> record["input"]["nu"], record["kn_std"], round(record["kn"], 4)
        (0.2, None, 1.1772)
        >>> json.loads(json.dumps(record))["n_packings"]
        1
        """
        return json_ready(
            {
                "version": self.version,
                "input": {
                    "E": self.E,
                    "nu": self.nu,
                    "rint_ratio": self.rint_ratio,
                    "N": self.N,
                    "seeds": self.seeds,
                    "method": self.method,
                    "source": self.source,
                    "psd": self.psd,
                    "area": self.area,
                    "link_rule": self.link_rule,
                    "network": self.network,
                    "min_area": None if self.network == "cutoff" else self.min_area,
                    "fraction": (self.pack_options or {}).get("fraction"),
                    "pack_options": self.pack_options,
                    "packings": self.packings,
                },
                "kn": self.kn,
                "ks": self.ks,
                "ks_kn": self.ks_kn,
                "kn_std": self.kn_std,
                "ks_std": self.ks_std,
                "ks_kn_std": self.ks_kn_std,
                "kn_sem": self.kn_sem,
                "ks_sem": self.ks_sem,
                "ks_kn_sem": self.ks_kn_sem,
                "n_packings": len(self.per_packing),
                "per_packing": self.per_packing,
                "verified": self.verified,
                "analytic": self.analytic,
                "reachable": self.reachable,
                "tolerance": self.tolerance,
                "relation": self.relation,
                "timings": self.timings,
            }
        )

    def for_engine(self, engine: str, packing: Packing | None = None) -> EngineParameters:
        """The calibrated model in the parameters of ``engine``, with its record.

        Parameters
        ----------
        engine : str
            ``"yade-cpm"`` (``CpmMat(young=k_N, poisson=k_S/k_N)``, the detection factor
            f for the first step and the ``avoidGranularRatcheting`` of the link rule),
            ``"yade-cohfrict"`` (per-interaction kn = k_N·A/L0, ks = k_S·A/L0 and ``unp``)
            or ``"table"`` (one row per link: i, j, image shift, L0, A, kn, ks); see
            :mod:`micromacro.engines`.
        packing : Packing, optional
            The packing the ``table`` lists; by default the first fresh verification
            packing (else the first calibration packing) of this calibration, from the
            packing cache (regenerated if it is not there).

        Returns
        -------
        EngineParameters
            ``text`` (what ``micromacro calibrate --engine`` prints), ``params``,
            ``mismatch``, ``table``; ``write(path)`` writes them.

        Raises
        ------
        InputError
            An unknown engine, or a calibration of a tessellation network for an engine
            other than ``oofem`` (the others run cutoff networks).

        Warns
        -----
        EngineMismatchWarning
            The engine does not run the calibrated link or area rule (for example the
            ``paper`` rule of unequal spheres in CPM): the numbers are for a different
            model, and the text says so.

        Examples
        --------
        >>> import micromacro as mm
        >>> cal = mm.calibrate(1.0, 0.2, rint_ratio=1.2, packings=[mm.pack(30, seed=0)],
        ...                    link_rule="yade-cpm", grid=[0.1, 0.2, 0.5], progress=False,
        ...                    cache=False)
        >>> cpm = cal.for_engine("yade-cpm")
        >>> cpm.params["CpmMat.young"] == cal.kn, cpm.params["CpmMat.poisson"] == cal.ks_kn
        (True, True)
        >>> cal.for_engine("abaqus")  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        micromacro.errors.InputError: unknown engine 'abaqus'; ...
        """
        from micromacro.engines import EngineModel, check_engine, engine_parameters

        check_engine(engine)
        if self.rint_ratio is None and engine != "oofem":
            from micromacro.errors import InputError

            raise InputError(
                f"engine {engine!r}: the calibration is of the {self.network} network "
                "(facet links); of the engines only oofem (lattice3d) runs facet networks"
            )
        if engine == "table" and packing is None:
            packing = self._record_packing()
        moments = {k: float(self.reachable.get(k, 0.0)) for k in ("kb_kn", "kt_ks")}
        model = EngineModel(
            self.kn,
            self.ks,
            self.rint_ratio,
            self.link_rule,
            self.area,
            self.psd,
            self._record(),
            **moments,
            network=self.network,
        )
        return engine_parameters(engine, model, packing)

    def _record(self) -> dict[str, str]:
        """Target, spread over packings and verification, as lines of the engine output."""
        v = self.verified
        out = {
            "target": f"E = {self.E:g}, nu = {self.nu:g} (micromacro calibrate, "
            f"{len(self.per_packing)} packing(s) of N = {self.N}, "
            + (
                f"the files {', '.join(self.packings)})"
                if self.packings
                else f"seeds {', '.join(map(str, self.seeds))})"
            ),
            "spread over packings (std)": f"k_N {_g(self.kn_std)}, k_S {_g(self.ks_std)}, "
            f"k_S/k_N {_g(self.ks_kn_std)}",
        }
        if v.get("seeds"):
            out["verified"] = (
                f"E = {_g(v['E_mean'])} ± {_g(v['E_std'])}, nu = {_g(v['nu_mean'])} ± "
                f"{_g(v['nu_std'])} on {len(v['seeds'])} fresh packings (seeds "
                f"{', '.join(map(str, v['seeds']))})"
            )
        return out

    def _record_packing(self) -> Packing:
        """The first verification (else calibration) packing, from the packing cache."""
        from micromacro.calibration.cache import get_packing
        from micromacro.errors import InputError
        from micromacro.io import read_packing

        if self.packings:
            if not Path(self.packings[0]).is_file():
                raise InputError("give the packing the table lists: for_engine('table', packing)")
            return read_packing(self.packings[0])
        seeds = self.verified.get("seeds") or self.seeds
        return get_packing(self.N, int(seeds[0]), pack_options=self.pack_options, psd=self.psd)

    def __repr__(self) -> str:
        return (
            f"Calibration(kn={self.kn:.6g} ± {self.kn_std:.2g}, ks={self.ks:.6g} ± {self.ks_std:.2g}, "
            f"ks_kn={self.ks_kn:.6g}, {self._where()}, N={self.N}, "
            f"psd={self.psd}, area={self.area}, link_rule={self.link_rule}, "
            f"packings={len(self.per_packing)})"
        )

    def _where(self) -> str:
        """``rint_ratio=1.6`` or ``network=voronoi``."""
        return f"rint_ratio={self.rint_ratio:g}" if self.rint_ratio else f"network={self.network}"


def _g(value: float | None) -> str:
    """A number for the record (n/a for None or NaN)."""
    if value is None or value != value:
        return "n/a"
    return f"{value:.6g}"
