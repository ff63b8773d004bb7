"""``micromacro export-yade``: a YADE script that re-measures D_e, E and ν of a packing.

micromacro export-yade PACKING --rint-ratio F --kn KN --ks KS [--link-rule yade-cpm]
                       [--area min] [--strain 1e-6] [--tolerance 1e-4] -o check.py
yade -n -x -j1 check.py [RESULT.json]
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from micromacro.conventions import cell_arg
from micromacro.util import atomic_write, check_writable

_DESCRIPTION = (
    "Write a self-contained YADE script (run it with 'yade -n -x -j1 check.py [OUT.json]') "
    "that builds the periodic cell of PACKING (embedded in the script), makes the links as "
    "micromacro does (L <= f*(R_i + R_j)) with the YADE law of the link rule, applies six "
    "small cell strains through O.cell.velGrad with damped relaxation, reads the Love-Weber "
    "stress and prints D_e, E and nu next to micromacro's (computed now and embedded), with "
    "the relative difference. The script exits 1 if they differ by more than --tolerance "
    "(max|D - D_mm| / max|D_mm|), 2 if YADE's links are not micromacro's or no equilibrium "
    "is found."
)
_EPILOG = (
    "Link rule -> YADE law: yade-cpm -> CPM (avoidGranularRatcheting=True, YADE's default), "
    "yade-cpm-noratchet -> CPM (False), yade-cohfrict -> CohFrict (True), gap -> CohFrict "
    "(False; = paper for equal spheres). CPM has the area rule min only. A 150-sphere packing "
    "takes about 6 s of YADE on one core."
)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``export-yade`` subcommand."""
    from micromacro.core.rules import AREA_RULES, LINK_RULES
    from micromacro.engines.check import CHECK_DEFAULTS

    p = sub.add_parser(
        "export-yade",
        help="a YADE script that re-measures D_e, E, nu of a packing and compares",
        description=_DESCRIPTION,
        epilog=_EPILOG,
    )
    p.add_argument("packing", help="packing file ('x y z r' text with '# cell C', LAMMPS, VTK)")
    p.add_argument("--rint-ratio", type=float, required=True, help="f of L <= f*(R_i + R_j)")
    p.add_argument("--kn", type=float, default=None, help="k_N (default 1; CPM's young)")
    p.add_argument("--ks", type=float, default=None, help="k_S; or --ks-kn")
    p.add_argument("--ks-kn", default=None, help="k_S/k_N (CPM's poisson); instead of --ks")
    p.add_argument(
        "--link-rule",
        default="yade-cpm",
        metavar="RULE",
        help=f"{', '.join(r for r in LINK_RULES if r != 'pfc-pbond')} (default yade-cpm: "
        "YADE's default CPM; paper only for equal spheres)",
    )
    p.add_argument("--area", default="min", metavar="RULE", help=f"{', '.join(AREA_RULES)}")
    p.add_argument(
        "--strain",
        type=float,
        default=CHECK_DEFAULTS["strain"],
        help="strain increment of the central differences (default 1e-6)",
    )
    p.add_argument(
        "--tolerance",
        type=float,
        default=CHECK_DEFAULTS["tolerance"],
        help="accepted max|D - D_mm| / max|D_mm| (default 1e-4)",
    )
    p.add_argument(
        "--cell",
        type=cell_arg,
        default=None,
        help="the cell for files without one: C, 'LX,LY,LZ' or the 9 numbers of a, b, c",
    )
    p.add_argument("-o", "--output", required=True, help="the script to write (check.py)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the check script; print what it holds and how to run it."""
    from micromacro.cli.homogenize import stiffnesses_from_args
    from micromacro.core.network import check_rint_ratio
    from micromacro.core.rules import check_rule
    from micromacro.engines.check import check_script
    from micromacro.io import read_packing

    kn, ks = stiffnesses_from_args(args.ks_kn, args.kn, args.ks)
    check_rint_ratio(args.rint_ratio)
    check_rule(args.link_rule, args.area)
    out = check_writable(args.output, "-o", inputs=(args.packing,))
    packing = read_packing(args.packing, cell=args.cell)
    text = check_script(
        packing,
        args.rint_ratio,
        kn,
        ks,
        link_rule=args.link_rule,
        area=args.area,
        strain=args.strain,
        tolerance=args.tolerance,
        source=Path(args.packing).name,
    )
    with atomic_write(out, "w") as fh:
        fh.write(text)
    if not args.quiet:
        print(
            f"wrote {out}: N = {packing.n}, f = {args.rint_ratio:g}, k_N = {kn:g}, k_S = {ks:g}, "
            f"link rule {args.link_rule} ({_law_name(args.link_rule, packing.equal_radii)}), "
            f"area {args.area}"
        )
        print(f"run it with: yade -n -x -j1 {out} [RESULT.json]")
        if shutil.which("yade") is None:
            print(
                "(yade is not on PATH: apt-get install -y yade on Debian/Ubuntu, see yade-dem.org)"
            )
    return 0


def _law_name(link_rule: str, equal_spheres: bool) -> str:
    """ "YADE CPM, avoidGranularRatcheting=True" and the like."""
    from micromacro.engines.check import law_of
    from micromacro.engines.model import ratchet_of, yade_rule

    law = law_of(link_rule, equal_spheres)  # InputError for paper on unequal spheres
    rule = yade_rule(link_rule, equal_spheres)
    name = "CPM" if law == "yade-cpm" else "CohFrict"
    return f"YADE {name}, avoidGranularRatcheting={ratchet_of(law, rule)}"
