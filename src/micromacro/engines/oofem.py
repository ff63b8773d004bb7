r"""OOFEM input decks of a link model, and D_e re-measured by OOFEM (``export-oofem``).

:func:`oofem_deck` writes a deck that OOFEM alone runs (``oofem -f case.in``):
``LinearStatic`` with six steps, domain ``3dLattice``, one node per linked particle, one
``lattice3d`` element per link inside the cell and one ``lattice3dboundary`` per link
across a face, and one **control node** whose coordinates are the cell edges (a, b, c)
and whose six DOFs (``dofidmask 31 32 33 40 41 42``) are the macroscopic strains as
displacement jumps U = (aE_xx, bE_yy, cE_zz, cG_yz, cG_xz, bG_xy). Step k loads the
control node with a unit generalised force on DOF k, so the six steps give the
compliance C_U = K_U⁻¹ from DOF values (printed with 9 digits; the Python objects hold
them in full) and D_e = S K_U S / V, S = diag(a, b, c, c, c, b).

The mapping (measured with the ``oofem`` wheel 2.6.0.dev1, ``NOTES-engines.md``):

* ``latticelinearelastic`` ``e`` = k_N, ``a1`` = k_S/k_N: OOFEM's normal stiffness is
  e·A/L and its shear stiffness a1·e·A/L with L the node distance, A the polygon area;
* ``a2`` scales the rotational springs e·I/L (bending, the polygon's principal second
  moments) and e·J/L (twist, J = I_1 + I_2); the wheel reads no ``a3``, so bending and
  twist share a2 = kb_kn and need k_T = k_B. For the sphere models the section is a
  regular :data:`POLYGON_SIDES`-gon of area A (centred at the contact point, normal to
  the link) whose I is A²/(4π c); a2 is multiplied by c (one constant for every link),
  so the moment springs are those of the circle of area A. Facets keep their own
  moments: measured, OOFEM's D_e then differs from micromacro's by about 1e-4 (its
  facet second moments are not micromacro's ``Section``; without moment springs the
  facet networks agree to 1e-14);
* the contact point is the mid-plane point shifted across the link by the polygon
  centroid's offset (``lattice3d``): ``paper`` (and ``gap`` for equal radii),
  ``facet`` on Voronoi facets and ``oofem-lattice`` on any facets are OOFEM's model;
* ``lattice3dboundary`` finds the image of node j at x_j + k·(a, b, c): cubes and
  orthorhombic cells only. ``location 2 0 code`` with code = 9(k_x+1) + 3(k_y+1) +
  (k_z+1), plus 1 below 13.

What OOFEM cannot represent is refused by :func:`check_oofem` with the nearest option.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from micromacro.engines.model import check_one_image
from micromacro.errors import InputError

if TYPE_CHECKING:
    from micromacro.core.network import LinkNetwork
    from micromacro.core.packing import Packing
    from micromacro.engines.model import EngineModel

__all__ = [
    "POLYGON_SIDES",
    "OOFEM_INSTALL",
    "OofemModel",
    "check_oofem",
    "location_codes",
    "oofem_deck",
    "oofem_sections",
    "oofem_text",
    "remeasure",
    "run_deck",
]

#: vertices of the polygon that stands for a sphere model's circular section of area A
POLYGON_SIDES = 8
#: the control node's DOF ids: E_xx, E_yy, E_zz, G_yz, G_xz, G_xy (as displacement jumps)
CONTROL_DOFS = (31, 32, 33, 40, 41, 42)
#: what to tell a user without the ``oofem`` package
OOFEM_INSTALL = "pip install 'micromacro[oofem]' (the oofem wheel: CPython 3.11, Linux x86-64)"
#: the link rules OOFEM's lattice3d runs (the mid-plane contact)
OOFEM_RULES = ("paper", "gap", "facet", "oofem-lattice")


@dataclass(frozen=True)
class OofemModel:
    """The link model as OOFEM's ``latticelinearelastic`` sees it.

    Attributes
    ----------
    kn, ks : link stiffnesses k_N > 0, k_S > 0 (``e`` = k_N, ``a1`` = k_S/k_N)
    kb_kn, kt_ks : moment springs k_B/k_N and k_T/k_S (:mod:`micromacro.core.rules`);
        the wheel's material has one ``a2`` for bending and twist, so k_T = k_B
        (kt_ks = kb_kn·k_N/k_S) or no moment springs
    """

    kn: float
    ks: float
    kb_kn: float = 0.0
    kt_ks: float = 0.0

    def __post_init__(self) -> None:
        from micromacro.core.checks import check_moments, check_stiffnesses

        kn, ks = check_stiffnesses(self.kn, self.ks)
        if not (kn > 0 and ks > 0):
            raise InputError(
                "export-oofem needs k_N > 0 and k_S > 0 (e and a1 of OOFEM's "
                "latticelinearelastic; at k_S = 0 the rotations are free and OOFEM's solve fails)"
            )
        kb, kt = check_moments(self.kb_kn, self.kt_ks)
        twin = kb * kn / ks  # the kt_ks of k_T = k_B
        if not math.isclose(kt, twin, rel_tol=1e-12, abs_tol=0.0):
            raise InputError(
                f"OOFEM's latticelinearelastic has one a2 for bending and twist (k_T = k_B): "
                f"with --kb-kn {kb:g} give --kt-ks {twin:.12g} (= kb_kn*k_N/k_S)"
            )

    def material(self, circle_factor: float = 1.0) -> str:
        """The ``latticelinearelastic`` record; ``circle_factor`` = I_circle/I_polygon."""
        a1 = self.ks / self.kn
        a2 = self.kb_kn * circle_factor
        return f"latticelinearelastic 1 d 0. talpha 0. e {self.kn!r} a1 {a1!r} a2 {a2!r}"


def check_oofem(net: LinkNetwork) -> None:
    """One-line InputError for what OOFEM's lattice elements cannot represent.

    Refused: a triclinic cell (``lattice3dboundary`` shifts images by the control node's
    coordinates), ``gap`` with unequal radii and the ``yade-*`` rules (OOFEM's contact is
    on the mid-plane, its shear arms L/2), ``facet`` on Laguerre facets (off the
    mid-plane).
    """
    if net.cell.kind == "triclinic":
        raise InputError(
            "OOFEM's lattice3dboundary takes cubes and orthorhombic cells only, not a "
            "triclinic cell; use a packing in an orthorhombic cell (micromacro pack --aspect LX:LY:LZ)"
        )
    check_one_image(net, "OOFEM")
    rule = net.link_rule
    if rule.startswith("yade-"):
        raise InputError(
            f"OOFEM's lattice3d has no {rule!r} kinematics (its contact is the mid-plane "
            "point, arms L/2); use --link-rule paper"
        )
    if rule == "gap" and not net.equal_radii:
        raise InputError(
            "OOFEM's lattice3d puts the contact on the mid-plane, not at the gap centre of "
            "unequal spheres; use --link-rule paper (the mid-plane contact)"
        )
    if rule == "facet" and net.network == "laguerre":
        raise InputError(
            "OOFEM's lattice3d moves a Laguerre facet's centroid to the mid-plane; use "
            "--link-rule oofem-lattice (OOFEM's contact), or --network voronoi"
        )


def location_codes(shift: np.ndarray) -> np.ndarray:
    """(m,) ``lattice3dboundary`` location codes of image shifts k (0 inside the cell)."""
    k = np.asarray(shift, dtype=np.int64).reshape(-1, 3)
    code = 9 * (k[:, 0] + 1) + 3 * (k[:, 1] + 1) + (k[:, 2] + 1)
    code = np.where(code < 13, code + 1, code)
    return np.where(np.any(k != 0, axis=1), code, 0)


def _polygon_factor() -> float:
    """I_circle/I_polygon of the regular :data:`POLYGON_SIDES`-gon of the same area."""
    n = POLYGON_SIDES
    c = math.cos(math.pi / n)
    i_poly = (1.0 + 2.0 * c * c) / (6.0 * n * math.sin(2.0 * math.pi / n))  # I/A²
    return (1.0 / (4.0 * math.pi)) / i_poly


def _regular_polygons(net: LinkNetwork, centre: np.ndarray) -> tuple[np.ndarray, float]:
    """(m, n, 3) regular n-gons of area A about ``centre`` normal to the links, and the
    ratio I_circle/I_polygon of their second moments (the same for every link)."""
    from micromacro.core.tessellation import plane_basis

    n = POLYGON_SIDES
    u, v = plane_basis(net.normal)
    angle = 2.0 * np.pi * np.arange(n) / n
    # area of the n-gon of circumradius rho: (n/2) rho² sin(2π/n)
    rho = np.sqrt(2.0 * net.area / (n * math.sin(2.0 * math.pi / n)))
    ring = (
        np.cos(angle)[None, :, None] * u[:, None, :] + np.sin(angle)[None, :, None] * v[:, None, :]
    )
    poly = centre[:, None, :] + rho[:, None, None] * ring
    return poly, _polygon_factor()


def oofem_sections(
    packing: Packing, net: LinkNetwork, min_area: float = 0.0
) -> tuple[list[np.ndarray], float]:
    """Each link's ``polycoords`` polygon (absolute, in node i's frame) and the factor
    I_circle/I_polygon for ``a2``, ``a3`` (1 for facets: their own second moments)."""
    x_i = np.asarray(packing.positions)[net.i]
    if net.network == "cutoff":
        # the contact point of the sphere rules OOFEM runs: the link midpoint
        poly, factor = _regular_polygons(net, x_i + 0.5 * net.d)
        return list(poly), factor
    from micromacro.core.tessellation import facets

    radii = np.asarray(packing.radii)
    weights = radii * radii if net.network == "laguerre" else None
    f = facets(packing.positions, packing.cell, weights, min_area=min_area)
    if not (np.array_equal(f.i, net.i) and np.array_equal(f.j, net.j)):  # pragma: no cover
        raise RuntimeError("the facets are not the network's links")
    return [x_i[k] + f.vertices[f.offsets[k] : f.offsets[k + 1]] for k in range(f.count)], 1.0


def _numbers(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def _element_lines(net: LinkNetwork, node_of: np.ndarray, control: int, polys) -> list[str]:
    """The ``lattice3d`` / ``lattice3dboundary`` records, one per link."""
    codes = location_codes(net.shift)
    lines = []
    for k in range(net.count):
        a, b = int(node_of[net.i[k]]), int(node_of[net.j[k]])
        coords = f"polycoords {3 * len(polys[k])} {_numbers(np.ravel(polys[k]))}"
        if codes[k] == 0:
            lines.append(f"lattice3d {k + 1} nodes 2 {a} {b} crossSect 1 mat 1 {coords}")
        else:
            lines.append(
                f"lattice3dboundary {k + 1} nodes 3 {a} {b} {control} crossSect 1 mat 1 "
                f"location 2 0 {int(codes[k])} {coords}"
            )
    return lines


def oofem_deck(
    packing: Packing,
    net: LinkNetwork,
    model: OofemModel,
    output: str,
    *,
    min_area: float = 0.0,
    header: str = "micromacro export-oofem",
) -> str:
    """The OOFEM deck of ``net`` under ``model`` (module docstring).

    Parameters
    ----------
    packing : the packing of ``net`` (node coordinates, facet polygons)
    net : the link network (checked by :func:`check_oofem`)
    model : the :class:`OofemModel`
    output : the output file named on the deck's first line
    min_area : the facet networks' ``min_area`` (to rebuild their polygons)
    header : the deck's description line

    Returns
    -------
    str
        The deck; node n + 1 (n the linked particles) is the control node.
    """
    check_oofem(net)
    linked = np.flatnonzero(net.degree > 0)
    node_of = np.zeros(net.n_particles, dtype=np.int64)
    node_of[linked] = np.arange(1, linked.size + 1)
    control = linked.size + 1
    polys, factor = oofem_sections(packing, net, min_area)
    edges = np.diag(packing.cell.matrix)
    lines = [
        output,
        header,
        "LinearStatic nsteps 6 nmodules 0",
        "domain 3dLattice",
        f"OutputManager tstep_all dofman_output {{{control}}}",
        f"ndofman {control} nelem {net.count} ncrosssect 1 nmat 1 nbc 7 nic 0 nltf 6 nset 0",
    ]
    pos = np.asarray(packing.positions)[linked]
    for k, x in enumerate(pos):
        fixed = " bc 6 1 1 1 0 0 0" if k == 0 else ""  # no rigid translation
        lines.append(f"node {k + 1} coords 3 {_numbers(x)}{fixed}")
    loads = " ".join(str(2 + k) for k in range(6))
    lines.append(
        f"node {control} coords 3 {_numbers(edges)} dofidmask 6 {' '.join(map(str, CONTROL_DOFS))}"
        f" load 6 {loads}"
    )
    lines += _element_lines(net, node_of, control, polys)
    lines += ["latticecs 1 material 1", model.material(factor)]
    lines.append("BoundaryCondition 1 loadTimeFunction 1 prescribedvalue 0.0")
    for k in range(6):
        unit = " ".join("1.0" if q == k else "0.0" for q in range(6))
        lines.append(f"NodalLoad {2 + k} loadTimeFunction {1 + k} components 6 {unit}")
    lines += [f"PeakFunction {1 + k} t {float(k + 1)!r} f(t) 1.0" for k in range(6)]
    return "\n".join(lines) + "\n"


def run_deck(path: str, cell_edges: np.ndarray, volume: float) -> np.ndarray:
    """Run the deck at ``path`` in-process with the ``oofem`` package; its D_e (6, 6).

    The control node is the deck's last node; its six DOF values after step k are column
    k of the compliance C_U (unit generalised forces). OOFEM's console output is appended
    to ``path + ".log"``. InputError naming the install command when ``oofem`` is missing.
    """
    try:
        import oofem
    except ImportError as err:
        raise InputError(f"--run needs the oofem package: {OOFEM_INSTALL}") from err
    from micromacro.util import native_stdout_to

    deck = Path(path).resolve()
    # OOFEM's console output goes to DECK.log; the output file the deck names lands beside it
    with native_stdout_to(deck.with_name(deck.name + ".log")), contextlib.chdir(deck.parent):
        return _solve(oofem, deck, cell_edges, volume)


def _solve(oofem, deck: Path, cell_edges: np.ndarray, volume: float) -> np.ndarray:
    """The six steps of the deck, one by one; D_e from the control node's DOF values."""
    reader = oofem.OOFEMTXTDataReader(str(deck))
    problem = oofem.InstanciateProblem(reader, oofem.problemMode.processor, 0, None, False)
    problem.checkProblemConsistency()
    domain = problem.giveDomain(1)
    control = domain.giveDofManager(domain.giveNumberOfDofManagers())
    C = np.empty((6, 6))
    for k in range(6):
        problem.preInitializeNextStep()
        step = problem.giveNextStep()
        problem.solveYourselfAt(step)
        for q, dof in enumerate(CONTROL_DOFS):
            C[q, k] = control.giveDofWithID(dof).giveUnknown(oofem.ValueModeType.VM_Total, step)
        problem.updateYourself(step)
        problem.terminate(step)  # the step's output, as oofem -f writes it
    problem.terminateAnalysis()
    S = np.diag(np.asarray(cell_edges, float)[[0, 1, 2, 2, 2, 1]])
    try:
        K = np.linalg.inv(C) if np.isfinite(C).all() else np.full((6, 6), np.nan)
    except np.linalg.LinAlgError:  # a singular compliance: no D_e (remeasure says why)
        K = np.full((6, 6), np.nan)
    return S @ K @ S / volume


