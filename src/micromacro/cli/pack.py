"""``micromacro pack --n N --seed S -o OUT [--radius R] [--psd SPEC] [--fraction F]
[--aspect LX:LY:LZ] [--quiet]``.

Makes a random periodic packing by simulated compaction
(:func:`micromacro.generate.compaction.pack`), writes it (format by extension: .txt/.dat
text, .data/.lmp LAMMPS, .dump, .csv, .vtp, .vtu) and its quality report as JSON beside it
(``pack.txt`` → ``pack.quality.json``), and prints a readable summary. ``--option
key=value`` sets the protocol's numerical options, validated by
:class:`micromacro.generate.options.PackOptions` (the same model as the Python API and
study files).

The same command gives the same coordinates bit for bit, for any ``--threads``; the
file's header and the report also record the run time (``time_s``) and the thread
count, which differ from run to run.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from micromacro.errors import InputError
from micromacro.util import atomic_write, check_writable

PSD_HELP = (
    "radius distribution, drawn from the seed (exactly N radii): uniform:FUZZ "
    "(R(1 +- FUZZ), 0 <= FUZZ < 1), lognormal:SIGMA (of ln R), fuller:DMIN,DMAX[,Q] "
    "(passing (d/DMAX)^Q by mass, Q = 0.5, absolute diameters), sieve:FILE (diameter, "
    "cumulative passing by mass), bidisperse:RATIO,FRACTION_LARGE (by volume); "
    "default: equal spheres"
)


def register(sub: argparse._SubParsersAction) -> None:
    from micromacro.generate.limits import REACHABLE, REACHABLE_PSD

    p = sub.add_parser(
        "pack",
        help="random dense periodic packing by simulated compaction",
        description="Random periodic packing of N equal spheres (or of a grading, --psd): jammed "
        "(phi ~ 0.64 for equal spheres, isostatic) by default, or stopped at --fraction F with "
        "zero overlaps. Writes the packing and "
        "OUT.quality.json. The same command writes the same coordinates bit for bit, on 1 or "
        "2 threads (the run time and thread count recorded in both files vary).",
    )
    p.add_argument("--n", required=True, help="number of spheres N (integer >= 2)")
    p.add_argument("--seed", default="0", help="random seed (integer, default 0)")
    p.add_argument(
        "-o",
        "--output",
        required=True,
        help="output file: .txt/.dat (x y z r), .data/.lmp (LAMMPS sphere), .dump (LAMMPS "
        "dump custom), .csv/.tsv (x,y,z,r table), .vtp, .vtu",
    )
    p.add_argument(
        "--radius",
        default="1",
        help="sphere radius R (1e-50 to 1e50, default 1); with a relative --psd the "
        "number-mean radius",
    )
    p.add_argument(
        "--psd",
        default=None,
        metavar="SPEC",
        help=PSD_HELP,
    )
    p.add_argument(
        "--fraction",
        default=None,
        help=f"target packing fraction F, 0 < F <= {REACHABLE['jam']} ({REACHABLE_PSD} with "
        "--psd) (stopped there with zero overlaps); default: the jammed packing (phi ~ 0.643 "
        "for equal spheres)",
    )
    p.add_argument(
        "--aspect",
        default=None,
        metavar="LX:LY:LZ",
        help="edge ratios of an orthorhombic box, e.g. 1:1:2 (the volume follows from N and "
        "phi); default 1:1:1, a cube",
    )
    p.add_argument(
        "--protocol", default="jam", choices=sorted(REACHABLE), help="compaction protocol"
    )
    p.add_argument(
        "--option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="numerical option of the protocol, repeatable; names, defaults and ranges: "
        "`pydoc micromacro.generate.options.PackOptions`",
    )
    p.add_argument(
        "--gap-tol", default=None, help="contact gap tolerance of the report, in units of R"
    )
    p.add_argument(
        "--checkpoint",
        default=None,
        metavar="FILE",
        help="save the jamming search state here every round and resume from it if "
        "it matches (default OUT.checkpoint.npz for N >= 20000, 'none' to disable); "
        "removed when the packing is written",
    )
    p.add_argument(
        "--threads",
        default=None,
        help="threads (1 or 2; the same coordinates either way; default 2 for N >= 5000 "
        "when two cores are idle)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    p.set_defaults(func=run)


#: from this N on, `micromacro pack` keeps a checkpoint beside the output by default
CHECKPOINT_N = 20_000


def _number(name: str, text: str, kind=float):
    try:
        value = kind(text)
    except (TypeError, ValueError) as err:
        what = "an integer" if kind is int else "a number"
        raise InputError(f"{name} must be {what}, got {text!r}") from err
    if kind is float and not math.isfinite(value):
        raise InputError(f"{name} must be finite, got {text!r}")
    return value


def quality_path(out: Path) -> Path:
    """``pack.txt`` → ``pack.quality.json``."""
    return out.with_name(out.stem + ".quality.json")


def _check_output(out: Path) -> None:
    """The packing's format and that it and its quality report can be written (before any work)."""
    from micromacro.io import kind_of as _kind

    if out.is_dir():
        raise InputError(f"-o {out}: is a directory, not a file")
    _kind(out)
    check_writable(out, "-o")
    check_writable(quality_path(out), "-o (its quality report)")


