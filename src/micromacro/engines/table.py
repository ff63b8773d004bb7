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
from micromacro.util import atomic_write

__all__ = ["TABLE_COLUMNS", "link_table", "write_table", "table_paths"]

#: the columns of the table, in order
TABLE_COLUMNS = ("i", "j", "kx", "ky", "kz", "L0", "A", "kn", "ks")


def link_table(net: LinkNetwork, kn: float, ks: float) -> pd.DataFrame:
    """The table of the links of ``net`` with k_N = ``kn``, k_S = ``ks`` (module docstring)."""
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
    """Write ``table`` as Parquet (``metadata`` in its schema) and CSV; the files written."""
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
