"""``calibrate``: the k_N, k_S that give a target E and ν, with uncertainty and verification.

Steps (see the package docstring): check the inputs; per packing, build the relation
(computed, or from a study) and find α with ν(α) = target
(:func:`~micromacro.calibration.roots.solve_alpha`); k_N = E/(E/k_N)(α), k_S = α·k_N per
packing, mean and spread over packings; eq. (16–17) inverted beside it
(:func:`micromacro.theory.analytic_inverse`); verify on fresh packings.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from micromacro.calibration.cache import get_packing
from micromacro.calibration.options import (
    XTOL_LN_ALPHA,
    calibration_seeds,
    check_grid,
    check_model,
    check_n,
    check_rint,
    check_targets,
    fresh_seeds,
    given_packings,
    model_label,
    number,
    packing_options,
)
from micromacro.calibration.relations import ComputedRelation, Relation, StudyRelation
from micromacro.calibration.result import Calibration, stiffness_statistics
from micromacro.calibration.roots import OutOfReach, out_of_reach_message, solve_alpha
from micromacro.calibration.study_source import study_relations
from micromacro.errors import InputError
from micromacro.stats import summarize
from micromacro.theory import analytic_inverse
from micromacro.util import one_blas_thread, progress_bar

if TYPE_CHECKING:
    from micromacro.core.packing import Packing

__all__ = ["calibrate"]


@dataclass(frozen=True)
class _Settings:
    """How relations are computed and packings obtained (on demand and in verification):
    also the model, the grading ``psd`` and the ``area`` and ``link_rule``."""

    grid: list[float]
    rtol: float
    solver: str
    cache: str | os.PathLike | bool | None
    pack_options: dict | None
    psd: str | None = None
    area: str = "min"
    link_rule: str = "paper"
    #: the link network: ``cutoff`` (at R_int/R), ``voronoi`` or ``laguerre`` (issue 25)
    network: str = "cutoff"
    #: a tessellation's facets below this fraction of the mean area dropped (0: all kept)
    min_area: float = 0.0
    #: moment-spring ratios k_B/k_N, k_T/k_S held fixed (issue 18)
    kb_kn: float = 0.0
    kt_ks: float = 0.0
    #: the user's own packings (``packings=``): "seed" i is the i-th of them
    given: tuple = ()

    @property
    def moments(self) -> dict[str, float]:
        return {"kb_kn": self.kb_kn, "kt_ks": self.kt_ks}

    def packing(self, n: int, seed: int):
        """The packing of ``n`` spheres of the grading, seed ``seed`` (cached); with
        ``given`` packings the ``seed``-th of them."""
        if self.given:
            return self.given[seed]
        return get_packing(n, seed, self.cache, self.pack_options, self.psd)

    def links(self, packing, r: float | None):
        """The links of the model: at f = ``r`` (eq. 1, 21; L ≤ f·(R_i + R_j)), or the
        facets of the tessellation (``r`` None)."""
        from micromacro.core.network import links

        area = self.area if self.network == "cutoff" else None
        return links(
            packing,
            r,
            network=self.network,
            area=area,
            link_rule=self.link_rule,
            min_area=self.min_area,
        )


@dataclass
class _Plan:
    """What a calibration runs on: N, the seeds, and the stored relations (if any)."""

    N: int
    cal_seeds: list[int]
    verify: list[int]
    rels: list[StudyRelation]
    source: str | None
    #: with a study source: the options its packings were made with (verification too)
    pack_options: dict | None = None


def calibrate(
    E: float,
    nu: float,
    rint_ratio: float | None = None,
    n: int | None = None,
    seeds: int | Sequence[int] = 5,
    verify_seeds: int | Sequence[int] = 3,
    source: str | os.PathLike | None = None,
    *,
    grid: Sequence[float] | None = None,
    seed0: int = 0,
    cache: str | os.PathLike | bool | None = None,
    pack_options: dict | None = None,
    rtol: float = 1e-7,
    solver: str = "auto",
    xtol: float = XTOL_LN_ALPHA,
    progress: bool | None = None,
    psd: str | None = None,
    area: str = "min",
    link_rule: str = "paper",
    kb_kn: float = 0.0,
    kt_ks: float = 0.0,
    fraction: float | None = None,
    aspect: Sequence[float] | str | None = None,
    packings: Sequence[Packing | str | os.PathLike] | None = None,
    network: str = "cutoff",
    min_area: float = 0.0,
) -> Calibration:
    """Link stiffnesses k_N, k_S that give Young's modulus ``E`` and Poisson ratio ``nu`` at
    R_int/R = ``rint_ratio``, from the numerical relation, with uncertainty and verification.

    Parameters
    ----------
    E, nu : float
        Target macroscopic constants (E in any unit; k_N, k_S come out in the same unit).
    rint_ratio : float, optional
        R_int/R (≥ 1) of the ``cutoff`` network; None (and not given) for the tessellation networks.
    n : int, optional
        Particles per packing (default 2000 on demand; with ``source``, the study's N if given and
        present, else the largest N with a k_S/k_N sweep).
    seeds : int or sequence of int, optional
        Packings to calibrate on: a count (seeds ``seed0`` … ``seed0+seeds−1``, default 5) or a list
        of seeds; ignored with ``source`` (the study's seeds are used).
    verify_seeds : int or sequence of int, optional
        Fresh packings to verify on (a count, default 3: the seeds following the calibration seeds,
        or following the study's largest seed; or a list; 0 skips it).
    source : str or os.PathLike, optional
        A study output folder (or its results.csv) to interpolate the relation from.
    seed0 : int, optional
        The first seed of a count of ``seeds`` (default 0).
    grid : sequence of float, optional
        Α values of the on-demand relation (default :data:`DEFAULT_GRID`; 0 is k_S = 0).
    cache : str, os.PathLike or bool, optional
        Packing cache folder, None (default folder) or False.
    pack_options : dict, optional
        Keyword options of :func:`micromacro.generate.compaction.pack`.
    rtol, solver : float, str, optional
        Passed to :func:`micromacro.homogenize`.
    xtol : float, optional
        Brentq tolerance on ln α (default 1e-6: α to a relative 1e-6).
    progress : bool, optional
        Tqdm bars on stderr (default: when stderr is a terminal).
    psd : str, optional
        Grading of the packings (:mod:`micromacro.generate.psd`, e.g. ``"uniform:0.3"``; None: equal
        spheres), the same for the calibration and the fresh verification packings; with ``source``,
        the study's rows of that grading are used.
    area, link_rule : str, optional
        The model's cross-section and link rules (:mod:`micromacro.core.rules`; e.g.
        ``link_rule="yade-cpm"`` for YADE's default CPM kinematics); ``rint_ratio`` is then f of L ≤
        f·(R_i + R_j) (YADE's ``interactionDetectionFactor``).
    kb_kn, kt_ks : float, optional
        Moment springs k_B = kb_kn·k_N, k_T = kt_ks·k_S (:mod:`micromacro.core.rules`), held fixed
        while α = k_S/k_N is solved for; ``reachable`` then gives the ν range with them (and records
        them), and with ``source`` the study's rows of these ratios are used. 0 (default): the
        paper's model.
    fraction : float, optional
        Packing fraction F at which the generated packings (calibration and verification) stop, with
        zero overlaps (``micromacro pack --fraction``;
        :class:`micromacro.generate.options.PackOptions`); None (default): jammed, φ ≈ 0.643. ν
        depends on φ. Not with ``source`` or ``packings``.
    aspect : sequence of 3 floats or str, optional
        Edge ratios L_x : L_y : L_z of the generated packings' boxes (``(1, 1, 2)`` or ``"1:1:2"``,
        ``micromacro pack --aspect``); None (default): cubes. N must leave the shortest edge above 4
        R_int. Not with ``source`` or ``packings``.
    packings : sequence of Packing or path, optional
        Calibrate on these packings (:class:`~micromacro.core.packing.Packing` objects or files, any
        format of :func:`~micromacro.io.read_packing`) instead of generated ones: one relation per
        packing, the spread over them; ``n``, ``seeds`` and ``psd`` come from the packings, and
        there is no verification (no fresh packings of them exist). Not with ``source`` or
        ``fraction``.
    network : {"cutoff", "voronoi", "laguerre"}, optional
        ``"cutoff"`` (default: links within R_int), ``"voronoi"`` or ``"laguerre"`` (one link per
        facet of the periodic tessellation, :func:`micromacro.core.network.links`; no
        ``rint_ratio``, the facet areas, ``link_rule`` ``facet`` (default) or ``oofem-lattice``):
        the calibrated relation ν(k_S/k_N) is the lattice model's. With ``source``, the
        study's rows of that network (column ``network``, rint_ratio empty) are used.
    min_area : float, optional
        Tessellation networks: drop the facets below this fraction of the mean facet area
        (:func:`micromacro.core.network.links`; default 0, every facet kept); with
        ``source`` the study's rows of that ``min_area``.

    Returns
    -------
    Calibration
        k_N, k_S and α = k_S/k_N with their spread over the packings, the relation they
        come from and the verification on fresh packings
        (:class:`~micromacro.calibration.result.Calibration`).

    Raises
    ------
    InputError
        E ≤ 0 or outside 1e-90 … 1e90 (give it in another unit), ν ≤ −1, ν ≥ 1/2, ν above
        ν(k_S = 0) of a packing (the largest value the
        model gives at that R_int/R; the message states the reachable range), R_int/R
        outside the studied range (``source``), N too small for the grading, bad seeds.

    See Also
    --------
    micromacro.homogenize : the forward problem, (k_N, k_S) → (E, ν).
    micromacro.pack : the generated packings.

    References
    ----------
    Stránský, Jirásek & Šmilauer, "Macroscopic elastic properties of particle models":
    the link stiffnesses (eq. 3–4) and the macroscopic constants (eq. 25).

    Examples
    --------
    k_N and k_S for E = 1, ν = 0.2 at R_int/R = 1.2, on one small packing (no
    verification, a short grid of α):

    >>> import micromacro as mm
    >>> packings = [mm.pack(30, seed=0)]
    >>> cal = mm.calibrate(1.0, 0.2, rint_ratio=1.2, packings=packings,
    ...                    grid=[0.1, 0.2, 0.5], progress=False, cache=False)
    >>> round(cal.kn, 4), round(cal.ks, 4), round(cal.ks_kn, 4)
    (1.1772, 0.292, 0.248)
    >>> mm.calibrate(1.0, 0.6, rint_ratio=1.2, packings=packings)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    micromacro.errors.InputError: nu = 0.6 is out of reach: an isotropic solid has nu < 1/2, ...
    """
    from micromacro.core.checks import check_moments

    t_start = time.perf_counter()
    E, nu = check_targets(E, nu)
    model = check_model(psd, area, link_rule, network, min_area)
    r = check_rint(model["network"], rint_ratio)
    xtol = number("xtol", xtol)
    kb, kt = check_moments(kb_kn, kt_ks)
    options = packing_options(pack_options, fraction, model["psd"], source, aspect)
    given, names = given_packings(packings, source, options, model["psd"])
    if given:
        model["psd"] = _grading_of(given)
    how = _Settings(
        check_grid(grid), rtol, solver, cache, options, **model, kb_kn=kb, kt_ks=kt, given=given
    )
    show = sys.stderr.isatty() if progress is None else bool(progress)
    plan = _plan(r, n, seeds, verify_seeds, seed0, source, how)
    if plan.source is not None:  # verify on packings made as the study's
        options = plan.pack_options or {}
        how = replace(how, pack_options=options)
    t0 = time.perf_counter()
    per, used = _solve_all(plan, nu, r, xtol, how, show)
    t1 = time.perf_counter()
    stats: dict[str, Any] = _stiffnesses(E, per)
    verified = _verify(E, nu, stats["kn"], stats["ks"], r, plan.N, plan.verify, how, show)
    times = {"calibrate": t1 - t0, "verify": time.perf_counter() - t1}
    times["total"] = time.perf_counter() - t_start
    details = _details(
        E, nu, plan, per, used, stats, _tolerance(xtol, how, plan.rels if plan.source else None)
    )
    details["reachable"] |= how.moments
    details["pack_options"] = options or None
    details["packings"] = names or None
    return Calibration(
        E=E, nu=nu, rint_ratio=r, **stats, **details, **model, verified=verified, timings=times
    )


def _grading_of(given: Sequence[Packing]) -> str | None:
    """The ``psd`` of the user's packings: None for equal radii, else a description."""
    return None if all(p.equal_radii for p in given) else "given packings (unequal radii)"


def _solve_all(
    plan: _Plan, nu: float, r: float | None, xtol: float, how: _Settings, show: bool
) -> tuple[list, list[Relation]]:
    """The root on every packing's relation: stored (interpolated) or computed on demand."""
    with one_blas_thread():
        if plan.source is not None:
            return _solve_stored(plan, nu, r, xtol, how.network)
        return _solve_on_demand(plan, nu, r, xtol, how, show)


def _details(
    E: float,
    nu: float,
    plan: _Plan,
    per: list[dict],
    used: list[Relation],
    stats: dict,
    tolerance: dict,
) -> dict[str, Any]:
    """The fields of :class:`Calibration` that describe how the answer was found."""
    return {
        "N": plan.N,
        "seeds": [int(s) for s in plan.cal_seeds],
        "per_packing": per,
        "analytic": _analytic(E, nu, stats, used),
        "reachable": _reachable(per, used),
        "relation": [row for rel in used for row in rel.table()],
        "method": "study" if plan.source is not None else "on demand",
        "source": plan.source,
        "tolerance": tolerance,
    }


def _stiffnesses(E: float, per: list[dict]) -> dict[str, float]:
    """k_N = E/(E/k_N), k_S = α·k_N per packing (stored in ``per``); their statistics."""
    for rec in per:
        rec["kn"] = E / rec["E_kn"]
        rec["ks"] = rec["ks_kn"] * rec["kn"]
    return stiffness_statistics(per)


def _plan(
    r: float | None,
    n: int | None,
    seeds: object,
    verify_seeds: object,
    seed0: int,
    source: str | os.PathLike | None,
    how: _Settings,
) -> _Plan:
    """N and the seeds to calibrate and verify on; with a study source its relations."""
    if source is not None:
        model = {"psd": how.psd, "area": how.area, "link_rule": how.link_rule, **how.moments}
        model |= {"network": how.network, "min_area": how.min_area}
        rels, src, info = study_relations(source, r, n, model)
        if not rels:
            raise InputError(
                f"{src}: no packing has a k_S/k_N sweep at {model_label(how.network, r)}, "
                f"N = {info['N']}"
            )
        cal_seeds = [rel.seed for rel in rels]
        ver = fresh_seeds(verify_seeds, info["all_seeds"])
        plan = _Plan(info["N"], cal_seeds, ver, rels, src, info["pack_options"])
    elif how.given:
        if n is not None and any(p.n != n for p in how.given):
            raise InputError(f"n = {n}: the given packings have their own N; give no n")
        cal_seeds = list(range(len(how.given)))
        plan = _Plan(how.given[0].n, cal_seeds, [], [], None)
    else:
        aspect = (how.pack_options or {}).get("aspect")
        N = check_n(2000 if n is None else n, r, how.psd, aspect)
        cal_seeds = calibration_seeds(seeds, seed0)
        plan = _Plan(N, cal_seeds, fresh_seeds(verify_seeds, cal_seeds), [], None)
    overlap = sorted(set(plan.verify) & set(plan.cal_seeds))
    if overlap:
        raise InputError(
            f"verification seeds {overlap} are also calibration seeds: verify on fresh packings"
        )
    return plan


def _solve(
    rel: Relation, nu: float, r: float | None, xtol: float, where: str, network: str = "cutoff"
) -> dict:
    """:func:`solve_alpha` with the one-line error of a target out of reach."""
    try:
        return solve_alpha(rel, nu, xtol)
    except OutOfReach as exc:
        raise InputError(out_of_reach_message(exc, nu, r, rel, where, network)) from exc


def _check_ceiling(
    rels: Sequence[Relation], nu: float, r: float | None, where: str, network: str
) -> None:
    """The target against ν at the smallest α of *every* packing (one solve each, kept
    for the roots): above the lowest of them, the one-line error with that range and
    ν there per packing (the first packing that falls short may not be the lowest)."""
    tops = []
    for rel in rels:
        a0 = min(float(a) for a in rel.grid if math.isfinite(a))
        tops.append((rel(a0)[0], a0, rel))
    nu0, a0, low = min(tops, key=lambda t: t[0])
    if nu > nu0 + 1e-12:
        each = ", ".join(f"{t[0]:.4f}" for t in tops)
        msg = out_of_reach_message(OutOfReach("above", nu0, a0), nu, r, low, where, network)
        if len(tops) > 1:
            msg += f" (the lowest over {len(tops)} packings; per packing: {each})"
        raise InputError(msg)


def _solve_stored(
    plan: _Plan, nu: float, r: float | None, xtol: float, network: str = "cutoff"
) -> tuple[list, list[Relation]]:
    """Root per stored relation (interpolated, no homogenization)."""
    _check_ceiling(plan.rels, nu, r, f"from {plan.source}", network)
    per = [_solve(rel, nu, r, xtol, f"from {plan.source}", network) for rel in plan.rels]
    return per, list(plan.rels)


def _solve_on_demand(
    plan: _Plan, nu: float, r: float | None, xtol: float, how: _Settings, show: bool
) -> tuple[list, list[Relation]]:
    """Root per packing, homogenizing inside the root finder (one network per packing)."""
    per: list[dict] = []
    used: list[Relation] = []
    label = model_label(how.network, r).replace(" = ", "=")
    with progress_bar(len(plan.cal_seeds), f"calibrate {label} N={plan.N}", enabled=show) as bar:

        def solves(rel: ComputedRelation) -> None:
            bar.set_postfix_str(f"seed {rel.seed}: {len(rel.points) + 1} solves")

        for s in plan.cal_seeds:
            bar.set_postfix_str(f"seed {s}: packing")
            p = how.packing(plan.N, s)
            bar.set_postfix_str(f"seed {s}: relation")
            rel = ComputedRelation(
                p,
                r,
                s,
                how.grid,
                how.rtol,
                how.solver,
                on_eval=solves,
                area=how.area,
                link_rule=how.link_rule,
                network=how.network,
                min_area=how.min_area,
                **how.moments,
            )
            used.append(rel)
        _check_ceiling(used, nu, r, "", how.network)
        for done in used:
            per.append(_solve(done, nu, r, xtol, "", how.network))
            bar.update()
    return per, used


def _analytic(E: float, nu: float, stats: dict, used: Sequence[Relation]) -> dict:
    """Eq. (16–17) inverted with the packings' mean A·ΣL/(3V), and numerical/analytic − 1."""
    kn, ks = stats["kn"], stats["ks"]
    pref = float(np.nanmean([rel.prefactor for rel in used])) if used else math.nan
    ana = analytic_inverse(E, nu, pref)
    if ana["kn"] is not None:
        ana["diff"] = {
            "kn": kn / ana["kn"] - 1.0,
            "ks": (ks / ana["ks"] - 1.0) if ana["ks"] else None,
            "ks_kn": (ks / kn) / ana["ks_kn"] - 1.0 if ana["ks_kn"] else None,
        }
    else:
        ana["diff"] = {"kn": None, "ks": None, "ks_kn": None}
    return ana


def _reachable(per: Sequence[dict], used: Sequence[Relation]) -> dict:
    """The range of ν the relations reach (ν_max: the smallest over packings)."""
    return {
        "nu_min": -1.0,
        "nu_max": float(min(p_["nu_max"] for p_ in per)),
        "nu_max_mean": float(np.mean([p_["nu_max"] for p_ in per])),
        "nu_max_alpha": float(min(rel.grid[0] for rel in used)),
        "note": "nu_max = nu at the smallest k_S/k_N (k_S = 0 if 0 is on the grid), "
        "smallest over packings; with the moment ratios kb_kn, kt_ks held fixed",
    }


def _tolerance(xtol: float, how: _Settings, stored: Sequence[Relation] | None) -> dict:
    """The tolerances and the root finder, as reported in the result: with ``stored``
    relations (a study source) the α values they hold, not the on-demand grid, which was
    not used (the record of a study calibration gave the default grid 0, 1e-2 … 1e2)."""
    route = (
        " on the interpolated study (PCHIP in ln alpha of the deviation from eq. 16-17)"
        if stored is not None
        else " calling homogenize"
    )
    grid = list(how.grid)
    if stored is not None:
        grid = sorted({float(a) for rel in stored for a in rel.grid if math.isfinite(a)})
    return {
        "xtol_ln_alpha": xtol,
        "homogenize_rtol": how.rtol,
        "grid": grid,
        "root_finder": "scipy.optimize.brentq" + route,
    }


def _verify(
    E: float,
    nu: float,
    kn: float,
    ks: float,
    r: float | None,
    N: int,
    seeds: Sequence[int],
    how: _Settings,
    progress: bool,
) -> dict:
    """Homogenize fresh packings with the calibrated k_N, k_S; achieved E, ν mean ± std."""
    rows = _verify_rows(kn, ks, r, N, seeds, how, progress) if len(seeds) else []
    Es, nus = summarize([x["E"] for x in rows]), summarize([x["nu"] for x in rows])
    return {
        "seeds": [int(s) for s in seeds],
        "N": N,
        "E_mean": Es.mean,
        "E_std": Es.std,
        "nu_mean": nus.mean,
        "nu_std": nus.std,
        "E_rel_error": Es.mean / E - 1.0 if rows else math.nan,
        "nu_error": nus.mean - nu if rows else math.nan,
        "per_seed": rows,
    }


def _verify_rows(
    kn: float,
    ks: float,
    r: float | None,
    N: int,
    seeds: Sequence[int],
    how: _Settings,
    progress: bool,
) -> list[dict]:
    """One row per fresh packing: seed, N, packing_fraction, E, nu, dE_E."""
    from micromacro.core.homogenization import homogenize

    rows = []
    with one_blas_thread(), progress_bar(len(seeds), f"verify N={N}", enabled=progress) as bar:
        for s in seeds:
            p = how.packing(N, s)
            net = how.links(p, r)
            res = homogenize(
                net,
                kn=kn,
                ks=ks,
                positions=p.positions,
                rtol=how.rtol,
                solver=how.solver,
                kb_kn=how.kb_kn,
                kt_ks=how.kt_ks,
            )
            rows.append(
                {
                    "seed": int(s),
                    "N": p.n,
                    "packing_fraction": p.packing_fraction,
                    "E": float(res.E_mean),
                    "nu": float(res.nu_mean),
                    "dE_E": float(res.anisotropy["dE_E"]),
                    "asymmetry": float(res.asymmetry),
                }
            )
            bar.update()
    return rows
