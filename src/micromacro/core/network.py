"""Link network of a periodic packing (eq. 1, 21; Fig. 4).

Every pair of particles whose minimum-image centre distance L ≤ 2·R_int is linked.
A link i→j (i < j) is stored once, with the integer image shift k ∈ {−1, 0, 1}³ of
eq. (21) such that the branch vector is d = x_j + k·C − x_i, L = |d|, n = d/L.
Links with k ≠ 0 are the "periodic" links of Fig. 4. Each link is a bar of area
A = πR² (eq. 1).

The neighbour search is O(N) (:func:`micromacro.core.neighbours.periodic_pairs`). Each
pair must have a single image within reach, which needs 2·R_int < C/2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from micromacro.core.neighbours import periodic_pairs
from micromacro.core.packing import Packing
from micromacro.errors import InputError

__all__ = ["LinkNetwork", "links", "check_rint_ratio", "min_particles"]


@dataclass(frozen=True, eq=False)
class LinkNetwork:
    """Links of a packing at interaction radius R_int = rint_ratio·R.

    Attributes
    ----------
    i, j : (m,) int64 particle indices, i < j
    shift : (m, 3) int8 image shift k of particle j (eq. 21)
    d : (m, 3) branch vectors x_j + kC − x_i
    length : (m,) link lengths L
    normal : (m, 3) unit vectors n = d/L
    area : A = πR² (eq. 1)
    rint_ratio : R_int/R
    n_particles, cell, radius : of the packing
    """

    i: np.ndarray
    j: np.ndarray
    shift: np.ndarray
    d: np.ndarray
    length: np.ndarray
    normal: np.ndarray
    area: float
    rint_ratio: float
    n_particles: int
    cell: float
    radius: float

    @property
    def count(self) -> int:
        """Number of links m."""
        return int(self.i.shape[0])

    @property
    def volume(self) -> float:
        return self.cell**3

    @property
    def degree(self) -> np.ndarray:
        """(N,) number of links touching each particle."""
        return np.bincount(self.i, minlength=self.n_particles) + np.bincount(
            self.j, minlength=self.n_particles
        )

    @property
    def periodic(self) -> np.ndarray:
        """(m,) bool: link crosses a face of the cell (k ≠ 0)."""
        return np.any(self.shift != 0, axis=1)

    def stats(self) -> dict:
        """Coordination statistics (JSON-ready).

        ``per_particle`` is links per particle m/N (each link counted once);
        ``coordination`` is the mean number of links touching a particle, 2m/N.
        """
        deg = self.degree
        n = max(self.n_particles, 1)
        return {
            "count": self.count,
            "per_particle": self.count / n,
            "coordination": 2.0 * self.count / n,
            "periodic": int(self.periodic.sum()),
            "particles_with_0": int(np.sum(deg == 0)),
            "particles_with_1": int(np.sum(deg == 1)),
            "particles_with_2": int(np.sum(deg == 2)),
            "sum_length": float(self.length.sum()),
        }

    def __repr__(self) -> str:
        return (
            f"LinkNetwork(count={self.count}, n_particles={self.n_particles}, "
            f"rint_ratio={self.rint_ratio:g}, per_particle={self.count / max(self.n_particles, 1):.3f})"
        )


def check_rint_ratio(rint_ratio: float) -> float:
    """Validate R_int/R: a finite number ≥ 1."""
    try:
        r = float(rint_ratio)
    except (TypeError, ValueError) as err:
        raise InputError(f"rint_ratio must be a number, got {rint_ratio!r}") from err
    if not math.isfinite(r) or r < 1.0:
        raise InputError(f"rint_ratio = R_int/R must be a finite number >= 1, got {rint_ratio}")
    return r


def min_particles(rint_ratio: float, phi: float) -> int:
    """Smallest N whose cubic cell at packing fraction ``phi`` holds 4·R_int < C (R = 1)."""
    return math.floor(phi * 3.0 * (4.0 * rint_ratio) ** 3 / (4.0 * math.pi)) + 1


def links(packing: Packing, rint_ratio: float) -> LinkNetwork:
    """All links with L ≤ 2·R_int of a periodic packing (eq. 1, 21).

    Raises InputError if rint_ratio < 1 or the cell is too small for a unique
    minimum image (needs 2·R_int < C/2).
    """
    r = check_rint_ratio(rint_ratio)
    cell, R, n = packing.cell, packing.radius, packing.n
    reach = 2.0 * r * R
    if not reach < 0.5 * cell:
        phi = packing.packing_fraction
        # C > 4 R_int  <=>  N > phi * 3 C^3 / (4 pi R^3) with C = 4 R_int
        n_min = min_particles(r, phi)
        raise InputError(
            f"cell too small for rint_ratio {r:g}: needs 2*R_int < C/2, i.e. C > {4 * r * R:.6g} "
            f"(C = {cell:.6g}); use a smaller rint_ratio (< {cell / (4 * R):.4g}) or a larger cell "
            f"(about N >= {n_min} at packing fraction {phi:.3f})"
        )
    pairs = periodic_pairs(packing.positions, cell, reach, sort=True)
    i, j, shift, d = pairs.i, pairs.j, pairs.shift, pairs.d
    length = np.sqrt(np.einsum("ij,ij->i", d, d))
    keep = length <= reach  # guard cKDTree's floating-point edge
    if not np.all(keep):
        i, j, shift, d, length = i[keep], j[keep], shift[keep], d[keep], length[keep]
    if len(length) and length.min() < 1e-9 * cell:
        k = int(np.argmin(length))
        raise InputError(
            f"particles {int(i[k])} and {int(j[k])} are closer than 1e-9*C: coincident centres"
        )
    normal = d / length[:, None] if len(length) else np.empty((0, 3))
    return LinkNetwork(
        i=i,
        j=j,
        shift=shift,
        d=d,
        length=length,
        normal=normal,
        area=math.pi * R * R,
        rint_ratio=r,
        n_particles=n,
        cell=cell,
        radius=R,
    )
