"""Compiled per-link 6×6 blocks T_aᵀ W B_b of the vector-arm assembly (one loop per link).

The Numba half of :func:`micromacro.core.link_blocks.vector_blocks` (chunks of
:data:`~micromacro.core.link_blocks.NUMPY_LINKS` links or more); imported on first use.

For each link: W = a(k_S I + (k_N − k_S) nnᵀ), M_β = nnᵀ + β(I − nnᵀ),
B_i = [−M_β, [r_i]×], B_j = [M_β, −[r_j]×], T_i = [−I, [t_i]×], T_j = [I, −[t_j]×]
(:mod:`micromacro.core.laws`) and the four blocks K_ij = T_iᵀ W B_j, K_ji = T_jᵀ W B_i,
K_ii = T_iᵀ W B_i, K_jj = T_jᵀ W B_j, written without temporaries of the links' size
(NumPy's batched products of 3×6 matrices spent most of the assembly in call overhead).
``tests/test_cells.py`` compares them with the NumPy products of
:func:`micromacro.core.laws.vector_maps`.
"""

from __future__ import annotations

import numba
import numpy as np

from micromacro._jit import njit

__all__ = ["compiled_blocks"]


@numba.njit(cache=True, inline="always")
def _maps(n, r_i, r_j, t_i, t_j, beta, Bi, Bj, Ti, Tj):  # pragma: no cover - compiled
    """Fill the 3×6 maps B_i, B_j, T_i, T_j of one link."""
    for p in range(3):
        for q in range(3):
            m = n[p] * n[q] * (1.0 - beta) + (beta if p == q else 0.0)
            Bi[p, q] = -m
            Bj[p, q] = m
            e = 1.0 if p == q else 0.0
            Ti[p, q] = -e
            Tj[p, q] = e
    _skew_into(Bi, 1.0, r_i)
    _skew_into(Bj, -1.0, r_j)
    _skew_into(Ti, 1.0, t_i)
    _skew_into(Tj, -1.0, t_j)


@numba.njit(cache=True, inline="always")
def _skew_into(S, sign, r):  # pragma: no cover - compiled
    """Columns 3..5 of S = sign·[r]×, [r]× = [[0, −r₂, r₁], [r₂, 0, −r₀], [−r₁, r₀, 0]]."""
    S[0, 3] = 0.0
    S[0, 4] = -sign * r[2]
    S[0, 5] = sign * r[1]
    S[1, 3] = sign * r[2]
    S[1, 4] = 0.0
    S[1, 5] = -sign * r[0]
    S[2, 3] = -sign * r[1]
    S[2, 4] = sign * r[0]
    S[2, 5] = 0.0


@njit(parallel=True, cache=True)
def compiled_blocks(
    normal, factor, r_i, r_j, t_i, t_j, beta, kn, ks, kij, kji, kii, kjj
):  # pragma: no cover - compiled
    """Write the four 6×6 blocks of every link into ``kij``, ``kji``, ``kii``, ``kjj`` (m, 6, 6)."""
    for ell in numba.prange(normal.shape[0]):
        n = normal[ell]
        a = factor[ell]
        W = np.empty((3, 3))
        for p in range(3):
            for q in range(3):
                W[p, q] = a * ((kn - ks) * n[p] * n[q] + (ks if p == q else 0.0))
        Bi = np.empty((3, 6))
        Bj = np.empty((3, 6))
        Ti = np.empty((3, 6))
        Tj = np.empty((3, 6))
        _maps(n, r_i[ell], r_j[ell], t_i[ell], t_j[ell], beta[ell], Bi, Bj, Ti, Tj)
        WBi = np.zeros((3, 6))
        WBj = np.zeros((3, 6))
        for p in range(3):
            for q in range(6):
                for k in range(3):
                    WBi[p, q] += W[p, k] * Bi[k, q]
                    WBj[p, q] += W[p, k] * Bj[k, q]
        for p in range(6):
            for q in range(6):
                sij = 0.0
                sji = 0.0
                sii = 0.0
                sjj = 0.0
                for k in range(3):
                    sij += Ti[k, p] * WBj[k, q]
                    sji += Tj[k, p] * WBi[k, q]
                    sii += Ti[k, p] * WBi[k, q]
                    sjj += Tj[k, p] * WBj[k, q]
                kij[ell, p, q] = sij
                kji[ell, p, q] = sji
                kii[ell, p, q] = sii
                kjj[ell, p, q] = sjj
