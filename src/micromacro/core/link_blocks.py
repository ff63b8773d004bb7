"""Per-link 6×6 blocks T_aᵀ W B_b of the vector-arm assembly.

For each link: W = a(k_S I + (k_N − k_S) nnᵀ), M_β = nnᵀ + β(I − nnᵀ),
B_i = [−M_β, [r_i]×], B_j = [M_β, −[r_j]×], T_i = [−I, [t_i]×], T_j = [I, −[t_j]×]
(:mod:`micromacro.core.laws`) and the four blocks K_ij = T_iᵀ W B_j, K_ji = T_jᵀ W B_i,
K_ii = T_iᵀ W B_i, K_jj = T_jᵀ W B_j.

Inside :func:`~micromacro.core.kernel_set.numpy_kernels`, chunks of fewer than
:data:`NUMPY_LINKS` links are computed with NumPy's batched products; otherwise by one
compiled loop (:mod:`micromacro.core.link_blocks_jit`,
written without temporaries of the links' size: NumPy's batched products of 3×6
matrices spent most of a large assembly in call overhead). A small cell therefore never
loads Numba there: importing and loading the compiled kernels costs more than a second
in a fresh process, the NumPy blocks of 10⁴ links a few milliseconds (issue 27.2). The
two agree to rounding (``tests/test_small_path.py``).
"""

from __future__ import annotations

import numpy as np

from micromacro.core.kernel_set import use_numpy
from micromacro.core.laws import LinkArms, vector_maps
from micromacro.core.stiffness import link_matrix

__all__ = ["vector_blocks", "NUMPY_LINKS"]

#: inside ``numpy_kernels()``, chunks of fewer links than this are computed with NumPy
NUMPY_LINKS = 20_000


def vector_blocks(
    normal: np.ndarray,
    factor: np.ndarray,
    r_i: np.ndarray,
    r_j: np.ndarray,
    t_i: np.ndarray,
    t_j: np.ndarray,
    beta: np.ndarray,
    kn: float,
    ks: float,
    kij: np.ndarray,
    kji: np.ndarray,
    kii: np.ndarray,
    kjj: np.ndarray,
) -> None:
    """Write the four 6×6 blocks of every link into ``kij``, ``kji``, ``kii``, ``kjj``.

    Parameters
    ----------
    normal : (m, 3) ndarray
        Unit normals n.
    factor : (m,) ndarray
        A/L per link.
    r_i, r_j, t_i, t_j : (m, 3) ndarray
        Contact and torque arms (:class:`~micromacro.core.laws.LinkArms`).
    beta : (m,) ndarray
        The translation weight β of M_β.
    kn, ks : float
        Link stiffnesses k_N, k_S (eq. 3–4).
    kij, kji, kii, kjj : (m, 6, 6) ndarray
        Outputs, C-contiguous float64, overwritten.
    """
    if not use_numpy(normal.shape[0], NUMPY_LINKS):
        from micromacro.core.link_blocks_jit import compiled_blocks

        args = (normal, factor, r_i, r_j, t_i, t_j, beta, kn, ks, kij, kji, kii, kjj)
        compiled_blocks(*args)
        return
    arms = LinkArms(r_i, r_j, t_i, t_j, beta, energy_based=False)
    Bi, Bj, Ti, Tj, _ = vector_maps(normal, arms)
    W = link_matrix(normal, factor, kn, ks)
    WBi, WBj = W @ Bi, W @ Bj
    TiT, TjT = np.swapaxes(Ti, 1, 2), np.swapaxes(Tj, 1, 2)
    np.matmul(TiT, WBj, out=kij)
    np.matmul(TjT, WBi, out=kji)
    np.matmul(TiT, WBi, out=kii)
    np.matmul(TjT, WBj, out=kjj)
