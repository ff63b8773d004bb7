"""Packing.tile: the periodic packing repeated n×n×n times; D_e is invariant (issue 16, part 5)."""

from __future__ import annotations

import numpy as np
import pytest

import micromacro as mm
from micromacro.errors import InputError

from .lattices import polydisperse


@pytest.fixture(scope="module")
def random500() -> mm.Packing:
    return mm.read_packing("examples/random500.txt")


def test_tile_copies_positions_and_radii():
    p = polydisperse(60, seed=3)
    t = p.tile(3)
    assert t.n == 27 * p.n and t.cell == 3 * p.cell.edge
    assert t.volume == pytest.approx(27 * p.volume, rel=1e-14)
    assert t.packing_fraction == pytest.approx(p.packing_fraction, rel=1e-12)
    np.testing.assert_array_equal(t.radii, np.tile(p.radii, 27))
    assert t.radius == pytest.approx(p.radius, rel=1e-14)
    # copy (a, b, c) = (1, 2, 0) is block t = (a·3 + b)·3 + c = 15, shifted by (1, 2, 0)·C
    block = t.positions[15 * p.n : 16 * p.n]
    np.testing.assert_allclose(block - [p.cell.edge, 2 * p.cell.edge, 0.0], p.positions, atol=1e-12)
    # every tiled position folds back onto its original in the small cell
    folded = np.mod(t.positions, p.cell.edge).reshape(27, p.n, 3)
    gap = np.abs(folded - p.positions[None])
    np.testing.assert_allclose(np.minimum(gap, p.cell.edge - gap), 0.0, atol=1e-12)
    assert t.meta["tiled"] == 3 and t.tile(2).meta["tiled"] == 6
    assert t.tile((1, 1, 1)).n == t.n


def test_tile_keeps_equal_spheres(random500):
    t = random500.tile((2, 2, 2))
    assert t.equal_radii and t.radius == random500.radius
    assert t.meta["n"] == 4000 and t.meta["source"] == random500.meta["source"]


@pytest.mark.parametrize("reps", [0, -1, 1.5, (2, 2), (1, 0, 2)])
def test_tile_refuses_bad_reps(random500, reps):
    with pytest.raises((InputError, ValueError)):
        random500.tile(reps)


def test_tiled_network_is_the_periodic_repetition(random500):
    """8× the links, each link length 8 times, every particle its original degree."""
    net, tiled = mm.links(random500, 1.6), mm.links(random500.tile(2), 1.6)
    assert tiled.count == 8 * net.count
    assert tiled.periodic.sum() < 8 * net.periodic.sum()  # inner faces are no longer periodic
    np.testing.assert_allclose(
        np.sort(tiled.length), np.sort(np.tile(net.length, 8)), rtol=1e-13, atol=0
    )
    np.testing.assert_array_equal(tiled.degree, np.tile(net.degree, 8))


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.mark.parametrize("rule", ["paper", "yade-cpm"])
def test_tiling_leaves_D_e_unchanged(random500, rule):
    """D_e of the 2×2×2 tiling = D_e of the cell to 1e-8 (tight CG / GMRES solves; the
    sparse LU of ``solver="direct"`` takes minutes on the 24 000 DOFs of the tiling)."""
    kw = {"rtol": 1e-12}
    D = mm.homogenize(mm.links(random500, 1.6, link_rule=rule), 1.0, 0.2, **kw).D
    D8 = mm.homogenize(mm.links(random500.tile(2), 1.6, link_rule=rule), 1.0, 0.2, **kw).D
    assert _relative(D8, D) < 1e-8
    # not trivially equal: the same cell at another rint_ratio differs by far more
    D_other = mm.homogenize(mm.links(random500, 1.5, link_rule=rule), 1.0, 0.2, **kw).D
    assert _relative(D_other, D) > 1e-3
