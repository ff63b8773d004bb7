"""``micromacro homogenize PACKING --rint-ratio F (--ks-kn A | --kn KN --ks KS) [--area RULE]
[--link-rule RULE] [--kb-kn X] [--kt-ks Y] [--moment-law PRESET] [--json OUT]``.

:func:`add_moment_args` and :func:`moments_from_args` are the moment-spring flags and
their reading, shared with ``micromacro calibrate``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from micromacro.conventions import VOIGT, cell_arg, parse_ks_kn
from micromacro.core.checks import MAX_MOMENT_RATIO
from micromacro.core.rules import FACET_RULES, LINK_RULES, MOMENT_LAWS
from micromacro.errors import InputError
from micromacro.util import STDOUT, atomic_write, check_writable, json_ready, kept_warnings

if TYPE_CHECKING:  # the parser is built without NumPy (tests/test_startup.py)
    import numpy as np


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "homogenize",
        help="macroscopic stiffness D_e and elastic constants of a periodic packing",
        description="Compute D_e of the periodic cell by a direct static solve, and E, nu, G, "
        "anisotropies, isotropic fit, affine bound (eq. 11) and theory (eq. 16-17).",
    )
    p.add_argument(
        "packing",
        help="packing file: 'x y z r' text with a '# cell C' line, "
        "or LAMMPS data (.data, .lmp; atom styles sphere, bpm/sphere, granular), LAMMPS "
        "dump (.dump, .lammpstrj: the last snapshot; LAMMPS's data.NAME and dump.NAME are "
        "recognised by content), CSV with named columns (.csv, .tsv), extended XYZ (.xyz, "
        "OVITO, ASE), VTK (.vtp, .vtu)",
    )
    add_network_args(p)
    p.add_argument(
        "--ks-kn",
        type=str,
        default=None,
        help="k_S/k_N (a number >= 0, or 'inf' for k_N = 0); k_N is --kn (default 1)",
    )
    p.add_argument(
        "--kn", type=float, default=None, help="k_N (default 1); with --ks instead of --ks-kn"
    )
    p.add_argument("--ks", type=float, default=None, help="k_S; with --kn instead of --ks-kn")
    p.add_argument(
        "--cell",
        type=cell_arg,
        default=None,
        help="the cell for files without a '# cell' line: C (cube), 'LX,LY,LZ' "
        "(orthorhombic) or the 9 numbers of the cell vectors a, b, c one after another: "
        "the columns of YADE's O.cell.hSize, which YADE prints row by row (in YADE: "
        "print(*[O.cell.hSize.col(k)[i] for k in range(3) for i in range(3)], sep=','))",
    )
    p.add_argument(
        "--form",
        choices=("symmetric", "eq20"),
        default="symmetric",
        help="form of the periodic shear terms: the paper's eq. 20 or the symmetric strain (the "
        "same D_e, except the shear rows under yade-cpm and yade-cpm-noratchet, whose stress "
        "is not symmetric: symmetric is the symmetrised stress YADE measures)",
    )
    p.add_argument(
        "--solver",
        choices=("auto", "direct", "amg", "sa", "jacobi", "dense"),
        default="auto",
        help="linear solver of the periodic cell: sparse LU (direct), AMG-preconditioned CG "
        "(amg), threaded multigrid CG on all six strains at once (sa), block-Jacobi CG "
        "(jacobi), dense pseudo-inverse (dense, at most 1000 particles); auto picks by size: direct "
        "up to 150 particles, sa above (default: auto)",
    )
    p.add_argument(
        "--threads",
        type=int,
        default=None,
        help="threads of the sa solver (the same D_e on any count; default: one per idle "
        "core from 5000 particles)",
    )
    add_moment_args(p)
    p.add_argument(
        "--json",
        metavar="OUT",
        default=None,
        help="write the results as JSON (- for standard output, the summary then on stderr)",
    )
    p.add_argument(
        "--vtk",
        metavar="FILE",
        default=None,
        help="write the link network as VTK PolyData (.vtp, opens in ParaView): particles "
        "with radius, links (periodic ones drawn to the image point) with length, area and "
        "the normal/shear forces FN_xx, FS_xx, ... under the six unit strains (or --strain), "
        "particle non-affine displacements u_xx and rotations phi_xx",
    )
    p.add_argument(
        "--strain",
        metavar="E",
        default=None,
        help="with --vtk: one strain exx,eyy,ezz,gyz,gzx,gxy (engineering shear) instead of "
        "the six unit strains (arrays FN, FS, u, phi); write --strain=-1e-3,0,0,0,0,0 when "
        "it starts with a minus",
    )
    p.add_argument(
        "--plot",
        metavar="FIG",
        default=None,
        help="draw the directional Young's modulus E(n) over all directions and in the "
        "coordinate planes (.png, .pdf or .svg): how anisotropic D_e is, whatever the axes",
    )
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=run)


def add_network_args(p: argparse.ArgumentParser) -> None:
    """The flags ``--network``, ``--rint-ratio``, ``--min-area``, ``--area``, ``--link-rule``."""
    p.add_argument(
        "--network",
        default="cutoff",
        help="link network: cutoff (links within --rint-ratio, the default), voronoi or "
        "laguerre (one link per facet of the periodic Voronoi / Laguerre tessellation, "
        "area = facet area, contact at the facet centroid; no --rint-ratio)",
    )
    p.add_argument(
        "--rint-ratio",
        type=float,
        default=None,
        help="f >= 1: particles are linked iff L <= f*(R_i + R_j) (R_int/R for equal radii); "
        "needed by --network cutoff",
    )
    add_min_area_arg(p)
    p.add_argument(
        "--area",
        default=None,
        help="link cross-section: min (pi*min(R_i,R_j)^2, YADE CPM), mean (pi*((R_i+R_j)/2)^2) "
        "or harmonic (pi*(2R_iR_j/(R_i+R_j))^2); all pi*R^2 for equal radii (default: min)",
    )
    p.add_argument(
        "--link-rule",
        default=None,
        help="link kinematics: " + ", ".join(LINK_RULES) + " (paper: contact at the midpoint; "
        "gap: at the centre of the gap; yade-*: YADE's CPM and CohFrict laws, force-based, "
        "non-symmetric D_e; see micromacro.core.rules) (default: paper); for voronoi and "
        "laguerre networks " + ", ".join(FACET_RULES) + " (facet: at the facet centroid, "
        "the default; oofem-lattice: OOFEM lattice3d, centroid moved to the mid-plane)",
    )


def add_min_area_arg(p: argparse.ArgumentParser) -> None:
    """``--min-area F`` (checked by :func:`micromacro.core.tessellation.check_min_area`)."""
    p.add_argument(
        "--min-area",
        default=0.0,
        metavar="F",
        help="voronoi/laguerre: drop facets below F times the mean facet area, 0 <= F < 1 "
        "(default 0: every facet kept)",
    )


def network_from_args(args: argparse.Namespace, packing=None):
    """Check the network flags (before the packing is read); with ``packing``, its links."""
    from micromacro.core.network import check_network, check_rint_ratio, links
    from micromacro.core.rules import check_network_rule, check_rule
    from micromacro.core.tessellation import check_min_area

    check_network(args.network)
    args.min_area = check_min_area(args.min_area)
    if args.network == "cutoff":
        if args.rint_ratio is None:
            raise InputError("--network cutoff needs --rint-ratio F (f >= 1)")
        check_rint_ratio(args.rint_ratio)
        if args.min_area:
            raise InputError("--min-area is for --network voronoi or laguerre (facet areas)")
    check_network_rule(args.network, check_rule(args.link_rule or _rule0(args), "min")[0])
    if packing is None:
        return None
    return links(
        packing,
        args.rint_ratio,
        network=args.network,
        area=args.area,
        link_rule=args.link_rule,
        min_area=args.min_area,
    )


def add_remeasure_args(p: argparse.ArgumentParser, engine: str, tolerance: float) -> None:
    """``--run``, ``--tolerance`` and ``--quiet`` of the commands that re-measure D_e in an
    engine (export-oofem, export-lammps)."""
    p.add_argument("--run", action="store_true", help=f"re-measure D_e with {engine} and compare")
    p.add_argument(
        "--tolerance",
        type=float,
        default=tolerance,
        help="with --run: accepted max|D - D_micromacro| / max|D_micromacro| "
        f"(default {tolerance:g})",
    )
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")


def remeasure_status(engine: str, rel: float, tolerance: float) -> int:
    """The exit status of a re-measurement (export-oofem, export-lammps ``--run``): 0 when
    max|D - D_micromacro| / max|D_micromacro| = ``rel`` is within ``tolerance``, else 1
    with one line on stderr, also under ``--quiet``."""
    if rel <= tolerance:
        return 0
    print(
        f"micromacro: {engine}'s D_e differs from micromacro's by {rel:.3g} "
        f"(max|D - D_micromacro| / max|D_micromacro|), above --tolerance {tolerance:g}",
        file=sys.stderr,
    )
    return 1


def add_moment_args(p: argparse.ArgumentParser) -> None:
    """The flags ``--kb-kn``, ``--kt-ks`` and ``--moment-law`` (moment springs, issue 18)."""
    limit = (
        f"0 to {MAX_MOMENT_RATIO:g}: rotations are locked from about 1e4, and beyond "
        f"{MAX_MOMENT_RATIO:g} the solve loses accuracy (default 0)"
    )
    p.add_argument(
        "--kb-kn",
        type=float,
        default=None,
        help=f"bending springs k_B/k_N: moments k_B*(I/L)*theta_b, I = A^2/(4 pi); {limit}",
    )
    p.add_argument(
        "--kt-ks",
        type=float,
        default=None,
        help=f"twisting springs k_T/k_S: moments k_T*(J/L)*theta_t, J = A^2/(2 pi); {limit}",
    )
    presets = ", ".join(f"{k}:{v}" if v else k for k, v in MOMENT_LAWS.items())
    p.add_argument(
        "--moment-law",
        default=None,
        metavar="PRESET",
        help=f"kb_kn, kt_ks from an engine's parameters: {presets} "
        "(exact cases in micromacro.core.rules; instead of --kb-kn/--kt-ks)",
    )


def moments_from_args(
    kb_kn: float | None,
    kt_ks: float | None,
    moment_law: str | None,
    ks_kn: float | None,
    area: float | None = None,
) -> tuple[float, float]:
    """(kb_kn, kt_ks) from ``--kb-kn/--kt-ks`` or ``--moment-law`` (default 0, 0).

    ``ks_kn`` is the model's k_S/k_N (``inf`` for k_N = 0), ``area`` the common link
    cross-section (``lammps-bpm``). A preset that fixes k_S/k_N (``lammps-bpm``,
    ``oofem-lattice``) must agree with ``ks_kn``: InputError otherwise. ``ks_kn=None``
    (``micromacro calibrate``, which solves for k_S/k_N) accepts only ``none``: the
    presets' ratios depend on k_S/k_N (YADE's kr, ktw scale with ks; OOFEM's and LAMMPS's
    fix it), so they cannot be held fixed while it is solved for.
    """
    from micromacro.core.checks import check_moments
    from micromacro.core.rules import moment_ratios

    if moment_law is None:
        return check_moments(kb_kn or 0.0, kt_ks or 0.0)
    if kb_kn is not None or kt_ks is not None:
        raise InputError("give either --moment-law or --kb-kn/--kt-ks, not both")
    if ks_kn is None:
        if moment_law.partition(":")[0] != "none":
            raise InputError(
                f"--moment-law {moment_law}: calibrate holds k_B/k_N and k_T/k_S fixed while it "
                "solves for k_S/k_N, on which the presets' ratios depend; give --kb-kn/--kt-ks"
            )
        ks_kn = 0.0
    ratios = moment_ratios(moment_law, ks_kn, area)
    implied = ratios.get("ks_kn")
    if implied is not None and not math.isclose(implied, ks_kn, rel_tol=1e-9):
        raise InputError(
            f"--moment-law {moment_law} implies ks/kn = {implied:g}, but ks/kn = {ks_kn:g}: "
            f"give --ks-kn {implied:g}"
        )
    return check_moments(ratios["kb_kn"], ratios["kt_ks"])


def stiffnesses_from_args(
    ks_kn: str | None, kn: float | None, ks: float | None
) -> tuple[float, float]:
    """(kn, ks) from ``--ks-kn A [--kn KN]`` or ``--kn KN --ks KS``; A = inf means kn = 0, ks = 1."""
    if ks_kn is not None:
        if ks is not None:
            raise InputError("give either --ks-kn or --ks, not both")
        try:
            ratio = parse_ks_kn(ks_kn)
        except ValueError as err:
            raise InputError(f"--ks-kn must be a number >= 0 or 'inf', got {ks_kn!r}") from err
        if math.isinf(ratio):
            if kn not in (None, 0.0):
                raise InputError(
                    "--ks-kn inf means k_N = 0; give --ks for the shear stiffness, not --kn"
                )
            return 0.0, 1.0
        kn = 1.0 if kn is None else kn
        return kn, ratio * kn
    if ks is None:
        raise InputError("give --ks-kn RATIO, or --kn KN --ks KS")
    return (1.0 if kn is None else kn), ks


def _fmt_matrix(D: np.ndarray) -> str:
    import numpy as np

    labels = VOIGT
    scale = np.abs(D).max() or 1.0
    lines = ["        " + "".join(f"{lab:>12s}" for lab in labels)]
    for lab, row in zip(labels, D):
        lines.append(
            f"    {lab:>4s}"
            + "".join(f"{v:12.5g}" if abs(v) > 1e-12 * scale else f"{0:12d}" for v in row)
        )
    return "\n".join(lines)


def _cell_text(inp: dict) -> str:
    """``C = 10`` for a cube, the edges or the cell vectors a, b, c otherwise."""
    if not isinstance(inp["C"], list):
        return f"C = {inp['C']:.6g}"
    H = inp["H"]
    if inp.get("cell_kind") == "orthorhombic":
        return "L = " + " x ".join(f"{H[k][k]:.6g}" for k in range(3))
    vectors = ("(" + ", ".join(f"{H[r][c]:.6g}" for r in range(3)) + ")" for c in range(3))
    return "triclinic, a b c = " + " ".join(vectors)


def summary_text(res, path: str) -> str:
    d = res.to_dict()
    inp, lk, an, iso, th, tm = (
        d["input"],
        d["links"],
        d["anisotropy"],
        d["isotropic"],
        d["theory"],
        d["timings"],
    )
    if inp["kn"] == 0:  # values are in the unit of the given k_S (G/k_S only if k_S = 1)
        unit_text = "units of k_S (G/k_S; k_N = 0)" if inp["ks"] == 1 else (
            "the units of the given k_S (k_N = 0)")  # fmt: skip
    elif inp["kn"] == 1:
        unit_text = "units of k_N (E/k_N)"
    else:
        unit_text = "the units of the given k_N, k_S"

    def f(v, fmt=".5g"):
        return "n/a" if v is None else format(v, fmt)

    out = [
        f"micromacro {d['version']}: {path}",
        f"  N = {inp['N']}, cell {_cell_text(inp)}, R = {inp['R']:.6g}, "
        f"packing fraction = {inp['packing_fraction']:.4f}",
        f"  radii: number-mean {inp['R_number_mean']:.6g}, volume-mean {inp['R_volume_mean']:.6g}, "
        f"size ratio R_max/R_min = {inp['size_ratio']:.4g}",
        _network_line(inp, d["theory"]),
        f"  {_rint_text(inp)}kn = {inp['kn']:g}, ks = {inp['ks']:g}, ks/kn = {f(inp['ks_kn'], 'g') if inp['kn'] > 0 else 'inf'}",
        f"  links: {lk['count']} ({lk['per_particle']:.3f} per particle, coordination {lk['coordination']:.3f}, "
        f"{lk['periodic']} periodic); particles with 0/1/2 links: "
        f"{lk['particles_with_0']}/{lk['particles_with_1']}/{lk['particles_with_2']}",
        *_tessellation_lines(lk),
        *_repeated_lines(lk),
        "D_e (units of kn, ks; Voigt xx yy zz yz zx xy, engineering shear):",
        _fmt_matrix(res.D),
        f"  relative asymmetry |D - D^T|/|D| = {d['asymmetry']:.2e}"
        + ("" if d["asymmetry"] else " (energy-based rule)"),
        f"orthotropic constants (C_e = D_e^-1, eq. 25), E and G in {unit_text}:",
        "  E_1, E_2, E_3    = " + ", ".join(f(v) for v in d["E"]) + f"   mean {f(d['E_mean'])}",
        "  nu_12,13,21,23,31,32 = "
        + ", ".join(f(v, ".4f") for v in d["nu"])
        + f"   mean {f(d['nu_mean'], '.4f')}",
        "  G_23, G_31, G_12 = " + ", ".join(f(v) for v in d["G"]) + f"   mean {f(d['G_mean'])}",
        f"anisotropy (eq. 26-29): dE/E = {f(an['dE_E'], '.3e')}, dnu/nu = {f(an['dnu_nu'], '.3e')}, "
        f"dG/G = {f(an['dG_G'], '.3e')}, Delta/D = {f(an['Delta_D'], '.3e')}",
        _directional_line(res.D, f),
        f"isotropic fit: E = {f(iso['E'])}, nu = {f(iso['nu'], '.4f')}, K = {f(iso['K'])}, G = {f(iso['G'])}",
        f"{_affine_label(inp['link_rule'])}: E = {f(d['affine']['E'])}, "
        f"nu = {f(d['affine']['nu'], '.4f')}",
        f"theory (eq. 16-17):    E = {f(th['E'])}, nu = {f(th['nu'], '.4f')}",
        *_moment_lines(inp),
        _solver_line(d["solver"]),
        "timings [s]: " + ", ".join(f"{k} {v:.3f}" for k, v in tm.items()),
    ]
    return "\n".join(out)


def _affine_label(link_rule: str) -> str:
    """The summary's name of ``affine``: eq. 11's bound, or a force-based rule's own."""
    if (LINK_RULES | FACET_RULES).get(link_rule, True):
        return "affine bound (eq. 11)"
    return "affine, the rule's own (shear scaled by beta = (R_i+R_j)/L; not a bound)"


