"""Random dense periodic packings of equal spheres by simulated compaction.

The paper's assemblies were made "by a compaction process" in a periodic cube with
YADE; their packing fraction 4πNR³/(3C³) tends to ≈ 0.625 for large N (Fig. 2), close
to random close packing (≈ 0.64). :func:`pack` makes such packings itself.

Algorithm (chosen by measurement, see ``benchmarks/bench_packing.py``): soft-sphere
energy minimisation with FIRE (Bitzek et al. 2006, with the FIRE 2.0 step correction of
Guénolé et al. 2020) of harmonic overlaps U = ½ Σ δ², δ = 2R − L > 0, O'Hern et al.
(2003) style. The hot loop (forces + FIRE steps) is Numba-compiled; the Verlet list
(cutoff 2R + skin) comes from a Numba periodic cell list (about 2× faster than
``cKDTree(boxsize=C)`` here), from cKDTree for cells between 2 and 3 cutoffs, and from an
explicit image enumeration for cells smaller than 2(2R + skin), so N = 2 works. BLAS is
limited to one thread (threadpoolctl) during the run. The force loop is branchless
(≈ 80 % of the listed pairs touch) and pairs are stored compactly (int32 indices, int8
image shifts; the cell list fills cells by a counting sort), which made force
evaluations ≈ 12 % and list rebuilds ≈ 10 % faster at N = 1e5 with bit-identical results.
Two threads by default for N ≥ 5000: the half pair list, the particles and the cells of
the neighbour search (a 14-cell half stencil) are split into NCHUNK = 2 fixed chunks
(slabs of the spatially sorted cell); partial sums are combined in chunk order, so the
trajectory is bit-identical for 1 or 2 threads. At N = 1e5 this cut the time per FIRE
step from 5.3 ms to 3.0–3.6 ms (whole packing 212 s and 311 s for seeds 1 and 2, against
417 s before; neighbour search 42 → 20 ms). Forces are owner-computes: a chunk writes
the forces of the particles it owns straight into F, and the j-share of the ≈ 1 % of
pairs that cross into the other chunk goes through slots added after a barrier (this
replaced one full force buffer per chunk and their summation: −4.4 % / −9.3 % / −3.5 %
per FIRE step at N = 1.25e6 / 2.7e5 / 1e4, same run, together with the lazy list test
below). The Verlet list expires when the two largest displacements since the rebuild
add up to the skin (exact; ≈ 20 % fewer rebuilds than "largest > skin/2"); that sum is
bounded by its last exact value plus twice each step's largest displacement, and only
recomputed (a pass over the reference positions) when the bound reaches the skin.
The skin of each new list follows the motion (``_adapted_skin``: √(SKIN_COST·u) for a
growth rate u of that sum, from the life of the previous list): the fastest particles,
which set u, move faster in larger cells, and at N = 1e6 lists of skin 0.15 lasted 15 steps
early in the first decompression (rebuilds 35 % of the time there; adapted: 47.4 → 36.9 ms
per step). Owner-computes, lazy list test and adapted skin together, whole packings in
the same session: 1e4 0.245 vs 0.244 ms per FIRE step (3 seeds, unchanged), 1e5 2.33 vs
2.41 ms (2 seeds, −3.5 %).
A Morton (Z-order) numbering instead of the slab order made steps slower (1.25e6:
37.6 → 44.4 ms, cells of 2 R; 40.5 ms with cells of 1 R). On a loaded machine, or with several
packings side by side as in studies, use ``threads=1``. Kernels are cached on disk by
Numba (the first call compiles for ≈ 6 s, later processes start in ≈ 1 s).
The search and final rounds stop when all but N/1000 particles are below the force
tolerance (and those below 10×it, ``ftol_share``): the FIRE rounds were dominated by a tail
in which a few near-rattlers (1–4 contacts, sliding along floppy directions) converge
slowly, and the max criterion waited for them (N = 1e5: 72.7k → 24.7k and 83.1k → 25.0k
steps for seeds 1 and 2, 174 → 62 s, same φ and z; N = 1e4, 3 seeds: 23–31k → 16–17k;
N = 1e6: 33.5k steps, 18.8 min, where the max criterion had not finished the first
decompression after 94k steps). The history below was measured with the max criterion.
The first minimisation (at phi_start, from random centres) stops on the rms force:
its fine equilibrium is undone by the first decompression anyway (N = 3e4, 3 seeds:
−17 % time; N = 1e5: that round 18 900 → 2 060 steps, whole packing 212 → 197 s and
311 → 196 s for seeds 1 and 2; N = 1e6: 32 665 steps / 30.6 min → 2 115 steps / 3 min).
With the max criterion the decompression rounds were the bottleneck and their FIRE
steps grew like N^0.5–0.6 (first decompression, 0.70 → 0.650: 1e4 5–8.5k, 1e5 24–35k,
5e5 73.7k steps; whole packing 1e5 ≈ 70k, 5e5 160k steps at 16 ms each, 44 min, and with the adapted skin 178k
steps at 12.7 ms, 37.7 min; first decompression at 5e5 71.2k steps at 13.9 ms; at 1e6 the first round took 159 s
and the first decompression was unfinished after 94.1k steps, 52 min, 31–36 ms per step).
Tried and rejected (measured at N = 5e3–1e5): a one-pass enthalpy (cell + particles)
FIRE to the target pressure (15× more steps than the unloading rounds), linear
continuation of the positions between rounds (no fewer steps), looser search
tolerances (the jammed/unjammed decisions fail: 5× more steps), other FIRE constants
(N_delay 20, α_start 0.25: within the ±20 % seed-to-seed scatter of the step count),
the rms stop also in the search rounds (their saved steps reappear in the tight final
round, and the loose states overestimate the overlap by 10–600 %, so the final aim
misses: 1–5x more steps at 1e4; only in the first search round: its 27k steps at 1e5
drop to 900 but the next two rounds grow from 40k to 68k, 204 s vs 196 s), L-BFGS
(scipy) instead of FIRE (one round at 1e4: 17.5k gradient evaluations, about half of
them for the stopping test, against 6.0k FIRE steps; 25x the time), Newton–CG with an AMG-preconditioned Hessian for the final round
(contacts open and close: line-search steps of 1e-4 to 6e-2 of Newton's), smaller Verlet skins near
jamming (0.1, 0.07: same time per step within 3 %), an owner-computes full (CSR)
neighbour list with the FIRE sums fused in (−15 % per step at 1.25e6, +20 % at 8e4)
and blocked or i-grouped force loops (the force on i summed in registers; slower: Numba
does not vectorise the gathers); float32 force buffers (1.25e6: 34.6 → 43.5 ms per step).
A block-stratified start (equal counts in cubes of edge 10 R, uniform inside) to
suppress long-wavelength density fluctuations: no fewer steps (3e4: +22 %; 1e5 seed 2:
89.6k vs 77.2k steps). The step count is chaotic: a different summation order
(another skin) moves it by ±15 %, so protocol changes were judged on several seeds.
What the costly rounds are: in the first decompression (N = 1e5) the residual force does
not decay smoothly; rearrangements set off bursts in which the whole cell moves again
(99 % of 6 R blocks above 0.3× the force tolerance, from 5–40 % between bursts). Also
tried for them (first decompression unless stated, steps of that round): a coarse-grid
preconditioner in FIRE (particle forces onto a periodic grid of 2.5–6 R, isotropic
elastic Green's function by FFT, displacement interpolated back; N = 1e4: 5.5k steps
without, 5.6k–170k with it, the more so the stronger the correction: the slow part is not
long-wavelength), a floor on the FIRE mixing α (0.02: 1e4, 3 seeds, 20.5k → 14.1k steps,
but 1e5 24.4k → 27.2k; 0.01 / 0.04 / 0.08 at 1e4: 19.5k / 17.2k / 26.8k), per-particle
velocity resets where F·v < 0 (2–5× more steps; in blocks of 8 / 16 R, 1e5: 51.3k /
35.5k vs 29.2k), contact dashpots on the normal relative
velocity (γ = 0.05, 0.15: 1e4 18.1k → 17.3k / 18.1k steps, 1e5 29.2k → 26.7k, each step
2.6× dearer), phi_start 0.66 (3e4, 3 seeds, whole packing: 124k → 203k steps, φ 0.639),
compaction from below (zero-overlap quench at 0.62, then the search from 0.655: 3e4
65.1k vs 41.0k steps, φ 0.638; unjammed relaxation slows down near jamming: fraction
mode at 3e4 takes 1.3k / 8.3k / 46k steps at φ = 0.62 / 0.63 / 0.635), other unloading
factors per round (``decompress`` 0.03: 1e5 seed 1, the first two decompressions alone took
55.6k + 26.5k steps against 75.4k for the whole packing at 0.1; 0.3: 9 rounds, 87.6k
steps). How FIRE runs in these rounds (3e4): uphill resets are rare (95 in the 16.4k steps
of the first decompression, 19–25 in the later rounds) and the step stays at dt_max
(mean 0.49 of 0.5), so between resets it is nearly undamped dynamics with α → 0.

Protocol ``"jam"`` (default): N uniform random centres at ``phi_start`` (well above
jamming), minimise, then unload gradually: rescale the cell affinely so that the mean
contact overlap should drop tenfold (secant on overlap vs φ; bisection if the state
unjams) and re-minimise, until the minimised state is jammed at a tiny pressure (mean
contact overlap ≈ ``overlap_target``·R, largest overlap < 1e-4·R). The result is an
isostatic, amorphous, isotropic packing at φ ≈ 0.643 (z ≈ 6 among non-rattlers, ~2 %
rattlers). FIRE tolerances are relative to the overlap aimed at, so the search rounds
are cheap and only the final state is equilibrated tightly (1 % force residual).

With ``fraction=F`` the compaction instead stops at φ = F: random centres at F are
relaxed (FIRE) with the diameter inflated by a factor (1 + ``fraction_margin``) until no
inflated pair overlaps, so the returned packing (true radius) has zero overlaps and
φ = F exactly. If the relaxation jams (F above the quench's jamming point, ≈ 0.64), an
InputError says so.
"""

