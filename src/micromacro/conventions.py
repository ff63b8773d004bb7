r"""Conventions and vocabulary, written once and used by every module.

Equation numbers refer to Stránský, Jirásek & Šmilauer, *Macroscopic elastic
properties of particle models* (the paper).

Voigt order and strain
    Strains and stresses are 6-vectors in the order **xx, yy, zz, yz, zx, xy**
    (:data:`VOIGT`; tensor index pairs :data:`VOIGT_PAIRS`, as row and column index
    arrays :data:`VOIGT_ROWS`, :data:`VOIGT_COLS`) with **engineering shear** strains :math:`\gamma_{ij} = 2\varepsilon_{ij}`,
    so that :math:`\sigma = D_e E` and the strain energy density is
    :math:`\tfrac12 E^T D_e E`. Poisson's ratios :math:`\nu_{ij} = -C_{ji}/C_{ii}` are
    listed in the order :data:`NU_ORDER`; shear moduli as G_23, G_31, G_12.

Names
    ====================  =============================================================
    ``n``                 number of particles (``N`` in tables, TOML and the CLI)
    ``cell``              the periodic cell H, columns a, b, c (a cube C·I in the paper;
                          :class:`micromacro.core.cell.Cell`)
    ``radius``            particle radius R (one per particle: ``Packing.radii``)
    ``length``            link length L (centre to centre, minimum image)
    ``normal``            unit link direction n (eq. 1)
    ``area``              link cross-section A (eq. 3–4; A = πR² in the paper)
    ``kn``, ``ks``        link stiffnesses k_N, k_S (eq. 3–4)
    ``ks_kn``             the ratio k_S/k_N (``inf`` means k_N = 0)
    ``rint_ratio``        R_int/R, the interaction radius relative to the radius
    ``D``                 the 6×6 macroscopic stiffness D_e (eq. 24)
    ====================  =============================================================

Units
    Results are in the units of ``kn`` and ``ks``: with ``kn = 1`` they are the
    paper's E/k_N. With k_N = 0 (``ks_kn = inf``) they are in the units of k_S.
"""

from __future__ import annotations

import math

__all__ = [
    "VOIGT",
    "VOIGT_PAIRS",
    "VOIGT_ROWS",
    "VOIGT_COLS",
    "NU_ORDER",
    "parse_ks_kn",
    "format_ks_kn",
    "is_infinity",
]

#: Voigt order of strain and stress components (engineering shear strains)
VOIGT = ("xx", "yy", "zz", "yz", "zx", "xy")
#: the tensor indices (i, j) of each Voigt component: (0, 0), (1, 1), (2, 2), (1, 2), (2, 0), (0, 1)
VOIGT_PAIRS: tuple[tuple[int, int], ...] = tuple(
    ("xyz".index(c[0]), "xyz".index(c[1])) for c in VOIGT
)
#: row and column indices of the Voigt components (``S[..., VOIGT_ROWS, VOIGT_COLS]``
#: takes the six unique entries of a symmetric 3×3 S in Voigt order)
VOIGT_ROWS: tuple[int, ...] = tuple(i for i, _ in VOIGT_PAIRS)
VOIGT_COLS: tuple[int, ...] = tuple(j for _, j in VOIGT_PAIRS)
#: order of the six Poisson's ratios ν_ij
NU_ORDER = ("12", "13", "21", "23", "31", "32")

_INFINITY = ("inf", "+inf", "infinity", "+infinity", "∞")


def is_infinity(value: object) -> bool:
    """True for the spellings of ∞ accepted in files and on the command line."""
    if isinstance(value, str):
        return value.strip().lower() in _INFINITY
    return isinstance(value, float) and value == math.inf


def parse_ks_kn(value: object) -> float:
    """k_S/k_N from a number or a string; ``"inf"`` (any spelling) gives ``math.inf``.

    Raises
    ------
    ValueError
        If ``value`` is not a number, is NaN or is negative.
    """
    if is_infinity(value):
        return math.inf
    if isinstance(value, bool):
        raise ValueError(f"k_S/k_N must be a number >= 0 or 'inf', not {value!r}")
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"k_S/k_N must be a number >= 0 or 'inf', not {value!r}") from None
    if math.isnan(x) or x < 0:
        raise ValueError(f"k_S/k_N must be a number >= 0 or 'inf', not {value!r}")
    return x


def format_ks_kn(value: float) -> str | float:
    """``"inf"`` for ∞ (JSON and TOML have no infinity), else the float itself."""
    return "inf" if value == math.inf else float(value)


def cell_arg(text: str):
    """``--cell`` of the CLI: 1, 3 or 9 numbers (:func:`micromacro.core.cell.parse_cell`).

    Imported on use, so building the parsers does not load NumPy.
    """
    import argparse

    from micromacro.core.cell import parse_cell
    from micromacro.errors import InputError

    try:
        return parse_cell(text)
    except InputError as err:  # argparse prints an ArgumentTypeError's own message
        raise argparse.ArgumentTypeError(str(err)) from err
