"""Packing files: one module per format, one registry (:func:`read_any`, :func:`write_any`).

========================  ==========  ==========================================
extension                 format      module
========================  ==========  ==========================================
``.txt .dat .xyzr``       text        :mod:`micromacro.io.text` (``x y z r``, ``# cell C``)
``.data .lmp .lammps``    lammps      :mod:`micromacro.io.lammps` (``atom_style sphere``)
``.dump .lammpstrj``      dump        :mod:`micromacro.io.lammps_dump` (``dump custom``)
``.csv .tsv``             csv         :mod:`micromacro.io.csv_table` (named columns)
``.xyz .extxyz``          extxyz      :mod:`micromacro.io.extxyz` (OVITO, ASE)
``.vtp``                  vtp         :mod:`micromacro.io.vtk` (through ``vtk``)
``.vtu``                  vtu         :mod:`micromacro.io.vtk` (through ``meshio``)
========================  ==========  ==========================================

Every writer is atomic (the file appears complete or not at all); everything read is
validated by the checks of :mod:`micromacro.core.packing`; problems raise
:class:`~micromacro.errors.InputError` with a one-line message.
:func:`read_packing` (re-exported as :func:`micromacro.read_packing`) is :func:`read_any`
with unknown extensions read as text; :func:`write_packing` (:func:`micromacro.write_packing`)
writes the text format. The core (:mod:`micromacro.core`) never imports this package.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from pathlib import Path

from micromacro.core.packing import Packing
from micromacro.errors import InputError

__all__ = [
    "FORMATS",
    "kind_of",
    "sniff",
    "read_any",
    "write_any",
    "read_packing",
    "write_packing",
    "READERS",
    "WRITERS",
]

#: extension -> format name
FORMATS: dict[str, str] = {
    **{e: "text" for e in (".txt", ".dat", ".xyzr")},
    **{e: "lammps" for e in (".data", ".lmp", ".lammps")},
    **{e: "dump" for e in (".dump", ".lammpstrj")},
    **{e: "csv" for e in (".csv", ".tsv")},
    **{e: "extxyz" for e in (".xyz", ".extxyz")},
    ".vtp": "vtp",
    ".vtu": "vtu",
}


def _readers() -> dict[str, Callable[..., Packing]]:
    from micromacro.io.csv_table import read_csv
    from micromacro.io.extxyz import read_extxyz
    from micromacro.io.lammps import read_lammps
    from micromacro.io.lammps_dump import read_dump
    from micromacro.io.text import read_text
    from micromacro.io.vtk import read_vtp, read_vtu

    return {
        "text": read_text,
        "lammps": read_lammps,
        "dump": read_dump,
        "csv": read_csv,
        "extxyz": read_extxyz,
        "vtp": read_vtp,
        "vtu": read_vtu,
    }


def _writers() -> dict[str, Callable[..., None]]:
    from micromacro.io.csv_table import write_csv
    from micromacro.io.extxyz import write_extxyz
    from micromacro.io.lammps import write_lammps
    from micromacro.io.lammps_dump import write_dump
    from micromacro.io.text import write_text
    from micromacro.io.vtk import write_vtp, write_vtu

    return {
        "text": write_text,
        "lammps": write_lammps,
        "dump": write_dump,
        "csv": write_csv,
        "extxyz": write_extxyz,
        "vtp": write_vtp,
        "vtu": write_vtu,
    }


READERS = _readers()
WRITERS = _writers()


def kind_of(path: str | os.PathLike, default: str | None = None) -> str:
    """Format name of ``path`` by its extension (:data:`FORMATS`).

    Parameters
    ----------
    path : str or os.PathLike
        A packing file name (it need not exist).
    default : str, optional
        The format of unknown extensions; without it they are an error.

    Returns
    -------
    str
        ``"text"``, ``"lammps"``, ``"dump"``, ``"csv"``, ``"extxyz"``, ``"vtp"`` or
        ``"vtu"`` (or ``default``).

    Raises
    ------
    InputError
        An unknown extension and no ``default``; the message names the known ones.

    Examples
    --------
    >>> from micromacro.io import kind_of
    >>> kind_of("pack.TXT"), kind_of("pack.data"), kind_of("pack.bin", default="text")
    ('text', 'lammps', 'text')
    >>> kind_of("pack.bin")
    Traceback (most recent call last):
    ...
    micromacro.errors.InputError: pack.bin: unknown packing format '.bin'; use one of .csv, .dat, .data, .dump, .extxyz, .lammps, .lammpstrj, .lmp, .tsv, .txt, .vtp, .vtu, .xyz, .xyzr
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext in FORMATS:
        return FORMATS[ext]
    if default is not None:
        return default
    raise InputError(
        f"{path}: unknown packing format {ext or '(no extension)'!r}; "
        f"use one of {', '.join(sorted(FORMATS))}"
    )


