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

    n_\text{face} = \#\{k_a \ne 0\}, \qquad
    n_\text{inner} = \tfrac13 \sum_{q \in \{1/4, 1/2, 3/4\}}
    \#\{\min(s_{i,a}, s_{j,a} + k_a) < q \le \max(s_{i,a}, s_{j,a} + k_a)\},

and the packing is flagged along a when n_face < :data:`FACE_SHARE` · n_inner and the
deficit exceeds :data:`FACE_SIGMAS` standard deviations √n_inner (counts of a few links are
not judged: n_inner < :data:`MIN_LINKS`).
"""

from __future__ import annotations

import warnings

import numpy as np

from micromacro.core.packing import Packing

__all__ = [
    "FACE_SHARE",
    "FACE_SIGMAS",
    "MIN_LINKS",
    "face_crossings",
    "non_periodic_axes",
    "periodicity_report",
]

#: a face crossed by fewer than this share of the links crossing an inner plane is flagged
FACE_SHARE = 0.5
#: ... and only when the deficit is this many standard deviations (√n_inner)
FACE_SIGMAS = 5.0
#: ... and n_inner is at least this
MIN_LINKS = 20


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
        Per cell vector a, b, c: n_face and n_inner (the module's formula).

    Examples
    --------
    >>> import micromacro as mm
    >>> from micromacro.core.periodicity import face_crossings
    >>> p = mm.read_packing("examples/random500.txt")
    >>> net = mm.links(p, rint_ratio=1.0)
    >>> face_crossings(p, net.i, net.d).round(1).tolist()
    [[95.0, 104.7], [97.0, 98.0], [103.0, 98.3]]
    """
    s = packing.cell.fractional(packing.positions)[i]
    ds = packing.cell.fractional(d)
    out = np.zeros((3, 2))
    for ax in range(3):
        lo = np.minimum(s[:, ax], s[:, ax] + ds[:, ax])
        hi = np.maximum(s[:, ax], s[:, ax] + ds[:, ax])
        inner = [np.count_nonzero((lo < q) & (hi >= q)) for q in (0.25, 0.5, 0.75)]
        out[ax] = np.count_nonzero((hi >= 1.0) | (lo < 0.0)), np.mean(inner)
    return out


def non_periodic_axes(packing: Packing, i: np.ndarray, d: np.ndarray) -> str:
    """A warning text naming the cell vectors whose faces too few links cross, or "".

    Links as long as a cell width (narrow cells) are not judged.

    Parameters
    ----------
    packing : Packing
        The packing.
    i, d : ndarray
        Its links (:func:`face_crossings`).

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
    flagged = _flagged(packing, i, d)
    if not flagged:
        return ""
    return (
        "the packing does not look periodic: fewer links cross the cell's faces than "
        f"planes inside it (links across the faces against inside, {'; '.join(flagged)}). "
        "A sample with walls, or a box cut from a larger packing, read as a periodic cell "
        "has a gap at its faces, and its D_e is that of a layered, softer medium; use a "
        "periodic packing (or check the cell)"
    )


def periodicity_report(packing: Packing, i: np.ndarray, d: np.ndarray) -> dict:
    """The face test as a JSON-ready record: counts per cell vector and the verdict.

    Parameters
    ----------
    packing : Packing
        The packing.
    i, d : ndarray
        Its links or contacts (:func:`face_crossings`).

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
    counts = face_crossings(packing, i, d) if len(i) else np.zeros((3, 2))
    judged = _judged(packing, d) and bool(np.any(counts[:, 1] >= MIN_LINKS))
    return {
        "faces": counts[:, 0].astype(int).tolist(),
        "inner": counts[:, 1].round(2).tolist(),
        "looks_periodic": (not _flagged(packing, i, d)) if judged else None,
    }


def _judged(packing: Packing, d: np.ndarray) -> bool:
    """Whether the links can be judged: some, and none as long as a cell width."""
    return len(d) > 0 and bool(np.all(np.abs(packing.cell.fractional(d)) < 1.0))


def _flagged(packing: Packing, i: np.ndarray, d: np.ndarray) -> list[str]:
    """``"x 52 against 1124"`` for each flagged cell vector (:func:`non_periodic_axes`)."""
    if not _judged(packing, d):
        return []
    names = "xyz" if packing.cell.diagonal else "abc"
    return [
        f"{names[ax]} {int(face)} against {inner:.0f}"
        for ax, (face, inner) in enumerate(face_crossings(packing, i, d))
        if inner >= MIN_LINKS
        and face < FACE_SHARE * inner
        and inner - face > FACE_SIGMAS * np.sqrt(inner)
    ]


def _warn_if_not_periodic(packing: Packing, i: np.ndarray, d: np.ndarray) -> None:
    """Issue :func:`non_periodic_axes`'s text as a UserWarning, if any."""
    text = non_periodic_axes(packing, i, d)
    if text:
        warnings.warn(text, stacklevel=4)
