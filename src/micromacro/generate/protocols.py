"""Compaction protocols: the jamming search (``_jam``) and the fraction quench (``_quench``).

Both work at R = 1 on a :class:`~micromacro.generate.system._System` and return
(positions, box edges (L_x, L_y, L_z), radii, info); the box is a cube or, with an
``aspect``, orthorhombic, and every rescaling keeps its edge ratios.

``_jam``: N uniform random centres at ``phi_start`` (well above jamming) are minimised,
then the cell is unloaded gradually: it is rescaled affinely so that the mean contact
overlap should drop tenfold (secant on overlap vs φ; bisection once the state has
unjammed) and re-minimised, until the minimised state is jammed at a tiny pressure (mean
contact overlap ≈ ``overlap_target``·R, largest overlap < ``max_overlap``·R). FIRE
tolerances are relative to the overlap aimed at, so the search rounds are cheap and only
the final state is equilibrated tightly.

``_quench``: random centres at φ = F relaxed with the diameter inflated by
(1 + ``fraction_margin``) until no inflated pair overlaps.
"""

from __future__ import annotations

import sys
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from micromacro.errors import InputError
from micromacro.generate.cells import as_edges
from micromacro.generate.checkpoint import load_checkpoint, save_checkpoint
from micromacro.generate.options import CUBE, MAX_FRACTION
from micromacro.generate.system import _random_start, _System

__all__ = ["SLOPE"]

#: measured d(mean overlap)/dφ near jamming (R = 1, N = 1e4-3e4: 0.64); affine 2/(3φ) ≈ 1
SLOPE = 0.65
#: typical mean overlap at phi_start = 0.70: the scale of the first minimisation's tolerance
START_OVERLAP = 3e-2
#: unequal spheres: a search round (not the final one) also stops once rms |F| is below
#: this fraction of its max-force tolerance. Such rounds only decide jammed or not and
#: measure the mean overlap; waiting for the last few (mostly large or near-rattler)
#: spheres cost most of the FIRE steps at N = 4000 (fuller:0.5,2 and uniform:0.3)
RMS_SEARCH = 0.3
#: FIRE steps between progress-bar updates
TICK_STEPS = 2000


@dataclass
class _Search:
    """State of the jamming search at the top of a round (what a checkpoint holds)."""

    phi: float
    cur_ftol: float  # FIRE tolerance of the last minimisation
    target: float  # mean overlap aimed at (lowered if the largest overlap is too large)
    res: dict  # measurement of the last minimised state
    rounds: int = 0
    lo: float | None = None  # highest unjammed phi seen
    hi: tuple[float, float] | None = None  # (phi, mean_overlap) of the lowest jammed state
    prev: tuple[float, float] | None = None  # the previous jammed state (secant)
    hi_state: tuple | None = None  # (x, L (3,), phi, res) of the lowest jammed state
    best: tuple | None = None  # (x, L, phi, res) of the accepted state

    def as_json(self) -> dict[str, Any]:
        keys = ("phi", "cur_ftol", "target", "lo", "hi", "prev", "rounds", "res")
        return {k: getattr(self, k) for k in keys}

    @classmethod
    def from_json(cls, st: dict, hi_state: tuple | None) -> _Search:
        return cls(
            phi=st["phi"],
            cur_ftol=st["cur_ftol"],
            target=st["target"],
            res=st["res"],
            rounds=st["rounds"],
            lo=st["lo"],
            hi=tuple(st["hi"]) if st["hi"] is not None else None,
            prev=tuple(st["prev"]) if st["prev"] is not None else None,
            hi_state=hi_state,
        )


def overlap_scale(rad: np.ndarray | None) -> float:
    """Typical contact radius in units of the smallest one: Σr²/Σr (contacts grow with r),
    1 for equal spheres. Mean overlaps and their slope vs φ scale with it."""
    if rad is None:
        return 1.0
    return float(np.sum(rad**2) / np.sum(rad))


