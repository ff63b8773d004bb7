"""An independent, literal implementation of the paper's model on a small cell.

Energy of every link from eq. (3-4) with rigid-body kinematics at the contact point
(the link midpoint) and the periodic constraints of eq. (20), written with explicit
cross products; the Hessian of this quadratic energy is read off by polarisation,
E(e_a + e_b) - E(e_a) - E(e_b), and D_e is its Schur complement (one particle
supported, pseudo-inverse for the remaining zero modes). Nothing is shared with
micromacro's assembly or solver.
"""

import numpy as np
import pytest

import micromacro as mm

from .lattices import random_dense


def literal_energy_factory(p: mm.Packing, rint: float, kn: float, ks: float):
    C, R, x = p.cell.edge, p.radius, p.positions
    pairs = []
    for i in range(p.n):
        for j in range(i + 1, p.n):
            raw = x[j] - x[i]
            k = -np.rint(raw / C)
            d = raw + k * C
            if np.linalg.norm(d) <= 2 * rint * R:
                pairs.append((i, j, k, d))
    A = np.pi * R * R
    I = np.array([q[0] for q in pairs])
    J = np.array([q[1] for q in pairs])
    K = np.array([q[2] for q in pairs]) * C
    d = np.array([q[3] for q in pairs])
    L = np.linalg.norm(d, axis=1)
    n = d / L[:, None]

    def energy(dofs: np.ndarray) -> np.ndarray:
        """Energies of a batch of DOF vectors, shape (batch, 6N + 6)."""
        u = dofs[:, : 6 * p.n].reshape(len(dofs), p.n, 6)
        Ex, Ey, Ez, Eyz, Ezx, Exy = (dofs[:, 6 * p.n + c][:, None] for c in range(6))
        kx, ky, kz = K[:, 0], K[:, 1], K[:, 2]
        jump = np.stack(
            [Ex * kx + Exy * ky, Ey * ky + Eyz * kz, Ez * kz + Ezx * kx], axis=-1
        )  # eq. (20)
        uj = u[:, J, :3] + jump
        c_i, c_j = d / 2, -d / 2  # contact point relative to i and to the image of j
        delta = (uj + np.cross(u[:, J, 3:], c_j)) - (u[:, I, :3] + np.cross(u[:, I, 3:], c_i))
        dn = np.einsum("bmk,mk->bm", delta, n)
        ds = delta - dn[..., None] * n
        return (0.5 * A * kn / L * dn**2 + 0.5 * A * ks / L * np.einsum("bmk,bmk->bm", ds, ds)).sum(
            axis=1
        )

    return energy, len(pairs)


def hessian(energy, ndof: int) -> np.ndarray:
    e = np.eye(ndof)
    diag = energy(e)
    H = np.diag(2 * diag)
    for a in range(ndof):
        b = np.arange(a + 1, ndof)
        H[a, b] = H[b, a] = energy(e[a] + e[b]) - diag[a] - diag[b]
    return H


@pytest.mark.parametrize("kn,ks", [(1.0, 0.3), (1.0, 0.0), (0.0, 1.0)])
def test_literal_model_matches_homogenize(kn, ks):
    p = random_dense(24, seed=11, fraction=0.55)
    rint = 1.2
    energy, m = literal_energy_factory(p, rint, kn, ks)
    n6 = 6 * p.n
    H = hessian(energy, n6 + 6)
    keep = np.r_[3:n6]  # support particle 0 (its three translations)
    Kuu, KuE, KEE = H[np.ix_(keep, keep)], H[keep, n6:], H[n6:, n6:]
    D_ref = (KEE - KuE.T @ np.linalg.pinv(Kuu, rcond=1e-10, hermitian=True) @ KuE) / p.cell.edge**3
    net = mm.links(p, rint)
    assert net.count == m
    D = mm.homogenize(net, kn, ks, check=False).D
    assert np.abs(D - D_ref).max() < 1e-8 * np.abs(D_ref).max()


def _offset(i: int, j: int, k: np.ndarray, R: float) -> np.ndarray:
    """A contact-point offset off the centre line, a fixed function of (i, j, k)."""
    t = 1.0 + i + 2.0 * j + 3.0 * k[0] - 5.0 * k[1] + 7.0 * k[2]
    return 0.2 * R * np.array([np.sin(t), np.cos(1.7 * t), np.sin(2.3 * t + 0.4)])


