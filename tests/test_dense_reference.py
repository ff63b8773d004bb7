"""An independent dense D_e for every cutoff link rule, written from the documented formulas.

docs/model.md ("Unequal spheres"): Δ_N = n·w, Δ_S = P_t[β w − (b_i φ_i + b_j φ_j) × n],
f = (A/ℓ)(k_N Δ_N n + k_S Δ_S) on i and −f on j, torques t_i n × f on i and t_j n × f on
j, with (β, b, t) per rule and the area rules; the moment springs ½ θᵀ Q θ of
micromacro.core.rules. Links by brute force over every image within reach (L ≤ f·(R_i +
R_j); in a narrow cell a pair at several images and a sphere with its own), the
stiffness K = Tᵀ W B as dense 18 × 18 blocks, D_e = (K_EE − K_Eu K_uu⁺ K_uE)/V by an SVD
pseudo-inverse. Nothing is shared with micromacro's network, assembly or solvers.
"""

import itertools

import numpy as np
import pytest

import micromacro as mm

from .lattices import polydisperse

#: β, kinematic arms b, torque arms t: "half" L/2, "gap" R + g/2, "rad" R
RULES = {
    "paper": ("one", "half", "half"),
    "gap": ("one", "gap", "gap"),
    "yade-cpm": ("beta", "rad", "rad"),
    "yade-cpm-noratchet": ("one", "gap", "rad"),
    "yade-cohfrict": ("beta", "rad", "gap"),
    "pfc-pbond": ("one", "gap", "gap"),
}


def skew(a):
    S = np.zeros((len(a), 3, 3))
    S[:, 0, 1], S[:, 0, 2], S[:, 1, 2] = -a[:, 2], a[:, 1], -a[:, 0]
    return S - S.transpose(0, 2, 1)


def shifts_for(p, f):
    """Every image shift k within reach (|k_a| <= reach / w_a + 1): the 27 of
    {-1, 0, 1}^3 for a cell wider than the reach."""
    m = int(np.ceil(2.0 * f * p.radii.max() / p.cell.min_width)) if p.n else 1
    return np.array(list(itertools.product(range(-m, m + 1), repeat=3)), dtype=float)


def reference_D(p, f, kn, ks, rule, area, kb_kn=0.0, kt_ks=0.0):
    x, r, H, n = p.positions, p.radii, p.cell.matrix, p.n
    iu, ju = np.triu_indices(n, 0)  # a sphere with its own images (i = j) too
    links = []
    for k in shifts_for(p, f):
        d = x[ju] - x[iu] + H @ k
        on = np.linalg.norm(d, axis=1) <= f * (r[iu] + r[ju])
        if not k[np.flatnonzero(k)[:1]].sum() > 0:  # k = 0 or -k first: i = j once per bar
            on &= iu != ju
        links += [(a, b, H @ k, dd) for a, b, dd in zip(iu[on], ju[on], d[on])]
    i, j = np.array([q[0] for q in links]), np.array([q[1] for q in links])
    s, d = np.array([q[2] for q in links]), np.array([q[3] for q in links])
    L = np.linalg.norm(d, axis=1)
    nv = d / L[:, None]
    ri, rj = r[i], r[j]
    A = {"min": np.pi * np.minimum(ri, rj) ** 2, "mean": np.pi * ((ri + rj) / 2) ** 2}[area]
    ell = ri + rj if rule == "pfc-pbond" else L
    g = L - ri - rj
    arms = {"half": (L / 2, L / 2), "gap": (ri + g / 2, rj + g / 2), "rad": (ri, rj)}
    kind, bk, tk = RULES[rule]
    beta = (ri + rj) / L if kind == "beta" else np.ones(len(L))
    nn = nv[:, :, None] * nv[:, None, :]
    Pt = np.eye(3) - nn
    G = np.zeros((len(L), 3, 6))  # symmetric strain: Δ gains ε(E)·s
    for c, (a, b) in enumerate([(0, 0), (1, 1), (2, 2), (1, 2), (2, 0), (0, 1)]):
        G[:, a, c] += s[:, b] / (1 if c < 3 else 2)
        if c >= 3:
            G[:, b, c] += s[:, a] / 2
    Mw = nn + beta[:, None, None] * Pt
    Sn = skew(nv)
    B = np.concatenate(
        [-Mw, arms[bk][0][:, None, None] * Sn, Mw, arms[bk][1][:, None, None] * Sn, Mw @ G], 2
    )
    T = np.concatenate(
        [-np.repeat(np.eye(3)[None], len(L), 0), arms[tk][0][:, None, None] * Sn]
        + [np.repeat(np.eye(3)[None], len(L), 0), arms[tk][1][:, None, None] * Sn, G],
        2,
    )
    W = (A / ell)[:, None, None] * (kn * nn + ks * Pt)
    Q = (kb_kn * kn * A**2 / (4 * np.pi))[:, None, None] * Pt
    Q = (Q + (kt_ks * ks * A**2 / (2 * np.pi))[:, None, None] * nn) / ell[:, None, None]
    Kl = np.einsum("mai,mab,mbj->mij", T, W, B)
    Kl[:, 3:6, 3:6] += Q
    Kl[:, 3:6, 9:12] -= Q
    Kl[:, 9:12, 3:6] -= Q
    Kl[:, 9:12, 9:12] += Q
    idx = np.concatenate([6 * i[:, None] + np.arange(6), 6 * j[:, None] + np.arange(6)], 1)
    idx = np.concatenate([idx, np.broadcast_to(6 * n + np.arange(6), (len(L), 6))], 1)
    K = np.zeros((6 * n + 6, 6 * n + 6))
    np.add.at(K, (idx[:, :, None], idx[:, None, :]), Kl)
    nu = 6 * n
    keep = np.abs(np.diag(K)[:nu]) > 1e-12 * np.abs(np.diag(K)).max()
    Kuu, KuE, KEu = K[:nu, :nu][np.ix_(keep, keep)], K[:nu, nu:][keep], K[nu:, :nu][:, keep]
    X = np.linalg.pinv(Kuu, rcond=1e-11) @ KuE
    assert np.abs(Kuu @ X - KuE).max() < 1e-10 * np.abs(KuE).max()  # an equilibrium exists
    return (K[nu:, nu:] - KEu @ X) / p.volume, len(L)


