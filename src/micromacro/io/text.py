"""The ``x y z r`` text format (``.txt``, ``.dat``, ``.xyzr``, and any unknown extension).

One sphere per line, ``x y z r``, as YADE's ``export.text`` writes it (or
``x y z r clumpId``, as YADE's ``SpherePack.save`` does; the clump id is ignored), plus
header lines: ``# cell C`` (a cube), ``# cell LX LY LZ`` (orthorhombic) or
``# cell ax ay az bx by bz cx cy cz`` (the cell vectors a, b, c one after another, the
columns of YADE's ``O.cell.hSize``) gives the cell, as does YADE's
``##PERIODIC:: LX LY LZ``; ``# n: N`` the number of spheres (checked when present),
other ``# key: value`` lines are kept as metadata and other ``#`` lines are comments.
Files without a cell line need ``cell=``. Centres slightly outside the cell are wrapped
into it with a warning; far outside (or overlapping heavily once wrapped) is an error
(:func:`~micromacro.core.packing.packing_from_arrays`).

Files over a megabyte are read vectorised (comments cut once, numbers parsed by
pyarrow, bit-identical to ``float()``); the line-by-line reader remains the reference,
and any file the fast path declines or finds damaged is read by it, so every error
message and ``file:line`` is the reference's.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import numpy as np

from micromacro.core.cell import Cell
from micromacro.core.packing import Packing, packing_from_arrays, resolve_cell
from micromacro.errors import InputError
from micromacro.util import atomic_write

__all__ = ["read_text", "write_text"]

_FLOAT = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?(?:nan|inf|infinity)"
_NUMBERS_RE = re.compile(r"^(?:" + _FLOAT + r")(?:[\s,]+(?:" + _FLOAT + r"))*$", re.IGNORECASE)
#: ``# cell`` then its words (numbers, or words that mean to be: up to three non-numbers)
_CELL_WORD_RE = re.compile(r"^#\s*cell(?:\s*[:=]\s*|\s+)(\S.*?)\s*$", re.IGNORECASE)
#: YADE's ``SpherePack.save``: ``##PERIODIC:: LX LY LZ``
_PERIODIC_RE = re.compile(r"^##PERIODIC::\s*(.*?)\s*$")
_META_RE = re.compile(r"^#\s*([A-Za-z_][\w.-]*)\s*:\s*(.*?)\s*$")

_MISSING_CELL = (
    "no '# cell' line; add one ('# cell C', '# cell LX LY LZ' or the 9 numbers of the cell "
    "vectors a, b, c) or pass the cell (--cell C, --cell LX,LY,LZ or --cell with 9 numbers)"
)

#: texts this long go to the vectorised reader (shorter ones parse faster than pyarrow imports)
_FAST_MIN_CHARS = 1 << 20
#: characters that split lines or words for ``str.splitlines``/``str.split`` besides LF,
#: CR LF, space and tab: text with one is left to the line-by-line reader
_ODD_ASCII = "\v\f\x1c\x1d\x1e\x1f"
_ODD_UNICODE = "\x85\u2028\u2029"
#: rows per formatting call of :func:`_write_rows`
_WRITE_ROWS = 8192


class _Header:
    """What the ``#`` lines of a text file say: the cell edge and the metadata."""

    def __init__(self, path: Path):
        self.path = path
        self.cell: list[float] | None = None
        self.cell_line = 0
        self.meta: dict[str, str] = {}

    def add(self, lineno: int, line: str) -> None:
        """Take one ``#`` line: a cell line, a ``key: value`` line or a comment."""
        periodic = _PERIODIC_RE.match(line)
        word = periodic or _CELL_WORD_RE.match(line)
        if word:
            text = word.group(1)
            if _NUMBERS_RE.match(text):
                self._cell(lineno, [float(g) for g in text.replace(",", " ").split()])
                return
            words = text.replace(",", " ").split()
            numeric = sum(bool(_NUMBERS_RE.match(w)) for w in words)
            if len(words) > 3 and 2 * numeric >= len(words):  # 9 numbers with a typo
                bad = next(w for w in words if not _NUMBERS_RE.match(w))
                raise InputError(
                    f"{self.path}:{lineno}: the cell line {text!r}: {bad!r} is not a number "
                    "(expected '# cell C', '# cell LX LY LZ' or 9 numbers a, b, c)"
                )
            if periodic or len(words) <= 3:
                raise InputError(
                    f"{self.path}:{lineno}: the cell {text!r} is not a number "
                    "(expected '# cell C', '# cell LX LY LZ' or 9 numbers a, b, c)"
                )
        m = _META_RE.match(line)
        if m:
            self.meta[m.group(1)] = m.group(2)

    def _cell(self, lineno: int, values: list[float]) -> None:
        if self.cell is not None:
            raise InputError(
                f"{self.path}:{lineno}: a second '# cell' line (the first is line "
                f"{self.cell_line}); give the cell once"
            )
        if len(values) not in (1, 3, 9):
            raise InputError(
                f"{self.path}:{lineno}: a cell line has 1 (cube), 3 (orthorhombic) or 9 numbers "
                f"(cell vectors a, b, c), got {len(values)}"
            )
        try:
            Cell(values if len(values) > 1 else values[0])
        except InputError as err:
            raise InputError(f"{self.path}:{lineno}: {err}") from err
        self.cell, self.cell_line = values, lineno


