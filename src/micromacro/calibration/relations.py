r"""The numerical relations ν(α) and E/k_N(α) of one packing, α = k_S/k_N.

Two kinds: :class:`ComputedRelation` homogenizes one link network on demand (one network
and one assembled :class:`~micromacro.core.homogenization.Homogenizer` serve every α),
:class:`StudyRelation` interpolates the values a study stored. Both memoize what they
evaluate, so the table of evaluated points is the relation used.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from micromacro.errors import InputError
from micromacro.theory import nu_of_ratio, prefactor, shape_of_ratio

if TYPE_CHECKING:
    from micromacro.core.homogenization import Homogenization, Homogenizer
    from micromacro.core.packing import Packing

__all__ = ["Relation", "ComputedRelation", "StudyRelation"]


class Relation:
    """ν(α) and E/k_N(α) of one packing; subclasses compute or interpolate.

    Attributes
    ----------
    seed, N, packing_fraction
        The packing.
    prefactor : float
        A·ΣL/(3V): E/k_N of eq. (17) is ``prefactor·(2+3α)/(4+α)``.
    grid : tuple of float
        The α values the root finder brackets on.
    can_extend : bool
        Whether α beyond the grid can be evaluated (computed relations).
    """

    seed: int
    N: int
    packing_fraction: float
    prefactor: float
    grid: tuple[float, ...]
    can_extend: bool = False

    def __init__(self) -> None:
        self.points: dict[float, tuple[float, float]] = {}

    def evaluate(self, alpha: float) -> tuple[float, float]:  # pragma: no cover - abstract
        raise NotImplementedError

    def __call__(self, alpha: float) -> tuple[float, float]:
        """(ν, E/k_N) at α (memoized)."""
        alpha = float(alpha)
        if alpha not in self.points:
            self.points[alpha] = self.evaluate(alpha)
        return self.points[alpha]

    @property
    def evaluations(self) -> int:
        """Number of distinct α evaluated (homogenizations, for a computed relation)."""
        return len(self.points)

    def table(self) -> list[dict]:
        """The evaluated points: seed, N, ks_kn, nu, E_kn."""
        return [
            {"seed": self.seed, "N": self.N, "ks_kn": a, "nu": v[0], "E_kn": v[1]}
            for a, v in sorted(self.points.items())
        ]


class ComputedRelation(Relation):
    """Homogenize one link network on demand (one network serves every α), built with the
    cross-section rule ``area`` and the ``link_rule`` (:mod:`micromacro.core.rules`) on
    the ``network`` (``cutoff`` at ``rint_ratio``, or a tessellation: ``rint_ratio`` None,
    its facets below ``min_area`` times the mean area dropped), with the moment-spring ratios ``kb_kn``, ``kt_ks`` held fixed along the relation."""

    can_extend = True

    def __init__(
        self,
        packing: Packing,
        rint_ratio: float | None,
        seed: int,
        grid: Sequence[float],
        rtol: float,
        solver: str,
        on_eval: Callable[[ComputedRelation], None] | None = None,
        *,
        area: str = "min",
        link_rule: str = "paper",
        kb_kn: float = 0.0,
        kt_ks: float = 0.0,
        network: str = "cutoff",
        min_area: float = 0.0,
    ) -> None:
        from micromacro.core.network import links

        super().__init__()
        cutoff = network == "cutoff"  # a tessellation: no rint_ratio, the facet areas
        self.net = links(
            packing,
            rint_ratio,
            network=network,
            area=area if cutoff else None,
            link_rule=link_rule,
            min_area=min_area,
        )
        self.positions = packing.positions
        self.seed, self.N = int(seed), packing.n
        self.packing_fraction = packing.packing_fraction
        self.prefactor = prefactor(self.net.area, self.net.length, self.net.volume)
        self.links_per_particle = self.net.count / max(self.net.n_particles, 1)
        self.grid = tuple(grid)
        self.rtol, self.solver, self.on_eval = rtol, solver, on_eval
        self.moments = {"kb_kn": float(kb_kn), "kt_ks": float(kt_ks)}
        self._homogenizer: Homogenizer | None = None

    def homogenize(self, kn: float, ks: float) -> Homogenization:
        """Homogenize the network at (k_N, k_S); the stiffness matrices are assembled once."""
        if self._homogenizer is None:
            from micromacro.core.homogenization import Homogenizer

            self._homogenizer = Homogenizer(self.net, positions=self.positions)
        res = self._homogenizer(kn, ks, rtol=self.rtol, solver=self.solver, **self.moments)
        if self.on_eval is not None:
            self.on_eval(self)
        return res

    def evaluate(self, alpha: float) -> tuple[float, float]:
        if math.isinf(alpha):
            return -1.0, math.nan  # k_N = 0: ν = −1 exactly (K = 0); E/k_N is not defined there
        res = self.homogenize(1.0, alpha)
        return float(res.nu_mean), float(res.E_mean)


class StudyRelation(Relation):
    r"""Interpolate one packing's stored relation.

    What is interpolated is the smooth, small deviation from eq. (16–17):
    :math:`\delta(\alpha) = \nu(\alpha) - \nu_{16}(\alpha)` and
    :math:`\ln[(E/k_N)(\alpha) / ((2+3\alpha)/(4+\alpha))]`, monotone PCHIP in ln α for
    α > 0 and linear in α between 0 and the smallest stored α > 0. Interpolating ν itself
    over a decade would be off by tens of per cent in α (ν is far from linear in ln α).
    """

    def __init__(
        self,
        seed: int,
        N: int,
        packing_fraction: float,
        alpha: Any,
        nu: Any,
        E_kn: Any,
        prefactor: float,
    ) -> None:
        from scipy.interpolate import PchipInterpolator

        super().__init__()
        self.seed, self.N = int(seed), int(N)
        self.packing_fraction, self.prefactor = float(packing_fraction), prefactor
        a = np.asarray(alpha, float)
        order = np.argsort(a)
        a, nu, E_kn = a[order], np.asarray(nu, float)[order], np.asarray(E_kn, float)[order]
        self.data = {float(x): (float(y), float(z)) for x, y, z in zip(a, nu, E_kn)}
        self.has_zero = bool(a[0] == 0.0)
        self._dnu = {float(x): float(y - nu_of_ratio(x)) for x, y in zip(a, nu)}
        self._lr = {float(x): float(math.log(z / shape_of_ratio(x))) for x, z in zip(a, E_kn)}
        pos = a > 0
        self.a_min, self.a_max = float(a[pos][0]), float(a[pos][-1])
        x = np.log(a[pos])
        self._dnu_i = PchipInterpolator(x, nu[pos] - nu_of_ratio(a[pos]), extrapolate=False)
        self._lr_i = PchipInterpolator(
            x, np.log(E_kn[pos] / shape_of_ratio(a[pos])), extrapolate=False
        )
        self.grid = tuple(float(v) for v in a)
        self.points = dict(self.data)

    def evaluate(self, alpha: float) -> tuple[float, float]:
        if alpha in self.data:
            return self.data[alpha]
        if alpha > self.a_max or alpha < 0 or (alpha < self.a_min and not self.has_zero):
            raise InputError(
                f"k_S/k_N = {alpha:g} is outside the stored relation "
                f"({0 if self.has_zero else self.a_min:g} … {self.a_max:g})"
            )
        if alpha < self.a_min:  # linear in α between 0 and a_min
            t = alpha / self.a_min
            dnu = (1 - t) * self._dnu[0.0] + t * self._dnu[self.a_min]
            lr = (1 - t) * self._lr[0.0] + t * self._lr[self.a_min]
        else:
            x = math.log(alpha)
            dnu, lr = float(self._dnu_i(x)), float(self._lr_i(x))
        return nu_of_ratio(alpha) + dnu, shape_of_ratio(alpha) * math.exp(lr)

    @property
    def evaluations(self) -> int:
        """Interpolation costs no homogenization: 0."""
        return 0