def remeasure(packing: Packing, net: LinkNetwork, model: OofemModel, deck: str) -> dict:
    """Run ``deck`` (written by :func:`oofem_deck` for ``net``) and compare with micromacro:
    the record of :func:`micromacro.engines.compare.compare` (``D_oofem``, ...)."""
    import time

    from micromacro.engines.compare import compare

    t0 = time.perf_counter()
    D = run_deck(deck, np.diag(packing.cell.matrix), packing.cell.volume)
    seconds = time.perf_counter() - t0
    if not np.isfinite(D).all():
        raise InputError(_singular_message(net, model))
    k = {"kn": model.kn, "ks": model.ks, "kb_kn": model.kb_kn, "kt_ks": model.kt_ks}
    return compare("oofem", D, seconds, net, k, packing.positions)


def _singular_message(net: LinkNetwork, model: OofemModel) -> str:
    """Why OOFEM's D_e came out NaN: its skyline LDL has met a singular stiffness (a
    mechanism micromacro's solve pins but OOFEM's does not), and what removes it."""
    ones = int(np.count_nonzero(net.degree == 1)) if model.kb_kn == 0 else 0
    if ones:
        cause = f"{ones} particles with one link (free to roll and spin about it)"
    else:
        cause = "a mechanism (e.g. the checkerboard rotation of a simple cubic lattice)"
    cure = "a larger --rint-ratio"
    if model.kb_kn == 0:
        cure = "moment springs (--kb-kn X --kt-ks X*k_N/k_S) or " + cure
    return (
        f"OOFEM's solve failed (its D_e is NaN): its skyline solver needs a non-singular "
        f"stiffness, and this network has {cause}, which micromacro's solve pins but OOFEM's "
        f"does not; use {cure}"
    )


