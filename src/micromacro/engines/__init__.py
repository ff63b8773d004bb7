"""Engines: a calibrated link model in the words of the engine a user runs.

micromacro speaks of k_N, k_S, f = R_int/R and link rules; YADE's CPM speaks of
``young`` and ``poisson`` (which are k_N and k_S/k_N, not E and ν), CohFrict of per-
interaction kn, ks and unp. This subpackage translates:

* :func:`engine_parameters` (used by :meth:`micromacro.calibration.Calibration.for_engine`
  and ``micromacro calibrate --engine``): the parameter blocks of ``yade-cpm``,
  ``yade-cohfrict`` (:mod:`~micromacro.engines.yade`) or the per-link ``table``
  (:mod:`~micromacro.engines.table`), with the record of the model;
* :func:`check_script` (``micromacro export-yade``): a self-contained YADE script that
  re-measures D_e, E and ν of a packing dynamically and compares them with micromacro's
  (:mod:`~micromacro.engines.check`).

Which engine setting runs which micromacro rule: :mod:`~micromacro.engines.model`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from micromacro._lazy import lazy_names

if TYPE_CHECKING:
    from micromacro.engines.check import check_script, law_of
    from micromacro.engines.model import (
        ENGINES,
        EngineMismatchWarning,
        EngineModel,
        check_engine,
        engine_rule,
        engine_rules,
    )
    from micromacro.engines.parameters import EngineParameters, engine_parameters
    from micromacro.engines.table import TABLE_COLUMNS, link_table, write_table

#: public name -> its module; loaded on first use, so that ``micromacro export-yade``'s
#: parser (engines.check.CHECK_DEFAULTS) does not import pandas (engines.table)
_LAZY = {
    "check_script": "check",
    "law_of": "check",
    "ENGINES": "model",
    "EngineMismatchWarning": "model",
    "EngineModel": "model",
    "check_engine": "model",
    "engine_rule": "model",
    "engine_rules": "model",
    "EngineParameters": "parameters",
    "engine_parameters": "parameters",
    "TABLE_COLUMNS": "table",
    "link_table": "table",
    "write_table": "table",
}

__all__ = [
    "ENGINES",
    "EngineMismatchWarning",
    "EngineModel",
    "EngineParameters",
    "TABLE_COLUMNS",
    "check_engine",
    "check_script",
    "engine_parameters",
    "engine_rule",
    "engine_rules",
    "law_of",
    "link_table",
    "write_table",
]


__getattr__, __dir__ = lazy_names(__name__, globals(), _LAZY)
