"""Column names of a study's tables (``results.csv``, ``summary.csv``) for the options of
its ``packing = {…}`` and ``homogenize = {…}`` tables, shared by :mod:`micromacro.studies`
(which writes and summarises them), :mod:`micromacro.calibration` (``--from`` a study) and
:mod:`micromacro.plotting` (one set of figures per option value).

Kept out of :mod:`micromacro.conventions`: no module that computes a stored number imports
this one, so an edit here leaves the code version of stored results
(:func:`micromacro.provenance.code_version`) unchanged.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["option_column", "option_columns", "option_of_column"]

#: study table columns named like options of ``packing = {…}`` but measured or bookkeeping
_NOT_OPTIONS = ("packing_key", "packing_fraction", "packing_warnings")
_NOT_OPTION_PREFIXES = ("packing_meta_",)
#: option columns renamed because their plain name is a measured quantity
_RENAMED_OPTIONS = {("packing", "fraction"): "packing_fraction_target"}


def option_column(table: str, name: str) -> str:
    """The column of a study's results table that holds option ``name`` of its
    ``packing = {…}`` or ``homogenize = {…}`` table (``table``).

    Examples
    --------
    >>> option_column("homogenize", "solver"), option_column("packing", "fraction")
    ('homogenize_solver', 'packing_fraction_target')

    ``packing_fraction`` is the fraction the packing has (Fig. 2), not the one requested.
    """
    return _RENAMED_OPTIONS.get((table, name), f"{table}_{name}")


def option_columns(columns: Iterable[str]) -> list[str]:
    """The option columns (:func:`option_column`) among ``columns``, sorted.

    >>> option_columns(["packing_fraction", "packing_fraction_target", "packing_key", "E_mean"])
    ['packing_fraction_target']
    """
    return sorted(
        c
        for c in columns
        if c.startswith(("packing_", "homogenize_"))
        and c not in _NOT_OPTIONS
        and not c.startswith(_NOT_OPTION_PREFIXES)
    )


def option_of_column(column: str) -> tuple[str, str]:
    """``(table, option)`` of an option column, the inverse of :func:`option_column`.

    >>> option_of_column("packing_fraction_target"), option_of_column("packing_aspect")
    (('packing', 'fraction'), ('packing', 'aspect'))
    """
    for (table, name), col in _RENAMED_OPTIONS.items():
        if col == column:
            return table, name
    table, _, name = column.partition("_")
    return table, name
