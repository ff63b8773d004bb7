"""Issue 25: link networks from the periodic Voronoi and Laguerre tessellation."""

import itertools
import json

import numpy as np
import pytest
from scipy.spatial import ConvexHull, Voronoi
from scipy.spatial.transform import Rotation

import micromacro as mm
from micromacro.core.tessellation import half_facets
from micromacro.errors import InputError

from .lattices import bcc, fcc, polydisperse, random_dense
from .test_cells import _rotate_voigt
from .test_independent import hessian


@pytest.fixture(scope="module")
def dense():
    return random_dense(40, seed=0, fraction=0.6)


@pytest.fixture(scope="module")
def poly():
    return polydisperse(40, seed=0, fuzz=0.3)


def _nets(dense, poly):
    return [mm.links(dense, network="voronoi"), mm.links(poly, network="laguerre")]


def _weights(p, network):
    return None if network == "voronoi" else np.asarray(p.radii) ** 2


@pytest.mark.parametrize("network", ["voronoi", "laguerre"])
def test_cells_tile_the_cell_and_close(dense, poly, network):
    p = dense if network == "voronoi" else poly
    h = half_facets(p.positions, p.cell, _weights(p, network))
    d = p.positions[h.j] + p.cell.images(h.shift) - p.positions[h.i]
    n = d / np.linalg.norm(d, axis=1)[:, None]
    volumes = []
    for k in range(p.n):
        own = np.flatnonzero(h.i == k)
        closure = (h.area[own, None] * n[own]).sum(axis=0)  # Σ A n over the cell = 0
        assert np.abs(closure).max() < 1e-12 * h.area[own].sum()
        verts = np.concatenate([h.vertices[h.offsets[f] : h.offsets[f + 1]] for f in own])
        volumes.append(ConvexHull(verts).volume)  # an independent volume of the cell
    assert abs(sum(volumes) - p.cell.volume) < 1e-12 * p.cell.volume
    net = mm.links(p, network=network)
    assert abs(np.sum(net.area * net.length) - 3 * p.cell.volume) < 1e-12 * p.cell.volume
    assert abs(net.geometry_ratio - 1.0) < 1e-12


@pytest.mark.parametrize("network", ["voronoi", "laguerre"])
def test_each_facet_seen_from_both_cells(dense, poly, network):
    p = dense if network == "voronoi" else poly
    h = half_facets(p.positions, p.cell, _weights(p, network))
    key = {(i, j, tuple(k)): a for i, j, k, a in zip(h.i, h.j, h.shift, h.area)}
    arm = {(i, j, tuple(k)): c for i, j, k, c in zip(h.i, h.j, h.shift, h.arm)}
    assert len(key) == h.count
    for (i, j, k), a in key.items():
        twin = (j, i, tuple(-np.array(k)))
        assert twin in key and abs(key[twin] - a) < 1e-12 * a
        d = p.positions[j] + p.cell.images(np.array([k]))[0] - p.positions[i]
        assert np.abs(arm[twin] - (arm[(i, j, k)] - d)).max() < 1e-10  # the same centroid


def test_fcc_voronoi_cells_are_rhombic_dodecahedra():
    p = fcc(2)  # a = 2√2 R: 12 facets per cell, area a²√2/8, centroids at the midpoints
    net = mm.links(p, network="voronoi")
    a = 2.0 * np.sqrt(2.0)
    assert np.all(net.degree == 12) and net.count == 6 * p.n
    assert np.abs(net.area - a * a * np.sqrt(2.0) / 8.0).max() < 1e-12
    assert np.abs(net.contact - 0.5 * net.d).max() < 1e-12
    D = mm.homogenize(net, 1.0, 0.0, rtol=1e-12).D
    # by hand: D_ijkl = Σ A L n_i n_j n_k n_l / V over 6 links of A = √2, L = 2 per a³/4
    hand = np.zeros((6, 6))
    hand[:3, :3] = 0.25
    hand[[0, 1, 2], [0, 1, 2]] = 0.5
    hand[[3, 4, 5], [3, 4, 5]] = 0.25
    assert np.abs(D - hand).max() < 1e-9