def oofem_text(model: EngineModel, header: list[str]) -> tuple[str, dict, str | None]:
    """What ``calibrate --engine oofem`` prints (the material and cross-section records),
    the numbers by name, and why OOFEM does not run the model (None if it does)."""
    mismatch = _rule_mismatch(model)
    try:
        oo = OofemModel(model.kn, model.ks, model.kb_kn, model.kt_ks)
    except InputError as err:  # one a2 for bending and twist
        mismatch = mismatch or str(err)
        oo = OofemModel(model.kn, model.ks)
    # the sphere models' 8-gon gets a2 times I_circle/I_polygon; facets keep their own moments
    factor = _polygon_factor() if model.network == "cutoff" else 1.0
    lines = ["OOFEM lattice3d (latticelinearelastic; micromacro export-oofem writes the deck)"]
    lines += header + ([f"WARNING: {mismatch}"] if mismatch else [])
    lines += [oo.material(factor), "latticecs 1 material 1"]
    if model.network == "cutoff":
        lines.append(
            f"e = k_N, a1 = k_S/k_N, a2 = kb_kn*{factor:.8f} (the {POLYGON_SIDES}-gon "
            "of area A that export-oofem writes as polycoords at the link midpoint)"
        )
    else:
        lines.append(
            "e = k_N, a1 = k_S/k_N, a2 = kb_kn (export-oofem writes the facet polygons as "
            "polycoords: their own second moments)"
        )
    params = {"e": oo.kn, "a1": oo.ks / oo.kn, "a2": oo.kb_kn * factor}
    return "\n".join(lines) + "\n", params, mismatch


def _rule_mismatch(model: EngineModel) -> str | None:
    """Why OOFEM's lattice3d (the mid-plane contact) does not run ``model``'s rule, or None:
    it runs ``paper`` (``gap`` for equal spheres) on cutoff networks, ``facet`` on Voronoi
    facets and ``oofem-lattice`` on any facets (:func:`check_oofem`)."""
    rule = model.link_rule
    if model.network == "cutoff":
        if rule == "paper" or (rule == "gap" and model.equal_spheres):
            return None
        fix = "--link-rule paper"
    else:
        if rule == "oofem-lattice" or (rule == "facet" and model.network == "voronoi"):
            return None
        fix = "--link-rule oofem-lattice"
    return (
        f"OOFEM's lattice3d has the mid-plane contact, not {rule!r} on a {model.network} "
        f"network: these numbers are for a different model; calibrate with {fix}"
    )
