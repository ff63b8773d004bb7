"""``micromacro calibrate``: link stiffnesses k_N, k_S for a target E, ν at R_int/R.

micromacro calibrate --E 30e9 --nu 0.2 --rint-ratio 1.6 [--n 2000 --seeds 5]
                     [--verify-seeds 3] [--from results/paper] [--json out.json]
                     [--psd uniform:0.3] [--area min] [--link-rule yade-cpm]
                     [--engine yade-cpm|yade-cohfrict|oofem|lammps-bpm|pfc-pbond|table] [--pb-rmul L] [--engine-out FILE]
                     [--packing FILE ...] [--fraction F] [--aspect LX:LY:LZ]
micromacro calibrate --E 30e9 --nu 0.2 --network voronoi|laguerre [--link-rule oofem-lattice]
                     [--min-area F] [--from results/lattice]
micromacro calibrate --map --network voronoi|laguerre [--from results/lattice] [-o DIR]
micromacro calibrate --map --rint-ratio 1.05,1.3,1.6,2,3,5 [-o DIR] [--n 2000 --seeds 5]
"""

from __future__ import annotations

import argparse
import json
import math
import re
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from micromacro.conventions import parse_ks_kn
from micromacro.errors import InputError
from micromacro.util import atomic_write, check_writable

if TYPE_CHECKING:
    from micromacro.calibration import Calibration

#: what argparse must take as a (negative) number, not an option: -30e9, -1.5, -.2, -1E-3
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


