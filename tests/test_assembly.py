"""The one assembly (compiled per-link blocks, chunked, in place) against references
written here: the closed form of the paper's rule and explicit products Tᵀ W B of the
rules' maps, with a lexsort of the concatenated (row, column) list and sums by one
``bincount`` per entry. The layout (indptr, indices) must be the same bits, the values
equal to round-off (issues 16 and 24); the block toolkit itself bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.spatial import cKDTree

import micromacro as mm
from micromacro.core import link_systems, stiffness
from micromacro.core.assembly import assemble, assemble_vector
from micromacro.core.fused_blocks import energy_uu
from micromacro.core.laws import LinkArms, arms_of_network
from micromacro.core.neighbours import periodic_pairs
from micromacro.core.network import LinkNetwork
from micromacro.core.rule_stiffness import link_maps, moment_bsr, moment_unit_blocks
from micromacro.core.rules import link_arms
from micromacro.core.stiffness import _sym6, block_bsr, link_matrix, skew, strain_map

# ---------------------------------------------------------------- the previous algorithm


def _old_block_bsr(n, i, j, diag, kij, kji=None):
    m = i.shape[0]
    rows = np.concatenate([np.arange(n), i, j])
    cols = np.concatenate([np.arange(n), j, i])
    order = np.lexsort((cols, rows))
    where = np.empty_like(order)
    where[order] = np.arange(order.size)
    data = np.empty((n + 2 * m, 6, 6))
    data[where[:n]] = diag
    data[where[n : n + m]] = kij
    data[where[n + m :]] = np.swapaxes(kij, 1, 2) if kji is None else kji
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    return sp.bsr_matrix((data, cols[order], indptr), shape=(6 * n, 6 * n))


def _old_end_sums(net, v, sign_i=1.0):
    N = net.n_particles
    return np.stack(
        [
            np.bincount(net.j, v[:, k], N) + sign_i * np.bincount(net.i, v[:, k], N)
            for k in range(v.shape[1])
        ],
        1,
    )


def _old_assemble(net, kn, ks, form):
    a = net.area / net.length
    n = net.normal
    nn6 = n[:, [0, 1, 2, 1, 2, 0]] * n[:, [0, 1, 2, 2, 0, 1]]
    eye6 = np.array([1.0, 1, 1, 0, 0, 0])
    W6 = a[:, None] * (ks * eye6 + (kn - ks) * nn6)
    R6 = (a * ks * 0.25 * net.length**2)[:, None] * (eye6 - nn6)
    q = (a * ks)[:, None] * (0.5 * net.d)
    Q = skew(q)
    kij = np.empty((net.count, 6, 6))
    kij[:, :3, :3] = -_sym6(W6)
    kij[:, :3, 3:] = -Q
    kij[:, 3:, :3] = -Q
    kij[:, 3:, 3:] = _sym6(R6)
    diag = np.zeros((net.n_particles, 6, 6))
    diag[:, :3, :3] = _sym6(_old_end_sums(net, W6))
    diag[:, 3:, 3:] = _sym6(_old_end_sums(net, R6))
    Qd = skew(_old_end_sums(net, q, sign_i=-1.0))
    diag[:, :3, 3:] = Qd
    diag[:, 3:, :3] = -Qd
    K = _old_block_bsr(net.n_particles, net.i, net.j, diag, kij)
    N, per = net.n_particles, np.flatnonzero(net.periodic)
    K_uE = np.zeros((N, 36))
    G = strain_map(net.shift[per] * net.cell.edge, form)
    WG = np.einsum("pij,pjk->pik", _sym6(W6[per]), G)
    QG = np.einsum("pij,pjk->pik", Q[per], G)
    fi = np.concatenate([-WG, -QG], axis=1).reshape(-1, 36)
    fj = np.concatenate([WG, -QG], axis=1).reshape(-1, 36)
    for c in range(36):
        K_uE[:, c] = np.bincount(net.i[per], fi[:, c], N) + np.bincount(net.j[per], fj[:, c], N)
    return K, K_uE.reshape(6 * N, 6), np.einsum("pki,pkj->ij", G, WG)


def _old_rule_K(n, i, j, normal, factor, arms, kn, ks):
    """K_uu from the explicit maps: blocks T_aᵀ W B_b by NumPy products."""
    Bi, Bj, Ti, Tj, _ = link_maps(normal, arms)
    W = link_matrix(normal, factor, kn, ks)

    def block(T, B):
        return np.einsum("mka,mkl,mlb->mab", T, W, B)

    ii = block(Ti, Bi).reshape(-1, 36)
    jj = block(Tj, Bj).reshape(-1, 36)
    diag = np.zeros((n, 36))
    for c in range(36):
        diag[:, c] = np.bincount(i, ii[:, c], n) + np.bincount(j, jj[:, c], n)
    return _old_block_bsr(n, i, j, diag.reshape(n, 6, 6), block(Ti, Bj), block(Tj, Bi))


def _old_moment_bsr(n, i, j, Q):
    diag = np.zeros((n, 6, 6))
    for r in range(3):
        for c in range(3):
            diag[:, 3 + r, 3 + c] = np.bincount(i, Q[:, r, c], n) + np.bincount(j, Q[:, r, c], n)
    kij = np.zeros((Q.shape[0], 6, 6))
    kij[:, 3:, 3:] = -Q
    return _old_block_bsr(n, i, j, diag, kij)


# ---------------------------------------------------------------- helpers


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal dtype, shape and bytes (−0.0 ≠ +0.0, NaN = NaN)."""
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _same_bsr(K: sp.bsr_matrix, ref: sp.bsr_matrix) -> None:
    assert K.shape == ref.shape and K.blocksize == ref.blocksize
    assert _same_bits(K.indptr, ref.indptr)
    assert _same_bits(K.indices, ref.indices)
    assert _same_bits(K.data, ref.data)


