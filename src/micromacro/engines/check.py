"""A self-contained YADE script that re-measures D_e, E and ν of a packing (``export-yade``).

:func:`check_script` links the packing as :func:`micromacro.links` does, computes D_e with
:func:`micromacro.homogenize` (eq. 18–25) and writes a script for
``yade -n -x -j1 check.py [RESULT.json]`` that holds the packing, the link list, the YADE
parameter blocks of :mod:`micromacro.engines.yade` (executed there as printed by
``micromacro calibrate --engine``) and micromacro's D_e, E, ν. YADE then measures D_e
dynamically (six cell strains ±ε through ``O.cell.velGrad``, damped relaxation with masses
scaled by a Gershgorin bound, the Love–Weber stress) and exits 1 when
max|D − D_mm|/max|D_mm| exceeds the tolerance, 2 when its links are not micromacro's or
it finds no equilibrium. The script's body is :file:`_yade_check.py` of this package.

Which YADE law runs which link rule (:mod:`micromacro.engines.model`): ``yade-cpm`` →
CPM, ``yade-cpm-noratchet`` → CPM with ``avoidGranularRatcheting=False``,
``yade-cohfrict`` → CohFrict, ``gap`` → CohFrict with ``avoidGranularRatcheting=False``
(and ``paper`` for equal spheres, where it is ``gap``). CPM needs the area rule ``min``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import TYPE_CHECKING

from micromacro._version import __version__
from micromacro.engines.model import (
    EngineModel,
    check_one_image,
    engine_rule,
    ratchet_of,
    yade_rule,
)
from micromacro.engines.yade import yade_blocks
from micromacro.errors import InputError

if TYPE_CHECKING:  # NumPy loads in the functions: export-yade's parser reads CHECK_DEFAULTS
    from micromacro.core.packing import Packing

__all__ = ["check_script", "law_of", "CHECK_DEFAULTS"]

#: strain increment, D_e tolerance, equilibrium tolerance (max force / mean link force),
#: step limit per load
CHECK_DEFAULTS = {"strain": 1e-6, "tolerance": 1e-4, "equilibrium_tol": 1e-6, "max_steps": 50000}

_PLACEHOLDER = "DATA: dict = {}  # filled in by micromacro export-yade\n"


def law_of(link_rule: str, equal_spheres: bool) -> str:
    """The YADE law (``yade-cpm`` or ``yade-cohfrict``) that runs ``link_rule``.

    Parameters
    ----------
    link_rule : str
        A link rule of :mod:`micromacro.core.rules`.
    equal_spheres : bool
        Whether the spheres are equal (then ``paper`` is ``gap``, which CohFrict runs).

    Returns
    -------
    str
        ``"yade-cpm"`` or ``"yade-cohfrict"``.

    Raises
    ------
    InputError
        A rule no YADE law runs, e.g. ``paper`` with unequal spheres (no YADE law has
        its midpoint kinematics; ``gap`` is the energy-based rule YADE runs).

    Examples
    --------
    >>> from micromacro.engines import law_of
    >>> law_of("yade-cpm", True), law_of("paper", True)
    ('yade-cpm', 'yade-cohfrict')
    >>> law_of("paper", False)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    micromacro.errors.InputError: no YADE law runs the link rule 'paper' for unequal spheres; ...
    """
    rule = yade_rule(link_rule, equal_spheres)
    for engine in ("yade-cpm", "yade-cohfrict"):
        if ratchet_of(engine, rule) is not None:
            return engine
    which = "" if link_rule == "pfc-pbond" else " for unequal spheres"  # pfc-pbond: any radii
    raise InputError(
        f"no YADE law runs the link rule {link_rule!r}{which}; use gap "
        "(CohFrict, avoidGranularRatcheting=False), yade-cpm, yade-cpm-noratchet or "
        "yade-cohfrict"
    )


def check_script(
    packing: Packing,
    rint_ratio: float,
    kn: float,
    ks: float,
    *,
    link_rule: str = "yade-cpm",
    area: str = "min",
    strain: float = CHECK_DEFAULTS["strain"],
    tolerance: float = CHECK_DEFAULTS["tolerance"],
    source: str | None = None,
) -> str:
    """The text of the YADE check script for ``packing`` (module docstring).

    Parameters
    ----------
    packing : Packing
        The periodic packing (embedded in the script).
    rint_ratio : float
        f of L ≤ f·(R_i + R_j) (YADE's ``interactionDetectionFactor``).
    kn, ks : float
        Link stiffnesses k_N > 0, k_S ≥ 0 (eq. 3–4).
    link_rule, area : str
        The rules (:mod:`micromacro.core.rules`); the YADE law follows from the link rule.
    strain : float
        Strain increment ε of the central differences (error O(ε²)).
    tolerance : float
        Largest accepted max|D − D_mm|/max|D_mm|.
    source : str, optional
        Where the packing came from (a file name), recorded in the script.

    Returns
    -------
    str
        A self-contained Python script for ``yade -j1``: it builds the packing,
        measures D_e by central differences and compares it with micromacro's.

    Raises
    ------
    InputError
        A rule no YADE law runs, an area rule CPM does not have, k_N ≤ 0, or a bad
        strain or tolerance.

    Examples
    --------
    >>> import numpy as np
    >>> import micromacro as mm
    >>> from micromacro.engines import check_script
    >>> grid = np.indices((4, 4, 4)).reshape(3, -1).T * 2.0
    >>> script = check_script(mm.Packing(grid, cell=8.0, radius=1.0), 1.1, kn=1.0, ks=0.2)
    >>> "Re-measure D_e" in script, "micromacro" in script
    (True, True)
    >>> check_script(mm.Packing(grid, cell=8.0, radius=1.0), 1.1, kn=0.0, ks=0.2)
    Traceback (most recent call last):
    ...
    micromacro.errors.InputError: ...
    """
    import numpy as np

    from micromacro.core.network import links

    model, engine = _check_model(packing, rint_ratio, kn, ks, link_rule, area, source)
    if not (0 < strain < 1e-2) or not (tolerance > 0):
        raise InputError(
            f"strain must be in (0, 1e-2) and tolerance > 0, got {strain}, {tolerance}"
        )
    given, packing = packing.cell, _least_sheared(packing)
    net = links(packing, rint_ratio, area=area, link_rule=link_rule)
    check_one_image(net, "YADE")
    _check_collider(packing, rint_ratio)
    blocks = yade_blocks(engine, model)
    data = {
        "micromacro_version": __version__,
        "source": source,
        "engine": engine,
        "link_rule": link_rule,
        "area": area,
        "rint_ratio": float(rint_ratio),
        "kn": model.kn,
        "ks": model.ks,
        "cell": packing.cell.matrix.tolist(),  # H, rows; columns are a, b, c (hSize)
        # the cell as given, when "cell" is its lattice's least sheared one
        "cell_given": None if given is packing.cell else given.matrix.tolist(),
        **CHECK_DEFAULTS,
        "strain": float(strain),
        "tolerance": float(tolerance),
        "material": blocks["material"],
        "links_setup": blocks["links"],
        **_micromacro_values(net, model, packing),
        "link_list": _link_rows(net),
        "spheres": np.column_stack([packing.positions, packing.radii]).tolist(),
    }
    return _render(data)


def _least_sheared(packing: Packing) -> Packing:
    """``packing`` in the reduced cell of its lattice (:meth:`~micromacro.core.cell.Cell.reduced`)
    if its cell vectors are skewed: YADE's collider refuses cells sheared far (what
    ``O.cell.flipCell()`` undoes), and the medium, hence D_e, is the same."""
    import dataclasses

    reduced = packing.cell.reduced()[0]
    if reduced is packing.cell:
        return packing
    return dataclasses.replace(packing, cell=reduced)


def _check_model(
    packing: Packing,
    rint_ratio: float,
    kn: float,
    ks: float,
    link_rule: str,
    area: str,
    source: str | None,
) -> tuple[EngineModel, str]:
    """The model and the YADE law that runs it; InputError for what YADE cannot run."""
    from micromacro.core.checks import check_stiffnesses

    kn, ks = check_stiffnesses(kn, ks)
    if kn <= 0:
        raise InputError("export-yade needs kn > 0 (CPM's young; k_S/k_N must be finite)")
    psd = None if packing.equal_radii else (source or "the given packing")
    model = EngineModel(kn, ks, rint_ratio, link_rule, area, psd)
    engine = law_of(link_rule, packing.equal_radii)
    if engine_rule(engine, model)[1]:
        raise InputError(
            f"YADE's CPM has the cross-section pi*min(R_i, R_j)^2 only, not the area rule "
            f"{area!r}; use --area min, or the rule gap or yade-cohfrict (CohFrict)"
        )
    return model, engine


def _check_collider(packing: Packing, rint_ratio: float) -> None:
    """InputError for a box or cube that YADE's InsertionSortCollider refuses: a sphere's
    bounding box, 2·(f·R_max + R_min/2) wide (the collider's default verletDist adds half
    the smallest radius), over half a cell edge (it was exported, and YADE exited 2).
    Sheared cells, whose boxes YADE also enlarges by the shear, are left to the script's
    own message."""
    import numpy as np

    if not packing.cell.diagonal:
        return
    radii = np.asarray(packing.radii)
    width = 2.0 * (rint_ratio * float(radii.max()) + 0.5 * float(radii.min()))
    half = 0.5 * float(np.min(np.diag(packing.cell.matrix)))
    if width >= half:
        raise InputError(
            f"YADE's collider refuses this cell: a sphere's bounding box, 2 (f R_max + "
            f"R_min/2) = {width:.4g} wide at f = {rint_ratio:g}, spans over half the shortest "
            f"edge ({half:.4g}); use a larger packing (or a smaller rint_ratio)"
        )


def _micromacro_values(net, model: EngineModel, packing: Packing) -> dict:
    """micromacro's D_e, E, ν (eq. 18–25) of the links, and the time it took."""
    import numpy as np

    from micromacro.core.homogenization import homogenize

    t0 = time.perf_counter()
    res = homogenize(net, kn=model.kn, ks=model.ks, positions=packing.positions, rtol=1e-10)
    return {
        "D": np.asarray(res.D).tolist(),
        "E": np.asarray(res.E).tolist(),
        "nu": np.asarray(res.nu).tolist(),
        "E_mean": res.E_mean,
        "nu_mean": res.nu_mean,
        "asymmetry": float(res.asymmetry),
        "micromacro_seconds": time.perf_counter() - t0,
    }


def _link_rows(net) -> list[list[int]]:
    """(i, j, kx, ky, kz) per link, as YADE's (id1, id2, cellDist) with id1 < id2."""
    import numpy as np

    shift = np.asarray(net.shift, dtype=np.int64).reshape(-1, 3)
    return np.column_stack([net.i, net.j, shift]).astype(int).tolist()


def _render(data: dict) -> str:
    """The script: the body of ``_yade_check.py`` with ``DATA`` filled in."""
    body = (Path(__file__).with_name("_yade_check.py")).read_text()
    if _PLACEHOLDER not in body:  # pragma: no cover - the package's own file
        raise RuntimeError("_yade_check.py has lost its DATA placeholder")
    literal = "DATA = {\n"
    for key, value in data.items():
        if key in ("spheres", "link_list") and value:
            rows = ",\n".join(f"        {json.dumps(row)}" for row in value)
            literal += f"    {key!r}: [\n{rows},\n    ],\n"
        else:
            literal += f"    {key!r}: {value!r},\n"
    literal += "}\n"
    return body.replace(_PLACEHOLDER, literal)
