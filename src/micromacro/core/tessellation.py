r"""Facets of the periodic Voronoi and Laguerre (power) tessellation of the centres.

The cell of particle i is the set of points x nearer to x_i than to any image
x_j + H k of another centre, in the **power distance** :math:`|x - x_i|^2 - w_i`:
w = 0 gives the Voronoi tessellation, :math:`w_i = R_i^2` the Laguerre (radical)
tessellation that polydisperse lattice models use. Two cells that share a facet are
a link (i, j, k) of a lattice model: area A, area centroid c, the normal n = d/L along
the centre line d = x_j + H k − x_i (the facet lies in the plane
:math:`2 d\cdot x = |x_j + Hk|^2 - |x_i|^2 - w_j + w_i`, perpendicular to d), and
:math:`\sum_l A_l L_l = 3V` exactly (each cell is the union of the pyramids over its
facets, of heights (c − x_i)·n and (x_j + Hk − c)·n that add up to L).

Method (SciPy's qhull, any cell: cube, orthorhombic and triclinic alike)

1. **Ghosts**: the images x + H k, k ∈ {−1, 0, 1}³, whose fractional coordinates
   lie within a margin m_a = δ/w_a of the unit cell (w_a the widths of the cell).
2. **Regular triangulation** of centres and ghosts: ``scipy.spatial.Delaunay`` for
   Voronoi, the lower hull of the lifted points (x, |x|² − w) by
   ``scipy.spatial.ConvexHull`` for Laguerre (its tetrahedra are the lower facets).
3. **Check**: every tetrahedron touching a centre has its power sphere
   (centre p, :math:`|p - x_v|^2 - w_v = \rho^2`) inside the ghost region with
   :math:`b^2 - \max w > \rho^2` (b the distance of p to the region's boundary) and
   all its neighbours present; otherwise δ grows ×1.6, up to a whole cell (InputError
   "packing too small" beyond).
4. **Facets** as duals: the dual of a Delaunay edge (i, j) is the polygon of the power
   centres of the tetrahedra around the edge, ordered by their angle about it.
   Area, centroid and second moments come from the fan of triangles about the vertex
   mean, vectorised over all edges with ``np.bincount``.

Degenerate (cospherical) input such as FCC splits an octahedron into tetrahedra
whose extra edges have facets of zero area; facets below :data:`ZERO_AREA` times the
mean area are those and are dropped. Every other facet is kept unless ``min_area``
asks otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from micromacro.core.cell import Cell, ReducedFrame, positive_shifts
from micromacro.errors import InputError

__all__ = [
    "Section",
    "Facets",
    "ZERO_AREA",
    "check_min_area",
    "half_facets",
    "facets",
    "tessellation_report",
    "report_text",
]

#: facets below this fraction of the mean area are the zero-area duals of cospherical splits
ZERO_AREA = 1e-13
_EDGES = np.array([(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)])


@dataclass(frozen=True, eq=False)
class Section:
    """Principal second moments of area of polygonal link sections about their centroids.

    Attributes
    ----------
    inertia : (m, 2) I_1 ≥ I_2, about the in-plane principal axes e_1, e_2
    axes : (m, 2, 3) the unit axes e_1, e_2 (perpendicular to n)
    """

    inertia: np.ndarray
    axes: np.ndarray

    @property
    def polar(self) -> np.ndarray:
        """(m,) J = I_1 + I_2 (the polar moment about n)."""
        return self.inertia.sum(axis=1)

    def bending(self) -> np.ndarray:
        """(m, 3, 3) the in-plane inertia tensor I_1 e_1e_1ᵀ + I_2 e_2e_2ᵀ."""
        e, inertia = self.axes, self.inertia
        return np.einsum("mk,mkp,mkq->mpq", inertia, e, e)

    def take(self, sel: slice | np.ndarray) -> Section:
        """The sections of the links ``sel``."""
        return Section(self.inertia[sel], self.axes[sel])


@dataclass(frozen=True, eq=False)
class Facets:
    """Facets of the tessellation seen from cell i: link i → image j + H k of j.

    Attributes
    ----------
    i, j : (m,) int64 particles;  shift : (m, 3) int8 image shift k of j
    area : (m,) facet areas A;  arm : (m, 3) centroid arms c − x_i
    section : :class:`Section` of the polygons
    vertices : (P, 3) polygon vertices relative to x_i, facet f's being
        ``vertices[offsets[f]:offsets[f + 1]]``, ordered about n
    offsets : (m + 1,) int64
    """

    i: np.ndarray
    j: np.ndarray
    shift: np.ndarray
    area: np.ndarray
    arm: np.ndarray
    section: Section
    vertices: np.ndarray
    offsets: np.ndarray

    @property
    def count(self) -> int:
        """Number of facets m."""
        return int(self.i.shape[0])

    def take(self, sel: np.ndarray) -> Facets:
        """The facets selected by the boolean mask or index array ``sel``."""
        idx = np.flatnonzero(sel) if sel.dtype == bool else np.asarray(sel)
        sizes = np.diff(self.offsets)[idx]
        starts = self.offsets[idx]
        verts = np.repeat(starts - np.cumsum(sizes) + sizes, sizes) + np.arange(sizes.sum())
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        return Facets(
            self.i[idx],
            self.j[idx],
            self.shift[idx],
            self.area[idx],
            self.arm[idx],
            self.section.take(idx),
            self.vertices[verts],
            offsets,
        )


def _ghosts(s: np.ndarray, margin: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fractional points s + k within ``margin`` of [0, 1)³, the centres first.

    Returns the (G, 3) points, their (G,) owners and (G, 3) int8 shifts k.
    """
    n = s.shape[0]
    shifts = [np.array(k) for k in np.ndindex(3, 3, 3)]
    shifts = [k - 1 for k in shifts if np.any(k != 1)]
    pts, owner, shift = [s], [np.arange(n)], [np.zeros((n, 3), np.int8)]
    for k in shifts:
        t = s + k
        keep = np.flatnonzero(np.all((t >= -margin) & (t < 1.0 + margin), axis=1))
        pts.append(t[keep])
        owner.append(keep)
        shift.append(np.broadcast_to(k.astype(np.int8), (keep.size, 3)))
    return np.concatenate(pts), np.concatenate(owner), np.concatenate(shift)


