"""The state of one soft-sphere minimisation: positions, cell, Verlet list, FIRE runs.

:class:`_System` holds the positions x and radii (in units of the smallest radius: all
1 for equal spheres), the box edges L = (L_x, L_y, L_z) (a cube or an orthorhombic
box), velocities and forces,
and the current Verlet list; :meth:`_System.minimize` runs FIRE (:mod:`.kernels`) until
the force tolerance, rebuilding the list (:mod:`.cells`) each time it expires with a
skin adapted to the motion (:func:`_adapted_skin`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from micromacro.generate.cells import _pairs, _spatial_sort, as_edges
from micromacro.generate.kernels import FIRE, NCHUNK, _chunk_plan, _fire, _forces
from micromacro.generate.options import SKIN_MAX, box_edges

__all__ = ["SKIN_COST", "SKIN_MAX"]

#: (list rebuild time) / (extra force time per step per unit of skin), measured at N = 1e6
#: (rebuild ≈ 250–340 ms, force +5.4 ms per step per R of skin): sets _adapted_skin
SKIN_COST = 45.0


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


#: a Verlet list: i (int32, sorted), j (int32), image shift of j (int8, (m, 3))
PairList = tuple[np.ndarray, np.ndarray, np.ndarray]


class _System:
    """State of the soft-sphere minimisation (R = 1 units)."""

    pairs: PairList | None
    tick: Callable[[int, float], None] | None

    def __init__(
        self,
        x: np.ndarray,
        L: np.ndarray | float,
        skin: float,
        dt_max: float = 0.5,
        rad: np.ndarray | None = None,
        mass: np.ndarray | None = None,
    ):
        self.dt_max = float(dt_max)
        self.x = np.ascontiguousarray(x, dtype=np.float64)
        n = self.x.shape[0]
        self.rad = np.ones(n) if rad is None else np.ascontiguousarray(rad, dtype=np.float64)
        # FIRE masses: 1, or ∝ r for unequal spheres (see polydisperse_masses)
        self.mass = np.ones(n) if mass is None else np.ascontiguousarray(mass, dtype=np.float64)
        # the box edges (3,): a number is a cube
        self.L = as_edges(L)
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
        """Scale positions and cell affinely (the edge ratios kept) from fraction phi_old
        to phi_new."""
        s = (phi_old / phi_new) ** (1.0 / 3.0)
        self.x *= s
        self.L = self.L * s
        self.pairs = None

    def radii(self, inflate: float = 1.0) -> np.ndarray:
        """The radii the forces see: ``rad``, or inflated by the factor ``inflate``."""
        return self.rad if inflate == 1.0 else self.rad * inflate

    def _rebuild(self, rad: np.ndarray, skin: float | None = None) -> None:
        self.rebuilds += 1
        pairs = _pairs(self.x, self.L, rad, self.skin if skin is None else skin)
        self.pairs = pairs
        pp, cs = _chunk_plan(self.x.shape[0], pairs[0], pairs[1], NCHUNK)
        self.plan = (pp, cs, np.empty(cs[-1], np.int32), np.empty((cs[-1], 3)))
        self.ref = self.x.copy()

    def minimize(
        self,
        inflate: float,
        ftol: float,
        max_steps: int,
        chunk: int = 0,
        rtol: float = 0.0,
        nover: int = 0,
    ) -> dict:
        """FIRE until max |F| < ftol (all but ``nover`` particles, see ``_fire``) or
        rms |F| < rtol, radii inflated by ``inflate`` (1: as they are); ``chunk`` > 0
        calls ``self.tick`` every chunk steps."""
        rad = self.radii(inflate)
        self.v[:] = 0.0
        st = np.array([0.05, FIRE[0], 0.0, 0.0] + list(FIRE))
        status = 1
        skin = self.skin  # adapted to the motion from here on (_adapted_skin)
        self._rebuild(rad, skin)  # always: a run resumed from a checkpoint takes the same path
        built = 0  # step count at the last rebuild
        next_tick = chunk  # on its own clock: list rebuilds do not postpone it
        while True:
            pi, pj, sh = self._list()
            stop = min(max_steps, next_tick) if chunk > 0 else max_steps
            status = _fire(
                self.x,
                self.v,
                self.F,
                self.ref,
                self.L,
                rad,
                self.mass,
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
                self._tick(int(st[3]))
            if status == 2 and stop < max_steps:
                continue
            if status != 1:
                break
            skin = _adapted_skin(skin, int(st[3]) - built, self.skin)
            built = int(st[3])
            self._rebuild(rad, skin)
        self.total_steps += int(st[3])
        return self.measure(inflate) | {"converged": status == 0, "steps": int(st[3])}

    def _list(self) -> PairList:
        assert self.pairs is not None, "no Verlet list: call _rebuild first"
        return self.pairs

    def _tick(self, steps: int) -> None:
        """Report progress: FIRE steps so far and the largest force."""
        if self.tick is not None:
            self.tick(self.total_steps + steps, float(np.sqrt((self.F**2).sum(1).max())))

    def measure(self, inflate: float = 1.0) -> dict:
        """Energy, mean and largest overlap, contacts and largest force of the state
        (radii inflated by ``inflate``)."""
        rad = self.radii(inflate)
        if self.pairs is None:
            self._rebuild(rad)
        pi, pj, sh = self._list()
        energy, sdel, mdel, nc = _forces(self.x, self.L, rad, pi, pj, sh, self.F)
        return {
            "energy": energy,
            "mean_overlap": sdel / nc if nc else 0.0,
            "max_overlap": mdel,
            "contacts": nc,
            "sum_overlap": sdel,
            "residual": float(np.sqrt((self.F**2).sum(1).max())) if self.x.shape[0] else 0.0,
        }


def solid_volume(n: int, rad: np.ndarray | None) -> float:
    """Σ (4/3)π r³ of the spheres (``rad`` None: n unit spheres, as before radii)."""
    if rad is None:
        return n * 4.0 * math.pi / 3.0
    return 4.0 * math.pi / 3.0 * float(np.sum(rad**3))


def polydisperse_masses(rad: np.ndarray | None) -> np.ndarray | None:
    """FIRE masses of the jamming search: None (all 1) unless some sphere is more than
    twice the smallest; then m_i = max(1, r_i / (2 r_min)) (``rad`` in units of r_min).

    A large sphere touches many more neighbours than a small one (≈ r² more): with unit
    masses its stiffness/mass ratio is the largest in the system, and at a size ratio
    of 4 the largest spheres carried the largest residual forces for tens of thousands
    of FIRE steps. With the search rounds' rms stop, ``fuller:0.5,2`` at N = 4000
    (2 seeds) took 80k/180k FIRE steps with unit masses, 32k/36k with m ∝ r and
    27k/43k with this m; m ∝ r² and r³ were slower. For ``uniform:0.3`` (r < 2 r_min)
    m ∝ r cost steps (N = 1e4: 21.8k against 18.2k), hence unit masses up to 2 r_min
    (docs/dev/compaction.md, "Polydisperse packings")."""
    if rad is None or float(rad.max()) <= 2.0 * float(rad.min()):
        return None
    return np.maximum(1.0, np.asarray(rad, dtype=np.float64) / (2.0 * float(rad.min())))


def _random_start(
    n: int,
    seed: int,
    phi: float,
    opts: dict,
    rad: np.ndarray | None = None,
    masses: bool = False,
    aspect: tuple[float, float, float] = (1.0, 1.0, 1.0),
) -> _System:
    """N uniform random centres (PCG64(seed)) at fraction phi, in cell order; ``rad``
    (in units of the smallest radius) are the particles' radii, None for equal spheres;
    ``masses``: FIRE masses from :func:`polydisperse_masses` (else all 1).
    The box volume follows from the solid volume, V = Σ (4/3)π r³ / φ, and its edges
    from the ``aspect`` ratios L_x : L_y : L_z (:func:`~micromacro.generate.options.box_edges`)."""
    rng = np.random.Generator(np.random.PCG64(seed))
    L = np.array(box_edges(solid_volume(n, rad) / phi, aspect))
    x = rng.random((n, 3)) * L
    order = _spatial_sort(x, L)
    x = x[order]
    if rad is not None:
        rad = rad[order]
    mass = polydisperse_masses(rad) if masses else None
    return _System(x, L, opts["skin"], opts["dt_max"], rad, mass)
