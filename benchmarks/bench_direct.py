"""Sparse direct libraries from the package index against the ``"sa"`` backend (issue 27.2).

Each library factorises the matrix the ``direct`` backend factorises, the scaled,
shifted K_uu (``As`` of :func:`micromacro.core.solver._scale`, A + δI, positive
definite), and its factorisation is the preconditioner of :func:`~.solver.condense`'s
CG (which then stops after one or two iterations). It is registered for the run in
:data:`~micromacro.core.solver.PRECONDITIONERS` under its own name, so each library
runs the whole ``homogenize(net, 1, 0.2, solver=NAME)``: the same call as the ``"sa"``
backend it is compared with, interleaved with it within every repetition. Columns:

* order s, factor s: the symbolic (fill-reducing ordering, analysis) and numeric
  phases, where the library has them apart, else all in ``factor``; the conversion from
  SciPy's BSR to the library's format is in ``order`` (or ``factor``);
* solve s: all applications of the factors during CG (six right-hand sides at once
  where the library takes a block, else one after another);
* total s: the whole warm ``homogenize`` call (median of ``--repeat``), and its ratio to
  ``"sa"``'s total in the same run;
* fill: nnz of the factor(s) where the library reports it (L for a Cholesky or LDLᵀ,
  L + U for an LU);
* dD: ‖D − D_sa‖/‖D_sa‖ (Frobenius) against ``homogenize(..., solver="sa")``.

A library that is not installed is skipped with a note; one whose call on a
(size, R_int/R) took longer than :data:`CAP` s is not run on larger N at that R_int/R;
above R_int/R = :data:`DIRECT_RINT_MAX` only ``sa`` runs unless ``--all`` is given.

    python benchmarks/bench_direct.py                      # N = 100 ... 10⁴ (long)
    python benchmarks/bench_direct.py --n 1000 --rint 1.6 --libs cvxopt,sa
    python benchmarks/bench_direct.py --threads 2          # MKL/OpenBLAS/Numba threads

Install the candidates into a venv of their own (wheels only), e.g.
``pip install -e . cvxopt kvxopt cholespy sksparse-minimal qdldl pyklu pypardiso
py-mkl-pardiso``. Packings: ``micromacro pack --n N --seed 1`` (bench_small.py's cache).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

#: a library call (homogenize) above this many seconds stops the library at that R_int/R
CAP = 60.0
#: the libraries run at larger R_int/R only with ``--all``: at N = 3000, R_int/R = 5
#: cvxopt's CHOLMOD had not finished one call after 6 min (the cap above acts
#: only after a call has ended)
DIRECT_RINT_MAX = 3.0
SIZES = (100, 200, 300, 1000, 3000, 10000)
RATIOS = (1.05, 1.6, 5.0)

#: statistics of the last factorisation of each library (filled by the factories)
STATS: dict[str, dict[str, float]] = {}


def _timed_solve(name: str, solve: Callable[[np.ndarray], np.ndarray]) -> Callable:
    def apply(b: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        x = solve(np.asarray(b, dtype=np.float64))
        STATS[name]["solve"] += time.perf_counter() - t0
        return x.reshape(b.shape)

    return apply


# --- the libraries: factor(csr of A + δI, full symmetric) -> (solve, order s, factor s,
# fill: an int, None, or a function called after the row's timed calls)


def _superlu(A):
    import scipy.sparse.linalg as spla

    t0 = time.perf_counter()
    csc = A.tocsc()
    lu = spla.splu(
        csc, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
    )
    t1 = time.perf_counter()
    return lu.solve, None, t1 - t0, lu.L.nnz + lu.U.nnz


def _cholmod(modname: str):
    def factor(A):
        import scipy.sparse as sp

        mod = importlib.import_module(modname)
        ch = importlib.import_module(modname + ".cholmod")
        t0 = time.perf_counter()
        c = sp.tril(A, format="coo")
        M = mod.spmatrix(
            mod.matrix(c.data),
            mod.matrix(c.row.astype(np.int64)),
            mod.matrix(c.col.astype(np.int64)),
            size=A.shape,
        )
        F = ch.symbolic(M)  # lower triangle ('L'), CHOLMOD's default ordering
        t1 = time.perf_counter()
        ch.numeric(M, F)
        t2 = time.perf_counter()

        def solve(b):
            B = mod.matrix(np.asfortranarray(b.reshape(b.shape[0], -1)))
            ch.solve(F, B)
            return np.array(B)

        return solve, t1 - t0, t2 - t1, lambda: len(ch.getfactor(F).V)  # F turns symbolic

    return factor


def _cholespy(A):
    import cholespy

    t0 = time.perf_counter()
    c = A.tocsc()
    s = cholespy.CholeskySolverD(
        A.shape[0],
        c.indptr.astype(np.int32),
        c.indices.astype(np.int32),
        c.data,
        cholespy.MatrixType.CSC,
    )
    t1 = time.perf_counter()

    def solve(b):
        b = np.ascontiguousarray(b)
        x = np.zeros_like(b)
        s.solve(b, x)
        return x

    return solve, None, t1 - t0, None


def _sksparse_minimal(A):
    from sksparse_minimal import SparseCholesky

    t0 = time.perf_counter()
    F = SparseCholesky(A.tocsc())
    t1 = time.perf_counter()
    return F.solve_A, None, t1 - t0, None


def _qdldl(A):
    import qdldl

    t0 = time.perf_counter()
    s = qdldl.Solver(A.tocsc())
    t1 = time.perf_counter()

    def solve(b):
        b2 = b.reshape(b.shape[0], -1)
        return np.column_stack(
            [s.solve(np.ascontiguousarray(b2[:, j])) for j in range(b2.shape[1])]
        )

    return solve, None, t1 - t0, lambda: s.factors()[0].nnz


def _klu(A):
    import PyKLU

    t0 = time.perf_counter()
    k = PyKLU.Klu(A.tocsc())
    t1 = time.perf_counter()
    return k.solve, None, t1 - t0, None


_SOLVERS: dict[str, Any] = {}


def _pypardiso(A):
    import pypardiso
    import scipy.sparse as sp

    if "pypardiso" not in _SOLVERS:
        # one instance per process: its constructor looks for libmkl_rt with
        # ctypes.util.find_library (which runs ldconfig), ~0.25 s every time
        _SOLVERS["pypardiso"] = pypardiso.PyPardisoSolver(mtype=2)  # real SPD; METIS
    ps = _SOLVERS["pypardiso"]
    ps.free_memory(everything=True)
    ps.set_iparm(18, -1)  # report nnz(L) (an output: positive after the last call)
    t0 = time.perf_counter()
    U = sp.triu(A, format="csr")
    U.sort_indices()
    ps._check_A(U)
    ps.set_phase(11)
    ps._call_pardiso(U, np.zeros((A.shape[0], 1)))
    t1 = time.perf_counter()
    ps.set_phase(22)
    ps._call_pardiso(U, np.zeros((A.shape[0], 1)))
    t2 = time.perf_counter()
    fill = int(ps.get_iparm(18))

    def solve(b):
        ps.set_phase(33)
        return ps._call_pardiso(U, np.asfortranarray(b.reshape(b.shape[0], -1)))

    return solve, t1 - t0, t2 - t1, fill


def _mkl_pardiso(A):
    import pymklpardiso as pm
    import scipy.sparse as sp

    t0 = time.perf_counter()
    U = sp.triu(A, format="csr")
    U.sort_indices()
    # iparm[1] = 2: METIS (MKL's default; this wrapper's own is 0, minimum degree);
    # iparm[17] = -1: report nnz of the factors
    s = pm.PardisoSolver(U, pm.MTYPE_REAL_SYM_POSDEF, iparms={1: 2, 17: -1})
    t1 = time.perf_counter()
    fill = int(s.get_iparm()[17])

    def solve(b):
        return s.solve(np.ascontiguousarray(b.reshape(b.shape[0], -1)))

    return solve, None, t1 - t0, fill


#: name -> (module that must be importable, factor function, what it is)
LIBRARIES: dict[str, tuple[str | None, Callable | None, str]] = {
    "sa": (None, None, "micromacro's smoothed-aggregation CG (the reference)"),
    "superlu": ("scipy", _superlu, "SciPy SuperLU (the direct backend)"),
    "cvxopt": ("cvxopt", _cholmod("cvxopt"), "CHOLMOD in cvxopt.cholmod"),
    "kvxopt": ("kvxopt", _cholmod("kvxopt"), "CHOLMOD in kvxopt.cholmod"),
    "cholespy": ("cholespy", _cholespy, "CHOLMOD in cholespy"),
    "sksparse-min": ("sksparse_minimal", _sksparse_minimal, "CHOLMOD in sksparse-minimal"),
    "qdldl": ("qdldl", _qdldl, "QDLDL (LDLᵀ, AMD)"),
    "klu": ("PyKLU", _klu, "SuiteSparse KLU (LU) in PyKLU"),
    "pypardiso": ("pypardiso", _pypardiso, "MKL PARDISO in pypardiso"),
    "mkl-pardiso": ("pymklpardiso", _mkl_pardiso, "MKL PARDISO in py-mkl-pardiso"),
}


def register(name: str) -> None:
    """Put library ``name`` into PRECONDITIONERS for this process."""
    import scipy.sparse.linalg as spla

    from micromacro.core.solver import PRECONDITIONERS

    factor = LIBRARIES[name][1]

    def factory(As: Any, **_: Any) -> spla.LinearOperator:
        solve, order, fact, fill = factor(As.tocsr())
        STATS[name] = {"order": order, "factor": fact, "fill": fill, "solve": 0.0}
        apply = _timed_solve(name, solve)
        return spla.LinearOperator(As.shape, matvec=apply, matmat=apply, dtype=np.float64)

    PRECONDITIONERS[name] = factory


def available(names: list[str]) -> list[str]:
    def installed(n: str) -> bool:
        mod = LIBRARIES[n][0]
        return mod is not None and importlib.util.find_spec(mod) is not None

    if (
        installed("cholespy")
        and installed("sksparse-min")
        and {"cholespy", "sksparse-min"} <= set(names)
    ):
        # both extension modules are nanobind's ``_cholespy_core``: the second one imported
        # in a process finds the first's classes
        names = [n for n in names if n != "sksparse-min"]
        print("# sksparse-min: not with cholespy in one process; run --libs sa,sksparse-min")
    out = []
    for n in names:
        mod = LIBRARIES[n][0]
        if mod is None or importlib.util.find_spec(mod) is not None:
            if mod is not None:
                register(n)
            out.append(n)
        else:
            print(f"# {n}: not installed (module {mod!r} not found), skipped", flush=True)
    return out


def call(net, name: str, threads: int) -> tuple[float, np.ndarray, dict, list]:
    import micromacro as mm

    t0 = time.perf_counter()
    res = mm.homogenize(net, 1.0, 0.2, solver=name, threads=threads if name == "sa" else None)
    dt = time.perf_counter() - t0
    its = res.solver.get("iterations", [])
    return dt, np.asarray(res.D), dict(STATS.get(name, {})), its


def row(n: int, rint: float, names: list[str], repeat: int, threads: int) -> list[dict]:
    from bench_small import packing

    import micromacro as mm

    p = mm.read_packing(packing(n))
    try:
        net = mm.links(p, rint)
    except Exception as exc:  # noqa: BLE001 - the cell does not allow this R_int/R
        print(f"{n:>6} {rint:>5}  skipped: {str(exc).splitlines()[0][:60]}", flush=True)
        return []
    runs: dict[str, list] = {b: [] for b in names}
    for b in names:  # cold: imports, Numba, first factorisation
        runs[b].append(call(net, b, threads))
    for _ in range(repeat):
        for b in names:
            if runs[b][0][0] <= CAP:
                runs[b].append(call(net, b, threads))
    for b in names:  # the fill, where it costs time, outside the timed calls
        if callable(STATS.get(b, {}).get("fill")):
            fill = STATS[b]["fill"]()
            for r in runs[b]:
                r[2]["fill"] = fill
    out = []
    D_sa = runs["sa"][-1][1] if "sa" in runs else None
    warm = {b: (runs[b][1:] or runs[b]) for b in names}
    t_sa = statistics.median(r[0] for r in warm["sa"]) if "sa" in warm else None
    for b in names:
        rs = warm[b]
        k = min(range(len(rs)), key=lambda i: abs(rs[i][0] - statistics.median(r[0] for r in rs)))
        tot, D, st, its = rs[k]
        out.append(
            {
                "n": n,
                "rint": rint,
                "lib": b,
                "total": statistics.median(r[0] for r in rs),
                "max": max(r[0] for r in runs[b]),
                "order": st.get("order"),
                "factor": st.get("factor"),
                "solve": st.get("solve"),
                "fill": st.get("fill"),
                "ratio": statistics.median(r[0] for r in rs) / t_sa if t_sa else None,
                "dD": float(np.linalg.norm(D - D_sa) / np.linalg.norm(D_sa))
                if D_sa is not None
                else None,
                "its": max(its) if its else None,
                "blocks": 2 * len(net.i) / n + 1,
                "load": open("/proc/loadavg").read().split()[0],
            }
        )
    return out


def fmt(x, spec: str) -> str:
    """``x`` formatted by ``spec``, or a dash as wide as the spec's width."""
    if x is None:
        width = "".join(c for c in spec.split(".")[0] if c.isdigit())
        return "–".rjust(int(width) if width else 1)
    return format(x, spec)


