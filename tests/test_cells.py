"""Any periodic cell (issue 24): orthorhombic and triclinic cells give the D_e of the same
medium, rotate it as a fourth-order tensor, and bad cells are one-line errors."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import micromacro as mm
from micromacro.core.assembly import assemble_vector
from micromacro.core.cell import Cell, parse_cell
from micromacro.core.laws import arms_of_network
from micromacro.core.link_systems import rule_system
from micromacro.core.stiffness import block_pattern, strain_map
from micromacro.errors import InputError

from .lattices import fcc, polydisperse, random_dense

VOIGT_PAIRS = [(0, 0), (1, 1), (2, 2), (1, 2), (2, 0), (0, 1)]


def _D(p, rint=1.3, rule="paper", kn=1.0, ks=0.3, **kw):
    net = mm.links(p, rint, link_rule=rule)
    return mm.homogenize(net, kn, ks, rtol=1e-12, **kw).D


def _close(a, b, tol=1e-10):
    return np.abs(a - b).max() <= tol * np.abs(b).max()


def _rotate_voigt(D, Q):
    """D as the tensor C_ijkl (engineering shear: no factors on D's entries), rotated."""
    C = np.zeros((3, 3, 3, 3))
    for a, (i, j) in enumerate(VOIGT_PAIRS):
        for b, (k, m) in enumerate(VOIGT_PAIRS):
            for ii, jj in {(i, j), (j, i)}:
                for kk, mm_ in {(k, m), (m, k)}:
                    C[ii, jj, kk, mm_] = D[a, b]
    Cr = np.einsum("ai,bj,ck,dl,ijkl->abcd", Q, Q, Q, Q, C)
    return np.array([[Cr[i, j, k, m] for k, m in VOIGT_PAIRS] for i, j in VOIGT_PAIRS])


@pytest.fixture(scope="module")
def dense():
    return random_dense(60, seed=4, fraction=0.6)


@pytest.fixture(scope="module")
def poly():
    return polydisperse(160, seed=2, fuzz=0.25)


@pytest.mark.parametrize(
    "rule",
    ["paper", "gap", pytest.param("yade-cpm", marks=pytest.mark.slow)],  # 9.5 s
)
def test_tiling_1x1x2_is_an_orthorhombic_cell_with_the_same_D(poly, rule):
    tiled = poly.tile((1, 1, 2))
    assert tiled.cell.kind == "orthorhombic" and tiled.n == 2 * poly.n
    assert _close(_D(tiled, rule=rule), _D(poly, rule=rule))


@pytest.mark.parametrize("rule", ["paper", "gap", "yade-cohfrict"])
def test_sheared_cell_vectors_of_the_same_lattice_give_the_same_D(poly, rule):
    U = np.array([[1, 1, 0], [0, 1, 0], [0, 0, 1]])  # b -> a + b: the same lattice
    sheared = mm.Packing(poly.positions, poly.cell.matrix @ U, radii=poly.radii)
    assert sheared.cell.kind == "triclinic"
    assert _close(_D(sheared, rule=rule), _D(poly, rule=rule))


#: bases of a cell's own lattice so skewed that a width falls below the largest radius
SKEWS = [[[1, 0, 0], [5, 1, 0], [-3, 4, 1]], [[1, 12, 0], [0, 1, 0], [0, 0, 1]]]


@pytest.mark.parametrize("U", SKEWS)
@pytest.mark.parametrize("network", ["cutoff", "voronoi", "laguerre"])
def test_a_skewed_basis_of_the_lattice_gives_the_same_links_and_D(poly, U, network):
    """A YADE cell sheared without flipCell: widths far below a diameter, the same medium.
    Before, the Packing was refused ('narrower than the largest radius')."""
    skewed = mm.Packing(poly.positions, poly.cell.matrix @ np.array(U), radii=poly.radii)
    assert skewed.cell.min_width < poly.radii.max() < skewed.cell.lattice_width
    kw = {"rint_ratio": 1.3} if network == "cutoff" else {"network": network}
    net0, net = mm.links(poly, **kw), mm.links(skewed, **kw)
    assert net.count == net0.count and not net.repeated_pairs
    x = skewed.positions
    assert np.allclose(x[net.j] + skewed.cell.images(net.shift) - x[net.i], net.d, atol=1e-9)
    assert np.allclose(np.sort(net.length), np.sort(net0.length), rtol=1e-12)
    D0, D = (mm.homogenize(n, 1.0, 0.3, rtol=1e-12).D for n in (net0, net))
    assert _close(D, D0, 1e-9)


def test_reduced_cells_span_the_same_lattice_on_short_vectors():
    rng = np.random.default_rng(3)
    for _ in range(200):
        H0 = np.diag(rng.uniform(5, 15, 3)) + np.triu(rng.uniform(-3, 3, (3, 3)), 1)
        U = np.eye(3, dtype=np.int64)
        for _ in range(int(rng.integers(1, 10))):
            E = np.eye(3, dtype=np.int64)
            a, b = rng.choice(3, 2, replace=False)
            E[a, b] = rng.integers(-3, 4)
            U = U @ E
        cell = Cell(H0 @ U)
        reduced, V = cell.reduced()
        assert round(np.linalg.det(V)) == 1 and np.allclose(reduced.matrix, cell.matrix @ V)
        assert reduced.min_width >= cell.min_width
        assert cell.lattice_width >= 0.9 * Cell(H0).min_width
    for box in (Cell(3.0), Cell([1.0, 2.0, 3.0]), Cell([2, 0, 0, 0.5, 2, 0, 0, 0, 2])):
        assert box.reduced()[0] is box and box.lattice_width == box.min_width
    with pytest.raises(InputError, match="narrower than the largest radius"):
        mm.Packing([[0.0, 0.0, 0.0]], Cell([4, 0, 0, 8, 0.2, 0, 0, 0, 4]), radius=1.0)


@pytest.mark.parametrize("rule", ["paper", "gap"])
def test_rotated_input_gives_the_rotated_D(poly, rule):
    Q = Rotation.from_euler("zyx", [0.3, 0.5, -0.2]).as_matrix()
    rotated = poly.transformed(Q)
    assert rotated.cell.kind == "triclinic"
    assert _close(_D(rotated, rule=rule), _rotate_voigt(_D(poly, rule=rule), Q))


def test_fcc_in_its_cubic_and_in_its_primitive_rhombohedral_cell():
    cubic = fcc(2)
    a = cubic.cell.edge / 2
    prim = 0.5 * a * np.array([[0, 1, 1], [1, 0, 1], [1, 1, 0]], dtype=float).T  # columns
    n = 3
    k = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
    rhombo = mm.Packing(k @ prim.T + 0.3, n * prim, cubic.radius)
    assert rhombo.cell.kind == "triclinic" and rhombo.n == 27
    D_cubic, D_rhombo = _D(cubic, rint=1.05), _D(rhombo, rint=1.05)
    assert _close(D_rhombo, D_cubic)
    aff = mm.homogenize(mm.links(rhombo, 1.05), 1.0, 0.3).affine["D"]
    assert _close(D_rhombo, aff)  # every particle a centre of symmetry: affine


def _triclinic(p):
    F = np.array([[1.0, 0.2, -0.1], [0.0, 1.0, 0.15], [0.05, 0.0, 1.0]])
    return p.transformed(F)


@pytest.mark.parametrize("rule", ["gap", "yade-cpm", "yade-cpm-noratchet", "yade-cohfrict"])
def test_vector_arm_assembly_equals_the_closed_form(poly, rule):
    net = mm.links(_triclinic(poly), 1.3, link_rule=rule)
    ref = rule_system(net, 1.3, 0.4, "symmetric")
    G = strain_map(net.images, "symmetric")
    got = assemble_vector(
        block_pattern(net.n_particles, net.i, net.j),
        net.i,
        net.j,
        net.normal,
        net.area / net.length,
        arms_of_network(net),
        G,
        1.3,
        0.4,
        net.volume,
    )
    for name in ("K_uE", "K_EE"):
        assert _close(getattr(got, name), getattr(ref, name), 1e-12)
    assert got.symmetric == ref.symmetric == (rule == "gap")
    if not ref.symmetric:
        assert _close(got.K_Eu, ref.K_Eu, 1e-12)
    assert _close(got.K_uu.toarray(), ref.K_uu.toarray(), 1e-12)


def test_contacts_on_the_centre_line_given_explicitly_change_nothing(poly):
    net = mm.links(_triclinic(poly), 1.3, link_rule="gap")
    r = np.asarray(net.radii)
    a_i = r[net.i] + 0.5 * (net.length - r[net.i] - r[net.j])
    explicit = replace(net, contact=a_i[:, None] * net.normal)
    D_rule = mm.homogenize(net, 1.0, 0.3, rtol=1e-12).D
    assert _close(mm.homogenize(explicit, 1.0, 0.3, rtol=1e-12).D, D_rule)


def test_force_based_rules_refuse_off_line_contacts(poly):
    net = mm.links(poly, 1.3, link_rule="yade-cpm")
    with pytest.raises(InputError, match="energy-based rule"):
        mm.homogenize(replace(net, contact=0.5 * net.d), 1.0, 0.3)


def test_triclinic_D_is_below_the_affine_bound_and_symmetric(dense):
    res = mm.homogenize(mm.links(_triclinic(dense), 1.5), 1.0, 0.3)
    gap = np.linalg.eigvalsh(res.affine["D"] - res.D)
    assert gap.min() > -1e-9 * np.abs(res.D).max()
    assert np.allclose(res.D, res.D.T, atol=1e-10 * np.abs(res.D).max())
    assert res.input["cell_kind"] == "triclinic" and len(res.input["H"]) == 3


@pytest.mark.parametrize(
    "value, message",
    [
        ([[1, 0, 0], [0, 1, 0], [0, 0, -1]], "right-handed"),
        ([[1, 0, 0], [0, 1, 0], [0, 0, 0]], "positive number"),
        ([[1, 1, 0], [0, 0, 1], [0, 0, 1e-20]], "det H"),
        ([1, 2], "1 .cube., 3 .orthorhombic. or 9"),
        ([1, 2, 3, 4], "1 .cube., 3 .orthorhombic. or 9"),
        ([1, 0, 0, 0, 1, 0, 0, 0, float("nan")], "NaN or inf"),
        ([10, float("inf"), 10], "NaN or inf"),
    ],
)
def test_bad_cells_are_one_line_errors_naming_the_value(value, message):
    with pytest.raises(InputError, match=message) as err:
        Cell(value)
    assert "\n" not in str(err.value)


def _rel(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


@pytest.mark.parametrize("rule", ["paper", "gap", "yade-cpm", "yade-cohfrict"])
@pytest.mark.parametrize("rint", [1.6, 3.0])
def test_a_cell_narrower_than_the_cutoff_has_the_d_of_its_tiling(rule, rint):
    """12 spheres (cell 4.4 R): pairs link at several images (and, at f = 3, spheres to
    their own images); the same infinite assembly as the 3 x 3 x 3 tiling, whose cell is
    wide enough for single images (exact invariance; the tiling solved by SuperLU)."""
    p = random_dense(12, seed=1)
    net = mm.links(p, rint, link_rule=rule)
    assert net.repeated_pairs
    assert np.any(net.i == net.j) == (2 * rint > p.cell.min_width)  # own images within reach
    tiled = mm.links(p.tile(3), rint, link_rule=rule)
    assert tiled.count == 27 * net.count and not tiled.repeated_pairs
    D = mm.homogenize(net, 1.0, 0.3, solver="dense").D
    D_sa = mm.homogenize(net, 1.0, 0.3, solver="sa").D
    D_tiled = mm.homogenize(tiled, 1.0, 0.3, solver="direct").D
    assert _rel(D, D_tiled) < 1e-8 and _rel(D_sa, D) < 1e-8
    assert np.abs(D - D.T).max() < 1e-12 * np.abs(D).max() or rule.startswith("yade")


def test_a_reach_beyond_127_cells_is_refused():
    """Image shifts are int8: a cutoff of more than 127 cell widths would wrap them."""
    one = mm.Packing(np.array([[1.0, 1.0, 1.0]]), 2.0, 1.0)
    assert mm.links(one, 10.0).count > 0
    with pytest.raises(InputError, match="more than 127 cells"):
        mm.links(one, 200.0)


def test_merge_blocks_adds_the_blocks_at_one_place():
    import scipy.sparse as sp

    from micromacro.core.stiffness import merge_blocks

    rng = np.random.default_rng(0)
    indptr, indices = np.array([0, 3, 5, 5, 6]), np.array([1, 0, 1, 3, 3, 2])  # row 0 unsorted
    K = sp.bsr_matrix((rng.random((6, 6, 6)), indices, indptr), shape=(24, 24))
    M = merge_blocks(K)
    assert M.indptr.tolist() == [0, 2, 3, 3, 4] and M.indices.tolist() == [0, 1, 3, 2]
    assert np.abs(M.toarray() - K.toarray()).max() < 1e-15
    assert merge_blocks(M) is M  # nothing to merge: the same matrix


def test_one_sphere_simple_cubic_cell_equals_the_affine_sum():
    """One sphere in a cube of edge 2R: three self-image bars (six neighbours); every
    particle a centre of symmetry, so D_e is the affine sum (eq. 11), as for 27 spheres."""
    one = mm.Packing(np.array([[1.0, 1.0, 1.0]]), 2.0, 1.0)
    net = mm.links(one, 1.05)
    assert net.count == 3 and np.all(net.i == net.j) and net.degree.tolist() == [6]
    res = mm.homogenize(net, 1.0, 0.5)
    assert _rel(res.D, res.affine["D"]) < 1e-12
    assert _rel(res.D, mm.homogenize(mm.links(one.tile(3), 1.05), 1.0, 0.5).D) < 1e-12
    assert res.D[0, 0] == pytest.approx(np.pi / 4) and res.D[3, 3] == pytest.approx(np.pi / 16)


def test_a_thin_triclinic_cell_and_moment_springs_keep_the_tiling_invariance(dense):
    F = np.array([[1.0, 0.2, 0.0], [0.0, 1.0, 0.1], [0.0, 0.0, 0.45]])
    thin = dense.transformed(F)
    net = mm.links(thin, 1.6)
    assert net.repeated_pairs
    kw = {"kb_kn": 0.1, "kt_ks": 0.2}
    D = mm.homogenize(net, 1.0, 0.3, solver="dense", **kw).D
    D_tiled = mm.homogenize(mm.links(thin.tile((1, 1, 2)), 1.6), 1.0, 0.3, **kw).D
    assert _rel(D, D_tiled) < 1e-8


@pytest.mark.parametrize("engine", ["yade", "lammps", "oofem"])
def test_engines_refuse_a_pair_linked_at_several_images(engine, tmp_path):
    from micromacro.engines import check_script
    from micromacro.engines.lammps import check_lammps
    from micromacro.engines.oofem import check_oofem

    p = random_dense(12, seed=1)
    with pytest.raises(InputError, match="links each pair once, at its nearest image"):
        if engine == "yade":
            check_script(p, 1.6, kn=1.0, ks=0.2)
        else:
            (check_lammps if engine == "lammps" else check_oofem)(mm.links(p, 1.6))
    wide = mm.links(p.tile(3), 1.6)
    assert not wide.repeated_pairs
    (check_lammps if engine == "lammps" else check_oofem)(wide)  # no error


def test_widths_and_wrapping_of_a_triclinic_cell():
    c = Cell([4, 0, 0, 1, 3, 0, 0.5, 0.5, 2])  # a, b, c one after another
    assert np.allclose(c.matrix[:, 1], [1, 3, 0])
    assert c.volume == pytest.approx(24.0)
    # width across the faces spanned by (b, c) is V / |b x c|
    a, b, cc = c.matrix.T
    assert c.widths[0] == pytest.approx(c.volume / np.linalg.norm(np.cross(b, cc)))
    x = np.array([[-0.5, 7.0, 9.0], [3.9, 0.1, -0.2]])
    s = c.fractional(c.wrap(x))
    assert np.all((s >= 0) & (s < 1))
    assert np.allclose(np.round(c.fractional(c.wrap(x)) - c.fractional(x), 12) % 1.0, 0.0)


def test_parse_cell_forms():
    assert parse_cell("10").kind == "cube"
    assert parse_cell("6,9,12").kind == "orthorhombic"
    assert parse_cell("6 0 0 1 9 0 0 0 12").kind == "triclinic"
    with pytest.raises(InputError, match="got 2"):
        parse_cell("6,9")


EXTS = [".txt", ".data", ".dump", ".csv", ".xyz", ".vtu", ".vtp"]


@pytest.mark.parametrize("ext", EXTS)
@pytest.mark.parametrize("kind", ["orthorhombic", "triclinic"])
def test_every_format_keeps_the_cell(dense, tmp_path, ext, kind):
    from micromacro.io import read_any, write_any

    if ext == ".vtp":
        pytest.importorskip("vtk")
    if kind == "orthorhombic":
        p = dense.tile((1, 2, 1))
    else:  # LAMMPS's restricted form: a along x, b in the xy plane
        p = dense.transformed(np.array([[1.0, 0.3, -0.2], [0, 1, 0.25], [0, 0, 1]]))
    path = tmp_path / f"p{ext}"
    write_any(p, path)
    back = read_any(path)
    assert back.cell.kind == kind
    if ext == ".dump":  # a LAMMPS dump holds the bounding box: hi = (hi + max) - max
        assert np.allclose(back.cell.matrix, p.cell.matrix, rtol=1e-15, atol=0)
    else:
        assert np.array_equal(back.cell.matrix, p.cell.matrix)
    assert np.allclose(back.positions, p.positions, rtol=0, atol=1e-12)


def test_text_cell_lines_of_1_3_9_numbers(tmp_path):
    body = "1 1 1 0.5\n3 3 3 0.5\n"
    for line, kind in [
        ("10", "cube"),
        ("10 10 10", "cube"),
        ("6 9 12", "orthorhombic"),
        ("6 0 0 1 9 0 0 0 12", "triclinic"),
    ]:
        path = tmp_path / "p.txt"
        path.write_text(f"# cell {line}\n" + body)
        assert mm.read_packing(path).cell.kind == kind
    for line in ["6 9", "1 2 3 4", "1 2 3 4 5 6 7 8", "6 0 0 0 9 0 0 0 -12"]:
        path.write_text(f"# cell {line}\n" + body)
        with pytest.raises(InputError, match="p.txt:1") as err:
            mm.read_packing(path)
        assert "\n" not in str(err.value)


def test_a_nine_number_cell_is_not_replaced_by_a_given_cube(tmp_path):
    """Issue 28.1: the file's cell is the cell; a different --cell is an error."""
    path = tmp_path / "p.txt"
    path.write_text("# cell 10 0 0 0 10 0 0 0 20\n1 1 1 0.5\n3 3 13 0.5\n")
    assert mm.read_packing(path).cell.kind == "orthorhombic"
    with pytest.raises(InputError, match="file says cell"):
        mm.read_packing(path, cell=10.0)


@pytest.mark.parametrize("U", SKEWS)
def test_centres_in_the_reduced_cell_of_a_skewed_basis_are_wrapped(poly, U):
    """The centres of a cube given with a sheared basis of its lattice lie cells away in the
    basis's fractional coordinates, but inside its reduced cell (the cube): wrapped, not
    refused as 'far outside the cell' (before)."""
    from micromacro.core.packing import packing_from_arrays

    skewed = Cell(poly.cell.matrix @ np.array(U))
    assert np.abs(skewed.fractional(poly.positions)).max() > 2.0  # "far" in the basis given
    with pytest.warns(UserWarning, match="outside the cell were wrapped"):
        p = packing_from_arrays("f.txt", poly.positions, poly.radii, skewed, {})
    D0 = mm.homogenize(mm.links(poly, 1.3), 1.0, 0.3, rtol=1e-12).D
    assert _close(mm.homogenize(mm.links(p, 1.3), 1.0, 0.3, rtol=1e-12).D, D0, 1e-9)
    small = Cell(skewed.matrix / 3.0)
    with pytest.raises(InputError, match="far outside"):  # still: a cell 3x too small
        packing_from_arrays("f.txt", poly.positions, poly.radii, small, {})


@pytest.mark.filterwarnings("ignore:.*particle.s. outside the cell were wrapped")
def test_a_packing_read_into_a_cell_that_is_not_its_own_is_an_error(dense, tmp_path):
    """Issue 28.1: a 1 x 1 x 2 packing given a cube of its first edge overlaps once wrapped."""
    tall = dense.transformed(np.diag([1.0, 1.0, 2.0]))
    rows = np.column_stack([tall.positions, tall.radii])
    path = tmp_path / "export.txt"
    np.savetxt(path, rows, header="x y z r")  # YADE's export.text: no cell line
    assert mm.read_packing(path, cell=tall.cell.matrix).n == tall.n
    with pytest.raises(InputError, match="overlap heavily|far outside"):
        mm.read_packing(path, cell=dense.cell.edge)
    with pytest.raises(InputError, match="far outside"):
        mm.read_packing(path, cell=dense.cell.edge / 3)


def test_yade_spherepack_save_files_come_in(dense, tmp_path):
    """Issue 28.5: ``SpherePack.save()``: ``##PERIODIC:: LX LY LZ`` and 5 columns."""
    p = dense.tile((1, 1, 2))
    L = [float(v) for v in np.diag(p.cell.matrix)]
    lines = [f"##PERIODIC:: {L[0]!r} {L[1]!r} {L[2]!r}"]
    rows = np.column_stack([p.positions, p.radii]).tolist()
    lines += [f"{x!r} {y!r} {z!r} {r!r} -1" for x, y, z, r in rows]
    path = tmp_path / "pack.spheres"
    path.write_text("\n".join(lines) + "\n")
    back = mm.read_packing(path)
    assert back.cell == p.cell and np.array_equal(back.positions, p.positions)


def test_lammps_tilt_line_with_missing_values_is_refused(tmp_path):
    head = "t\n\n1 atoms\n\n0 4 xlo xhi\n0 4 ylo yhi\n0 4 zlo zhi\n{tilt}\nAtoms # sphere\n\n"
    for tilt in ["0.5 0.1 xy xz yz", "0.5 0.1 x xy xz yz"]:
        path = tmp_path / "t.data"
        path.write_text(head.format(tilt=tilt) + "1 1 1 1 1 1 1\n")
        with pytest.raises(InputError, match="tilt") as err:
            mm.read_packing(path)
        assert "\n" not in str(err.value)
    path.write_text(head.format(tilt="0.5 0.1 0.2 xy xz yz") + "1 1 1 1 1 1 1\n")
    assert np.allclose(mm.read_packing(path).cell.matrix[:, 1], [0.5, 4, 0])


def test_cli_homogenize_names_a_triclinic_cell_and_writes_H(dense, tmp_path, capsys):
    from micromacro.cli import main

    path = tmp_path / "tri.txt"
    mm.write_packing(_triclinic(dense), path)
    out = tmp_path / "o.json"
    assert (
        main(["homogenize", str(path), "--rint-ratio", "1.5", "--ks-kn", "0.2", "--json", str(out)])
        == 0
    )
    assert "cell triclinic, a b c = (" in capsys.readouterr().out
    import json

    H = np.array(json.loads(out.read_text())["input"]["H"])
    assert np.allclose(H, _triclinic(dense).cell.matrix)
    with pytest.raises(SystemExit) as err:
        main(["homogenize", str(path), "--rint-ratio", "1.5", "--cell", "5,5"])
    assert err.value.code == 2 and "got 2" in capsys.readouterr().err


def test_a_stretch_drops_the_generators_packing_fraction_from_meta():
    """transformed(2 I) kept meta['packing_fraction'] 0.64 (true: 0.08), written to files."""
    p = mm.pack(50, seed=0)
    stretched = p.transformed(2.0 * np.eye(3))
    assert "packing_fraction" not in stretched.meta and stretched.meta["seed"] == 0
    turned = p.transformed(Rotation.from_rotvec([0.1, 0.2, 0.3]).as_matrix())
    assert turned.meta["packing_fraction"] == p.meta["packing_fraction"]
