"""Numba kernels of the soft-sphere minimisation: overlap forces and FIRE steps.

Lengths in units of the smallest radius, k = 1. The energy is U = ½ Σ δ²,
δ = R_i + R_j − L > 0 over the listed pairs (O'Hern et al. 2003; ``rad`` holds the
radii R_i, all 1 for equal spheres, so that R_i + R_j = 2 exactly as before); FIRE is
Bitzek et al. (2006) with the FIRE 2.0 step correction of Guénolé et al. (2020), with
masses ``m`` (FIRE's mixing in the mass-weighted velocities √m·v; all 1 for equal
spheres, and every product or quotient by 1 is exact, so their trajectory is unchanged;
see :func:`~micromacro.generate.system.polydisperse_masses`). The particles (and their pairs, sorted by i) are
split into ``NCHUNK`` fixed chunks, whose partial sums are combined in chunk order, so
the trajectory is bit-identical for any number of threads (see docs/dev/compaction.md
for how each choice was measured).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

__all__ = ["NCHUNK", "FIRE", "FTOL_CAP"]

#: the particles (and their pairs) are split into this many fixed chunks, combined in a
#: fixed order: results do not depend on the thread count
NCHUNK = 2
#: FIRE constants: alpha_start, N_delay, f_inc, f_dec, f_alpha
FIRE = [0.1, 5, 1.1, 0.5, 0.99]

#: with ``nover`` > 0 FIRE may stop while up to nover particles have ftol <= |F| < FTOL_CAP·ftol
FTOL_CAP = 10.0


@njit(cache=True, fastmath=False)
def _forces(x, L, rad, pi, pj, sh, F):
    """Harmonic overlap forces into F; returns (energy, sum δ, max δ, contacts).

    ``L`` holds the cell edges (L_x, L_y, L_z): the image shift of a pair is sh·L per axis."""
    n = x.shape[0]
    lx, ly, lz = L[0], L[1], L[2]
    for a in range(n):
        F[a, 0] = 0.0
        F[a, 1] = 0.0
        F[a, 2] = 0.0
    energy = 0.0
    sdel = 0.0
    mdel = 0.0
    nc = 0
    for p in range(pi.shape[0]):
        i = pi[p]
        j = pj[p]
        diam = rad[i] + rad[j]
        dx = x[j, 0] - x[i, 0] + sh[p, 0] * lx
        dy = x[j, 1] - x[i, 1] + sh[p, 1] * ly
        dz = x[j, 2] - x[i, 2] + sh[p, 2] * lz
        r2 = dx * dx + dy * dy + dz * dz
        # branchless (most listed pairs touch, and a mispredicted branch costs more than
        # the sqrt): a pair without overlap adds exact zeros, so the sums are the same
        # as when it is skipped
        r = math.sqrt(r2)
        delta = max(diam - r, 0.0)
        energy += 0.5 * delta * delta
        sdel += delta
        mdel = max(mdel, delta)
        nc += r2 < diam * diam
        f = delta / r
        F[i, 0] -= f * dx
        F[i, 1] -= f * dy
        F[i, 2] -= f * dz
        F[j, 0] += f * dx
        F[j, 1] += f * dy
        F[j, 2] += f * dz
    return energy, sdel, mdel, nc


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
def _forces_owned(x, L, rad, pi, pj, sh, F, pp, cs, cj, cb):
    """Harmonic overlap forces into F, owner-computes (no reductions: the FIRE loop).

    Chunk c adds the forces of its pairs to the particles it owns; the j-share of a
    cross pair (≈ 1 % of the pairs: slab boundaries) goes to slot cb[k], which the
    owner of j adds after a barrier, in slot order. The summation order is fixed, so
    the result does not depend on the number of threads. ``L``: the cell edges (3,)."""
    n = x.shape[0]
    nch = pp.shape[0] - 1
    lx, ly, lz = L[0], L[1], L[2]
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
            dx = x[j, 0] - x[i, 0] + sh[p, 0] * lx
            dy = x[j, 1] - x[i, 1] + sh[p, 1] * ly
            dz = x[j, 2] - x[i, 2] + sh[p, 2] * lz
            r = math.sqrt(dx * dx + dy * dy + dz * dz)
            f = max(rad[i] + rad[j] - r, 0.0) / r  # branchless, see _forces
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


@njit(parallel=True, cache=True, fastmath=False)
def _fire_sums(F, v, m, ftol2, part):
    """The sums FIRE needs, per chunk (``part``, one row each), combined in chunk order.

    ``m`` holds the masses (all 1 for equal spheres: every product by them is exact).
    Returns (max |F|², power F·v, Σ m v², Σ F²/m, particles with |F|² >= ftol2)."""
    n = F.shape[0]
    nch = part.shape[0]
    for c in prange(nch):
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
                vv += v[a, k] * v[a, k] * m[a]
                fa2 += f * f
            ff += fa2 / m[a]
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
    return fmax2, power, vv, ff, over


@njit(cache=True, inline="always")
def _fire_mix(power, vv, ff, st, dtmax):
    """FIRE's mixing and step control for one step; returns (keep, scale, back).

    Downhill (F·v > 0): v ← (1 − α) v + α |v| F/|F|, and after N_delay such steps the
    step grows (× f_inc, up to ``dtmax``) and α shrinks (× f_alpha). Uphill: step back
    half a step, stop, shorten the step (× f_dec) and reset α (FIRE 2.0). ``st`` holds
    [dt, alpha, n_positive, steps, alpha_start, N_delay, f_inc, f_dec, f_alpha]; its
    first three entries are updated in place."""
    dt = st[0]
    alpha = st[1]
    npos = int(st[2])
    if power > 0.0:
        scale = alpha * math.sqrt(vv / ff) if ff > 0.0 else 0.0
        keep = 1.0 - alpha
        back = 0.0
        npos += 1
        if npos > int(st[5]):
            dt = min(dt * st[6], dtmax)
            alpha *= st[8]
    else:
        scale = 0.0
        keep = 0.0
        back = 0.5 * dt
        npos = 0
        dt = max(dt * st[7], 1e-3)
        alpha = st[4]
    st[0] = dt
    st[1] = alpha
    st[2] = npos
    return keep, scale, back


@njit(parallel=True, cache=True, fastmath=False)
def _fire_move(x, v, F, m, keep, scale, back, dt, top):
    """One fused pass per chunk: step back, mix, kick (acceleration F/m), drift; ``top[c]``
    is the largest squared displacement of this step in chunk c (Verlet-list test)."""
    n = x.shape[0]
    nch = top.shape[0]
    for c in prange(nch):
        lo = n * c // nch
        hi = n * (c + 1) // nch
        dmax2 = 0.0
        for a in range(lo, hi):
            d2 = 0.0
            for k in range(3):
                vc = v[a, k]
                xo = x[a, k]
                xc = xo - back * vc
                vc = keep * vc + scale * F[a, k] / m[a] + dt * F[a, k] / m[a]
                v[a, k] = vc
                xn = xc + dt * vc
                x[a, k] = xn
                d2 += (xn - xo) * (xn - xo)
            if d2 > dmax2:
                dmax2 = d2
        top[c] = dmax2


@njit(parallel=True, cache=True, fastmath=False)
def _fire(
    x,
    v,
    F,
    ref,
    L,
    rad,
    m,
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
    must be below FTOL_CAP·ftol. ``st`` = [dt, alpha, n_positive, steps_done, FIRE...] is
    updated in place; ``L`` holds the cell edges (L_x, L_y, L_z).

    Forces, the FIRE sums and the update run over NCHUNK fixed chunks (prange);
    partial results are combined in chunk order, so the trajectory is bit-identical
    for any number of threads."""
    n = x.shape[0]
    nch = pp.shape[0] - 1
    steps = int(st[3])
    skin2 = 2.0 * half_skin
    part = np.zeros((nch, 5))
    top = np.zeros(nch)  # largest squared displacement of the step, per chunk
    ftol2 = ftol * ftol
    _forces_owned(x, L, rad, pi, pj, sh, F, pp, cs, cj, cb)
    bound = _displacement_bound(x, ref, nch)
    status = 2
    while steps < max_steps:
        fmax2, power, vv, ff, over = _fire_sums(F, v, m, ftol2, part)
        if (over <= nover and fmax2 < FTOL_CAP * FTOL_CAP * ftol2) or ff < n * rtol * rtol:
            status = 0
            break
        keep, scale, back = _fire_mix(power, vv, ff, st, dtmax)
        _fire_move(x, v, F, m, keep, scale, back, st[0], top)
        steps += 1
        _forces_owned(x, L, rad, pi, pj, sh, F, pp, cs, cj, cb)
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
    st[3] = steps
    return status
