r"""The periodic cell: a 3×3 matrix H whose columns are the cell vectors a, b, c.

Every packing lives in a parallelepiped spanned by a, b, c, repeated periodically:
the image of a point x under the integer shift k = (k_a, k_b, k_c) is x + H k. The
cell kinds are

* ``cube``: H = C·I (the paper's cell; ``Cell(C)`` or ``Packing(positions, cell=C)``);
* ``orthorhombic``: H = diag(L_x, L_y, L_z) (YADE's ``randomPeriPack``, LAMMPS boxes);
* ``triclinic``: any right-handed H with det H > 0 (a sheared YADE ``O.cell.hSize``, a
  LAMMPS box with ``xy xz yz`` tilts).

.. math::

    V = \det H, \qquad w_a = \frac{V}{|b \times c|},\;
    w_b = \frac{V}{|c \times a|},\; w_c = \frac{V}{|a \times b|}

are the volume and the perpendicular widths: a sphere of the packing meets itself (or
a pair has two images within reach) only when a diameter (a cutoff) exceeds half the
smallest width. Points are wrapped through their fractional coordinates s = H⁻¹x ∈
[0, 1)³. For cubes and orthorhombic cells the wrapping is ``np.mod`` per axis and the
image shift H k is ``k·L`` per axis, exactly as for the cube of earlier versions (the
same bits).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from micromacro.errors import InputError

__all__ = [
    "Cell",
    "ReducedFrame",
    "CELL_KINDS",
    "MAX_LENGTH",
    "as_cell",
    "parse_cell",
    "positive_shifts",
    "shift_range",
]

#: Largest cell length: V = det H stays a finite float
MAX_LENGTH = 1e100
CELL_KINDS = ("cube", "orthorhombic", "triclinic")


@dataclass(frozen=True, eq=False, init=False)
class Cell:
    """A periodic cell H (columns a, b, c), cube, orthorhombic or triclinic.

    Parameters
    ----------
    value : float, sequence of 3 or 9 numbers, (3, 3) array or Cell
        A cube edge C; the edges L_x, L_y, L_z of an orthorhombic cell; the cell vectors
        a, b, c one after another (``ax ay az bx by bz cx cy cz``); or H itself, whose
        **columns** are a, b, c (YADE's ``O.cell.hSize``).

    Attributes
    ----------
    matrix : (3, 3) float64 array (read-only)
        H, whose columns are the cell vectors a, b, c (length units of the packing).
    kind : str
        ``"cube"``, ``"orthorhombic"`` or ``"triclinic"``.
    volume : float
        V = det H (length³).
    lengths : (3,) ndarray
        The edge lengths ‖a‖, ‖b‖, ‖c‖ (length).
    widths : (3,) ndarray
        The perpendicular widths w_a, w_b, w_c, the distances between opposite faces
        (length).
    min_width : float
        The smallest width; a cutoff of half of it or more finds pairs at several
        images (length).
    edge : float
        The cube edge C (length); InputError for other cells.
    diagonal : bool
        True for cubes and orthorhombic cells (H diagonal).

    Raises
    ------
    InputError
        NaN or inf, a wrong number of values, a left-handed or degenerate H (det H ≤ 0,
        or a width below 1e-12 of the longest edge), lengths over :data:`MAX_LENGTH`.

    See Also
    --------
    micromacro.Packing : spheres in a cell.

    Examples
    --------
    >>> from micromacro import Cell
    >>> cube = Cell(2.0)
    >>> cube.kind, cube.volume
    ('cube', 8.0)
    >>> box = Cell([1.0, 2.0, 3.0])
    >>> box.kind, box.volume, box.widths.tolist()
    ('orthorhombic', 6.0, [1.0, 2.0, 3.0])

    A sheared cell, b = (0.5, 2, 0): the width across a and c stays 2, the one across b
    and c shrinks.

    >>> sheared = Cell([2, 0, 0, 0.5, 2, 0, 0, 0, 2])
    >>> sheared.kind, round(sheared.volume, 12), sheared.widths.round(4).tolist()
    ('triclinic', 8.0, [1.9403, 2.0, 2.0])
    >>> Cell(-1.0)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    micromacro.errors.InputError: cell edge must be a positive number <= 1e+100 ...
    """

    matrix: np.ndarray
    kind: str

    def __init__(self, value: object) -> None:
        H = _matrix_of(value)
        object.__setattr__(self, "matrix", H)
        object.__setattr__(self, "kind", _kind_of(H))

    @property
    def volume(self) -> float:
        """V = det H (C³ for a cube, L_x L_y L_z for an orthorhombic cell)."""
        if self.kind != "triclinic":
            d = np.diag(self.matrix)
            return float(d[0] * d[1] * d[2]) if self.kind == "orthorhombic" else float(d[0]) ** 3
        return float(np.linalg.det(self.matrix))

    @property
    def lengths(self) -> np.ndarray:
        """(3,) edge lengths ‖a‖, ‖b‖, ‖c‖."""
        return np.sqrt(np.einsum("ij,ij->j", self.matrix, self.matrix))

    @property
    def widths(self) -> np.ndarray:
        """(3,) perpendicular widths w_a, w_b, w_c (the distances between opposite faces)."""
        if self.kind != "triclinic":
            return np.diag(self.matrix).copy()
        a, b, c = self.matrix.T
        areas = [np.linalg.norm(np.cross(b, c)), np.linalg.norm(np.cross(c, a))]
        areas.append(np.linalg.norm(np.cross(a, b)))
        return self.volume / np.array(areas)

    @property
    def min_width(self) -> float:
        """The smallest perpendicular width (below twice a cutoff: pairs at several images)."""
        return float(self.widths.min())

    @property
    def lattice_width(self) -> float:
        """The smallest width of the lattice: :attr:`min_width` of :meth:`reduced`.

        It is the cell's own for cubes, boxes and mildly sheared cells, and larger for a
        sheared basis of a wider lattice (a YADE cell sheared without ``flipCell``)."""
        return self.reduced()[0].min_width

    def reduced(self) -> tuple[Cell, np.ndarray]:
        """The same lattice on its shortest, least sheared cell vectors: H' = H U.

        The columns are reduced pairwise (b_i ← b_i − round(b_i·b_j/b_j·b_j) b_j) and
        against the sums b_k ± b_i ± b_j until none gets shorter, with det U = +1. The
        periodic packing is the same in either cell; a skewed basis (widths much smaller
        than the lattice's) only makes searches look through many images.

        Returns
        -------
        Cell
            H' (``self`` when no width grows by more than 1e-9: cubes, boxes, and cells
            already reduced).
        (3, 3) int64 ndarray
            U, unimodular (identity when ``self`` is returned).

        Examples
        --------
        >>> import numpy as np
        >>> from micromacro import Cell
        >>> skewed = Cell(np.array([[10.0, 30.0, 0], [0, 10, 0], [0, 0, 10]]))  # b = 3a + b'
        >>> round(skewed.min_width, 4), skewed.lattice_width
        (3.1623, 10.0)
        >>> reduced, U = skewed.reduced()
        >>> reduced.kind, U.tolist()
        ('cube', [[1, -3, 0], [0, 1, 0], [0, 0, 1]])
        """
        if self.diagonal:
            return self, np.eye(3, dtype=np.int64)
        cached = self.__dict__.get("_reduced")
        if cached is None:  # a few ms: kept on the (immutable) cell
            U = _reducing_transform(self.matrix)
            reduced = Cell(self.matrix @ U)
            if not reduced.min_width > self.min_width * (1.0 + 1e-9):
                reduced, U = self, np.eye(3, dtype=np.int64)
            cached = (reduced, U)
            object.__setattr__(self, "_reduced", cached)
        return cached[0], cached[1].copy()

    @property
    def edge(self) -> float:
        """The cube edge C; InputError for other cells."""
        if self.kind != "cube":
            raise InputError(f"this needs a cubic cell, got {self.describe()}")
        return float(self.matrix[0, 0])

    @property
    def diagonal(self) -> bool:
        """True for cubes and orthorhombic cells (H diagonal)."""
        return self.kind != "triclinic"

    def fractional(self, positions: np.ndarray) -> np.ndarray:
        """Fractional coordinates s = H⁻¹ x of positions (not wrapped).

        Parameters
        ----------
        positions : (N, 3) array_like
            Cartesian positions x.

        Returns
        -------
        (N, 3) ndarray
            s = H⁻¹ x per row; inside the cell each component is in [0, 1).

        Examples
        --------
        >>> from micromacro import Cell
        >>> Cell([2.0, 4.0, 8.0]).fractional([[1.0, 1.0, 1.0]]).tolist()
        [[0.5, 0.25, 0.125]]
        """
        x = np.asarray(positions, dtype=np.float64)
        if self.diagonal:
            return x / np.diag(self.matrix)
        return np.linalg.solve(self.matrix, x.T).T

    def wrap(self, positions: np.ndarray) -> np.ndarray:
        """Wrap positions into the cell, fractional coordinates in [0, 1).

        Parameters
        ----------
        positions : (N, 3) array_like
            Cartesian positions, anywhere.

        Returns
        -------
        (N, 3) ndarray
            The periodic images inside the cell (a new array).

        Examples
        --------
        >>> from micromacro import Cell
        >>> Cell(2.0).wrap([[2.5, -0.5, 4.0]]).tolist()
        [[0.5, 1.5, 0.0]]
        """
        x = np.asarray(positions, dtype=np.float64)
        if self.diagonal:
            L = np.diag(self.matrix)
            out = np.mod(x, L)
            out[out >= L] = 0.0  # np.mod can round up to exactly L
            return out
        s = self.fractional(x)
        s -= np.floor(s)
        s[s >= 1.0] = 0.0
        return s @ self.matrix.T

    def images(self, shift: np.ndarray) -> np.ndarray:
        """Image translations H k of integer cell shifts k (eq. 21).

        Parameters
        ----------
        shift : (m, 3) array_like of int
            The shifts k, in cell vectors.

        Returns
        -------
        (m, 3) ndarray
            H k per row (length).

        Examples
        --------
        >>> from micromacro import Cell
        >>> Cell([1.0, 2.0, 3.0]).images([[1, 0, -1]]).tolist()
        [[1.0, 0.0, -3.0]]
        """
        k = np.asarray(shift)
        if self.kind == "cube":
            return k * self.matrix[0, 0]
        if self.kind == "orthorhombic":
            return k * np.diag(self.matrix)
        return k.astype(np.float64) @ self.matrix.T

    def scaled(self, factors: object) -> Cell:
        """The cell H·diag(factors), e.g. of a tiling n_a × n_b × n_c.

        Parameters
        ----------
        factors : float or sequence of 3 floats
            Factors of a, b and c (one number scales all three).

        Returns
        -------
        Cell
            A new cell.

        Raises
        ------
        InputError
            A factor that makes the cell degenerate or left-handed (zero or negative).

        Examples
        --------
        >>> from micromacro import Cell
        >>> Cell(2.0).scaled([1, 2, 3])
        Cell(orthorhombic 2 x 4 x 6)
        """
        f = np.broadcast_to(np.asarray(factors, dtype=np.float64), (3,))
        return Cell(self.matrix * f[None, :])

    def to_json(self) -> float | list[list[float]]:
        """The cell as JSON: C for a cube, H as a nested list (rows of H) otherwise.

        Returns
        -------
        float or list of list of float
            C, or the three rows of H.

        Examples
        --------
        >>> from micromacro import Cell
        >>> Cell(3.0).to_json()
        3.0
        >>> Cell([1.0, 2.0, 3.0]).to_json()
        [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]]
        """
        if self.kind == "cube":
            return float(self.matrix[0, 0])
        return self.matrix.tolist()

    def header_values(self) -> list[float]:
        """The numbers of a text file's ``# cell`` line: C, L_x L_y L_z, or a, b, c.

        Returns
        -------
        list of float
            1, 3 or 9 numbers (``Cell(values)`` gives the cell back).

        Examples
        --------
        >>> from micromacro import Cell
        >>> Cell([1.0, 2.0, 3.0]).header_values()
        [1.0, 2.0, 3.0]
        """
        if self.kind == "cube":
            return [float(self.matrix[0, 0])]
        if self.kind == "orthorhombic":
            return [float(v) for v in np.diag(self.matrix)]
        return [float(v) for v in self.matrix.T.ravel()]

    def describe(self) -> str:
        """A short text: ``cube 10``, ``orthorhombic 6.02 x 9.03 x 12`` or ``triclinic V=…``.

        Returns
        -------
        str
            The kind and the size, as in messages and ``repr``.

        Examples
        --------
        >>> from micromacro import Cell
        >>> Cell([2, 0, 0, 0.5, 2, 0, 0, 0, 2]).describe()
        'triclinic V=8 widths 1.94 2 2'
        """
        if self.kind == "cube":
            return f"cube {self.matrix[0, 0]:.6g}"
        if self.kind == "orthorhombic":
            return "orthorhombic " + " x ".join(f"{v:.6g}" for v in np.diag(self.matrix))
        w = " ".join(f"{v:.4g}" for v in self.widths)
        return f"triclinic V={self.volume:.6g} widths {w}"

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Cell):
            return bool(np.array_equal(self.matrix, other.matrix))
        if isinstance(other, (int, float)) and not isinstance(other, bool):
            return self.kind == "cube" and float(self.matrix[0, 0]) == float(other)
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"Cell({self.describe()})"


def _matrix_of(value: object) -> np.ndarray:
    """H (read-only float64) from any accepted form; InputError otherwise."""
    if isinstance(value, Cell):
        return value.matrix
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(
            f"cell must be a number, 3 or 9 numbers or a 3x3 matrix, got {value!r}"
        ) from err
    if arr.ndim == 0 or arr.size == 1:
        H = np.diag(np.full(3, float(arr.ravel()[0])))
    elif arr.shape == (3,):
        H = np.diag(arr)
    elif arr.shape == (9,):
        H = arr.reshape(3, 3).T.copy()  # a, b, c one after another: the columns
    elif arr.shape == (3, 3):
        H = arr.copy()
    else:
        raise InputError(
            f"cell must be 1 (cube), 3 (orthorhombic) or 9 numbers (cell vectors a, b, c), "
            f"got {arr.size}"
        )
    _check_matrix(H)
    H.setflags(write=False)
    return H


def _check_matrix(H: np.ndarray) -> None:
    """InputError unless H is finite, right-handed and not degenerate."""
    if not np.all(np.isfinite(H)):
        raise InputError(
            f"cell edge must be a positive number <= {MAX_LENGTH:g}, got NaN or inf in "
            f"{H.T.ravel().tolist()}"
        )
    if np.max(np.abs(H)) > MAX_LENGTH:
        raise InputError(
            f"cell edge must be a positive number <= {MAX_LENGTH:g}, got {np.max(np.abs(H)):g}"
        )
    diag = np.count_nonzero(H - np.diag(np.diag(H))) == 0
    if diag:
        d = np.diag(H)
        if not np.all(d > 0):
            raise InputError(
                f"cell edge must be a positive number <= {MAX_LENGTH:g} (a right-handed cell, "
                f"det H > 0), got {d.tolist()}"
            )
        return
    det = float(np.linalg.det(H))
    longest = float(np.max(np.sqrt(np.einsum("ij,ij->j", H, H))))
    if not det > 0:
        raise InputError(
            f"cell vectors a, b, c must be right-handed with det H > 0, got det H = {det:.6g}"
        )
    a, b, c = H.T
    face = max(np.linalg.norm(np.cross(b, c)), np.linalg.norm(np.cross(c, a)))
    face = max(face, np.linalg.norm(np.cross(a, b)))
    if det / face <= 1e-12 * longest:
        raise InputError(f"cell is degenerate: det H = {det:.6g} with edges up to {longest:.6g}")


def _reducing_transform(H: np.ndarray, max_passes: int = 200) -> np.ndarray:
    """Unimodular U (det +1) whose columns of H U are Minkowski-reduced: the greedy
    algorithm of Semaev (2001) for three dimensions, the two shortest columns Gauss-reduced,
    then the third moved by the closest vector of their plane lattice, until it stops
    getting shorter (:meth:`Cell.reduced`)."""
    U = np.eye(3, dtype=np.int64)
    for _ in range(max_passes):
        U = U[:, np.argsort(np.einsum("ij,ij->j", H @ U, H @ U), kind="stable")]
        U[:, :2] = _gauss_reduced(H, U[:, :2])
        a, b, c = (H @ U).T
        gram = np.array([[a @ a, a @ b], [a @ b, b @ b]])
        x = np.linalg.solve(gram, [a @ c, b @ c])  # projection of c on the plane of a, b
        best, move = float(c @ c) * (1.0 - 1e-12), None
        for p in np.floor(x)[0] + np.arange(-1, 3):
            for q in np.floor(x)[1] + np.arange(-1, 3):
                w = c - p * a - q * b
                if float(w @ w) < best:
                    best, move = float(w @ w), (int(p), int(q))
        if move is None:
            break
        U[:, 2] -= move[0] * U[:, 0] + move[1] * U[:, 1]
    return _aligned(H, U)


def _aligned(H: np.ndarray, U: np.ndarray) -> np.ndarray:
    """U with its columns permuted and signed (det +1) so that each new cell vector is
    as close in direction to the old one of its place as can be (a cube stays I)."""
    old = H / np.linalg.norm(H, axis=0)
    new = H @ U
    cos = old.T @ (new / np.linalg.norm(new, axis=0))  # cos[k, m]: old k, new m
    best, choice = -np.inf, U
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1, -1), repeat=3):
            V = U[:, perm] * np.array(signs)
            score = sum(signs[k] * cos[k, perm[k]] for k in range(3))
            if round(np.linalg.det(V)) == 1 and score > best + 1e-12:
                best, choice = score, V
    return choice


def _gauss_reduced(H: np.ndarray, V: np.ndarray) -> np.ndarray:
    """Lagrange–Gauss reduction of the two columns H V (integer combinations V)."""
    V = V.copy()
    for _ in range(200):
        a, b = (H @ V).T
        if b @ b < a @ a:
            V = V[:, ::-1].copy()
            a, b = b, a
        q = round(float(a @ b) / float(a @ a))
        if q == 0:
            break
        V[:, 1] -= q * V[:, 0]
    return V


def _kind_of(H: np.ndarray) -> str:
    """``cube``, ``orthorhombic`` or ``triclinic``."""
    if np.count_nonzero(H - np.diag(np.diag(H))):
        return "triclinic"
    d = np.diag(H)
    return "cube" if d[0] == d[1] == d[2] else "orthorhombic"


def as_cell(value: object) -> Cell:
    """``value`` as a :class:`Cell` (itself if it is one)."""
    return value if isinstance(value, Cell) else Cell(value)


@dataclass(frozen=True)
class ReducedFrame:
    """Centres of a skewed cell H moved into its reduced cell H' = H U (:meth:`Cell.reduced`).

    A search in the reduced cell finds branch vectors d = x'_j + H' k' − x'_i with
    x' = x − H' f; in H's basis the shift is k = U (k' − f_j + f_i) (:meth:`shifts`).

    Attributes
    ----------
    cell : Cell
        H'.
    U : (3, 3) int64 ndarray
        H' = H U.
    f : (N, 3) ndarray
        Whole cells of H' moved per centre.
    positions : (N, 3) ndarray
        x', wrapped into H'.
    """

    cell: Cell
    U: np.ndarray
    f: np.ndarray
    positions: np.ndarray

    @classmethod
    def of(cls, cell: Cell, positions: np.ndarray) -> ReducedFrame | None:
        """The frame of ``positions`` in ``cell``, or None when the cell is reduced."""
        reduced, U = cell.reduced()
        if reduced is cell:
            return None
        f = np.floor(reduced.fractional(positions))
        return cls(reduced, U, f, positions - f @ reduced.matrix.T)

    def shifts(self, i: np.ndarray, j: np.ndarray, shift: np.ndarray) -> np.ndarray:
        """(m, 3) int8 shifts k in H's basis of pairs (i, j) found at shifts k' in H'."""
        k = (shift.astype(np.int64) - self.f[j].astype(np.int64) + self.f[i]) @ self.U.T
        if np.abs(k).max(initial=0) > np.iinfo(np.int8).max:
            raise InputError(
                "neighbours lie more than 127 cells away along the vectors of this skewed "
                f"cell ({self.cell.describe()} once reduced), and image shifts are stored "
                "as int8: give the reduced cell vectors (Cell.reduced)"
            )
        return k.astype(np.int8)