@pytest.fixture(scope="module", name="poly")
def poly_fixture():
    return polydisperse(60, seed=3)


@pytest.mark.parametrize("rule", sorted(RULES))
@pytest.mark.parametrize("area", ["min", "mean"])
def test_every_cutoff_rule_matches_the_dense_reference(poly, rule, area):
    if rule == "pfc-pbond" and area != "min":
        pytest.skip("pfc-pbond takes the min area only")
    D_ref, m = reference_D(poly, 1.25, 1.0, 0.4, rule, area)
    net = mm.links(poly, rint_ratio=1.25, area=area, link_rule=rule)
    assert net.count == m
    D = mm.homogenize(net, kn=1.0, ks=0.4, rtol=1e-10).D
    assert np.abs(D - D_ref).max() <= 1e-8 * np.abs(D_ref).max()


@pytest.mark.parametrize("rule", sorted(RULES))
def test_a_cell_narrower_than_the_cutoff_matches_the_dense_reference(rule):
    """10 unequal spheres (cell about 4.6 R) at f = 2: pairs at several images and spheres
    with their own; the reference enumerates them itself and adds no blocks together."""
    p = polydisperse(10, seed=3, fuzz=0.3)
    D_ref, m = reference_D(p, 2.0, 1.0, 0.4, rule, "min", kb_kn=0.5, kt_ks=0.5)
    net = mm.links(p, rint_ratio=2.0, link_rule=rule)
    assert net.repeated_pairs and np.any(net.i == net.j) and net.count == m
    D = mm.homogenize(net, kn=1.0, ks=0.4, kb_kn=0.5, kt_ks=0.5, rtol=1e-10).D
    assert np.abs(D - D_ref).max() <= 1e-8 * np.abs(D_ref).max()


@pytest.mark.parametrize("rule", ["gap", "yade-cpm"])
def test_moment_springs_match_the_dense_reference(poly, rule):
    D_ref, _ = reference_D(poly, 1.25, 1.0, 0.4, rule, "min", kb_kn=2.0, kt_ks=0.5)
    net = mm.links(poly, rint_ratio=1.25, link_rule=rule)
    D = mm.homogenize(net, kn=1.0, ks=0.4, kb_kn=2.0, kt_ks=0.5, rtol=1e-10).D
    assert np.abs(D - D_ref).max() <= 1e-8 * np.abs(D_ref).max()
    D0 = mm.homogenize(net, kn=1.0, ks=0.4).D
    assert np.abs(D - D0).max() > 1e-3 * np.abs(D).max()  # the springs matter here