from __future__ import annotations

import math
import os
import sys
import time
from typing import Any

import numpy as np
from numba import njit, prange
from scipy.spatial import cKDTree

from micromacro._version import __version__
from micromacro.core.packing import Packing
from micromacro.errors import InputError

__all__ = ["pack", "PROTOCOLS", "MAX_FRACTION", "OVERLAP_TOLERANCE"]

#: Kepler's bound: no packing of equal spheres is denser than π/√18.
MAX_FRACTION = math.pi / math.sqrt(18.0)
#: largest overlap left in a jammed packing, in units of R (issue 3).
OVERLAP_TOLERANCE = 1e-4
#: highest target fraction each protocol can stop at (its quench jams above ≈ 0.64)
REACHABLE = {"jam": 0.645}
#: protocols and their options with defaults (all lengths in units of R)
PROTOCOLS: dict[str, dict[str, Any]] = {
    "jam": {
        "phi_start": 0.70,  # initial random fraction (must exceed jamming)
        "overlap_target": 5e-6,  # target mean contact overlap / R at the end
        "max_overlap": OVERLAP_TOLERANCE,
        "fraction_margin": 1e-6,  # diameter inflation for the zero-overlap fraction mode
        "decompress": 0.1,  # each round aims at this factor times the current overlap
        "skin": 0.3,  # Verlet skin / R (first minimisation)
        "skin_jammed": 0.15,  # Verlet skin / R near jamming
        "dt_max": 0.5,  # largest FIRE time step (units sqrt(m/k))
        "ftol_rel": 1e-2,  # final FIRE stop: max |F| < ftol_rel * overlap_target
        "ftol_search": 1e-2,  # FIRE stop in the search rounds, relative to the aimed overlap
        "ftol_start": 1e-2,  # FIRE stop of the first minimisation, relative to 3e-2
        "rms_start": 1e-2,  # ... or when rms |F| < rms_start * 3e-2 (0: max criterion only)
        "ftol_share": 1e-3,  # ... except for at most this share of N (below FTOL_CAP * ftol)
        "max_steps": 2_000_000,  # FIRE steps per minimisation
        "max_rounds": 60,  # rescale/re-minimise rounds in the search of jamming
    },
}


# ---------------------------------------------------------------------------
# Numba kernels (lengths in units of R, k = m = 1)
# ---------------------------------------------------------------------------


@njit(cache=True, fastmath=False)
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
        # branchless (most listed pairs touch, and a mispredicted branch costs more than
        # the sqrt): a pair without overlap adds exact zeros, so the sums are the same
        # as when it is skipped
        r = math.sqrt(r2)
        delta = max(diam - r, 0.0)
        energy += 0.5 * delta * delta
        sdel += delta
        mdel = max(mdel, delta)
        nc += r2 < d2
        f = delta / r
        F[i, 0] -= f * dx
        F[i, 1] -= f * dy
        F[i, 2] -= f * dz
        F[j, 0] += f * dx
        F[j, 1] += f * dy
        F[j, 2] += f * dz
    return energy, sdel, mdel, nc


#: the particles (and their pairs) are split into this many fixed chunks, combined in a
#: fixed order: results do not depend on the thread count
NCHUNK = 2
#: measured d(mean overlap)/dφ near jamming (R = 1, N = 1e4-3e4: 0.64); affine 2/(3φ) ≈ 1
SLOPE = 0.65
#: FIRE constants: alpha_start, N_delay, f_inc, f_dec, f_alpha
FIRE = [0.1, 5, 1.1, 0.5, 0.99]