def _moment_lines(inp: dict) -> list[str]:
    """The moment-spring line of the summary (none when both ratios are zero)."""
    kb, kt = inp.get("kb_kn", 0.0), inp.get("kt_ks", 0.0)
    if not (kb or kt):
        return []
    law = f" (--moment-law {inp['moment_law']})" if inp.get("moment_law") else ""
    return [
        f"moment springs: kb/kn = {kb:g}, kt/ks = {kt:g}{law}; the affine bound and "
        "eq. 16-17 do not include them (affine rotations are zero)"
    ]


def _solver_line(sv: dict) -> str:
    """The summary's solver line; for GMRES the forward and the adjoint solve separately
    (the adjoint is solved only to √rtol: D_e's error is the product of the two)."""
    if sv["name"] == "gmres":
        backend = (
            f"gap-rule {sv['backend']} preconditioner"
            if "backend" in sv
            else "gap-rule preconditioner"
        )
        threads = f", {sv['threads']} threads" if sv.get("threads", 1) > 1 else ""
        line = (
            f"solver: gmres ({backend}{threads}), iterations {sv['iterations']}, "
            f"max residual {max(sv['residuals'], default=0.0):.1e}"
        )
        if not sv.get("adjoint_residuals"):
            return line
        target = f" (target {sv['adjoint_rtol']:.0e})" if sv.get("adjoint_rtol") else ""
        return (
            f"{line}; adjoint iterations {sv['adjoint_iterations']}, max residual "
            f"{max(sv['adjoint_residuals']):.1e}{target}"
        )
    threads = f", {sv['threads']} threads" if sv.get("threads", 1) > 1 else ""
    return (
        f"solver: {sv['name']}{threads}, CG iterations {sv['iterations']}, "
        f"max residual {max(sv['residuals']):.1e}"
    )


