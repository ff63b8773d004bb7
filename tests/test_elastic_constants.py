"""The constants derived from D_e (eq. 25–29, the isotropic projection, eq. 11–17) against
an independent implementation written from the paper with fourth-order tensors.

Nothing here uses micromacro's elastic, stiffness or theory code: the orthotropic
constants come from C_e = D_e⁻¹ read literally (eq. 25), the isotropic projection from
the Frobenius inner products of the fourth-order tensor with I_V and I_S − I_V, the affine
stiffness from the link energy ½ A L (k_N ε_N² + k_S |ε_S|²) of an affine strain, and
eq. 16–17 from the paper's formulas.
"""

import numpy as np
import pytest

import micromacro as mm

from .lattices import fcc, random_dense

PAIRS = [(0, 0), (1, 1), (2, 2), (1, 2), (2, 0), (0, 1)]
NU_IJ = [(0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)]
DELTA = np.eye(3)
I_V = np.einsum("ij,kl->ijkl", DELTA, DELTA) / 3.0
I_S = 0.5 * (np.einsum("ik,jl->ijkl", DELTA, DELTA) + np.einsum("il,jk->ijkl", DELTA, DELTA))


def rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.abs(a - b).max() / np.abs(b).max())


def tensor(D):
    """Voigt (engineering shear) -> fourth-order tensor with minor symmetries."""
    C = np.zeros((3, 3, 3, 3))
    for I, (i, j) in enumerate(PAIRS):
        for J, (k, l) in enumerate(PAIRS):
            for a, b in {(i, j), (j, i)}:
                for c, d in {(k, l), (l, k)}:
                    C[a, b, c, d] = D[I, J]
    return C


def voigt(C):
    return np.array([[C[i, j, k, l] for (k, l) in PAIRS] for (i, j) in PAIRS])


def rotate(D, R):
    return voigt(np.einsum("ia,jb,kc,ld,abcd->ijkl", R, R, R, R, tensor(D)))


def ref_constants(D):
    C = np.linalg.inv(D)
    E = 1.0 / np.diag(C)[:3]
    nu = np.array([-C[j, i] / C[i, i] for i, j in NU_IJ])  # eps_j = -nu_ij sigma_i / E_i
    G = 1.0 / np.diag(C)[3:]
    Em, num = E.mean(), nu.mean()
    Giso = Em / (2 * (1 + num))
    vanish = np.zeros((6, 6), bool)
    vanish[:3, 3:] = vanish[3:, :3] = True
    vanish[3:, 3:] = ~np.eye(3, dtype=bool)
    aniso = {
        "dE_E": np.abs(E - Em).max() / Em,
        "dnu_nu": np.abs(nu - num).max() / abs(num),
        "dG_G": np.abs(G - Giso).max() / Giso,
        "Delta_D": np.abs(D[vanish]).max() / Em,
    }
    T = tensor(0.5 * (D + D.T))
    K = np.sum(T * I_V) / np.sum(I_V * I_V) / 3.0
    Gp = np.sum(T * (I_S - I_V)) / np.sum((I_S - I_V) ** 2) / 2.0
    iso = {
        "K": K,
        "G": Gp,
        "E": 9 * K * Gp / (3 * K + Gp),
        "nu": (3 * K - 2 * Gp) / (2 * (3 * K + Gp)),
    }
    return E, nu, G, aniso, iso


def ref_affine(net, kn, ks):
    strains = []
    for i, j in PAIRS:
        e = np.zeros((3, 3))
        e[i, j] = e[j, i] = 1.0 if i == j else 0.5
        strains.append(e)
    en = np.einsum("Iab,mb->mIa", np.array(strains), net.normal)
    a = np.einsum("mIa,ma->mI", en, net.normal)
    b = en - a[:, :, None] * net.normal[:, None, :]
    w = np.broadcast_to(net.area, (net.count,)) * net.length / net.volume
    return kn * np.einsum("m,mI,mJ->IJ", w, a, a) + ks * np.einsum("m,mIa,mJa->IJ", w, b, b)


