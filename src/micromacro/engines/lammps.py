r"""LAMMPS BPM files of a link model, and D_e re-measured by LAMMPS (``export-lammps``).

:func:`lammps_files` writes ``data.bpm`` (``atom_style bpm/sphere`` atoms and the links
as bonds) and ``in.bpm`` (the model: ``bond_style bpm/rotational break no smooth no
normalize yes``, one bond type per distinct coefficient set). The mapping (measured with
the ``lammps`` wheel 2025.7.22, ``NOTES-engines.md``): ``bpm/rotational`` puts the shear
at the bond midpoint with torque arms r/2, which is micromacro's ``paper`` rule; with
``normalize yes`` it divides Kr and Ks by r₀ but not Kt, Kb, so per bond

    Kr = k_N·A,  Ks = k_S·A,  Kb = k_B·I/L,  Kt = k_T·J/L,   I = A²/(4π), J = A²/(2π).

:func:`remeasure` runs LAMMPS in-process: for each of the six strains ±ε (ε = 1e-4: the
bond's acos angles lose accuracy below, the non-linearity grows above) a fresh LAMMPS
reads the files, stores the bonds' reference state (``run 0``), deforms the box by
``change_box … remap`` (shears as tilts of the box, declared triclinic), relaxes the
translations and rotations by damped dynamics and reads σ = −P from
``compute pressure NULL virial``; D_e by central differences.
"""

from __future__ import annotations

import contextlib
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from micromacro.engines.model import check_one_image
from micromacro.errors import InputError

if TYPE_CHECKING:
    from micromacro.core.network import LinkNetwork
    from micromacro.core.packing import Packing
    from micromacro.engines.model import EngineModel

__all__ = [
    "LAMMPS_INSTALL",
    "lammps_text",
    "bond_coefficients",
    "check_lammps",
    "lammps_files",
    "measure",
    "remeasure",
]

LAMMPS_INSTALL = "pip install 'micromacro[lammps]' (the lammps and MPICH wheels)"
#: strain of the central differences (NOTES-engines.md: 1e-4 is the accurate one)
STRAIN = 1e-4
#: Voigt order of micromacro (xx yy zz yz zx xy): the box's displacement gradients
_GRADIENTS = [(0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)]


def check_lammps(net: LinkNetwork) -> None:
    """One-line InputError for what ``bpm/rotational`` does not run, or a box LAMMPS lacks."""
    if net.network != "cutoff" or net.link_rule not in ("paper", "gap"):
        raise InputError(
            f"LAMMPS's bpm/rotational has the paper's kinematics (shear at the bond midpoint); "
            f"link rule {net.link_rule!r} on a {net.network} network is not it: use a cutoff "
            "network with --link-rule paper"
        )
    if net.link_rule == "gap" and not net.equal_radii:
        raise InputError(
            "LAMMPS's bpm/rotational puts the shear at the bond midpoint, not the gap centre "
            "of unequal spheres: use --link-rule paper"
        )
    check_one_image(net, "LAMMPS")
    H = net.cell.matrix
    if np.any(H[1:, 0] != 0) or H[2, 1] != 0:
        raise InputError(
            "LAMMPS's triclinic box has a along x and b in the xy-plane (H upper triangular); "
            "rotate the packing (Packing.transformed) or use an orthorhombic cell"
        )
    if not np.all(np.diag(H) > 0):  # the box 0..a_x, 0..b_y, 0..c_z
        raise InputError(
            "LAMMPS's triclinic box needs a_x, b_y, c_z > 0 (H upper triangular with a "
            f"positive diagonal), got {np.diag(H).tolist()}; use the cell vectors a, b, c "
            "with a_x, b_y, c_z > 0 (e.g. -a, -b for a, b)"
        )


def bond_coefficients(net: LinkNetwork, kn: float, ks: float, kb_kn: float, kt_ks: float):
    """(m, 4) Kr, Ks, Kt, Kb of ``bpm/rotational`` (normalize yes) for each link."""
    A, L = np.asarray(net.area, float), np.asarray(net.length, float)
    inertia = A * A / (4.0 * math.pi)
    return np.column_stack(
        [kn * A, ks * A, kt_ks * ks * 2.0 * inertia / L, kb_kn * kn * inertia / L]
    )


def _data_text(packing: Packing, net: LinkNetwork, bond_type: np.ndarray, types: int) -> str:
    """The ``read_data`` file: box (triclinic form), bpm/sphere atoms, bonds."""
    H = packing.cell.matrix
    x, r = np.asarray(packing.positions), np.asarray(packing.radii)
    lines = ["micromacro export-lammps: atom_style bpm/sphere, the links as bonds", ""]
    lines += [f"{packing.n} atoms", "1 atom types", f"{net.count} bonds", f"{types} bond types", ""]
    lines += [
        f"0 {float(H[0, 0])!r} xlo xhi",
        f"0 {float(H[1, 1])!r} ylo yhi",
        f"0 {float(H[2, 2])!r} zlo zhi",
    ]
    lines += [
        f"{float(H[0, 1])!r} {float(H[0, 2])!r} {float(H[1, 2])!r} xy xz yz",
        "",
        "Atoms # bpm/sphere",
        "",
    ]
    lines += [
        f"{k + 1} 0 1 {float(2.0 * r[k])!r} 1.0 {float(x[k, 0])!r} {float(x[k, 1])!r} {float(x[k, 2])!r}"
        for k in range(packing.n)
    ]
    lines += ["", "Bonds", ""]
    lines += [
        f"{k + 1} {int(bond_type[k]) + 1} {int(net.i[k]) + 1} {int(net.j[k]) + 1}"
        for k in range(net.count)
    ]
    return "\n".join(lines) + "\n"


