"""Stiffness system of the periodic cell (eq. 2–4, 18–24).

Degrees of freedom: six per particle, (u, φ) in the order u_x, u_y, u_z, φ_x, φ_y, φ_z
(eq. 18–19), plus the six components of macroscopic strain
E = {E_xx, E_yy, E_zz, γ_yz, γ_zx, γ_xy} as global DOFs (eq. 20–24).

For a link i→j with image shift k (d = x_j + kC − x_i, L = |d|, n = d/L) the
relative displacement of the two rigid arms at the contact point (link midpoint) is

    Δ = u_j − u_i + [d/2]× (φ_i + φ_j) + G(kC)·E        ([a]× b = a × b)

where G(s)·E = H(E)·s is the displacement jump across the periodic faces. Two forms
of H(E) are implemented and give the same D_e (a skew H is a rigid rotation, which
the particle rotations absorb):

* ``"symmetric"``: H = ε(E), the symmetric strain tensor (ε_yz = γ_yz/2, ...);
* ``"eq20"``: the paper's eq. (20): u gets E_xy·k_y·C, v gets E_yz·k_z·C, w gets E_zx·k_x·C.

The link energy is ½ Δᵀ W Δ with W = (A/L)(k_N nnᵀ + k_S (I − nnᵀ)), which are the
forces of eq. (3–4) (eq. 18's K^e = L Bᵀ D B with ε = Δ/L, times the bar area A).
Assembly is vectorised over chunks of links; the particle block matrix K_uu is returned
in BSR form with 6×6 blocks, written in place into its data array (:func:`block_pattern`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from micromacro.conventions import VOIGT_COLS, VOIGT_PAIRS, VOIGT_ROWS
from micromacro.core.network import LinkNetwork

__all__ = [
    "StiffnessSystem",
    "assemble",
    "strain_map",
    "link_matrix",
    "affine_stiffness",
    "assemble_on",
    "block_bsr",
    "block_pattern",
    "BlockPattern",
    "link_chunks",
    "add_at",
    "CHUNK",
    "skew",
    "FORMS",
]

FORMS = ("symmetric", "eq20")

#: links (or particles) per chunk of the assembly loops: ~20 MB per temporary
CHUNK = 1 << 16
#: links of a chunk from which :meth:`BlockPattern.put` uses its Numba kernel
NUMBA_PUT_MIN = 1 << 15


@dataclass(frozen=True, eq=False)
class StiffnessSystem:
    """K = [[K_uu, K_uE], [K_Eu, K_EE]] of the periodic cell.

    K_uu : (6N, 6N) sparse BSR (6×6 blocks), particle DOFs
    K_uE : (6N, 6) dense, coupling to the macroscopic strain (periodic links only)
    K_EE : (6, 6) dense
    volume : V = C³ (D_e = Schur complement / V)
    """

    K_uu: sp.bsr_matrix
    K_uE: np.ndarray
    K_EE: np.ndarray
    volume: float
    n_particles: int


def strain_map(s: np.ndarray, form: str = "symmetric") -> np.ndarray:
    """(m, 3, 6) matrices G(s) with H(E)·s = G(s)·E, Voigt E with engineering shear."""
    if form not in FORMS:
        raise ValueError(f"form must be one of {FORMS}, got {form!r}")
    s = np.asarray(s, dtype=np.float64).reshape(-1, 3)
    g = np.zeros((s.shape[0], 3, 6))
    sx, sy, sz = s[:, 0], s[:, 1], s[:, 2]
    g[:, 0, 0] = sx
    g[:, 1, 1] = sy
    g[:, 2, 2] = sz
    if form == "symmetric":
        g[:, 1, 3] = 0.5 * sz
        g[:, 2, 3] = 0.5 * sy
        g[:, 0, 4] = 0.5 * sz
        g[:, 2, 4] = 0.5 * sx
        g[:, 0, 5] = 0.5 * sy
        g[:, 1, 5] = 0.5 * sx
    else:  # eq. (20)
        g[:, 1, 3] = sz  # v gets E_yz k_z C
        g[:, 2, 4] = sx  # w gets E_zx k_x C
        g[:, 0, 5] = sy  # u gets E_xy k_y C
    return g


def link_matrix(normal: np.ndarray, factor: np.ndarray, kn: float, ks: float) -> np.ndarray:
    """(m, 3, 3) link matrices W = (A/L)(k_N nnᵀ + k_S (I − nnᵀ)) (eq. 3–4), ``factor`` = A/L.

    The one copy of W: every assembly and the fields use it (or its closed-form blocks).
    """
    nn = normal[:, :, None] * normal[:, None, :]
    w = (kn - ks) * nn
    w[:, [0, 1, 2], [0, 1, 2]] += ks
    return w * factor[:, None, None]


def skew(a: np.ndarray) -> np.ndarray:
    """(m, 3, 3) matrices [a]× with [a]× b = a × b."""
    s = np.zeros((a.shape[0], 3, 3))
    s[:, 0, 1], s[:, 0, 2] = -a[:, 2], a[:, 1]
    s[:, 1, 0], s[:, 1, 2] = a[:, 2], -a[:, 0]
    s[:, 2, 0], s[:, 2, 1] = -a[:, 1], a[:, 0]
    return s


def _sym6(v: np.ndarray) -> np.ndarray:
    """(m, 6) entries xx, yy, zz, yz, zx, xy -> (m, 3, 3) symmetric matrices."""
    out = np.empty((v.shape[0], 3, 3))
    for k, (r, c) in enumerate(VOIGT_PAIRS):
        out[:, r, c] = v[:, k]
        out[:, c, r] = v[:, k]
    return out


def assemble(net: LinkNetwork, kn: float, ks: float, form: str = "symmetric") -> StiffnessSystem:
    """Assemble K = Bᵀ W B for the periodic cell (eq. 18, 24), vectorised over links.

    With h = d/2, a = A/L and B_i = [−I, [h]×], B_j = [I, [h]×] the link blocks are
    closed-form (h ∥ n makes nnᵀ[h]× vanish):

        W = a(k_S I + (k_N − k_S) nnᵀ),  Q = a k_S [h]×,  R = a k_S (L²/4)(I − nnᵀ)
        K_ii = [[W, −Q], [Q, R]],  K_jj = [[W, Q], [−Q, R]],  K_ij = [[−W, −Q], [−Q, R]]

    The blocks are written straight into the BSR data (:func:`block_pattern`), in
    chunks of :data:`CHUNK` links: the BSR data is the only array of the matrix's size.
    """
    return assemble_on(block_pattern(net.n_particles, net.i, net.j), net, kn, ks, form)


def assemble_on(
    pattern: BlockPattern, net: LinkNetwork, kn: float, ks: float, form: str = "symmetric"
) -> StiffnessSystem:
    """:func:`assemble` on the precomputed ``pattern`` of ``net`` (reused over (k_N, k_S))."""
    N = net.n_particles
    data = np.empty((pattern.size, 6, 6))
    ends = np.zeros((2, 15, N))  # Σ of (W6, R6, q) at end j and at end i
    for s in link_chunks(net.count):
        W6, R6, q = _link_terms(net, kn, ks, s)
        Q = skew(q)
        kij = np.empty((W6.shape[0], 6, 6))
        kij[:, :3, :3] = -_sym6(W6)
        kij[:, :3, 3:] = -Q
        kij[:, 3:, :3] = -Q
        kij[:, 3:, 3:] = _sym6(R6)
        pattern.put(data, s, kij)
        terms = np.concatenate([W6, R6, q], axis=1)
        add_at(ends[0], net.j[s], terms)
        add_at(ends[1], net.i[s], terms)
    for s in link_chunks(N):  # chunks of particles
        data[pattern.diag[s]] = _diagonal_blocks(ends[:, :, s])
    K_uE, K_EE = _strain_coupling(net, kn, ks, form)
    return StiffnessSystem(
        K_uu=pattern.matrix(data),
        K_uE=K_uE,
        K_EE=K_EE,
        volume=net.volume,
        n_particles=N,
    )


def _link_terms(
    net: LinkNetwork, kn: float, ks: float, sel: slice | np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Links ``sel``: unique entries (m, 6) of W and R (Voigt order) and q with Q = [q]×."""
    length = net.length[sel]
    a = net.area[sel] / length
    n = net.normal[sel]
    nn6 = n[:, VOIGT_ROWS] * n[:, VOIGT_COLS]  # (m, 6) unique entries of nnᵀ
    eye6 = np.array([1.0, 1, 1, 0, 0, 0])
    W6 = a[:, None] * (ks * eye6 + (kn - ks) * nn6)
    R6 = (a * ks * 0.25 * length**2)[:, None] * (eye6 - nn6)
    q = (a * ks)[:, None] * (0.5 * net.d[sel])  # Q = [q]×, h = d/2
    return W6, R6, q


