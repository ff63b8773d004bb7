"""``micromacro plot OUT``: draw the paper's figures from a study's output folder."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plot",
        help="draw the paper's figures (fig2, fig3, fig5-fig9) from a study's output folder",
        description="Read OUT/results.parquet (or .csv) and OUT/study.json and write "
        "OUT/figures/fig*.png and .pdf.",
    )
    p.add_argument("out", metavar="OUT", help="output folder of 'micromacro study'")
    p.add_argument(
        "--error",
        choices=("std", "ci95"),
        default="std",
        help="error bars: standard deviation over seeds (default) or 95%% confidence half-width",
    )
    p.add_argument(
        "--format",
        action="append",
        choices=("png", "pdf", "svg"),
        default=None,
        help="file format (repeatable; default png and pdf)",
    )
    p.add_argument("--dpi", type=int, default=300, help="resolution of the PNG files (default 300)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from micromacro.plotting.study import plot_study
    from micromacro.util import check_writable

    check_writable(Path(args.out) / "figures", "OUT", folder=True)
    manifest = plot_study(
        args.out, formats=tuple(args.format or ("png", "pdf")), error=args.error, dpi=args.dpi
    )
    if not args.quiet:
        for name, info in manifest.items():
            if info.get("files"):
                print(f"{name}: {', '.join(info['files'])}")
            else:
                print(f"{name}: skipped ({info.get('skipped', 'no data')})", file=sys.stderr)
    return 0