def print_row(r: dict) -> None:
    print(
        f"{r['n']:>6} {r['rint']:>5} {r['lib']:>12} {fmt(r['order'], '8.3f')} "
        f"{fmt(r['factor'], '8.3f')} {fmt(r['solve'], '8.3f')} {r['total']:8.3f} "
        f"{fmt(r['ratio'], '7.2f')} {fmt(r['fill'], '>11,')} {fmt(r['dD'], '8.1e')} "
        f"{fmt(r['its'], '>3')} {r['load']:>5}",
        flush=True,
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="*", default=list(SIZES))
    ap.add_argument("--rint", type=float, nargs="*", default=list(RATIOS))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--libs", default=",".join(LIBRARIES), help="comma-separated subset")
    ap.add_argument("--threads", type=int, default=1, help="MKL, OpenBLAS, OpenMP, sa threads")
    ap.add_argument(
        "--all", action="store_true", help=f"libraries above R_int/R = {DIRECT_RINT_MAX} too"
    )
    args = ap.parse_args(argv)
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = str(args.threads)  # before any library loads its runtime
    names = available(args.libs.split(","))
    if "sa" not in names:
        names.insert(0, "sa")
    print(
        f"homogenize(net, 1, 0.2, solver=LIB), warm, median of {args.repeat}; "
        f"{args.threads} thread(s); ratio = total / sa's total in the same run"
    )
    print(
        f"{'N':>6} {'Rint':>5} {'library':>12} {'order s':>8} {'factor s':>8} "
        f"{'solve s':>8} {'total s':>8} {'/ sa':>7} {'fill':>11} {'dD':>8} {'its':>3} {'load':>5}"
    )
    stopped: set[tuple[str, float]] = set()
    for n in args.n:
        for rint in args.rint:
            libs = [
                b
                for b in names
                if (b, rint) not in stopped and (b == "sa" or rint <= DIRECT_RINT_MAX or args.all)
            ]
            for r in row(n, rint, libs, args.repeat, args.threads):
                print_row(r)
                if r["max"] > CAP and r["lib"] != "sa":
                    stopped.add((r["lib"], rint))
    return 0


if __name__ == "__main__":
    sys.exit(main())
