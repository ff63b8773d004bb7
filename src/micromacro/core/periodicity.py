r"""Does a packing look periodic? Links across the cell's faces against links inside it.

In a periodic packing a face of the cell is a plane like any other: as many links cross
it as cross a parallel plane inside the cell. A sample with walls (or a box cut out of a
larger packing) read as periodic has a gap at its faces, and few links cross them; its
D_e is then that of a layered medium, far softer than the sample (the spheres of
``pack(4000, seed=3)`` at least a radius inside its faces, at R_int/R = 1.6: E/k_N = 0.57
against 2.01 for the whole periodic packing), yet nothing else fails. For cell vector a,
with fractional coordinates s = H⁻¹x ∈ [0, 1)³ and a link i → j + Hk of branch vector d
(s_j + k = s_i + H⁻¹d),

.. math::

    n(q) = \sum_\text{links} \lfloor h - q \rfloor - \lfloor l - q \rfloor, \quad
    l, h = \min, \max(s_{i,a},\, s_{j,a} + k_a), \qquad
    n_\text{face} = n(0), \quad
    n_\text{inner} = \tfrac13 \textstyle\sum_{q \in \{1/4, 1/2, 3/4\}} n(q),

(the crossings of the planes s_a = q + m, m integer: a link as long as a quarter of the
cell may cross q beyond s = 1, and a plane at q = 0 is the face),

and the packing is flagged along a when |n_face − n_inner| exceeds both
:data:`FACE_SIGMAS` · σ_a and :data:`FACE_RELATIVE` · n_inner (counts of a few links
are not judged: n_inner < :data:`MIN_LINKS`). σ_a² is the mean over the inner planes of
Σ_p c_p², c_p the crossings of particle p's links: √n_inner for short links, more when
each particle has many (with σ = √n_inner, ``pack(1000, psd="uniform:0.3")`` at
R_int/R = 2.5 was flagged in 5 of 24 translations, x 3675 against 4027). In periodic
packings (N = 300–4000; equal, ``uniform:0.3``, ``fuller:0.5,2``, fraction mode, relaxed
random; 16 translations each, R_int/R = 1–2.5: 1488 axes) (n_face − n_inner)/σ had a
standard deviation of 0.45 (links), 0.57 (contacts), 0.59 (deep overlaps) and stayed
within ±1.8. Fewer links across the faces: walls, a cut, or a
cell larger than the packing's (1 % larger: E −5 % at R_int/R = 1.6); more: a cell smaller
than the packing's, spheres overlapping across the faces (2 % smaller: E +16 %).

A cell 1 % off moves few of the links of a long cutoff across the faces (R_int/R = 1.6:
not flagged, E −5 % or +6 %), but every *contact* of a jammed packing (a cell 0.2 % larger
or smaller, E ∓1 %, is flagged at N = 300–2000): :func:`_warn_if_not_periodic`
applies the same test to the links that are contacts (gap below :data:`CONTACT_GAP`,
the quality report's) when they are not all of them, and flags faces that pairs overlapping
by more than :data:`DEEP_OVERLAP` cross when few cross the planes inside (a cell smaller
than the packing's: spheres that touched across a face now overlap by the difference).
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np

from micromacro.core.cell import ReducedFrame
from micromacro.core.packing import Packing

__all__ = [
    "CONTACT_GAP",
    "DEEP_OVERLAP",
    "FACE_RELATIVE",
    "FACE_SIGMAS",
    "MIN_LINKS",
    "face_crossings",
    "non_periodic_axes",
    "periodicity_report",
]

#: the inner planes s_a = q whose crossings are compared with the face's
PLANES = (0.25, 0.5, 0.75)
#: a face whose count differs from the inner planes' by more than this many √n_inner ...
FACE_SIGMAS = 5.0
#: ... and by more than this share of n_inner is flagged
FACE_RELATIVE = 0.05
#: ... and n_inner is at least this
MIN_LINKS = 20
#: links with L < (1 + CONTACT_GAP/2)(R_i + R_j) are contacts (``gap_tol`` of the quality
#: report, :mod:`micromacro.generate.quality`)
CONTACT_GAP = 1e-4
#: pairs with L < (1 − DEEP_OVERLAP)(R_i + R_j) overlap deeply (a jammed packing has none)
DEEP_OVERLAP = 1e-3
#: networks of more links are judged on every k-th (a 10⁶-sphere cell at R_int/R = 1.6 has
#: 4·10⁶; the test's cost is then that of 5·10⁵, its threshold a little wider)
MAX_LINKS = 500_000


def _reduced(packing: Packing) -> Packing:
    """The packing in its reduced cell (:class:`~micromacro.core.cell.ReducedFrame`): the
    faces compared are those of the lattice's least sheared cell, where the links of a
    skewed basis (widths far below a diameter) are shorter than the cell and can be judged."""
    frame = ReducedFrame.of(packing.cell, packing.positions)
    if frame is None:
        return packing
    return replace(packing, positions=frame.positions, cell=frame.cell)


def face_crossings(packing: Packing, i: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Links across each face of the cell and, on average, across three inner planes.

    Parameters
    ----------
    packing : Packing
        The packing the links belong to (positions wrapped into its cell).
    i : (m,) int array
        The first particle of each link.
    d : (m, 3) array
        Branch vectors x_j + H k − x_i (shorter than the cell: the link i → j + Hk
        spans s_i to s_i + H⁻¹d in fractional coordinates).

    Returns
    -------
    (3, 2) ndarray
        Per cell vector a, b, c: n_face and n_inner (the module's formula), of the
        reduced cell for a skewed one (:meth:`~micromacro.core.cell.Cell.reduced`).

    Examples
    --------
    >>> import micromacro as mm
    >>> from micromacro.core.periodicity import face_crossings
    >>> p = mm.read_packing("examples/random500.txt")
    >>> net = mm.links(p, rint_ratio=1.0)
    >>> face_crossings(p, net.i, net.d).round(1).tolist()
    [[95.0, 104.7], [97.0, 98.0], [103.0, 98.3]]
    """
    return _crossings(_reduced(packing), i, d)[0]