def read_any(
    path: str | os.PathLike, cell: object | None = None, *, default: str | None = None
) -> Packing:
    """Read a packing, format by extension (``default`` for unknown extensions, else an error).

    Parameters
    ----------
    path : str or os.PathLike
        The packing file.
    cell : float, sequence of 3 or 9 numbers, (3, 3) array or Cell, optional
        The cell of files without one (YADE text, plain .vtu); if both are present
        they must agree.
    default : str, optional
        The format of unknown extensions (:func:`kind_of`).

    Returns
    -------
    Packing
        The spheres, with the file's header in ``meta``.

    Raises
    ------
    InputError
        An unknown extension, no such file, a directory, a file that does not parse,
        no cell or one that disagrees with ``cell``.

    See Also
    --------
    read_packing : unknown extensions read as text.
    write_any : the inverse.

    Examples
    --------
    >>> import os, tempfile
    >>> import micromacro as mm
    >>> from micromacro.io import read_any, write_any
    >>> path = os.path.join(tempfile.mkdtemp(), "pair.data")
    >>> write_any(mm.Packing([[0, 0, 0], [2.5, 2.5, 2.5]], cell=5.0, radius=1.0), path)
    >>> read_any(path)
    Packing(n=2, cell=cube 5, radius=1, packing_fraction=0.0670)
    >>> read_any(path + ".bin")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    micromacro.errors.InputError: ...pair.data.bin: unknown packing format '.bin'; use one of ...
    """
    path = _path(path)
    kind = kind_of(path, default)
    if path.is_dir():
        raise InputError(f"{path}: is a directory, not a packing file")
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.suffix.lower() not in FORMATS:
        kind = sniff(path, kind)
    return READERS[kind](path, cell=cell)


_ATOM_COUNT_RE = re.compile(r"^\s*\d+\s+atoms\s*(#.*)?$")


def sniff(path: str | os.PathLike, default: str) -> str:
    """The format of a file whose extension says nothing, by its first lines.

    LAMMPS names its files ``data.NAME`` and ``dump.NAME``, so their extension is any
    word: a first line ``ITEM: ...`` is a dump, an ``N atoms`` line among the first 60
    (after the title line) a data file; anything else is ``default``.

    Parameters
    ----------
    path : str or os.PathLike
        An existing file.
    default : str
        The format otherwise (:data:`FORMATS`' names).

    Returns
    -------
    str
        ``"dump"``, ``"lammps"`` or ``default``.

    Examples
    --------
    >>> import os, tempfile
    >>> from micromacro.io import sniff
    >>> path = os.path.join(tempfile.mkdtemp(), "data.crack")
    >>> _ = open(path, "w").write("LAMMPS data file\\n\\n150 atoms\\n")
    >>> sniff(path, "text")
    'lammps'
    """
    try:
        with open(path, "rb") as fh:
            head = fh.read(1 << 14).decode("utf-8", "replace").splitlines()[:60]
    except OSError:
        return default
    lines = [line.strip() for line in head]
    first = next((line for line in lines if line), "")
    if first.startswith("ITEM:"):
        return "dump"
    if any(_ATOM_COUNT_RE.match(line) for line in lines[1:]):
        return "lammps"
    return default


def write_any(packing: Packing, path: str | os.PathLike) -> None:
    """Write ``packing`` atomically, format by extension (:data:`FORMATS`).

    Parameters
    ----------
    packing : Packing
        The spheres.
    path : str or os.PathLike
        The file; its extension picks the writer.

    Returns
    -------
    None

    Raises
    ------
    InputError
        An unknown extension, or a packing the format cannot hold.

    See Also
    --------
    read_any : the inverse.

    Examples
    --------
    >>> import os, tempfile
    >>> import micromacro as mm
    >>> from micromacro.io import read_any, write_any
    >>> path = os.path.join(tempfile.mkdtemp(), "pair.txt")
    >>> write_any(mm.Packing([[0, 0, 0], [2.5, 2.5, 2.5]], cell=5.0, radius=1.0), path)
    >>> read_any(path).n
    2
    """
    _check_packing(packing, path)
    WRITERS[kind_of(path)](packing, path)