def _row(path: Path, lineno: int, raw: str) -> list[float]:
    """The four numbers x y z r of one sphere line (a fifth, YADE's clump id, is dropped)."""
    parts = raw.split("#", 1)[0].split()
    expected = "expected 'x y z r' (or YADE's 'x y z r clumpId')"
    try:
        values = [float(p) for p in parts]
    except ValueError as err:
        raise InputError(f"{path}:{lineno}: {expected}, got {raw.strip()!r}") from err
    if len(values) == 5 and not float(values[4]).is_integer():
        raise InputError(
            f"{path}:{lineno}: {expected}: the fifth value {parts[4]!r} is not an integer clump id"
        )
    if len(values) == 5:
        values = values[:4]
    if len(values) != 4:
        raise InputError(f"{path}:{lineno}: {expected}, got {len(values)} value(s)")
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"{path}:{lineno}: NaN or inf in {raw.strip()!r}")
    return values


def _parse_lines(path: Path, text: str) -> tuple[_Header, list[list[float]]]:
    """Header and sphere rows of the file's text, line by line: the reference reader.

    It defines what the format accepts and every error message; :func:`_parse_fast`
    must give the same header and rows wherever it gives any.
    """
    header = _Header(path)
    rows: list[list[float]] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            header.add(lineno, line)
        else:
            rows.append(_row(path, lineno, raw))
    return header, rows


def _plain_lines(text: str) -> str | None:
    """``text`` with CRLF as LF, or None if it has a line break or space besides LF, space
    and tab that ``str.splitlines``/``str.split`` would see (lone CR, VT, FF, U+2028, ...)."""
    if "\r" in text:
        text = text.replace("\r\n", "\n")
        if "\r" in text:
            return None
    odd = _ODD_ASCII if text.isascii() else _ODD_ASCII + _ODD_UNICODE
    return None if any(c in text for c in odd) else text


def _cut_comments(path: Path, text: str) -> tuple[_Header, str] | None:
    """The header of ``text`` (LF lines only) and the text with every ``#`` comment cut out.

    Comment lines become empty lines and trailing comments are cut with the spaces
    before them, so line ``k`` of the result holds the numbers of line ``k``. None if a
    header line is refused: :func:`_parse_lines` then reports the first error in order.
    """
    header = _Header(path)
    pieces: list[str] = []
    done = 0  # text[done:] is not copied yet
    lineno, counted = 1, 0  # lineno is the line of text[counted]
    at = text.find("#")
    while at >= 0:
        start = text.rfind("\n", 0, at) + 1
        end = text.find("\n", at)
        end = len(text) if end < 0 else end
        before = text[start:at]
        if before.strip():  # a sphere line with a trailing comment
            cut = start + len(before.rstrip())
        else:
            lineno += text.count("\n", counted, start)
            counted, cut = start, start
            try:
                header.add(lineno, text[start:end].strip())
            except InputError:
                return None
        pieces.append(text[done:cut])
        done = end
        at = text.find("#", end)
    pieces.append(text[done:])
    return header, "".join(pieces)


