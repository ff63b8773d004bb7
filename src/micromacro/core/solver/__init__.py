"""Static condensation of the periodic cell onto the macroscopic strain DOFs (eq. 24).

    V·D_e = K_EE − K_Eu K_uu⁺ K_uE

K_uu is only positive semidefinite: rigid translation, rattlers (no links),
particles with one or two links, finite clusters, global mechanisms (e.g. the
checkerboard of counter-rotating particles in a simple cubic lattice) and, with
k_S = 0, every rotation are zero-energy modes. Because K is PSD, K_uu·v = 0 implies
K_Eu·v = 0, so K_uu X = K_uE is consistent and D_e is the same for every solution X.
How :func:`condense` computes it, the same for every backend:

1. One particle is supported (its three translations fixed, as in the paper); DOFs
   whose diagonal is zero (rattlers, rotations when k_S = 0) are pinned to zero.
   Pinned DOFs get an identity row and a zero right-hand side.
2. The system is scaled symmetrically by diag(K)^(-1/2).
3. A preconditioner P ≈ (K + δI)⁻¹ is built for the *shifted* matrix (δ = 1e-8 by
   default), which is positive definite whatever the remaining null space.
4. Conjugate gradients on the unshifted, consistent system, for the six strain
   components at once, preconditioned by P (:func:`~.cg.multi_pcg`). CG on a consistent
   PSD system converges to a solution; components in the null space do not change D_e.
   A component stops when its relative residual is below ``rtol`` and its estimated
   error of V·D_e (rᵀPr) below rtol² times the largest diagonal entry of V·D_e (floored
   at 16ε times the largest K_EE entry, the rounding of step 5).
5. D_e is evaluated variationally, V·D_e = K_EE − 2XᵀK_uE + XᵀK_uuX, whose error is
   second order in the solver residual.

Backends (``solver=``), one module each: ``"dense"`` (:mod:`.dense`, eigen-decomposition
pseudo-inverse, exact minimum-norm solution, small systems only), ``"direct"``
(:mod:`.direct`, sparse LU of the shifted matrix as P), ``"amg"`` (:mod:`.amg`, PyAMG
smoothed aggregation with rigid-body near-null space and block Gauss–Seidel as P, one
right-hand side after another), ``"sa"`` (:mod:`.sa`, smoothed aggregation with a
Chebyshev/block-Jacobi smoother on all six right-hand sides at once, threaded Numba
kernels :mod:`.kernels`, float32 hierarchy; the CG products run on the same threaded
kernel), ``"jacobi"`` (:mod:`.jacobi`, 6×6 block-Jacobi P) and ``"auto"``
(:func:`choose_solver`). New backends register a preconditioner factory in
:data:`PRECONDITIONERS`.
"""

from __future__ import annotations

import contextlib
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from micromacro.conventions import VOIGT
from micromacro.core.solver.amg import amg_preconditioner, rigid_modes
from micromacro.core.solver.cg import Unshifted, multi_pcg
from micromacro.core.solver.dense import dense_solve
from micromacro.core.solver.direct import direct_preconditioner
from micromacro.core.solver.jacobi import jacobi_preconditioner
from micromacro.core.solver.pinning import pinned_dofs
from micromacro.core.stiffness import StiffnessSystem
from micromacro.errors import InputError

__all__ = [
    "condense",
    "choose_solver",
    "CondensationInfo",
    "PRECONDITIONERS",
    "AUTO_DIRECT_MAX",
    "AUTO_JACOBI_BLOCKS",
    "AUTO_SA_MIN",
    "DENSE_MAX",
]

#: ``solver="auto"`` uses the direct backend up to this many particles (benchmarks/bench_small.py)
AUTO_DIRECT_MAX = 150
#: ``solver="auto"`` uses block-Jacobi CG above this many 6×6 blocks per matrix row, in
#: cells of fewer than :data:`AUTO_SA_MIN` particles
AUTO_JACOBI_BLOCKS = 50.0
#: ``solver="auto"`` uses the multigrid ``"sa"`` from this many particles: from 200 on it
#: is the fastest warm backend at every measured R_int/R, and in a fresh process its
#: Numba kernels load in less time than ``"amg"`` spends more on the solve
AUTO_SA_MIN = AUTO_DIRECT_MAX + 1
#: ``solver="dense"`` (eigen-decomposition of the dense 6N × 6N matrix, O(N³)) refuses cells
#: of more particles: 300 take 1–4 s, 1000 about a minute, 2000 over 100 s and 1.2 GB
DENSE_MAX = 1000