_DESCRIPTION = (
    "Find the link stiffnesses k_N, k_S that give Young's modulus E and Poisson ratio nu at "
    "R_int/R, from the numerical relation nu(k_S/k_N), E/k_N(k_S/k_N) computed on demand on "
    "random packings (or interpolated from a study with --from); the uncertainty is the "
    "spread over packings, and the answer is verified on fresh packings. With --map, write a "
    "calibration map (CSV table and PNG/PDF figure) instead."
)
_EPILOG = (
    "Defaults: N = 2000, 5 packings to calibrate (seeds 0-4), 3 fresh packings to verify "
    "(seeds 5-7), k_S/k_N grid 0, 1e-2 ... 1e2, brentq to |d ln(k_S/k_N)| < 1e-6. "
    "Packings are cached in $MICROMACRO_CACHE or ~/.cache/micromacro/packings. "
    "Cost on 2 cores at N = 2000: about 0.7 s per solve at R_int/R <= 1.6, 3 s at 3, 7 s at 5 "
    "(a calibration needs about 13 solves per packing). "
    "For a quick --map use --n 1300 --seeds 3 --alphas 0.01:100:5, or --from a stored study. "
    "Negative numbers may follow their flag (--E -30e9) or be joined to it (--E=-30e9)."
)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``calibrate`` subcommand."""
    p = sub.add_parser(
        "calibrate",
        help="k_N, k_S (with uncertainty) that give a target E and nu at R_int/R",
        description=_DESCRIPTION,
        epilog=_EPILOG,
    )
    _target_arguments(p)
    _run_arguments(p)
    # argparse takes "-30e9" for an option (its own pattern knows only -30 and -3.0):
    # widen it so that "--E -30e9" works as "--E=-30e9" does
    p._negative_number_matcher = _NEGATIVE_NUMBER
    p.set_defaults(func=run)


def _target_arguments(p: argparse.ArgumentParser) -> None:
    """What to calibrate: E, nu, R_int/R, packings, study source."""
    p.add_argument(
        "--E",
        type=float,
        default=None,
        help="target Young's modulus (any unit; k_N, k_S come out in it)",
    )
    p.add_argument("--nu", type=float, default=None, help="target Poisson ratio")
    p.add_argument(
        "--rint-ratio",
        default=None,
        help="R_int/R of the cutoff network (with --map: a comma-separated list, e.g. "
        "1.05,1.3,1.6,2,3,5); not with --network voronoi|laguerre",
    )
    p.add_argument(
        "--n",
        type=int,
        default=None,
        help="particles per packing (default 2000; with --from: the study's largest N)",
    )
    p.add_argument("--seeds", type=int, default=None, help="packings to calibrate on (default 5)")
    p.add_argument(
        "--verify-seeds",
        type=int,
        default=None,
        help="fresh packings to verify on (default 3; 0 skips)",
    )
    p.add_argument("--seed0", type=int, default=None, help="first calibration seed (default 0)")
    p.add_argument(
        "--from",
        dest="source",
        metavar="STUDY",
        default=None,
        help="interpolate the relation from a study output folder (its results.csv)",
    )
    _model_arguments(p)


def _model_arguments(p: argparse.ArgumentParser) -> None:
    """The model: grading, cross-section and link rules (issue 15)."""
    from micromacro.core.rules import AREA_RULES, LINK_RULES

    p.add_argument(
        "--psd",
        metavar="SPEC",
        default=None,
        help="grading of the packings, as in 'micromacro pack --psd' (uniform:FUZZ, "
        "lognormal:SIGMA, fuller:DMIN,DMAX[,Q], sieve:FILE, bidisperse:RATIO,FRACTION_LARGE); "
        "default: equal spheres",
    )
    p.add_argument(
        "--fraction",
        type=float,
        default=None,
        metavar="F",
        help="generated packings stop at packing fraction F with zero overlaps, as 'micromacro "
        "pack --fraction' (nu depends on it); default: jammed (phi ~ 0.643 for equal spheres)",
    )
    p.add_argument(
        "--aspect",
        default=None,
        metavar="LX:LY:LZ",
        help="generated packings in orthorhombic boxes with these edge ratios, as 'micromacro "
        "pack --aspect' (e.g. 1:1:2); default: cubes",
    )
    p.add_argument(
        "--area",
        default=None,
        metavar="RULE",
        help=f"link cross-section rule: {', '.join(AREA_RULES)} (default min, also with "
        "--engine yade-cpm, whose own rule it is)",
    )
    p.add_argument(
        "--link-rule",
        default=None,
        metavar="RULE",
        help=f"link kinematics: {', '.join(LINK_RULES)} (default paper; yade-cpm is YADE's "
        "default CPM; --engine yade-cpm or yade-cohfrict implies the engine's rule); "
        "--rint-ratio is then f of L <= f (R_i + R_j)",
    )
    p.add_argument(
        "--network",
        default="cutoff",
        help="link network: cutoff (default: links within R_int, needs --rint-ratio), "
        "voronoi or laguerre (one link per facet of the periodic tessellation, the lattice "
        "models; link rule facet or oofem-lattice, no --rint-ratio; with --from the "
        "study's rows of that network, with --map its one curve)",
    )
    from micromacro.cli.homogenize import add_min_area_arg, add_moment_args

    add_min_area_arg(p)
    add_moment_args(p)  # held fixed while k_S/k_N is solved for (issue 18)


def _run_arguments(p: argparse.ArgumentParser) -> None:
    """Outputs, the map, the cache and verbosity."""
    p.add_argument(
        "--json",
        metavar="OUT",
        default=None,
        help="write the result as JSON (the folder must exist)",
    )
    p.add_argument(
        "--map", action="store_true", help="write a calibration map instead of calibrating"
    )
    p.add_argument(
        "--alphas",
        default=None,
        help="--map: k_S/k_N values, comma-separated (inf allowed), or START:STOP:NUM for a "
        "log range (0 and inf are added); default 0, 17 values 1e-2..1e2, inf",
    )
    p.add_argument(
        "-o",
        "--out",
        default="calibration-map",
        help="--map: output folder (default calibration-map)",
    )
    p.add_argument(
        "--cache",
        default=None,
        help="packing cache folder (default $MICROMACRO_CACHE or ~/.cache/micromacro/packings)",
    )
    p.add_argument("--no-cache", action="store_true", help="do not cache packings")
    _engine_arguments(p)
    p.add_argument(
        "--quiet", action="store_true", help="print nothing but errors (no progress bars)"
    )


def _engine_arguments(p: argparse.ArgumentParser) -> None:
    """--engine, --engine-out, --packing (issue 17)."""
    p.add_argument(
        "--engine",
        metavar="ENGINE",
        default=None,
        help="also print the engine's own parameters for the calibrated model: yade-cpm "
        "(CpmMat young = k_N, poisson = k_S/k_N, detection factor, avoidGranularRatcheting), "
        "yade-cohfrict (per-interaction kn, ks, unp), oofem (latticelinearelastic e, a1, a2), "
        "lammps-bpm (bpm/rotational Kr, Ks, Kt, Kb per bond), pfc-pbond (PFC's pb_emod, "
        "pb_kratio; with --pb-rmul) or table (per-link Parquet and CSV); "
        "implies the engine's link rule and area (yade-cpm: yade-cpm and min; yade-cohfrict: "
        "yade-cohfrict) unless --link-rule/--area are given; warns when the engine does not "
        "run the calibrated rules",
    )
    p.add_argument(
        "--pb-rmul",
        type=float,
        default=None,
        metavar="LAMBDA",
        help="--engine pfc-pbond: PFC's bond radius multiplier (bond radius = LAMBDA*min(R1, "
        "R2)); the calibration holds the bond's moments kb_kn = kt_ks = LAMBDA^2",
    )
    p.add_argument(
        "--engine-out",
        metavar="FILE",
        default=None,
        help="--engine: write the parameters to FILE (table: FILE.parquet and FILE.csv)",
    )
    p.add_argument(
        "--packing",
        metavar="FILE",
        action="append",
        default=None,
        help="calibrate on this packing (any format of 'homogenize'; repeatable: one relation "
        "per packing, the spread over them) instead of generated ones, without verification; "
        "--engine table lists the links of the first (default: the first verification packing)",
    )


def _check_engine_args(args: argparse.Namespace) -> None:
    """Refuse bad --engine/--engine-out/--packing before any work."""
    from micromacro.engines import check_engine

    if args.engine is None:
        if args.engine_out:
            raise InputError(f"--engine-out {args.engine_out}: needs --engine")
        return
    check_engine(args.engine)
    if args.map:
        raise InputError("--engine translates one calibration; do not give it with --map")
    if args.network != "cutoff" and args.engine != "oofem":
        raise InputError(
            f"--engine {args.engine} runs cutoff networks, not --network {args.network}: of "
            "the engines only oofem (lattice3d) runs facet networks"
        )


def _check_packing_args(args: argparse.Namespace) -> None:
    """--packing FILE: files that exist, without the options of generated packings."""
    for path in args.packing or []:
        if not Path(path).is_file():
            raise InputError(f"--packing {path}: no such file")
    if not args.packing:
        return
    if args.map:
        raise InputError("--packing calibrates on the given packings; do not give it with --map")
    given = {"--seeds": args.seeds, "--seed0": args.seed0, "--verify-seeds": args.verify_seeds}
    for flag, value in given.items():
        if value:
            raise InputError(
                f"{flag} {value}: --packing calibrates on the given packings (no generated "
                "or fresh ones)"
            )


def _check_source_args(args: argparse.Namespace) -> None:
    """--from STUDY calibrates on the study's packings: refuse --seeds and --seed0, which
    were ignored (``--seeds 1 --from S`` used every packing of S, saying nothing)."""
    if not args.source:
        return
    for flag, value in {"--seeds": args.seeds, "--seed0": args.seed0}.items():
        if value is not None:
            raise InputError(
                f"{flag} {value}: --from uses the study's packings (all its seeds at that "
                "R_int/R and N); give no " + flag
            )


def _moments(args: argparse.Namespace) -> tuple[float, float]:
    """(kb_kn, kt_ks): from --pb-rmul (PFC's bond: both pb_rmul²), else the moment flags."""
    from micromacro.cli.homogenize import moments_from_args

    if args.pb_rmul is None:
        return moments_from_args(args.kb_kn, args.kt_ks, args.moment_law, None)
    from micromacro.engines.pfc import pb_moments

    if args.engine != "pfc-pbond":
        raise InputError("--pb-rmul is PFC's parallel-bond radius: give it with --engine pfc-pbond")
    if args.kb_kn is not None or args.kt_ks is not None or args.moment_law is not None:
        raise InputError(
            "--pb-rmul fixes kb_kn = kt_ks = pb_rmul^2: give no --kb-kn/--kt-ks/--moment-law"
        )
    m = pb_moments(args.pb_rmul)
    return m["kb_kn"], m["kt_ks"]


def _rules(args: argparse.Namespace) -> tuple[str, str]:
    """(link_rule, area): the user's, else the ones ``--engine`` runs, else paper and min."""
    from micromacro.engines import engine_rules

    implied = engine_rules(args.engine) if args.engine else {}
    if args.engine == "oofem" and args.network == "laguerre":
        implied = {"link_rule": "oofem-lattice"}  # lattice3d's contact on Laguerre facets
    link_rule = args.link_rule or implied.get("link_rule", "paper")
    return link_rule, args.area or implied.get("area", "min")


def _engine_output(args: argparse.Namespace, cal: Calibration) -> None:
    """Print (and with --engine-out write) the engine parameters of the calibration."""
    if args.engine is None:
        return
    packing = None
    if args.packing:
        from micromacro.io import read_packing

        packing = read_packing(args.packing[0])
    params = cal.for_engine(args.engine, packing)
    written = params.write(args.engine_out) if args.engine_out else []
    if not args.quiet:
        print(f"\nengine {args.engine}:")
        print(params.text.rstrip("\n"))
        for name in written:
            print(f"wrote {name}")


def _floats(text: str, what: str) -> list[float]:
    out = []
    for tok in str(text).split(","):
        tok = tok.strip()
        if not tok:
            continue
        try:
            out.append(float(tok))
        except ValueError as err:
            raise InputError(f"{what}: not a number: {tok!r}") from err
    if not out:
        raise InputError(f"{what}: give at least one value")
    return out


def _alphas(text: str | None) -> list[float] | None:
    if text is None:
        return None
    if ":" in text:
        parts = text.split(":")
        try:
            a, b, k = float(parts[0]), float(parts[1]), int(parts[2])
        except (ValueError, IndexError) as err:
            raise InputError(f"--alphas: expected START:STOP:NUM, got {text!r}") from err
        if not (0 < a < b) or k < 2:
            raise InputError(f"--alphas: need 0 < START < STOP and NUM >= 2, got {text!r}")
        import numpy as np

        return [0.0, *np.logspace(math.log10(a), math.log10(b), k).tolist(), math.inf]
    out = []
    for tok in (t.strip() for t in text.split(",")):
        if tok:
            try:
                out.append(parse_ks_kn(tok))
            except ValueError as err:
                raise InputError(f"--alphas: {err}") from err
    if not out:
        raise InputError("--alphas: give at least one value")
    return out


def _check_conflicts(args: argparse.Namespace) -> None:
    """Refuse options that would be ignored or that contradict each other."""
    if args.alphas is not None and not args.map:
        raise InputError(
            f"--alphas {args.alphas}: the k_S/k_N values of --map; a calibration finds "
            "k_S/k_N itself (give --map, or drop --alphas)"
        )
    if args.cache is not None and args.no_cache:
        raise InputError(f"--cache {args.cache} and --no-cache: give one of them")


def _check_outputs(args: argparse.Namespace) -> None:
    """Refuse, before any work, every output that cannot be written (or is an input)."""
    inputs = tuple(args.packing or ())
    if args.json:
        check_writable(args.json, "--json", inputs=inputs)
    if args.map:
        check_writable(args.out, "-o", folder=True)
    if args.engine_out and args.engine == "table":
        from micromacro.engines.table import table_paths

        for path in table_paths(args.engine_out):
            check_writable(path, "--engine-out", inputs=inputs)
    elif args.engine_out:
        check_writable(args.engine_out, "--engine-out", inputs=inputs)


def _write_json(path: str, obj: dict) -> None:
    try:
        with atomic_write(path, "w") as fh:
            fh.write(json.dumps(obj, indent=2, allow_nan=False) + "\n")
    except OSError as exc:
        raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from exc


def _pm(v: float | None, s: float | None, fmt: str = ".4g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    if s is None or not math.isfinite(s):
        return f"{v:{fmt}}"
    return f"{v:{fmt}} ± {s:.2g}"


def _pct(x: float | None) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{100 * x:+.2f} %"


def summary_text(cal: Calibration) -> str:
    """The console report of a calibration (what ``micromacro calibrate`` prints)."""
    from micromacro.calibration.options import model_label

    rc = cal.reachable
    src = f"from {cal.source}" if cal.source else "computed on demand"
    if cal.packings:
        src += f" on {', '.join(cal.packings)}"
    fraction = (cal.pack_options or {}).get("fraction")
    phi = "" if fraction is None else f", packings at phi = {fraction:g}"
    aspect = (cal.pack_options or {}).get("aspect")
    phi += "" if aspect is None else ", boxes " + ":".join(f"{v:g}" for v in aspect)
    phi += f", min_area = {cal.min_area:g}" if cal.min_area else ""
    m = len(cal.per_packing)
    seeds = "(the files given)" if cal.packings else f"(seeds {', '.join(map(str, cal.seeds))})"
    where = model_label(cal.network, cal.rint_ratio)
    lines = [
        f"micromacro {cal.version} calibrate: E = {cal.E:g}, nu = {cal.nu:g}, {where}",
        f"  model: psd = {cal.psd or 'none (equal spheres)'}, area = {cal.area}, "
        f"link_rule = {cal.link_rule}{phi}",
        f"  relation {src}: N = {cal.N}, {m} packing{'s' if m != 1 else ''} {seeds}, "
        f"brentq to |d ln(k_S/k_N)| < {cal.tolerance['xtol_ln_alpha']:g}",
        f"  reachable at {where}: -1 < nu <= {rc['nu_max']:.4f} "
        f"(nu at k_S/k_N = {rc['nu_max_alpha']:g}, smallest over packings; "
        f"mean {rc['nu_max_mean']:.4f})",
        "calibrated (mean ± std over packings; std of the mean = std/sqrt(n)):",
        f"  k_S/k_N = {_pm(cal.ks_kn, cal.ks_kn_std, '.5g')}",
        f"  k_N     = {_pm(cal.kn, cal.kn_std)}",
        f"  k_S     = {_pm(cal.ks, cal.ks_std)}",
    ]
    for k, p in enumerate(cal.per_packing):
        label = f"file {k + 1:>3d}" if cal.packings else f"seed {p['seed']:>3d}"
        lines.append(
            f"    {label}: k_S/k_N = {p['ks_kn']:.5g}, E/k_N = {p['E_kn']:.5g}, "
            f"k_N = {p['kn']:.4g}, k_S = {p['ks']:.4g}  (phi = {p['packing_fraction']:.4f}, "
            + (f"{p['evaluations']} solves)" if cal.method != "study" else "interpolated)")
        )
    lines += _analytic_lines(cal.analytic) + _verification_lines(cal)
    lines.append(f"time: {cal.timings['total']:.1f} s")
    return "\n".join(lines)


def _analytic_lines(a: dict) -> list[str]:
    if a.get("kn") is None:
        return [f"analytic (eq. 16-17): no solution ({a.get('note', '')})"]
    dd = a["diff"]
    return [
        f"analytic (eq. 16-17 with the packings' mean A*sum(L)/3V = {a['prefactor']:.5g}):",
        f"  k_S/k_N = {a['ks_kn']:.5g}, k_N = {a['kn']:.4g}, k_S = {a['ks']:.4g}",
        f"  numerical vs analytic: k_S/k_N {_pct(dd['ks_kn'])}, k_N {_pct(dd['kn'])}, "
        f"k_S {_pct(dd['ks'])}",
    ]


def _verification_lines(cal: Calibration) -> list[str]:
    v = cal.verified
    if cal.packings:
        return ["verification: none (calibrated on the given packings; no fresh ones of them)"]
    if not v["seeds"]:
        return ["verification: skipped (--verify-seeds 0)"]
    k = len(v["seeds"])
    return [
        f"verification on {k} fresh packing{'s' if k != 1 else ''} "
        f"(seeds {', '.join(map(str, v['seeds']))}, N = {v['N']}), mean ± std:",
        f"  E  = {_pm(v['E_mean'], v['E_std'])}   (target {cal.E:g}, {_pct(v['E_rel_error'])})",
        f"  nu = {_pm(v['nu_mean'], v['nu_std'], '.4f')}   (target {cal.nu:g}, "
        f"difference {v['nu_error']:+.4f})",
    ]


def run(args: argparse.Namespace) -> int:
    """Calibrate (or, with --map, write a calibration map); print the report."""
    from micromacro import calibration as cal_mod
    from micromacro.calibration.options import check_model

    _check_conflicts(args)
    _check_engine_args(args)
    _check_packing_args(args)
    _check_source_args(args)
    _check_outputs(args)
    link_rule, area = _rules(args)
    args.model = check_model(args.psd, area, link_rule, args.network, args.min_area)
    rs = _rint_values(args)
    if args.map:
        return _run_map(args)
    if args.E is None or args.nu is None:
        raise InputError("give --E and --nu (the target constants), or --map")
    if len(rs) != 1:
        raise InputError("--rint-ratio: give one value to calibrate (a list only with --map)")
    kb_kn, kt_ks = _moments(args)
    cal = cal_mod.calibrate(
        args.E,
        args.nu,
        rs[0],
        n=args.n,
        seeds=5 if args.seeds is None else args.seeds,
        verify_seeds=3 if args.verify_seeds is None else args.verify_seeds,
        source=args.source,
        seed0=args.seed0 or 0,
        cache=False if args.no_cache else args.cache,
        progress=not args.quiet,
        kb_kn=kb_kn,
        kt_ks=kt_ks,
        fraction=args.fraction,
        aspect=args.aspect,
        packings=args.packing,
        **args.model,
    )
    if args.json:
        _write_json(args.json, cal.to_dict())
    if not args.quiet:
        print(summary_text(cal))
        if args.json:
            print(f"wrote {args.json}")
    _engine_output(args, cal)
    return 0


def _rint_values(args: argparse.Namespace) -> list[float | None]:
    """The --rint-ratio values: needed by the cutoff network, refused by a tessellation."""
    if args.network == "cutoff":
        if args.rint_ratio is None:
            raise InputError("--rint-ratio is required for the cutoff network")
        return list(_floats(args.rint_ratio, "--rint-ratio"))
    if args.rint_ratio is not None:
        raise InputError(f"--network {args.network} takes no --rint-ratio (links are facets)")
    return [None]


def _run_map(args: argparse.Namespace) -> int:
    """``--map``: the table (summary and per packing) and its figure into ``--out``."""
    from micromacro import calibration as cal_mod
    from micromacro.calibration.options import packing_options

    if args.E is not None or args.nu is not None:
        raise InputError("--map writes the relation for every nu; do not give --E/--nu with it")
    rs = _rint_values(args)  # [None]: a tessellation network's one curve
    t0 = time.perf_counter()
    out = Path(args.out)
    if args.source:
        if args.fraction is not None or args.aspect is not None:
            which = "--fraction" if args.fraction is not None else "--aspect"
            raise InputError(f"{which}: --from uses the study's packings")
        df, raw = cal_mod.calibration_map_from_study(
            args.source, _given(rs), n=args.n, return_raw=True, **args.model
        )
    else:
        df, raw = cal_mod.calibration_map(
            _given(rs),
            n=2000 if args.n is None else args.n,
            seeds=5 if args.seeds is None else args.seeds,
            alphas=_alphas(args.alphas),
            seed0=args.seed0 or 0,
            pack_options=packing_options(None, args.fraction, args.model["psd"], None, args.aspect)
            or None,
            cache=False if args.no_cache else args.cache,
            progress=not args.quiet,
            return_raw=True,
            **args.model,
        )
    out.mkdir(parents=True, exist_ok=True)
    tables = [out / "calibration_map.csv", out / "calibration_map_raw.csv"]
    for table, path in zip((df, raw), tables):
        with atomic_write(path, "w", newline="") as fh:
            table.to_csv(fh, index=False)
    files = cal_mod.plot_calibration_map(df, out / "calibration_map")
    if args.json:
        made = {"table": str(tables[0]), "raw": str(tables[1]), "figures": files}
        _write_json(
            args.json, made | {"rint_ratio": _given(rs) or None, "rows": len(df), **args.model}
        )
    if not args.quiet:
        _print_map(df, rs, [*tables, *files], time.perf_counter() - t0)
    return 0


def _given(rs: list[float | None]) -> list[float]:
    """The R_int/R list of a cutoff map; empty for a tessellation network's ([None])."""
    return [r for r in rs if r is not None]


def _print_map(df: Any, rs: list[float | None], written: list, seconds: float) -> None:
    which = df["network"].iloc[0] if "network" in df and len(df) else "cutoff"
    given = ", ".join(f"{r:g}" for r in _given(rs))
    print(
        f"calibration map for {f'R_int/R = {given}' if given else f'the {which} network'} "
        f"(N = {', '.join(str(int(n)) for n in sorted(df['N'].unique()))}, "
        f"{int(df['n_packings'].max())} packings per point, {seconds:.1f} s):"
    )
    for name in written:
        print(f"  wrote {name}")
    for r, g in df.groupby("rint_ratio", dropna=False):
        g0 = g[g["ks_kn"] == 0]
        if len(g0):
            at = f"R_int/R = {r:g}" if r == r else f"the {which} network"
            print(f"  {at}: nu max (k_S = 0) = {float(g0['nu_mean'].iloc[0]):.4f}")