def _close(a: np.ndarray, b: np.ndarray, tol: float = 1e-13) -> bool:
    return a.shape == b.shape and np.abs(a - b).max(initial=0.0) <= tol * np.abs(b).max(initial=1.0)


def _close_bsr(K: sp.bsr_matrix, ref: sp.bsr_matrix) -> None:
    """The same layout bit for bit, the same values to round-off."""
    assert K.shape == ref.shape and K.blocksize == ref.blocksize
    assert _same_bits(K.indptr, ref.indptr)
    assert _same_bits(K.indices, ref.indices)
    assert _close(K.data, ref.data)


def _random_net(seed: int, n: int = 40, m: int = 150) -> LinkNetwork:
    """Random links: pairs with i > j, the same pair several times (images), isolated
    particles (the last five), about a third of the links periodic."""
    rng = np.random.default_rng(seed)
    i = rng.integers(0, n - 5, m)
    j = (i + rng.integers(1, n - 5, m)) % (n - 5)
    dup = rng.integers(0, m, 12)  # several images of one pair, one reversed
    i = np.concatenate([i, i[dup], j[dup[:4]]])
    j = np.concatenate([j, j[dup], i[dup[:4]]])
    m = i.size
    shift = rng.integers(-1, 2, (m, 3)).astype(np.int8) * (rng.random((m, 1)) < 0.3)
    d = rng.normal(size=(m, 3))
    length = np.sqrt(np.einsum("ij,ij->i", d, d))
    radii = rng.uniform(0.5, 1.0, n)
    return LinkNetwork(
        i=i,
        j=j,
        shift=shift,
        d=d,
        length=length,
        normal=d / length[:, None],
        area=rng.uniform(0.5, 2.0, m),
        rint_ratio=1.6,
        n_particles=n,
        cell=7.0,
        radius=float(radii.mean()),
        radii=radii,
    )


@pytest.fixture(params=[None, 7, "numba"], ids=["one-chunk", "chunks-of-7", "numba-put"])
def chunk(request, monkeypatch):
    """Run each test with one chunk, with many (7 links, not dividing m), and with the
    block writes of every chunk by the Numba kernel (core.scatter)."""
    if request.param == "numba":
        monkeypatch.setattr(stiffness, "NUMBA_PUT_MIN", 1)
        monkeypatch.setattr(stiffness, "CHUNK", 7)
    elif request.param:
        monkeypatch.setattr(stiffness, "CHUNK", request.param)
    return request.param


# ---------------------------------------------------------------- tests


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_block_bsr_is_the_old_algorithm(seed, chunk):
    net = _random_net(seed)
    rng = np.random.default_rng(seed + 10)
    diag = rng.normal(size=(net.n_particles, 6, 6))
    kij, kji = rng.normal(size=(2, net.count, 6, 6))
    n, i, j = net.n_particles, net.i, net.j
    _same_bsr(block_bsr(n, i, j, diag, kij), _old_block_bsr(n, i, j, diag, kij))
    _same_bsr(block_bsr(n, i, j, diag, kij, kji), _old_block_bsr(n, i, j, diag, kij, kji))
    K = block_bsr(n, i, j, diag, kij, kji).toarray()
    K_dense = np.zeros_like(K)  # and it is the matrix it claims to be
    for p in range(n):
        K_dense[6 * p : 6 * p + 6, 6 * p : 6 * p + 6] += diag[p]
    for l_, (a, b) in enumerate(zip(i, j)):
        K_dense[6 * a : 6 * a + 6, 6 * b : 6 * b + 6] += kij[l_]
        K_dense[6 * b : 6 * b + 6, 6 * a : 6 * a + 6] += kji[l_]
    np.testing.assert_allclose(K, K_dense, rtol=0, atol=1e-12)


