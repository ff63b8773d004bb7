"""Random dense periodic packings of equal spheres by simulated compaction.

The paper's assemblies were made "by a compaction process" in a periodic cube with
YADE; their packing fraction 4πNR³/(3C³) tends to ≈ 0.625 for large N (Fig. 2), close
to random close packing (≈ 0.64). :func:`pack` makes such packings itself.

Algorithm: soft-sphere energy minimisation of harmonic overlaps U = ½ Σ δ²,
δ = 2R − L > 0 (O'Hern et al. 2003) with FIRE (Bitzek et al. 2006, with the FIRE 2.0
step correction of Guénolé et al. 2020), unloaded gradually until the minimised state is
jammed at a tiny pressure (protocol ``"jam"``, :mod:`.protocols`). The result is an
isostatic, amorphous, isotropic packing at φ ≈ 0.643 (z ≈ 6 among non-rattlers, ~2 %
rattlers). With ``fraction=F`` the compaction instead stops at φ = F exactly, with zero
overlaps.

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
from typing import Any

import numpy as np

from micromacro._version import __version__
from micromacro.core.packing import Packing
from micromacro.errors import InputError
from micromacro.generate.checkpoint import checkpoint_key
from micromacro.generate.options import (
    MAX_FRACTION,
    OVERLAP_TOLERANCE,
    REACHABLE,
    PackOptions,
    check_radius,
    pack_options,
    protocol_defaults,
)
from micromacro.generate.protocols import _jam, _quench
from micromacro.generate.threads import numba_threads, threads_for

__all__ = ["pack", "PROTOCOLS", "MAX_FRACTION", "OVERLAP_TOLERANCE", "REACHABLE", "PackOptions"]

#: protocols and their numerical options with defaults (all lengths in units of R)
PROTOCOLS: dict[str, dict[str, Any]] = protocol_defaults()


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
    fraction: float | None = None,
    protocol: str = "jam",
    progress: bool | None = None,
    threads: int | None = None,
    checkpoint: str | None = None,
    **protocol_options: Any,
) -> Packing:
    """Random periodic packing of ``n`` equal spheres by simulated compaction.

    Parameters
    ----------
    n : number of spheres N ≥ 2 (the cell edge C follows from the result).
    seed : seed of ``numpy.random.Generator(PCG64(seed))``; same n, seed, options and
        code give bit-identical coordinates on the same platform, for any ``threads``.
    radius : sphere radius R in [1e-50, 1e50]; the packing is made at R = 1 and scaled.
    fraction : None (default) → jammed packing, φ ≈ 0.643, overlaps < 1e-4·R, isostatic
        contacts. A number F in (0, 0.645] → compaction stopped at φ = F exactly, with
        zero overlaps (an InputError if it jams before reaching F).
    protocol : ``"jam"`` (FIRE soft-sphere jamming, O'Hern et al. 2003).
    progress : tqdm bar on stderr (φ, mean overlap, steps); default on for N ≥ 10⁴.
    threads : Numba threads for the force loop, FIRE update and neighbour search
        (1 or 2; the work is always split into 2 fixed chunks, so the coordinates are
        bit-identical for any value). Default: see :func:`.threads._default_threads`.
        Use 1 when several packings run side by side.
    checkpoint : path of a ``.npz`` file: the jamming search saves its state there at
        every round and, if the file already holds a state for the same n, seed,
        protocol, options and packing code (:func:`micromacro.provenance.code_version`),
        resumes from it (same result bit for bit as an uninterrupted run). The file is
        left in place; the CLI removes it on success. Fraction mode ignores it.
    **protocol_options : the protocol's numerical options (``phi_start``,
        ``overlap_target``, ``max_overlap``, ``decompress``, ``ftol_*``, ``skin*``,
        ``dt_max``, ``fraction_margin``, ``max_steps``, ``max_rounds``), validated by
        :class:`~micromacro.generate.options.PackOptions`, which documents each.

    Returns
    -------
    Packing
        With ``meta`` holding seed, protocol, options, version, φ, overlaps, steps,
        whether it jammed, the thread count and timing (the timing differs from run to
        run; the coordinates do not).

    Notes
    -----
    For N ≲ 50 jammed states are few and often crystalline (N = 2: BCC, φ = 0.680;
    N = 4: FCC, 0.7405); the 0.63–0.645 band and z ≈ 6 hold from N ≈ 50–100 up.
    """
    t0 = time.perf_counter()
    n = _check_int(n)
    seed = _check_seed(seed)
    radius = check_radius(radius)
    options = pack_options(protocol=protocol, fraction=fraction, **protocol_options)
    progress = n >= 10_000 if progress is None else bool(progress)
    threads = threads_for(threads, n, progress)
    x, cell, info = _run(n, seed, options, progress, threads, checkpoint)
    meta = _meta(n, seed, options, cell, info, threads, t0)
    return Packing(x * radius, cell * radius, radius, meta)


def _run(
    n: int, seed: int, options: PackOptions, progress: bool, threads: int, checkpoint: str | None
) -> tuple[np.ndarray, float, dict]:
    """The protocol at R = 1 on ``threads`` threads: positions, cell edge, info."""
    opts = options.protocol_options()
    with numba_threads(threads):
        if options.fraction is None:
            key = checkpoint_key(n, seed, options.protocol, opts)
            return _jam(n, seed, opts, progress, checkpoint, key)
        return _quench(n, seed, options.fraction, opts, progress)


def _meta(
    n: int, seed: int, options: PackOptions, cell: float, info: dict, threads: int, t0: float
) -> dict[str, Any]:
    """What the packing records about how it was made."""
    meta = {
        "generator": "micromacro.compaction.pack",
        "version": __version__,
        "protocol": options.protocol,
        "seed": seed,
        "n": n,
        "fraction_target": options.fraction,
        "options": options.protocol_options(),
        "packing_fraction": n * 4.0 * math.pi / 3.0 / cell**3,
        **info,
        "threads": threads,
        "time_s": round(time.perf_counter() - t0, 3),
    }
    # a resumed search: time_s is this process, time_total_s adds the earlier ones
    meta["time_total_s"] = round(meta["time_s"] + meta.pop("time_before_resume_s", 0.0), 3)
    return meta