def test_bcc_voronoi_cells_are_truncated_octahedra():
    p = bcc(3)  # a = 4R/√3: 8 hexagons 3√3a²/16, 6 squares a²/8
    net = mm.links(p, network="voronoi")
    a = 4.0 / np.sqrt(3.0)
    hexagon, square = 3.0 * np.sqrt(3.0) * a * a / 16.0, a * a / 8.0
    assert np.all(net.degree == 14)
    is_hex = np.abs(net.length - a * np.sqrt(3.0) / 2.0) < 1e-9
    assert is_hex.sum() == 4 * p.n and (~is_hex).sum() == 3 * p.n
    assert np.abs(net.area[is_hex] - hexagon).max() < 1e-12
    assert np.abs(net.area[~is_hex] - square).max() < 1e-12
    h = half_facets(p.positions, p.cell)
    sizes = np.bincount(np.diff(h.offsets))
    assert sizes[6] == 8 * p.n and sizes[4] == 6 * p.n
    # squares: I1 = I2 = e⁴/12 with e² = a²/8; regular hexagon: 5√3 e⁴/16
    e2 = a * a / 8.0
    I = net.section.inertia
    assert np.abs(I[~is_hex] - e2 * e2 / 12.0).max() < 1e-12
    assert np.abs(I[is_hex] - 5.0 * np.sqrt(3.0) * e2 * e2 / 16.0).max() < 1e-12