def _diagonal_blocks(ends: np.ndarray) -> np.ndarray:
    """(n, 6, 6) diagonal blocks from the end sums ``ends`` (2, 15, n) of (W6, R6, q).

    ΣW and ΣR over a particle's links, ΣQ with −1 at i, +1 at j:
    K_pp = [[ΣW, Qd], [−Qd, ΣR]].
    """
    sign = np.repeat([1.0, -1.0], [12, 3])[:, None]
    sums = (ends[0] + sign * ends[1]).T  # (n, 15)
    diag = np.zeros((sums.shape[0], 6, 6))
    diag[:, :3, :3] = _sym6(sums[:, :6])
    diag[:, 3:, 3:] = _sym6(sums[:, 6:12])
    Qd = skew(sums[:, 12:])
    diag[:, :3, 3:] = Qd
    diag[:, 3:, :3] = -Qd
    return diag


def link_chunks(m: int, size: int | None = None) -> list[slice]:
    """Slices of ``size`` (default :data:`CHUNK`) consecutive links covering 0 … m − 1."""
    size = size or CHUNK
    return [slice(a, min(a + size, m)) for a in range(0, m, size)]


def add_at(acc: np.ndarray, index: np.ndarray, values: np.ndarray) -> None:
    """acc[k, index[l]] += values[l, k], sequentially in l: chunk by chunk, the same sums
    bit for bit as one ``np.bincount(index, values[:, k])`` over all links."""
    for k in range(values.shape[1]):
        np.add.at(acc[k], index, values[:, k])