def _input_text(coeffs: np.ndarray, cutoff: float) -> str:
    """``in.bpm``: the model, for ``include`` in a user's script or by :func:`remeasure`."""
    lines = [
        "# micromacro export-lammps: the calibrated link model in bpm/rotational",
        "units lj",
        "atom_style bpm/sphere",
        "boundary p p p",
        f"comm_modify vel yes cutoff {float(cutoff)!r}",
        "special_bonds lj 0 1 1 coul 1 1 1",
        "read_data data.bpm extra/special/per/atom 100",
        "pair_style none",
        "bond_style bpm/rotational break no smooth no normalize yes",
    ]
    for t, (kr, ks, kt, kb) in enumerate(coeffs):
        # Kr Ks Kt Kb Fcr Fcs Tct Tcb (thresholds at 1e20: evaluated even with break no), damping 0
        lines.append(
            f"bond_coeff {t + 1} {float(kr)!r} {float(ks)!r} {float(kt)!r} {float(kb)!r} 1e20 1e20 1e20 1e20 0 0 0 0"
        )
    return "\n".join(lines) + "\n"


def lammps_files(
    packing: Packing, net: LinkNetwork, kn: float, ks: float, kb_kn: float, kt_ks: float, out: Path
) -> list[Path]:
    """Write ``data.bpm`` and ``in.bpm`` of ``net`` into directory ``out``; the paths."""
    check_lammps(net)
    coeffs = bond_coefficients(net, kn, ks, kb_kn, kt_ks)
    unique, bond_type = np.unique(coeffs, axis=0, return_inverse=True)
    out.mkdir(parents=True, exist_ok=True)
    data, script = out / "data.bpm", out / "in.bpm"
    data.write_text(_data_text(packing, net, bond_type.ravel(), len(unique)))
    script.write_text(_input_text(unique, 1.05 * float(net.length.max())))
    return [data, script]


def _lammps():
    """The ``lammps`` class, with the MPI library of the environment loaded first."""
    import ctypes
    import glob
    import sys

    for lib in sorted(glob.glob(str(Path(sys.prefix) / "lib" / "libmpi.so.12*"))):
        with contextlib.suppress(OSError):
            ctypes.CDLL(lib, ctypes.RTLD_GLOBAL)
            break
    try:
        from lammps import lammps
    except ImportError as err:
        raise InputError(f"--run needs the lammps package: {LAMMPS_INSTALL}") from err
    return lammps


def _box_args(H: np.ndarray) -> str:
    """``change_box`` arguments for the box with columns a, b, c of H (upper triangular)."""
    lo = f"x final 0 {float(H[0, 0])!r} y final 0 {float(H[1, 1])!r} z final 0 {float(H[2, 2])!r}"
    return (
        lo + f" xy final {float(H[0, 1])!r} xz final {float(H[0, 2])!r} yz final {float(H[1, 2])!r}"
    )


def _relax(lmp, relax: dict) -> np.ndarray:
    """Damped steps until the forces are below ``force_tol`` and the pressure is steady
    (relative change below 1e-6 over a chunk); the pressure (xx yy zz xy xz yz)."""
    last = None
    n = lmp.get_natoms()  # the per-atom arrays hold ghost atoms after the local ones
    for _ in range(relax["chunks"]):
        lmp.command(f"run {relax['steps']} pre no post no")
        f = np.abs(lmp.numpy.extract_atom("f")[:n]).max()
        t = np.abs(lmp.numpy.extract_atom("torque")[:n]).max() / relax["radius"]
        p = np.array(lmp.numpy.extract_compute("stress", 0, 1), dtype=float)
        steady = last is not None and np.abs(p - last).max() <= 1e-6 * np.abs(p).max()
        if steady and max(f, t) < relax["force_tol"]:
            return p
        last = p
    raise InputError("LAMMPS found no equilibrium within the step limit")


def _open(lammps):
    """A LAMMPS instance; InputError naming the install command when its MPI library is
    missing (``pip install lammps`` without the MPICH wheel: OSError libmpi.so.12)."""
    try:
        return lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    except OSError as err:
        raise InputError(f"--run: LAMMPS cannot start ({err}): {LAMMPS_INSTALL}") from err