@njit(cache=True)
def _chunk_plan(n, pi, pj, nch):
    """Chunk c owns particles [n c / nch, n (c+1) / nch) and their pairs (sorted by i):
    pair ranges pp[c]:pp[c+1]; cs[c]:cs[c+1] are its slots for cross pairs (j owned by
    another chunk)."""
    pp = np.zeros(nch + 1, np.int64)
    cs = np.zeros(nch + 1, np.int64)
    for c in range(nch):
        lo = n * c // nch
        hi = n * (c + 1) // nch
        p0 = np.searchsorted(pi, lo)
        p1 = np.searchsorted(pi, hi)
        pp[c] = p0
        pp[c + 1] = p1
        k = 0
        for p in range(p0, p1):
            if pj[p] < lo or pj[p] >= hi:
                k += 1
        cs[c + 1] = cs[c] + k
    return pp, cs


@njit(parallel=True, cache=True, fastmath=False)
def _forces_owned(x, L, diam, pi, pj, sh, F, pp, cs, cj, cb):
    """Harmonic overlap forces into F, owner-computes (no reductions: the FIRE loop).

    Chunk c adds the forces of its pairs to the particles it owns; the j-share of a
    cross pair (≈ 1 % of the pairs: slab boundaries) goes to slot cb[k], which the
    owner of j adds after a barrier, in slot order. The summation order is fixed, so
    the result does not depend on the number of threads."""
    n = x.shape[0]
    nch = pp.shape[0] - 1
    for c in prange(nch):
        lo = n * c // nch
        hi = n * (c + 1) // nch
        for a in range(lo, hi):
            F[a, 0] = 0.0
            F[a, 1] = 0.0
            F[a, 2] = 0.0
        k = cs[c]
        for p in range(pp[c], pp[c + 1]):
            i = pi[p]
            j = pj[p]
            dx = x[j, 0] - x[i, 0] + sh[p, 0] * L
            dy = x[j, 1] - x[i, 1] + sh[p, 1] * L
            dz = x[j, 2] - x[i, 2] + sh[p, 2] * L
            r = math.sqrt(dx * dx + dy * dy + dz * dz)
            f = max(diam - r, 0.0) / r  # branchless, see _forces
            fx = f * dx
            fy = f * dy
            fz = f * dz
            F[i, 0] -= fx
            F[i, 1] -= fy
            F[i, 2] -= fz
            if lo <= j < hi:
                F[j, 0] += fx
                F[j, 1] += fy
                F[j, 2] += fz
            else:
                cj[k] = j
                cb[k, 0] = fx
                cb[k, 1] = fy
                cb[k, 2] = fz
                k += 1
    for c in prange(nch):
        lo = n * c // nch
        hi = n * (c + 1) // nch
        for d in range(nch):
            if d != c:
                for k in range(cs[d], cs[d + 1]):
                    j = cj[k]
                    if lo <= j < hi:
                        F[j, 0] += cb[k, 0]
                        F[j, 1] += cb[k, 1]
                        F[j, 2] += cb[k, 2]


@njit(cache=True, inline="always")
def _top2(m1, m2, e):
    """The two largest of (m1 >= m2, e)."""
    if e > m1:
        return e, m1
    if e > m2:
        return m1, e
    return m1, m2


