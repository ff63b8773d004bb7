"""``micromacro quality PACKING [--cell CELL] [--gap-tol G] [--json OUT] [--quiet]``.

The quality report of any packing, the one ``micromacro pack`` writes for its own
(:func:`micromacro.generate.quality.quality_report`): packing fraction, contacts and
coordination with and without rattlers against the isostatic count, largest overlap,
links per particle, fabric eigenvalues, crystallinity, and whether the packing looks
periodic (contacts across the cell's faces against inner planes). For a packing brought
from YADE, LAMMPS or a spreadsheet, before calibrating on it.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from micromacro.conventions import cell_arg
from micromacro.errors import InputError
from micromacro.util import STDOUT, atomic_write, check_writable


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "quality",
        help="quality report of a packing: density, contacts, rattlers, isotropy, "
        "crystallinity, periodicity",
        description="The quality report micromacro pack writes, for any packing file: is it "
        "dense, jammed (z among non-rattlers against the isostatic count), isotropic (fabric "
        "eigenvalues 1/3), amorphous (Q6) and periodic (contacts across the cell's faces as "
        "across planes inside it)?",
    )
    p.add_argument("packing", help="packing file (any format micromacro homogenize reads)")
    p.add_argument(
        "--cell",
        type=cell_arg,
        default=None,
        help="the cell for files without one: C, 'LX,LY,LZ' or the 9 numbers of a, b, c",
    )
    p.add_argument(
        "--gap-tol", default=None, help="contact gap tolerance, in units of R (default 1e-4)"
    )
    p.add_argument(
        "--json",
        metavar="OUT",
        default=None,
        help="write the report as JSON (- for standard output, the summary then on stderr)",
    )
    p.add_argument("--quiet", action="store_true", help="no summary (with --json)")
    p.set_defaults(func=run)


def _gap_tol(text: str | None) -> float:
    from micromacro.generate.quality import GAP_TOL

    if text is None:
        return GAP_TOL
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"--gap-tol must be a number >= 0, got {text!r}") from None
    if not value >= 0:
        raise InputError(f"--gap-tol must be a number >= 0, got {text!r}")
    return value


def run(args: argparse.Namespace) -> int:
    from micromacro.cli.pack import report_lines
    from micromacro.generate.quality import quality_report
    from micromacro.io import read_packing

    gap_tol = _gap_tol(args.gap_tol)
    out = None if args.json is None else Path(args.json)
    if out is not None:
        check_writable(out, "--json", inputs=(args.packing,), stdout=True)
    packing = read_packing(args.packing, cell=args.cell)
    report = quality_report(packing, gap_tol=gap_tol)
    if out is not None:
        with atomic_write(out, "w") as fh:
            json.dump(report, fh, indent=2, default=str)
            fh.write("\n")
    if not args.quiet:  # beside JSON on standard output (--json -), on stderr
        shown = sys.stderr if args.json == STDOUT else sys.stdout
        print(f"micromacro quality: {args.packing}  (N = {report['n']})", file=shown)
        print("\n".join(report_lines(report)), file=shown)
        if out is not None and args.json != STDOUT:
            print(f"  quality report     {out}", file=shown)
    sys.stdout.flush()
    return 0