def ref_theory(net, kn, ks):
    s = float(np.sum(np.broadcast_to(net.area, (net.count,)) * net.length)) / net.volume
    return {"E": s / 3 * kn * (2 * kn + 3 * ks) / (4 * kn + ks), "nu": (kn - ks) / (4 * kn + ks)}


def assert_matches_reference(res, net, kn, ks, tol=1e-11):
    E, nu, G, aniso, iso = ref_constants(np.asarray(res.D))
    assert rel(res.E, E) < tol and rel(res.nu, nu) < tol and rel(res.G, G) < tol
    assert rel([res.E_mean, res.nu_mean, res.G_mean], [E.mean(), nu.mean(), G.mean()]) < tol
    for k, v in aniso.items():
        assert res.anisotropy[k] == pytest.approx(v, rel=tol), k
    for k, v in iso.items():
        assert res.isotropic[k] == pytest.approx(v, rel=1e-10), k
    D_aff = ref_affine(net, kn, ks)
    assert rel(res.affine["D"], D_aff) < 1e-12
    th = ref_theory(net, kn, ks)
    assert res.theory["E"] == pytest.approx(th["E"], rel=1e-12)
    assert res.theory["nu"] == pytest.approx(th["nu"], abs=1e-14)
    # eq. 16-17 are the isotropic projection of eq. 11 for any link directions
    aff_iso = ref_constants(D_aff)[4]
    assert res.affine["E"] == pytest.approx(aff_iso["E"], rel=1e-10)
    assert aff_iso["E"] == pytest.approx(th["E"], rel=1e-10)
    assert aff_iso["nu"] == pytest.approx(th["nu"], abs=1e-10)


@pytest.fixture(scope="module")
def dense():
    return random_dense(300, seed=11)


def test_reference_on_isotropic_tensor_of_eq15():
    E, nu = 2.3, 0.21
    D = voigt(3 * E * nu / ((1 + nu) * (1 - 2 * nu)) * I_V + E / (1 + nu) * I_S)
    e, n, g, aniso, iso = ref_constants(D)
    assert np.allclose(e, E) and np.allclose(n, nu) and np.allclose(g, E / (2 * (1 + nu)))
    assert iso["E"] == pytest.approx(E) and iso["nu"] == pytest.approx(nu)
    assert max(aniso.values()) < 1e-14


@pytest.mark.parametrize("ks", [0.0, 0.2, 1.0, 5.0])
def test_random_packing_constants(dense, ks):
    net = mm.links(dense, 1.3)
    assert_matches_reference(mm.homogenize(net, 1.0, ks), net, 1.0, ks)


def test_synthetic_matrices_through_the_public_functions():
    from micromacro.core import elastic

    rng = np.random.default_rng(5)
    for _ in range(50):
        M = rng.normal(size=(6, 6))
        for D in (M @ M.T + 0.5 * np.eye(6), M @ M.T + 0.5 * np.eye(6) + 1e-3 * M):
            E, nu, G, aniso, iso = ref_constants(D)
            o = elastic.orthotropic(D)
            assert rel(o["E"], E) < 1e-12 and rel(o["nu"], nu) < 1e-12 and rel(o["G"], G) < 1e-12
            a = elastic.anisotropy(D, o["E"], o["nu"], o["G"])
            for k, v in aniso.items():
                assert a[k] == pytest.approx(v, rel=1e-12), k
            i = elastic.isotropic_fit(D)
            for k, v in iso.items():
                assert i[k] == pytest.approx(v, rel=1e-10, abs=1e-12), k


