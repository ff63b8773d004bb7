"""The calibrated model as an engine sees it, and which engine settings reproduce which rule.

An engine runs one link law; micromacro calibrates one ``link_rule`` and ``area`` rule
(:mod:`micromacro.core.rules`). The pairs that are the same linearised model (checked
against YADE 2023.02a to 1e-11 in D_e, ``benchmarks/yade/README.md``):

==================  ==========================  =================================
engine              ``avoidGranularRatcheting``  micromacro rule (area)
==================  ==========================  =================================
``yade-cpm``        True (YADE's default)        ``yade-cpm`` (``min`` only)
``yade-cpm``        False                        ``yade-cpm-noratchet`` (``min``)
``yade-cohfrict``   True (YADE's default)        ``yade-cohfrict`` (any area)
``yade-cohfrict``   False                        ``gap`` (any area; = ``paper`` for
                                                 equal spheres)
``table``           —                            any rule
==================  ==========================  =================================

CPM computes its own cross-section π·min(R_i, R_j)², so it runs only the ``min`` rule
(every area rule is π R² for equal spheres). CohFrict's kn, ks are overwritten per
interaction from Python, so any area rule can be given to it.

A calibration for a rule that the engine does not run is still translated (the numbers
are those of the calibrated model), but :func:`engine_rule` returns the reason, which the
callers turn into a :class:`EngineMismatchWarning` and a warning line in the output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from micromacro.core.rules import check_rule
from micromacro.errors import InputError

__all__ = [
    "ENGINES",
    "EngineModel",
    "EngineMismatchWarning",
    "check_engine",
    "engine_rule",
    "engine_rules",
    "ratchet_of",
    "yade_rule",
    "YADE_RULES",
]

#: the engines micromacro writes parameters for
ENGINES = ("yade-cpm", "yade-cohfrict", "oofem", "lammps-bpm", "pfc-pbond", "table")

#: YADE law -> {avoidGranularRatcheting: micromacro rule}
YADE_RULES = {
    "yade-cpm": {True: "yade-cpm", False: "yade-cpm-noratchet"},
    "yade-cohfrict": {True: "yade-cohfrict", False: "gap"},
}


def check_one_image(net: Any, engine: str) -> None:
    """InputError when ``net`` links a pair at several images, or a particle to its own
    (:attr:`~micromacro.core.network.LinkNetwork.repeated_pairs`): an engine's periodic
    cell links each pair once, at its nearest image (YADE's collider, LAMMPS's bonds,
    OOFEM's boundary codes), and would not run the model micromacro solved."""
    if not net.repeated_pairs:
        return
    w = net.cell.min_width
    raise InputError(
        f"{engine} links each pair once, at its nearest image, but in this cell (smallest "
        f"width {w:.6g}, longest link {float(net.length.max()):.6g}) some pairs are linked "
        "at several images or a particle to its own, which micromacro solves and the "
        "engine cannot; use a larger cell (more particles, or Packing.tile in Python) or a "
        "smaller rint_ratio"
    )


def yade_rule(link_rule: str, equal_spheres: bool) -> str:
    """The micromacro rule an engine has to run for ``link_rule``: ``gap`` for ``paper``
    on equal spheres (the same model: the link midpoint is the centre of the gap when
    R_i = R_j), else ``link_rule`` itself. The one place this equivalence is written."""
    return "gap" if link_rule == "paper" and equal_spheres else link_rule


class EngineMismatchWarning(UserWarning):
    """The engine does not run the calibrated link or area rule.

    The numbers are then those of a different model; :func:`engine_parameters` issues
    it (``warn=True``) and says so in its text.

    See Also
    --------
    micromacro.engines.engine_parameters : issues it.

    Examples
    --------
    >>> import warnings
    >>> from micromacro.engines import EngineMismatchWarning, EngineModel, engine_parameters
    >>> model = EngineModel(kn=2.0, ks=0.5, rint_ratio=1.1)  # the "paper" rule
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     _ = engine_parameters("yade-cpm", model)
    >>> [w.category is EngineMismatchWarning for w in caught]
    [True]
    """


def check_engine(engine: str) -> str:
    """Validate an engine name.

    Parameters
    ----------
    engine : str
        The name to check.

    Returns
    -------
    str
        ``engine``, one of :data:`ENGINES`.

    Raises
    ------
    InputError
        Any other name; the one-line message names the allowed values.

    Examples
    --------
    >>> from micromacro.engines import check_engine
    >>> check_engine("table")
    'table'
    >>> check_engine("abaqus")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    micromacro.errors.InputError: unknown engine 'abaqus'; allowed: yade-cpm, ...
    """
    if engine not in ENGINES:
        raise InputError(f"unknown engine {engine!r}; allowed: {', '.join(ENGINES)}")
    return engine


def engine_rules(engine: str) -> dict[str, str]:
    """The link and area rules ``engine`` runs by default: what ``--engine`` implies.

    ``yade-cpm``: link rule ``yade-cpm`` (``avoidGranularRatcheting=True``, YADE's
    default) and area ``min`` (CPM's own cross-section); ``yade-cohfrict``: link rule
    ``yade-cohfrict`` (any area); ``table``: nothing (it holds any rule).

    Parameters
    ----------
    engine : str
        One of :data:`ENGINES`.

    Returns
    -------
    dict
        ``{"link_rule": ..., "area": ...}``, only the keys the engine fixes.

    Raises
    ------
    InputError
        An unknown engine.

    Examples
    --------
    >>> from micromacro.engines import engine_rules
    >>> engine_rules("yade-cpm"), engine_rules("table")
    ({'link_rule': 'yade-cpm', 'area': 'min'}, {})
    >>> engine_rules("abaqus")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    micromacro.errors.InputError: unknown engine 'abaqus'; allowed: yade-cpm, ...
    """
    check_engine(engine)
    if engine == "table":
        return {}
    if engine == "pfc-pbond":
        return {"link_rule": "pfc-pbond", "area": "min"}
    if engine in ("oofem", "lammps-bpm"):
        return {"link_rule": "paper"}
    rules = {"link_rule": YADE_RULES[engine][True]}
    return rules | ({"area": "min"} if engine == "yade-cpm" else {})


@dataclass(frozen=True)
class EngineModel:
    """A calibrated (or given) link model: what every engine translation needs.

    Each parameter is kept as the attribute of the same name.

    Parameters
    ----------
    kn, ks : float
        Link stiffnesses k_N, k_S (eq. 3–4; force per unit relative displacement times
        L/A, i.e. a modulus).
    rint_ratio : float or None
        f of L ≤ f·(R_i + R_j) (R_int/R for equal spheres); None for a tessellation
        ``network``.
    link_rule, area : str, optional
        The rules of :mod:`micromacro.core.rules` (default ``"paper"``, ``"min"``).
    psd : str or None, optional
        The grading (None: equal spheres).
    record : dict, optional
        What is echoed next to the parameters (target and verified E, ν, spreads…),
        name → value.
    kb_kn, kt_ks : float, optional
        The moment springs held fixed in the calibration (PFC's bond: both pb_rmul²,
        :mod:`micromacro.engines.pfc`); default 0.
    network : str, optional
        ``"cutoff"`` (the default: links within f), ``"voronoi"`` or ``"laguerre"`` (one
        link per facet; OOFEM's lattice3d is the engine that runs them).

    Attributes
    ----------
    ks_kn : float
        k_S/k_N (∞ for k_N = 0).
    equal_spheres : bool
        True when the grading is one radius.

    Raises
    ------
    InputError
        Stiffnesses, moment ratios or f that are not numbers in range (as
        :func:`micromacro.homogenize` checks them), an unknown link or area rule, or a
        pair that does not go together.

    See Also
    --------
    micromacro.calibration.Calibration.for_engine : the model of a calibration.
    engine_parameters : its parameters in an engine's words.

    Examples
    --------
    >>> from micromacro.engines import EngineModel
    >>> model = EngineModel(kn=2.0, ks=0.5, rint_ratio=1.1)
    >>> model.ks_kn, model.equal_spheres
    (0.25, True)
    >>> EngineModel(kn=2.0, ks=0.5, rint_ratio=1.1, link_rule="cubic")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    micromacro.errors.InputError: ...
    """

    kn: float
    ks: float
    rint_ratio: float | None
    link_rule: str = "paper"
    area: str = "min"
    psd: str | None = None
    record: dict = field(default_factory=dict)
    kb_kn: float = 0.0
    kt_ks: float = 0.0
    network: str = "cutoff"

    def __post_init__(self) -> None:
        from micromacro.core.checks import check_moments, check_stiffnesses

        check_stiffnesses(self.kn, self.ks)  # a negative or NaN k_N was printed as given
        check_moments(self.kb_kn, self.kt_ks)
        if self.network == "cutoff":
            check_rule(self.link_rule, self.area)
            if self.rint_ratio is None:
                raise InputError("a cutoff network needs its rint_ratio f")
            from micromacro.core.network import check_rint_ratio

            check_rint_ratio(self.rint_ratio)
        else:
            from micromacro.core.rules import check_network_rule

            check_rule(self.link_rule)
            check_network_rule(self.network, self.link_rule)

    @property
    def ks_kn(self) -> float:
        """The stiffness ratio k_S/k_N (∞ for k_N = 0)."""
        return self.ks / self.kn if self.kn else math.inf

    @property
    def equal_spheres(self) -> bool:
        """True when the grading is one radius (then ``gap`` = ``paper``, areas coincide)."""
        return self.psd is None


def ratchet_of(engine: str, link_rule: str) -> bool | None:
    """The ``avoidGranularRatcheting`` of YADE law ``engine`` that runs ``link_rule``.

    None when no setting of that law runs the rule.
    """
    for ratchet, rule in YADE_RULES.get(engine, {}).items():
        if rule == link_rule:
            return ratchet
    return None


def engine_rule(engine: str, model: EngineModel) -> tuple[bool | None, str | None]:
    """(avoidGranularRatcheting, mismatch) for running ``model`` in ``engine``.

    Parameters
    ----------
    engine : str
        One of :data:`ENGINES`.
    model : EngineModel
        The link model to run.

    Returns
    -------
    ratchet : bool or None
        YADE's ``avoidGranularRatcheting`` that runs the model's rule (YADE's default,
        True, on a mismatch); None for the engines other than YADE's.
    mismatch : str or None
        None when the engine runs exactly the model's link and area rules, else one
        sentence saying why not. For ``table`` both are None (the table holds any rule).

    Raises
    ------
    InputError
        An unknown engine.

    Examples
    --------
    >>> from micromacro.engines import EngineModel, engine_rule
    >>> engine_rule("yade-cohfrict", EngineModel(kn=2.0, ks=0.5, rint_ratio=1.1))
    (False, None)
    >>> ratchet, why = engine_rule("yade-cpm", EngineModel(kn=2.0, ks=0.5, rint_ratio=1.1))
    >>> ratchet, why.split(":")[0]
    (True, "yade-cpm does not run the link rule 'paper' (it runs 'yade-cpm' or 'yade-cpm-noratchet')")
    """
    check_engine(engine)
    if engine in ("table", "pfc-pbond", "oofem", "lammps-bpm"):  # they say their own mismatch
        return None, None
    rule = yade_rule(model.link_rule, model.equal_spheres)
    ratchet = ratchet_of(engine, rule)
    if ratchet is None:
        runs = " or ".join(f"{r!r}" for r in YADE_RULES[engine].values())
        why = (
            f"{engine} does not run the link rule {model.link_rule!r} (it runs {runs}): "
            f"these numbers are for a different model; calibrate with --link-rule "
            f"{YADE_RULES[engine][True]}"
        )
        return True, why
    if engine == "yade-cpm" and model.area != "min" and not model.equal_spheres:
        why = (
            f"CPM's cross-section is pi*min(R_i, R_j)^2, not the area rule {model.area!r}: "
            "these numbers are for a different model; calibrate with --area min"
        )
        return ratchet, why
    return ratchet, None
