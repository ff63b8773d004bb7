"""One comparison of an engine's D_e with micromacro's (``export-oofem``, ``export-lammps``)."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from micromacro.core.network import LinkNetwork

__all__ = ["compare"]


def compare(
    name: str,
    D: np.ndarray,
    seconds: float,
    net: LinkNetwork,
    stiffnesses: dict,
    positions: np.ndarray | None = None,
) -> dict:
    """The result record of an engine's ``D`` against micromacro's D_e of ``net``.

    Parameters
    ----------
    name : the engine (``"oofem"``, ``"lammps"``): the keys ``D_<name>``, ``<name>_seconds``
    D : (6, 6) the engine's D_e;  seconds : the engine's time
    net : the link network;  stiffnesses : ``kn``, ``ks``, ``kb_kn``, ``kt_ks``
    positions : particle centres (for the solver's near-null space)

    Returns
    -------
    dict
        ``D_<name>``, ``D_micromacro`` (lists), ``relative_difference`` =
        max|D − D_mm|/max|D_mm|, ``<name>_seconds``, ``micromacro_seconds``.
    """
    from micromacro.core.homogenization import homogenize

    t0 = time.perf_counter()
    res = homogenize(net, positions=positions, rtol=1e-12, **stiffnesses)
    D_mm = np.asarray(res.D)
    return {
        f"D_{name}": np.asarray(D).tolist(),
        "D_micromacro": D_mm.tolist(),
        "relative_difference": float(np.abs(D - D_mm).max() / np.abs(D_mm).max()),
        f"{name}_seconds": seconds,
        "micromacro_seconds": time.perf_counter() - t0,
    }