def _directional_line(D, f) -> str:
    """E(n) over all directions (2000): its range and spread (core.elastic)."""
    from micromacro.core.elastic import directional_range

    r = directional_range(D)
    spread = None if math.isnan(r["spread"]) else r["spread"]
    return (
        f"  E(n) over all directions: min {f(r['min'])}, max {f(r['max'])}, "
        f"(max - min)/mean = {f(spread, '.3e')}" + (" (--plot draws it)" if spread else "")
    )


def _check_outputs(args: argparse.Namespace) -> None:
    """--strain needs --vtk; --vtk and --plot writable with a known format: checked before any work."""
    if args.strain is not None:
        if not args.vtk:
            raise InputError("--strain needs --vtk FILE")
        from micromacro.core.fields import parse_strain

        parse_strain(args.strain)
    if args.vtk:
        if not str(args.vtk).lower().endswith(".vtp"):
            raise InputError(f"--vtk {args.vtk}: the network is written as VTK PolyData: use .vtp")
        check_writable(args.vtk, "--vtk", inputs=(args.packing,))
    if args.plot:
        from micromacro.plotting.directional import FORMATS  # no matplotlib at import

        ext = Path(args.plot).suffix.lower()
        if ext.lstrip(".") not in FORMATS:
            raise InputError(
                f"--plot {args.plot}: figure format {ext or '(none)'!r}; use .png, .pdf or .svg"
            )
        check_writable(args.plot, "--plot", inputs=(args.packing,))