def _csv_rows(data: str) -> np.ndarray:
    """The rows of ``data`` by Arrow's CSV reader, split at each space (at each tab if there
    is no space); ValueError if a line is not four numbers that way (two spaces in a row,
    spaces at its start, a spaces-only line, ...) or any is not a number.

    Arrow trims spaces and tabs around each field, as ``str.split`` would.
    """
    import pyarrow as pa
    import pyarrow.csv as pcsv

    sep = " " if " " in data else "\t"
    names = ["x", "y", "z", "r"]
    table = pcsv.read_csv(
        pa.BufferReader(data.encode("ascii")),
        read_options=pcsv.ReadOptions(column_names=names, use_threads=False),
        parse_options=pcsv.ParseOptions(
            delimiter=sep, quote_char=False, double_quote=False, escape_char=False
        ),
        convert_options=pcsv.ConvertOptions(
            column_types=dict.fromkeys(names, pa.float64()),
            null_values=[],
            strings_can_be_null=False,
            quoted_strings_can_be_null=False,
        ),
    )
    if any(col.null_count for col in table.columns):
        raise ValueError("empty field")
    return np.column_stack([_float64_values(col.chunks) for col in table.columns])


def _float64_values(chunks) -> np.ndarray:
    """The values of float64 Arrow arrays without nulls, through their buffers (Arrow's
    ``to_numpy`` imports pandas, 0.5 s)."""
    parts = [
        np.frombuffer(c.buffers()[1], dtype=np.float64)[c.offset : c.offset + len(c)]
        for c in chunks
    ]
    return np.concatenate(parts) if parts else np.empty(0)


def _split_rows(data: str) -> np.ndarray:
    """The rows of ``data`` (any runs of spaces and tabs) by Arrow's string kernels;
    ValueError if any non-blank line is not four numbers."""
    import pyarrow as pa
    import pyarrow.compute as pc

    lines = pc.split_pattern(pa.array([data], type=pa.large_string()), "\n").flatten()
    lines = pc.ascii_trim_whitespace(lines)
    lines = lines.filter(pc.greater(pc.binary_length(lines), 0))
    tokens = pc.ascii_split_whitespace(lines)
    if not np.all(pc.list_value_length(tokens).to_numpy(zero_copy_only=False) == 4):
        raise ValueError("a line without four numbers")
    values = pc.cast(tokens.flatten(), pa.float64())
    return _float64_values([values]).reshape(-1, 4)


def _parse_fast(path: Path, text: str) -> tuple[_Header, np.ndarray] | None:
    """What :func:`_parse_lines` gives, vectorised, or None if ``text`` is not the common
    case (an error, NaN/inf, no spheres, unusual characters) and needs the reference.

    Comments are cut by :func:`_cut_comments`; the numbers are parsed by Arrow
    (``fast_float``: correctly rounded like ``float()``, so bit-identical), by its CSV
    reader when one space or tab separates them, else by its whitespace split.
    """
    plain = _plain_lines(text)
    cut = None if plain is None else _cut_comments(path, plain)
    if cut is None or not cut[1].isascii():
        return None
    header, data = cut
    for reader in (_csv_rows, _split_rows):
        try:
            rows = reader(data)
        except ValueError:  # pyarrow.ArrowInvalid is a ValueError
            continue
        if rows.shape[0] == 0 or not np.all(np.isfinite(rows)):
            return None
        return header, rows
    return None


def _parse(path: Path, text: str) -> tuple[_Header, np.ndarray]:
    """Header and ``(N, 4)`` sphere rows: :func:`_parse_fast` for big files, else (and on
    any problem, for its exact message) :func:`_parse_lines`."""
    if len(text) >= _FAST_MIN_CHARS:
        fast = _parse_fast(path, text)
        if fast is not None:
            return fast
    header, rows = _parse_lines(path, text)
    return header, np.asarray(rows, dtype=np.float64).reshape(-1, 4)


def _check_count(path: Path, meta: dict[str, str], found: int) -> None:
    """A ``# n: N`` header line must match the number of sphere lines."""
    if "n" not in meta:
        return
    try:
        expected = int(meta["n"])
    except ValueError as err:
        raise InputError(f"{path}: '# n: {meta['n']}' is not a whole number") from err
    if expected != found:
        raise InputError(
            f"{path}: the header says n: {expected} but the file has {found} sphere line(s) "
            "(truncated or edited?)"
        )


def read_utf8(path: Path) -> str:
    """The text of a packing file, UTF-8 with or without a byte-order mark (Windows editors
    and spreadsheets write one); InputError if it cannot be read."""
    try:
        return path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: cannot read ({err.__class__.__name__}: {err})") from err