def summary_text(rep: dict, out: Path) -> str:
    """The summary ``micromacro pack`` prints: what was run, then :func:`report_lines`."""
    meta = rep.get("meta", {})
    head = (
        f"micromacro pack: {out}  (N = {rep['n']}, seed {meta.get('seed')}, protocol {meta.get('protocol')}, "
        f"{meta.get('time_s', float('nan')):.1f} s"
        + (
            f", {meta['time_total_s']:.1f} s with the run(s) it resumed"
            if meta.get("time_total_s", 0.0) > meta.get("time_s", 0.0) + 0.05
            else ""
        )
        + ")"
    )
    return "\n".join([head, *report_lines(rep)])


def _f(v, fmt=".4f") -> str:
    return "n/a" if v is None else format(v, fmt)


def report_lines(rep: dict) -> list[str]:
    """A quality report (:func:`~micromacro.generate.quality.quality_report`) as lines."""
    f = _f
    cr = rep["crystallinity"]
    links = ", ".join(f"{k}: {f(v, '.3f')}" for k, v in rep["links_per_particle"].items())
    eig = rep["fabric_eigenvalues"]
    per = rep.get("periodicity", {})
    faces = " ".join(f"{a}/{b:.0f}" for a, b in zip(per.get("faces", []), per.get("inner", [])))
    verdict = {True: "looks periodic", False: "DOES NOT LOOK PERIODIC", None: "too few to judge"}
    lines = [
        f"  packing fraction   {rep['packing_fraction']:.5f}   {_cell_text(rep)}, R = {rep['radius']:.6g}",
        f"  contacts (gap < {rep['gap_tol_R']:g} R): {rep['contacts']}; coordination {rep['coordination_all']:.3f} "
        f"all, {f(rep['coordination_nonrattlers'], '.3f')} without rattlers (isostatic {f(rep['isostatic_nonrattlers'], '.3f')}); "
        f"rattlers {100 * rep['rattler_fraction']:.1f} %",
        f"  largest overlap    {rep['max_overlap_R']:.2e} R",
        f"  links per particle (R_int/R: m/N)  {links}",
        "  fabric eigenvalues " + (" ".join(f(e) for e in eig)) + "   (isotropic: 1/3 each)",
        *(
            [
                f"  periodicity        contacts across the faces / inner planes, per axis: "
                f"{faces}: {verdict[per['looks_periodic']]}"
            ]
            if per
            else []
        ),
        f"  crystallinity      Q6 = {f(cr['Q6_global'])} (FCC 0.575), crystal-like particles "
        f"{f(None if cr['crystal_fraction'] is None else 100 * cr['crystal_fraction'], '.1f')} %",
    ]
    return lines + _grading_lines(rep)


def _cell_text(rep: dict) -> str:
    """``cell C = 12.5`` for a cube, ``cell 9.93 x 9.93 x 19.9`` for a box (the report's H)."""
    cell = rep["cell"]
    if not isinstance(cell, list):
        return f"cell C = {cell:.6g}"
    if rep.get("cell_kind") == "orthorhombic":
        return "cell " + " x ".join(f"{cell[k][k]:.6g}" for k in range(3))
    return "cell H = " + str(cell)


def _grading_lines(rep: dict) -> list[str]:
    """Summary lines of a polydisperse packing: the grading and the size classes."""
    if "grading" not in rep:
        return []
    g = rep["grading"]
    lines = [
        f"  radii              {g['radius_min']:.4g} .. {g['radius_max']:.4g} (ratio "
        f"{g['size_ratio']:.3g}), mean {g['radius_mean']:.4g} by number, "
        f"{g['radius_mean_volume']:.4g} by volume; psd {rep.get('psd')}"
    ]
    if "ks_mass" in g:
        req = " ".join(f"{v:.4g}" for v in g["d10_d50_d90_requested"])
        got = " ".join(f"{v:.4g}" for v in g["d10_d50_d90_realised"])
        lines.append(
            f"  d10 d50 d90 (mass) requested {req}, realised {got}; KS distance {g['ks_mass']:.3g}"
        )
    for c in rep["size_classes"]:
        z = c["coordination_nonrattlers"]
        lo, hi = c["radius_min"], c["radius_max"]
        radii = f"r = {lo:.4g}" if lo == hi else f"r {lo:.4g}..{hi:.4g}"
        lines.append(
            f"  size class {c.get('label', c['class']):8s} {radii}: "
            f"{c['n']} spheres, {100 * c['volume_fraction']:.0f} % of the volume, "
            f"rattlers {100 * c['rattler_fraction']:.1f} %, coordination "
            f"{c['coordination_all']:.2f} all, {'n/a' if z is None else format(z, '.2f')} "
            "without rattlers"
        )
    return lines