def _homogenize(args: argparse.Namespace, net, kn: float, ks: float, positions: np.ndarray):
    """homogenize with the flags' form, solver and moment springs (``input`` records a preset)."""
    from micromacro.core.homogenization import homogenize

    ks_kn = ks / kn if kn > 0 else math.inf
    kb_kn, kt_ks = moments_from_args(
        args.kb_kn, args.kt_ks, args.moment_law, ks_kn, net.common_area
    )
    res = homogenize(
        net,
        kn,
        ks,
        form=args.form,
        solver=args.solver,
        positions=positions,
        kb_kn=kb_kn,
        kt_ks=kt_ks,
        threads=args.threads,
    )
    if args.moment_law:
        res.input["moment_law"] = args.moment_law
    return res


def _write_json(path: str, payload: dict) -> None:
    """The results as JSON, written atomically; one-line error if the file cannot be written."""
    text = json.dumps(payload, indent=2)
    try:
        with atomic_write(path, "w") as fh:
            fh.write(text + "\n")
    except OSError as err:
        raise InputError(f"{path}: cannot write ({err.strerror or err})") from err


def _rule0(args: argparse.Namespace) -> str:
    """The default link rule of the network."""
    return "paper" if args.network == "cutoff" else "facet"


def _repeated_lines(lk: dict) -> list[str]:
    """A note for a small cell (some pairs linked at several images)."""
    if not lk.get("repeated_pairs"):
        return []
    return [
        "  small cell: some pairs are linked at several images (or a particle to its own); "
        "D_e is that of the cell tiled until each pair has one image (YADE, LAMMPS and OOFEM "
        "cannot run such a cell)"
    ]