def _scipy_voronoi_facets(p):
    """The facets of the central copy by scipy.spatial.Voronoi on 27 copies (no package code)."""
    H, x, n = p.cell.matrix, p.positions, p.n
    shifts = [np.array(k) for k in itertools.product((0, -1, 1), repeat=3)]
    vor = Voronoi(np.concatenate([x + H @ k for k in shifts]))
    out = {}
    for (a, b), verts in zip(vor.ridge_points, vor.ridge_vertices):
        i, j = (a, b) if a < b else (b, a)
        if i >= n or -1 in verts:
            continue
        k, jj = shifts[j // n], j % n
        if i > jj:
            continue
        V = vor.vertices[verts]
        o = V.mean(axis=0)
        nrm = x[jj] + H @ k - x[i]
        nrm /= np.linalg.norm(nrm)
        u = np.cross(nrm, [1.0, 0.0, 0.0] if abs(nrm[0]) < 0.9 else [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        v = np.cross(nrm, u)
        V = V[np.argsort(np.arctan2((V - o) @ v, (V - o) @ u))]
        area, mom = 0.0, np.zeros(3)
        for q in range(len(V)):
            t = 0.5 * np.cross(V[q] - o, V[(q + 1) % len(V)] - o) @ nrm
            area += t
            mom += t * (o + V[q] + V[(q + 1) % len(V)]) / 3.0
        out[(i, jj, tuple(k))] = (area, mom / area - x[i])
    return out


def _facet_energy(n, I, J, Hk, d, c_i, A, kn, ks):
    """Energies of a batch of DOF vectors (6n + 6): rigid bodies at the contact points c."""
    c_j = c_i - d
    L = np.linalg.norm(d, axis=1)
    nrm = d / L[:, None]
    pairs = [(0, 0), (1, 1), (2, 2), (1, 2), (2, 0), (0, 1)]

    def energy(dofs):
        u = dofs[:, : 6 * n].reshape(len(dofs), n, 6)
        eps = np.zeros((len(dofs), 3, 3))
        for a, (r, s) in enumerate(pairs):
            f = 1.0 if a < 3 else 0.5
            eps[:, r, s] += f * dofs[:, 6 * n + a]
            if r != s:
                eps[:, s, r] += f * dofs[:, 6 * n + a]
        wj = u[:, J, :3] + np.einsum("bpq,mq->bmp", eps, Hk) + np.cross(u[:, J, 3:], c_j)
        delta = wj - (u[:, I, :3] + np.cross(u[:, I, 3:], c_i))
        dn = np.einsum("bmk,mk->bm", delta, nrm)
        ds = delta - dn[..., None] * nrm
        e = 0.5 * A * kn / L * dn**2 + 0.5 * A * ks / L * np.einsum("bmk,bmk->bm", ds, ds)
        return e.sum(axis=1)

    return energy


def _reference_D(p, links, kn, ks):
    """D_e by a dense Schur complement of the literal energy's Hessian (one particle held)."""
    I = np.array([q[0] for q in links])
    J = np.array([q[1] for q in links])
    Hk = np.array([p.cell.matrix @ np.array(q[2]) for q in links])
    d = p.positions[J] + Hk - p.positions[I]
    A = np.array([q[3] for q in links])
    c_i = np.array([q[4] for q in links])
    n6 = 6 * p.n
    Hs = hessian(_facet_energy(p.n, I, J, Hk, d, c_i, A, kn, ks), n6 + 6)
    keep = np.r_[3:n6]
    Kuu, KuE, KEE = Hs[np.ix_(keep, keep)], Hs[keep, n6:], Hs[n6:, n6:]
    return (KEE - KuE.T @ np.linalg.pinv(Kuu, rcond=1e-10, hermitian=True) @ KuE) / p.cell.volume


def test_independent_reference_on_a_voronoi_network(dense):
    p = dense
    ref = _scipy_voronoi_facets(p)
    net = mm.links(p, network="voronoi")
    assert net.count == len(ref)
    for i, j, k, a, c in zip(net.i, net.j, net.shift, net.area, net.contact):
        A, cen = ref[(i, j, tuple(k))]
        assert abs(a - A) < 1e-10 * A and np.abs(c - cen).max() < 1e-10
    links = [(i, j, k, a, c) for (i, j, k), (a, c) in ref.items()]
    D_ref = _reference_D(p, links, 1.0, 0.3)
    D = mm.homogenize(net, 1.0, 0.3, rtol=1e-12).D
    assert np.abs(D - D_ref).max() < 1e-8 * np.abs(D_ref).max()


@pytest.mark.parametrize("rule", ["facet", "oofem-lattice"])
def test_literal_energy_on_the_package_laguerre_facets(poly, rule):
    # the assembly against the literal energy on the package's own facets; the fully
    # independent Laguerre geometry and D_e are in test_tessellation_reference.py
    p = poly
    net = mm.links(p, network="laguerre", link_rule=rule)
    c = net.contact
    if rule == "oofem-lattice":  # the offset across the link kept, on the mid-plane
        along = np.einsum("md,md->m", c, net.normal)
        c = c + (0.5 * net.length - along)[:, None] * net.normal
    links = list(zip(net.i, net.j, net.shift, net.area, c))
    D_ref = _reference_D(p, links, 1.0, 0.3)
    D = mm.homogenize(net, 1.0, 0.3, rtol=1e-12).D
    assert np.abs(D - D_ref).max() < 1e-8 * np.abs(D_ref).max()


def test_laguerre_rules_differ_and_voronoi_rules_coincide(dense, poly):
    on = {
        r: mm.homogenize(mm.links(poly, network="laguerre", link_rule=r), 1, 0.3).D
        for r in ("facet", "oofem-lattice")
    }
    assert np.abs(on["facet"] - on["oofem-lattice"]).max() > 1e-6 * np.abs(on["facet"]).max()
    vo = [
        mm.homogenize(mm.links(dense, network="voronoi", link_rule=r), 1, 0.3, rtol=1e-12).D
        for r in ("facet", "oofem-lattice")
    ]
    assert np.abs(vo[0] - vo[1]).max() < 1e-9 * np.abs(vo[0]).max()


@pytest.mark.parametrize("network", ["voronoi", "laguerre"])
def test_tiling_and_rotation_invariance(dense, poly, network):
    p = dense if network == "voronoi" else poly

    def D(q, **kw):
        return mm.homogenize(mm.links(q, network=network), 1.0, 0.3, rtol=1e-12, **kw).D

    base = D(p)
    tiled = D(p.tile((1, 1, 2)))
    assert np.abs(tiled - base).max() < 1e-9 * np.abs(base).max()
    Q = Rotation.from_euler("zyx", [0.3, 0.5, -0.2]).as_matrix()
    rotated = p.transformed(Q)
    assert rotated.cell.kind == "triclinic"
    assert np.abs(D(rotated) - _rotate_voigt(base, Q)).max() < 1e-9 * np.abs(base).max()
    moments = D(p, kb_kn=0.5, kt_ks=0.5)
    rot_m = D(rotated, kb_kn=0.5, kt_ks=0.5)
    assert np.abs(rot_m - _rotate_voigt(moments, Q)).max() < 1e-9 * np.abs(base).max()
    assert np.abs(moments - base).max() > 1e-4 * np.abs(base).max()  # the moments act


def test_facet_moments_use_the_polygon_and_circles_stay_unchanged(dense):
    from micromacro.core.rule_stiffness import moment_unit_blocks

    net = mm.links(dense, network="voronoi")
    sec = net.section
    assert np.all(sec.inertia[:, 0] >= sec.inertia[:, 1])
    assert np.abs(np.einsum("mkd,md->mk", sec.axes, net.normal)).max() < 1e-12
    B, T = moment_unit_blocks(net.normal, net.area, net.length, sec.bending(), sec.polar)
    circle_B, _ = moment_unit_blocks(net.normal, net.area, net.length)
    assert np.abs(np.trace(T, axis1=1, axis2=2) - sec.polar / net.length).max() < 1e-12
    # a polygon has a smaller polar moment than... its area's circle has the least J
    assert np.all(sec.polar >= net.area**2 / (2 * np.pi) * (1 - 1e-12))
    assert np.abs(B - circle_B).max() > 0


def test_min_area_drops_slivers(dense):
    full = mm.links(dense, network="voronoi")
    cut = mm.links(dense, network="voronoi", min_area=0.05)
    small = full.area < 0.05 * full.area.mean()
    assert small.any() and cut.count == full.count - int(small.sum())


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"network": "delaunay"}, "unknown network 'delaunay'"),
        ({"network": "voronoi", "rint_ratio": 1.2}, "takes no rint_ratio"),
        ({"network": "voronoi", "link_rule": "gap"}, "is a sphere rule"),
        ({"network": "laguerre", "link_rule": "yade-cpm"}, "is a sphere rule"),
        ({"network": "voronoi", "area": "mean"}, "area rule 'mean' is for sphere links"),
        ({"rint_ratio": 1.2, "link_rule": "facet"}, "needs a tessellation network"),
        ({"network": "voronoi", "min_area": 2.0}, "min_area must be in"),
    ],
)
def test_bad_input_is_a_one_line_error(dense, kwargs, message):
    with pytest.raises(InputError, match=message) as err:
        mm.links(dense, **kwargs)
    assert "\n" not in str(err.value)


