"""``micromacro study FILE.toml -o OUT [--scheduler S] [--workers N] [--force] [--quiet]``.

Runs (or resumes) a parameter study on Dask and writes OUT/results.csv,
results.parquet, summary.csv, failures.csv and OUT/figures/ (see
:mod:`micromacro.studies` for the TOML schema). Exit status 0 when every point is ok,
1 when some failed (named in OUT/failures.csv), 2 for a bad study file or argument.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "study",
        help="run a parameter study (sweep of N, R_int/R, k_S/k_N) on Dask, with tables and figures",
        description="Run or resume the study described by a TOML file: packings, link networks and "
        "homogenizations as Dask tasks, every result stored at once (a rerun computes only "
        "what is missing), then results.csv/.parquet, summary.csv and the paper's figures.",
    )
    p.add_argument("study", metavar="FILE.toml", help="study file (see examples/paper.toml)")
    p.add_argument(
        "-o",
        "--out",
        required=True,
        metavar="OUT",
        help="output folder (result store, tables, figures)",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="S",
        help="'local' (default: a LocalCluster, one single-threaded worker per core), "
        "'synchronous' (in this process, for debugging) or tcp://host:port of a running "
        "Dask scheduler (its workers must see OUT)",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="number of local workers (default: the number of cores)",
    )
    p.add_argument(
        "--retry-failed",
        action="store_true",
        help="also recompute points stored as failed (e.g. singular networks)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="run even if OUT holds a different study (its tables and study.toml are "
        "replaced; the stored points are kept and reused); the same study always resumes",
    )
    p.add_argument("--no-plots", action="store_true", help="do not draw the figures at the end")
    p.add_argument(
        "--check", action="store_true", help="only validate the study file and print its size"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar or messages (errors only)")
    p.set_defaults(func=run)


def _print_check(spec) -> None:
    for sw in spec.sweeps:
        model = "".join(f" {k}={v}" for k, v in sw.model_axes().items())
        print(
            f"sweep {sw.name}: N={list(sw.N)} rint_ratio={list(sw.rint_ratio)}{model} "
            f"{len(sw.ks_kn)} ks_kn values, {len(sw.seeds)} seeds -> {sw.n_points} points; "
            f"figures {', '.join(sw.figures) or '-'}"
        )
    print(f"study {spec.name}: {spec.n_points} distinct points")


def run(args: argparse.Namespace) -> int:
    """Run the study; exit 1 if any of its points failed (after writing tables and figures)."""
    from micromacro.errors import InputError
    from micromacro.studies import load_study, run_study
    from micromacro.util import check_writable

    spec = load_study(args.study)
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be >= 1, got {args.workers}")
    if args.check:
        _print_check(spec)
        return 0
    check_writable(args.out, "-o", folder=True)
    df = run_study(
        spec,
        args.out,
        scheduler=args.scheduler,
        quiet=args.quiet,
        workers=args.workers,
        retry_failed=args.retry_failed,
        force=args.force,
    )
    if not args.no_plots:
        from micromacro.plotting.study import plot_study

        manifest = plot_study(args.out, reuse=True)  # a rerun that added nothing keeps them
        if not args.quiet:
            made = [k for k, v in manifest.items() if v.get("files")]
            skipped = [f"{k} ({v.get('skipped', 'no data')})" for k, v in manifest.items()
                       if not v.get("files")]  # fmt: skip
            print(
                f"micromacro: figures {', '.join(made) or 'none'} in {args.out}/figures"
                + (f"; skipped: {'; '.join(skipped)}" if skipped else ""),
                file=sys.stderr,
            )
    run = df.attrs["run"]
    if run["points_failed"]:
        print(
            f"micromacro: error: {run['points_failed']} of {run['points']} points failed; "
            f"see {Path(args.out) / 'failures.csv'}",
            file=sys.stderr,
        )
        return 1
    return 0