class _Controls:
    """The protocol options of a jamming search, as numbers (units of the smallest
    radius). The mean overlaps (``overlap_target``, the start's and the slope vs φ) are
    scaled by :func:`overlap_scale`; the largest overlap ``max_overlap`` is not."""

    def __init__(self, n: int, opts: dict, scale: float = 1.0):
        self.opts = opts
        self.scale = scale
        self.target = float(opts["overlap_target"]) * scale
        self.slope = SLOPE * scale
        self.start = START_OVERLAP * scale
        self.ftol_rel = float(opts["ftol_rel"])
        self.ftol = self.ftol_rel * self.target
        self.max_steps = int(opts["max_steps"])
        self.max_ov = float(opts["max_overlap"])
        # particles allowed above ftol (below FTOL_CAP·ftol)
        self.nover = int(float(opts["ftol_share"]) * n)
        self.chunk = 0
        # unequal spheres: the search rounds also stop on the rms force (RMS_SEARCH)
        self.rms_search = RMS_SEARCH if scale != 1.0 else 0.0


def _bar(progress: bool, n: int) -> Any:
    if not progress:
        return None
    from micromacro.util import progress_bar

    return progress_bar(None, f"pack N={n}", unit=" round", dynamic_ncols=False, smoothing=0.3)


def _minimize(sysm: _System, c: _Controls, ftol: float, rtol: float = 0.0, nover: int = 0):
    """One FIRE minimisation; an InputError if it did not converge within max_steps
    (its state could not tell a jammed packing from an unjammed one)."""
    res = sysm.minimize(1.0, ftol, c.max_steps, c.chunk, rtol, nover)
    if not res["converged"]:
        raise InputError(
            f"pack: a FIRE minimisation did not converge within max_steps = {c.max_steps} "
            "steps; raise max_steps (default 2000000)"
        )
    return res


def _start(sysm: _System, c: _Controls, checkpoint: str | None, saved, bar) -> _Search:
    """The search state: from the checkpoint, or after the first minimisation."""
    opts = c.opts
    if saved is None:
        cur_ftol = float(opts["ftol_start"]) * c.start
        rtol = float(opts["rms_start"]) * c.start
        res = _minimize(sysm, c, cur_ftol, rtol)
        sysm.skin = float(opts["skin_jammed"])  # particles move little from here on
        return _Search(float(opts["phi_start"]), cur_ftol, c.target, res)
    meta, arrays = saved
    sysm.x = np.ascontiguousarray(arrays["x"])
    for k, v in meta["system"].items():
        setattr(sysm, k, v)
    sysm.L = as_edges(sysm.L)
    sysm.pairs = None
    hi_state = None
    if meta["hi_state"] is not None:
        h = meta["hi_state"]
        hi_state = (arrays["hi_x"], as_edges(h["L"]), h["phi"], h["res"])
    s = _Search.from_json(meta["state"], hi_state)
    where = f"pack: resumed from {checkpoint} (round {s.rounds + 1}"
    if bar is not None:
        bar.write(f"{where}, {sysm.total_steps} steps done)")
    else:
        print(f"{where})", file=sys.stderr)
    return s


def _secant_phi(s: _Search, c: _Controls) -> tuple[float, float]:
    """(new phi, aimed overlap) after a jammed round: unload gradually along the secant."""
    mo = s.res["mean_overlap"]
    # secant on mean overlap vs phi; first step: the measured slope. Clamped: two
    # states close together give a noisy secant, and an overshoot into compression
    # cost 15-45x the steps of a round (seen at N = 1e4)
    slope = c.slope
    if s.prev is not None and s.prev[0] != s.phi:
        secant = (mo - s.prev[1]) / (s.phi - s.prev[0])
        if secant > 0:
            slope = min(max(secant, 0.5 * c.slope), 2.0 * c.slope)
    # decompress gradually: aim at `decompress` times the current overlap at most
    aim = max(s.target, float(c.opts["decompress"]) * mo)
    return s.phi - (mo - aim) / slope, aim


def _jammed_round(sysm: _System, s: _Search, c: _Controls) -> str | tuple[float, float]:
    """A jammed state: "polish" (re-minimise tightly at this phi), "done" (accepted),
    or (new phi, aim) of the next round."""
    res = s.res
    if s.target / 3.0 <= res["mean_overlap"] <= 3.0 * s.target:
        if s.cur_ftol > c.ftol:  # loose round: polish once at this phi
            return "polish"
        if res["max_overlap"] <= 1.2 * c.max_ov:  # any shrink stays below GAP_TOL
            s.best = (sysm.x.copy(), sysm.L, s.phi, res)
            return "done"
        s.target *= 0.5 * c.max_ov / res["max_overlap"]
    state = (s.phi, res["mean_overlap"])
    if s.hi is None or s.phi < s.hi[0]:
        s.hi = state
        s.hi_state = (sysm.x.copy(), sysm.L, s.phi, res)
    new, aim = _secant_phi(s, c)
    s.prev = state
    return new, aim