def _triangulate(X: np.ndarray, w: np.ndarray, weighted: bool) -> tuple[np.ndarray, np.ndarray]:
    """Tetrahedra (T, 4) of the regular triangulation and their neighbours (−1: none)."""
    from scipy.spatial import ConvexHull, Delaunay, QhullError

    try:
        if not weighted:
            tri = Delaunay(X)
            return tri.simplices, tri.neighbors
        hull = ConvexHull(np.c_[X, np.einsum("ij,ij->i", X, X) - w])
    except QhullError as err:
        line = str(err).strip().splitlines()[0] if str(err).strip() else "qhull failed"
        raise InputError(f"the tessellation failed in qhull: {line}") from err
    lower = hull.equations[:, 3] < 0
    ids = np.full(lower.size, -1)
    ids[lower] = np.arange(int(lower.sum()))
    nb = hull.neighbors[lower]
    return hull.simplices[lower], ids[nb]


def _power_centres(X: np.ndarray, w: np.ndarray, simplices: np.ndarray, neighbours: np.ndarray):
    """(T, 3) power centres p of the tetrahedra and their (T,) ρ² = |p − x_0|² − w_0.

    Cramer's rule for 2 q_k·(p − x_0) = |q_k|² − w_k + w_0, q_k = x_k − x_0. A flat
    tetrahedron (four cospherical points in a plane, from qhull's triangulation of a
    cospherical group) takes the centre of a neighbour: the sphere of the group.
    """
    x0 = X[simplices[:, 0]]
    q = X[simplices[:, 1:]] - x0[:, None, :]  # (T, 3, 3)
    b = np.einsum("tkd,tkd->tk", q, q) - w[simplices[:, 1:]] + w[simplices[:, :1]]
    c23, c31, c12 = (np.cross(q[:, a], q[:, c]) for a, c in ((1, 2), (2, 0), (0, 1)))
    det = np.einsum("td,td->t", q[:, 0], c23)
    scale = np.einsum("tkd,tkd->t", q, q) ** 1.5
    flat = np.abs(det) <= 1e-12 * scale
    num = b[:, 0, None] * c23 + b[:, 1, None] * c31 + b[:, 2, None] * c12
    rel = num / (2.0 * np.where(flat, 1.0, det))[:, None]
    p = x0 + rel
    for _ in range(8):
        if not flat.any():
            break
        idx = np.flatnonzero(flat)
        nb = neighbours[idx]
        ok = (nb >= 0) & ~flat[np.maximum(nb, 0)]
        has = ok.any(axis=1)
        src = nb[np.arange(idx.size), np.argmax(ok, axis=1)]
        p[idx[has]] = p[src[has]]
        flat[idx[has]] = False
    rel = p - x0
    rho2 = np.einsum("td,td->t", rel, rel) - w[simplices[:, 0]]
    return p, np.where(flat, np.inf, rho2)


