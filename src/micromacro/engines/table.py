"""The per-link table: every link of a packing with its cross-section and stiffnesses.

One row per link i→j (i < j), the link made by :func:`micromacro.links` (L ≤ f·(R_i + R_j),
eq. 1 and 21): ``i``, ``j``, the image shift ``kx, ky, kz`` of particle j (branch vector
x_j + k·C − x_i), the initial length ``L0``, the cross-section ``A`` of the area rule and
the link stiffnesses of eq. (3–4) as force per relative displacement,
``kn = k_N·A/L0`` and ``ks = k_S·A/L0``. Any engine or script can read it (Parquet with the
model in its key-value metadata, and the same columns as CSV). The link rule (where the
shear displacement is measured and the forces applied) is not in the table: the engine
must implement the rule named in the metadata (:mod:`micromacro.core.rules`).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd

from micromacro._version import __version__
from micromacro.core.network import LinkNetwork
from micromacro.errors import InputError
from micromacro.util import atomic_write

__all__ = ["TABLE_COLUMNS", "link_table", "write_table", "table_paths"]

#: the columns of the table, in order
TABLE_COLUMNS = ("i", "j", "kx", "ky", "kz", "L0", "A", "kn", "ks")


def link_table(net: LinkNetwork, kn: float, ks: float) -> pd.DataFrame:
    """The table of the links of ``net`` with k_N = ``kn``, k_S = ``ks`` (module docstring).

    Parameters
    ----------
    net : LinkNetwork
        The links (:func:`micromacro.links`).
    kn, ks : float
        The link stiffnesses k_N, k_S (eq. 3–4, a modulus).

    Returns
    -------
    pandas.DataFrame
        One row per link, the columns :data:`TABLE_COLUMNS`: ``i``, ``j``, the image
        shift ``kx ky kz`` of j, ``L0``, ``A`` and ``kn = k_N·A/L0``, ``ks = k_S·A/L0``.

    Examples
    --------
    >>> import numpy as np
    >>> import micromacro as mm
    >>> from micromacro.engines import link_table
    >>> grid = np.indices((3, 3, 3)).reshape(3, -1).T * 2.0
    >>> net = mm.links(mm.Packing(grid, cell=6.0, radius=1.0), rint_ratio=1.1)
    >>> table = link_table(net, kn=2.0, ks=0.5)
    >>> table.shape, table.iloc[0].round(4).tolist()
    ((81, 9), [0.0, 1.0, 0.0, 0.0, 0.0, 2.0, 3.1416, 3.1416, 0.7854])
    """
    from micromacro.core.checks import check_stiffnesses

    if not isinstance(net, LinkNetwork):
        raise InputError(
            f"link_table needs a LinkNetwork (micromacro.links(packing, ...)), got "
            f"{type(net).__name__}"
        )
    kn, ks = check_stiffnesses(kn, ks)
    factor = np.asarray(net.stiffness_factor, float)  # A/L (A/(R_i + R_j) for pfc-pbond)
    shift = np.asarray(net.shift, dtype=np.int64).reshape(-1, 3)
    return pd.DataFrame(
        {
            "i": np.asarray(net.i, dtype=np.int64),
            "j": np.asarray(net.j, dtype=np.int64),
            "kx": shift[:, 0],
            "ky": shift[:, 1],
            "kz": shift[:, 2],
            "L0": np.asarray(net.length, float),
            "A": np.asarray(net.area, float),
            "kn": kn * factor,
            "ks": ks * factor,
        },
        columns=list(TABLE_COLUMNS),
    )


def table_paths(path: str | os.PathLike) -> tuple[Path, Path]:
    """The Parquet and CSV files of ``path`` (its suffix .parquet/.csv, if any, replaced)."""
    p = Path(path)
    stem = p.with_suffix("") if p.suffix.lower() in (".csv", ".parquet") else p
    return stem.with_name(stem.name + ".parquet"), stem.with_name(stem.name + ".csv")


def write_table(
    table: pd.DataFrame, path: str | os.PathLike, metadata: dict | None = None
) -> list[str]:
    """Write ``table`` as Parquet (``metadata`` in its schema) and as CSV, atomically.

    Parameters
    ----------
    table : pandas.DataFrame
        A link table (:func:`link_table`).
    path : str or os.PathLike
        The stem of ``STEM.parquet`` and ``STEM.csv`` (a .csv/.parquet suffix is the
        stem's).
    metadata : dict, optional
        JSON-ready model record, stored in the Parquet schema under ``micromacro``.

    Returns
    -------
    list of str
        The Parquet and the CSV file.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> import micromacro as mm
    >>> from micromacro.engines import link_table, write_table
    >>> grid = np.indices((3, 3, 3)).reshape(3, -1).T * 2.0
    >>> net = mm.links(mm.Packing(grid, cell=6.0, radius=1.0), rint_ratio=1.1)
    >>> stem = os.path.join(tempfile.mkdtemp(), "links.csv")
    >>> files = write_table(link_table(net, 2.0, 0.5), stem, {"k_N": 2.0})
    >>> [os.path.basename(f) for f in files]
    ['links.parquet', 'links.csv']
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    parquet, csv = table_paths(path)
    meta = {"micromacro_version": __version__, **(metadata or {})}
    arrow = pa.Table.from_pandas(table, preserve_index=False)
    arrow = arrow.replace_schema_metadata(
        {**(arrow.schema.metadata or {}), b"micromacro": json.dumps(meta).encode()}
    )
    with atomic_write(parquet, "wb") as fh:
        pq.write_table(arrow, fh)
    with atomic_write(csv, "w", newline="") as fh:
        table.to_csv(fh, index=False, float_format="%.17g")
    return [str(parquet), str(csv)]