class BlockPattern(NamedTuple):
    """Block layout of a (6n, 6n) BSR matrix with blocks (p, p), (i_l, j_l) and (j_l, i_l).

    Rows sorted, columns sorted within a row; blocks at the same place (several
    images of one pair) kept apart in the order diagonal, (i, j) links, (j, i) links.

    Attributes
    ----------
    indptr : (n + 1,) int64 block-row pointers
    indices : (n + 2m,) block columns (int32 when the matrix allows it)
    diag : (n,) slot in the BSR data of diagonal block p
    ij, ji : (m,) slots of the blocks (i_l, j_l) and (j_l, i_l) of link l
    """

    indptr: np.ndarray
    indices: np.ndarray
    diag: np.ndarray
    ij: np.ndarray
    ji: np.ndarray

    @property
    def size(self) -> int:
        """Number of 6×6 blocks n + 2m."""
        return int(self.indices.shape[0])

    def put(
        self, data: np.ndarray, s: slice, kij: np.ndarray, kji: np.ndarray | None = None
    ) -> None:
        """Write the blocks of links ``s``: K_ij at (i, j), K_ji (default K_ijᵀ) at (j, i).

        Chunks of :data:`NUMBA_PUT_MIN` links or more go through the threaded kernel of
        :mod:`micromacro.core.scatter` (the same bytes).
        """
        if kij.shape[0] >= NUMBA_PUT_MIN and data.flags.c_contiguous:
            from micromacro.core.scatter import put_blocks

            put_blocks(data, self.ij[s], self.ji[s], kij, kji)
            return
        data[self.ij[s]] = kij
        data[self.ji[s]] = np.swapaxes(kij, 1, 2) if kji is None else kji

    def matrix(self, data: np.ndarray) -> sp.bsr_matrix:
        """The (6n, 6n) BSR matrix with the blocks ``data`` (not copied)."""
        n = self.indptr.shape[0] - 1
        return sp.bsr_matrix((data, self.indices, self.indptr), shape=(6 * n, 6 * n))


def block_pattern(n: int, i: np.ndarray, j: np.ndarray) -> BlockPattern:
    """The :class:`BlockPattern` of n diagonal blocks and the links (i, j).

    One stable sort of the block keys row·n + column (that of
    ``np.lexsort((cols, rows))``), with arrays of n + 2m integers.
    """
    i64, j64 = np.asarray(i, dtype=np.int64), np.asarray(j, dtype=np.int64)
    m = i64.shape[0]
    size = n + 2 * m
    small = max(size, 6 * n) < 2**31 - 1
    idx = np.int32 if small else np.int64
    key = np.empty(size, dtype=np.int64)
    key[:n] = np.arange(n, dtype=np.int64) * (n + 1)
    np.multiply(i64, n, out=key[n : n + m])
    key[n : n + m] += j64
    np.multiply(j64, n, out=key[n + m :])
    key[n + m :] += i64
    order = np.argsort(key, kind="stable")
    key = key[order]
    key %= max(n, 1)
    indices = key.astype(idx)
    del key
    slot = np.empty(size, dtype=idx)
    slot[order] = np.arange(size, dtype=idx)
    del order
    indptr = np.zeros(n + 1, dtype=np.int64)
    counts = np.bincount(i64, minlength=n) + np.bincount(j64, minlength=n) + 1
    np.cumsum(counts, out=indptr[1:])
    return BlockPattern(indptr, indices, slot[:n], slot[n : n + m], slot[n + m :])