@pytest.mark.parametrize("form", stiffness.FORMS)
@pytest.mark.parametrize("seed", [0, 3])
def test_assemble_is_the_old_algorithm(seed, form, chunk):
    net = _random_net(seed)
    new = assemble(net, 1.3, 0.4, form)
    K, K_uE, K_EE = _old_assemble(net, 1.3, 0.4, form)
    _close_bsr(new.K_uu, K)
    assert _close(new.K_uE, K_uE) and _close(new.K_EE, K_EE)
    assert K_EE.any() and K_uE.any()  # periodic links present: not a trivial check


@pytest.mark.parametrize("rule", ["gap", "yade-cpm", "yade-cohfrict"])
def test_rule_assembly_is_the_old_algorithm(rule, chunk):
    net = _random_net(4)
    r = net.radii
    arms = link_arms(rule, net.length, r[net.i], r[net.j])
    args = (net.n_particles, net.i, net.j, net.normal, net.area / net.length, arms)
    net = LinkNetwork(**{**net.__dict__, "link_rule": rule})
    new = assemble(net, 1.1, 0.3)
    _close_bsr(new.K_uu, _old_rule_K(*args, 1.1, 0.3))
    # the rule dispatch gives the same system
    via_net = link_systems.rule_system(net, 1.1, 0.3, "symmetric")
    _same_bsr(via_net.K_uu, new.K_uu)
    for name in ("K_uE", "K_EE"):
        assert _same_bits(getattr(via_net, name), getattr(new, name))
    assert new.symmetric == (rule == "gap")


def test_moment_assembly_is_the_old_algorithm(chunk):
    net = _random_net(5)
    MB, MT = moment_unit_blocks(net.normal, net.area, net.length)
    n, i, j = net.n_particles, net.i, net.j
    _same_bsr(moment_bsr(n, i, j, MB + 2 * MT), _old_moment_bsr(n, i, j, MB + 2 * MT))
    units = link_systems.moment_units(net)
    _same_bsr(units[0], _old_moment_bsr(n, i, j, MB))
    _same_bsr(units[1], _old_moment_bsr(n, i, j, MT))


def test_combine_and_moments_round_as_whole_array_expressions(chunk):
    """k_N·K(1,0) + k_S·K(0,1) and K + k_B M_B + k_T M_T, summed chunk by chunk."""
    net = _random_net(6)
    units = link_systems.unit_systems(net, "symmetric")
    (K,) = link_systems.combine(units, 1.7, 0.3)
    a, b = units[0][0].K_uu.data, units[1][0].K_uu.data
    assert _same_bits(K.K_uu.data, 1.7 * a + 0.3 * b)
    moments = link_systems.moment_units(net)
    with_m = link_systems.with_moments(K, moments, 0.2, 0.7)
    ref = K.K_uu.data + 0.2 * moments[0].data + 0.7 * moments[1].data
    assert _same_bits(with_m.K_uu.data, ref)


def test_real_network_is_the_old_algorithm(chunk):
    p = mm.read_packing("examples/random500.txt")
    net = mm.links(p, 1.6)
    new = assemble(net, 1.0, 0.2)
    K, K_uE, K_EE = _old_assemble(net, 1.0, 0.2, "symmetric")
    _close_bsr(new.K_uu, K)
    assert _close(new.K_uE, K_uE) and _close(new.K_EE, K_EE)


def test_no_links():
    """A network without links: zero diagonal blocks only, as before."""
    net = _random_net(7)
    empty = LinkNetwork(
        **{
            **net.__dict__,
            "i": net.i[:0],
            "j": net.j[:0],
            "shift": net.shift[:0],
            "d": net.d[:0],
            "length": net.length[:0],
            "normal": net.normal[:0],
            "area": net.area[:0],
        }
    )
    new = assemble(empty, 1.0, 0.2)
    _close_bsr(new.K_uu, _old_assemble(empty, 1.0, 0.2, "symmetric")[0])  # -0.0 == 0.0
    assert new.K_uu.nnz == 36 * net.n_particles and not new.K_uu.data.any()