@njit(parallel=True, cache=True, fastmath=False)
def _displacement_bound(x, ref, nch):
    """Sum of the two largest displacements |x − ref| (bounds any pair's distance change)."""
    n = x.shape[0]
    top = np.zeros((nch, 2))
    for c in prange(nch):
        m1 = 0.0
        m2 = 0.0
        for a in range(n * c // nch, n * (c + 1) // nch):
            ex = x[a, 0] - ref[a, 0]
            ey = x[a, 1] - ref[a, 1]
            ez = x[a, 2] - ref[a, 2]
            m1, m2 = _top2(m1, m2, ex * ex + ey * ey + ez * ez)
        top[c, 0] = m1
        top[c, 1] = m2
    m1 = 0.0
    m2 = 0.0
    for c in range(nch):
        m1, m2 = _top2(m1, m2, top[c, 0])
        m1, m2 = _top2(m1, m2, top[c, 1])
    return math.sqrt(m1) + math.sqrt(m2)


#: with ``nover`` > 0 FIRE may stop while up to nover particles have ftol <= |F| < FTOL_CAP·ftol
FTOL_CAP = 10.0


@njit(parallel=True, cache=True, fastmath=False)
def _fire(
    x,
    v,
    F,
    ref,
    L,
    diam,
    pi,
    pj,
    sh,
    pp,
    cs,
    cj,
    cb,
    half_skin,
    ftol,
    rtol,
    nover,
    max_steps,
    st,
    dtmax,
):
    """FIRE steps until at most ``nover`` particles have |F| >= ftol (0: max|F| < ftol) or
    rms|F| < rtol (return 0), the Verlet list expires (1) or max_steps (2); with nover > 0 all
    must be below FTOL_CAP·ftol. ``st`` = [dt, alpha, n_positive, steps_done] is updated in place.

    Forces, the FIRE sums and the update run over NCHUNK fixed chunks (prange);
    partial results are combined in chunk order, so the trajectory is bit-identical
    for any number of threads."""
    n = x.shape[0]
    nch = pp.shape[0] - 1
    dt = st[0]
    alpha = st[1]
    npos = int(st[2])
    steps = int(st[3])
    alpha0 = st[4]
    ndelay = int(st[5])
    finc = st[6]
    fdec = st[7]
    falpha = st[8]
    skin2 = 2.0 * half_skin
    part = np.zeros((nch, 5))
    top = np.zeros(nch)  # largest squared displacement of the step, per chunk
    ftol2 = ftol * ftol
    _forces_owned(x, L, diam, pi, pj, sh, F, pp, cs, cj, cb)
    bound = _displacement_bound(x, ref, nch)
    status = 2
    while steps < max_steps:
        for c in prange(nch):  # the FIRE sums
            lo = n * c // nch
            hi = n * (c + 1) // nch
            fmax2 = 0.0
            power = 0.0
            vv = 0.0
            ff = 0.0
            over = 0
            for a in range(lo, hi):
                fa2 = 0.0
                for k in range(3):
                    f = F[a, k]
                    power += f * v[a, k]
                    vv += v[a, k] * v[a, k]
                    fa2 += f * f
                ff += fa2
                over += fa2 >= ftol2
                if fa2 > fmax2:
                    fmax2 = fa2
            part[c, 0] = fmax2
            part[c, 1] = power
            part[c, 2] = vv
            part[c, 3] = ff
            part[c, 4] = over
        fmax2 = part[0, 0]
        power = part[0, 1]
        vv = part[0, 2]
        ff = part[0, 3]
        over = part[0, 4]
        for c in range(1, nch):
            fmax2 = max(fmax2, part[c, 0])
            power += part[c, 1]
            vv += part[c, 2]
            ff += part[c, 3]
            over += part[c, 4]
        if (over <= nover and fmax2 < FTOL_CAP * FTOL_CAP * ftol2) or ff < n * rtol * rtol:
            status = 0
            break
        if power > 0.0:
            scale = alpha * math.sqrt(vv / ff) if ff > 0.0 else 0.0
            keep = 1.0 - alpha
            back = 0.0
            npos += 1
            if npos > ndelay:
                dt = min(dt * finc, dtmax)
                alpha *= falpha
        else:  # uphill: step back half a step, stop, shorten the step (FIRE 2.0)
            scale = 0.0
            keep = 0.0
            back = 0.5 * dt
            npos = 0
            dt = max(dt * fdec, 1e-3)
            alpha = alpha0
        for c in prange(nch):  # one fused pass: mix, kick, drift, Verlet-list check
            lo = n * c // nch
            hi = n * (c + 1) // nch
            dmax2 = 0.0  # largest squared displacement of this step
            for a in range(lo, hi):
                d2 = 0.0
                for k in range(3):
                    vc = v[a, k]
                    xo = x[a, k]
                    xc = xo - back * vc
                    vc = keep * vc + scale * F[a, k] + dt * F[a, k]
                    v[a, k] = vc
                    xn = xc + dt * vc
                    x[a, k] = xn
                    d2 += (xn - xo) * (xn - xo)
                if d2 > dmax2:
                    dmax2 = d2
            top[c] = dmax2
        steps += 1
        _forces_owned(x, L, diam, pi, pj, sh, F, pp, cs, cj, cb)
        # the list stays exact while no pair distance can have changed by more than the
        # skin: |d_i| + |d_j| <= sum of the two largest displacements since the rebuild.
        # That sum grows by at most twice this step's largest displacement: the exact
        # sum (a pass over ref) is needed only when this bound reaches the skin, so the
        # list expires at the same step as with the exact test at every step
        bound += 2.0 * math.sqrt(top.max())
        if bound * (1.0 + 1e-12) + 1e-12 > skin2:
            bound = _displacement_bound(x, ref, nch)
            if bound > skin2:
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


@njit(cache=True)
def _cell_sort(x, L, nc):
    """Counting sort of the particles into nc³ cells: (cstart, member, xs, cidx)."""
    n = x.shape[0]
    cs = L / nc
    ncell = nc * nc * nc
    cstart = np.zeros(ncell + 1, np.int64)
    cid = np.empty(n, np.int64)
    for a in range(n):
        cx = min(int(x[a, 0] / cs), nc - 1)
        cy = min(int(x[a, 1] / cs), nc - 1)
        cz = min(int(x[a, 2] / cs), nc - 1)
        c = (cx * nc + cy) * nc + cz
        cid[a] = c
        cstart[c + 1] += 1
    for c in range(ncell):
        cstart[c + 1] += cstart[c]
    fill = cstart[:ncell].copy()
    member = np.empty(n, np.int32)
    xs = np.empty((n, 3), np.float64)  # positions in cell order (locality)
    for a in range(n):  # ascending a: members of a cell stay in ascending order
        c = cid[a]
        k = fill[c]
        member[k] = a
        xs[k, 0] = x[a, 0]
        xs[k, 1] = x[a, 1]
        xs[k, 2] = x[a, 2]
        fill[c] = k + 1
    return cstart, member, xs


@njit(cache=True, inline="always")
def _wrap(b, nc):
    """Periodic cell index and image shift of cell coordinate b in [-1, nc]."""
    if b < 0:
        return b + nc, -1
    if b >= nc:
        return b - nc, 1
    return b, 0


@njit(parallel=True, cache=True)
def _cell_pairs(x, L, cutoff, cap):
    """Pairs within ``cutoff`` by a periodic cell list (needs L >= 3·cutoff), half stencil.

    Each pair once: within a cell, members in order; to the 13 neighbour cells with a
    lexicographically positive offset. Cells are split into NCHUNK contiguous slabs
    searched in parallel into separate buffers (``cap`` pairs each); the result is the
    same for any thread count. Returns (counts, pi, pj, sh) per chunk; a count larger
    than ``cap`` means the buffer was too small (rerun with a larger one)."""
    nc = int(L / cutoff)
    ncell = nc * nc * nc
    cstart, member, xs = _cell_sort(x, L, nc)
    c2 = cutoff * cutoff
    nch = NCHUNK
    counts = np.zeros(nch, np.int64)
    pi = np.empty((nch, cap), np.int32)
    pj = np.empty((nch, cap), np.int32)
    sh = np.empty((nch, cap, 3), np.int8)
    for ch in prange(nch):
        cnt = 0
        for c in range(ncell * ch // nch, ncell * (ch + 1) // nch):
            ax = c // (nc * nc)
            ay = (c // nc) % nc
            az = c % nc
            # particle-major: the pairs of one particle come out together
            for k in range(cstart[c], cstart[c + 1]):
                for o in range(14):  # the own cell, then half of the 26 neighbours
                    q = (
                        o + 13
                    )  # offsets 13..26 of the 3x3x3 block: (0,0,0), then lexicographically > 0
                    bx, sx = _wrap(ax + q // 9 - 1, nc)
                    by, sy = _wrap(ay + (q // 3) % 3 - 1, nc)
                    bz, sz = _wrap(az + q % 3 - 1, nc)
                    cb = (bx * nc + by) * nc + bz
                    xa = xs[k, 0] - sx * L
                    ya = xs[k, 1] - sy * L
                    za = xs[k, 2] - sz * L
                    k0 = k + 1 if o == 0 else cstart[cb]
                    for k2 in range(k0, cstart[cb + 1]):
                        dx = xs[k2, 0] - xa
                        dy = xs[k2, 1] - ya
                        dz = xs[k2, 2] - za
                        if dx * dx + dy * dy + dz * dz < c2:
                            if cnt < cap:
                                pi[ch, cnt] = member[k]
                                pj[ch, cnt] = member[k2]
                                sh[ch, cnt, 0] = sx
                                sh[ch, cnt, 1] = sy
                                sh[ch, cnt, 2] = sz
                            cnt += 1
        counts[ch] = cnt
    return counts, pi, pj, sh


@njit(cache=True)
def _sort_pairs(n, pi, pj, sh):
    """Stable counting sort of the pairs by i: the force loop then reads x[i] and adds
    to row i of its buffer in particle order (N = 1.25e6: force loop 23.0 -> 20.8 ms per
    evaluation, same run; no change at 1e4 and 2.7e5, where the arrays fit in cache)."""
    start = np.zeros(n + 1, np.int64)
    for p in range(pi.shape[0]):
        start[pi[p] + 1] += 1
    for a in range(n):
        start[a + 1] += start[a]
    qi = np.empty_like(pi)
    qj = np.empty_like(pj)
    qs = np.empty_like(sh)
    for p in range(pi.shape[0]):
        i = pi[p]
        k = start[i]
        start[i] = k + 1
        qi[k] = i
        qj[k] = pj[p]
        qs[k, 0] = sh[p, 0]
        qs[k, 1] = sh[p, 1]
        qs[k, 2] = sh[p, 2]
    return qi, qj, qs


def _pairs(x: np.ndarray, L: float, cutoff: float):
    """Pairs (i, j, image shift) with |x_j + kL − x_i| < cutoff, sorted by i; x is
    wrapped in place."""
    return _sort_pairs(x.shape[0], *_pairs_unsorted(x, L, cutoff))


def _pairs_unsorted(x: np.ndarray, L: float, cutoff: float):
    """The pairs of :func:`_pairs` in the order the search finds them."""
    np.mod(x, L, out=x)
    x[x >= L] = 0.0
    if cutoff * 3.0 <= L:
        cap = int(1.3 * x.shape[0] * 0.75 * cutoff**3 / 2.0 / NCHUNK) + 64
        counts, pi, pj, sh = _cell_pairs(x, L, cutoff, cap)
        if counts.max() > cap:
            counts, pi, pj, sh = _cell_pairs(x, L, cutoff, int(counts.max()))
        return (
            np.concatenate([pi[c, : counts[c]] for c in range(NCHUNK)]),
            np.concatenate([pj[c, : counts[c]] for c in range(NCHUNK)]),
            np.concatenate([sh[c, : counts[c]] for c in range(NCHUNK)]),
        )
    if cutoff < 0.5 * L:
        tree = cKDTree(x, boxsize=L, balanced_tree=False, compact_nodes=False)
        pr = tree.query_pairs(cutoff, output_type="ndarray")
        pi = np.ascontiguousarray(pr[:, 0], dtype=np.int32)
        pj = np.ascontiguousarray(pr[:, 1], dtype=np.int32)
        sh = -np.rint((x[pj] - x[pi]) / L)
        return pi, pj, np.ascontiguousarray(sh, dtype=np.int8)
    # small cell: enumerate images explicitly (N is tiny here)
    m = int(math.ceil(cutoff / L))
    rng = np.arange(-m, m + 1, dtype=np.float64)
    shifts = np.stack(np.meshgrid(rng, rng, rng, indexing="ij"), -1).reshape(-1, 3)
    n = x.shape[0]
    ii, jj = np.triu_indices(n, 1)
    d = (x[jj] - x[ii])[:, None, :] + shifts[None, :, :] * L
    ok = np.einsum("pkc,pkc->pk", d, d) < cutoff * cutoff
    p_idx, k_idx = np.nonzero(ok)
    return (
        np.ascontiguousarray(ii[p_idx], dtype=np.int32),
        np.ascontiguousarray(jj[p_idx], dtype=np.int32),
        np.ascontiguousarray(shifts[k_idx], dtype=np.int8),
    )


def _spatial_sort(x: np.ndarray, L: float) -> np.ndarray:
    """Permutation putting particles in cell order (cache locality of the force loop)."""
    n = x.shape[0]
    nc = max(1, min(1024, int(round(L / 2.0))))
    c = np.minimum((x / L * nc).astype(np.int64), nc - 1)
    key = (c[:, 0] * nc + c[:, 1]) * nc + c[:, 2]
    return np.argsort(key, kind="stable") if n > 1 else np.arange(n)


#: (list rebuild time) / (extra force time per step per unit of skin), measured at N = 1e6
#: (rebuild ≈ 250–340 ms, force +5.4 ms per step per R of skin): sets _adapted_skin
SKIN_COST = 45.0
#: largest Verlet skin / R the adaptation may choose
SKIN_MAX = 1.0


def _adapted_skin(skin: float, interval: int, base: float) -> float:
    """Verlet skin for the next list, from how long the last one lasted.

    The list expires when the two largest displacements add up to the skin s, i.e.
    after s / u steps at a speed u = skin / interval of that sum. Per step, rebuilds
    then cost ∝ u / s and the longer list ∝ s: the total is least at s = √(SKIN_COST·u).
    Clipped to [base, SKIN_MAX]. Deterministic (step counts only, no clock), so the
    trajectory stays reproducible. The fastest pair in the cell sets u, and it grows
    with N: at 1e6 (start of the first
    decompression, lists lasting 15 steps at skin 0.15) it picks ≈ 0.6 (3000 steps,
    same run: 47.4 / 43.0 / 37.3 / 37.4 ms per step at fixed skins 0.15 / 0.3 / 0.5 / 0.8)."""
    u = skin / max(interval, 1)
    return min(max(math.sqrt(SKIN_COST * u), base), SKIN_MAX)


class _System:
    """State of the soft-sphere minimisation (R = 1 units)."""

    def __init__(self, x: np.ndarray, L: float, skin: float, dt_max: float = 0.5):
        self.dt_max = float(dt_max)
        self.x = np.ascontiguousarray(x, dtype=np.float64)
        self.L = float(L)
        self.skin = float(skin)
        self.v = np.zeros_like(self.x)
        self.F = np.zeros_like(self.x)
        self.pairs = None
        self.total_steps = 0
        self.rebuilds = 0
        self.tick = None
        self.elapsed = 0.0  # seconds spent on this packing by earlier (checkpointed) processes
        self.t_start = time.perf_counter()

    def rescale(self, phi_old: float, phi_new: float) -> None:
        s = (phi_old / phi_new) ** (1.0 / 3.0)
        self.x *= s
        self.L *= s
        self.pairs = None

    def _rebuild(self, diam: float, skin: float | None = None) -> None:
        self.rebuilds += 1
        self.pairs = _pairs(self.x, self.L, diam + (self.skin if skin is None else skin))
        pp, cs = _chunk_plan(self.x.shape[0], self.pairs[0], self.pairs[1], NCHUNK)
        self.plan = (pp, cs, np.empty(cs[-1], np.int32), np.empty((cs[-1], 3)))
        self.ref = self.x.copy()

    def minimize(
        self,
        diam: float,
        ftol: float,
        max_steps: int,
        chunk: int = 0,
        rtol: float = 0.0,
        nover: int = 0,
    ) -> dict:
        """FIRE until max |F| < ftol (all but ``nover`` particles, see ``_fire``) or
        rms |F| < rtol; ``chunk`` > 0 calls ``self.tick`` every chunk steps."""
        self.v[:] = 0.0
        st = np.array([0.05, FIRE[0], 0.0, 0.0] + list(FIRE))
        status = 1
        skin = self.skin  # adapted to the motion from here on (_adapted_skin)
        self._rebuild(diam, skin)  # always: a run resumed from a checkpoint takes the same path
        built = 0  # step count at the last rebuild
        next_tick = chunk  # on its own clock: list rebuilds do not postpone it
        while True:
            pi, pj, sh = self.pairs
            stop = min(max_steps, next_tick) if chunk > 0 else max_steps
            status = _fire(
                self.x,
                self.v,
                self.F,
                self.ref,
                self.L,
                diam,
                pi,
                pj,
                sh,
                *self.plan,
                0.5 * skin,
                ftol,
                rtol,
                nover,
                stop,
                st,
                self.dt_max,
            )
            if chunk > 0 and int(st[3]) >= next_tick:
                next_tick += chunk
                if self.tick is not None:
                    self.tick(
                        self.total_steps + int(st[3]), float(np.sqrt((self.F**2).sum(1).max()))
                    )
            if status == 2 and stop < max_steps:
                continue
            if status != 1:
                break
            skin = _adapted_skin(skin, int(st[3]) - built, self.skin)
            built = int(st[3])
            self._rebuild(diam, skin)
        self.total_steps += int(st[3])
        return self.measure(diam) | {"converged": status == 0, "steps": int(st[3])}

    def measure(self, diam: float) -> dict:
        if self.pairs is None:
            self._rebuild(diam)
        pi, pj, sh = self.pairs
        energy, sdel, mdel, nc = _forces(self.x, self.L, diam, pi, pj, sh, self.F)
        return {
            "energy": energy,
            "mean_overlap": sdel / nc if nc else 0.0,
            "max_overlap": mdel,
            "contacts": nc,
            "sum_overlap": sdel,
            "residual": float(np.sqrt((self.F**2).sum(1).max())) if self.x.shape[0] else 0.0,
        }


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


def pack(
    n: int,
    seed: int = 0,
    radius: float = 1.0,
    fraction: float | None = None,
    protocol: str = "jam",
    progress: bool | None = None,
    threads: int | None = None,
    checkpoint: str | None = None,
    **protocol_options,
) -> Packing:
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
    threads : Numba threads for the force loop, FIRE update and neighbour search
        (1 or 2; the work is always split into ``NCHUNK`` = 2 fixed chunks, so the
        result is bit-identical for any value). Default: 2 for N ≥ 5000 if two cores
        are available and idle (other processes' load below cores − 1.5), else 1: each
        FIRE step has three thread barriers, and a thread that shares its core with
        another busy process stalls them all (N = 1e4 beside a two-thread run: 102.6 s
        with 2 threads, 14.4 s with 1). Use 1 when several packings run side by side.
    checkpoint : path of a ``.npz`` file: the jamming search saves its state there at
        every round and, if the file already holds a state for the same n, seed,
        protocol, options and version, resumes from it (same result bit for bit as an
        uninterrupted run). The file is left in place; the CLI removes it on success.
        Fraction mode ignores it (a single relaxation).
    protocol_options (protocol "jam"; lengths in units of R, forces in k·R):
        phi_start (0.70) – fraction of the random start, above jamming. It moves the
            final φ a little: 0.67 / 0.68 / 0.70 gave 0.6412 / 0.6425 / 0.6436 (N = 3000,
            one seed): a harder initial squeeze leaves a denser jammed state. Below ≈ 0.65
            the start may be unjammed; φ is then raised by 1 % steps until it jams.
        overlap_target (5e-6) – mean contact overlap at which the search stops (accepted
            within a factor 3). The final φ lies above the zero-pressure jamming point
            by ≈ 1.5·overlap_target (Δφ ≈ 1e-5, negligible); smaller values cost steps.
        max_overlap (1e-4) – overlap tolerance: if the largest overlap exceeds 0.9 of it,
            all radii are shrunk uniformly so that it becomes half the tolerance
            (meta ``radius_shrink``, typically 0; lowers φ by 1.5·shrink/R relative).
        decompress (0.1) – each search round aims at this fraction of the current mean
            overlap (gradual unloading; 0.03 or 0.2 needed 1.6–2.6× more FIRE steps).
            Does not move φ measurably.
        ftol_rel (1e-2), ftol_search (1e-2) – FIRE stops when max |F| is below this
            fraction of the aimed mean overlap (final / search rounds). Looser values
            (0.03–0.1) are faster but leave fewer contacts equilibrated (z 5.85–5.93
            among non-rattlers, more rattlers) and φ ≈ 0.001 lower.
        ftol_share (1e-3) – in the search and final rounds FIRE stops once all but
            floor(ftol_share·N) particles are below that tolerance, and all of them below
            FTOL_CAP = 10 times it (N < 1000: the max criterion). The last particles to
            converge are mostly near-rattlers (1–4 contacts, sliding along floppy
            directions): waiting for them cost 2/3 of all FIRE steps at N = 1e5 (72.7k →
            24.7k steps, seed 1; 83.1k → 25.0k, seed 2), more at larger N, with the same
            φ (0.6433–0.6435), z = 6.00 among non-rattlers; the largest residual left is
            2–9 % of a mean contact force. 0 restores the max criterion; speed only.
        ftol_start (1e-2), rms_start (1e-2) – the first minimisation at phi_start stops
            when max |F| < ftol_start·3e-2 or rms |F| < rms_start·3e-2 (3e-2: its typical
            overlap). The rms stop (0 turns it off) saved 17 % of the time at N = 3e4
            (3 seeds; ≈ 2.5x fewer steps in that round) and lowers φ by ≈ 7e-4; looser
            max-force stops (0.03, 0.1) saved nothing overall.
        skin (0.3), skin_jammed (0.15) – smallest Verlet skins for the first minimisation
            and for the search: each list's skin is adapted to how fast the previous one
            expired (``_adapted_skin``, up to SKIN_MAX = 1 R); speed only.
            dt_max (0.5) – largest FIRE step in √(m/k); 1.0 is
            unstable; speed only.
        fraction_margin (1e-6) – fraction mode: relative diameter inflation during the
            relaxation, so the true spheres keep strictly positive gaps.
        max_steps (2e6) – FIRE steps per minimisation; max_rounds (60) – search rounds.

    Notes
    -----
    For N ≲ 50 jammed states are few and often crystalline (N = 2: BCC, φ = 0.680;
    N = 4: FCC, 0.7405); the 0.63–0.645 band and z ≈ 6 hold from N ≈ 50–100 up. Overlap
    tolerance of the jammed result: 1e-4·R (``OVERLAP_TOLERANCE``); fraction mode:
    no overlap at all.

    Returns
    -------
    Packing with ``meta`` holding seed, protocol, options, version, φ, overlaps,
    steps and timing.
    """
    t0 = time.perf_counter()
    n = _check_int(n)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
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
        raise InputError(
            f"unknown option(s) for protocol {protocol!r}: {', '.join(sorted(unknown))}"
        )
    opts.update(protocol_options)
    if fraction is not None:
        try:
            fraction = float(fraction)
        except (TypeError, ValueError):
            raise InputError(f"fraction must be a number, got {fraction!r}") from None
        if not math.isfinite(fraction) or fraction <= 0 or fraction > MAX_FRACTION:
            raise InputError(
                f"target fraction must be in (0, {MAX_FRACTION:.4f}] (Kepler bound), got {fraction}"
            )
        if fraction > REACHABLE[protocol]:
            raise InputError(
                f"target fraction {fraction} is above what protocol {protocol!r} reaches "
                f"(it jams at phi ~ 0.64; at most {REACHABLE[protocol]}); omit it for the "
                "jammed packing"
            )
    if not (0.0 < float(opts["phi_start"]) < MAX_FRACTION):
        raise InputError(f"phi_start must be in (0, {MAX_FRACTION:.4f}), got {opts['phi_start']}")
    if not (0.0 <= float(opts["ftol_share"]) < 1.0):
        raise InputError(f"ftol_share must be in [0, 1), got {opts['ftol_share']}")
    if progress is None:
        progress = n >= 10_000

    import numba
    from threadpoolctl import threadpool_limits

    if threads is None:
        threads = _default_threads(n, progress)
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise InputError(f"threads must be a positive integer, got {threads!r}")
    threads = int(min(threads, NCHUNK, numba.config.NUMBA_NUM_THREADS))
    before = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        with threadpool_limits(limits=1):
            if fraction is None:
                key = {
                    "n": n,
                    "seed": int(seed),
                    "protocol": protocol,
                    "version": __version__,
                    "options": {k: opts[k] for k in sorted(opts)},
                }
                x, L, info = _jam(n, seed, opts, progress, checkpoint, key)
            else:
                x, L, info = _quench(n, seed, fraction, opts, progress)
    finally:
        numba.set_num_threads(before)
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
        "threads": threads,
        "time_s": round(time.perf_counter() - t0, 3),
    }
    # a resumed search: time_s is this process, time_total_s adds the earlier ones
    meta["time_total_s"] = round(meta["time_s"] + meta.pop("time_before_resume_s", 0.0), 3)
    return Packing(x * radius, L * radius, radius, meta)


def _other_load(loadavg: str | None = None) -> float:
    """How many cores other processes keep busy: the smaller of the 1-minute load average
    and the processes runnable right now besides this one (Linux ``/proc/loadavg``), so
    that a job that has just ended does not count; the load average alone elsewhere."""
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):
        load = 0.0
    try:
        if loadavg is None:
            with open("/proc/loadavg") as fh:
                loadavg = fh.read()
        running = int(loadavg.split()[3].split("/")[0]) - 1  # minus this process
        return max(0.0, min(load, float(running)))
    except (OSError, IndexError, ValueError):
        return load


def _default_threads(n: int, progress: bool) -> int:
    """NCHUNK threads for n ≥ 5000 on a machine with that many idle cores, else 1."""
    if n < 5000:
        return 1
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cores = os.cpu_count() or 1
    busy = _other_load()
    if cores >= NCHUNK and busy < cores - 1.5:
        return NCHUNK
    if progress and cores >= NCHUNK:
        print(
            f"pack: machine busy (load {busy:.1f} on {cores} cores): 1 thread "
            f"(--threads {NCHUNK} to override)",
            file=sys.stderr,
        )
    return 1


def _random_start(n: int, seed: int, phi: float, opts: dict) -> _System:
    rng = np.random.Generator(np.random.PCG64(seed))
    L = (n * 4.0 * math.pi / 3.0 / phi) ** (1.0 / 3.0)
    x = rng.random((n, 3)) * L
    x = x[_spatial_sort(x, L)]
    return _System(x, L, opts["skin"], opts["dt_max"])


def _bar(progress: bool, n: int):
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=None, file=sys.stderr, desc=f"pack N={n}", unit=" round", leave=False)


def _save_checkpoint(path, key: dict, sysm: _System, state: dict, hi_state) -> None:
    """State of the jamming search at the top of a round, written atomically (.npz)."""
    import json

    from micromacro.util import atomic_write, json_ready

    meta = {
        "key": key,
        "state": json_ready(state, nan_as_none=False),
        "system": {
            "L": sysm.L,
            "skin": sysm.skin,
            "total_steps": sysm.total_steps,
            "rebuilds": sysm.rebuilds,
            "elapsed": sysm.elapsed + time.perf_counter() - sysm.t_start,
        },
        "hi_state": None
        if hi_state is None
        else json_ready(
            {"L": hi_state[1], "phi": hi_state[2], "res": hi_state[3]}, nan_as_none=False
        ),
    }
    arrays = {"x": sysm.x}
    if hi_state is not None:
        arrays["hi_x"] = hi_state[0]
    with atomic_write(path, "wb") as fh:
        np.savez(fh, meta=np.array(json.dumps(meta)), **arrays)


def _load_checkpoint(path, key: dict):
    """(meta, arrays) of a checkpoint written for the same ``key``, else None."""
    import json

    if path is None or not os.path.exists(path):
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            arrays = {k: z[k].copy() for k in z.files if k != "meta"}
    except Exception as exc:  # unreadable: start afresh, say so
        print(f"pack: ignoring unreadable checkpoint {path} ({exc})", file=sys.stderr)
        return None
    if meta.get("key") != json.loads(json.dumps(key)):
        print(f"pack: ignoring checkpoint {path}: it was written for other inputs", file=sys.stderr)
        return None
    return meta, arrays


def _jam(n: int, seed: int, opts: dict, progress: bool, checkpoint=None, key: dict | None = None):
    """Jamming search (see module docstring); returns positions, cell, info (R = 1).

    With ``checkpoint`` (a path), the search state is saved at the start of every round
    and a matching checkpoint is resumed from: the result is the same bit for bit as
    an uninterrupted run."""
    diam = 2.0
    target = float(opts["overlap_target"])
    ftol_rel = float(opts["ftol_rel"])
    ftol = ftol_rel * target
    max_steps = int(opts["max_steps"])
    max_ov = float(opts["max_overlap"])
    nover = int(float(opts["ftol_share"]) * n)  # particles allowed above ftol (below FTOL_CAP·ftol)
    phi = float(opts["phi_start"])
    saved = _load_checkpoint(checkpoint, key)
    sysm = _random_start(n, seed, phi, opts)
    bar = _bar(progress, n)
    chunk = 0
    if bar is not None:
        chunk = 2000

        def tick(steps: int, residual: float) -> None:
            bar.set_postfix_str(f"phi={phi:.5f} residual={residual:.1e} steps={steps}")
            bar.refresh()

        sysm.tick = tick
    lo = None  # highest unjammed phi seen
    hi_state = None
    hi = None  # (phi, mean_overlap) of the lowest jammed state
    prev = None
    best = None
    rounds = 0
    aim = 3e-2  # typical mean overlap at phi_start = 0.70
    if saved is None:
        cur_ftol = float(opts["ftol_start"]) * aim
        res = sysm.minimize(diam, cur_ftol, max_steps, chunk, float(opts["rms_start"]) * aim)
        sysm.skin = float(opts["skin_jammed"])  # particles move little from here on
    else:
        meta, arrays = saved
        sysm.x = np.ascontiguousarray(arrays["x"])
        for k, v in meta["system"].items():
            setattr(sysm, k, v)
        sysm.pairs = None
        st = meta["state"]
        phi, cur_ftol, target, rounds, res = (
            st["phi"],
            st["cur_ftol"],
            st["target"],
            st["rounds"],
            st["res"],
        )
        lo = st["lo"]
        hi = tuple(st["hi"]) if st["hi"] is not None else None
        prev = tuple(st["prev"]) if st["prev"] is not None else None
        if meta["hi_state"] is not None:
            h = meta["hi_state"]
            hi_state = (arrays["hi_x"], h["L"], h["phi"], h["res"])
        if bar is not None:
            bar.write(
                f"pack: resumed from {checkpoint} (round {rounds + 1}, {sysm.total_steps} steps done)"
            )
        else:
            print(f"pack: resumed from {checkpoint} (round {rounds + 1})", file=sys.stderr)
    while True:
        if checkpoint is not None:
            _save_checkpoint(
                checkpoint,
                key,
                sysm,
                {
                    "phi": phi,
                    "cur_ftol": cur_ftol,
                    "target": target,
                    "lo": lo,
                    "hi": hi,
                    "prev": prev,
                    "rounds": rounds,
                    "res": res,
                },
                hi_state,
            )
        rounds += 1
        # jammed/unjammed decision: mean overlap far above what the force tolerance leaves
        jammed = res["mean_overlap"] > max(5.0 * cur_ftol, 1e-2 * target)
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(
                f"phi={phi:.5f} overlap={res['mean_overlap']:.2e} "
                f"residual={res['residual']:.1e} steps={sysm.total_steps}"
            )
        if rounds >= int(opts["max_rounds"]):
            break
        new = None
        if jammed:
            if target / 3.0 <= res["mean_overlap"] <= 3.0 * target:
                if cur_ftol > ftol:  # loose round: polish once at this phi
                    cur_ftol = ftol_rel * target
                    res = sysm.minimize(diam, cur_ftol, max_steps, chunk, 0.0, nover)
                    continue
                if res["max_overlap"] <= 1.2 * max_ov:  # any shrink stays below GAP_TOL
                    best = (sysm.x.copy(), sysm.L, phi, res)
                    break
                target *= 0.5 * max_ov / res["max_overlap"]
            state = (phi, res["mean_overlap"])
            if hi is None or phi < hi[0]:
                hi = state
                hi_state = (sysm.x.copy(), sysm.L, phi, res)
            # secant on mean overlap vs phi; first step: the measured slope. Clamped: two
            # states close together give a noisy secant, and an overshoot into compression
            # cost 15-45x the steps of a round (seen at N = 1e4)
            slope = SLOPE
            if prev is not None and prev[0] != phi:
                s = (res["mean_overlap"] - prev[1]) / (phi - prev[0])
                if s > 0:
                    slope = min(max(s, 0.5 * SLOPE), 2.0 * SLOPE)
            # decompress gradually: aim at `decompress` times the current overlap at most
            aim = max(target, float(opts["decompress"]) * res["mean_overlap"])
            new = phi - (res["mean_overlap"] - aim) / slope
            prev = state
        else:
            lo = phi if lo is None else max(lo, phi)
            aim = target
            if hi is None:
                new = phi * 1.01
        if lo is not None and hi is not None:
            if new is None or not (lo < new < hi[0]):
                new = 0.5 * (lo + hi[0])
                aim = target
            if hi[0] - lo < 1e-13:
                break
        new = min(new, MAX_FRACTION - 1e-6)
        sysm.rescale(phi, new)
        phi = new
        cur_ftol = ftol if aim <= target else float(opts["ftol_search"]) * aim
        res = sysm.minimize(diam, cur_ftol, max_steps, chunk, 0.0, nover)
    if bar is not None:
        bar.close()
    best_found = best is not None
    if best is None:
        # fall back to the lowest jammed state seen (small N: jamming is history-dependent
        # and the bisection can collapse), else the last state; both reported in meta
        best = hi_state if hi_state is not None else (sysm.x.copy(), sysm.L, phi, res)
    x, L, phi, res = best
    # guarantee the overlap tolerance: if needed shrink the spheres uniformly (by at
    # most a few 1e-5 R, Δφ/φ ~ 1e-4) so that the largest overlap is half the tolerance
    shrink = res["max_overlap"] - 0.5 * max_ov if res["max_overlap"] > 0.9 * max_ov else 0.0
    scale = 1.0 / (1.0 - 0.5 * shrink)
    info = {
        "rounds": rounds,
        "steps": sysm.total_steps,
        "converged": bool(res["converged"]),
        "time_before_resume_s": round(sysm.elapsed, 3),
        "mean_overlap_before_shrink": res["mean_overlap"],
        "max_overlap": (res["max_overlap"] - shrink) * scale,
        "radius_shrink": shrink / 2.0,
        "overlap_tolerance": max_ov,
        "jammed": best_found or hi_state is not None,
        "target_reached": best_found,
    }
    if not best_found and n >= 100:
        import warnings

        warnings.warn(
            f"pack: jamming search stopped after {rounds} rounds at mean overlap "
            f"{res['mean_overlap']:.3g} R (target {target:g} R)",
            stacklevel=3,
        )
    return np.mod(x * scale, L * scale), L * scale, info


def _quench(n: int, seed: int, fraction: float, opts: dict, progress: bool):
    """Compaction stopped at φ = fraction with zero overlaps (R = 1)."""
    margin = float(opts["fraction_margin"])
    ftol = 1e-2 * margin
    diam = 2.0 * (1.0 + margin)
    sysm = _random_start(n, seed, fraction, opts)
    bar = _bar(progress, n)
    res = sysm.minimize(diam, ftol, int(opts["max_steps"]))
    rounds = 1
    # finish until no true overlap is left
    while res["max_overlap"] >= 2.0 * margin and rounds < int(opts["max_rounds"]):
        if (
            res["mean_overlap"] > max(5.0 * ftol, 1e-2 * opts["overlap_target"])
            and res["converged"]
        ):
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
            f"omit it for the jammed packing (phi ~ 0.64)"
        )
    info = {
        "rounds": rounds,
        "steps": sysm.total_steps,
        "converged": bool(res["converged"]),
        "mean_overlap": 0.0,
        "max_overlap": 0.0,
        "overlap_tolerance": 0.0,
    }
    return np.mod(sysm.x, sysm.L), sysm.L, info