def read_text(path: str | os.PathLike, cell: object | None = None) -> Packing:
    """Read the ``x y z r`` text format (see the module docstring).

    The file is UTF-8 (ASCII), with or without a byte-order mark. Raises
    :class:`InputError` with a one-line message on any problem (unreadable file, no,
    two or a non-numeric cell line, malformed line, NaN/inf, a sphere count that
    differs from ``# n:``, bad radii, coincident centres).
    """
    path = Path(path)
    text = read_utf8(path)
    if not text.strip():
        raise InputError(f"{path}: the file is empty")
    header, data = _parse(path, text)
    if data.shape[0] == 0:
        raise InputError(f"{path}: no particles (only '#' lines)")
    file_cell = None if header.cell is None else _cell_value(header.cell)
    c = resolve_cell(path, file_cell, cell, missing=_MISSING_CELL)
    _check_count(path, header.meta, data.shape[0])
    _check_ids(path, data)
    return packing_from_arrays(path, data[:, :3], data[:, 3], c, header.meta)


def _check_ids(path: Path, data: np.ndarray) -> None:
    """InputError when the first column counts 0, 1, 2, ... or 1, 2, 3, ...: particle ids,
    read as x (an ``id x y z r`` file, its r taken for YADE's clump id when whole)."""
    n = data.shape[0]
    first = data[:, 0]
    if n >= 3 and (
        np.array_equal(first, np.arange(n)) or np.array_equal(first, np.arange(1, n + 1))
    ):
        raise InputError(
            f"{path}: the first column counts {first[0]:g}, {first[1]:g}, {first[2]:g}, ...: "
            "particle ids, not x; the text format is 'x y z r' (YADE's clump id comes last): "
            "drop the id column, or use a CSV table with a header row such as "
            "'id,x,y,z,radius' (.csv)"
        )


def _cell_value(values: list[float]) -> object:
    """What :class:`~micromacro.core.cell.Cell` takes for a cell line's numbers."""
    return values[0] if len(values) == 1 else values


def _write_rows(fh, body: np.ndarray, sep: str = " ") -> None:
    """``body`` as ``%.17g`` lines, byte for byte what ``np.savetxt(fh, body, fmt="%.17g",
    delimiter=sep)`` writes: each chunk of rows goes to ``np.savetxt`` as one long row with
    a format of that many lines, one Python formatting call per chunk instead of per row."""
    line = sep.join(["%.17g"] * body.shape[1])
    for start in range(0, body.shape[0], _WRITE_ROWS):
        chunk = body[start : start + _WRITE_ROWS]
        np.savetxt(fh, chunk.reshape(1, -1), fmt="\n".join([line] * chunk.shape[0]))


def _header_line(path: Path, key: object, value: object) -> str:
    """``# key: value``; nested values, None, booleans and texts with a line break as
    one-line JSON (a raw line break would end the comment and start a data line).
    InputError for a key the reader would not read back (:data:`_META_RE`)."""
    line = f"# {key}: "
    if not isinstance(key, str) or not _META_RE.match(line):
        raise InputError(
            f"{path}: header key {key!r} cannot be read back: keys are words of letters, "
            "digits, '_', '.' and '-' that start with a letter or '_'"
        )
    if isinstance(value, (dict, list, tuple, bool)) or value is None:
        value = json.dumps(value, sort_keys=True, default=str)
    elif str(value) and str(value).splitlines() != [str(value)]:
        value = json.dumps(str(value))
    return line + str(value)


def write_text(packing: Packing, path: str | os.PathLike, header: dict | None = None) -> None:
    """Write ``packing`` as ``x y z r`` text with ``# cell C`` and ``# n: N`` lines, atomically.

    ``header`` (default: ``packing.meta``) is written as ``# key: value`` comments,
    nested values (and texts with a line break) as one-line JSON. Values round-trip
    exactly (17 significant digits). InputError for a key that would not read back.
    """
    path = Path(path)
    meta = dict(packing.meta if header is None else header)
    cell = " ".join(repr(v) for v in packing.cell.header_values())
    lines = ["# micromacro packing: x y z r", f"# cell {cell}", f"# n: {packing.n}"]
    for key, value in meta.items():
        if key in ("n", "source", "cell"):
            continue
        lines.append(_header_line(path, key, value))
    body = np.empty((packing.n, 4))
    body[:, :3] = packing.positions
    body[:, 3] = np.asarray(packing.radii)
    try:
        with atomic_write(path, "w") as fh:
            fh.write("\n".join(lines) + "\n")
            _write_rows(fh, body)
    except OSError as err:
        raise InputError(f"{path}: cannot write ({err.strerror or err})") from err
