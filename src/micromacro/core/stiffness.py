"""The stiffness system of the periodic cell (eq. 2–4, 18–24) and its shared toolkit.

Degrees of freedom: six per particle, (u, φ) in the order u_x, u_y, u_z, φ_x, φ_y, φ_z
(eq. 18–19), plus the six components of macroscopic strain
E = {E_xx, E_yy, E_zz, γ_yz, γ_zx, γ_xy} as global DOFs (eq. 20–24).

Across the periodic faces the displacement jumps by G(s)·E = H(E)·s, s = H k the image
translation of a link (:class:`~micromacro.core.cell.Cell`). Two forms of H(E) are
implemented and give the same D_e (a skew H is a rigid rotation, which the particle
rotations absorb) under every rule whose torque arms add up to L; the shear rows differ
under :data:`~micromacro.core.rules.ASYMMETRIC_STRESS`, whose stress is not symmetric:

* ``"symmetric"``: H = ε(E), the symmetric strain tensor (ε_yz = γ_yz/2, ...);
* ``"eq20"``: the paper's eq. (20): u gets E_xy·s_y, v gets E_yz·s_z, w gets E_zx·s_x.

Here: the one system type :class:`StiffnessSystem`, the strain map G, the link matrix W
(:func:`link_matrix`), the 6×6 block-sparse layout (:func:`block_pattern`) that the
assembly (:mod:`micromacro.core.assembly`) writes into and the solvers read, and the
affine bound of eq. (11).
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
    "strain_map",
    "link_matrix",
    "affine_stiffness",
    "block_bsr",
    "block_pattern",
    "merge_blocks",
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
    """K = [[K_uu, K_uE], [K_Eu, K_EE]] of the periodic cell: the one system type of every
    link rule and assembly (``RuleSystem`` is the same class).

    K_uu : (6N, 6N) sparse BSR (6×6 blocks), particle DOFs
    K_uE : (6N, 6) dense, coupling to the macroscopic strain (periodic links only)
    K_EE : (6, 6) dense
    volume : V = det H (D_e = Schur complement / V)
    K_Eu : (6, 6N) dense for the force-based rules (K not symmetric); None when
        K_Eu = K_uEᵀ (the energy-based rules)
    """

    K_uu: sp.bsr_matrix
    K_uE: np.ndarray
    K_EE: np.ndarray
    volume: float
    n_particles: int
    K_Eu: np.ndarray | None = None

    @property
    def symmetric(self) -> bool:
        """True when K is symmetric (K_Eu = K_uEᵀ, an energy-based rule)."""
        return self.K_Eu is None

    @property
    def Eu(self) -> np.ndarray:
        """K_Eu as an array: the stored one, or K_uEᵀ for a symmetric system."""
        return self.K_uE.T if self.K_Eu is None else self.K_Eu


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


def merge_blocks(K: sp.bsr_matrix) -> sp.bsr_matrix:
    """K with the blocks at one place (several images of a pair, a particle's own images:
    :attr:`~micromacro.core.network.LinkNetwork.repeated_pairs`) added into one, so that
    every row holds each column once (the solvers' smoothers and block diagonals).

    The rows' columns come sorted from :func:`block_pattern`; others are sorted first.
    """
    if not K.has_sorted_indices:
        K = K.sorted_indices()
    nrows = K.indptr.shape[0] - 1
    rows = np.repeat(np.arange(nrows, dtype=np.int64), np.diff(K.indptr))
    key = rows * np.int64(max(K.shape[1] // K.blocksize[1], 1)) + K.indices
    first = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    if first.shape[0] == key.shape[0]:
        return K
    data = np.add.reduceat(K.data, first, axis=0)
    indptr = np.searchsorted(first, K.indptr)  # blocks before each row start
    return sp.bsr_matrix((data, K.indices[first], indptr), shape=K.shape)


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
    n, L, ell = net.normal, net.length, net.stiffness_length
    v = n[:, VOIGT_ROWS] * n[:, VOIGT_COLS]  # G(n)ᵀn: the Voigt vector of nnᵀ
    area = net.common_area
    if area is not None and beta is None and ell is L:
        return area / net.volume * _affine_sums(n, v, L, L, kn, ks)
    wn = net.area * L if ell is L else net.stiffness_factor * L * L  # (A/ℓ) L²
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