def sa_preconditioner(As: sp.bsr_matrix, **options: Any) -> Any:
    """:func:`.sa.sa_preconditioner`, imported on first use."""
    from micromacro.core.solver.sa import sa_preconditioner as factory

    return factory(As, **options)


#: a preconditioner factory: (A_shifted_bsr, near_null=..., cache=...) -> LinearOperator
Factory = Callable[..., Any]
#: backend name -> factory, whose LinearOperator ≈ (A + δI)⁻¹
PRECONDITIONERS: dict[str, Factory] = {}
PRECONDITIONERS.update(
    direct=direct_preconditioner,
    amg=amg_preconditioner,
    sa=sa_preconditioner,
    jacobi=jacobi_preconditioner,
)
#: backends whose CG products run on the threaded Numba BSR kernel
NUMBA_PRODUCT = {"sa"}


@dataclass
class CondensationInfo:
    """What the solve did: backend, iterations per strain component, residuals, times.

    Made by :func:`condense`; each parameter is kept as the attribute of the same name.

    Parameters
    ----------
    solver : str
        The backend that ran (``"auto"`` resolved).
    pinned_dofs : int
        DOFs pinned to zero: the supported particle's translations, rattlers, and the
        rotations when k_S = 0.
    threads : int, optional
        Numba threads of the solve (1 for the SciPy backends).
    iterations : list of int, optional
        CG iterations per strain component xx, yy, zz, yz, zx, xy (0 for ``dense``).
    residuals : list of float, optional
        Final relative residuals ‖rhs − A·Y‖/‖rhs‖ per strain component.
    timings : dict, optional
        Seconds of ``prepare``, ``setup`` (the preconditioner) and ``solve``.
    solution : (6N, 6) ndarray or None, optional
        X of K_uu X = K_uE (unscaled DOFs, pinned DOFs 0) when :func:`condense` was
        asked for it (``return_solution=True``), else None.

    Examples
    --------
    >>> import numpy as np
    >>> import micromacro as mm
    >>> from micromacro.core.assembly import assemble
    >>> from micromacro.core.solver import condense
    >>> grid = np.indices((3, 3, 3)).reshape(3, -1).T * 2.0
    >>> net = mm.links(mm.Packing(grid, cell=6.0, radius=1.0), rint_ratio=1.1)
    >>> D, info = condense(assemble(net, 1.0, 0.5), solver="jacobi")
    >>> info.solver, info.pinned_dofs, info.iterations
    ('jacobi', 3, [9, 9, 9, 10, 10, 10])
    """

    solver: str
    pinned_dofs: int
    threads: int = 1
    iterations: list = field(default_factory=list)
    residuals: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    solution: np.ndarray | None = None


def default_threads(n: int) -> int:
    """Threads of the ``"sa"`` backend by default: one per idle core for n ≥ 5000, else 1."""
    if n < 5000:
        return 1
    from micromacro import parallel

    cores, busy = parallel.idle_cores()
    return parallel.check_threads(max(1, round(cores - busy)))


def _numpy_kernels(solver: str, n: int) -> bool:
    """True when ``"sa"`` runs on the NumPy/SciPy kernels: inside
    :func:`~micromacro.core.kernel_set.numpy_kernels`, cells of fewer than
    :data:`.sa.NUMPY_BLOCKS` particles, on one thread whatever ``threads`` says."""
    if solver not in NUMBA_PRODUCT:
        return False
    from micromacro.core.kernel_set import use_numpy
    from micromacro.core.solver.sa import NUMPY_BLOCKS

    return use_numpy(n, NUMPY_BLOCKS)