def _network_line(inp: dict, theory: dict) -> str:
    """The summary's line on the link network and its rules."""
    network = inp.get("network", "cutoff")
    if network == "cutoff":
        return (
            f"  link rule {inp['link_rule']}, area rule {inp['area']} "
            "(linked iff L <= f*(R_i + R_j), f = rint_ratio)"
        )
    kept = (
        f" (facets below {inp['min_area']:g} x the mean area dropped)"
        if inp.get("min_area")
        else ""
    )
    return (
        f"  {network} network: one link per facet (A = facet area){kept}, link rule "
        f"{inp['link_rule']}; geometry check sum(A L)/3V = {theory['geometry_ratio']:.12g}"
    )


def _tessellation_lines(links: dict) -> list[str]:
    """The quality report of a facet network (none for a cutoff network)."""
    from micromacro.core.tessellation import report_text

    return [report_text(links["tessellation"])] if "tessellation" in links else []


def _rint_text(inp: dict) -> str:
    r = inp.get("rint_ratio")
    return "" if r is None else f"rint_ratio = {r:g}, "


def run(args: argparse.Namespace) -> int:
    """``micromacro homogenize``: one cell per process, so small cells run on the NumPy
    kernels (:mod:`micromacro.core.kernel_set`: no Numba start-up)."""
    from micromacro.core.kernel_set import numpy_kernels

    with numpy_kernels():
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    with kept_warnings() as shown:  # the JSON record keeps them
        return _run_kept(args, shown)


