"""CSV tables of spheres (``.csv``, ``.tsv``): what spreadsheets, pandas and PFC exports give.

One sphere per row. The first row that is not a ``#`` line names the columns,
case-insensitive, units in brackets ignored (``x [m]``, ``Radius (mm)``):

- the centre: ``x y z`` (or ``pos_x pos_y pos_z``, ``pos.x``, ``position_x``, ...);
- the size: ``r``, ``rad`` or ``radius``, or ``d``, ``diam`` or ``diameter``;
- any other column (``id``, ``type``, ``mass``, ...) is ignored, and the rows keep the
  file's order.

Without a header row the table has exactly four columns, ``x y z r``. The separator is
the first of tab, ``;`` and ``,`` found on that first row; with a tab or ``;`` a decimal
comma (``1,5``, as European spreadsheets write it) is read as a decimal point. Fields may be
quoted. ``#`` lines before or between the rows are the header lines of the text format
(:mod:`micromacro.io.text`): ``# cell C``, ``# cell LX LY LZ`` or the 9 numbers of the
cell vectors, ``# n: N`` and ``# key: value`` metadata. Files without a cell line need
``cell=`` (``--cell``).

The writer writes ``# cell``, ``# n:`` and metadata lines, then ``x,y,z,r`` and the rows
at 17 significant digits (tabs for ``.tsv``): ``pandas.read_csv(path, comment="#")``
reads it back.
"""

from __future__ import annotations

import csv
import math
import os
import re
from pathlib import Path

import numpy as np

from micromacro.core.packing import Packing, packing_from_arrays, resolve_cell
from micromacro.errors import InputError
from micromacro.io.text import (
    _MISSING_CELL,
    _cell_value,
    _check_count,
    _Header,
    _header_line,
    _write_rows,
    read_utf8,
)
from micromacro.util import atomic_write

__all__ = ["read_csv", "write_csv", "COLUMN_NAMES"]

#: accepted column names (lower case, spaces and units removed) -> what they hold
COLUMN_NAMES: dict[str, str] = {
    **{f"{p}{a}": a for a in "xyz" for p in ("", "pos_", "pos.", "position_", "position.")},
    **dict.fromkeys(("r", "rad", "radius"), "radius"),
    **dict.fromkeys(("d", "diam", "diameter"), "diameter"),
}
_UNITS_RE = re.compile(r"\s*[\[(].*?[\])]\s*")
_SEPARATORS = ("\t", ";", ",")


def _separator(path: Path, lineno: int, line: str) -> str:
    """The separator of the table, from its first row."""
    for sep in _SEPARATORS:
        if sep in line:
            return sep
    raise InputError(
        f"{path}:{lineno}: no tab, ';' or ',' in the first row {line.strip()!r}; "
        "a table of spheres separated by spaces is the text format (.txt)"
    )


def _column_name(field: str) -> str:
    """A header field as :data:`COLUMN_NAMES` spells it: lower case, no units, no spaces."""
    return _UNITS_RE.sub("", field).strip().strip("\"'").lower().replace(" ", "_")


def _columns(
    path: Path, lineno: int, fields: list[str], sep: str
) -> tuple[list[int], float] | None:
    """Indices of x, y, z and the size column, and the size's factor to a radius (1 or
    1/2); None if ``fields`` are numbers (no header row)."""
    try:
        [_number(f, sep) for f in fields if f.strip()]
        return None
    except ValueError:
        pass
    found: dict[str, int] = {}
    for k, field in enumerate(fields):
        role = COLUMN_NAMES.get(_column_name(field))
        if role is not None and role in found:
            raise InputError(f"{path}:{lineno}: two columns give {role}: {fields!r}")
        if role is not None:
            found[role] = k
    if "radius" in found and "diameter" in found:
        raise InputError(f"{path}:{lineno}: both a radius and a diameter column; keep one")
    size = "radius" if "radius" in found else "diameter"
    missing = [c for c in ("x", "y", "z") if c not in found]
    if size not in found:
        missing.append("radius (or diameter)")
    if missing:
        raise InputError(
            f"{path}:{lineno}: no column for {', '.join(missing)} in the header {fields!r} "
            "(names: x, y, z and r/radius or d/diameter; units in brackets are ignored)"
        )
    factor = 1.0 if size == "radius" else 0.5
    return [found["x"], found["y"], found["z"], found[size]], factor


def _number(field: str, sep: str) -> float:
    """A field as a float (a decimal comma when the separator is ``;`` or a tab)."""
    text = field.strip()
    if sep != "," and "," in text and "." not in text:
        text = text.replace(",", ".")
    return float(text)


def _split(path: Path, text: str) -> tuple[_Header, list[int], list[list[str]], str]:
    """The ``#`` header of ``text``, the line numbers and fields of its other rows, and
    their separator."""
    header = _Header(path)
    numbers: list[int] = []
    lines: list[str] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if line.startswith("#"):
            header.add(lineno, line)
        elif line:
            numbers.append(lineno)
            lines.append(line)
    if not lines:
        return header, [], [], ","
    sep = _separator(path, numbers[0], lines[0])
    return header, numbers, list(csv.reader(lines, delimiter=sep)), sep