@contextlib.contextmanager
def _threads_for(
    solver: str, threads: int | None, n: int, numpy_kernels: bool = False
) -> Iterator[int]:
    """Run the block on the backend's Numba threads; yields the count (1 for the SciPy
    backends, and for ``numpy_kernels``, which also limits BLAS to one thread: two BLAS
    threads made the coarse level's eigendecomposition up to 20× slower here)."""
    if numpy_kernels:
        from threadpoolctl import threadpool_limits

        if threads is not None:  # checked as on the compiled path (this loads Numba)
            from micromacro import parallel

            parallel.check_threads(threads)
        with threadpool_limits(limits=1):
            yield 1
        return
    if solver not in NUMBA_PRODUCT:
        yield 1
        return
    from micromacro import parallel

    count = default_threads(n) if threads is None else parallel.check_threads(threads)
    with parallel.numba_threads(count):
        yield count


def choose_solver(n: int, blocks_per_row: float) -> str:
    """The backend of ``solver="auto"``, chosen by measurement.

    ``benchmarks/bench_small.py`` up to N = 10⁴, ``benchmarks/bench_solver.py`` above.
    Direct (SuperLU) for tiny cells (``n`` ≤ :data:`AUTO_DIRECT_MAX`), the multigrid
    ``"sa"`` above (``blocks_per_row``, the 6×6 blocks per row of K_uu, is kept for
    :data:`AUTO_JACOBI_BLOCKS`, which no longer applies while ``AUTO_SA_MIN`` follows
    ``AUTO_DIRECT_MAX``). ``homogenize(net, 1, 0.2, solver=...)``, the second call on the
    network, one thread, median of 3, the 2-core machine under load (2–4), total s and
    in brackets the ratio to the row's fastest (issue 27.2; R_int/R = 5 needs N ≳ 1200):

    ====== ====== ============ ============ ============ ============ ============
    N      R/R    dense        direct       amg          sa           jacobi
    ====== ====== ============ ============ ============ ============ ============
    100    1.05   0.202 (5.0)  0.041 (1.0)  0.446 (11)   0.268 (6.6)  0.058 (1.4)
    100    1.6    0.166 (2.6)  0.066 (1.0)  0.426 (6.7)  0.207 (3.2)  0.064 (1.0)
    200    1.05   1.177 (13)   0.093 (1.0)  0.101 (1.1)  0.101 (1.1)  0.118 (1.3)
    200    1.6    1.399 (11)   0.218 (1.7)  0.219 (1.7)  0.130 (1.0)  0.163 (1.3)
    300    1.05   3.972 (38)   0.233 (2.2)  0.173 (1.6)  0.105 (1.0)  0.171 (1.6)
    300    1.6    1.201 (31)   0.180 (4.6)  0.062 (1.6)  0.039 (1.0)  0.071 (1.8)
    1000   1.05   –            0.990 (12)   0.163 (2.0)  0.083 (1.0)  0.267 (3.2)
    1000   1.6    –            4.542 (21)   0.479 (2.2)  0.220 (1.0)  0.644 (2.9)
    3000   1.05   –            27.53 (45)   2.256 (3.7)  0.612 (1.0)  3.897 (6.4)
    3000   1.6    –            87.27 (83)   2.328 (2.2)  1.057 (1.0)  2.842 (2.7)
    3000   5      –            –            18.41 (4.3)  4.279 (1.0)  13.98 (3.3)
    10000  1.05   –            –            4.842 (3.4)  1.428 (1.0)  10.99 (7.7)
    10000  1.6    –            –            3.746 (3.4)  1.093 (1.0)  7.754 (7.1)
    10000  5      –            –            –            46.25 (1.0)  65.47 (1.4)
    ====== ====== ============ ============ ============ ============ ============

    The 3000 and 10⁴ rows without ``direct`` / ``amg``: not timed (SuperLU's fill-in; at
    3000, 5 a cold SuperLU call had not finished after 8 min), 10⁴ at 5 one call each.

    Parameters
    ----------
    n : int
        Particles N.
    blocks_per_row : float
        6×6 blocks per block row of K_uu (links per particle + 1).

    Returns
    -------
    str
        ``"direct"`` or ``"sa"`` (``"jacobi"``, ``"amg"`` while :data:`AUTO_SA_MIN`
        leaves a gap above :data:`AUTO_DIRECT_MAX`).

    Examples
    --------
    >>> from micromacro.core.solver import choose_solver
    >>> choose_solver(100, 20.0), choose_solver(5000, 20.0)
    ('direct', 'sa')
    """
    if n <= AUTO_DIRECT_MAX:
        return "direct"
    if n >= AUTO_SA_MIN:
        return "sa"
    return "jacobi" if blocks_per_row > AUTO_JACOBI_BLOCKS else "amg"  # pragma: no cover


