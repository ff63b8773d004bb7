"""Packings for the tests: lattices and small random dense packings (no generator needed).

The random packings take 0.1–0.5 s each and several modules ask for the same ones: each is
relaxed once per session (:func:`_shared`) and every caller gets its own copy.
"""

from __future__ import annotations

import copy
import functools
from collections.abc import Callable

import numpy as np
from scipy.spatial import cKDTree

from micromacro import Packing


def simple_cubic(cells: int, radius: float = 1.0, offset: float = 0.3) -> Packing:
    a = 2.0 * radius
    g = np.arange(cells) * a
    x, y, z = np.meshgrid(g, g, g, indexing="ij")
    pos = np.c_[x.ravel(), y.ravel(), z.ravel()] + offset
    return Packing(pos, cells * a, radius)


def fcc(cells: int, radius: float = 1.0, offset: float = 0.3) -> Packing:
    a = 2.0 * np.sqrt(2.0) * radius  # touching along face diagonals
    base = np.array([[0, 0, 0], [0, 0.5, 0.5], [0.5, 0, 0.5], [0.5, 0.5, 0]])
    g = np.arange(cells)
    cx, cy, cz = np.meshgrid(g, g, g, indexing="ij")
    corners = np.c_[cx.ravel(), cy.ravel(), cz.ravel()]
    pos = ((corners[:, None, :] + base[None]) * a).reshape(-1, 3) + offset
    return Packing(pos, cells * a, radius)


def bcc(cells: int, radius: float = 1.0, offset: float = 0.3) -> Packing:
    a = 4.0 * radius / np.sqrt(3.0)
    base = np.array([[0, 0, 0], [0.5, 0.5, 0.5]])
    g = np.arange(cells)
    cx, cy, cz = np.meshgrid(g, g, g, indexing="ij")
    corners = np.c_[cx.ravel(), cy.ravel(), cz.ravel()]
    pos = ((corners[:, None, :] + base[None]) * a).reshape(-1, 3) + offset
    return Packing(pos, cells * a, radius)


def _shared(make: Callable[..., Packing]) -> Callable[..., Packing]:
    """``make`` run once per argument set; each call returns a deep copy of that packing."""
    cached = functools.lru_cache(maxsize=None)(make)

    @functools.wraps(make)
    def copy_of(*args, **kwargs) -> Packing:
        return copy.deepcopy(cached(*args, **kwargs))

    return copy_of


@_shared
def random_dense(
    n: int, seed: int = 0, fraction: float = 0.60, radius: float = 1.0, steps: int = 300
) -> Packing:
    """Random points relaxed by steepest descent on harmonic overlaps (a test helper, not a generator)."""
    rng = np.random.default_rng(seed)
    C = (4.0 * np.pi * n * radius**3 / (3.0 * fraction)) ** (1.0 / 3.0)
    x = rng.uniform(0, C, (n, 3))
    for _ in range(steps):
        tree = cKDTree(x, boxsize=C)
        pairs = tree.query_pairs(2 * radius, output_type="ndarray")
        if len(pairs) == 0:
            break
        d = x[pairs[:, 1]] - x[pairs[:, 0]]
        d -= C * np.rint(d / C)
        L = np.linalg.norm(d, axis=1)
        f = ((2 * radius - L) / np.maximum(L, 1e-12))[:, None] * d * 0.5
        disp = np.zeros_like(x)
        np.add.at(disp, pairs[:, 1], f)
        np.add.at(disp, pairs[:, 0], -f)
        x = np.mod(x + 0.5 * disp, C)
    return Packing(x, C, radius, {"protocol": "test-relaxation", "seed": seed})


def cscl(cells: int, r_a: float, r_b: float, a: float = 1.0, offset: float = 0.13) -> Packing:
    """CsCl-type lattice: radius r_a at the cube corners, r_b at the body centres (edge a)."""
    g = np.arange(cells)
    cx, cy, cz = np.meshgrid(g, g, g, indexing="ij")
    corners = np.c_[cx.ravel(), cy.ravel(), cz.ravel()].astype(float)
    pos = np.vstack([corners, corners + 0.5]) * a + offset
    radii = np.r_[np.full(len(corners), r_a), np.full(len(corners), r_b)]
    return Packing(pos, cells * a, radii=radii)


@_shared
def polydisperse(n: int, seed: int = 0, fuzz: float = 0.3, fraction: float = 0.60) -> Packing:
    """Random dense packing with radii uniform in 1 ± fuzz (overlaps relaxed, a test helper)."""
    rng = np.random.default_rng(seed)
    radii = rng.uniform(1.0 - fuzz, 1.0 + fuzz, n)
    C = (4.0 * np.pi * np.sum(radii**3) / (3.0 * fraction)) ** (1.0 / 3.0)
    x = rng.uniform(0, C, (n, 3))
    for _ in range(300):
        tree = cKDTree(x, boxsize=C)
        pairs = tree.query_pairs(2 * radii.max(), output_type="ndarray")
        d = x[pairs[:, 1]] - x[pairs[:, 0]]
        d -= C * np.rint(d / C)
        L = np.linalg.norm(d, axis=1)
        overlap = radii[pairs[:, 0]] + radii[pairs[:, 1]] - L
        hit = overlap > 0
        if not np.any(hit):
            break
        f = (overlap[hit] / np.maximum(L[hit], 1e-12))[:, None] * d[hit] * 0.5
        disp = np.zeros_like(x)
        np.add.at(disp, pairs[hit, 1], f)
        np.add.at(disp, pairs[hit, 0], -f)
        x = np.mod(x + 0.5 * disp, C)
    return Packing(x, C, radii=radii, meta={"protocol": "test-relaxation", "seed": seed})
