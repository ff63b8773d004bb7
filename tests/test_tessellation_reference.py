"""Issue 25: an independent power diagram and D_e built link by link (no package code).

The periodic Laguerre (power) cells are built here by clipping a box around each centre
against the radical planes of every periodic image of the other centres (plain NumPy,
Sutherland-Hodgman on each face), the facets read off the cut faces: area, centroid,
neighbour j and image shift k. D_e is then assembled link by link from the paper's
energy-based link law (eqs. 3-4: F_N = A k_N/L ΔL_N, F_S = A k_S/L ΔL_S, the relative
displacement of the two rigid bodies at the contact point) with the periodic images of
eqs. 20-24, and statically condensed with a dense solve, with moment springs on the
polygons' own second moments. Only the packing (centres, radii, cell matrix) is read from
micromacro; the network and D_e are compared with ``mm.links`` and ``mm.homogenize``.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import micromacro as mm

from .lattices import polydisperse, random_dense

_SHEAR = np.array([[1.0, 0.25, -0.1], [0.0, 1.0, 0.15], [0.0, 0.0, 1.0]])


def _clip(faces: list, normal: np.ndarray, offset: float, label: tuple) -> list:
    """The convex polyhedron ``faces`` cut by the half-space normal·r ≤ offset.

    Each face is (label, (m, 3) vertices in order); the cut adds the face ``label``.
    """
    out, cut = [], []
    for lab, V in faces:
        s = V @ normal - offset
        if np.all(s <= 0.0):
            out.append((lab, V))
            continue
        kept = []
        for a in range(len(V)):
            b = (a + 1) % len(V)
            if s[a] <= 0.0:
                kept.append(V[a])
            if (s[a] <= 0.0) != (s[b] <= 0.0):
                x = V[a] + s[a] / (s[a] - s[b]) * (V[b] - V[a])
                kept.append(x)
                cut.append(x)
        if len(kept) >= 3:
            out.append((lab, np.array(kept)))
    if len(cut) >= 3:
        out.append((label, _ordered(np.array(cut), normal)))
    return out


def _ordered(P: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Distinct points of a convex planar polygon ordered counter-clockwise about ``normal``."""
    scale = np.abs(P).max()
    keep = [0]
    for a in range(1, len(P)):
        if np.min(np.linalg.norm(P[keep] - P[a], axis=1)) > 1e-11 * scale:
            keep.append(a)
    P = P[keep]
    n = normal / np.linalg.norm(normal)
    u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    o = P.mean(axis=0)
    return P[np.argsort(np.arctan2((P - o) @ v, (P - o) @ u))]


def _box(half: float) -> list:
    """The faces of the cube [−half, half]³, outward-ordered, labelled None."""
    faces = []
    for axis, sign in itertools.product(range(3), (-1.0, 1.0)):
        a, b = (axis + 1) % 3, (axis + 2) % 3
        corners = []
        for p, q in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            c = np.zeros(3)
            c[axis], c[a], c[b] = sign * half, p * half, q * half
            corners.append(c)
        normal = np.zeros(3)
        normal[axis] = sign
        faces.append((None, _ordered(np.array(corners), normal)))
    return faces


