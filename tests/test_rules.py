"""Link rules for unequal spheres: K = Tᵀ W B against link-by-link formulas (core.rules)."""

from __future__ import annotations

import numpy as np
import pytest

from micromacro import links, read_packing
from micromacro.core.assembly import assemble
from micromacro.core.neighbours import periodic_pairs
from micromacro.core.rule_stiffness import assemble_rule, link_maps
from micromacro.core.rules import LINK_RULES, check_rule, link_areas, link_arms
from micromacro.core.stiffness import strain_map
from micromacro.errors import InputError

RULES = list(LINK_RULES)


def _network(seed: int = 0, n: int = 60, cell: float = 6.0, f: float = 1.4):
    """Random polydisperse spheres, linked iff L <= f (R_i + R_j)."""
    rng = np.random.default_rng(seed)
    x = rng.random((n, 3)) * cell
    r = rng.uniform(0.4, 0.8, n)
    p = periodic_pairs(x, cell, 2 * f * r.max(), sort=True)
    length = np.linalg.norm(p.d, axis=1)
    keep = length <= f * (r[p.i] + r[p.j])
    i, j, shift, d, length = p.i[keep], p.j[keep], p.shift[keep], p.d[keep], length[keep]
    return dict(
        x=x,
        r=r,
        i=i,
        j=j,
        shift=shift,
        d=d,
        length=length,
        normal=d / length[:, None],
        cell=cell,
        n=n,
    )


def _system(net, rule, area="min", kn=1.0, ks=0.3):
    r_i, r_j = net["r"][net["i"]], net["r"][net["j"]]
    A = link_areas(area, r_i, r_j)
    arms = link_arms(rule, net["length"], r_i, r_j)
    G = strain_map(net["shift"] * net["cell"], "symmetric")
    sysm = assemble_rule(
        net["n"],
        net["i"],
        net["j"],
        net["normal"],
        A / net["length"],
        arms,
        G,
        kn,
        ks,
        net["cell"] ** 3,
    )
    return sysm, A, arms, G


def _forces_link_by_link(net, A, arms, G, q, kn, ks):
    """Internal force vector r = Tᵀ W Δ from the formulas of core.rules, one link at a time."""
    n = net["n"]
    u, phi, E = q[: 6 * n].reshape(n, 6)[:, :3], q[: 6 * n].reshape(n, 6)[:, 3:], q[6 * n :]
    out = np.zeros(6 * n + 6)
    for k in range(len(net["i"])):
        i, j, nk, L = net["i"][k], net["j"][k], net["normal"][k], net["length"][k]
        w = u[j] - u[i] + G[k] @ E
        Pt = np.eye(3) - np.outer(nk, nk)
        dn = nk @ w
        ds = Pt @ (arms.beta[k] * w - np.cross(arms.b_i[k] * phi[i] + arms.b_j[k] * phi[j], nk))
        f = A[k] / L * (kn * dn * nk + ks * ds)
        # applied: f and t_i n x f on i, -f and t_j n x f on j; r = -applied on particles
        out[6 * i : 6 * i + 3] -= f
        out[6 * i + 3 : 6 * i + 6] -= arms.t_i[k] * np.cross(nk, f)
        out[6 * j : 6 * j + 3] += f
        out[6 * j + 3 : 6 * j + 6] -= arms.t_j[k] * np.cross(nk, f)
        out[6 * n :] += G[k].T @ f
    return out


def _full(sysm):
    top = np.hstack([sysm.K_uu.toarray(), sysm.K_uE])
    return np.vstack([top, np.hstack([sysm.Eu, sysm.K_EE])])


@pytest.mark.parametrize("rule", RULES)
def test_assembled_matrix_equals_link_by_link_forces(rule):
    net = _network(1)
    kn, ks = 1.3, 0.4
    sysm, A, arms, G = _system(net, rule, "mean", kn, ks)
    q = np.random.default_rng(2).normal(size=6 * net["n"] + 6)
    assert np.allclose(
        _full(sysm) @ q, _forces_link_by_link(net, A, arms, G, q, kn, ks), rtol=1e-12, atol=1e-12
    )
    K = _full(sysm)
    asym = np.abs(K - K.T).max() / np.abs(K).max()
    assert (asym < 1e-14) == LINK_RULES[rule]


