"""One entry point for every engine: :func:`engine_parameters` → :class:`EngineParameters`."""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from micromacro._version import __version__
from micromacro.engines.model import EngineMismatchWarning, EngineModel, check_engine
from micromacro.engines.table import link_table, table_paths, write_table
from micromacro.engines.yade import yade_blocks, yade_text
from micromacro.errors import InputError
from micromacro.util import atomic_write

if TYPE_CHECKING:
    import pandas as pd

    from micromacro.core.packing import Packing

__all__ = ["EngineParameters", "engine_parameters", "model_lines"]

#: rows of the link table shown in the text
_SHOWN_ROWS = 5


@dataclass(eq=False)
class EngineParameters:
    """An engine's own parameters for a link model.

    Made by :func:`engine_parameters`; each parameter is kept as the attribute of the
    same name.

    Parameters
    ----------
    engine : str
        ``"yade-cpm"``, ``"yade-cohfrict"`` or ``"table"``.
    text : str
        What ``micromacro calibrate --engine`` prints: the record and the parameters
        (for YADE, Python to paste into a script).
    params : dict
        The numbers by name.
    mismatch : str or None
        Why the engine does not run the model's link or area rule (None if it does).
    table : pandas.DataFrame or None
        ``table`` only: one row per link (:mod:`micromacro.engines.table`).
    metadata : dict
        The model (rules, f, k_N, k_S, the packing), written with the table.

    See Also
    --------
    engine_parameters : makes it.

    Examples
    --------
    >>> from micromacro.engines import EngineModel, engine_parameters
    >>> model = EngineModel(kn=2.0, ks=0.5, rint_ratio=1.1, link_rule="yade-cpm")
    >>> cpm = engine_parameters("yade-cpm", model)
    >>> cpm.params["CpmMat.young"], cpm.params["CpmMat.poisson"], cpm.mismatch
    (2.0, 0.25, None)
    >>> print(next(s for s in cpm.text.splitlines() if s.startswith("mat =")))
    mat = CpmMat(young=2.0, poisson=0.25)
    """

    engine: str
    text: str
    params: dict
    mismatch: str | None = None
    table: pd.DataFrame | None = None
    metadata: dict = field(default_factory=dict)

    def write(self, path: str | os.PathLike) -> list[str]:
        """Write the parameters to files, atomically.

        Parameters
        ----------
        path : str or os.PathLike
            The text file (every engine but ``table``); for ``table`` the stem of
            ``STEM.parquet`` and ``STEM.csv`` (a .csv/.parquet suffix is the stem's).

        Returns
        -------
        list of str
            The files written.

        Examples
        --------
        >>> import os, tempfile
        >>> from micromacro.engines import EngineModel, engine_parameters
        >>> model = EngineModel(kn=2.0, ks=0.5, rint_ratio=1.1, link_rule="yade-cpm")
        >>> folder = tempfile.mkdtemp()
        >>> files = engine_parameters("yade-cpm", model).write(os.path.join(folder, "cpm.py"))
        >>> [os.path.basename(f) for f in files]
        ['cpm.py']
        """
        if self.table is not None:
            return write_table(self.table, path, self.metadata)
        with atomic_write(path, "w") as fh:
            fh.write(self.text)
        return [str(path)]


def model_lines(model: EngineModel) -> list[str]:
    """The record of the model: rules, f, grading, k_N, k_S, then ``model.record``."""
    grading = f"grading {model.psd or 'none (equal spheres)'}"
    if model.network == "cutoff":
        links = f"area {model.area}, f = {model.rint_ratio:g} (links L <= f*(R_i + R_j))"
    else:
        links = f"{model.network} network (one link per facet, A = the facet area)"
    lines = [
        f"model: link rule {model.link_rule}, {links}, {grading}",
        f"k_N = {model.kn:.10g}, k_S = {model.ks:.10g}, k_S/k_N = {model.ks_kn:.10g}",
    ]
    return lines + [f"{k}: {v}" for k, v in model.record.items()]