def read_packing(path: str | os.PathLike, cell: object | None = None) -> Packing:
    """Read a packing file of any supported format (:data:`FORMATS`).

    The format comes from the extension; unknown extensions are read as ``x y z r``
    text with a ``# cell`` header (:mod:`micromacro.io.text`).

    Parameters
    ----------
    path : str or os.PathLike
        The packing file.
    cell : float, sequence of 3 or 9 numbers, (3, 3) array or Cell, optional
        The cell (anything :class:`~micromacro.core.cell.Cell` takes) for files without
        one (YADE's ``export.text``); if both are present they must agree.

    Returns
    -------
    Packing
        The spheres, with ``meta`` holding the file's ``# key: value`` header lines and
        the ``source`` path.

    Raises
    ------
    InputError
        With a one-line message on any problem: no such file, a directory, a file that
        does not parse, no cell (or one that disagrees with ``cell``), bad positions or
        radii (:class:`~micromacro.core.packing.Packing`).

    See Also
    --------
    write_packing : the inverse.
    micromacro.io.text.read_text : the ``x y z r`` text format.

    Examples
    --------
    >>> import os, tempfile
    >>> import micromacro as mm
    >>> path = os.path.join(tempfile.mkdtemp(), "pair.txt")
    >>> mm.write_packing(mm.Packing([[0, 0, 0], [2.5, 2.5, 2.5]], cell=5.0, radius=1.0), path)
    >>> pair = mm.read_packing(path)
    >>> pair
    Packing(n=2, cell=cube 5, radius=1, packing_fraction=0.0670)
    >>> pair.positions.tolist()
    [[0.0, 0.0, 0.0], [2.5, 2.5, 2.5]]
    >>> mm.read_packing(path + ".missing")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    micromacro.errors.InputError: ...pair.txt.missing: no such file
    """
    return read_any(path, cell=cell, default="text")


def write_packing(packing: Packing, path: str | os.PathLike, header: dict | None = None) -> None:
    """Write ``packing`` atomically, format by extension; ``x y z r`` text by default.

    The inverse of :func:`read_packing`: the known extensions of :data:`FORMATS` pick
    their writer (``.data``/``.lmp`` LAMMPS data, ``.dump``/``.lammpstrj`` LAMMPS dump,
    ``.csv``/``.tsv`` tables, ``.xyz``/``.extxyz`` extended XYZ, ``.vtp``, ``.vtu``), every
    other one the text format (``x y z r`` with a ``# cell`` line, :mod:`micromacro.io.text`).

    Parameters
    ----------
    packing : Packing
        The spheres to write.
    path : str or os.PathLike
        The file; written to a temporary file beside it and renamed, so a reader never
        sees half a file.
    header : dict, optional
        Text format only: written as ``# key: value`` comments (default:
        ``packing.meta``); see :func:`micromacro.io.text.write_text`.

    Returns
    -------
    None

    Raises
    ------
    InputError
        A path that cannot be written (no such folder, a directory), a ``header`` for a
        format other than text, a header key the text reader would not read back.

    See Also
    --------
    read_packing : the inverse; reads every format of :data:`FORMATS`.

    Examples
    --------
    >>> import os, tempfile
    >>> import micromacro as mm
    >>> pair = mm.Packing([[0, 0, 0], [2.5, 2.5, 2.5]], cell=5.0, radius=1.0)
    >>> path = os.path.join(tempfile.mkdtemp(), "pair.txt")
    >>> mm.write_packing(pair, path, header={"note": "two spheres"})
    >>> print(open(path).read(), end="")
    # micromacro packing: x y z r
    # cell 5.0
    # n: 2
    # note: two spheres
    0 0 0 1
    2.5 2.5 2.5 1
    """
    from micromacro.io.text import write_text

    _check_packing(packing, path)
    kind = kind_of(path, default="text")
    if kind != "text":
        if header is not None:
            raise InputError(
                f"{path}: header is written by the text format only, not {kind}; "
                "put it in packing.meta or write a .txt file"
            )
        WRITERS[kind](packing, path)
        return
    if header is not None and not isinstance(header, dict):
        raise InputError(f"header must be a dict of '# key: value' lines, got {header!r:.60}")
    write_text(packing, path, header=header)


def _path(path: object) -> Path:
    """``path`` as a Path; InputError naming it otherwise (not a TypeError from pathlib)."""
    if not isinstance(path, (str, os.PathLike)):
        raise InputError(f"path must be a file name (str or os.PathLike), got {path!r:.60}")
    return Path(path)


def _check_packing(packing: object, path: object) -> None:
    """InputError unless ``packing`` is a Packing and ``path`` a file name."""
    if not isinstance(packing, Packing):
        raise InputError(
            f"packing must be a micromacro.Packing (write_packing(packing, path)), got "
            f"{type(packing).__name__}"
        )
    _path(path)
