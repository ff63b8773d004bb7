"""Periodic packings of spheres in a cube (the paper's "assembly"), equal or polydisperse.

A :class:`Packing` holds N sphere centres wrapped into the periodic cube [0, C)³,
the cube edge C and one radius R_i per particle (``radii``); ``radius`` is the common
radius of equal spheres (the paper's R) or the number-mean radius otherwise. This module holds the data object and the
ONE copy of its checks, which every reader uses (:func:`resolve_cell`,
:func:`check_radii`, :func:`packing_from_arrays`, :func:`validate_positions`).
Files are read and written by :mod:`micromacro.io` (one module per format);
:func:`read_packing` reads every supported format (by extension, ``x y z r`` text
otherwise) and :func:`write_packing` writes the text format.

Particles outside [0, C) are wrapped back into the cell (documented choice);
everything else that is not a valid sphere packing raises
:class:`~micromacro.errors.InputError`.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from micromacro.errors import InputError

__all__ = [
    "Packing",
    "read_packing",
    "write_packing",
    "validate_positions",
    "resolve_cell",
    "check_radii",
    "packing_from_arrays",
]

#: Largest cell edge and radius: C³ and R³ (volume, packing fraction) stay finite floats
MAX_LENGTH = 1e100
#: Smallest radius: R³ stays a normal float
MIN_RADIUS = 1e-100
#: Two centres closer than this fraction of C are considered coincident.
COINCIDENT_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class Packing:
    """N spheres in a periodic cube, equal or polydisperse.

    ``Packing(positions, cell, radius)`` is a packing of equal spheres (the paper's);
    ``Packing(positions, cell, radii=r)`` one with a radius per particle (``radius``,
    if given too, must be the mean of ``r``).

    Attributes
    ----------
    positions : (N, 3) float64 array, centres wrapped into [0, C)
    cell : cube edge C (V = C³)
    radius : the common radius R of equal spheres, the number-mean radius otherwise
    meta : provenance (seed, protocol, version, source file, ...), JSON-serialisable
    radii : (N,) float64 array (read-only), one radius per particle; radii within
        1e-9·R of the first are equal spheres and are all set to the first
    """

    positions: np.ndarray
    cell: float
    radius: float = math.nan
    meta: dict = field(default_factory=dict)
    radii: np.ndarray = None  # type: ignore[assignment]  # None: equal spheres of ``radius``

    def __post_init__(self) -> None:
        pos = np.ascontiguousarray(self.positions, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] != 3:
            raise InputError(f"positions must have shape (N, 3), got {pos.shape}")
        cell = float(self.cell)
        if not 0 < cell <= MAX_LENGTH:  # also refuses NaN
            raise InputError(
                f"cell edge C must be a positive number <= {MAX_LENGTH:g}, got {self.cell}"
            )
        radius, radii = _resolve_radii(self.radius, self.radii, pos.shape[0])
        if not np.all(np.isfinite(pos)):
            raise InputError("positions contain NaN or inf")
        pos = np.mod(pos, cell)
        pos[pos >= cell] = 0.0  # np.mod can round up to exactly C
        pos.setflags(write=False)
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "cell", cell)
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "radii", radii)

    @property
    def n(self) -> int:
        """Number of particles N."""
        return int(self.positions.shape[0])

    @property
    def volume(self) -> float:
        """Cell volume V = C³."""
        return self.cell**3

    @property
    def equal_radii(self) -> bool:
        """True for equal spheres (the paper's model)."""
        radii = self.radii
        return bool(radii.size == 0 or np.all(radii == radii[0]))

    @property
    def packing_fraction(self) -> float:
        """Solid fraction Σ(4/3)πR_i³/C³ (Fig. 2; 4πNR³/(3C³) for equal spheres)."""
        if self.equal_radii:
            return 4.0 * math.pi * self.n * self.radius**3 / (3.0 * self.volume)
        return 4.0 * math.pi * float(np.sum(self.radii**3)) / (3.0 * self.volume)

    def translated(self, shift) -> Packing:
        """The same packing rigidly translated by ``shift`` (wrapped back into the cell)."""
        return Packing(
            self.positions + np.asarray(shift, float),
            self.cell,
            self.radius,
            dict(self.meta),
            radii=self.radii,
        )

    def tile(self, reps: int | tuple[int, int, int] = 2) -> Packing:
        """The periodic packing repeated n×n×n times in a cube of edge n·C.

        D_e is invariant under tiling (the tiled cell is a periodic repetition of the
        same infinite medium), so a tiled packing checks a solver at n³ times the size.

        Parameters
        ----------
        reps : n, or (n, n, n); the cell stays a cube, so the three must be equal

        Returns
        -------
        Packing
            n³·N particles: copy t = (a·n + b)·n + c holds particles t·N … t·N + N − 1,
            at x + (a, b, c)·C; radii repeated; ``meta`` gains ``"tiled": n`` (its
            ``"n"``, if any, becomes n³·N).
        """
        three = np.ravel(reps) if np.ndim(reps) else np.repeat(reps, 3)
        if three.shape != (3,) or three.dtype.kind not in "iu" or not (three[0] == three).all():
            raise InputError(f"reps must be n or (n, n, n), n a positive integer; got {reps!r}")
        n = int(three[0])
        if n < 1:
            raise InputError(f"reps must be a positive integer, got {reps!r}")
        r = np.arange(n, dtype=np.float64) * self.cell
        offsets = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 1, 3)
        pos = (self.positions[None, :, :] + offsets).reshape(-1, 3)
        meta = {**self.meta, "tiled": n * int(self.meta.get("tiled", 1))}
        if "n" in meta:  # a reader's "# n:" header
            meta["n"] = n**3 * self.n
        return Packing(pos, n * self.cell, self.radius, meta, radii=np.tile(self.radii, n**3))

    def __repr__(self) -> str:
        r = np.asarray(self.radii)
        size = "" if self.equal_radii else f", radii={r.min():.6g}..{r.max():.6g}"
        return (
            f"Packing(n={self.n}, cell={self.cell:.6g}, radius={self.radius:.6g}{size}, "
            f"packing_fraction={self.packing_fraction:.4f})"
        )


def _resolve_radii(radius: object, radii: object, n: int) -> tuple[float, np.ndarray]:
    """(radius, read-only radii) of a :class:`Packing`; InputError on bad values."""
    if radius is not None and not isinstance(radius, str) and radius != radius:
        radius = None  # NaN: the default, derive it from the radii
    if radii is None or n == 0:
        if radius is None:
            raise InputError("give the radius (equal spheres) or the radii of the particles")
        r = _check_radius(radius)
        out = np.full(n, r)
    else:
        out = np.array(radii, dtype=np.float64)
        if out.shape != (n,):
            raise InputError(f"radii must have shape ({n},), got {out.shape}")
        bad = ~((out >= MIN_RADIUS) & (out <= MAX_LENGTH))  # also NaN
        if np.any(bad):
            k = int(np.argmax(bad))
            raise InputError(
                f"particle {k} has radius {out[k]}; radii must be numbers between "
                f"{MIN_RADIUS:g} and {MAX_LENGTH:g}"
            )
        if np.all(np.abs(out - out[0]) <= 1e-9 * out[0]):
            out[:] = out[0]  # equal spheres, within round-off
            r = float(out[0])
        else:
            r = float(np.mean(out))
        if radius is not None and not math.isclose(_check_radius(radius), r, rel_tol=1e-9):
            raise InputError(
                f"radius {radius} is not the mean of the radii ({r:.17g}); pass radius=None"
            )
    out.setflags(write=False)
    return r, out


def _check_radius(value: object) -> float:
    """A radius between MIN_RADIUS and MAX_LENGTH, as float."""
    try:
        r = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as err:
        raise InputError(f"radius must be a number, got {value!r}") from err
    if not MIN_RADIUS <= r <= MAX_LENGTH:
        raise InputError(
            f"radius must be a number between {MIN_RADIUS:g} and {MAX_LENGTH:g}, got {value}"
        )
    return r


def validate_positions(packing: Packing) -> None:
    """Raise InputError if two centres coincide (closer than 1e-9·C, minimum image)."""
    if packing.n < 2:
        return
    from micromacro.core.neighbours import periodic_pairs

    tol = COINCIDENT_TOL * packing.cell
    pairs = periodic_pairs(packing.positions, packing.cell, tol)
    if pairs.n:
        i, j = int(pairs.i[0]), int(pairs.j[0])
        raise InputError(
            f"particles {i} and {j} are closer than 1e-9*C ({tol:.3g}): coincident centres "
            f"({pairs.n} such pair(s))"
        )


def resolve_cell(
    source: object, file_cell: float | None, cell: float | None, missing: str | None = None
) -> float:
    """The cell edge C from the file's value and/or the one given (they must agree).

    Parameters
    ----------
    source : file name for the messages
    file_cell : C stored in the file, or None
    cell : C given by the caller (``--cell``), or None
    missing : message when neither is known (default: "no cell edge in the file; ...")
    """
    if file_cell is None and cell is None:
        raise InputError(
            f"{source}: " + (missing or "no cell edge in the file; pass it (--cell C)")
        )
    if (
        file_cell is not None
        and cell is not None
        and not math.isclose(file_cell, cell, rel_tol=1e-12)
    ):
        raise InputError(f"{source}: file says cell {file_cell} but {cell} was given")
    c = float(file_cell if file_cell is not None else cell)  # type: ignore[arg-type]
    if not 0 < c <= MAX_LENGTH:
        raise InputError(
            f"{source}: cell edge must be a positive number <= {MAX_LENGTH:g}, got {c}"
        )
    return c


def check_radii(source: object, radii: np.ndarray) -> np.ndarray:
    """The radii as a float64 array; InputError unless all are finite and positive."""
    radii = np.asarray(radii, dtype=np.float64).ravel()
    if not np.all(np.isfinite(radii)):
        k = int(np.argmin(np.isfinite(radii)))
        raise InputError(f"{source}: particle {k} has radius {radii[k]} (NaN or inf)")
    if np.any(radii <= 0):
        k = int(np.argmax(radii <= 0))
        raise InputError(f"{source}: particle {k} has radius {radii[k]} (radii must be positive)")
    return radii


def packing_from_arrays(
    source: object, positions: np.ndarray, radii: np.ndarray, cell: float, meta: dict
) -> Packing:
    """A validated :class:`Packing` from what a reader found (every reader ends here).

    Checks: at least one particle, finite positions, radii (:func:`check_radii`), the
    cell (``cell`` comes from :func:`resolve_cell`), no coincident centres. ``meta``
    gets ``source``.
    """
    positions = np.asarray(positions, dtype=np.float64)
    if positions.shape[0] == 0:
        raise InputError(f"{source}: no particles")
    if not np.all(np.isfinite(positions)):
        raise InputError(f"{source}: NaN or inf in the positions")
    radii = check_radii(source, radii)
    if radii.shape[0] != positions.shape[0]:
        raise InputError(f"{source}: {positions.shape[0]} positions but {radii.shape[0]} radii")
    meta = dict(meta)
    meta.setdefault("source", str(source))
    try:
        packing = Packing(positions, cell, meta=meta, radii=radii)
    except InputError as err:
        raise InputError(f"{source}: {err}") from err
    validate_positions(packing)
    return packing


def read_packing(path: str | os.PathLike, cell: float | None = None) -> Packing:
    """Read a packing file of any supported format (:data:`micromacro.io.FORMATS`).

    The format comes from the extension; unknown extensions are read as ``x y z r``
    text with a ``# cell C`` header (:mod:`micromacro.io.text`). ``cell`` gives C for
    files without one (YADE's ``export.text``); if both are present they must agree.
    Raises :class:`InputError` with a one-line message on any problem.
    """
    from micromacro.io import read_any

    return read_any(path, cell=cell, default="text")


def write_packing(packing: Packing, path: str | os.PathLike, header: dict | None = None) -> None:
    """Write ``packing`` as ``x y z r`` text with a ``# cell C`` line, atomically.

    ``header`` (default: ``packing.meta``) is written as ``# key: value`` comments;
    see :func:`micromacro.io.text.write_text`.
    """
    from micromacro.io.text import write_text

    write_text(packing, path, header=header)