def test_laguerre_empty_cell_and_a_one_sphere_voronoi_cell_are_refused():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 6.0, (40, 3))
    r = np.full(40, 1.0)
    x[0] = x[1] + [0.05, 0.0, 0.0]  # a small sphere inside a big neighbour's weight
    r[0] = 0.1
    with pytest.raises(InputError, match="empty Laguerre cell") as err:
        mm.links(mm.Packing(x, 6.0, radii=r), network="laguerre")
    assert "\n" not in str(err.value)
    with pytest.raises(InputError, match="packing too small for a periodic tessellation"):
        one = mm.Packing(np.array([[0.3, 1.1, 0.7]]), 2.0, 1.0)  # beyond one image layer
        mm.links(one, network="voronoi")


@pytest.mark.parametrize(
    "packing",
    [
        bcc(2),
        mm.Packing(np.array([[0.5, 0.5, 0.5], [1.5, 1.7, 1.2]]), 3.0, 0.4),
        polydisperse(10, seed=3, fuzz=0.3),
    ],
    ids=["bcc2", "two", "poly10"],
)
@pytest.mark.parametrize("network", ["voronoi", "laguerre"])
def test_small_cells_facets_at_several_images_give_the_d_of_their_tiling(packing, network):
    """A cell whose particles' cells meet two images of a neighbour or their own image
    (was refused): one link per facet, the D_e of the 3 x 3 x 3 tiling, sum A L = 3V."""
    net = mm.links(packing, network=network)
    tiled = mm.links(packing.tile(3), network=network)
    assert net.repeated_pairs and not tiled.repeated_pairs
    assert tiled.count == 27 * net.count
    assert net.geometry_ratio == pytest.approx(1.0, abs=1e-12)
    kw = {"kb_kn": 0.5, "kt_ks": 0.5}
    D = mm.homogenize(net, 1.0, 0.3, solver="dense", **kw).D
    D_tiled = mm.homogenize(tiled, 1.0, 0.3, solver="direct", **kw).D
    assert np.abs(D - D_tiled).max() < 1e-10 * np.abs(D_tiled).max()