def _options(args: argparse.Namespace) -> dict:
    """The ``--option KEY=VALUE`` items as numbers (checked by PackOptions in ``pack``)."""
    options = {}
    for item in args.option:
        key, sep, val = item.partition("=")
        key = key.strip()
        if not sep:
            raise InputError(f"--option must be KEY=VALUE, got {item!r}")
        if key in ("fraction", "protocol", "aspect"):
            raise InputError(f"--option {key}: use --{key}")
        options[key] = _number(f"--option {key}", val)
    return options


def _inputs(args: argparse.Namespace) -> dict:
    """Validated arguments of ``pack`` (one-line InputError for a bad one)."""
    from micromacro.generate.options import check_radius, pack_options

    n_text = str(args.n)
    try:
        n = int(n_text)
    except ValueError as err:
        raise InputError(f"--n must be an integer >= 2, got {n_text!r}") from err
    if n < 2:
        raise InputError(f"--n must be an integer >= 2, got {n}")
    seed = _number("--seed", args.seed, int)
    if seed < 0:
        raise InputError(f"--seed must be a non-negative integer, got {seed}")
    radius = _number("--radius", args.radius)
    if radius <= 0:
        raise InputError(f"--radius must be > 0, got {args.radius}")
    try:
        radius = check_radius(radius)
    except InputError as err:
        raise InputError(f"--{err}") from err
    fraction = None if args.fraction is None else _number("--fraction", args.fraction)
    options = _options(args)
    # fail before any work (the psd spec too: one line naming the kinds)
    try:
        pack_options(
            protocol=args.protocol, fraction=fraction, psd=args.psd, aspect=args.aspect, **options
        )
    except InputError as err:
        if str(err).startswith("aspect"):
            raise InputError(f"--{err}") from err
        raise
    threads = None if args.threads is None else _number("--threads", args.threads, int)
    if threads is not None and threads > 2:  # generate.kernels.NCHUNK (no Numba import here)
        raise InputError(
            f"--threads {threads}: the compaction splits the cell into 2 chunks, so it runs "
            "on 1 or 2 threads"
        )
    return {
        "n": n,
        "seed": seed,
        "radius": radius,
        "psd": args.psd,
        "fraction": fraction,
        "protocol": args.protocol,
        "aspect": args.aspect,
        "threads": threads,
        **options,
    }


def _checkpoint(args: argparse.Namespace, inputs: dict, out: Path) -> Path | None:
    """Where the jamming search keeps its state (None: nowhere)."""
    ckpt = None
    if args.checkpoint is not None:
        ckpt = Path(args.checkpoint) if args.checkpoint.lower() != "none" else None
    elif inputs["n"] >= CHECKPOINT_N and inputs["fraction"] is None:
        ckpt = out.with_name(out.name + ".checkpoint.npz")
    if ckpt is not None:
        check_writable(ckpt, "--checkpoint")
    return ckpt


def _write(packing, report: dict, out: Path, qpath: Path) -> None:
    """The quality report and the packing, the report only if the packing is written."""
    from micromacro.io import write_any

    try:
        with atomic_write(qpath, "w") as fh:
            json.dump(report, fh, indent=2, sort_keys=False, default=str)
            fh.write("\n")
            write_any(packing, out)
    except OSError as exc:
        raise InputError(f"{qpath}: cannot write ({exc.strerror or exc})") from exc


def run(args: argparse.Namespace) -> int:
    from micromacro.generate.compaction import pack
    from micromacro.generate.quality import GAP_TOL, quality_report

    inputs = _inputs(args)
    gap_tol = GAP_TOL if args.gap_tol is None else _number("--gap-tol", args.gap_tol)
    if gap_tol < 0:
        raise InputError(f"--gap-tol must be >= 0, got {args.gap_tol}")
    out = Path(args.output)
    _check_output(out)
    qpath = quality_path(out)
    ckpt = _checkpoint(args, inputs, out)
    try:
        packing = pack(
            progress=False if args.quiet else None,
            checkpoint=None if ckpt is None else str(ckpt),
            **inputs,
        )
    except BaseException:
        if ckpt is not None and ckpt.exists():
            print(
                f"micromacro pack: the search state is saved in {ckpt}; run the same command "
                "again to resume",
                file=sys.stderr,
            )
        raise
    report = quality_report(packing, gap_tol=gap_tol)
    _write(packing, report, out, qpath)
    if ckpt is not None:
        ckpt.unlink(missing_ok=True)  # the packing is written: the search state is not needed
    if not args.quiet:
        print(summary_text(report, out))
        print(f"  quality report     {qpath}")
    sys.stdout.flush()
    return 0
