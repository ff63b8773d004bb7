"""The directional Young's modulus E(n) (core.elastic.directional_young) and its figure
(``homogenize --plot``): exact cases, the axes, rotation, the affine bound, k_N = 0."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import micromacro as mm
from micromacro.cli import main
from micromacro.core.elastic import directional_young, isotropic_fit
from micromacro.errors import InputError
from micromacro.plotting.directional import directional_map, plot_directional_young
from tests.lattices import fcc, random_dense

RNG = np.random.default_rng(7)
DIRS = RNG.normal(size=(200, 3))


@pytest.fixture(scope="module")
def dense():
    return random_dense(300, seed=2)


def test_isotropic_stiffness_gives_one_modulus():
    lam, mu = 0.7, 1.3
    D = np.diag([mu] * 6) + np.pad(lam * np.ones((3, 3)) + mu * np.eye(3), (0, 3))
    E = mu * (3 * lam + 2 * mu) / (lam + mu)
    assert np.allclose(directional_young(D, DIRS), E, rtol=1e-13)
    assert np.isclose(isotropic_fit(D)["E"], E)


def test_cubic_lattice_follows_the_cubic_formula():
    """FCC: every particle a centre of symmetry, cubic D_e; 1/E(n) = S11 − 2(S11 − S12 −
    S44/2)(n1²n2² + n2²n3² + n3²n1²) with S = D_e⁻¹ (engineering shear: S44 = 1/G)."""
    res = mm.homogenize(mm.links(fcc(3), rint_ratio=1.2), kn=1.0, ks=0.3)
    S = np.linalg.inv(res.D)
    n = DIRS / np.linalg.norm(DIRS, axis=1)[:, None]
    J = (n[:, 0] * n[:, 1]) ** 2 + (n[:, 1] * n[:, 2]) ** 2 + (n[:, 2] * n[:, 0]) ** 2
    expected = 1.0 / (S[0, 0] - 2.0 * (S[0, 0] - S[0, 1] - 0.5 * S[3, 3]) * J)
    assert np.allclose(res.directional_young(DIRS), expected, rtol=1e-12)
    assert abs(expected.max() / expected.min() - 1.0) > 0.05  # the lattice is anisotropic


@pytest.mark.parametrize("rule", ["paper", "yade-cpm"])
def test_along_the_axes_it_is_eq_25s_young_moduli(dense, rule):
    res = mm.homogenize(mm.links(dense, 1.5, link_rule=rule), kn=1.0, ks=0.4)
    assert np.allclose(res.directional_young(np.eye(3)), res.E, rtol=1e-13)
    assert res.directional_young([0, 0, 2.5]) == pytest.approx(res.E[2], rel=1e-13)


def test_rotating_the_packing_rotates_E_of_n(dense):
    Q = Rotation.from_euler("zyx", [33, -71, 12], degrees=True).as_matrix()
    D = mm.homogenize(mm.links(dense, 1.4), kn=1.0, ks=0.25).D
    Dq = mm.homogenize(mm.links(dense.transformed(Q), 1.4), kn=1.0, ks=0.25).D
    assert np.allclose(directional_young(Dq, DIRS @ Q.T), directional_young(D, DIRS), rtol=1e-9)


def test_below_the_affine_bound_in_every_direction(dense):
    res = mm.homogenize(mm.links(dense, 1.6), kn=1.0, ks=0.6)
    E, E_aff = res.directional_young(DIRS), directional_young(res.affine["D"], DIRS)
    assert np.all(E <= E_aff * (1 + 1e-12)) and np.all(E > 0.5 * E_aff)


def test_zero_normal_stiffness_has_no_uniaxial_stiffness(dense, tmp_path):
    res = mm.homogenize(mm.links(dense, 1.5), kn=0.0, ks=1.0)
    assert np.array_equal(res.directional_young(DIRS), np.zeros(len(DIRS)))
    with pytest.raises(InputError, match="k_N = 0"):
        plot_directional_young(res.D, tmp_path / "e.png")


def test_bad_directions_are_refused():
    with pytest.raises(ValueError, match="nonzero 3-vectors"):
        directional_young(np.eye(6), [[0, 0, 0]])
    with pytest.raises(ValueError, match="nonzero 3-vectors"):
        directional_young(np.eye(6), [[1, 0]])


def test_map_statistics(dense):
    D = mm.homogenize(mm.links(dense, 1.5), kn=1.0, ks=0.2).D
    grid = directional_map(D, n_az=73, n_el=37)
    assert grid["E"].shape == (37, 73)
    assert grid["min"] <= directional_young(D, DIRS).min() + 1e-3 * grid["mean"]
    assert grid["min"] < grid["mean"] < grid["max"]
    # the x axis is azimuth 0, elevation 0; z is elevation 90
    assert grid["E"][18, 36] == pytest.approx(directional_young(D, [1, 0, 0]), rel=1e-12)
    assert grid["E"][-1, 0] == pytest.approx(directional_young(D, [0, 0, 1]), rel=1e-12)


def test_cli_plot(dense, tmp_path, capsys):
    src = tmp_path / "p.txt"
    mm.write_packing(dense, src)
    fig = tmp_path / "e.png"
    assert (
        main(["homogenize", str(src), "--rint-ratio", "1.5", "--ks-kn", "0.2", "--plot", str(fig)])
        == 0
    )
    assert (
        fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f"wrote {fig}" in capsys.readouterr().out
    )
    assert (
        main(
            [
                "homogenize",
                str(src),
                "--rint-ratio",
                "1.5",
                "--ks-kn",
                "0.2",
                "--plot",
                str(tmp_path / "e.jpg"),
            ]
        )
        == 2
    )
    assert "use .png, .pdf or .svg" in capsys.readouterr().err


def test_directional_range_matches_the_map(dense):
    from micromacro.core.elastic import directional_range

    D = mm.homogenize(mm.links(dense, 1.5), kn=1.0, ks=0.2).D
    r, grid = directional_range(D), directional_map(D)
    assert (
        r["min"] <= min(directional_young(D, np.eye(3)))
        and r["max"] >= max(directional_young(D, np.eye(3))) - 1e-3 * r["mean"]
    )
    assert r["min"] == pytest.approx(float(grid["min"]), rel=2e-3)
    assert r["max"] == pytest.approx(float(grid["max"]), rel=2e-3)
    assert r["mean"] == pytest.approx(float(grid["mean"]), rel=1e-3)
    assert r["spread"] == pytest.approx((r["max"] - r["min"]) / r["mean"])


@pytest.mark.parametrize("case", ["simple cubic", "random", "rotated cubic"])
def test_directional_range_finds_the_extrema(case):
    """The least and largest E(n) against 2·10⁵ random directions: never inside their range
    (the sampled lattice alone gave a largest 0.7826 below E_1 = 0.7854 for simple cubic)."""
    from micromacro.core.elastic import directional_range

    from .lattices import simple_cubic

    rng = np.random.default_rng(1)
    D = mm.homogenize(mm.links(simple_cubic(4), 1.01), 1.0, 0.2).D
    if case == "random":
        A = rng.standard_normal((6, 6))
        D = A @ A.T + 6 * np.eye(6)
    elif case == "rotated cubic":
        from .test_elastic_constants import rotate

        D = rotate(D, Rotation.from_rotvec([0.3, -0.5, 0.2]).as_matrix())
    E = directional_young(D, rng.standard_normal((200_000, 3)))
    r = directional_range(D)
    assert E.min() - 1e-9 * E.min() >= r["min"] >= E.min() * (1 - 1e-4)
    assert E.max() + 1e-9 * E.max() <= r["max"] <= E.max() * (1 + 1e-4)
    if case == "simple cubic":
        assert r["max"] == pytest.approx(directional_young(D, [1, 0, 0]), rel=1e-12)


def test_summary_line_and_kn_zero_plot_refused_before_work(dense, tmp_path, capsys):
    src = tmp_path / "p.txt"
    mm.write_packing(dense, src)
    assert main(["homogenize", str(src), "--rint-ratio", "1.5", "--ks-kn", "0.2"]) == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines() if "E(n) over all" in ln)
    from micromacro.core.elastic import directional_range

    r = directional_range(mm.homogenize(mm.links(dense, 1.5), kn=1.0, ks=0.2).D)
    assert f"min {r['min']:.5g}, max {r['max']:.5g}" in line and f"{r['spread']:.3e}" in line
    args = [
        "homogenize",
        str(src),
        "--rint-ratio",
        "1.5",
        "--ks-kn",
        "inf",
        "--plot",
        str(tmp_path / "e.png"),
    ]
    assert main(args) == 2 and "nothing to draw" in capsys.readouterr().err
    assert not (tmp_path / "e.png").exists()