def _crossings(packing: Packing, i: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`face_crossings` and, per cell vector, the spread σ of a plane's count.

    σ² is the mean over the inner planes of Σ_p c_p², c_p the crossings of the links of
    particle p (as ``i``): the variance of a sum of independent per-particle counts. It is
    the count itself for short links (c_p = 0 or 1) and grows with the links per particle
    (R_int/R = 2.5, polydisperse: σ ≈ 2√n), whose counts move together with the density
    near the plane. Since Σ c_p² ≥ Σ c_p, σ ≥ √n_inner: σ is computed only where the face's
    count is more than :data:`FACE_SIGMAS` · max(√n_inner, 1) off (elsewhere √n_inner is
    returned, and no test can flag the axis).
    """
    S, DS = packing.cell.fractional(packing.positions)[i], packing.cell.fractional(d)
    out, spread = np.zeros((3, 2)), np.zeros(3)
    for ax in range(3):
        s, ds = np.ascontiguousarray(S[:, ax]), np.ascontiguousarray(DS[:, ax])
        lo, hi = s + np.minimum(ds, 0.0), s + np.maximum(ds, 0.0)
        k_lo, k_hi = np.floor(lo), np.floor(hi)
        lo -= k_lo  # the fractional parts, in [0, 1)
        hi -= k_hi
        # crossings of the planes q + m, m integer (a long link may cross q beyond s = 1):
        # ⌊h − q⌋ − ⌊l − q⌋ = ⌊h⌋ − ⌊l⌋ − [frac h < q] + [frac l < q] for 0 ≤ q < 1
        face = k_hi.sum() - k_lo.sum()
        inner = [face - np.count_nonzero(hi < q) + np.count_nonzero(lo < q) for q in PLANES]
        out[ax] = face, np.mean(inner)
        spread[ax] = np.sqrt(out[ax, 1])
        if abs(face - out[ax, 1]) > FACE_SIGMAS * max(spread[ax], 1.0):
            per_particle = [
                np.sum(np.bincount(i, weights=k_hi - k_lo - (hi < q) + (lo < q)) ** 2)
                for q in PLANES
            ]
            spread[ax] = np.sqrt(np.mean(per_particle))
    return out, spread


def non_periodic_axes(packing: Packing, i: np.ndarray, d: np.ndarray, what: str = "links") -> str:
    """A warning text naming the cell vectors whose faces too few links cross, or "".

    Links as long as a cell width (narrow cells) are not judged.

    Parameters
    ----------
    packing : Packing
        The packing.
    i, d : ndarray
        Its links (:func:`face_crossings`).
    what : str, optional
        What the pairs are, for the text ("links", "contacts").

    Returns
    -------
    str
        Empty when the packing looks periodic along a, b and c, or is not judged.

    Examples
    --------
    >>> import micromacro as mm
    >>> from micromacro.core.periodicity import non_periodic_axes
    >>> p = mm.read_packing("examples/random500.txt")
    >>> net = mm.links(p, rint_ratio=1.6)
    >>> non_periodic_axes(p, net.i, net.d)
    ''
    """
    fewer, more = _flagged(_reduced(packing), i, d)
    texts = []
    if fewer:
        texts.append(
            f"fewer {what} cross the cell's faces than planes inside it ({'; '.join(fewer)}): "
            "a sample with walls, a box cut from a larger packing, or a cell larger than the "
            "packing's, read as a periodic cell, has a gap at its faces and the D_e of a "
            "softer, layered medium"
        )
    if more:
        texts.append(
            f"more {what} cross the cell's faces than planes inside it ({'; '.join(more)}): "
            "a cell smaller than the packing's makes spheres overlap across the faces and "
            "D_e stiffer"
        )
    if not texts:
        return ""
    return (
        "the packing does not look periodic: "
        + "; and ".join(texts)
        + f" ({what} across the faces against inside, per axis); use a periodic packing and "
        "its own cell"
    )


def periodicity_report(
    packing: Packing, i: np.ndarray, d: np.ndarray, overlap: np.ndarray | None = None
) -> dict:
    """The face test as a JSON-ready record: counts per cell vector and the verdict.

    Parameters
    ----------
    packing : Packing
        The packing.
    i, d : ndarray
        Its links or contacts (:func:`face_crossings`).
    overlap : ndarray, optional
        1 − L/(R_i + R_j) per pair: pairs overlapping by more than :data:`DEEP_OVERLAP`
        across the faces, and few inside, also make the verdict False (a cell smaller
        than the packing's).

    Returns
    -------
    dict
        ``faces`` and ``inner`` (per cell vector a, b, c), ``looks_periodic`` (None when
        no axis has :data:`MIN_LINKS` crossings, or links span the cell).

    Examples
    --------
    >>> import micromacro as mm
    >>> from micromacro.core.periodicity import periodicity_report
    >>> p = mm.read_packing("examples/random500.txt")
    >>> net = mm.links(p, rint_ratio=1.0)
    >>> periodicity_report(p, net.i, net.d)["looks_periodic"]
    True
    """
    packing = _reduced(packing)
    counts = _crossings(packing, i, d)[0] if len(i) else np.zeros((3, 2))
    judged = _judged(packing, d) and bool(np.any(counts[:, 1] >= MIN_LINKS))
    verdict = (not any(_flagged(packing, i, d))) if judged else None
    if overlap is not None and verdict is not False:
        deep = np.asarray(overlap) > DEEP_OVERLAP
        if _deep_overlaps_text(packing, i[deep], d[deep]):
            verdict = False
    return {
        "faces": counts[:, 0].astype(int).tolist(),
        "inner": counts[:, 1].round(2).tolist(),
        "looks_periodic": verdict,
    }


def _judged(packing: Packing, d: np.ndarray) -> bool:
    """Whether the links can be judged: some, and none as long as a cell width."""
    return len(d) > 0 and bool(np.all(np.abs(packing.cell.fractional(d)) < 1.0))


def _flagged(packing: Packing, i: np.ndarray, d: np.ndarray) -> tuple[list[str], list[str]]:
    """``"x 52 against 1124"`` for each cell vector with too few, and with too many, links
    across its faces (:func:`non_periodic_axes`)."""
    if not _judged(packing, d):
        return [], []
    if len(i) > MAX_LINKS:  # every k-th link: as good a test, at a fixed cost
        step = -(-len(i) // MAX_LINKS)
        i, d = i[::step], d[::step]
    names = "xyz" if packing.cell.diagonal else "abc"
    fewer: list[str] = []
    more: list[str] = []
    counts, spread = _crossings(packing, i, d)
    for ax, (face, inner) in enumerate(counts):
        off = abs(face - inner)
        if inner >= MIN_LINKS and off > FACE_SIGMAS * spread[ax] and off > FACE_RELATIVE * inner:
            (fewer if face < inner else more).append(f"{names[ax]} {int(face)} against {inner:.0f}")
    return fewer, more


def _deep_overlaps_text(packing: Packing, i: np.ndarray, d: np.ndarray) -> str:
    """A warning text if deeply overlapping pairs (``i``, ``d``) cross the faces of the cell
    in far larger numbers than the planes inside it (at least :data:`MIN_LINKS`), or ""."""
    if not _judged(packing, d):
        return ""
    names = "xyz" if packing.cell.diagonal else "abc"
    counts, spread = _crossings(packing, i, d)
    found = [
        f"{names[ax]} {int(face)} against {inner:.0f}"
        for ax, (face, inner) in enumerate(counts)
        if face >= MIN_LINKS and face - inner > FACE_SIGMAS * max(spread[ax], 1.0)
    ]
    if not found:
        return ""
    return (
        f"the packing does not look periodic: spheres overlapping by more than "
        f"{DEEP_OVERLAP:g} of R_i + R_j cross the cell's faces, few the planes inside it "
        f"({'; '.join(found)}): a cell smaller than the packing's makes spheres overlap across "
        "the faces and D_e stiffer; use the packing's own cell"
    )


def _warn_if_not_periodic(
    packing: Packing,
    i: np.ndarray,
    d: np.ndarray,
    overlap: np.ndarray | None = None,
) -> None:
    """Issue a UserWarning if the links do not look periodic (:func:`non_periodic_axes`),
    else if those that are contacts do not, else if deep overlaps do not (``overlap``:
    1 − L/(R_i + R_j) per link; contacts judged when not every link is one)."""
    packing = _reduced(packing)
    text = non_periodic_axes(packing, i, d)
    if not text and overlap is not None and len(i) > MAX_LINKS:
        step = -(-len(i) // MAX_LINKS)  # every k-th link, as in _flagged
        i, d, overlap = i[::step], d[::step], overlap[::step]
    touching = None if overlap is None else overlap > -0.5 * CONTACT_GAP
    if not text and touching is not None and 0 < np.count_nonzero(touching) < len(i):
        what = f"contacts (gaps below {CONTACT_GAP:g}·R)"
        text = non_periodic_axes(packing, i[touching], d[touching], what=what)
    if not text and overlap is not None:
        deep = overlap > DEEP_OVERLAP
        text = _deep_overlaps_text(packing, i[deep], d[deep])
    if text:
        warnings.warn(text, stacklevel=4)
