"""``micromacro export-lammps``: LAMMPS BPM files of a link model, optionally re-measured.

micromacro export-lammps PACKING --rint-ratio F --kn KN --ks KS [--kb-kn X --kt-ks Y]
                         -o DIR [--run]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from micromacro.conventions import cell_arg
from micromacro.util import atomic_write, check_writable

_DESCRIPTION = (
    "Write DIR/data.bpm (atom_style bpm/sphere atoms, the links of PACKING as bonds) and "
    "DIR/in.bpm (bond_style bpm/rotational break no smooth no normalize yes with Kr = k_N*A, "
    "Ks = k_S*A, Kb = k_B*I/L, Kt = k_T*J/L, one bond type per distinct set). With --run, "
    "LAMMPS (the 'lammps' package) re-measures D_e here: six strains of +-1e-4 by change_box "
    "... remap, damped relaxation of translations and rotations, stress from the virial; "
    "DIR/result.json holds D_lammps and D_micromacro, and the exit status is 1 beyond "
    "--tolerance."
)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``export-lammps`` subcommand."""
    from micromacro.cli.homogenize import add_moment_args, add_network_args, add_remeasure_args

    p = sub.add_parser(
        "export-lammps",
        help="LAMMPS bpm/rotational files of a packing's links; --run re-measures D_e in LAMMPS",
        description=_DESCRIPTION,
        epilog="LAMMPS runs the paper rule (and gap for equal radii) on cutoff networks. "
        "Install it with: pip install 'micromacro[lammps]'.",
    )
    p.add_argument("packing", help="packing file ('x y z r' text with '# cell C', LAMMPS, VTK)")
    add_network_args(p)
    p.add_argument("--kn", type=float, default=None, help="k_N (default 1)")
    p.add_argument("--ks", type=float, default=None, help="k_S; or --ks-kn")
    p.add_argument("--ks-kn", default=None, help="k_S/k_N; instead of --ks")
    add_moment_args(p)
    p.add_argument("--cell", type=cell_arg, default=None, help="the cell for files without one")
    p.add_argument("-o", "--output", required=True, help="the directory to write")
    add_remeasure_args(p, "LAMMPS", 1e-4)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the files; with ``--run`` re-measure, compare, write DIR/result.json."""
    from micromacro.cli.homogenize import (
        moments_from_args,
        network_from_args,
        remeasure_status,
        stiffnesses_from_args,
    )
    from micromacro.core.checks import check_stiffnesses
    from micromacro.engines.lammps import check_lammps, lammps_files, remeasure
    from micromacro.errors import InputError
    from micromacro.io import read_packing

    kn, ks = check_stiffnesses(*stiffnesses_from_args(args.ks_kn, args.kn, args.ks))
    if not kn > 0:
        raise InputError("export-lammps needs k_N > 0 (Kr = k_N*A)")
    kb_kn, kt_ks = moments_from_args(args.kb_kn, args.kt_ks, args.moment_law, ks / kn)
    network_from_args(args)
    if not args.tolerance > 0:
        raise InputError(f"--tolerance must be > 0, got {args.tolerance}")
    check_writable(args.output, "-o", folder=True)
    packing = read_packing(args.packing, cell=args.cell)
    net = network_from_args(args, packing)
    check_lammps(net)
    out = Path(args.output)
    k = {"kn": kn, "ks": ks, "kb_kn": kb_kn, "kt_ks": kt_ks}
    files = lammps_files(packing, net, kn, ks, kb_kn, kt_ks, out)
    if not args.quiet:
        print(f"wrote {', '.join(map(str, files))}: N = {packing.n}, {net.count} bonds "
              f"({net.describe()}), k_N = {kn:g}, k_S = {ks:g}, kb_kn = {kb_kn:g}, "
              f"kt_ks = {kt_ks:g}")  # fmt: skip
        print(f"use it with: include in.bpm (in {out}), then your fixes and runs")
    if not args.run:
        return 0
    if not args.quiet and sys.stderr.isatty():  # LAMMPS takes 15-25 s at N = 600: say so
        print("LAMMPS: straining the cell six times and minimising (about 20 s per 600 "
              "spheres) ...", file=sys.stderr, flush=True)  # fmt: skip
    result = remeasure(packing, net, k, out)
    result |= {"tolerance": args.tolerance, "packing": str(args.packing)}
    path = out / "result.json"
    with atomic_write(path, "w") as fh:
        json.dump(result, fh, indent=1)
    rel = result["relative_difference"]
    if not args.quiet:
        print(f"max|D - D_micromacro| / max|D_micromacro| = {rel:.3g} "
              f"(LAMMPS {result['lammps_seconds']:.1f} s); wrote {path}")  # fmt: skip
    return remeasure_status("LAMMPS", rel, args.tolerance)