#: block rows per chunk of the in-place scaling (bounds its temporaries)
SCALE_CHUNK = 1 << 16
#: blocks from which the scaling runs as one threaded Numba pass (the same bits)
NUMBA_SCALE_MIN = 1 << 18


def _scaled_bsr(
    K: sp.bsr_matrix, s: np.ndarray, add_diag: np.ndarray, overwrite: bool = False
) -> sp.bsr_matrix:
    """diag(s)·K·diag(s) + diag(add_diag) for a BSR matrix with all diagonal blocks present.

    Chunks of block rows, so the temporaries stay small; ``overwrite=True`` scales K's
    own data array (K is then the scaled matrix), else a copy.
    """
    R, _ = K.blocksize
    nb = K.shape[0] // R
    indptr, indices = K.indptr, K.indices
    sb = s.reshape(nb, R)
    data = K.data if overwrite else np.empty_like(K.data)
    if K.data.shape[0] >= NUMBA_SCALE_MIN and K.blocksize == (6, 6):
        from micromacro.core.solver.kernels import scale_symmetric

        found = scale_symmetric(indptr, indices, K.data, s, add_diag, data)
        if found != nb:
            raise ValueError("every particle must have a diagonal block")
        return sp.bsr_matrix((data, indices, indptr), shape=K.shape)
    found = 0
    for r0 in range(0, nb, SCALE_CHUNK):
        r1 = min(nb, r0 + SCALE_CHUNK)
        p0, p1 = indptr[r0], indptr[r1]
        rows = np.repeat(np.arange(r0, r1), np.diff(indptr[r0 : r1 + 1]))
        block = np.multiply(K.data[p0:p1], sb[rows][:, :, None], out=data[p0:p1])
        block *= sb[indices[p0:p1]][:, None, :]
        on = np.flatnonzero(rows == indices[p0:p1])
        found += len(on)
        block[on[:, None], np.arange(R), np.arange(R)] += add_diag.reshape(nb, R)[rows[on]]
    if found != nb:
        raise ValueError("every particle must have a diagonal block")
    return sp.bsr_matrix((data, indices, indptr), shape=K.shape)


@dataclass
class _Scaled:
    """The pinned, scaled system of steps 1–2: As = S·K·S + δI (pinned rows: I), rhs = S·K_uE."""

    As: sp.bsr_matrix
    rhs: np.ndarray
    s: np.ndarray
    pinned: np.ndarray


def _scale(system: StiffnessSystem, fixed: int, shift: float, overwrite: bool = False) -> _Scaled:
    """Steps 1–2: support particle ``fixed``, pin zero-diagonal DOFs, scale by diag^(-1/2)
    (in K_uu's own memory with ``overwrite``)."""
    K = system.K_uu
    diag = K.diagonal()
    pinned = pinned_dofs(diag, fixed, system.volume)
    free = ~pinned
    s = 1.0 / np.sqrt(np.where(free, diag, 1.0))
    # one matrix in memory: the scaled, shifted A + δI; CG applies it as (A + δI) − δI
    As = _scaled_bsr(K, np.where(free, s, 0.0), np.where(pinned, 1.0, shift), overwrite)
    rhs = system.K_uE if overwrite else system.K_uE.copy()
    rhs *= s[:, None]
    rhs[pinned] = 0.0
    return _Scaled(As, rhs, s, pinned)


