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
Assembly is vectorised over links; the particle block matrix K_uu is returned in
BSR form with 6×6 blocks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from micromacro.core.network import LinkNetwork

__all__ = [
    "StiffnessSystem",
    "assemble",
    "strain_map",
    "link_stiffness",
    "affine_stiffness",
    "block_bsr",
    "skew",
    "FORMS",
]

FORMS = ("symmetric", "eq20")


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


def link_stiffness(net: LinkNetwork, kn: float, ks: float) -> np.ndarray:
    """(m, 3, 3) link matrices W = (A/L)(k_N nnᵀ + k_S (I − nnᵀ)) (eq. 3–4)."""
    n = net.normal
    nn = n[:, :, None] * n[:, None, :]
    w = (kn - ks) * nn
    w[:, [0, 1, 2], [0, 1, 2]] += ks
    return w * (net.area / net.length)[:, None, None]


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
    for k, (r, c) in enumerate(((0, 0), (1, 1), (2, 2), (1, 2), (2, 0), (0, 1))):
        out[:, r, c] = v[:, k]
        out[:, c, r] = v[:, k]
    return out


def assemble(net: LinkNetwork, kn: float, ks: float, form: str = "symmetric") -> StiffnessSystem:
    """Assemble K = Bᵀ W B for the periodic cell (eq. 18, 24), vectorised over links.

    With h = d/2, a = A/L and B_i = [−I, [h]×], B_j = [I, [h]×] the link blocks are
    closed-form (h ∥ n makes nnᵀ[h]× vanish):

        W = a(k_S I + (k_N − k_S) nnᵀ),  Q = a k_S [h]×,  R = a k_S (L²/4)(I − nnᵀ)
        K_ii = [[W, −Q], [Q, R]],  K_jj = [[W, Q], [−Q, R]],  K_ij = [[−W, −Q], [−Q, R]]
    """
    W6, R6, q = _link_terms(net, kn, ks)
    Q = skew(q)
    kij = np.empty((net.count, 6, 6))
    kij[:, :3, :3] = -_sym6(W6)
    kij[:, :3, 3:] = -Q
    kij[:, 3:, :3] = -Q
    kij[:, 3:, 3:] = _sym6(R6)
    K_uu = block_bsr(net.n_particles, net.i, net.j, _diagonal_blocks(net, W6, R6, q), kij)
    del kij
    K_uE, K_EE = _strain_coupling(net, W6, Q, form)
    return StiffnessSystem(
        K_uu=K_uu, K_uE=K_uE, K_EE=K_EE, volume=net.volume, n_particles=net.n_particles
    )


def _link_terms(
    net: LinkNetwork, kn: float, ks: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per link: unique entries (m, 6) of W and R (Voigt order) and q with Q = [q]×."""
    a = net.area / net.length
    n = net.normal
    iu = ([0, 1, 2, 1, 2, 0], [0, 1, 2, 2, 0, 1])  # xx yy zz yz zx xy
    nn6 = n[:, iu[0]] * n[:, iu[1]]  # (m, 6) unique entries of nnᵀ
    eye6 = np.array([1.0, 1, 1, 0, 0, 0])
    W6 = a[:, None] * (ks * eye6 + (kn - ks) * nn6)
    R6 = (a * ks * 0.25 * net.length**2)[:, None] * (eye6 - nn6)
    q = (a * ks)[:, None] * (0.5 * net.d)  # Q = [q]×, h = d/2
    return W6, R6, q


def _diagonal_blocks(net: LinkNetwork, W6: np.ndarray, R6: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(N, 6, 6) diagonal blocks: ΣW and ΣR over a particle's links, ΣQ with −1 at i, +1 at j."""
    diag = np.zeros((net.n_particles, 6, 6))
    diag[:, :3, :3] = _sym6(_end_sums(net, W6))
    diag[:, 3:, 3:] = _sym6(_end_sums(net, R6))
    Qd = skew(_end_sums(net, q, sign_i=-1.0))  # Σ ±Q: K_pp = [[ΣW, Qd], [−Qd, ΣR]]
    diag[:, :3, 3:] = Qd
    diag[:, 3:, :3] = -Qd
    return diag


def _end_sums(net: LinkNetwork, v: np.ndarray, sign_i: float = 1.0) -> np.ndarray:
    """(N, k): Σ of the link values ``v`` (m, k) at end j plus ``sign_i`` times those at end i."""
    N = net.n_particles
    return np.stack(
        [
            np.bincount(net.j, v[:, k], N) + sign_i * np.bincount(net.i, v[:, k], N)
            for k in range(v.shape[1])
        ],
        1,
    )


def block_bsr(
    n: int,
    i: np.ndarray,
    j: np.ndarray,
    diag: np.ndarray,
    kij: np.ndarray,
    kji: np.ndarray | None = None,
) -> sp.bsr_matrix:
    """(6n, 6n) BSR matrix: ``diag`` (n, 6, 6) on the diagonal, K_ij at (i, j), K_ji at (j, i).

    ``kji`` defaults to K_ijᵀ (a symmetric matrix). Pairs (i, j) must be unique.
    """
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


def _strain_coupling(
    net: LinkNetwork, W6: np.ndarray, Q: np.ndarray, form: str
) -> tuple[np.ndarray, np.ndarray]:
    """K_uE (6N, 6) and K_EE (6, 6) from the periodic links (eq. 21–24).

    B_iᵀWG = [−WG; −QG], B_jᵀWG = [WG; −QG] (SᵀW = −Q); K_EE = Σ GᵀWG.
    """
    N = net.n_particles
    per = np.flatnonzero(net.periodic)
    K_uE = np.zeros((N, 6, 6))
    K_EE = np.zeros((6, 6))
    if per.size:
        G = strain_map(net.shift[per] * net.cell, form)
        WG = np.einsum("pij,pjk->pik", _sym6(W6[per]), G)  # (p, 3, 6)
        QG = np.einsum("pij,pjk->pik", Q[per], G)  # SᵀW G = −Q G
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
    G = strain_map(n, "symmetric")
    v = np.einsum("pk,pki->pi", n, G)
    area = net.common_area
    if area is not None and beta is None:
        vv = (v * L[:, None]).T @ v
        GG = np.einsum("pki,pkj->ij", G * L[:, None, None], G)
        return area / net.volume * (kn * vv + ks * (GG - vv))
    wn = net.area * L
    ws = wn if beta is None else wn * beta
    vvn, vvs = (v * wn[:, None]).T @ v, (v * ws[:, None]).T @ v
    GGs = np.einsum("pki,pkj->ij", G * ws[:, None, None], G)
    return (kn * vvn + ks * (GGs - vvs)) / net.volume