def _next_phi(sysm: _System, s: _Search, c: _Controls) -> str | tuple[float, float]:
    """Decide the next round from the last minimised state (see :func:`_jammed_round`)."""
    res = s.res
    # jammed/unjammed decision: mean overlap far above what the force tolerance leaves
    jammed = res["mean_overlap"] > max(5.0 * s.cur_ftol, 1e-2 * s.target)
    new: float | None = None
    aim = s.target
    if jammed:
        step = _jammed_round(sysm, s, c)
        if isinstance(step, str):
            return step
        new, aim = step
    else:
        s.lo = s.phi if s.lo is None else max(s.lo, s.phi)
        if s.hi is None:
            new = s.phi * 1.01
    if s.lo is not None and s.hi is not None:
        if new is None or not (s.lo < new < s.hi[0]):
            new = 0.5 * (s.lo + s.hi[0])
            aim = s.target
        if s.hi[0] - s.lo < 1e-13:
            return "done"
    assert new is not None  # unjammed without a jammed state raises phi by 1 %
    return min(new, MAX_FRACTION - 1e-6), aim


def _show(bar, s: _Search, sysm: _System) -> None:
    if bar is not None:
        bar.update(1)
        bar.set_postfix_str(
            f"phi={s.phi:.5f} overlap={s.res['mean_overlap']:.2e} "
            f"residual={s.res['residual']:.1e} steps={sysm.total_steps}"
        )


def _search(sysm: _System, s: _Search, c: _Controls, checkpoint, key, bar) -> None:
    """The rounds of the jamming search, until accepted, bisected out or max_rounds."""
    while True:
        if checkpoint is not None:
            save_checkpoint(checkpoint, key, sysm, s.as_json(), s.hi_state)
        s.rounds += 1
        _show(bar, s, sysm)
        if s.rounds >= int(c.opts["max_rounds"]):
            return
        step = _next_phi(sysm, s, c)
        if step == "done":
            return
        if isinstance(step, str):  # "polish"
            s.cur_ftol = c.ftol_rel * s.target
            s.res = _minimize(sysm, c, s.cur_ftol, 0.0, c.nover)
            continue
        new, aim = step
        sysm.rescale(s.phi, new)
        s.phi = new
        s.cur_ftol = c.ftol if aim <= s.target else float(c.opts["ftol_search"]) * aim
        rtol = c.rms_search * s.cur_ftol if aim > s.target else 0.0
        s.res = _minimize(sysm, c, s.cur_ftol, rtol, c.nover)


