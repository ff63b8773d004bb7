"""Link network of a periodic packing (eq. 1, 21; Fig. 4), equal or unequal spheres.

Particles i and j are linked iff their minimum-image centre distance
L ≤ f·(R_i + R_j), f = ``rint_ratio`` (YADE's ``interactionDetectionFactor``; for equal
spheres this is the paper's L ≤ 2·R_int with f = R_int/R). A link i→j (i < j) is stored
once, with the integer image shift k ∈ {−1, 0, 1}³ of eq. (21) such that the branch
vector is d = x_j + H·k − x_i (H the cell matrix: C·I for the paper's cube), L = |d|,
n = d/L. Links with k ≠ 0 are the "periodic"
links of Fig. 4. Each link is a bar of cross-section A_l (eq. 1: A = πR² for equal
spheres; the ``area`` rule of :mod:`micromacro.core.rules` otherwise) and carries the
``link_rule`` that fixes its kinematics.

The neighbour search is O(N) (:func:`micromacro.core.neighbours.periodic_pairs`) while
2·f·R_max < w/2 (w the cell's smallest width), where each pair has a single image within
reach. A narrower cell (a few particles, a large R_int) links a pair at every image
within reach, and a sphere to its own images (i = j, one bar per ±k): the links of the
infinite periodic assembly, so D_e equals that of the cell tiled until it is wide enough
(``repeated_pairs``; the engines' exports refuse such cells, their periodic cells link
each pair once).

Lattice models (``network="voronoi"`` or ``"laguerre"``) take one link per facet of the
periodic Voronoi or Laguerre (power, weights R²) tessellation of the centres instead
(:mod:`micromacro.core.tessellation`): A = the facet area, the contact point c = its
area centroid (``contact`` = c − x_i, off the centre line), n along the centre line,
L the centre distance, the polygon's principal second moments in ``section``; no
``rint_ratio``. Σ A L = 3V for them exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from micromacro.core.cell import Cell, as_cell, shift_range
from micromacro.core.checks import as_number
from micromacro.core.neighbours import periodic_pairs
from micromacro.core.packing import Packing
from micromacro.core.periodicity import _warn_if_not_periodic
from micromacro.core.rules import (
    NETWORKS,
    check_network_rule,
    check_rule,
    link_areas,
    stiffness_lengths,
)
from micromacro.core.tessellation import Section
from micromacro.errors import InputError

__all__ = [
    "LinkNetwork",
    "NETWORKS",
    "TIE_TOL",
    "links",
    "check_rint_ratio",
    "check_network",
    "min_particles",
]


@dataclass(frozen=True, eq=False)
class LinkNetwork:
    """Links of a packing: L ≤ f·(R_i + R_j), f = ``rint_ratio``, or the facets of a tessellation.

    Built by :func:`links`; each parameter is kept as the attribute of the same name.

    Parameters
    ----------
    i, j : (m,) int64 array
        Particle indices of the m links, i < j (i = j: a link to the particle's own
        image, in a cell narrower than the cutoff; see ``repeated_pairs``).
    shift : (m, 3) int8 array
        Image shift k of particle j (eq. 21).
    d : (m, 3) float64 array
        Branch vectors x_j + H k − x_i.
    length : (m,) float64 array
        Link lengths L.
    normal : (m, 3) float64 array
        Unit vectors n = d/L.
    area : (m,) float64 array
        Cross-sections A_l (eq. 1; πR² each for equal spheres).
    rint_ratio : float or None
        f (R_int/R for equal spheres); None for the tessellation networks.
    n_particles : int
        N of the packing.
    cell : Cell
        The packing's :class:`~micromacro.core.cell.Cell` H.
    radius : float
        The packing's common or number-mean radius.
    radii : (N,) float64 array
        Particle radii.
    area_rule, link_rule : str
        The rules of :mod:`micromacro.core.rules`.
    contact : (m, 3) float64 array or None
        Contact arms r_i = c − x_i of links whose contact point c is the network's own
        (off the centre line: a facet centroid), or None: the link rule places it
        (:mod:`micromacro.core.laws`).
    network : str
        ``"cutoff"``, ``"voronoi"`` or ``"laguerre"`` (:data:`NETWORKS`).
    section : Section or None
        The links' polygonal :class:`~micromacro.core.tessellation.Section` (principal
        second moments, used by the moment springs), or None: circles of area A.
    polygons : tuple of two arrays or None
        The facet polygons of a tessellation network, (vertices, offsets): (P, 3)
        vertices relative to x_i, link l's being ``vertices[offsets[l]:offsets[l + 1]]``
        ordered about n (drawn by :mod:`micromacro.io.network_vtk`), or None.
    min_area : float
        A tessellation network's facets below this fraction of the mean area were
        dropped (``links(..., min_area=)``; 0: every facet kept, and for a cutoff network).

    Attributes
    ----------
    count : int
        Number of links m.
    degree : (N,) int array
        Number of links touching each particle.
    volume : float
        Cell volume V = det H (length³).
    images : (m, 3) ndarray
        Image translations H k of the links (zero inside the cell; length).
    periodic : (m,) bool ndarray
        Whether a link crosses a face of the cell (k ≠ 0).
    repeated_pairs : bool
        Whether some pair is linked at several images (or a particle to its own).
    equal_radii : bool
        True for equal spheres.
    common_area : float or None
        The cross-section A when every link has the same one (πR² for equal spheres,
        length²), else None.
    area_length : float
        Σ A_l L_l (length³; A·ΣL for equal areas).
    stiffness_length : (m,) ndarray
        ℓ of the link stiffness k·A/ℓ: L, or R_i + R_j for ``pfc-pbond`` (length).
    stiffness_factor : (m,) ndarray
        A/ℓ, the factor of W = (A/ℓ)(k_N nnᵀ + k_S P_t) (length).
    geometry_ratio : float
        Σ A L / 3V of eq. 17 (dimensionless): exactly 1 for a tessellation.

    Raises
    ------
    InputError
        ``contact`` not a finite (m, 3) array.

    See Also
    --------
    links : builds the network of a packing.
    micromacro.homogenize : its macroscopic stiffness.

    Examples
    --------
    >>> import micromacro as mm
    >>> net = mm.links(mm.pack(50, seed=0), rint_ratio=1.5)
    >>> net
    LinkNetwork(count=358, n_particles=50, rint_ratio=1.5, per_particle=7.160)
    >>> net.count, net.i.shape, net.normal.shape, int(net.degree.sum())
    (358, (358,), (358, 3), 716)
    """

    i: np.ndarray
    j: np.ndarray
    shift: np.ndarray
    d: np.ndarray
    length: np.ndarray
    normal: np.ndarray
    area: np.ndarray
    rint_ratio: float | None
    n_particles: int
    cell: Cell
    radius: float
    radii: np.ndarray
    area_rule: str = "min"
    link_rule: str = "paper"
    contact: np.ndarray | None = None
    network: str = "cutoff"
    section: Section | None = None
    polygons: tuple[np.ndarray, np.ndarray] | None = None
    min_area: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "cell", as_cell(self.cell))  # a float is a cube edge
        if self.contact is not None:
            c = np.ascontiguousarray(self.contact, dtype=np.float64)
            if c.shape != (self.count, 3) or not np.all(np.isfinite(c)):
                raise InputError(
                    f"contact must be a finite ({self.count}, 3) array of arms c - x_i, "
                    f"got shape {c.shape}"
                )
            object.__setattr__(self, "contact", c)

    @property
    def equal_radii(self) -> bool:
        """True for equal spheres."""
        return bool(self.radii.size == 0 or np.all(self.radii == self.radii[0]))

    @property
    def common_area(self) -> float | None:
        """The cross-section when every link has the same one (equal spheres), else None."""
        if self.count == 0 or not np.all(self.area == self.area[0]):
            return math.pi * self.radius**2 if self.count == 0 else None
        return float(self.area[0])

    @property
    def area_length(self) -> float:
        """Σ A_l·L_l (= A·ΣL for equal areas, computed so: bit-identical to the paper's)."""
        a = self.common_area
        if a is not None:
            return a * float(self.length.sum())
        return float(np.sum(self.area * self.length))

    @property
    def stiffness_length(self) -> np.ndarray:
        """(m,) ℓ of the link stiffness k·A/ℓ: L, or R_i + R_j for ``pfc-pbond``
        (:func:`~micromacro.core.rules.stiffness_lengths`)."""
        r = np.asarray(self.radii)
        return stiffness_lengths(self.link_rule, self.length, r[self.i], r[self.j])

    @property
    def stiffness_factor(self) -> np.ndarray:
        """(m,) A/ℓ: the per-link factor of W = (A/ℓ)(k_N nnᵀ + k_S P_t)."""
        return self.area / self.stiffness_length

    @property
    def count(self) -> int:
        """Number of links m."""
        return int(self.i.shape[0])

    @property
    def volume(self) -> float:
        """Cell volume V = det H."""
        return self.cell.volume

    @property
    def images(self) -> np.ndarray:
        """(m, 3) image translations H k of the links (zero inside the cell)."""
        return self.cell.images(self.shift)

    @property
    def degree(self) -> np.ndarray:
        """(N,) number of links touching each particle."""
        return np.bincount(self.i, minlength=self.n_particles) + np.bincount(
            self.j, minlength=self.n_particles
        )

    @property
    def repeated_pairs(self) -> bool:
        """Whether a pair is linked at several images, or a particle to its own images
        (i = j): possible only where a link spans half the cell's smallest width or more
        (small cells, large R_int), and a one-image engine (YADE, LAMMPS) cannot run."""
        if self.count == 0 or float(self.length.max()) < 0.5 * self.cell.min_width:
            return False
        if np.any(self.i == self.j):
            return True
        key = self.i * np.int64(self.n_particles) + self.j
        return bool(np.unique(key).shape[0] < key.shape[0])

    @property
    def periodic(self) -> np.ndarray:
        """(m,) bool: link crosses a face of the cell (k ≠ 0)."""
        return np.any(self.shift != 0, axis=1)

    def stats(self) -> dict:
        """Coordination statistics (JSON-ready).

        Returns
        -------
        dict
            ``count`` (m), ``per_particle`` (links per particle m/N, each link counted
            once), ``coordination`` (the mean number of links touching a particle, 2m/N),
            ``periodic`` (links across a face), ``particles_with_0`` / ``_1`` / ``_2``
            (particles with so few links), ``sum_length`` (ΣL) and ``repeated_pairs``
            (a pair linked at several images, :attr:`repeated_pairs`).

        Examples
        --------
        Simple cubic spheres touching their six neighbours:

        >>> import numpy as np
        >>> import micromacro as mm
        >>> grid = np.indices((3, 3, 3)).reshape(3, -1).T * 2.0
        >>> net = mm.links(mm.Packing(grid, cell=6.0, radius=1.0), rint_ratio=1.1)
        >>> stats = net.stats()
        >>> stats["count"], stats["coordination"], stats["periodic"], stats["sum_length"]
        (81, 6.0, 27, 162.0)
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
            "repeated_pairs": self.repeated_pairs,
        }

    @property
    def geometry_ratio(self) -> float:
        """Σ A L / 3V: exactly 1 for a tessellation (each cell the union of its pyramids)."""
        return self.area_length / (3.0 * self.volume)

    def describe(self) -> str:
        """The network in a few words: ``rint_ratio=1.6``, ``network=voronoi``, ...

        Returns
        -------
        str
            ``rint_ratio=f`` for a cutoff network, ``network=NAME`` for a tessellation.

        Examples
        --------
        >>> import numpy as np
        >>> import micromacro as mm
        >>> grid = np.indices((3, 3, 3)).reshape(3, -1).T * 2.0
        >>> mm.links(mm.Packing(grid, cell=6.0, radius=1.0), rint_ratio=1.1).describe()
        'rint_ratio=1.1'
        """
        if self.network == "cutoff":
            return f"rint_ratio={self.rint_ratio:g}"
        return f"network={self.network}"

    def __repr__(self) -> str:
        return (
            f"LinkNetwork(count={self.count}, n_particles={self.n_particles}, "
            f"{self.describe()}, per_particle={self.count / max(self.n_particles, 1):.3f})"
        )


def check_rint_ratio(rint_ratio: float) -> float:
    """Validate R_int/R: a finite number ≥ 1 (not a string or a bool)."""
    r = as_number(rint_ratio, "rint_ratio")
    if not math.isfinite(r) or r < 1.0:
        raise InputError(f"rint_ratio = R_int/R must be a finite number >= 1, got {rint_ratio}")
    return r


def min_particles(rint_ratio: float, phi: float) -> int:
    """Smallest N whose cubic cell at packing fraction ``phi`` holds 4·R_int < C (R = 1):
    one image per linked pair from there on."""
    return math.floor(phi * 3.0 * (4.0 * rint_ratio) ** 3 / (4.0 * math.pi)) + 1


def check_network(network: str) -> str:
    """Validate the network name; one-line InputError naming the allowed ones."""
    if network not in NETWORKS:
        raise InputError(f"unknown network {network!r}; allowed: {', '.join(NETWORKS)}")
    return network


def links(
    packing: Packing,
    rint_ratio: float | None = None,
    *,
    network: str = "cutoff",
    area: str | None = None,
    link_rule: str | None = None,
    min_area: float = 0.0,
) -> LinkNetwork:
    """The link network of a periodic packing (eq. 1, 21): within a cutoff or by facets.

    Parameters
    ----------
    packing : Packing
        The packing (equal or unequal spheres).
    rint_ratio : float, optional
        f ≥ 1 of the ``cutoff`` network, L ≤ f·(R_i + R_j) (R_int/R for equal spheres:
        L ≤ 2·R_int); required there, not taken by the tessellation networks.
    network : {"cutoff", "voronoi", "laguerre"}, optional
        ``"cutoff"`` (the default), or one link per facet of the periodic Voronoi or
        Laguerre (weights R²) tessellation (:mod:`micromacro.core.tessellation`).
    area : {"min", "mean", "harmonic"}, optional
        Cross-section rule of the cutoff network, ``"min"`` (default), ``"mean"`` or
        ``"harmonic"`` (:mod:`micromacro.core.rules`; all πR² for equal spheres); the
        tessellations take the facet area.
    link_rule : str, optional
        The contact rule (:mod:`micromacro.core.rules`), used by
        :func:`micromacro.homogenize`: ``"paper"`` (default), ``"gap"``, ``"yade-*"`` for
        the cutoff network, ``"facet"`` (default) or ``"oofem-lattice"`` for the facets.
    min_area : float, optional
        Tessellations: drop the facets below this fraction of the mean area (default 0:
        every facet is kept).

    Returns
    -------
    LinkNetwork
        The links (i < j, image shifts k, branch vectors, lengths, normals, areas).

    Raises
    ------
    InputError
        A ``packing`` that is not a :class:`Packing`, a bad name or rule, a rule that
        does not fit the network, rint_ratio < 1, or a cell too small for a
        tessellation (neighbours beyond one image layer of the cell).

    See Also
    --------
    LinkNetwork : the result.
    micromacro.homogenize : the macroscopic stiffness of the network.

    References
    ----------
    Stránský, Jirásek & Šmilauer, "Macroscopic elastic properties of particle models":
    the links within R_int (eq. 1) and their periodic images (eq. 21).

    Examples
    --------
    >>> import micromacro as mm
    >>> packing = mm.pack(50, seed=0)
    >>> net = mm.links(packing, rint_ratio=1.5)
    >>> net
    LinkNetwork(count=358, n_particles=50, rint_ratio=1.5, per_particle=7.160)
    >>> mm.links(packing, network="voronoi")
    LinkNetwork(count=355, n_particles=50, network=voronoi, per_particle=7.100)

    A cell narrower than 4·R_int links a pair at each image within reach (and a sphere to
    its own images): the same D_e as the cell tiled until it is wide enough:

    >>> net = mm.links(packing, rint_ratio=2.0)
    >>> net.repeated_pairs, net.count == mm.links(packing.tile(2), 2.0).count // 8
    (True, True)
    """
    from micromacro.core.tessellation import check_min_area

    if not isinstance(packing, Packing):
        raise InputError(
            f"packing must be a micromacro.Packing (mm.Packing(positions, cell, radius) or "
            f"mm.read_packing(path)), got {type(packing).__name__}"
        )
    check_network(network)
    min_area = check_min_area(min_area)
    if network != "cutoff":
        return _facet_network(packing, network, rint_ratio, area, link_rule, min_area)
    if min_area:
        raise InputError("min_area is for the voronoi and laguerre networks (facet areas)")
    if rint_ratio is None:
        raise InputError("the cutoff network needs rint_ratio (R_int/R >= 1)")
    link_rule, area = check_rule(link_rule or "paper", area or "min")
    check_network_rule(network, link_rule)
    return _cutoff_network(packing, check_rint_ratio(rint_ratio), area, link_rule)


#: pairs at the cutoff to within this relative distance are linked, L ≤ f·(R_i + R_j)·(1 +
#: TIE_TOL): in a lattice of touching spheres at f = 1 every contact is at L = 2R up to
#: rounding, and rounding decided (bcc, 4³ cells: 112 of its 512 contacts linked, fcc 816 of
#: 1536, fewer across the faces than inside)
TIE_TOL = 1e-9


def _cutoff_network(packing: Packing, r: float, area: str, link_rule: str) -> LinkNetwork:
    """The links with L ≤ r·(R_i + R_j) (:func:`links` with ``network="cutoff"``; ties
    within :data:`TIE_TOL` linked)."""
    cell, radii = packing.cell, np.asarray(packing.radii)
    equal = packing.equal_radii
    R_max = packing.radius if equal else float(radii.max())
    reach = 2.0 * r * R_max * (1.0 + TIE_TOL)
    if shift_range(cell, reach).max() > np.iinfo(np.int8).max:
        raise InputError(
            f"rint_ratio {r:g} reaches {reach:.4g}, more than 127 cells (smallest width "
            f"{cell.min_width:.4g}) away: image shifts are stored as int8; use a larger cell"
        )
    pairs = periodic_pairs(packing.positions, cell, reach, sort=True, self_images=True)
    i, j, shift, d = pairs.i, pairs.j, pairs.shift, pairs.d
    length = np.sqrt(np.einsum("ij,ij->i", d, d))
    # guard cKDTree's floating-point edge; f·(R_i + R_j) for unequal spheres
    keep = length <= (reach if equal else r * (1.0 + TIE_TOL) * (radii[i] + radii[j]))
    if not np.all(keep):
        i, j, shift, d, length = i[keep], j[keep], shift[keep], d[keep], length[keep]
    _check_coincident(i, j, length, cell)
    ends = 2.0 * packing.radius if equal else radii[i] + radii[j]
    _warn_if_not_periodic(packing, i, d, overlap=1.0 - length / ends)
    _warn_if_rounded(packing, r)
    normal = d / length[:, None] if len(length) else np.empty((0, 3))
    R = packing.radius
    areas = np.full(len(length), math.pi * R * R) if equal else link_areas(area, radii[i], radii[j])
    return LinkNetwork(
        i=i,
        j=j,
        shift=shift,
        d=d,
        length=length,
        normal=normal,
        area=areas,
        rint_ratio=r,
        n_particles=packing.n,
        cell=cell,
        radius=R,
        radii=radii,
        area_rule=area,
        link_rule=link_rule,
    )


def _warn_if_rounded(packing: Packing, r: float) -> None:
    """Warn when the file's coordinates were rounded (``meta["coordinate_digits"]``, see
    :func:`~micromacro.core.packing.coordinate_digits`) by more than the cutoff reaches
    beyond touching: contacts are then linked or not by their rounding."""
    digits = packing.meta.get("coordinate_digits")
    if not isinstance(digits, int) or packing.n == 0:
        return
    # a centre distance's error: half a unit in the last digit of the largest coordinate,
    # per coordinate of either centre
    top = float(np.abs(packing.positions).max())
    error = math.sqrt(3.0) * 10.0 ** (math.floor(math.log10(top)) - digits + 1) if top else 0.0
    touching = 2.0 * float(np.min(packing.radii))
    if (r - 1.0) * touching >= error:
        return
    import warnings

    excess = error / touching  # rounded up to one significant digit
    step = 10.0 ** math.floor(math.log10(excess))
    suggested = 1.0 + math.ceil(excess / step) * step
    warnings.warn(
        f"the coordinates were written with {digits} significant digits: centre distances "
        f"are rounded by up to {error:.1g}, more than rint_ratio {r:g} reaches beyond "
        "touching, so contacts are linked or not by their rounding (a jammed 500-sphere "
        "packing written with 6 digits kept 784 of its 1465 links at rint_ratio 1 and could "
        f"not carry load); use rint_ratio >= {suggested:.10g} or coordinates at "
        "full precision (LAMMPS: dump_modify ID format float %.17g; in Python, '%.17g')",
        stacklevel=4,
    )


def _check_coincident(i: np.ndarray, j: np.ndarray, length: np.ndarray, cell: Cell) -> None:
    """InputError for two centres closer than 1e-9 of the cell."""
    if len(length) and length.min() < 1e-9 * float(cell.lengths.max()):
        k = int(np.argmin(length))
        raise InputError(
            f"particles {int(i[k])} and {int(j[k])} are closer than 1e-9*C: coincident centres"
        )


def _facet_network(
    packing: Packing,
    network: str,
    rint_ratio: float | None,
    area: str | None,
    link_rule: str | None,
    min_area: float,
) -> LinkNetwork:
    """One link per facet of the periodic Voronoi / Laguerre tessellation (:func:`links`)."""
    from micromacro.core.tessellation import facets

    if rint_ratio is not None:
        raise InputError(f"the {network} network takes no rint_ratio (links are its facets)")
    if area is not None:
        raise InputError(
            f"area rule {area!r} is for sphere links; the {network} network's area is the "
            "facet area"
        )
    rule = check_rule(link_rule or "facet")[0]
    check_network_rule(network, rule)
    radii = np.asarray(packing.radii)
    weights = radii * radii if network == "laguerre" else None
    f = facets(packing.positions, packing.cell, weights, min_area=min_area)
    d = packing.positions[f.j] + packing.cell.images(f.shift) - packing.positions[f.i]
    length = np.sqrt(np.einsum("ij,ij->i", d, d))
    _check_coincident(f.i, f.j, length, packing.cell)
    return LinkNetwork(
        i=f.i,
        j=f.j,
        shift=f.shift,
        d=d,
        length=length,
        normal=d / length[:, None] if f.count else np.empty((0, 3)),
        area=f.area,
        rint_ratio=None,
        n_particles=packing.n,
        cell=packing.cell,
        radius=packing.radius,
        radii=radii,
        area_rule="facet",
        link_rule=rule,
        contact=f.arm,
        network=network,
        section=f.section,
        polygons=(f.vertices, f.offsets),
        min_area=min_area,
    )
