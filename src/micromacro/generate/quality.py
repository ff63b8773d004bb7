"""Quality report of a periodic packing: density, contacts, links, isotropy, crystallinity.

Everything the user needs to see that a packing is dense, jammed, amorphous and
isotropic (issue 3, point 3):

* the cell (``cell``: C for a cube, H otherwise, and ``cell_kind``) and the packing
  fraction Σ(4/3)πR_i³/V (4πNR³/(3C³) for equal spheres in a cube, the paper's Fig. 2);
* contacts: pairs with gap L − R_i − R_j < ``gap_tol``·(R_i + R_j)/2 (= ``gap_tol``·R for
  equal spheres; overlapping pairs included); mean
  contact coordination with and without rattlers (particles left with fewer than 4
  contacts, removed iteratively) and the rattler fraction; an isostatic jammed packing
  has z ≈ 6 among non-rattlers;
* links per particle m/N within L ≤ f·(R_i + R_j) for each f = R_int/R (eq. 1, 2·R_int
  for equal spheres; every image in a cell narrower than 4·f·R_max, as for the links);
* largest overlap (units of R; of (R_i + R_j)/2 for unequal spheres);
* eigenvalues of the contact fabric tensor ⟨n⊗n⟩ (all 1/3 for an isotropic packing);
* periodicity: contacts across each face of the cell against across inner planes
  (:func:`micromacro.core.periodicity.periodicity_report`; a sample with walls read as
  periodic has few across its faces);
* crystallinity: global Steinhardt Q6 over all neighbour bonds (≈ 0.575 for FCC, → 0
  for amorphous packings, ~1/√bonds noise) and the share of crystal-like particles
  (ten Wolde, Ruiz-Montero & Frenkel 1996): neighbours within ``q6_cutoff``·2R are
  "connected" when their normalised q6 vectors have dot product > 0.7; a particle with
  ≥ 7 connections is crystal-like (neighbours within ``q6_cutoff``·(R_i + R_j) for
  unequal spheres).

Polydisperse packings (unequal radii) add ``psd`` (from ``meta``), ``grading``
(:func:`micromacro.generate.psd.grading_report`: number- and volume-mean radius, size
ratio, requested and realised d10/d50/d90 by volume and their Kolmogorov–Smirnov
distance) and ``size_classes``: the particles split into ``SIZE_CLASSES`` classes of
about equal solid volume (by radius), each with its radius range, count, rattler
fraction and coordination with and without rattlers. Reports of equal spheres are
unchanged.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from micromacro.core.neighbours import periodic_pairs
from micromacro.core.network import TIE_TOL
from micromacro.core.packing import Packing
from micromacro.core.periodicity import CONTACT_GAP, periodicity_report
from micromacro.errors import InputError
from micromacro.generate.psd import grading_report

__all__ = ["quality_report", "contacts", "rattlers", "bond_order", "GAP_TOL", "AMORPHOUS_Q6"]

#: default contact gap tolerance, in units of R ((R_i + R_j)/2 for unequal spheres); the
#: contacts that :func:`micromacro.links` also checks for periodicity
GAP_TOL = CONTACT_GAP
#: classes of about equal solid volume in the per-size report of polydisperse packings
SIZE_CLASSES = 4
#: global Q6 below this counts as amorphous for N ≳ 1000 (FCC 0.575; jammed N = 2000 ≈ 0.03,
#: finite-size noise ~ 1/√bonds); a random-orientation polycrystal also passes it, hence
#: the local crystal-like fraction
AMORPHOUS_Q6 = 0.1

try:  # SciPy >= 1.15
    from scipy.special import sph_harm_y as _sph_harm_y

    def _ylm(l: int, m: int, theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
        return _sph_harm_y(l, m, theta, phi)
except ImportError:  # pragma: no cover - older SciPy
    from scipy.special import sph_harm as _sph_harm

    def _ylm(l: int, m: int, theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
        return _sph_harm(m, l, phi, theta)


def _pairs(packing: Packing, cutoff: float, self_images: bool = False):
    """Pairs (i, j, branch vector d = x_j + kC − x_i) with |d| < cutoff, all images
    (:func:`micromacro.core.neighbours.periodic_pairs`, which includes |d| = cutoff)."""
    x = np.asarray(packing.positions, dtype=np.float64)
    found = periodic_pairs(x, packing.cell, cutoff, self_images=self_images)
    d = found.d
    inside = np.einsum("pc,pc->p", d, d) < cutoff * cutoff
    return found.i[inside], found.j[inside], d[inside]


def _scaled_pairs(packing: Packing, factor: float):
    """Pairs (i, j, d) with L < factor·(R_i + R_j), every image (unequal spheres)."""
    r = np.asarray(packing.radii)
    i, j, d = _pairs(packing, factor * 2.0 * float(r.max()))
    keep = np.einsum("pc,pc->p", d, d) < (factor * (r[i] + r[j])) ** 2
    return i[keep], j[keep], d[keep]


def contacts(packing: Packing, gap_tol: float = GAP_TOL):
    """Contacts (i, j, d): pairs with L < R_i + R_j + gap_tol·(R_i + R_j)/2, i.e. with
    R_i + R_j − L > −gap_tol·(R_i + R_j)/2 (L < 2R + gap_tol·R for equal spheres; every
    periodic image)."""
    if not packing.equal_radii:
        return _scaled_pairs(packing, 1.0 + 0.5 * gap_tol)
    R = packing.radius
    return _pairs(packing, 2.0 * R + gap_tol * R)


def rattlers(n: int, i: np.ndarray, j: np.ndarray, min_contacts: int = 4) -> np.ndarray:
    """(n,) bool: particles with fewer than ``min_contacts`` contacts once the other
    rattlers are removed (iterative pruning; d + 1 = 4 contacts are needed for a
    frictionless sphere to be stable in 3D)."""
    alive = np.ones(n, dtype=bool)
    keep = np.ones(i.shape[0], dtype=bool)
    while True:
        deg = np.bincount(i[keep], minlength=n) + np.bincount(j[keep], minlength=n)
        new = alive & (deg < min_contacts)
        if not new.any():
            return ~alive
        alive &= ~new
        keep &= alive[i] & alive[j]


def bond_order(
    packing: Packing, cutoff: float = 1.2, threshold: float = 0.7, min_connections: int = 7
) -> dict:
    """Global Q6 and share of crystal-like particles (ten Wolde et al. 1996).

    Bonds join centres closer than ``cutoff``·2R (first shell). Returns global Q6,
    mean local q6, the crystal-like fraction and the bond count.
    """
    n = packing.n
    if packing.equal_radii:
        i, j, d = _pairs(packing, cutoff * 2.0 * packing.radius)
    else:
        i, j, d = _scaled_pairs(packing, cutoff)
    if i.size == 0:
        return {"Q6_global": None, "q6_local_mean": None, "crystal_fraction": None, "bonds": 0}
    r = np.linalg.norm(d, axis=1)
    theta = np.arccos(np.clip(d[:, 2] / r, -1.0, 1.0))
    phi = np.arctan2(d[:, 1], d[:, 0])
    # m = 0..6; Y_{6,-m} = (-1)^m conj(Y_{6m}) and the bond j→i has Y(−d) = (−1)^6 Y(d) = Y(d)
    y = np.stack([_ylm(6, m, theta, phi) for m in range(7)], axis=1)  # (bonds, 7)
    w = np.array([1.0] + [2.0] * 6)  # weights folding the negative m
    total = y.sum(axis=0) / i.size
    Q6 = math.sqrt(4.0 * math.pi / 13.0 * float(np.sum(w * np.abs(total) ** 2)))
    nb = np.bincount(i, minlength=n) + np.bincount(j, minlength=n)
    q = np.zeros((n, 7), dtype=np.complex128)
    for m in range(7):
        q[:, m] = (
            np.bincount(i, weights=y[:, m].real, minlength=n)
            + np.bincount(j, weights=y[:, m].real, minlength=n)
            + 1j
            * (
                np.bincount(i, weights=y[:, m].imag, minlength=n)
                + np.bincount(j, weights=y[:, m].imag, minlength=n)
            )
        )
    has = nb > 0
    q[has] /= nb[has, None]
    norm2 = np.sum(w * np.abs(q) ** 2, axis=1)
    q6_local = np.sqrt(4.0 * math.pi / 13.0 * norm2)
    qn = np.zeros_like(q)
    qn[has] = q[has] / np.sqrt(norm2[has])[:, None]
    dot = np.sum(w * (qn[i] * np.conj(qn[j])).real, axis=1)
    conn = dot > threshold
    nconn = np.bincount(i[conn], minlength=n) + np.bincount(j[conn], minlength=n)
    return {
        "Q6_global": Q6,
        "q6_local_mean": float(q6_local[has].mean()),
        "crystal_fraction": float(np.mean(nconn >= min_connections)),
        "bonds": int(i.size),
        "cutoff_2R": cutoff,
        "dot_threshold": threshold,
        "min_connections": min_connections,
    }


def _links_per_particle(packing: Packing, rint_ratio: float):
    """m/N with L ≤ f·(R_i + R_j) (2·R_int for equal spheres), counted without storing
    links for equal spheres in a diagonal cell; in a cell narrower than 4·f·R_max with
    every image within reach (as :func:`micromacro.links`)."""
    f = rint_ratio * (1.0 + TIE_TOL)  # as links() decides ties
    reach = 2.0 * f * float(np.max(np.asarray(packing.radii)))
    narrow = not reach < 0.5 * packing.cell.min_width
    if narrow or not packing.equal_radii or not packing.cell.diagonal:
        r = np.asarray(packing.radii)
        i, j, d = _pairs(packing, reach * (1.0 + 1e-12), self_images=True)
        keep = np.einsum("pc,pc->p", d, d) <= (f * (r[i] + r[j])) ** 2
        return int(keep.sum()) / packing.n
    L = np.diag(packing.cell.matrix)
    tree = cKDTree(packing.positions, boxsize=L if packing.cell.kind != "cube" else float(L[0]))
    pairs = (int(tree.count_neighbors(tree, reach)) - packing.n) // 2
    return pairs / packing.n


def _size_class(r: np.ndarray, classes: int) -> np.ndarray:
    """(n,) class index: equal radii share a class; class k holds the radii whose
    cumulative solid volume (up to the middle of their own) lies in [k, k+1)/classes."""
    values, inverse = np.unique(r, return_inverse=True)
    vol = np.bincount(inverse, weights=r**3)
    mid = (np.cumsum(vol) - 0.5 * vol) / vol.sum()
    return np.minimum((mid * classes).astype(np.int64), classes - 1)[inverse]


def class_labels(count: int) -> list[str]:
    """Names of ``count`` size classes, smallest first: ``small``, ``large`` for two,
    ``small``, ``medium``, ``large`` for three, ``smallest`` … ``largest`` for four."""
    names = {
        1: ["all"],
        2: ["small", "large"],
        3: ["small", "medium", "large"],
        4: ["smallest", "small", "large", "largest"],
    }
    return names.get(count, [f"{k + 1} of {count}" for k in range(count)])


def size_classes(
    packing: Packing, i: np.ndarray, j: np.ndarray, ratt: np.ndarray, classes: int = SIZE_CLASSES
) -> list[dict]:
    """Rattlers and coordination per size class (classes of about equal solid volume).

    ``i, j``: the contacts, ``ratt``: the rattlers (:func:`rattlers`). For each non-empty
    class, smallest first: its index among them (``class``, from 0), a ``label``
    (:func:`class_labels`: ``small``/``large`` for a bidisperse packing, whose two sizes
    fall into two of the volume classes), radius range, particle count, share of the
    solid volume, rattler fraction, mean contacts per particle (all) and per non-rattler
    (contacts between non-rattlers).
    """
    r = np.asarray(packing.radii)
    n = packing.n
    cls = _size_class(r, classes)
    deg = np.bincount(i, minlength=n) + np.bincount(j, minlength=n)
    keep = ~ratt[i] & ~ratt[j]
    deg_nr = np.bincount(i[keep], minlength=n) + np.bincount(j[keep], minlength=n)
    present = [k for k in range(classes) if np.any(cls == k)]
    names = class_labels(len(present))
    out = []
    for index, k in enumerate(present):
        member = cls == k
        alive = member & ~ratt
        out.append(
            {
                "class": index,
                "label": names[index],
                "radius_min": float(r[member].min()),
                "radius_max": float(r[member].max()),
                "n": int(member.sum()),
                "volume_fraction": float(np.sum(r[member] ** 3) / np.sum(r**3)),
                "rattler_fraction": float(ratt[member].mean()),
                "coordination_all": float(deg[member].mean()),
                "coordination_nonrattlers": float(deg_nr[alive].mean()) if alive.any() else None,
            }
        )
    return out


def _pair_sums(packing: Packing, i: np.ndarray, j: np.ndarray) -> np.ndarray | float:
    """R_i + R_j of the pairs (2R for equal spheres)."""
    if packing.equal_radii:
        return 2.0 * packing.radius
    r = np.asarray(packing.radii)
    return r[i] + r[j]


def _overlap(packing: Packing, i: np.ndarray, j: np.ndarray, L: np.ndarray) -> float:
    """Largest overlap of the contacts, in units of R ((R_i + R_j)/2 for unequal spheres)."""
    if not L.size:
        return 0.0
    s = _pair_sums(packing, i, j)
    return float(max(0.0, np.max((s - L) / (0.5 * s))))


def _polydisperse(packing: Packing, i: np.ndarray, j: np.ndarray, ratt: np.ndarray) -> dict:
    """What the report adds for unequal spheres: psd, grading, size classes."""
    psd = packing.meta.get("psd")
    radius = float(packing.meta.get("psd_radius", packing.radius))
    return {
        "psd": psd,
        "grading": grading_report(psd, packing.radii, radius),
        "size_classes": size_classes(packing, i, j, ratt),
    }


def _checked_arguments(packing: object, gap_tol: object) -> float:
    """The report's ``gap_tol`` as a float; InputError for it or a non-Packing."""
    from micromacro.core.checks import as_number

    if not isinstance(packing, Packing):
        raise InputError(f"quality_report needs a Packing, got {type(packing).__name__}")
    tol = as_number(gap_tol, "gap_tol")
    if not (math.isfinite(tol) and tol >= 0):  # -1 reported 0 contacts
        raise InputError(f"gap_tol must be a finite number >= 0, got {gap_tol!r}")
    return tol