def test_general_rotation_triclinic_cell(dense):
    """A rotated packing in the rotated (triclinic) cell: D_e and every constant transform
    as a fourth-order tensor; the isotropic fit and eq. 16-17 are invariant. The axis-based
    measures of eq. 26-29 are not rotation invariant (the paper defines no search over
    orientations), so they are only checked against the reference on the rotated D_e."""
    q, r = np.linalg.qr(np.random.default_rng(2).normal(size=(3, 3)))
    R = q @ np.diag(np.sign(np.diag(r)))
    R[:, 0] *= np.sign(np.linalg.det(R))
    rotated = mm.Packing(dense.positions @ R.T, mm.Cell(R @ dense.cell.matrix), dense.radius)
    assert rotated.cell.kind == "triclinic"
    net0, net1 = mm.links(dense, 1.3), mm.links(rotated, 1.3)
    r0, r1 = mm.homogenize(net0, 1.0, 0.3), mm.homogenize(net1, 1.0, 0.3)
    assert_matches_reference(r1, net1, 1.0, 0.3)
    assert rel(r1.D, rotate(np.asarray(r0.D), R)) < 1e-9
    assert rel(r1.affine["D"], rotate(np.asarray(r0.affine["D"]), R)) < 1e-12
    E, nu, G, _, _ = ref_constants(rotate(np.asarray(r0.D), R))
    assert rel(r1.E, E) < 1e-8 and rel(r1.nu, nu) < 1e-8 and rel(r1.G, G) < 1e-8
    for k in ("E", "nu", "K", "G"):
        assert r1.isotropic[k] == pytest.approx(r0.isotropic[k], rel=1e-9), k
    for k in ("E", "nu"):
        assert r1.theory[k] == pytest.approx(r0.theory[k], rel=1e-13), k


@pytest.mark.parametrize("ks", [0.2, 3.0])
def test_fcc_cubic_relations(ks):
    """FCC at R_int/R = 1.05 (12 neighbours): D_e = D_aff is cubic, and the constants obey
    E = (C11 − C12)(C11 + 2C12)/(C11 + C12), ν = C12/(C11 + C12), G = C44; the isotropic
    projection is K = (C11 + 2C12)/3, G = (C11 − C12 + 3C44)/5 (the Voigt average)."""
    p = fcc(4)
    net = mm.links(p, 1.05)
    res = mm.homogenize(net, 1.0, ks)
    assert_matches_reference(res, net, 1.0, ks)
    D = np.asarray(res.D)
    c11, c12, c44 = D[0, 0], D[0, 1], D[3, 3]
    assert np.allclose(np.diag(D)[:3], c11) and np.allclose(np.diag(D)[3:], c44)
    assert np.allclose([D[0, 2], D[1, 2]], c12)
    E, nu = (c11 - c12) * (c11 + 2 * c12) / (c11 + c12), c12 / (c11 + c12)
    assert np.allclose(res.E, E, rtol=1e-12) and np.allclose(res.nu, nu, rtol=1e-10)
    assert np.allclose(res.G, c44, rtol=1e-12)
    assert res.isotropic["K"] == pytest.approx((c11 + 2 * c12) / 3, rel=1e-12)
    assert res.isotropic["G"] == pytest.approx((c11 - c12 + 3 * c44) / 5, rel=1e-12)
    Giso = E / (2 * (1 + nu))
    assert res.anisotropy["dG_G"] == pytest.approx(abs(c44 - Giso) / Giso, rel=1e-10)
    assert res.anisotropy["dE_E"] < 1e-10 and res.anisotropy["Delta_D"] < 1e-10


def test_eq16_17_of_a_negative_ratio_is_nan():
    """nu_of_ratio(-5) returned -6: no stiffness ratio is negative."""
    from micromacro.theory import nu_of_ratio, shape_of_ratio

    assert np.isnan(nu_of_ratio(-5.0)) and np.isnan(shape_of_ratio(-0.1))
    assert nu_of_ratio(0.0) == 0.25 and nu_of_ratio(np.inf) == -1.0
