"""``micromacro export-oofem``: an OOFEM deck of a link model, optionally run and compared.

micromacro export-oofem PACKING [--network N] [--rint-ratio F] [--link-rule RULE]
                        --kn KN --ks KS [--kb-kn X --kt-ks Y] -o case.in [--run]
oofem -f case.in
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from micromacro.conventions import cell_arg
from micromacro.util import atomic_write, check_writable

_DESCRIPTION = (
    "Write an OOFEM input deck (run it with 'oofem -f case.in') of the link network of "
    "PACKING: LinearStatic, domain 3dLattice, lattice3d / lattice3dboundary elements, a "
    "control node whose six DOFs are the macroscopic strains, latticelinearelastic with "
    "e = k_N, a1 = k_S/k_N, a2 = the moment springs, six load cases of unit generalised "
    "forces on the control node. With --run, OOFEM (the 'oofem' package) runs it here, "
    "D_e is read back and compared with micromacro's; CASE.result.json holds both, and "
    "the exit status is 1 beyond --tolerance."
)
_EPILOG = (
    "OOFEM runs the link rules paper (and gap for equal radii) on cutoff networks, facet "
    "on Voronoi facets and oofem-lattice on any facets, in cubes and orthorhombic cells. "
    "The sphere models' section is a regular 8-gon of area A at the link midpoint. "
    "Install OOFEM with: pip install 'micromacro[oofem]' (CPython 3.11, Linux x86-64)."
)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``export-oofem`` subcommand."""
    from micromacro.cli.homogenize import add_moment_args, add_network_args, add_remeasure_args

    p = sub.add_parser(
        "export-oofem",
        help="an OOFEM deck of a packing's link model; --run re-measures D_e in OOFEM",
        description=_DESCRIPTION,
        epilog=_EPILOG,
    )
    p.add_argument("packing", help="packing file ('x y z r' text with '# cell C', LAMMPS, VTK)")
    add_network_args(p)
    p.add_argument("--kn", type=float, default=None, help="k_N (default 1; OOFEM's e)")
    p.add_argument("--ks", type=float, default=None, help="k_S; or --ks-kn")
    p.add_argument("--ks-kn", default=None, help="k_S/k_N (OOFEM's a1); instead of --ks")
    add_moment_args(p)
    p.add_argument(
        "--cell",
        type=cell_arg,
        default=None,
        help="the cell for files without one: C or 'LX,LY,LZ'",
    )
    p.add_argument("-o", "--output", required=True, help="the deck to write (case.in)")
    add_remeasure_args(p, "OOFEM", 1e-8)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the deck; with ``--run`` run it, compare, write CASE.result.json."""
    from micromacro.cli.homogenize import (
        moments_from_args,
        network_from_args,
        remeasure_status,
        stiffnesses_from_args,
    )
    from micromacro.engines.oofem import OofemModel, check_oofem, oofem_deck, remeasure
    from micromacro.errors import InputError
    from micromacro.io import read_packing

    kn, ks = stiffnesses_from_args(args.ks_kn, args.kn, args.ks)
    kb_kn, kt_ks = moments_from_args(
        args.kb_kn, args.kt_ks, args.moment_law, ks / kn if kn else None
    )
    model = OofemModel(kn, ks, kb_kn, kt_ks)
    network_from_args(args)
    if not args.tolerance > 0:
        raise InputError(f"--tolerance must be > 0, got {args.tolerance}")
    out = Path(check_writable(args.output, "-o", inputs=(args.packing,)))
    packing = read_packing(args.packing, cell=args.cell)
    net = network_from_args(args, packing)
    check_oofem(net)
    header = f"micromacro export-oofem {Path(args.packing).name}: {net!r}"
    deck = oofem_deck(packing, net, model, _output_name(out),
                      min_area=args.min_area, header=header)  # fmt: skip
    with atomic_write(out, "w") as fh:
        fh.write(deck)
    if not args.quiet:
        print(f"wrote {out}: N = {packing.n}, {net.count} links ({net.describe()}), "
              f"link rule {net.link_rule}, k_N = {kn:g}, k_S = {ks:g}, kb_kn = {kb_kn:g}")  # fmt: skip
        print(f"run it with: oofem -f {out} (an OOFEM build; the oofem wheel has no oofem "
              "command: --run runs the deck with it)")  # fmt: skip
    if not args.run:
        return 0
    result = remeasure(packing, net, model, str(out))
    result |= {"tolerance": args.tolerance, "deck": str(out), "packing": str(args.packing)}
    path = out.with_suffix(".result.json")
    with atomic_write(path, "w") as fh:
        json.dump(result, fh, indent=1)
    rel = result["relative_difference"]
    if not args.quiet:
        print(f"max|D - D_micromacro| / max|D_micromacro| = {rel:.3g} "
              f"(OOFEM {result['oofem_seconds']:.2f} s); wrote {path} "
              f"(OOFEM's own output: {out}.log)")  # fmt: skip
    return remeasure_status("OOFEM", rel, args.tolerance)


def _output_name(deck: Path) -> str:
    """The output file the deck names: CASE.out beside CASE.in, never the deck itself
    (``-o case.out`` had OOFEM write its output over the deck)."""
    name = deck.with_suffix(".out").name
    return name if name != deck.name else deck.name + ".out"