def _run_kept(args: argparse.Namespace, shown: list[str]) -> int:
    # the core loads here, before the clock starts: the timings are the stages' own
    from micromacro.core.checks import check_stiffnesses
    from micromacro.io import read_packing

    t0 = time.perf_counter()
    kn, ks = stiffnesses_from_args(args.ks_kn, args.kn, args.ks)
    check_stiffnesses(kn, ks)
    if args.plot and kn == 0:
        raise InputError("--plot: with k_N = 0 E(n) is 0 in every direction: nothing to draw")
    network_from_args(args)
    if args.json:
        check_writable(args.json, "--json", inputs=(args.packing,), stdout=True)
    _check_outputs(args)
    packing = read_packing(args.packing, cell=args.cell)
    t1 = time.perf_counter()
    loud = not args.quiet and packing.n >= 20_000  # stage messages on long work

    def stage(text: str) -> None:
        if loud:
            print(
                f"micromacro: {text} ({time.perf_counter() - t0:.1f} s)",
                file=sys.stderr,
                flush=True,
            )

    stage(f"read {packing.n} particles; finding links")
    net = network_from_args(args, packing)
    t2 = time.perf_counter()
    stage(f"{net.count} links; assembling and solving the periodic cell")
    res = _homogenize(args, net, kn, ks, packing.positions)
    res.timings = {
        "read": t1 - t0,
        "links": t2 - t1,
        **res.timings,
        "total": time.perf_counter() - t0,
    }
    res.input["file"] = str(args.packing)
    if args.vtk:
        stage("writing the link network and its forces to VTK")
        from micromacro.io.network_vtk import write_result_vtk

        write_result_vtk(args.vtk, res, packing, net, strain=args.strain, solver=args.solver)
    if args.json:
        from micromacro.core.elastic import directional_range

        extra = {"E_directions": json_ready(directional_range(res.D)), "warnings": list(shown)}
        _write_json(args.json, {**res.to_dict(), **extra})
    if args.plot:
        _plot(args, res)
    if not args.quiet:  # beside JSON on standard output (--json -), on stderr
        report = sys.stderr if args.json == STDOUT else sys.stdout
        print(summary_text(res, args.packing), file=report)
        for out in (args.json, args.vtk, args.plot):
            if out and out != STDOUT:
                print(f"wrote {out}", file=report)
    return 0


def _plot(args: argparse.Namespace, res) -> None:
    """--plot: E(n) of D_e (matplotlib loads only here)."""
    from micromacro.plotting.directional import plot_directional_young

    model = f"{res.input.get('link_rule', 'paper')}, k_S/k_N = {res.input.get('ks_kn')}"
    title = f"{Path(args.packing).name}: N = {res.input.get('N')}, {model}"
    plot_directional_young(res.D, args.plot, title=title)
