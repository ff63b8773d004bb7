"""Moment springs on the links (issue 18): k_B (I/L) θ_b and k_T (J/L) θ_t."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from micromacro import Homogenizer, Packing, homogenize, links
from micromacro.core import checks, homogenization, link_systems
from micromacro.core.assembly import assemble
from micromacro.core.rule_stiffness import assemble_rule, moment_bsr, moment_unit_blocks
from micromacro.core.rules import LINK_RULES, link_arms, moment_ratios
from micromacro.core.stiffness import strain_map
from micromacro.errors import IllConditionedError, InputError

from .lattices import polydisperse, random_dense, simple_cubic

TIGHT = {"rtol": 1e-11}


@pytest.fixture(scope="module")
def mono():
    return links(random_dense(150, seed=5, fraction=0.62), 1.3)


@pytest.fixture(scope="module")
def poly():
    return links(polydisperse(150, seed=2, fuzz=0.3), 1.3, area="mean", link_rule="gap")


def _chain(n: int = 4, radius: float = 0.5):
    """A straight periodic chain along x: n spheres spaced 2R·1 = 1 in a cell of edge n."""
    pos = np.c_[0.3 + np.arange(n), np.full(n, 2.0), np.full(n, 2.0)]
    net = links(Packing(pos, float(n), radius), 1.05)
    assert net.count == n and np.allclose(np.abs(net.normal[:, 0]), 1.0)
    return net


def _energy(net, q, kn, ks, kb_kn, kt_ks):
    """½ qᵀ K_uu q of the paper rule with moment springs."""
    sysm = assemble(net, kn, ks)
    sysm = link_systems.with_moments(sysm, link_systems.moment_units(net), kn * kb_kn, ks * kt_ks)
    return 0.5 * q @ (sysm.K_uu @ q)


@pytest.mark.parametrize("axis, ratio", [(0, "kt_ks"), (2, "kb_kn")])
def test_alternating_twist_or_bend_of_a_chain_stores_the_hand_energy(axis, ratio):
    """φ_k = ±θ/2 alternately: every link has |θ_j − θ_i| = θ and no shear (φ_i + φ_j = 0),
    so the energy is exactly n·½ k (I or J)/L θ² (J = A²/2π for twist, I = A²/4π)."""
    net, theta, kn, ks = _chain(), 0.01, 2.0, 0.7
    q = np.zeros(6 * net.n_particles)
    q[3 + axis :: 6] = theta / 2 * (-1.0) ** np.arange(net.n_particles)
    A, L = math.pi * 0.25, 1.0
    ratios = {"kb_kn": 0.0, "kt_ks": 0.0} | {ratio: 3.0}
    if ratio == "kt_ks":
        expected = net.count * 0.5 * (3.0 * ks) * (A * A / (2 * math.pi) / L) * theta**2
    else:
        expected = net.count * 0.5 * (3.0 * kn) * (A * A / (4 * math.pi) / L) * theta**2
    assert _energy(net, q, kn, ks, **ratios) == pytest.approx(expected, rel=1e-13)
    assert abs(_energy(net, q, kn, ks, 0.0, 0.0)) < 1e-15 * expected


def test_uniform_relative_twist_energy_per_link():
    """A uniform twist rate φ_k = kθ on the open links of a chain: ½ k_T J/L θ² per link."""
    net, theta, ks = _chain(6), 1e-3, 0.4
    open_links = np.flatnonzero(np.all(net.shift == 0, axis=1))
    MB, MT = moment_unit_blocks(net.normal, net.area, net.length)
    phi = np.zeros((net.n_particles, 3))
    phi[:, 0] = theta * np.arange(net.n_particles)
    rel = phi[net.j] - phi[net.i]
    per_link = 0.5 * np.einsum("pi,pij,pj->p", rel, 2.0 * ks * MT, rel)
    J = (math.pi * 0.25) ** 2 / (2 * math.pi)
    assert np.allclose(per_link[open_links], 0.5 * 2.0 * ks * J / 1.0 * theta**2, rtol=1e-13)
    assert np.abs(np.einsum("pi,pij,pj->p", rel, MB, rel)).max() < 1e-30  # no bending


@pytest.mark.parametrize("rule", list(LINK_RULES))
def test_rigid_rotation_stores_no_energy_with_moments(rule):
    """u = ω × x, φ = ω on the links inside the cell: no force, no moment, for every rule."""
    packing = polydisperse(80, seed=4, fuzz=0.3)
    net = links(packing, 1.4, link_rule=rule)
    inside = np.flatnonzero(np.all(net.shift == 0, axis=1))
    i, j, n = net.i[inside], net.j[inside], net.normal[inside]
    area, length = net.area[inside], net.length[inside]
    r = np.asarray(net.radii)
    arms = link_arms(rule, length, r[i], r[j])
    G = strain_map(np.zeros((inside.size, 3)))
    sysm = assemble_rule(net.n_particles, i, j, n, area / length, arms, G, 1.0, 0.3, net.volume)
    MB, MT = moment_unit_blocks(n, area, length)
    K = sysm.K_uu + moment_bsr(net.n_particles, i, j, 2.0 * MB + 5.0 * MT)
    omega = np.array([0.3, -0.7, 0.2])
    q = np.hstack(
        [np.cross(omega, packing.positions), np.tile(omega, (net.n_particles, 1))]
    ).ravel()
    scale = abs(K).max() * np.abs(q).max()
    assert np.abs(K @ q).max() < 1e-12 * scale
    q_spin = np.hstack([np.zeros((net.n_particles, 3)), np.tile(omega, (net.n_particles, 1))])
    assert np.abs(K @ q_spin.ravel()).max() > 1e-3 * scale  # rotations alone are not free


def test_zero_ratios_are_todays_model_bit_for_bit(mono, monkeypatch):
    base = homogenize(mono, 1.0, 0.2)
    h = Homogenizer(mono)
    monkeypatch.setattr(link_systems, "moment_units", _must_not_run)
    same = homogenize(mono, 1.0, 0.2, kb_kn=0, kt_ks=0.0)
    reused = h(1.0, 0.2, kb_kn=0.0, kt_ks=0)
    assert np.array_equal(base.D, same.D) and np.array_equal(base.E, same.E)
    assert np.array_equal(Homogenizer(mono)(1.0, 0.2).D, reused.D)
    assert same.input["kb_kn"] == 0.0 and same.input["kt_ks"] == 0.0


def _must_not_run(net):
    raise AssertionError("moment matrices assembled although kb_kn = kt_ks = 0")


def test_a_simple_cubic_lattice_is_unchanged_by_moment_springs():
    """By hand: every particle of a Bravais lattice is a centre of symmetry, so under a
    uniform strain all rotate alike (φ = 0 here): θ = 0 on every link, no moment energy."""
    net = links(simple_cubic(3), 1.05)
    D0 = homogenize(net, 1.0, 0.3, **TIGHT).D
    D1 = homogenize(net, 1.0, 0.3, kb_kn=5.0, kt_ks=7.0, **TIGHT).D
    assert np.allclose(D1, D0, rtol=0, atol=1e-9 * np.abs(D0).max())


def test_moment_springs_change_nothing_without_shear_springs(mono):
    """By hand: at k_S = 0 no force involves the rotations, so they decouple from the
    translations and E; the moment springs act on rotations alone and D_e is unchanged
    (ν_max = ν(k_S = 0), the top of the reachable range, stays where it was)."""
    D0 = homogenize(mono, 1.0, 0.0, **TIGHT).D
    D1 = homogenize(mono, 1.0, 0.0, kb_kn=10.0, kt_ks=10.0, **TIGHT).D
    assert np.allclose(D1, D0, rtol=0, atol=1e-9 * np.abs(D0).max())


def _dense_reference(net, kn, ks, kb_kn, kt_ks):
    """D_e by dense least squares, moments added link by link from θ = φ_j − φ_i."""
    sysm = assemble(net, kn, ks)
    K = sysm.K_uu.toarray()
    for a, b, nv, A, L in zip(net.i, net.j, net.normal, net.area, net.length):
        P, nn = np.eye(3) - np.outer(nv, nv), np.outer(nv, nv)
        Q = kb_kn * kn * A * A / (4 * np.pi * L) * P + kt_ks * ks * A * A / (2 * np.pi * L) * nn
        for s, t, sign in ((a, a, 1), (b, b, 1), (a, b, -1), (b, a, -1)):
            K[6 * s + 3 : 6 * s + 6, 6 * t + 3 : 6 * t + 6] += sign * Q
    X = np.linalg.lstsq(K, sysm.K_uE, rcond=None)[0]
    return (sysm.K_EE - sysm.K_uE.T @ X) / sysm.volume


def test_condensed_stiffness_equals_a_dense_link_by_link_reference(mono):
    D = homogenize(mono, 1.0, 0.25, kb_kn=2.0, kt_ks=3.0, **TIGHT).D
    ref = _dense_reference(mono, 1.0, 0.25, 2.0, 3.0)
    D0 = homogenize(mono, 1.0, 0.25, **TIGHT).D
    assert np.abs(D - ref).max() < 1e-8 * np.abs(ref).max()
    assert np.abs(D - D0).max() > 1e-4 * np.abs(D0).max()  # the moments do change D_e


def _min_eig(M):
    return float(np.linalg.eigvalsh(0.5 * (M + M.T))[0])


@pytest.mark.parametrize("which", ["mono", "poly"])
def test_stiffness_grows_with_kb_kt_and_stays_below_the_affine_bound(which, request):
    net = request.getfixturevalue(which)
    h = Homogenizer(net)
    res = [h(1.0, 0.2, kb_kn=b, kt_ks=t, **TIGHT) for b, t in ((0, 0), (1, 0), (4, 0), (4, 3))]
    scale = np.abs(res[0].affine["D"]).max()
    for lo, hi in zip(res, res[1:]):
        assert _min_eig(hi.D - lo.D) > -1e-9 * scale
        assert np.linalg.eigvalsh(hi.D - lo.D)[-1] > 1e-6 * scale
    for r in res:
        assert np.array_equal(r.affine["D"], res[0].affine["D"])  # moments leave it unchanged
        assert _min_eig(r.affine["D"] - r.D) > -1e-9 * scale
    direct = homogenize(net, 1.0, 0.2, kb_kn=4, kt_ks=3, **TIGHT)
    assert np.allclose(direct.D, res[-1].D, rtol=0, atol=1e-9 * scale)


def test_force_based_rule_takes_the_moments(poly):
    net = links(polydisperse(150, seed=2, fuzz=0.3), 1.3, area="mean", link_rule="yade-cpm")
    h = Homogenizer(net)
    D0, D1 = h(1.0, 0.2).D, h(1.0, 0.2, kb_kn=4.0, kt_ks=3.0).D
    direct = homogenize(net, 1.0, 0.2, kb_kn=4.0, kt_ks=3.0).D
    assert np.abs(D1 - direct).max() < 1e-5 * np.abs(D0).max()
    assert np.trace(D1) > np.trace(D0) * (1 + 1e-4)


def test_moment_law_presets():
    assert moment_ratios("yade-cohfrict:0.5,0.25", ks_kn=0.2) == {
        "kb_kn": pytest.approx(0.4),
        "kt_ks": pytest.approx(0.5),
    }
    oofem = moment_ratios("oofem-lattice:0.3,0.6,0.9", ks_kn=0.3)
    assert oofem == {"kb_kn": 0.6, "kt_ks": pytest.approx(3.0), "ks_kn": 0.3}
    assert moment_ratios("oofem-lattice:0.3,0.6", ks_kn=0.3)["kt_ks"] == pytest.approx(2.0)
    A = math.pi
    lammps = moment_ratios("lammps-bpm:2,1,0.5,0.25", ks_kn=0.5, area=A)
    assert lammps["kb_kn"] == pytest.approx(0.25 / 2 * 4 * math.pi / A)
    assert lammps["kt_ks"] == pytest.approx(0.5 / 1 * 2 * math.pi / A)
    assert lammps["ks_kn"] == 0.5
    assert moment_ratios("none", 0.1) == {"kb_kn": 0.0, "kt_ks": 0.0}


@pytest.mark.parametrize(
    "spec, words",
    [
        ("yade", "allowed: none, yade-cohfrict:ALPHA_KR,ALPHA_KTW"),
        ("yade-cohfrict:1", "ALPHA_KR,ALPHA_KTW"),
        ("yade-cohfrict:a,b", "must be numbers"),
        ("oofem-lattice:1,-2", ">= 0"),
        ("lammps-bpm:1,1,1,1", "equal cross-sections"),
    ],
)
def test_bad_moment_laws_name_what_is_wrong(spec, words):
    with pytest.raises(InputError, match=words.replace("(", r"\(")):
        moment_ratios(spec, 0.2)


@pytest.mark.parametrize("bad", [-1.0, math.inf, "x"])
def test_bad_ratios_are_input_errors(mono, bad):
    with pytest.raises(InputError, match="kb_kn"):
        homogenize(mono, 1.0, 0.2, kb_kn=bad)


@pytest.mark.parametrize("ratio", ["kb_kn", "kt_ks"])
def test_ratios_above_the_documented_limit_are_input_errors(mono, ratio):
    limit = checks.MAX_MOMENT_RATIO
    assert checks.check_moments(**{ratio: limit}) == (
        (limit, 0.0) if ratio == "kb_kn" else (0.0, limit)
    )
    with pytest.raises(InputError, match=re.escape(f"{ratio} must be at most {limit:g}")):
        homogenize(mono, 1.0, 0.2, **{ratio: 10 * limit})


@pytest.mark.filterwarnings("ignore:CG did not reach rtol")  # the unchecked solve
def test_a_d_e_above_the_affine_bound_is_an_ill_conditioning_error(monkeypatch):
    """kb_kn = 1e15 (allowed before the limit) pins translations: D_e exceeds D_aff."""
    net = links(polydisperse(150, seed=2, fuzz=0.3), 1.3)
    monkeypatch.setattr(checks, "MAX_MOMENT_RATIO", math.inf)
    with pytest.raises(IllConditionedError, match="ill-conditioned.*smaller kb_kn/kt_ks"):
        homogenize(net, 1.0, 0.2, kb_kn=1e15, solver="direct")
    res = homogenize(net, 1.0, 0.2, kb_kn=1e15, solver="direct", check=False)
    assert _min_eig(res.affine["D"] - res.D) < 0  # the wrong answer the check refuses


def test_ordinary_solves_pass_the_bound_check_with_room(poly):
    """The bound tolerance is far above what converged solves give (the loosest: k_N = 0)."""
    for kn, ks, solver in ((1.0, 0.2, "jacobi"), (0.0, 1.0, "jacobi"), (1.0, 0.2, "amg")):
        res = homogenize(poly, kn, ks, kb_kn=1e6, kt_ks=1e6, solver=solver)
        scale = np.linalg.eigvalsh(res.affine["D"])[-1]
        assert _min_eig(res.affine["D"] - res.D) > -0.1 * homogenization.BOUND_RTOL * scale


def _cli(argv, capsys):
    from micromacro.cli import main

    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_flags_presets_and_json(tmp_path, capsys):
    import json

    from micromacro import write_packing

    path = tmp_path / "pack.txt"
    write_packing(random_dense(150, seed=5, fraction=0.62), path)
    base = ["homogenize", path, "--rint-ratio", 1.3, "--ks-kn", 0.2, "--json"]
    code, out, _ = _cli([*base, tmp_path / "a.json", "--kb-kn", 0.4, "--kt-ks", 1], capsys)
    assert code == 0 and "moment springs: kb/kn = 0.4, kt/ks = 1" in out
    a = json.loads((tmp_path / "a.json").read_text())
    code, out, _ = _cli(
        [*base, tmp_path / "b.json", "--moment-law", "yade-cohfrict:0.5,0.5"], capsys
    )
    b = json.loads((tmp_path / "b.json").read_text())
    assert a["input"]["kb_kn"] == b["input"]["kb_kn"] == pytest.approx(0.4)
    assert b["input"]["moment_law"] == "yade-cohfrict:0.5,0.5" and a["D"] == b["D"]
    code, out, _ = _cli([*base, tmp_path / "c.json"], capsys)
    assert code == 0 and "moment springs" not in out
    assert json.loads((tmp_path / "c.json").read_text())["E_mean"] < a["E_mean"]
    code, _, err = _cli([*base, tmp_path / "d.json", "--moment-law", "oofem-lattice:0.3,1"], capsys)
    assert code == 2 and "implies ks/kn = 0.3" in err
    code, _, err = _cli([*base, tmp_path / "e.json", "--kb-kn", -1], capsys)
    assert code == 2 and "kb_kn must be a finite number >= 0" in err


def test_cli_refuses_ratios_above_the_limit_before_any_output(tmp_path, capsys):
    from micromacro import write_packing

    path = tmp_path / "pack.txt"
    write_packing(random_dense(150, seed=5, fraction=0.62), path)
    argv = ["homogenize", path, "--rint-ratio", 1.3, "--ks-kn", 0.2, "--json", tmp_path / "o.json"]
    code, out, err = _cli([*argv, "--kt-ks", "1e14"], capsys)
    assert code == 2 and out == "" and not (tmp_path / "o.json").exists()
    assert err.count("\n") == 1 and "kt_ks must be at most 1e+06" in err
    with pytest.raises(SystemExit):
        _cli(["homogenize", "--help"], capsys)
    assert "0 to 1e+06" in capsys.readouterr().out