def quality_report(
    packing: Packing,
    gap_tol: float = GAP_TOL,
    rint_ratios: tuple[float, ...] = (1.05, 1.3, 1.6, 5.0),
    q6_cutoff: float = 1.2,
) -> dict:
    """JSON-ready quality report of ``packing`` (see the module docstring).

    Parameters
    ----------
    packing : Packing
        The packing (equal or unequal spheres).
    gap_tol : float, optional
        Contact gap tolerance in units of R ((R_i + R_j)/2 for unequal spheres).
    rint_ratios : tuple of float, optional
        R_int/R values (f) for the link counts (eq. 1).
    q6_cutoff : float, optional
        Bond cutoff for Q6 in units of 2R (R_i + R_j).

    Returns
    -------
    dict
        ``n``, ``cell``, ``cell_kind``, ``radius``, ``packing_fraction``; ``contacts``,
        ``coordination_all``, ``coordination_nonrattlers``, ``rattler_fraction``,
        ``isostatic_nonrattlers``; ``links_per_particle`` (m/N for each f);
        ``max_overlap_R``; ``fabric_eigenvalues``; ``crystallinity`` (``Q6_global``,
        ``crystal_fraction``, ...); ``periodicity`` (``faces``, ``inner``,
        ``looks_periodic``); ``meta``; and for unequal spheres ``psd``, ``grading``,
        ``size_classes``.

    See Also
    --------
    micromacro.pack : makes packings.
    contacts, rattlers, bond_order : the parts of the report.

    References
    ----------
    P. R. ten Wolde, M. J. Ruiz-Montero and D. Frenkel, "Numerical calculation of the
    rate of crystal nucleation in a Lennard-Jones system at moderate undercooling",
    J. Chem. Phys. 104, 9932 (1996): the crystal-like particles.

    Examples
    --------
    >>> import micromacro as mm
    >>> report = mm.quality_report(mm.pack(50, seed=0))
    >>> round(report["packing_fraction"], 4), report["contacts"], report["rattler_fraction"]
    (0.6338, 143, 0.04)
    >>> report["links_per_particle"]
    {'1.05': 3.98, '1.3': 5.84, '1.6': 8.34, '5': 316.0}
    >>> round(report["crystallinity"]["Q6_global"], 3), report["crystallinity"]["crystal_fraction"]
    (0.118, 0.0)
    """
    gap_tol = _checked_arguments(packing, gap_tol)
    n, R = packing.n, packing.radius
    i, j, d = contacts(packing, gap_tol)
    L = np.linalg.norm(d, axis=1)
    nc = int(i.size)
    ratt = rattlers(n, i, j)
    keep = ~ratt[i] & ~ratt[j]
    n_nr = int(n - ratt.sum())
    z_all = 2.0 * nc / n
    z_nr = 2.0 * int(keep.sum()) / n_nr if n_nr else None  # every sphere a rattler
    if nc:
        nrm = d / L[:, None]
        fabric = nrm.T @ nrm / nc
        eig = np.linalg.eigvalsh(fabric).tolist()
    else:
        eig = [None, None, None]
    report = {
        "n": n,
        "cell": packing.cell.to_json(),
        "cell_kind": packing.cell.kind,
        "radius": R,
        "packing_fraction": packing.packing_fraction,
        "gap_tol_R": gap_tol,
        "contacts": nc,
        "coordination_all": z_all,
        "coordination_nonrattlers": z_nr,
        "rattler_fraction": float(ratt.mean()),
        # isostatic count of a periodic jammed packing: N_c = 3(N' − 1) + 1 (Goodrich et al. 2012)
        "isostatic_nonrattlers": 2.0 * (3.0 * (n_nr - 1) + 1.0) / n_nr if n_nr else None,
        "links_per_particle": {f"{r:g}": _links_per_particle(packing, r) for r in rint_ratios},
        "max_overlap_R": _overlap(packing, i, j, L),
        "fabric_eigenvalues": eig,
        "crystallinity": bond_order(packing, cutoff=q6_cutoff),
        "periodicity": periodicity_report(
            packing, i, d, overlap=1.0 - L / _pair_sums(packing, i, j)
        ),
    }
    if not packing.equal_radii:
        report |= _polydisperse(packing, i, j, ratt)
    report["meta"] = {
        k: v
        for k, v in packing.meta.items()
        if isinstance(v, (str, int, float, bool, type(None), dict))
    }
    return report