def engine_parameters(
    engine: str, model: EngineModel, packing: Packing | None = None, *, warn: bool = True
) -> EngineParameters:
    """The parameters of ``engine`` that run ``model``.

    Parameters
    ----------
    engine : str
        One of :data:`~micromacro.engines.model.ENGINES`: ``"yade-cpm"``,
        ``"yade-cohfrict"`` (:mod:`micromacro.engines.yade`), ``"oofem"``
        (:mod:`micromacro.engines.oofem`), ``"lammps-bpm"`` (:mod:`micromacro.engines.lammps`),
        ``"pfc-pbond"`` (:mod:`micromacro.engines.pfc`) or ``"table"``
        (:mod:`micromacro.engines.table`, needs ``packing``).
    model : EngineModel
        The link model (k_N, k_S, f, rules, grading and the record to echo).
    packing : Packing, optional
        The packing whose links the table lists.
    warn : bool, optional
        Issue an :class:`EngineMismatchWarning` when the engine does not run the model's
        rules (the text says so in any case); default True.

    Returns
    -------
    EngineParameters
        The text to paste or save, the numbers by name and, for ``table``, the links.

    Raises
    ------
    InputError
        An unknown engine, or ``table`` without a packing.

    See Also
    --------
    micromacro.calibration.Calibration.for_engine : the same for a calibration.

    Examples
    --------
    YADE's CPM takes k_N as ``young`` and k_S/k_N as ``poisson``:

    >>> from micromacro.engines import EngineModel, engine_parameters
    >>> model = EngineModel(kn=2.0, ks=0.5, rint_ratio=1.1, link_rule="yade-cpm")
    >>> cpm = engine_parameters("yade-cpm", model)
    >>> cpm.params["CpmMat.young"], cpm.params["CpmMat.poisson"]
    (2.0, 0.25)

    The ``table`` engine lists every link of a packing, here simple cubic spheres:

    >>> import numpy as np
    >>> import micromacro as mm
    >>> grid = np.indices((3, 3, 3)).reshape(3, -1).T * 2.0
    >>> table = engine_parameters("table", model, mm.Packing(grid, cell=6.0, radius=1.0))
    >>> table.params["links"], table.table.shape
    (81, (81, 9))
    """
    check_engine(engine)
    if engine == "table":
        if packing is None:
            raise InputError("the 'table' engine needs a packing (the links it lists)")
        out = _table(model, packing)
    elif engine in ("oofem", "lammps-bpm"):
        from micromacro.engines.lammps import lammps_text
        from micromacro.engines.oofem import oofem_text

        text_of = oofem_text if engine == "oofem" else lammps_text
        text, params, mismatch = text_of(model, model_lines(model))
        out = EngineParameters(engine, text, params, mismatch)
    elif engine == "pfc-pbond":
        from micromacro.engines.pfc import pfc_blocks, pfc_text

        blocks = pfc_blocks(model)
        text = pfc_text(model, model_lines(model))
        out = EngineParameters(engine, text, blocks["params"], blocks["mismatch"])
    else:
        blocks = yade_blocks(engine, model)
        text = yade_text(engine, model, model_lines(model))
        out = EngineParameters(engine, text, blocks["params"], blocks["mismatch"])
    if out.mismatch and warn:
        warnings.warn(out.mismatch, EngineMismatchWarning, stacklevel=2)
    return out


def _table(model: EngineModel, packing: Packing) -> EngineParameters:
    """The link table of ``packing`` under ``model`` and its text (record, first rows)."""
    from micromacro.core.network import links

    net = links(packing, model.rint_ratio, area=model.area, link_rule=model.link_rule)
    table = link_table(net, model.kn, model.ks)
    meta: dict[str, Any] = {
        "link_rule": model.link_rule,
        "area": model.area,
        "rint_ratio": model.rint_ratio,
        "k_N": model.kn,
        "k_S": model.ks,
        "psd": model.psd,
        "packing": {
            "n": packing.n,
            "cell": packing.cell.to_json(),
            # which packing i, j number (the table is useless without it)
            "source": packing.meta.get("source"),
            "seed": packing.meta.get("seed"),
        },
        "columns": "i, j, image shift kx ky kz of j, L0, A, kn = k_N*A/L0, ks = k_S*A/L0",
    }
    which = meta["packing"]["source"] or (
        f"pack(N = {packing.n}, seed = {meta['packing']['seed']})"
        if meta["packing"]["seed"] is not None
        else "the given packing"
    )
    lines = [
        f"micromacro {__version__}: per-link table ({net.count} links, N = {packing.n})",
        f"packing (i, j number its spheres): {which}",
    ]
    lines += model_lines(model)
    lines.append(f"columns: {meta['columns']}")
    lines.append(f"the engine must apply the link rule {model.link_rule!r} (micromacro.core.rules)")
    head = table.head(_SHOWN_ROWS).to_string(index=False, float_format=lambda v: f"{v:.6g}")
    text = "\n".join(lines) + "\n" + head + ("\n..." if net.count > _SHOWN_ROWS else "") + "\n"
    params = {"links": net.count, "files": [str(p) for p in table_paths("links")]}
    return EngineParameters("table", text, params, None, table, meta)