def _jam(
    n: int,
    seed: int,
    opts: dict,
    progress: bool,
    checkpoint: str | None = None,
    key: dict | None = None,
    rad: np.ndarray | None = None,
    aspect: tuple[float, float, float] = CUBE,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """Jamming search (see the module docstring); returns positions, box edges, radii (in
    the order of the positions) and info, in units of the smallest radius (``rad``: the
    radii in those units, None for equal spheres; ``aspect``: the edge ratios).

    With ``checkpoint`` (a path), the search state is saved at the start of every round
    and a matching checkpoint is resumed from: the result is the same bit for bit as
    an uninterrupted run."""
    c = _Controls(n, opts, overlap_scale(rad))
    saved = load_checkpoint(checkpoint, key)
    sysm = _random_start(n, seed, float(opts["phi_start"]), opts, rad, True, aspect)
    bar = _bar(progress, n)
    holder: list[_Search] = []
    if bar is not None:
        c.chunk = TICK_STEPS

        def tick(steps: int, residual: float) -> None:
            phi = holder[0].phi if holder else float(opts["phi_start"])
            bar.set_postfix_str(f"phi={phi:.5f} residual={residual:.1e} steps={steps}")
            bar.refresh()

        sysm.tick = tick
    s = _start(sysm, c, checkpoint, saved, bar)
    holder.append(s)
    _search(sysm, s, c, checkpoint, key, bar)
    if bar is not None:
        bar.close()
    return _finish(n, sysm, s, c)


def _search_warning(s: _Search, res: dict, n: int) -> str | None:
    """What to tell the user about a search that ended without an accepted state.

    A fallback state jammed at a mean overlap below the aim is fine (its largest overlap
    is kept below the tolerance by the shrink): only an overlap above the accepted band,
    or no jammed state at all, is worth a warning."""
    if s.best is not None or n < 100:
        return None
    if s.hi_state is None:
        return (
            f"pack: jamming search stopped after {s.rounds} rounds without a jammed state "
            f"(mean overlap {res['mean_overlap']:.3g} R)"
        )
    if res["mean_overlap"] <= 3.0 * s.target:
        return None
    return (
        f"pack: jamming search stopped after {s.rounds} rounds at mean overlap "
        f"{res['mean_overlap']:.3g} R (target {s.target:g} R)"
    )


def _finish(
    n: int, sysm: _System, s: _Search, c: _Controls
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """The accepted state (or the fallback), shrunk to the overlap tolerance, and its info."""
    best_found = s.best is not None
    # fall back to the lowest jammed state seen (small N: jamming is history-dependent
    # and the bisection can collapse), else the last state; both reported in meta
    best = s.best or s.hi_state or (sysm.x.copy(), sysm.L, s.phi, s.res)
    x, L, _, res = best
    max_ov = c.max_ov
    # guarantee the overlap tolerance: if needed shrink the spheres uniformly (by at
    # most a few 1e-5 R, Δφ/φ ~ 1e-4) so that the largest overlap is half the tolerance
    shrink = res["max_overlap"] - 0.5 * max_ov if res["max_overlap"] > 0.9 * max_ov else 0.0
    scale = 1.0 / (1.0 - 0.5 * shrink)
    info = {
        "rounds": s.rounds,
        "steps": sysm.total_steps,
        "converged": bool(res["converged"]),
        "time_before_resume_s": round(sysm.elapsed, 3),
        "mean_overlap_before_shrink": res["mean_overlap"],
        "max_overlap": (res["max_overlap"] - shrink) * scale,
        "radius_shrink": shrink / 2.0,
        "overlap_tolerance": max_ov,
        "jammed": best_found or s.hi_state is not None,
        "target_reached": best_found,
    }
    message = _search_warning(s, res, n)
    if message is not None:
        warnings.warn(message, stacklevel=5)  # the caller of pack
    return np.mod(x * scale, L * scale), L * scale, sysm.rad, info


def _quench(
    n: int,
    seed: int,
    fraction: float,
    opts: dict,
    progress: bool,
    rad: np.ndarray | None = None,
    aspect: tuple[float, float, float] = CUBE,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """Compaction stopped at φ = fraction with zero overlaps (units of the smallest
    radius; returns positions, box edges, radii, info like :func:`_jam`)."""
    margin = float(opts["fraction_margin"])
    ftol = 1e-2 * margin
    inflate = 1.0 + margin  # every radius: pair overlaps are off by >= 2·margin
    max_steps = int(opts["max_steps"])
    sysm = _random_start(n, seed, fraction, opts, rad, False, aspect)
    bar = _bar(progress, n)
    res = sysm.minimize(inflate, ftol, max_steps)
    rounds = 1
    # finish until no true overlap is left
    while res["max_overlap"] >= 2.0 * margin and rounds < int(opts["max_rounds"]):
        if (
            res["mean_overlap"] > max(5.0 * ftol, 1e-2 * opts["overlap_target"])
            and res["converged"]
        ):
            break
        res = sysm.minimize(inflate, ftol * 0.1, max_steps)
        rounds += 1
    if bar is not None:
        bar.update(rounds)
        bar.close()
    true = sysm.measure()
    if true["max_overlap"] > 0.0:
        if not res["converged"]:
            raise InputError(
                f"pack: the relaxation at fraction {fraction} did not converge within "
                f"max_steps = {max_steps} steps; raise max_steps (default 2000000)"
            )
        equal = rad is None or float(np.ptp(rad)) == 0.0
        jammed = (
            "the jammed packing (phi ~ 0.643)"
            if equal
            else "this grading's jammed packing (its fraction depends on the grading)"
        )
        raise InputError(
            f"target fraction {fraction} is above what protocol 'jam' reaches here: the compaction "
            f"jams before (largest overlap {true['max_overlap']:.2g} R); use a lower fraction or "
            f"omit it for {jammed}"
        )
    info = {
        "rounds": rounds,
        "steps": sysm.total_steps,
        "converged": bool(res["converged"]),
        "mean_overlap": 0.0,
        "max_overlap": 0.0,
        "overlap_tolerance": 0.0,
    }
    return np.mod(sysm.x, sysm.L), sysm.L, sysm.rad, info