def positive_shifts(shifts: np.ndarray) -> np.ndarray:
    """(m,) bool: image shifts k whose first nonzero component is positive, one of each
    pair ±k (a particle's bar to its own image k is the one to −k); False for k = 0."""
    k = np.asarray(shifts).reshape(-1, 3)
    first = k[np.arange(k.shape[0]), np.argmax(k != 0, axis=1)]
    return first > 0


def shift_range(cell: Cell, cutoff: float) -> np.ndarray:
    """(3,) largest absolute shift k per cell vector for images within ``cutoff``: ⌈cutoff / w⌉."""
    return np.array([math.ceil(cutoff / w) for w in cell.widths], dtype=np.int64)


def parse_cell(text: str) -> Cell:
    """A :class:`Cell` from 1, 3 or 9 numbers separated by commas or spaces (``--cell``).

    ``"10"`` is a cube, ``"6,9,12"`` an orthorhombic cell, ``"ax ay az bx by bz cx cy cz"``
    the cell vectors a, b, c. InputError (a ValueError, so argparse reports it) otherwise.
    """
    words = str(text).replace(",", " ").split()
    try:
        values = [float(w) for w in words]
    except ValueError as err:
        raise InputError(f"cell {text!r}: expected 1, 3 or 9 numbers") from err
    if len(values) not in (1, 3, 9):
        raise InputError(
            f"cell {text!r}: expected 1 (cube), 3 (orthorhombic) or 9 numbers "
            f"(cell vectors a, b, c), got {len(values)}"
        )
    return Cell(values if len(values) > 1 else values[0])