def _stress(lammps, out: Path, H: np.ndarray, F: np.ndarray, relax: dict) -> np.ndarray:
    """σ (Voigt xx yy zz yz zx xy) after the box H → F H and a damped relaxation.
    A LAMMPS error (a plain ``Exception`` from the ``lammps`` module: a LAMMPS built
    without the BPM package, a box it refuses, ...) is an InputError with its message."""
    lmp = _open(lammps)
    try:
        _setup(lmp, out, H, F, relax)
        p = _relax(lmp, relax)
    except InputError:
        raise
    except Exception as err:  # the lammps module raises plain Exceptions
        raise InputError(f"LAMMPS failed on the files in {out}: {_first_line(err)}") from err
    finally:
        lmp.close()
    return -p[[0, 1, 2, 5, 4, 3]]


def _setup(lmp, out: Path, H: np.ndarray, F: np.ndarray, relax: dict) -> None:
    """Read the files in ``out``, store the bonds' reference state, deform the box."""
    with contextlib.chdir(out):
        lmp.file("in.bpm")
    for c in [
        "fix move all nve/bpm/sphere",
        f"fix damp all viscous {float(relax['gamma'])!r}",
        f"fix spin all viscous/sphere {float(relax['gamma_r'])!r}",
        f"timestep {float(relax['dt'])!r}",
        "compute stress all pressure NULL virial",
        "run 0",
        "change_box all " + _box_args(F @ H) + " remap units box",
    ]:
        lmp.command(c)


def _first_line(err: BaseException) -> str:
    """The first line of a LAMMPS error ("ERROR: ... (src/...)"), for a one-line message."""
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


def measure(packing: Packing, net: LinkNetwork, stiffnesses: dict, out: Path) -> np.ndarray:
    """D_e of the files in ``out`` measured by LAMMPS (module docstring); ``stiffnesses``
    (kn, ks, kb_kn, kt_ks) set the time step and the damping."""
    lammps = _lammps()
    r = np.asarray(packing.radii)
    mass = 4.0 / 3.0 * math.pi * float(r.min()) ** 3  # density 1
    kn, ks = stiffnesses["kn"], stiffnesses["ks"]
    coeffs = bond_coefficients(
        net, kn, ks, stiffnesses.get("kb_kn", 0.0), stiffnesses.get("kt_ks", 0.0)
    )
    k = max(kn, ks) * float(np.max(net.area / net.length))
    spin = float(coeffs[:, 2:].max()) / (0.4 * mass * float(r.min()) ** 2)  # Kt, Kb / inertia
    omega = math.sqrt(max(k / mass, spin))
    force = k * STRAIN * float(net.length.mean())  # a typical link force
    relax = {
        "dt": 0.1 / omega,
        "gamma": 0.5 * math.sqrt(k * mass),
        "gamma_r": 0.5 * math.sqrt(k * mass) * float(r.mean()) ** 2,
        "steps": 1000,
        "chunks": 400,
        "force_tol": 1e-3 * force,
        "radius": float(r.mean()),
    }
    H = packing.cell.matrix
    D = np.empty((6, 6))
    for col, (a, b) in enumerate(_GRADIENTS):
        sig = []
        for sign in (1.0, -1.0):
            F = np.eye(3)
            F[a, b] += sign * STRAIN
            sig.append(_stress(lammps, out, H, F, relax))
        D[:, col] = (sig[0] - sig[1]) / (2.0 * STRAIN)
    return D


def remeasure(packing: Packing, net: LinkNetwork, stiffnesses: dict, out: Path) -> dict:
    """:func:`measure` and the comparison with micromacro
    (:func:`micromacro.engines.compare.compare`: ``D_lammps``, ...)."""
    import time

    from micromacro.engines.compare import compare

    t0 = time.perf_counter()
    D = measure(packing, net, stiffnesses, out)
    return compare("lammps", D, time.perf_counter() - t0, net, stiffnesses, packing.positions)


def lammps_text(model: EngineModel, header: list[str]) -> tuple[str, dict, str | None]:
    """What ``calibrate --engine lammps-bpm`` prints: the ``bond_style`` and the per-bond
    coefficients (by formula; ``export-lammps`` writes them), and the mismatch or None."""
    mismatch = None
    if model.link_rule != "paper" and not (model.link_rule == "gap" and model.equal_spheres):
        mismatch = (
            f"bpm/rotational has the paper's kinematics, not {model.link_rule!r}: these "
            "numbers are for a different model; calibrate with --link-rule paper"
        )
    kb, kt = model.kb_kn * model.kn, model.kt_ks * model.ks
    lines = ["LAMMPS BPM (bond_style bpm/rotational; micromacro export-lammps writes the bonds)"]
    lines += header + ([f"WARNING: {mismatch}"] if mismatch else [])
    lines += [
        "bond_style bpm/rotational break no smooth no normalize yes",
        f"per bond of cross-section A (area rule {model.area}) and length L:",
        f"  Kr = {model.kn!r}*A   Ks = {model.ks!r}*A   (normalize yes divides them by L)",
        f"  Kt = {kt!r}*A^2/(2*pi*L)   Kb = {kb!r}*A^2/(4*pi*L)",
        "  Fcr Fcs Tct Tcb = 1e20 (evaluated even with break no), damping 0",
    ]
    params = {"Kr/A": model.kn, "Ks/A": model.ks, "Kt*2piL/A^2": kt, "Kb*4piL/A^2": kb}
    return "\n".join(lines) + "\n", params, mismatch
