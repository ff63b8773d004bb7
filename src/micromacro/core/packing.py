"""Periodic packings of spheres (the paper's "assembly"), equal or polydisperse.

A :class:`Packing` holds N sphere centres wrapped into the periodic cell (a cube
[0, C)³ as in the paper, an orthorhombic box or any triclinic cell H:
:class:`~micromacro.core.cell.Cell`) and one radius R_i per particle (``radii``); ``radius`` is the common
radius of equal spheres (the paper's R) or the number-mean radius otherwise. This module holds the data object and the
ONE copy of its checks, which every reader uses (:func:`resolve_cell`,
:func:`check_radii`, :func:`packing_from_arrays`, :func:`validate_positions`).
Files are read and written by :mod:`micromacro.io` (one module per format;
:func:`micromacro.read_packing`, :func:`micromacro.write_packing`): the core never
imports it.

Particles outside the cell are wrapped back into the cell (documented choice);
everything else that is not a valid sphere packing raises
:class:`~micromacro.errors.InputError`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from micromacro.core.cell import MAX_LENGTH, Cell, as_cell
from micromacro.errors import InputError

__all__ = [
    "coordinate_digits",
    "Packing",
    "validate_positions",
    "resolve_cell",
    "check_radii",
    "packing_from_arrays",
    "check_inside",
]

#: Smallest radius: R³ stays a normal float
MIN_RADIUS = 1e-100
#: Two centres closer than this fraction of the longest cell edge are coincident.
COINCIDENT_TOL = 1e-9
#: Two spheres with centres closer than this fraction of R_i + R_j overlap heavily (error).
HEAVY_OVERLAP = 0.5


def _real_array(value: object, name: str) -> np.ndarray:
    """``value`` as a float64 array, or InputError (text, complex numbers or objects: NumPy
    raised its own errors, or dropped the imaginary parts)."""
    try:
        a = np.asarray(value)
    except (TypeError, ValueError) as err:
        raise InputError(f"{name} must be an array of numbers: {err}") from err
    if a.dtype.kind not in "iuf":
        raise InputError(f"{name} must be an array of real numbers, got dtype {a.dtype}")
    return a.astype(np.float64, copy=False)


#: ``meta`` entries of the generated state that a map other than a rotation changes
#: (:meth:`Packing.transformed`: the packing fraction was kept, and written to files)
SHAPE_META = ("packing_fraction", "max_overlap", "mean_overlap", "mean_overlap_before_shrink",
              "jammed")  # fmt: skip
#: Centres further outside the cell than this fraction of a cell vector are an error
#: (engines that do not wrap, as YADE's ``state.pos``, leave bodies a cell away at most)
OUTSIDE_TOL = 1.0


@dataclass(frozen=True, eq=False)
class Packing:
    """N spheres in a periodic cell, equal or polydisperse.

    ``Packing(positions, cell, radius)`` is a packing of equal spheres (the paper's);
    ``Packing(positions, cell, radii=r)`` one with a radius per particle (``radius``,
    if given too, must be the mean of ``r``). ``cell`` is a cube edge C (the paper's
    cell), three edges L_x, L_y, L_z, the nine numbers of the cell vectors a, b, c, a
    (3, 3) matrix H with columns a, b, c, or a :class:`~micromacro.core.cell.Cell`.

    Parameters
    ----------
    positions : (N, 3) array_like
        The centres; kept wrapped into the cell (fractional coordinates in [0, 1)) as a
        read-only float64 array.
    cell : float, sequence of 3 or 9 numbers, (3, 3) array or Cell
        The cell, anything :class:`~micromacro.core.cell.Cell` takes; kept as a
        :class:`~micromacro.core.cell.Cell`, the matrix H (V = det H).
    radius : float, optional
        The common radius R of equal spheres; with ``radii``, their number-mean radius
        (kept as such).
    meta : dict, optional
        Provenance (seed, protocol, version, source file, ...), JSON-serialisable.
    radii : (N,) array_like, optional
        One radius per particle (kept as a read-only float64 array; for equal spheres
        all ``radius``); radii within 1e-9·R of the first are equal spheres and are all
        set to the first.

    Attributes
    ----------
    positions : (N, 3) ndarray (read-only)
        The centres x_i, wrapped into the cell (length).
    cell : Cell
        The periodic cell H; V = det H (C³ for the paper's cube of edge C).
    radius : float
        R, the common radius of equal spheres, or the number-mean radius (length).
    radii : (N,) ndarray (read-only)
        R_i, one radius per particle (length; all ``radius`` for equal spheres).
    meta : dict
        Provenance (seed, protocol, version, source file, ...).
    n : int
        Number of particles N.
    volume : float
        Cell volume V = det H (length³).
    packing_fraction : float
        φ = Σ (4/3) π R_i³ / V (dimensionless; Fig. 2).
    equal_radii : bool
        True for equal spheres (the paper's model).

    Raises
    ------
    InputError
        Bad positions, radii or cell (:class:`~micromacro.core.cell.Cell`), or a cell
        narrower than the largest radius.

    See Also
    --------
    micromacro.pack : random packings by simulated compaction.
    micromacro.read_packing, micromacro.write_packing : packing files.
    micromacro.links : the link network of a packing.

    Examples
    --------
    Face-centred cubic spheres of radius 1 (lattice constant 2√2), 2 × 2 × 2 unit cells:

    >>> import numpy as np
    >>> from micromacro import Packing
    >>> basis = np.array([[0, 0, 0], [0, 1, 1], [1, 0, 1], [1, 1, 0]]) * np.sqrt(2)
    >>> grid = np.indices((2, 2, 2)).reshape(3, -1).T * 2 * np.sqrt(2)
    >>> fcc = Packing((grid[:, None] + basis).reshape(-1, 3), cell=4 * np.sqrt(2), radius=1.0)
    >>> fcc
    Packing(n=32, cell=cube 5.65685, radius=1, packing_fraction=0.7405)

    Unequal spheres take ``radii``; ``radius`` is then their mean:

    >>> pair = Packing([[0.0, 0.0, 0.0], [2.5, 2.5, 2.5]], cell=5.0, radii=[1.0, 1.5])
    >>> pair.equal_radii, pair.radius
    (False, 1.25)
    >>> Packing([[0.0, 0.0, 0.0]], cell=0.5, radius=1.0)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    micromacro.errors.InputError: cell (cube 0.5) is narrower than the largest radius 1: ...
    """

    positions: np.ndarray
    cell: Cell
    radius: float = math.nan
    meta: dict = field(default_factory=dict)
    radii: np.ndarray = None  # type: ignore[assignment]  # None: equal spheres of ``radius``

    def __post_init__(self) -> None:
        pos = np.ascontiguousarray(_real_array(self.positions, "positions"))
        if pos.ndim != 2 or pos.shape[1] != 3:
            raise InputError(f"positions must have shape (N, 3), got {pos.shape}")
        if pos.shape[0] == 0:  # links() and the quality report failed on 0 particles
            raise InputError("a packing needs at least one particle, got positions of shape (0, 3)")
        cell = as_cell(self.cell)
        radius, radii = _resolve_radii(self.radius, self.radii, pos.shape[0])
        if not np.all(np.isfinite(pos)):
            raise InputError("positions contain NaN or inf")
        r_max = float(radii.max()) if radii.size else radius
        if not r_max <= cell.lattice_width:
            raise InputError(
                f"cell ({cell.describe()}) is narrower than the largest radius "
                f"{r_max:.6g}: a sphere would overlap its own periodic images"
            )
        pos = cell.wrap(pos)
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
        """Cell volume V = det H (C³ for a cube)."""
        return self.cell.volume

    @property
    def equal_radii(self) -> bool:
        """True for equal spheres (the paper's model)."""
        radii = self.radii
        return bool(radii.size == 0 or np.all(radii == radii[0]))

    @property
    def packing_fraction(self) -> float:
        """Solid fraction Σ(4/3)πR_i³/V (Fig. 2; 4πNR³/(3C³) for equal spheres in a cube)."""
        if self.equal_radii:
            return 4.0 * math.pi * self.n * self.radius**3 / (3.0 * self.volume)
        return 4.0 * math.pi * float(np.sum(self.radii**3)) / (3.0 * self.volume)

    def translated(self, shift) -> Packing:
        """The same packing rigidly translated by ``shift`` (wrapped back into the cell).

        Parameters
        ----------
        shift : (3,) array_like
            The translation (length).

        Returns
        -------
        Packing
            A new packing with the same cell, radii and a copy of ``meta``.

        Examples
        --------
        >>> from micromacro import Packing
        >>> one = Packing([[0.5, 0.5, 0.5]], cell=2.0, radius=0.5)
        >>> one.translated([2.0, 0.0, -1.0]).positions.tolist()
        [[0.5, 0.5, 1.5]]
        """
        shift = _real_array(shift, "shift")
        if shift.shape != (3,):
            raise InputError(f"shift must be 3 numbers, got shape {shift.shape}")
        return Packing(
            self.positions + shift,
            self.cell,
            self.radius,
            dict(self.meta),
            radii=self.radii,
        )

    def transformed(self, Q) -> Packing:
        """The packing rotated (or otherwise mapped) by the 3×3 matrix ``Q``: x → Qx, H → QH.

        D_e of the rotated packing is D_e rotated as a fourth-order tensor.

        Parameters
        ----------
        Q : (3, 3) array_like
            The linear map, usually a rotation (det Q > 0 keeps the cell right-handed).

        Returns
        -------
        Packing
            The mapped positions in the mapped cell QH (triclinic unless Q keeps it
            diagonal), same radii, a copy of ``meta`` (without what a map that is not a
            rotation changes: :data:`SHAPE_META`, e.g. the packing fraction).

        Raises
        ------
        InputError
            A Q with det Q ≤ 0 (a left-handed or degenerate cell QH).

        Examples
        --------
        A quarter turn about z swaps the x and y edges of a box:

        >>> from micromacro import Packing
        >>> box = Packing([[0.5, 0.5, 0.5]], cell=[2.0, 3.0, 4.0], radius=0.5)
        >>> turned = box.transformed([[0, -1, 0], [1, 0, 0], [0, 0, 1]])
        >>> turned.cell.kind, turned.cell.widths.round(9).tolist(), round(turned.volume, 9)
        ('triclinic', [2.0, 3.0, 4.0], 24.0)
        """
        Q = _real_array(Q, "Q")
        if Q.shape != (3, 3):
            raise InputError(f"Q must be a 3 x 3 matrix, got shape {Q.shape}")
        meta = dict(self.meta)
        if Q.shape != (3, 3) or not np.allclose(Q.T @ Q, np.eye(3), rtol=0.0, atol=1e-12):
            for key in SHAPE_META:  # a stretch or shear: no longer the generator's state
                meta.pop(key, None)
        return Packing(
            self.positions @ Q.T,
            Cell(Q @ self.cell.matrix),
            self.radius,
            meta,
            radii=self.radii,
        )

    def tile(self, reps: int | tuple[int, int, int] = 2) -> Packing:
        """The periodic packing repeated n_a × n_b × n_c times, in the cell H·diag(n).

        D_e is invariant under tiling (the tiled cell is a periodic repetition of the
        same infinite medium), so a tiled packing checks a solver at n³ times the size.

        Parameters
        ----------
        reps : int or tuple of 3 int, default 2
            n (n × n × n copies) or (n_a, n_b, n_c), positive integers.

        Returns
        -------
        Packing
            n_a·n_b·n_c·N particles: copy t = (a·n_b + b)·n_c + c holds particles
            t·N … t·N + N − 1, at x + H (a, b, c); radii repeated; ``meta`` gains
            ``"tiled"``: n (n × n × n in all) or [n_a, n_b, n_c] (its ``"n"``, if any,
            becomes the new count).

        Raises
        ------
        InputError
            ``reps`` not a positive integer or three of them.

        Examples
        --------
        >>> from micromacro import Packing
        >>> one = Packing([[0.5, 0.5, 0.5]], cell=2.0, radius=0.5)
        >>> big = one.tile((2, 1, 3))
        >>> big
        Packing(n=6, cell=orthorhombic 4 x 2 x 6, radius=0.5, packing_fraction=0.0654)
        >>> big.meta["tiled"], big.positions[1].tolist()
        ([2, 1, 3], [0.5, 0.5, 2.5])
        >>> one.tile(0)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        micromacro.errors.InputError: reps must be n or (n_a, n_b, n_c), positive integers; ...
        """
        three = np.ravel(reps) if np.ndim(reps) else np.repeat(reps, 3)
        if three.shape != (3,) or three.dtype.kind not in "iu" or not np.all(three >= 1):
            raise InputError(f"reps must be n or (n_a, n_b, n_c), positive integers; got {reps!r}")
        grids = [np.arange(int(k), dtype=np.float64) for k in three]
        k = np.stack(np.meshgrid(*grids, indexing="ij"), -1).reshape(-1, 3)
        offsets = self.cell.images(k).reshape(-1, 1, 3)
        pos = (self.positions[None, :, :] + offsets).reshape(-1, 3)
        copies = int(np.prod(three))
        tiled = np.broadcast_to(np.asarray(self.meta.get("tiled", 1), dtype=np.int64), (3,))
        tiled = tiled * three
        meta = {**self.meta, "tiled": int(tiled[0]) if len(set(tiled)) == 1 else tiled.tolist()}
        if "n" in meta:  # a reader's "# n:" header
            meta["n"] = copies * self.n
        cell = self.cell.scaled(three)
        return Packing(pos, cell, self.radius, meta, radii=np.tile(self.radii, copies))

    def __repr__(self) -> str:
        r = np.asarray(self.radii)
        size = "" if self.equal_radii else f", radii={r.min():.6g}..{r.max():.6g}"
        return (
            f"Packing(n={self.n}, cell={self.cell.describe()}, radius={self.radius:.6g}{size}, "
            f"packing_fraction={self.packing_fraction:.4f})"
        )


def _resolve_radii(radius: object, radii: object, n: int) -> tuple[float, np.ndarray]:
    """(radius, read-only radii) of a :class:`Packing`; InputError on bad values."""
    if isinstance(radius, (list, tuple, np.ndarray)) and np.ndim(radius) > 0:  # Packing(x, C, r)
        raise InputError(
            "radius is one number (equal spheres); give per-particle radii as radii=..."
        )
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
    """Raise InputError if two centres coincide or two spheres overlap heavily.

    Coincident: closer than 1e-9 of the longest cell edge. Heavy overlap: a centre
    distance below :data:`HEAVY_OVERLAP` × (R_i + R_j), which no packing of an engine
    has but particles wrapped into a cell that is not theirs do (minimum image).
    """
    if packing.n < 2:
        return
    from micromacro.core.neighbours import periodic_pairs

    tol = COINCIDENT_TOL * float(packing.cell.lengths.max())
    r = np.asarray(packing.radii)
    reach = 0.49 * packing.cell.lattice_width
    cutoff = max(tol, min(HEAVY_OVERLAP * 2.0 * float(r.max()), reach))
    pairs = periodic_pairs(packing.positions, packing.cell, cutoff)
    if not pairs.n:
        return
    dist = np.sqrt(np.einsum("ij,ij->i", pairs.d, pairs.d))
    close = dist <= tol
    if np.any(close):
        k = int(np.argmax(close))
        raise InputError(
            f"particles {int(pairs.i[k])} and {int(pairs.j[k])} are closer than 1e-9 of the "
            f"cell edge ({tol:.3g}): coincident centres ({int(close.sum())} such pair(s))"
        )
    heavy = dist < HEAVY_OVERLAP * (r[pairs.i] + r[pairs.j])
    if np.any(heavy):
        k = int(np.argmax(heavy))
        i, j = int(pairs.i[k]), int(pairs.j[k])
        # with half the radii no pair would overlap heavily: diameters in the radius column
        halved = not np.any(dist < HEAVY_OVERLAP * 0.5 * (r[pairs.i] + r[pairs.j]))
        hint = (
            " or are the radii diameters (no heavy overlap with half of them)?" if halved else "?"
        )
        raise InputError(
            f"particles {i} and {j} overlap heavily (centre distance {dist[k]:.4g} for radii "
            f"{r[i]:.4g} + {r[j]:.4g}; {int(heavy.sum())} such pair(s)) in the cell "
            f"{packing.cell.describe()}: is it the packing's own cell{hint}"
        )


def check_inside(source: object, positions: np.ndarray, cell: Cell) -> int:
    """The number of centres outside the cell; InputError if any lies far outside.

    Far: a fractional coordinate outside [−:data:`OUTSIDE_TOL`, 1 + :data:`OUTSIDE_TOL`),
    in the cell given and in its reduced cell (:meth:`Cell.reduced`, another fundamental
    domain of the same lattice: a sheared basis of a cube keeps the cube's centres), which a
    packing in its own cell never has (engines let bodies drift out by a few radii at
    most); it means the cell given is not the packing's.
    """

    def beyond(c: Cell) -> np.ndarray:
        s = c.fractional(positions)
        return np.any((s < -OUTSIDE_TOL) | (s >= 1.0 + OUTSIDE_TOL), axis=1)

    far = beyond(cell)
    reduced = cell.reduced()[0] if np.any(far) else cell
    if reduced is not cell:
        far &= beyond(reduced)
    s = cell.fractional(positions)
    if np.any(far):
        k = int(np.argmax(far))
        raise InputError(
            f"{source}: {int(far.sum())} particle(s) lie far outside the cell "
            f"{cell.describe()} (particle {k} at {np.asarray(positions)[k].tolist()}): "
            "is it the packing's own cell?"
        )
    return int(np.count_nonzero(np.any((s < 0) | (s >= 1.0), axis=1)))


#: the message for a file without a cell (YADE's export.text writes none)
NO_CELL = (
    "no cell in the file; pass it (--cell C, LX,LY,LZ, or the cell vectors a, b, c one "
    "after another: the columns of YADE's O.cell.hSize; cell= in Python)"
)


def resolve_cell(
    source: object, file_cell: object | None, cell: object | None, missing: str | None = None
) -> Cell:
    """The cell from the file's value and/or the one given (they must agree).

    Parameters
    ----------
    source : file name for the messages
    file_cell : the cell stored in the file (anything :class:`Cell` takes), or None
    cell : the cell given by the caller (``--cell``), or None
    missing : message when neither is known (default: "no cell in the file; ...")

    Raises
    ------
    InputError
        Neither given, a bad cell, or a given cell that is not the file's.
    """
    if file_cell is None and cell is None:
        raise InputError(f"{source}: " + (missing or NO_CELL))
    try:
        found = None if file_cell is None else as_cell(file_cell)
        given = None if cell is None else as_cell(cell)
    except InputError as err:
        raise InputError(f"{source}: {err}") from err
    if found is not None and given is not None:
        scale = float(np.abs(found.matrix).max())
        if not np.allclose(found.matrix, given.matrix, rtol=0, atol=1e-12 * scale):
            raise InputError(
                f"{source}: the file says cell {found.describe()} but {given.describe()} was given"
            )
    out = found if found is not None else given
    assert out is not None
    return out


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


#: coordinates written with MIN_DIGITS to MAX_DIGITS significant digits are recorded as
#: such (fewer: short decimals of a lattice written by hand, not rounded output)
MIN_DIGITS, MAX_DIGITS = 5, 9


def coordinate_digits(positions: np.ndarray) -> int | None:
    """The significant digits the coordinates were written with, if at most :data:`MAX_DIGITS`.

    LAMMPS's default dump format and YADE's ``export.text`` write 6: a centre distance is
    then known to about 1e-5 of the coordinates' magnitude, and links at the touching
    distance (``rint_ratio`` 1) are decided by that rounding
    (:func:`micromacro.core.network.links` warns).

    Parameters
    ----------
    positions : (N, 3) array
        Coordinates as read from a file.

    Returns
    -------
    int or None
        The smallest d for which 99 % of the nonzero coordinates are d-digit decimals,
        if d ≥ :data:`MIN_DIGITS` and at least half of them need all d (rounded output);
        None for full precision, short decimals (a lattice written by hand) or no
        nonzero value.

    Examples
    --------
    >>> import numpy as np
    >>> from micromacro.core.packing import coordinate_digits
    >>> coordinate_digits(np.array([[1.23457, 10.5, 0.0], [7.90051, 3.14159, 2.71828]]))
    6
    >>> coordinate_digits(np.array([[np.pi, np.e, np.sqrt(2.0)]])) is None
    True
    >>> coordinate_digits(np.array([[0.3, 2.3, 4.3], [0.3, 0.3, 2.3]])) is None  # a lattice
    True
    """
    v = np.abs(np.asarray(positions, dtype=np.float64)).ravel()
    v = v[v > 0]
    if v.size == 0:
        return None
    exponent = np.floor(np.log10(v))
    shorter = 0  # values with fewer than d digits
    for d in range(1, MAX_DIGITS + 1):
        m = v / 10.0 ** (exponent - d + 1)
        exact = int(np.count_nonzero(np.abs(m - np.round(m)) <= 1e-6))
        if exact >= 0.99 * v.size:
            return d if d >= MIN_DIGITS and exact - shorter >= 0.5 * v.size else None
        shorter = exact
    return None


def packing_from_arrays(
    source: object, positions: np.ndarray, radii: np.ndarray, cell: object, meta: dict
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
    digits = coordinate_digits(positions)
    if digits is not None:
        meta.setdefault("coordinate_digits", digits)
    try:
        cell = as_cell(cell)
    except InputError as err:
        raise InputError(f"{source}: {err}") from err
    outside = check_inside(source, positions, cell)
    if outside:
        warnings.warn(
            f"{source}: {outside} particle(s) outside the cell were wrapped into it",
            stacklevel=4,
        )
    try:
        packing = Packing(positions, cell, meta=meta, radii=radii)
    except InputError as err:
        raise InputError(f"{source}: {err}") from err
    validate_positions(packing)
    return packing