def _complete(
    cell: Cell, h: float, p: np.ndarray, rho2: np.ndarray, margin: np.ndarray, w_max: float
) -> bool:
    """True if no point outside the ghost region can enter the power spheres ``p``, ρ².

    ``p`` and ρ² are in the scaled coordinates (x − centre)/h; a point q outside the
    region has |p − q| ≥ b (b the distance of p to the region's boundary), so
    |p − q|² − w_q ≥ b² − max w > ρ² keeps every sphere empty.
    """
    s = cell.fractional(p * h) + 0.5
    gap = np.minimum(s + margin, 1.0 + margin - s) * cell.widths / h
    b = gap.min(axis=1)
    return bool(np.all((b > 0) & (b * b - w_max > rho2)))


def _edge_rings(simp: np.ndarray, n: int, G: int) -> tuple[np.ndarray, ...]:
    """Delaunay edges with an end among the first n points, and the tetrahedra around each.

    Returns the (E,) ends lo < hi, and per incidence its edge id and tetrahedron.
    """
    T = simp.shape[0]
    a, b = simp[:, _EDGES[:, 0]].ravel(), simp[:, _EDGES[:, 1]].ravel()
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    keep = np.flatnonzero(lo < n)
    key = lo[keep].astype(np.int64) * G + hi[keep]
    uniq, edge = np.unique(key, return_inverse=True)
    tet = np.repeat(np.arange(T), 6)[keep]
    return uniq // G, uniq % G, edge.ravel(), tet