def _old_periodic_pairs(x, cell, cutoff, sort):
    """The previous minimum-image search (cutoff < C/2)."""
    pairs = cKDTree(x, boxsize=cell).query_pairs(cutoff, output_type="ndarray")
    i, j = pairs[:, 0].astype(np.int64), pairs[:, 1].astype(np.int64)
    raw = x[j] - x[i]
    k = -np.rint(raw / cell)
    d = raw + k * cell
    if sort and len(i):
        order = np.lexsort((j, i))
        i, j, k, d = i[order], j[order], k[order], d[order]
    return i, j, k.astype(np.int8), d


@pytest.mark.parametrize("sort", [True, False])
def test_neighbour_search_is_the_old_algorithm(sort):
    """The in-place minimum-image search returns the same arrays, bit for bit (the k-d
    tree path; the pair-by-pair one of small cells is compared in test_small_path)."""
    p = mm.read_packing("examples/random500.txt")
    new = periodic_pairs(p.positions, p.cell, 3.2, sort=sort)
    old = _old_periodic_pairs(p.positions, p.cell.edge, 3.2, sort)
    assert new.n > 4000 and np.any(new.shift)
    for a, b in zip(new, old):
        assert _same_bits(a, b)


def test_reference_of_a_force_based_rule_is_the_gap_K_uu():
    """systems_of's gap reference (K_uu only, no strain blocks, by the row-wise pass) has
    the K_uu of the full gap assembly: the layout bit for bit, the values to round-off."""
    p = mm.read_packing("examples/random500.txt")
    net = mm.links(p, 1.6, link_rule="yade-cpm")
    rule, ref = link_systems.systems_of(net, 1.0, 0.3, "symmetric")
    full = assemble(net, 1.0, 0.3, link_rule="gap")
    assert not rule.symmetric and ref.symmetric
    assert _same_bits(ref.K_uu.indptr, rule.K_uu.indptr)
    assert _same_bits(ref.K_uu.indices, rule.K_uu.indices)
    assert _same_bits(ref.K_uu.indptr, full.K_uu.indptr)
    assert _close(ref.K_uu.data, full.K_uu.data, 1e-14)
    assert not ref.K_uE.any() and not ref.K_EE.any()
    assert np.abs(full.K_uE).max() > 0  # the full one has them


def _vector_arms(net: LinkNetwork, seed: int) -> LinkArms:
    """Energy-based arms off the centre line (β = 1, t = r; random contact points)."""
    c = np.random.default_rng(seed).normal(scale=0.4, size=(net.count, 3))
    r_i = c + 0.5 * net.d
    r_j = r_i - net.d
    return LinkArms(r_i, r_j, r_i, r_j, np.ones(net.count), True)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_row_wise_energy_K_uu_is_the_assembly(seed):
    """energy_uu against assemble_vector on random links (several images of one pair,
    a reversed pair, isolated particles): the gap arms and arms off the centre line."""
    net = _random_net(seed)
    pattern = stiffness.block_pattern(net.n_particles, net.i, net.j)
    factor = net.area / net.length
    G = strain_map(net.images)
    for arms in (arms_of_network(net, "gap"), _vector_arms(net, seed)):
        ref = assemble_vector(pattern, net.i, net.j, net.normal, factor, arms, G, 1.3, 0.4, 1.0)
        K = energy_uu(pattern, net.normal, factor, arms, 1.3, 0.4)
        _close_bsr(K, ref.K_uu)
        assert _close(K.data, ref.K_uu.data, 1e-14)
        np.testing.assert_allclose(K.toarray(), K.toarray().T, rtol=0, atol=1e-13)


def test_row_wise_energy_K_uu_is_the_same_bits_on_any_threads():
    import numba

    net = mm.links(mm.read_packing("examples/random500.txt"), 1.6)
    pattern = stiffness.block_pattern(net.n_particles, net.i, net.j)
    arms = arms_of_network(net, "gap")
    saved = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = energy_uu(pattern, net.normal, net.stiffness_factor, arms, 1.0, 0.2)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        two = energy_uu(pattern, net.normal, net.stiffness_factor, arms, 1.0, 0.2)
    finally:
        numba.set_num_threads(saved)
    _same_bsr(one, two)


def test_row_wise_energy_K_uu_refuses_force_based_arms():
    net = _random_net(3)
    pattern = stiffness.block_pattern(net.n_particles, net.i, net.j)
    arms = arms_of_network(LinkNetwork(**{**net.__dict__, "link_rule": "yade-cpm"}))
    with pytest.raises(ValueError, match="energy-based"):
        energy_uu(pattern, net.normal, net.area / net.length, arms, 1.0, 0.2)