def _polygon(V: np.ndarray, n: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Area, centroid and S = ∫ρρᵀ dA (3 × 3, about the centroid) of an ordered polygon."""
    o = V.mean(axis=0)
    area, mom = 0.0, np.zeros(3)
    tris = []
    for q in range(len(V)):
        r1, r2 = V[q] - o, V[(q + 1) % len(V)] - o
        t = 0.5 * np.cross(r1, r2) @ n
        area += t
        mom += t * (o + V[q] + V[(q + 1) % len(V)]) / 3.0
        tris.append((t, V[q], V[(q + 1) % len(V)]))
    c = mom / area
    S = np.zeros((3, 3))  # ∫ρρᵀ dA about c, by triangles (o, a, b)
    for t, a, b in tris:
        r = [o - c, a - c, b - c]
        tot = r[0] + r[1] + r[2]
        S += t / 12.0 * (sum(np.outer(x, x) for x in r) + np.outer(tot, tot))
    return area, c, S


def power_facets(x: np.ndarray, H: np.ndarray, w: np.ndarray) -> dict:
    """Every facet (i, j, k) of the periodic power diagram of centres x, weights w, in H.

    Returns {(i, j, k): (A, c − x_i, S = ∫ρρᵀ dA, n_vertices)}, seen from cell i.
    """
    n = len(x)
    shifts = np.array(list(itertools.product(range(-2, 3), repeat=3)))
    images = shifts @ H.T
    widths = abs(np.linalg.det(H)) / np.linalg.norm(
        np.cross(H[:, [1, 2, 0]].T, H[:, [2, 0, 1]].T), axis=1
    )
    reach = widths.min() - w.max() / (4.0 * widths.min())  # any image beyond ±2 is farther
    out = {}
    for i in range(n):
        d = (x[None, :, :] + images[:, None, :] - x[i]).reshape(-1, 3)
        j = np.tile(np.arange(n), len(shifts))
        k = np.repeat(shifts, n, axis=0)
        own = np.flatnonzero(np.all(k == 0, axis=1) & (j == i))
        d, j, k = np.delete(d, own, 0), np.delete(j, own), np.delete(k, own, 0)
        dist = np.linalg.norm(d, axis=1)
        offset = 0.5 * (dist**2 - w[j] + w[i])  # radical plane d·r = offset
        faces = _box(2.0 * widths.max())
        for m in np.argsort(offset / dist):
            radius = max(np.linalg.norm(V, axis=1).max() for _, V in faces)
            if offset[m] / dist[m] > radius:
                break
            faces = _clip(faces, d[m], offset[m], (i, int(j[m]), tuple(int(a) for a in k[m])))
        assert all(lab is not None for lab, _ in faces) and radius < reach
        for lab, V in faces:
            A, c, S = _polygon(V, d[_index(j, k, lab)] / dist[_index(j, k, lab)])
            out[lab] = (A, c, S, len(V))
    return out


def _index(j: np.ndarray, k: np.ndarray, lab: tuple) -> int:
    return int(np.flatnonzero((j == lab[1]) & np.all(k == lab[2], axis=1))[0])


def reference_D(p, links: list, kn: float, ks: float, kb: float = 0.0, kt: float = 0.0):
    """D_e (Voigt, engineering shears) by dense static condensation, link by link.

    DOFs q = (u_1 … u_n, φ_1 … φ_n, ε) with ε = (ε_xx, ε_yy, ε_zz, γ_yz, γ_zx, γ_xy). The
    relative displacement at the contact point c (arm c_i = c − x_i from i, c_i − d from
    the image of j) is δ = u_j + ε H k + φ_j × (c_i − d) − u_i − φ_i × c_i, its energy
    ½ δᵀ A/L (k_N nnᵀ + k_S (1 − nnᵀ)) δ; the moment springs (k_B = kb, k_T = kt) of the
    relative rotation θ = φ_j − φ_i have ½ θᵀ (k_B/L ∫(ρ×n)(ρ×n)ᵀdA + k_T/L J nnᵀ) θ over the
    facet (ρ from its centroid: ∫(ρ×n)(ρ×n)ᵀdA = J(1 − nnᵀ) − S, J = tr S); D_e =
    (K_εε − K_εu K_uu⁻¹ K_uε)/V with the translations of particle 0 held.
    """
    n = p.n
    H, x = p.cell.matrix, np.asarray(p.positions, float)
    K = np.zeros((6 * n + 6, 6 * n + 6))
    for i, j, k, A, ci, S in links:
        Hk = H @ np.asarray(k, float)
        d = x[j] + Hk - x[i]
        L = np.linalg.norm(d)
        e = d / L
        B = np.zeros((3, 6 * n + 6))
        B[:, 3 * j : 3 * j + 3] += np.eye(3)
        B[:, 3 * i : 3 * i + 3] -= np.eye(3)
        B[:, 3 * n + 3 * j : 3 * n + 3 * j + 3] -= _cross_matrix(ci - d)  # φ × r = −[r]× φ
        B[:, 3 * n + 3 * i : 3 * n + 3 * i + 3] += _cross_matrix(ci)
        for col, (a, b) in enumerate(((0, 0), (1, 1), (2, 2), (1, 2), (2, 0), (0, 1))):
            E = np.zeros((3, 3))
            E[a, b] = E[b, a] = 1.0 if a == b else 0.5
            B[:, 6 * n + col] = E @ Hk
        nn = np.outer(e, e)
        Kl = A / L * (kn * nn + ks * (np.eye(3) - nn))
        K += B.T @ Kl @ B
        J = np.trace(S)
        Q = (kb * (J * (np.eye(3) - nn) - S) + kt * J * nn) / L
        rot = np.zeros((3, 6 * n + 6))
        rot[:, 3 * n + 3 * j : 3 * n + 3 * j + 3] += np.eye(3)
        rot[:, 3 * n + 3 * i : 3 * n + 3 * i + 3] -= np.eye(3)
        K += rot.T @ Q @ rot
    u = np.r_[3 : 6 * n]
    Kuu, Kue, Kee = K[np.ix_(u, u)], K[u, 6 * n :], K[6 * n :, 6 * n :]
    return (Kee - Kue.T @ np.linalg.solve(Kuu, Kue)) / abs(np.linalg.det(H))


def _cross_matrix(r: np.ndarray) -> np.ndarray:
    """[r]× with [r]× a = r × a."""
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


@pytest.fixture(scope="module")
def packings():
    poly = polydisperse(30, seed=3, fuzz=0.3)
    sheared = mm.Packing(poly.positions @ _SHEAR.T, _SHEAR @ poly.cell.matrix, radii=poly.radii)
    dense = random_dense(30, seed=2, fraction=0.6)
    return {"voronoi": dense, "laguerre": poly, "laguerre-sheared": sheared}


def _network(case: str) -> str:
    return case.split("-")[0]


@pytest.fixture(scope="module")
def diagrams(packings):
    out = {}
    for case, p in packings.items():
        r = np.asarray(p.radii, float)
        w = r * r if _network(case) == "laguerre" else np.zeros(p.n)
        out[case] = power_facets(np.asarray(p.positions, float), p.cell.matrix, w)
    return out


@pytest.mark.parametrize("case", ["voronoi", "laguerre", "laguerre-sheared"])
def test_independent_power_diagram_equals_the_package_facets(packings, diagrams, case):
    p, ref = packings[case], diagrams[case]
    H = p.cell.matrix
    vol = 0.0
    for (i, j, k), (A, c, _, _) in ref.items():
        twin = ref[(j, i, tuple(-np.array(k)))]  # both cells see the facet
        d = p.positions[j] + H @ np.array(k) - p.positions[i]
        assert abs(twin[0] - A) < 1e-9 * A and np.abs(twin[1] - (c - d)).max() < 1e-9
        vol += A * (c @ d) / np.linalg.norm(d) / 3.0  # the pyramid over the facet
    assert abs(vol - abs(np.linalg.det(H))) < 1e-9 * abs(np.linalg.det(H))
    net = mm.links(p, network=_network(case))
    mean = np.mean([v[0] for v in ref.values()])
    once = {key: v for key, v in ref.items() if key[0] < key[1] and v[0] > 1e-13 * mean}
    assert net.count == len(once)
    for i, j, k, A, c, I in zip(
        net.i, net.j, net.shift, net.area, net.contact, net.section.inertia
    ):
        rA, rc, rS, _ = once[(int(i), int(j), tuple(int(a) for a in k))]
        rI = np.sort(np.linalg.eigvalsh(rS))[::-1][:2]  # principal in-plane moments
        assert abs(A - rA) < 1e-9 * rA and np.abs(c - rc).max() < 1e-9
        assert np.abs(I - rI).max() < 1e-9 * rA * rA
    if _network(case) == "laguerre":
        ecc = [np.linalg.norm(c - 0.5 * (p.positions[j] + H @ np.array(k) - p.positions[i]))
               for (i, j, k), (_, c, _, _) in once.items()]  # fmt: skip
        assert max(ecc) > 1e-3  # the Laguerre centroids are off the midpoints


@pytest.mark.parametrize("rule", ["facet", "oofem-lattice"])
@pytest.mark.parametrize("case", ["voronoi", "laguerre", "laguerre-sheared"])
def test_independent_reference_D_equals_homogenize(packings, diagrams, case, rule):
    p, ref = packings[case], diagrams[case]
    H, x = p.cell.matrix, np.asarray(p.positions, float)
    mean = np.mean([v[0] for v in ref.values()])
    links = []
    for (i, j, k), (A, c, S, _) in ref.items():
        if i > j or A <= 1e-13 * mean:
            continue
        if rule == "oofem-lattice":  # the offset across the link kept, on the mid-plane
            d = x[j] + H @ np.array(k) - x[i]
            e = d / np.linalg.norm(d)
            c = c + (0.5 * np.linalg.norm(d) - c @ e) * e
        links.append((i, j, k, A, c, S))
    net = mm.links(p, network=_network(case), link_rule=rule)
    for kn, ks, kb_kn, kt_ks in ((1.0, 0.3, 0.0, 0.0), (2.0, 0.0, 0.0, 0.0), (1.0, 0.3, 0.5, 2.0)):
        D_ref = reference_D(p, links, kn, ks, kb_kn * kn, kt_ks * ks)
        D = mm.homogenize(net, kn, ks, rtol=1e-12, kb_kn=kb_kn, kt_ks=kt_ks).D
        assert np.abs(D - D_ref).max() < 1e-8 * np.abs(D_ref).max()