def _values(path: Path, numbers: list[int], rows: list[list[str]], sep: str) -> np.ndarray:
    """``(N, 4)`` x, y, z, radius of the rows (the first may be the header row)."""
    picked = _columns(path, numbers[0], rows[0], sep)
    factor = 1.0
    if picked is None:  # no header row: x y z r
        columns, first = [0, 1, 2, 3], 0
    else:
        (columns, factor), first = picked, 1
    out = np.empty((len(rows) - first, 4))
    for k in range(first, len(rows)):
        fields = rows[k]
        if picked is None:
            while fields and not fields[-1].strip():
                fields.pop()  # a trailing separator
            if len(fields) != 4:
                raise InputError(
                    f"{path}:{numbers[k]}: {len(fields)} column(s) and no header row naming "
                    "them; without one the columns are x, y, z, r (add a header such as "
                    "'id,x,y,z,radius')"
                )
        try:
            values = [_number(fields[c], sep) for c in columns]
        except (ValueError, IndexError):
            raise InputError(
                f"{path}:{numbers[k]}: expected numbers in the x, y, z and size columns, "
                f"got {sep.join(fields)!r}"
            ) from None
        if not all(math.isfinite(v) for v in values):
            raise InputError(f"{path}:{numbers[k]}: NaN or inf in {sep.join(fields)!r}")
        out[k - first] = values
    out[:, 3] *= factor
    return out


def read_csv(path: str | os.PathLike, cell: object | None = None) -> Packing:
    """Read a CSV table of spheres (see the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.csv`` or ``.tsv`` file (UTF-8, with or without a byte-order mark).
    cell : float, sequence of 3 or 9 numbers, (3, 3) array or Cell, optional
        The cell, if the file has no ``# cell`` line; if both are given they must agree.

    Returns
    -------
    Packing
        The spheres in the file's order, its ``# key: value`` lines in ``meta``.

    Raises
    ------
    InputError
        One line naming the file and line: no cell, a header without x, y, z or a size
        column, a row that is not numbers, NaN or inf, a count that differs from ``# n:``,
        and the checks of every packing (radii, coincident or far-outside centres).

    Examples
    --------
    >>> import os, tempfile
    >>> from micromacro.io.csv_table import read_csv
    >>> path = os.path.join(tempfile.mkdtemp(), "balls.csv")
    >>> with open(path, "w") as fh:
    ...     _ = fh.write("id,x [m],y [m],z [m],diameter [m]\\n1,0,0,0,2\\n2,2.5,2.5,2.5,2\\n")
    >>> read_csv(path, cell=5.0)
    Packing(n=2, cell=cube 5, radius=1, packing_fraction=0.0670)
    """
    path = Path(path)
    header, numbers, rows, sep = _split(path, read_utf8(path))
    file_cell = None if header.cell is None else _cell_value(header.cell)
    c = resolve_cell(path, file_cell, cell, missing=_MISSING_CELL)
    data = _values(path, numbers, rows, sep) if rows else np.empty((0, 4))
    if data.shape[0] == 0:
        raise InputError(f"{path}: no particles")
    _check_count(path, header.meta, data.shape[0])
    return packing_from_arrays(path, data[:, :3], data[:, 3], c, header.meta)


def write_csv(packing: Packing, path: str | os.PathLike, header: dict | None = None) -> None:
    """Write ``packing`` as a CSV table ``x,y,z,r`` (tabs for ``.tsv``), atomically.

    Parameters
    ----------
    packing : Packing
        The spheres.
    path : str or os.PathLike
        The file.
    header : dict, optional
        ``# key: value`` lines (default: ``packing.meta``), as the text format writes them.

    Returns
    -------
    None

    Examples
    --------
    >>> import os, tempfile
    >>> import micromacro as mm
    >>> from micromacro.io.csv_table import write_csv
    >>> path = os.path.join(tempfile.mkdtemp(), "pair.csv")
    >>> write_csv(mm.Packing([[0, 0, 0], [2.5, 2.5, 2.5]], cell=5.0, radius=1.0), path)
    >>> print(open(path).read())
    # cell 5.0
    # n: 2
    x,y,z,r
    0,0,0,1
    2.5,2.5,2.5,1
    <BLANKLINE>
    """
    path = Path(path)
    sep = "\t" if path.suffix.lower() == ".tsv" else ","
    meta = dict(packing.meta if header is None else header)
    cell = " ".join(repr(v) for v in packing.cell.header_values())
    lines = [f"# cell {cell}", f"# n: {packing.n}"]
    lines += [_header_line(path, k, v) for k, v in meta.items() if k not in ("n", "source", "cell")]
    body = np.empty((packing.n, 4))
    body[:, :3] = packing.positions
    body[:, 3] = np.asarray(packing.radii)
    try:
        with atomic_write(path, "w") as fh:
            fh.write("\n".join([*lines, sep.join("xyzr")]) + "\n")
            _write_rows(fh, body, sep)
    except OSError as err:
        raise InputError(f"{path}: cannot write ({err.strerror or err})") from err