def plane_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(E, 3) unit vectors u, v with u × v = n, for unit normals n."""
    helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = np.cross(n, helper)
    u /= np.linalg.norm(u, axis=1)[:, None]
    return u, np.cross(n, u)


def _sum(edge: np.ndarray, values: np.ndarray, E: int) -> np.ndarray:
    """Per-edge sums of per-incidence values (1-D or (k, d) arrays)."""
    if values.ndim == 1:
        return np.bincount(edge, values, E)
    return np.stack([np.bincount(edge, values[:, c], E) for c in range(values.shape[1])], 1)


def _polygons(X: np.ndarray, p: np.ndarray, simp: np.ndarray, lo, hi, edge, tet) -> tuple:
    """Area, centroid, (E, 2, 2) in-plane second moments and the ordered vertices.

    The polygon of edge e has the power centres of its tetrahedra as vertices, in the
    order of the tetrahedra about n_e = (x_hi − x_lo)/|…| (the angles of their
    centroids: a power centre itself need not lie in its tetrahedron's wedge); a fan from their mean o gives signed areas
    a_k = ½ ((v_k − o) × (v_{k+1} − o))·n_e, the centroid Σ a_k (o + v_k + v_{k+1})/3 / A
    and ∫ρρᵀ dA = Σ a_k/12 (Σ r r ᵀ + (Σ r)(Σ r)ᵀ) over the corners r (about the centroid).
    """
    E = lo.size
    n = X[hi] - X[lo]
    n /= np.linalg.norm(n, axis=1)[:, None]
    u, v = plane_basis(n)
    rel = p[tet] - X[lo][edge]
    mid = X[simp[tet]].mean(axis=1) - X[lo][edge]  # inside the tetrahedron's wedge
    order = np.lexsort((np.arctan2(_dot(mid, v[edge]), _dot(mid, u[edge])), edge))
    edge, verts = edge[order], rel[order]
    count = np.bincount(edge, minlength=E)
    start = np.concatenate([[0], np.cumsum(count)])
    nxt = np.arange(edge.size) + 1
    nxt[start[1:] - 1] = start[:-1]
    o = _sum(edge, verts, E) / np.maximum(count, 1)[:, None]
    r1, r2 = verts - o[edge], verts[nxt] - o[edge]
    a = 0.5 * _dot(np.cross(r1, r2), n[edge])
    area = np.bincount(edge, a, E)
    with np.errstate(invalid="ignore", divide="ignore"):
        cen = o + _sum(edge, a[:, None] * (r1 + r2) / 3.0, E) / area[:, None]
    corners = [o[edge] - cen[edge], r1 + o[edge] - cen[edge], r2 + o[edge] - cen[edge]]
    uv = [np.stack([_dot(r, u[edge]), _dot(r, v[edge])], 1) for r in corners]
    total = uv[0] + uv[1] + uv[2]
    S = sum(x[:, :, None] * x[:, None, :] for x in uv) + total[:, :, None] * total[:, None, :]
    S2 = _sum(edge, (a[:, None, None] / 12.0 * S).reshape(-1, 4), E).reshape(E, 2, 2)
    return area, cen, S2, (u, v, n), verts, start


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("md,md->m", a, b)


def _principal(S2: np.ndarray, u: np.ndarray, v: np.ndarray) -> Section:
    """Principal I_1 ≥ I_2 and axes of the in-plane moments S = ∫ρρᵀ dA (closed form).

    With S's eigenpairs (λ_a ≥ λ_b; e_a, e_b) the bending tensor J P_t − S is
    λ_a e_b e_bᵀ + λ_b e_a e_aᵀ: I_1 = λ_a about e_1 = e_b, I_2 = λ_b about e_2 = e_a.
    """
    suu, suv, svv = S2[:, 0, 0], S2[:, 0, 1], S2[:, 1, 1]
    mean, rad = 0.5 * (suu + svv), np.hypot(0.5 * (suu - svv), suv)
    theta = 0.5 * np.arctan2(2.0 * suv, suu - svv)  # direction of e_a
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
    e_a, e_b = c * u + s * v, -s * u + c * v
    inertia = np.stack([mean + rad, mean - rad], axis=1)
    return Section(inertia, np.stack([e_b, e_a], axis=1))


def _triangulation(cell: Cell, s: np.ndarray, w: np.ndarray, weighted: bool):
    """Ghosts and a regular triangulation whose stars of the n centres are complete.

    Returns the scaled points X = (x − centre)/h, owners, shifts, tetrahedra and power
    centres, h = (V/n)^(1/3). InputError if a whole cell of ghosts is not enough.
    """
    n = s.shape[0]
    h = (cell.volume / n) ** (1.0 / 3.0)
    ws = w / (h * h)
    delta = 2.5 * h + float(np.sqrt(w.max(initial=0.0)))
    while True:
        margin = np.minimum(delta / cell.widths, 1.0)
        t, owner, shift = _ghosts(s, margin)
        X = ((t - 0.5) @ cell.matrix.T) / h
        wg = ws[owner]
        simp, nb = _triangulate(X, wg, weighted)
        p, rho2 = _power_centres(X, wg, simp, nb)
        star = np.flatnonzero(np.any(simp < n, axis=1))
        full = bool(np.all(nb[star] >= 0)) and _complete(
            cell, h, p[star], rho2[star], margin, float(ws.max(initial=0.0))
        )
        if full:
            return X, owner, shift, simp, p, h
        if np.all(margin >= 1.0):
            raise InputError(
                f"packing too small for a periodic tessellation: {n} particles in cell "
                f"{cell.describe()} (a cell's neighbours reach beyond one image of the cell); "
                "use more particles"
            )
        delta *= 1.6


def _missing(simp: np.ndarray, n: int, weighted: bool) -> None:
    """InputError if a centre has no cell (Laguerre: swallowed by its neighbours)."""
    seen = np.zeros(n, bool)
    seen[simp[simp < n]] = True
    if seen.all():
        return
    k = int(np.argmin(seen))
    why = (
        "its sphere is swallowed by its neighbours' weights (a small sphere among big ones)"
        if weighted
        else "coincident centres"
    )
    raise InputError(
        f"particle {k} has an empty {'Laguerre' if weighted else 'Voronoi'} cell: {why}"
        f" ({int((~seen).sum())} particle(s) without a cell)"
    )


def half_facets(positions: np.ndarray, cell: Cell, weights: np.ndarray | None = None) -> Facets:
    """Every facet of the periodic tessellation, once from each of its two cells.

    Parameters
    ----------
    positions : (n, 3) centres wrapped into ``cell``
    cell : the periodic :class:`~micromacro.core.cell.Cell` (any kind)
    weights : (n,) power weights w (R² for Laguerre) or None (Voronoi)

    Returns
    -------
    Facets
        2m views i → (j, k), each facet (i, j, k) also as (j, i, −k) with the same
        area; zero-area duals of cospherical splits dropped (:data:`ZERO_AREA`).
    """
    x = np.asarray(positions, dtype=np.float64)
    frame = ReducedFrame.of(cell, x)
    if frame is not None:  # a skewed basis: tessellate in the reduced cell
        half = half_facets(frame.positions, frame.cell, weights)
        return replace(half, shift=frame.shifts(half.i, half.j, half.shift))
    n, weighted = x.shape[0], weights is not None
    w = np.zeros(n) if weights is None else np.asarray(weights, dtype=np.float64)
    s = cell.fractional(x)
    X, owner, shift, simp, p, h = _triangulation(cell, s, w, weighted)
    _missing(simp, n, weighted)
    lo, hi, edge, tet = _edge_rings(simp, n, X.shape[0])
    area, cen, S2, (u, v, nrm), verts, start = _polygons(X, p, simp, lo, hi, edge, tet)
    section = _principal(S2 * h**4, u, v)
    both = np.flatnonzero(hi < n)
    d = X[hi[both]] - X[lo[both]]
    counts = np.diff(start)
    base = np.repeat(start[:-1], counts)
    rev = base + np.repeat(counts, counts) - 1 - (np.arange(verts.shape[0]) - base)
    in_both = np.repeat(hi < n, counts)
    v_twin = verts[rev[in_both]] - np.repeat(d, counts[both], axis=0)
    offsets = np.concatenate([[0], np.cumsum(np.r_[counts, counts[both]])]).astype(np.int64)
    f = Facets(
        i=np.r_[lo, hi[both]].astype(np.int64),
        j=np.r_[owner[hi], lo[both]].astype(np.int64),
        shift=np.r_[shift[hi], -shift[lo[both]]].astype(np.int8),
        area=np.r_[area, area[both]] * h * h,
        arm=np.r_[cen, cen[both] - d] * h,
        section=Section(
            np.r_[section.inertia, section.inertia[both]],
            np.r_[section.axes, section.axes[both]],
        ),
        vertices=np.r_[verts, v_twin] * h,
        offsets=offsets,
    )
    return f.take(f.area > ZERO_AREA * f.area.mean()) if f.count else f


def check_min_area(min_area: object) -> float:
    """``min_area`` (the facets kept have A ≥ min_area × the mean area): a number in [0, 1).

    One-line InputError otherwise; the value as a float.
    """
    try:
        value = float(min_area)  # type: ignore[arg-type]
    except (TypeError, ValueError) as err:
        raise InputError(f"min_area must be a number in [0, 1), got {min_area!r}") from err
    if isinstance(min_area, bool) or not (np.isfinite(value) and 0.0 <= value < 1.0):
        raise InputError(f"min_area must be in [0, 1) (relative to the mean), got {min_area}")
    return value


def facets(
    positions: np.ndarray,
    cell: Cell,
    weights: np.ndarray | None = None,
    *,
    min_area: float = 0.0,
) -> Facets:
    """One view i → (j, k) with i < j of every facet of the periodic tessellation.

    ``min_area`` (relative to the mean facet area) drops the facets below it. In a small
    cell a particle's cell may meet two images of one neighbour (two links of the pair)
    or its own image (i = j: the view whose shift k has a positive first nonzero
    component), as the cutoff network's links do (:func:`micromacro.links`).
    """
    min_area = check_min_area(min_area)
    half = half_facets(positions, cell, weights)
    own = positive_shifts(half.shift)
    f = half.take((half.i < half.j) | ((half.i == half.j) & own))
    key = f.i * (int(f.j.max(initial=0)) + 1) + f.j
    f = f.take(np.argsort(key, kind="stable"))
    if min_area > 0 and f.count:
        f = f.take(f.area >= min_area * f.area.mean())
    return f


def tessellation_report(net) -> dict[str, float | int]:
    """Quality of a facet network (a :class:`~micromacro.core.network.LinkNetwork` of
    ``network="voronoi"`` or ``"laguerre"``), JSON-ready.

    Parameters
    ----------
    net : the link network; its ``contact`` holds the centroid arms c − x_i

    Returns
    -------
    dict
        ``facets_per_cell_mean``, ``_min``, ``_max``: facets of each particle's cell (its
        links); ``area_mean``, ``area_std``, ``area_min_rel``, ``area_max_rel``: the facet
        areas A and their extremes over the mean; ``eccentricity_mean``, ``_max``:
        |c − (x_i + d/2)|/L, the distance of the facet centroid from the midpoint of the
        centre line over the link length (0 for the midpoint: FCC/BCC Voronoi);
        ``geometry_ratio``: Σ A L / 3V (1 for a tessellation).
    """
    if net.contact is None:
        raise InputError("the quality report is of a tessellation network (voronoi, laguerre)")
    deg = net.degree
    area = np.asarray(net.area, float)
    mean = float(area.mean()) if area.size else float("nan")
    ecc = np.linalg.norm(net.contact - 0.5 * net.d, axis=1) / net.length
    return {
        "facets_per_cell_mean": float(deg.mean()),
        "facets_per_cell_min": int(deg.min()),
        "facets_per_cell_max": int(deg.max()),
        "area_mean": mean,
        "area_std": float(area.std()),
        "area_min_rel": float(area.min()) / mean,
        "area_max_rel": float(area.max()) / mean,
        "eccentricity_mean": float(ecc.mean()),
        "eccentricity_max": float(ecc.max()),
        "geometry_ratio": float(net.geometry_ratio),
    }


def report_text(report: dict) -> str:
    """One line of the quality report (what ``homogenize --network`` prints)."""
    r = report
    return (
        f"  tessellation: facets per cell {r['facets_per_cell_mean']:.3f} "
        f"(min {r['facets_per_cell_min']}, max {r['facets_per_cell_max']}); facet area mean "
        f"{r['area_mean']:.5g}, std/mean {r['area_std'] / r['area_mean']:.3f}, min/mean "
        f"{r['area_min_rel']:.3g}, max/mean {r['area_max_rel']:.3g}; eccentricity "
        f"|c - mid|/L mean {r['eccentricity_mean']:.3g}, max {r['eccentricity_max']:.3g}"
    )