def block_bsr(
    n: int,
    i: np.ndarray,
    j: np.ndarray,
    diag: np.ndarray,
    kij: np.ndarray,
    kji: np.ndarray | None = None,
) -> sp.bsr_matrix:
    """(6n, 6n) BSR matrix: ``diag`` (n, 6, 6) on the diagonal, K_ij at (i, j), K_ji at (j, i).

    ``kji`` defaults to K_ijᵀ (a symmetric matrix). Pairs (i, j) must be unique (a pair
    given twice gives two blocks at one place, which scipy adds in products).
    """
    pattern = block_pattern(n, i, j)
    data = np.empty((pattern.size, 6, 6))
    data[pattern.diag] = diag
    for s in link_chunks(i.shape[0]):
        pattern.put(data, s, kij[s], None if kji is None else kji[s])
    return pattern.matrix(data)


def _strain_coupling(
    net: LinkNetwork, kn: float, ks: float, form: str
) -> tuple[np.ndarray, np.ndarray]:
    """K_uE (6N, 6) and K_EE (6, 6) from the periodic links (eq. 21–24).

    B_iᵀWG = [−WG; −QG], B_jᵀWG = [WG; −QG] (SᵀW = −Q); K_EE = Σ GᵀWG.
    """
    N = net.n_particles
    per = np.flatnonzero(net.periodic)
    K_uE = np.zeros((N, 6, 6))
    K_EE = np.zeros((6, 6))
    if per.size:
        W6, _, q = _link_terms(net, kn, ks, per)
        G = strain_map(net.cell.images(net.shift[per]), form)
        WG = np.einsum("pij,pjk->pik", _sym6(W6), G)  # (p, 3, 6)
        QG = np.einsum("pij,pjk->pik", skew(q), G)  # SᵀW G = −Q G
        ip, jp = net.i[per], net.j[per]
        fi = np.concatenate([-WG, -QG], axis=1).reshape(-1, 36)  # B_iᵀ W G
        fj = np.concatenate([WG, -QG], axis=1).reshape(-1, 36)  # B_jᵀ W G
        flat = K_uE.reshape(N, 36)
        for c in range(36):
            flat[:, c] = np.bincount(ip, fi[:, c], minlength=N) + np.bincount(
                jp, fj[:, c], minlength=N
            )
        K_EE = np.einsum("pki,pkj->ij", G, WG)
    return K_uE.reshape(6 * N, 6), K_EE


def affine_stiffness(
    net: LinkNetwork, kn: float, ks: float, beta: np.ndarray | None = None
) -> np.ndarray:
    r"""Affine (Voigt) bound of eq. (11): D_aff = (1/V) Σ A_l L_l [k_N N⊗N + k_S TᵀT].

    With Δ = ε·d for every link, Δ_N = L vᵀE (v = Voigt vector of nnᵀ) and
    |Δ|² = L² Eᵀ G(n)ᵀG(n) E, so D_aff = (1/V) Σ A_l L_l [k_N v vᵀ + k_S (G(n)ᵀG(n) − v vᵀ)]
    (A·ΣL as one factor when all areas are equal, as in the paper).

    ``beta`` (per link) gives the affine stiffness of a force-based rule of
    :mod:`micromacro.core.rules`: "affine" is u = H x, φ = 0 for every particle, pushed
    through the rule's own kinematics and force maps, D_aff = (1/V) Σ G(d)ᵀ W M_β G(d)
    with M_β = nnᵀ + β(I − nnᵀ): the shear term of link l is scaled by β_l. It is
    symmetric, but not an upper bound of the (non-symmetric) D_e of such a rule.
    """
    if net.count == 0:
        return np.zeros((6, 6))
    n, L = net.normal, net.length
    v = n[:, VOIGT_ROWS] * n[:, VOIGT_COLS]  # G(n)ᵀn: the Voigt vector of nnᵀ
    area = net.common_area
    if area is not None and beta is None:
        return area / net.volume * _affine_sums(n, v, L, L, kn, ks)
    wn = net.area * L
    ws = wn if beta is None else wn * beta
    return _affine_sums(n, v, wn, ws, kn, ks) / net.volume


def _affine_sums(
    n: np.ndarray, v: np.ndarray, wn: np.ndarray, ws: np.ndarray, kn: float, ks: float
) -> np.ndarray:
    """Σ wn k_N v vᵀ + Σ ws k_S (G(n)ᵀG(n) − v vᵀ), with G linear in n: G(n) = Σ_a n_a G(e_a),
    so Σ ws G(n)ᵀG(n) = Σ_ab M_ab G(e_a)ᵀG(e_b) for the fabric M = Σ ws n nᵀ."""
    vvn = (v * wn[:, None]).T @ v
    vvs = vvn if ws is wn else (v * ws[:, None]).T @ v
    M = (n * ws[:, None]).T @ n
    E = strain_map(np.eye(3), "symmetric")  # E[a] = G(e_a)
    GGs = np.einsum("ab,aki,bkj->ij", M, E, E)
    return kn * vvn + ks * (GGs - vvs)