def test_cli_network_voronoi_and_laguerre(dense, tmp_path, capsys):
    from micromacro.cli import main
    from micromacro.io import write_packing

    path = tmp_path / "p.txt"
    write_packing(dense, path)
    out = tmp_path / "o.json"
    code = main(["homogenize", str(path), "--network", "voronoi", "--ks-kn", "0.3",
                 "--json", str(out)])  # fmt: skip
    assert code == 0 and "geometry check sum(A L)/3V = 1" in capsys.readouterr().out
    d = json.loads(out.read_text())
    assert d["input"]["network"] == "voronoi" and d["input"]["rint_ratio"] is None
    assert d["input"]["link_rule"] == "facet" and abs(d["theory"]["geometry_ratio"] - 1) < 1e-12
    D = mm.homogenize(mm.links(dense, network="voronoi"), 1.0, 0.3).D
    assert np.abs(np.array(d["D"]) - D).max() < 1e-6 * np.abs(D).max()
    code = main(["homogenize", str(path), "--network", "laguerre", "--link-rule", "yade-cpm",
                 "--ks-kn", "0.3"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "is a sphere rule" in err and err.count("\n") == 1
    assert main(["homogenize", str(path), "--ks-kn", "0.3"]) == 2
    assert "needs --rint-ratio" in capsys.readouterr().err


def test_quality_report_fcc_and_random(dense, poly):
    from micromacro.core.tessellation import tessellation_report

    r = tessellation_report(mm.links(fcc(2, 1.0), network="voronoi"))
    assert r["facets_per_cell_min"] == r["facets_per_cell_max"] == 12
    assert r["facets_per_cell_mean"] == 12.0 and r["area_std"] < 1e-12 * r["area_mean"]
    assert r["area_min_rel"] == pytest.approx(1.0) and r["area_max_rel"] == pytest.approx(1.0)
    assert r["eccentricity_max"] < 1e-12  # rhombic dodecahedra: centroids at the midpoints
    lag = mm.links(poly, network="laguerre")
    r = tessellation_report(lag)
    assert r["facets_per_cell_mean"] == pytest.approx(2.0 * lag.count / poly.n)
    assert r["facets_per_cell_min"] == lag.degree.min() and r["area_mean"] == lag.area.mean()
    ecc = np.linalg.norm(lag.contact - 0.5 * lag.d, axis=1) / lag.length
    assert r["eccentricity_max"] == pytest.approx(ecc.max()) and r["eccentricity_max"] > 0
    assert r["geometry_ratio"] == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(InputError, match="tessellation network"):
        tessellation_report(mm.links(dense, 1.4))
    res = mm.homogenize(lag, 1.0, 0.3)
    assert (
        res.links["tessellation"] == r
        and "tessellation" not in mm.homogenize(mm.links(dense, 1.4), 1.0, 0.3).links
    )


def test_cli_prints_quality_report(dense, tmp_path, capsys):
    from micromacro.cli import main
    from micromacro.io import write_packing

    path = tmp_path / "p.txt"
    write_packing(dense, path)
    out = tmp_path / "o.json"
    args = ["homogenize", str(path), "--network", "voronoi", "--ks-kn", "0.3"]
    assert main(args + ["--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "tessellation: facets per cell" in text and "eccentricity |c - mid|/L" in text
    rep = json.loads(out.read_text())["links"]["tessellation"]
    assert rep["facets_per_cell_min"] >= 4 and rep["eccentricity_mean"] >= 0
