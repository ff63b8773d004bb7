"""Random dense periodic packings of equal spheres by simulated compaction.

The paper's assemblies were made "by a compaction process" in a periodic cube with
YADE; their packing fraction 4πNR³/(3C³) tends to ≈ 0.625 for large N (Fig. 2), close
to random close packing (≈ 0.64). :func:`pack` makes such packings itself.

Algorithm (chosen by measurement, see ``benchmarks/bench_packing.py``): soft-sphere
energy minimisation with FIRE (Bitzek et al. 2006, with the FIRE 2.0 step correction of
Guénolé et al. 2020) of harmonic overlaps U = ½ Σ δ², δ = 2R − L > 0, O'Hern et al.
(2003) style. The hot loop (forces + FIRE steps) is Numba-compiled; the Verlet list
(cutoff 2R + skin) comes from ``cKDTree(boxsize=C)``, or from an explicit image
enumeration for cells smaller than 2(2R + skin), so N = 2 works.

Protocol ``"jam"`` (default): N uniform random centres at ``phi_start`` (well above
jamming), minimise, then change φ by affine rescaling of the cell and re-minimise,
with secant/bisection steps on the mean contact overlap, until the minimised state is
jammed at a tiny pressure: mean overlap of the contacts within a factor 2 of
``overlap_target``·R and largest overlap below ``max_overlap``·R (tolerance 1e-4·R).
This gives isostatic, amorphous packings at φ ≈ 0.64 (z ≈ 6 among non-rattlers).

With ``fraction=F`` the compaction instead stops at φ = F: random centres at F are
relaxed (FIRE) with the diameter inflated by a factor (1 + ``fraction_margin``) until no
inflated pair overlaps, so the returned packing (true radius) has zero overlaps and
φ = F exactly. If the relaxation jams (F above the quench's jamming point, ≈ 0.64), an
InputError says so.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from ._version import __version__
from .errors import InputError
from .packing import Packing

__all__ = ["pack", "PROTOCOLS", "MAX_FRACTION", "OVERLAP_TOLERANCE"]

#: Kepler's bound: no packing of equal spheres is denser than π/√18.
MAX_FRACTION = math.pi / math.sqrt(18.0)
#: largest overlap left in a jammed packing, in units of R (issue 3).
OVERLAP_TOLERANCE = 1e-4
#: protocols and their options with defaults (all lengths in units of R)
PROTOCOLS: dict[str, dict[str, Any]] = {
    "jam": {
        "phi_start": 0.70,       # initial random fraction (must exceed jamming)
        "overlap_target": 2e-6,  # target mean contact overlap / R at the end
        "max_overlap": OVERLAP_TOLERANCE,
        "fraction_margin": 1e-6,  # diameter inflation for the zero-overlap fraction mode
        "skin": 0.3,             # Verlet skin / R
        "ftol": 1e-9,            # FIRE stop: max |F| (force unit k·R)
        "max_steps": 2_000_000,  # FIRE steps per minimisation
        "max_rounds": 60,        # rescale/re-minimise rounds in the search of jamming
    },
}


# ---------------------------------------------------------------------------
# Numba kernels (lengths in units of R, k = m = 1)
# ---------------------------------------------------------------------------

@njit(cache=False, fastmath=False)
def _forces(x, L, diam, pi, pj, sh, F):
    """Harmonic overlap forces into F; returns (energy, sum δ, max δ, contacts)."""
    n = x.shape[0]
    for a in range(n):
        F[a, 0] = 0.0
        F[a, 1] = 0.0
        F[a, 2] = 0.0
    energy = 0.0
    sdel = 0.0
    mdel = 0.0
    nc = 0
    d2 = diam * diam
    for p in range(pi.shape[0]):
        i = pi[p]
        j = pj[p]
        dx = x[j, 0] - x[i, 0] + sh[p, 0] * L
        dy = x[j, 1] - x[i, 1] + sh[p, 1] * L
        dz = x[j, 2] - x[i, 2] + sh[p, 2] * L
        r2 = dx * dx + dy * dy + dz * dz
        if r2 < d2:
            r = math.sqrt(r2)
            delta = diam - r
            energy += 0.5 * delta * delta
            sdel += delta
            if delta > mdel:
                mdel = delta
            nc += 1
            f = delta / r
            F[i, 0] -= f * dx
            F[i, 1] -= f * dy
            F[i, 2] -= f * dz
            F[j, 0] += f * dx
            F[j, 1] += f * dy
            F[j, 2] += f * dz
    return energy, sdel, mdel, nc


@njit(cache=False, fastmath=False)
def _fire(x, v, F, ref, L, diam, pi, pj, sh, half_skin, ftol, max_steps, st):
    """FIRE steps until max|F| < ftol (return 0), the Verlet list expires (1) or
    max_steps (2). ``st`` = [dt, alpha, n_positive, steps_done] is updated in place."""
    n = x.shape[0]
    dt = st[0]
    alpha = st[1]
    npos = int(st[2])
    steps = int(st[3])
    dtmax = 0.5
    alpha0 = 0.1
    hs2 = half_skin * half_skin
    _forces(x, L, diam, pi, pj, sh, F)
    status = 2
    while steps < max_steps:
        fmax2 = 0.0
        power = 0.0
        vv = 0.0
        ff = 0.0
        for a in range(n):
            for c in range(3):
                f = F[a, c]
                power += f * v[a, c]
                vv += v[a, c] * v[a, c]
                ff += f * f
            fa2 = F[a, 0] * F[a, 0] + F[a, 1] * F[a, 1] + F[a, 2] * F[a, 2]
            if fa2 > fmax2:
                fmax2 = fa2
        if fmax2 < ftol * ftol:
            status = 0
            break
        if power > 0.0:
            scale = alpha * math.sqrt(vv / ff) if ff > 0.0 else 0.0
            for a in range(n):
                for c in range(3):
                    v[a, c] = (1.0 - alpha) * v[a, c] + scale * F[a, c]
            npos += 1
            if npos > 5:
                dt = min(dt * 1.1, dtmax)
                alpha *= 0.99
        else:
            npos = 0
            for a in range(n):
                for c in range(3):
                    x[a, c] -= 0.5 * dt * v[a, c]
                    v[a, c] = 0.0
            dt = max(dt * 0.5, 1e-3)
            alpha = alpha0
        moved = False
        for a in range(n):
            for c in range(3):
                v[a, c] += dt * F[a, c]
                x[a, c] += dt * v[a, c]
            ex = x[a, 0] - ref[a, 0]
            ey = x[a, 1] - ref[a, 1]
            ez = x[a, 2] - ref[a, 2]
            if ex * ex + ey * ey + ez * ez > hs2:
                moved = True
        steps += 1
        _forces(x, L, diam, pi, pj, sh, F)
        if moved:
            status = 1
            break
    st[0] = dt
    st[1] = alpha
    st[2] = npos
    st[3] = steps
    return status


# ---------------------------------------------------------------------------
# Verlet lists
# ---------------------------------------------------------------------------

def _pairs(x: np.ndarray, L: float, cutoff: float):
    """Pairs (i, j, image shift) with |x_j + kL − x_i| < cutoff; x is wrapped in place."""
    np.mod(x, L, out=x)
    x[x >= L] = 0.0
    if cutoff < 0.5 * L:
        tree = cKDTree(x, boxsize=L, balanced_tree=False, compact_nodes=False)
        pr = tree.query_pairs(cutoff, output_type="ndarray")
        pi = np.ascontiguousarray(pr[:, 0], dtype=np.int64)
        pj = np.ascontiguousarray(pr[:, 1], dtype=np.int64)
        sh = -np.rint((x[pj] - x[pi]) / L)
        return pi, pj, np.ascontiguousarray(sh)
    # small cell: enumerate images explicitly (N is tiny here)
    m = int(math.ceil(cutoff / L))
    rng = np.arange(-m, m + 1, dtype=np.float64)
    shifts = np.stack(np.meshgrid(rng, rng, rng, indexing="ij"), -1).reshape(-1, 3)
    n = x.shape[0]
    ii, jj = np.triu_indices(n, 1)
    d = (x[jj] - x[ii])[:, None, :] + shifts[None, :, :] * L
    ok = np.einsum("pkc,pkc->pk", d, d) < cutoff * cutoff
    p_idx, k_idx = np.nonzero(ok)
    return (np.ascontiguousarray(ii[p_idx], dtype=np.int64), np.ascontiguousarray(jj[p_idx], dtype=np.int64),
            np.ascontiguousarray(shifts[k_idx]))


def _spatial_sort(x: np.ndarray, L: float) -> np.ndarray:
    """Permutation putting particles in cell order (cache locality of the force loop)."""
    n = x.shape[0]
    nc = max(1, min(1024, int(round(L / 2.0))))
    c = np.minimum((x / L * nc).astype(np.int64), nc - 1)
    key = (c[:, 0] * nc + c[:, 1]) * nc + c[:, 2]
    return np.argsort(key, kind="stable") if n > 1 else np.arange(n)


class _System:
    """State of the soft-sphere minimisation (R = 1 units)."""

    def __init__(self, x: np.ndarray, L: float, skin: float):
        self.x = np.ascontiguousarray(x, dtype=np.float64)
        self.L = float(L)
        self.skin = float(skin)
        self.v = np.zeros_like(self.x)
        self.F = np.zeros_like(self.x)
        self.pairs = None
        self.total_steps = 0

    def rescale(self, phi_old: float, phi_new: float) -> None:
        s = (phi_old / phi_new) ** (1.0 / 3.0)
        self.x *= s
        self.L *= s
        self.pairs = None

    def _rebuild(self, diam: float) -> None:
        self.pairs = _pairs(self.x, self.L, diam + self.skin)
        self.ref = self.x.copy()

    def minimize(self, diam: float, ftol: float, max_steps: int) -> dict:
        self.v[:] = 0.0
        st = np.array([0.05, 0.1, 0.0, 0.0])
        status = 1
        if self.pairs is None:
            self._rebuild(diam)
        while True:
            pi, pj, sh = self.pairs
            status = _fire(self.x, self.v, self.F, self.ref, self.L, diam, pi, pj, sh,
                           0.5 * self.skin, ftol, max_steps, st)
            if status != 1:
                break
            self._rebuild(diam)
        self.total_steps += int(st[3])
        return self.measure(diam) | {"converged": status == 0, "steps": int(st[3])}

    def measure(self, diam: float) -> dict:
        if self.pairs is None:
            self._rebuild(diam)
        pi, pj, sh = self.pairs
        energy, sdel, mdel, nc = _forces(self.x, self.L, diam, pi, pj, sh, self.F)
        return {"energy": energy, "mean_overlap": sdel / nc if nc else 0.0, "max_overlap": mdel,
                "contacts": nc, "sum_overlap": sdel}


# ---------------------------------------------------------------------------
# public API
# ---------------------------------------------------------------------------

def _check_int(n) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        if isinstance(n, float) and n.is_integer():
            n = int(n)
        else:
            raise InputError(f"N must be an integer >= 2, got {n!r}")
    n = int(n)
    if n < 2:
        raise InputError(f"N must be an integer >= 2, got {n}")
    return n


def pack(n: int, seed: int = 0, radius: float = 1.0, fraction: float | None = None,
         protocol: str = "jam", progress: bool | None = None, **protocol_options) -> Packing:
    """Random periodic packing of ``n`` equal spheres by simulated compaction.

    Parameters
    ----------
    n : number of spheres N ≥ 2 (the cell edge C follows from the result).
    seed : seed of ``numpy.random.Generator(PCG64(seed))``; same n, seed, options and
        version give bit-identical positions on the same platform.
    radius : sphere radius R (> 0); the packing is made at R = 1 and scaled.
    fraction : None (default) → jammed packing, φ ≈ 0.64, overlaps < 1e-4·R, isostatic
        contacts. A number F in (0, ≈0.63] → compaction stopped at φ = F exactly, with
        zero overlaps. F > 0.7405 (Kepler) or above the jamming point the protocol
        reaches raises InputError.
    protocol : ``"jam"`` (FIRE soft-sphere jamming, O'Hern et al. 2003).
    progress : tqdm bar on stderr (φ, mean overlap, steps); default on for N ≥ 10⁴.
    protocol_options (lengths in units of R):
        phi_start (0.70) – random start fraction; must be above jamming. Higher values
            give slightly lower final φ and longer first minimisation; below ~0.66 the
            start may be unjammed (then φ is raised until it jams).
        overlap_target (2e-6) – mean contact overlap at which the search stops; the final
            φ exceeds the zero-pressure jamming point by ≈ 3·overlap_target/2·φ
            (negligible) and smaller values need tighter, slower minimisation.
        max_overlap (1e-4) – largest overlap tolerated in the jammed result.
        fraction_margin (1e-6) – relative diameter inflation used in fraction mode, so
            the true spheres are left with strictly positive gaps.
        skin (0.3) – Verlet skin; affects speed only.
        ftol (1e-9) – FIRE convergence, max |force| in units k·R; must stay well below
            overlap_target (forces equal overlaps); looser values speed up but leave
            the network less equilibrated.
        max_steps (2e6) – FIRE step cap per minimisation; max_rounds (60) – cap on the
            rescale/re-minimise rounds.

    Returns
    -------
    Packing with ``meta`` holding seed, protocol, options, version, φ, overlaps,
    steps and timing.
    """
    t0 = time.perf_counter()
    n = _check_int(n)
    try:
        radius = float(radius)
    except (TypeError, ValueError):
        raise InputError(f"radius must be a positive number, got {radius!r}") from None
    if not math.isfinite(radius) or radius <= 0:
        raise InputError(f"radius must be a finite positive number, got {radius}")
    if protocol not in PROTOCOLS:
        raise InputError(f"unknown protocol {protocol!r}; choose one of {', '.join(PROTOCOLS)}")
    opts = dict(PROTOCOLS[protocol])
    unknown = set(protocol_options) - set(opts)
    if unknown:
        raise InputError(f"unknown option(s) for protocol {protocol!r}: {', '.join(sorted(unknown))}")
    opts.update(protocol_options)
    if fraction is not None:
        try:
            fraction = float(fraction)
        except (TypeError, ValueError):
            raise InputError(f"fraction must be a number, got {fraction!r}") from None
        if not math.isfinite(fraction) or fraction <= 0 or fraction > MAX_FRACTION:
            raise InputError(f"target fraction must be in (0, {MAX_FRACTION:.4f}] (Kepler bound), got {fraction}")
    if not (0.0 < float(opts["phi_start"]) < MAX_FRACTION):
        raise InputError(f"phi_start must be in (0, {MAX_FRACTION:.4f}), got {opts['phi_start']}")
    if progress is None:
        progress = n >= 10_000

    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        if fraction is None:
            x, L, info = _jam(n, seed, opts, progress)
        else:
            x, L, info = _quench(n, seed, fraction, opts, progress)
    phi = n * 4.0 * math.pi / 3.0 / L**3
    meta = {
        "generator": "micromacro.compaction.pack",
        "version": __version__,
        "protocol": protocol,
        "seed": int(seed),
        "n": n,
        "fraction_target": fraction,
        "options": {k: opts[k] for k in sorted(opts)},
        "packing_fraction": phi,
        **info,
        "time_s": round(time.perf_counter() - t0, 3),
    }
    return Packing(x * radius, L * radius, radius, meta)


def _random_start(n: int, seed: int, phi: float, opts: dict) -> _System:
    rng = np.random.Generator(np.random.PCG64(seed))
    L = (n * 4.0 * math.pi / 3.0 / phi) ** (1.0 / 3.0)
    x = rng.random((n, 3)) * L
    x = x[_spatial_sort(x, L)]
    return _System(x, L, opts["skin"])


def _bar(progress: bool, n: int):
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=None, file=sys.stderr, desc=f"pack N={n}", unit=" round", leave=False)


def _jam(n: int, seed: int, opts: dict, progress: bool):
    """Jamming search (see module docstring); returns positions, cell, info (R = 1)."""
    diam = 2.0
    target = float(opts["overlap_target"])
    ftol = float(opts["ftol"])
    max_steps = int(opts["max_steps"])
    phi = float(opts["phi_start"])
    sysm = _random_start(n, seed, phi, opts)
    bar = _bar(progress, n)
    # jammed/unjammed decision: mean overlap far above the force tolerance
    jam_thresh = max(20.0 * ftol, 1e-3 * target)
    lo = None   # highest unjammed phi seen
    hi = None   # (phi, mean_overlap) of lowest jammed state
    prev = None
    best = None
    rounds = 0
    res = sysm.minimize(diam, ftol, max_steps)
    while True:
        rounds += 1
        jammed = res["mean_overlap"] > jam_thresh
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"phi={phi:.5f} overlap={res['mean_overlap']:.2e} steps={sysm.total_steps}")
        if jammed:
            ok = (0.5 * target <= res["mean_overlap"] <= 2.0 * target
                  and res["max_overlap"] < float(opts["max_overlap"]))
            state = (phi, res["mean_overlap"])
            if ok:
                best = (sysm.x.copy(), sysm.L, phi, res)
                break
            if hi is None or phi < hi[0]:
                hi = state
            # secant on mean overlap vs phi; first step: affine estimate
            if prev is not None and prev[1] > jam_thresh and prev[0] != phi:
                slope = (res["mean_overlap"] - prev[1]) / (phi - prev[0])
                if slope <= 0:
                    slope = diam / (3.0 * phi)
            else:
                slope = diam / (3.0 * phi)
            new = phi - (res["mean_overlap"] - target) / slope
            prev = state
        else:
            lo = phi if lo is None else max(lo, phi)
            if hi is None:
                new = phi * 1.01
            else:
                new = None
        if lo is not None and hi is not None:
            if new is None or not (lo < new < hi[0]):
                new = 0.5 * (lo + hi[0])
        new = min(new, MAX_FRACTION - 1e-6)
        if rounds >= int(opts["max_rounds"]) or (hi is not None and lo is not None and hi[0] - lo < 1e-12):
            break
        sysm.rescale(phi, new)
        phi = new
        res = sysm.minimize(diam, ftol, max_steps)
    if bar is not None:
        bar.close()
    if best is None:
        # fall back to the last state (reported in meta); still a valid packing
        best = (sysm.x.copy(), sysm.L, phi, res)
    x, L, phi, res = best
    info = {"rounds": rounds, "steps": sysm.total_steps, "converged": bool(res["converged"]),
            "mean_overlap": res["mean_overlap"], "max_overlap": res["max_overlap"],
            "overlap_tolerance": float(opts["max_overlap"])}
    if res["max_overlap"] >= float(opts["max_overlap"]):
        import warnings

        warnings.warn(f"pack: largest overlap {res['max_overlap']:.3g} R exceeds the tolerance "
                      f"{opts['max_overlap']:g} R after {rounds} rounds", stacklevel=3)
    return np.mod(x, L), L, info


def _quench(n: int, seed: int, fraction: float, opts: dict, progress: bool):
    """Compaction stopped at φ = fraction with zero overlaps (R = 1)."""
    ftol = float(opts["ftol"])
    margin = float(opts["fraction_margin"])
    diam = 2.0 * (1.0 + margin)
    sysm = _random_start(n, seed, fraction, opts)
    bar = _bar(progress, n)
    res = sysm.minimize(diam, ftol, int(opts["max_steps"]))
    rounds = 1
    # finish until no true overlap is left
    while res["max_overlap"] >= 2.0 * margin and rounds < int(opts["max_rounds"]):
        if res["mean_overlap"] > max(20 * ftol, 1e-3 * opts["overlap_target"]) and res["converged"]:
            break
        res = sysm.minimize(diam, ftol * 0.1, int(opts["max_steps"]))
        rounds += 1
    if bar is not None:
        bar.update(rounds)
        bar.close()
    true = sysm.measure(2.0)
    if true["max_overlap"] > 0.0:
        raise InputError(
            f"target fraction {fraction} is above what protocol 'jam' reaches here: the compaction "
            f"jams before (largest overlap {true['max_overlap']:.2g} R); use fraction <= 0.63 or "
            f"omit it for the jammed packing (phi ~ 0.64)")
    info = {"rounds": rounds, "steps": sysm.total_steps, "converged": bool(res["converged"]),
            "mean_overlap": 0.0, "max_overlap": 0.0, "overlap_tolerance": 0.0}
    return np.mod(sysm.x, sysm.L), sysm.L, info