def literal_general_factory(x, H, R, rint, kn, ks):
    """Energy of links with contact point c = x_i + d/2 + offset in the cell H (columns a, b,
    c): images enumerated explicitly, the strain jump ε(E)·Hk with ε the symmetric tensor."""
    n = len(x)
    r = (-1, 0, 1)
    shifts = [np.array(s) for s in ((a, b, c) for a in r for b in r for c in r)]
    pairs = []
    for i in range(n):
        for j in range(i + 1, n):
            for k in shifts:
                d = x[j] + H @ k - x[i]
                if np.linalg.norm(d) <= 2 * rint * R:
                    pairs.append((i, j, k, d, d / 2 + _offset(i, j, k, R)))
    A = np.pi * R * R
    I = np.array([q[0] for q in pairs])
    J = np.array([q[1] for q in pairs])
    Hk = np.array([H @ q[2] for q in pairs])
    d = np.array([q[3] for q in pairs])
    c_i = np.array([q[4] for q in pairs])
    c_j = c_i - d
    L = np.linalg.norm(d, axis=1)
    nrm = d / L[:, None]

    def energy(dofs: np.ndarray) -> np.ndarray:
        u = dofs[:, : 6 * n].reshape(len(dofs), n, 6)
        e = dofs[:, 6 * n :]
        eps = np.zeros((len(dofs), 3, 3))
        for a, (p, q) in enumerate([(0, 0), (1, 1), (2, 2), (1, 2), (2, 0), (0, 1)]):
            f = 1.0 if a < 3 else 0.5
            eps[:, p, q] += f * e[:, a]
            if p != q:
                eps[:, q, p] += f * e[:, a]
        jump = np.einsum("bpq,mq->bmp", eps, Hk)
        wj = u[:, J, :3] + jump + np.cross(u[:, J, 3:], c_j)
        wi = u[:, I, :3] + np.cross(u[:, I, 3:], c_i)
        delta = wj - wi
        dn = np.einsum("bmk,mk->bm", delta, nrm)
        ds = delta - dn[..., None] * nrm
        e_n = 0.5 * A * kn / L * dn**2
        return (e_n + 0.5 * A * ks / L * np.einsum("bmk,bmk->bm", ds, ds)).sum(axis=1)

    return energy, pairs


def test_literal_model_with_off_line_contacts_in_a_triclinic_cell():
    """Issue 24: vector arms off the centre line and a triclinic cell, link by link."""
    from dataclasses import replace

    p = random_dense(24, seed=11, fraction=0.55)
    F = np.array([[1.0, 0.25, -0.1], [0.05, 1.0, 0.2], [0.0, -0.15, 1.0]])
    tri = p.transformed(F)
    H, R, rint, kn, ks = tri.cell.matrix, tri.radius, 1.2, 1.0, 0.3
    energy, pairs = literal_general_factory(tri.positions, H, R, rint, kn, ks)
    n6 = 6 * tri.n
    Hs = hessian(energy, n6 + 6)
    keep = np.r_[3:n6]
    Kuu, KuE, KEE = Hs[np.ix_(keep, keep)], Hs[keep, n6:], Hs[n6:, n6:]
    V = abs(np.linalg.det(H))
    D_ref = (KEE - KuE.T @ np.linalg.pinv(Kuu, rcond=1e-10, hermitian=True) @ KuE) / V
    net = mm.links(tri, rint)
    assert tri.cell.kind == "triclinic" and net.count == len(pairs)
    offsets = np.array([_offset(i, j, k, R) for i, j, k in zip(net.i, net.j, net.shift)])
    net = replace(net, contact=0.5 * net.d + offsets)
    D = mm.homogenize(net, kn, ks, check=False, rtol=1e-12).D
    assert np.abs(D - D_ref).max() < 1e-8 * np.abs(D_ref).max()
    on_line = mm.homogenize(mm.links(tri, rint), kn, ks, check=False).D
    assert np.abs(D - on_line).max() > 1e-4 * np.abs(D).max()  # the offsets matter
