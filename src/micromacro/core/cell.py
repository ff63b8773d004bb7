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

import math
from dataclasses import dataclass

import numpy as np

from micromacro.errors import InputError

__all__ = [
    "Cell",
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


def _kind_of(H: np.ndarray) -> str:
    """``cube``, ``orthorhombic`` or ``triclinic``."""
    if np.count_nonzero(H - np.diag(np.diag(H))):
        return "triclinic"
    d = np.diag(H)
    return "cube" if d[0] == d[1] == d[2] else "orthorhombic"


def as_cell(value: object) -> Cell:
    """``value`` as a :class:`Cell` (itself if it is one)."""
    return value if isinstance(value, Cell) else Cell(value)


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
