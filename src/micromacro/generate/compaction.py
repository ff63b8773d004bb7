"""Random dense periodic packings of equal or polydisperse spheres by simulated compaction.

The paper's assemblies were made "by a compaction process" in a periodic cube with
YADE; their packing fraction 4πNR³/(3C³) tends to ≈ 0.625 for large N (Fig. 2), close
to random close packing (≈ 0.64). :func:`pack` makes such packings itself, in a cube or,
with ``aspect``, in an orthorhombic box (every rescaling keeps its edge ratios).

Algorithm: soft-sphere energy minimisation of harmonic overlaps U = ½ Σ δ²,
δ = R_i + R_j − L > 0 (O'Hern et al. 2003) with FIRE (Bitzek et al. 2006, with the FIRE 2.0
step correction of Guénolé et al. 2020), unloaded gradually until the minimised state is
jammed at a tiny pressure (protocol ``"jam"``, :mod:`.protocols`). The result is an
isostatic, amorphous, isotropic packing at φ ≈ 0.643 (z ≈ 6 among non-rattlers, ~2 %
rattlers). With ``fraction=F`` the compaction instead stops at φ = F exactly, with zero
overlaps. With a grading (``psd``, :mod:`.psd`) the radii are drawn from the seed
(exactly N of them, their own random stream) and the same protocol runs in units of
the smallest radius: overlap and force tolerances are relative to it, the initial cell
holds Σ(4/3)πr³ at ``phi_start``, the pair lists use each pair's R_i + R_j + skin.

Where the parts live: the options and their checks in :mod:`.options`
(:class:`~micromacro.generate.options.PackOptions`), the Numba force and FIRE kernels in
:mod:`.kernels`, the Verlet pair lists in :mod:`.cells`, the minimisation state in
:mod:`.system`, the search and quench in :mod:`.protocols`, checkpoints in
:mod:`.checkpoint`, the thread count and threading layer in :mod:`.threads`. Every
choice (kernels, lists, stops, skins, threads) was made by measurement; the measurements
and the alternatives tried and rejected are in ``docs/dev/compaction.md``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from micromacro._version import __version__
from micromacro.core.cell import Cell
from micromacro.core.packing import Packing
from micromacro.errors import InputError
from micromacro.generate.checkpoint import checkpoint_key
from micromacro.generate.options import (
    CUBE,
    MAX_FRACTION,
    OVERLAP_TOLERANCE,
    REACHABLE,
    PackOptions,
    aspect_text,
    box_edges,
    check_radius,
    pack_options,
    protocol_defaults,
)
from micromacro.generate.protocols import _jam, _quench
from micromacro.generate.psd import Grading, parse_psd, sample_radii
from micromacro.generate.system import solid_volume
from micromacro.generate.threads import numba_threads, threads_for

__all__ = ["pack", "PROTOCOLS", "MAX_FRACTION", "OVERLAP_TOLERANCE", "REACHABLE", "PackOptions"]

#: protocols and their numerical options with defaults (all lengths in units of R)
PROTOCOLS: dict[str, dict[str, Any]] = protocol_defaults()


#: peak memory of ``pack`` per particle, generous: 548 MiB at N = 10⁵ for equal spheres
#: (5.7 kB), 1476 MiB for ``fuller:0.5,2`` (15 kB; docs/dev/compaction.md)
PACK_BYTES_PER_PARTICLE = {"equal": 8192, "psd": 20480}


def _check_memory(n: int, psd: str | None) -> None:
    """Refuse, before any work, a packing that cannot fit in this machine's memory (it
    grew until the kernel killed it, or ended in a NumPy MemoryError)."""
    from micromacro.util import physical_memory

    total = physical_memory()
    per = PACK_BYTES_PER_PARTICLE["psd" if psd else "equal"]
    if total is not None and n * per > total:
        raise InputError(
            f"N = {n} needs about {n * per / 2**30:.3g} GiB of memory to pack (about "
            f"{per // 1024} kB per particle), more than this machine has "
            f"({total / 2**30:.3g} GiB); use a smaller N"
        )


def _check_int(n: Any) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        if isinstance(n, float) and n.is_integer():
            n = int(n)
        else:
            raise InputError(f"N must be an integer >= 2, got {n!r}")
    n = int(n)
    if n < 2:
        raise InputError(f"N must be an integer >= 2, got {n}")
    return n


def _check_seed(seed: Any) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def pack(
    n: int,
    seed: int = 0,
    radius: float = 1.0,
    psd: str | None = None,
    fraction: float | None = None,
    protocol: str = "jam",
    aspect: Sequence[float] | str | None = None,
    progress: bool | None = None,
    threads: int | None = None,
    checkpoint: str | None = None,
    **protocol_options: Any,
) -> Packing:
    """Random periodic packing of ``n`` spheres by simulated compaction.

    Parameters
    ----------
    n : int
        Number of spheres N ≥ 2 (the cell edges follow from the result).
    seed : int, optional
        Seed of ``numpy.random.Generator(PCG64(seed))``; same n, seed, options and code give
        bit-identical coordinates on the same platform, for any ``threads``.
    radius : float, optional
        Sphere radius R in [1e-50, 1e50]; the packing is made at R = 1 and scaled. With a relative
        ``psd`` (uniform, lognormal, bidisperse) the number-mean radius; ``fuller`` and ``sieve``
        fix the diameters themselves (``radius`` must stay 1).
    psd : str, optional
        None (equal spheres) or a grading spec such as ``"uniform:0.3"``, ``"lognormal:0.25"``,
        ``"fuller:1,4"``, ``"sieve:FILE"``, ``"bidisperse:2,0.5"`` (:mod:`micromacro.generate.psd`):
        exactly N radii drawn from the seed (:func:`~micromacro.generate.psd.sample_radii`).
        Equal-sphere packings are unchanged by this option. A grading whose largest sphere is wider
        than half the jammed cell is refused (an InputError: use more spheres).
    fraction : float, optional
        None (default) → jammed packing, φ ≈ 0.643 (equal spheres; higher for polydisperse ones),
        overlaps < 1e-4·R (the smallest R with a psd), isostatic contacts. A number F in (0, 0.645]
        ((0, 0.74] with a psd) → compaction stopped at φ = F exactly, with zero overlaps (an
        InputError if it jams before reaching F).
    protocol : {"jam"}, optional
        ``"jam"`` (FIRE soft-sphere jamming, O'Hern et al. 2003).
    aspect : sequence of 3 floats or str, optional
        None or (1, 1, 1) (default): a cube. Three positive edge ratios L_x : L_y : L_z (or
        ``"1:1:2"``): an orthorhombic box with these ratios (to rounding; divided by the smallest),
        the volume following from N and φ as for the cube. The smallest edge must hold a sphere
        diameter (an InputError otherwise); whether it holds an interaction radius is checked where
        links are built.
    progress : bool, optional
        A tqdm bar on stderr (φ, mean overlap, steps); default on for N ≥ 10⁴.
    threads : int, optional
        Numba threads for the force loop, FIRE update and neighbour search (1 or 2; the work is
        always split into 2 fixed chunks, so the coordinates are bit-identical for any value).
        Default: see :func:`micromacro.generate.threads._default_threads`. Use 1 when several
        packings run side by side.
    checkpoint : str, optional
        Path of a ``.npz`` file: the jamming search saves its state there at every round and, if the
        file already holds a state for the same n, seed, psd, protocol, options and packing code
        (:func:`micromacro.provenance.code_version`), resumes from it (same result bit for bit as an
        uninterrupted run). The file is left in place; the CLI removes it on success. Fraction mode
        ignores it.
    **protocol_options
        The protocol's numerical options (``phi_start``, ``overlap_target``, ``max_overlap``,
        ``decompress``, ``ftol_*``, ``skin*``, ``dt_max``, ``fraction_margin``, ``max_steps``,
        ``max_rounds``), validated by :class:`~micromacro.generate.options.PackOptions`, which
        documents each.

    Returns
    -------
    Packing
        With ``meta`` holding seed, protocol, options, version, φ, overlaps, steps,
        whether it jammed, the thread count and timing (the timing differs from run to
        run; the coordinates do not); with a psd also ``psd``, ``psd_radius`` (the
        ``radius`` asked for) and ``radius_min`` (the unit of the overlaps and
        ``radius_shrink`` in ``meta``). Radii in ``Packing.radii``.

    Raises
    ------
    InputError
        N < 2, a bad seed, radius, grading, fraction, aspect or protocol option; a grading
        whose largest sphere is wider than half the jammed cell; a fraction that jams
        before it is reached; a box whose smallest edge cannot hold a sphere diameter.

    See Also
    --------
    micromacro.quality_report : contacts, coordination and crystallinity of the result.
    micromacro.generate.psd.sample_radii : the radii of a grading.
    micromacro.links : the link network of the packing.

    Notes
    -----
    For N ≲ 50 jammed states are few and often crystalline (N = 2: BCC, φ = 0.680;
    N = 4: FCC, 0.7405); the 0.63–0.645 band and z ≈ 6 hold from N ≈ 50–100 up.

    Examples
    --------
    >>> import micromacro as mm
    >>> mm.pack(50, seed=0)
    Packing(n=50, cell=cube 6.91365, radius=1, packing_fraction=0.6338)

    Unequal spheres, a packing stopped at φ = 0.5 and a box twice as long as wide:

    >>> graded = mm.pack(50, seed=0, psd="uniform:0.3")
    >>> graded.equal_radii, graded.radii.round(4).min().item(), graded.radii.round(4).max().item()
    (False, 0.7, 1.2985)
    >>> loose = mm.pack(50, seed=0, fraction=0.5)
    >>> loose, loose.meta["max_overlap"]
    (Packing(n=50, cell=cube 7.4822, radius=1, packing_fraction=0.5000), 0.0)
    >>> mm.pack(50, seed=0, aspect="1:1:2").cell.lengths.round(4).tolist()
    [5.4463, 5.4463, 10.8926]
    >>> mm.pack(1)
    Traceback (most recent call last):
    ...
    micromacro.errors.InputError: N must be an integer >= 2, got 1
    """
    t0 = time.perf_counter()
    n = _check_int(n)
    _check_memory(n, psd)
    seed = _check_seed(seed)
    radius = check_radius(radius)
    options = pack_options(
        protocol=protocol, fraction=fraction, psd=psd, aspect=aspect, **protocol_options
    )
    progress = n >= 10_000 if progress is None else bool(progress)
    threads = threads_for(threads, n, progress)
    if options.psd is None:
        _check_width(n, options.aspect, None)
        x, cell, _, info = _run(n, seed, options, progress, threads, checkpoint, None)
        meta = _meta(n, seed, options, cell, info, threads, t0, None)
        return Packing(x * radius, Cell(cell * radius), radius, meta)
    unit, rad = _radii(options.psd, n, seed, radius, options.aspect)
    x, cell, rad, info = _run(n, seed, options, progress, threads, checkpoint, rad)
    meta = _meta(n, seed, options, cell, info, threads, t0, rad)
    meta |= {"psd_radius": radius, "radius_min": unit}
    return Packing(x * unit, Cell(cell * unit), meta=meta, radii=rad * unit)


def _densest_edge(n: int, aspect: tuple[float, float, float], rad: np.ndarray | None) -> float:
    """The shortest edge of the box at the crystal bound (the smallest box pack can end in)."""
    return min(box_edges(solid_volume(n, rad) / MAX_FRACTION, aspect))


def _check_width(n: int, aspect: tuple[float, float, float], rad: np.ndarray | None) -> None:
    """An InputError if the shortest edge of the box cannot hold a sphere diameter."""
    if aspect == CUBE:
        return  # N >= 2 equal spheres always fit (N = 2 jams as BCC)
    edge = _densest_edge(n, aspect, rad)
    d_max = 2.0 * (1.0 if rad is None else float(rad.max()))
    if not edge >= d_max:
        raise InputError(
            f"aspect {aspect_text(aspect)}: the shortest edge of a box of {n} spheres "
            f"(<= {edge:.3g} R) is narrower than a sphere diameter; use more spheres or "
            "ratios closer to 1:1:1"
        )


def _radii(
    spec: str, n: int, seed: int, radius: float, aspect: tuple[float, float, float] = CUBE
) -> tuple[float, np.ndarray]:
    """(smallest radius, radii in its units) of the grading, or an InputError if the
    largest sphere is too big for the box (diameter ≥ half its shortest edge at the
    crystal bound)."""
    grading = parse_psd(spec)
    assert isinstance(grading, Grading)
    if grading.absolute and radius != 1.0:
        raise InputError(
            f"--psd {grading.kind} gives absolute diameters: leave --radius at 1 "
            f"(got {radius:g}), or use a relative kind (uniform, lognormal, bidisperse)"
        )
    r = sample_radii(grading, n, seed, radius)
    unit = float(r.min())
    rad = r / unit
    cell = _densest_edge(n, aspect, rad)  # the densest possible
    d_max = 2.0 * float(rad.max())
    if not d_max < 0.5 * cell:
        need = math.ceil(1.2 * n * (2.0 * d_max / cell) ** 3)
        raise InputError(
            f"--psd {spec}: the largest sphere (diameter {d_max * unit:.4g}) is too big for "
            f"a cell of {n} such spheres (edge <= {cell * unit:.4g}); its diameter must be "
            f"below half the cell: use more spheres (N >~ {need}) or a narrower grading"
            + ("" if aspect == CUBE else f" (aspect {aspect_text(aspect)})")
        )
    return unit, rad


def _run(
    n: int,
    seed: int,
    options: PackOptions,
    progress: bool,
    threads: int,
    checkpoint: str | None,
    rad: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """The protocol on ``threads`` threads, in units of the smallest radius (R = 1 for
    equal spheres): positions, box edges (3,), radii in the order of the positions, info."""
    opts = options.protocol_options()
    aspect = options.aspect
    with numba_threads(threads):
        if options.fraction is None:
            keyed = opts if options.psd is None else opts | {"psd": options.psd}
            if aspect != CUBE:  # the cube's checkpoints keep their key
                keyed = keyed | {"aspect": list(aspect)}
            key = checkpoint_key(n, seed, options.protocol, keyed)
            return _jam(n, seed, opts, progress, checkpoint, key, rad, aspect)
        return _quench(n, seed, options.fraction, opts, progress, rad, aspect)


def _meta(
    n: int,
    seed: int,
    options: PackOptions,
    cell: np.ndarray,
    info: dict,
    threads: int,
    t0: float,
    rad: np.ndarray | None,
) -> dict[str, Any]:
    """What the packing records about how it was made."""
    meta = {
        "generator": "micromacro.compaction.pack",
        "version": __version__,
        "protocol": options.protocol,
        "seed": seed,
        "n": n,
        **({} if options.psd is None else {"psd": options.psd}),
        **({} if options.aspect == CUBE else {"aspect": list(options.aspect)}),
        "fraction_target": options.fraction,
        "options": options.protocol_options(),
        "packing_fraction": solid_volume(n, rad) / Cell(cell).volume,
        **info,
        "threads": threads,
        "time_s": round(time.perf_counter() - t0, 3),
    }
    # a resumed search: time_s is this process, time_total_s adds the earlier ones
    meta["time_total_s"] = round(meta["time_s"] + meta.pop("time_before_resume_s", 0.0), 3)
    return meta