def _iterate(
    sc: _Scaled,
    solver: str,
    shift: float,
    rtol: float,
    maxiter: int,
    positions,
    cache: dict | None = None,
    K_EE: np.ndarray | None = None,
) -> tuple[np.ndarray, Unshifted, list, float]:
    """Steps 3–4: preconditioner of the backend, then block PCG. Returns Y, A, its, setup time."""
    if solver not in PRECONDITIONERS:
        raise InputError(
            f"unknown solver {solver!r}; choose from auto, dense, {', '.join(PRECONDITIONERS)}"
        )
    t0 = time.perf_counter()
    near_null = None
    if solver in ("amg", "sa"):
        near_null = rigid_modes(positions, sc.As.shape[0] // 6) / sc.s[:, None]
        near_null[sc.pinned] = 0.0
    compiled = not _numpy_kernels(solver, sc.As.shape[0] // 6)
    P = PRECONDITIONERS[solver](sc.As, near_null=near_null, cache=cache, compiled=compiled)
    As = sc.As
    if solver == "jacobi":
        # SciPy's CSR product with six vectors is ~1.8x faster than its BSR one (measured);
        # the block-Jacobi preconditioner no longer needs the BSR form
        As = As.tocsr()
    A = Unshifted(As, shift, threaded=solver in NUMBA_PRODUCT and compiled)
    t_setup = time.perf_counter() - t0
    energy = np.diagonal(K_EE).copy() if K_EE is not None else None
    Y, its, _ = multi_pcg(A, sc.rhs, P, rtol, maxiter, check=False, energy=energy)
    return Y, A, [int(k) for k in its], t_setup


def _warn_unconverged(residuals: list, rtol: float, maxiter: int) -> None:
    """Warn when a final relative residual ‖rhs − A·Y‖/‖rhs‖ is above 10·rtol."""
    bad = ", ".join(VOIGT[c] for c, r in enumerate(residuals) if not r <= 10 * rtol)
    if bad:
        warnings.warn(
            f"CG did not reach rtol {rtol:g} in {maxiter} iterations for strain component(s) "
            f"{bad}; D_e may be inaccurate",
            RuntimeWarning,
            stacklevel=3,
        )


def condense(
    system: StiffnessSystem,
    fixed: int = 0,
    *,
    solver: str = "auto",
    rtol: float = 1e-6,
    shift: float = 1e-8,
    maxiter: int = 2000,
    positions: np.ndarray | None = None,
    return_solution: bool = False,
    threads: int | None = None,
    cache: dict | None = None,
    overwrite: bool = False,
) -> tuple[np.ndarray, CondensationInfo]:
    """D_e = (K_EE − K_Eu K_uu⁺ K_uE)/V for a PSD K_uu (eq. 24; see the module docstring).

    Parameters
    ----------
    system : StiffnessSystem
        The assembled K (:func:`micromacro.core.assembly.assemble`).
    fixed : int, optional
        The supported particle (three translations set to zero; D_e does not depend on
        the choice); default 0.
    solver : {"auto", "dense", "direct", "amg", "sa", "jacobi"}, optional
        The backend (:data:`PRECONDITIONERS`; ``"auto"``: :func:`choose_solver`).
    rtol : float, optional
        Relative residual at which CG stops (default 1e-6).
    shift : float, optional
        δ of the shifted preconditioner P ≈ (K + δI)⁻¹ (default 1e-8).
    maxiter : int, optional
        CG iterations per strain component (default 2000).
    positions : (N, 3) ndarray, optional
        Particle centres, to improve the AMG near-null space.
    return_solution : bool, optional
        Keep the solution X of K_uu X = K_uE in ``info.solution`` (the particle DOFs
        under a strain E are u = −X·E; D_e and the other fields are the same either way).
    threads : int, optional
        Numba threads of the ``"sa"`` backend (default: one per idle core from
        N = 5000; the same D_e bit for bit on any count); the other backends, and
        ``"sa"`` on the NumPy kernels (:mod:`micromacro.core.kernel_set`), run on one.
    cache : dict, optional
        Kept between calls on matrices of one pattern (the ``"sa"`` backend keeps its
        aggregates and SpGEMM patterns there, :class:`~.sa.Pattern`).
    overwrite : bool, optional
        Scale ``system.K_uu`` in place instead of copying it (one matrix less in memory;
        the system must not be used again).

    Returns
    -------
    D : (6, 6) ndarray
        D_e, symmetric, Voigt order xx, yy, zz, yz, zx, xy (engineering shear).
    info : CondensationInfo
        Backend, iterations, residuals, times (and the solution if asked for).

    Raises
    ------
    InputError
        An unknown solver, a bad thread count, or ``"dense"`` on more than
        :data:`DENSE_MAX` particles.

    Warns
    -----
    RuntimeWarning
        CG did not reach ``rtol`` within ``maxiter`` for a strain component.

    Examples
    --------
    Simple cubic spheres with their six neighbours: E = k_N π/4, G = k_S π/8 (per unit
    k_N, R = 1) and no Poisson effect:

    >>> import numpy as np
    >>> import micromacro as mm
    >>> from micromacro.core.assembly import assemble
    >>> from micromacro.core.solver import condense
    >>> grid = np.indices((3, 3, 3)).reshape(3, -1).T * 2.0
    >>> net = mm.links(mm.Packing(grid, cell=6.0, radius=1.0), rint_ratio=1.1)
    >>> D, info = condense(assemble(net, 1.0, 0.5), solver="dense")
    >>> np.diag(D).round(4).tolist(), bool(abs(D[0, 1]) < 1e-12)
    ([0.7854, 0.7854, 0.7854, 0.1963, 0.1963, 0.1963], True)
    >>> condense(assemble(net, 1.0, 0.5), solver="cholesky")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    micromacro.errors.InputError: unknown solver 'cholesky'; choose from auto, dense, ...
    """
    t0 = time.perf_counter()
    n = system.n_particles
    if solver == "dense" and n > DENSE_MAX:
        gb = (6 * n + 6) ** 2 * 8 / 1e9
        raise InputError(
            f"solver 'dense' (a dense eigen-decomposition, O(N^3)) is for small cells of at most "
            f"{DENSE_MAX} particles; this one has {n} ({gb:.2g} GB per dense matrix): use "
            "'auto', 'direct' or 'sa'"
        )
    sc = _scale(system, fixed, shift, overwrite)
    info = CondensationInfo(solver=solver, pinned_dofs=int(sc.pinned.sum()))
    if solver == "auto":
        solver = choose_solver(n, system.K_uu.nnz / max(n, 1) / 36.0)
    info.solver = solver
    t1 = time.perf_counter()
    with _threads_for(solver, threads, n, _numpy_kernels(solver, n)) as info.threads:
        if solver == "dense":
            A = Unshifted(sc.As, shift)
            Y = dense_solve(sc.As - shift * sp.identity(sc.As.shape[0], format="csr"), sc.rhs)
            info.iterations = [0] * 6
        else:
            Y, A, info.iterations, info.timings["setup"] = _iterate(
                sc, solver, shift, rtol, maxiter, positions, cache, system.K_EE
            )
        t2 = time.perf_counter()
        D, info.residuals = _variational_D(system, sc, A, Y)
    if solver != "dense":
        _warn_unconverged(info.residuals, rtol, maxiter)
    info.timings.update(prepare=t1 - t0, solve=t2 - t1)
    if return_solution:
        info.solution = sc.s[:, None] * Y  # Y's pinned rows are zero (_variational_D)
    return D, info


def _variational_D(
    system: StiffnessSystem, sc: _Scaled, A: Unshifted, Y: np.ndarray
) -> tuple[np.ndarray, list]:
    """Step 5: V·D_e = K_EE − 2XᵀK_uE + XᵀK_uuX in scaled DOFs, and the relative residuals.

    X = diag(s)·Y with the pinned entries of Y zero, so XᵀK_uE = Yᵀ·rhs and
    XᵀK_uuX = Yᵀ A Y; one product A·Y serves the residuals too.
    """
    Y[sc.pinned] = 0.0
    AY = A @ Y
    bn = np.linalg.norm(sc.rhs, axis=0)
    res = np.linalg.norm(sc.rhs - AY, axis=0)
    residuals = [float(r / b) if b else 0.0 for r, b in zip(res, bn)]
    VD = system.K_EE - 2.0 * (Y.T @ sc.rhs) + Y.T @ AY
    return 0.5 * (VD + VD.T) / system.volume, residuals