@pytest.mark.parametrize("rule", RULES)
def test_rigid_rotation_is_force_free(rule):
    """u = ω × x, φ = ω: every link's Δ (and so its force) vanishes, periodic links included."""
    net = _network(3)
    r_i, r_j = net["r"][net["i"]], net["r"][net["j"]]
    arms = link_arms(rule, net["length"], r_i, r_j)
    Bi, Bj, *_, M = link_maps(net["normal"], arms)
    omega = np.array([0.3, -0.7, 0.2])
    u = np.cross(omega, net["x"])
    qi = np.hstack([u[net["i"]], np.tile(omega, (len(net["i"]), 1))])
    qj = np.hstack([u[net["j"]], np.tile(omega, (len(net["i"]), 1))])
    jump = np.cross(omega, net["shift"] * net["cell"])  # the image moves with the rotation
    delta = (Bi @ qi[:, :, None] + Bj @ qj[:, :, None])[:, :, 0] + (M @ jump[:, :, None])[:, :, 0]
    assert np.any(net["shift"] != 0) and np.abs(delta).max() < 1e-13
    # the same rotation with β = 1, arms R (an energy-based rule that is not YADE's) is not free
    bad = link_arms("gap", net["length"], r_i, r_j)
    bad = type(bad)(bad.beta, r_i, r_j, r_i, r_j, True)
    Bi, Bj, *_, M = link_maps(net["normal"], bad)
    delta = (Bi @ qi[:, :, None] + Bj @ qj[:, :, None])[:, :, 0] + (M @ jump[:, :, None])[:, :, 0]
    assert np.abs(delta).max() > 1e-3


def test_paper_and_gap_equal_the_closed_form_for_equal_radii():
    p = read_packing("examples/random500.txt")
    net = links(p, 1.6)
    ref = assemble(net, 1.0, 0.3)
    r = np.full(p.n, p.radius)
    G = strain_map(net.shift * net.cell.edge, "symmetric")
    for rule in ("paper", "gap"):
        arms = link_arms(rule, net.length, r[net.i], r[net.j])
        s = assemble_rule(
            net.n_particles,
            net.i,
            net.j,
            net.normal,
            np.full(net.count, net.area) / net.length,
            arms,
            G,
            1.0,
            0.3,
            net.volume,
        )
        scale = np.abs(ref.K_uu).max()
        assert np.abs(s.K_uu - ref.K_uu).max() <= 1e-12 * scale
        assert np.allclose(s.K_uE, ref.K_uE, rtol=0, atol=1e-12 * scale)
        assert s.symmetric and np.allclose(s.Eu, ref.K_uE.T, rtol=0, atol=1e-12 * scale)
        assert np.allclose(s.K_EE, ref.K_EE, rtol=1e-12)


def test_area_rules_coincide_for_equal_radii_and_order_otherwise():
    r = np.full(4, 0.7)
    a = [link_areas(k, r, r) for k in ("min", "mean", "harmonic")]
    assert np.allclose(a[0], np.pi * 0.49) and np.allclose(a[0], a[1]) and np.allclose(a[1], a[2])
    ri, rj = np.array([0.5]), np.array([1.5])
    mn, me, ha = (link_areas(k, ri, rj)[0] for k in ("min", "mean", "harmonic"))
    assert mn < ha < me
    assert me == pytest.approx(np.pi) and ha == pytest.approx(np.pi * 0.75**2)


def test_yade_cpm_beta_and_arms():
    arms = link_arms("yade-cpm", np.array([2.2]), np.array([0.5]), np.array([1.5]))
    assert arms.beta[0] == pytest.approx(2.0 / 2.2) and arms.b_i[0] == 0.5 and arms.t_j[0] == 1.5
    gap = link_arms("gap", np.array([2.2]), np.array([0.5]), np.array([1.5]))
    assert gap.b_i[0] == pytest.approx(0.6) and gap.b_j[0] == pytest.approx(1.6)


@pytest.mark.parametrize("rule, area", [("yade", "min"), ("paper", "max")])
def test_unknown_rules_name_the_allowed_values(rule, area):
    with pytest.raises(InputError, match="allowed"):
        check_rule(rule, area)
