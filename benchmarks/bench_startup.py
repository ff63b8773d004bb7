"""Start-up benchmark of the CLI (issue 16.4): wall time of whole commands, median of 5.

    python benchmarks/bench_startup.py [--runs 5] [--ref GITREV ...]

Times, each in a fresh process through the console entry point: ``python -c pass`` (the
interpreter alone: the baseline of the ratio column), ``micromacro --version``,
``micromacro --help``, ``micromacro homogenize --help`` and ``micromacro homogenize`` of
the 1 000-particle packing ``benchmarks/.cache/pack_n1000_s1.txt`` (made by ``micromacro
pack --n 1000 --seed 1`` if missing) at R_int/R = 1.6, k_S/k_N = 0.2. Targets: --version
< 0.3 s, the homogenize run ≤ 0.5 s (issue 27.2; 1.5 s in issue 16.4). ``--ref GITREV`` (repeatable) also times the source of
that revision (``git archive`` into a temporary folder, first on PYTHONPATH) in the same
run, interleaved with the working tree ("now"), and adds the ratio ref / now.

Every tree is byte-compiled first (``compileall``): with ``PYTHONDONTWRITEBYTECODE`` set, as
on the development machine, a tree without ``__pycache__`` (a fresh ``--ref``, a module
edited since its last compile) would otherwise compile its sources in every run, 30 ms and
more, and the ratios would favour the tree compiled last.

Wall times depend on the load of the machine (and, for the solve, on BLAS threads fighting
other jobs for the cores): the load average and OMP_NUM_THREADS are printed with the table.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKING = ROOT / "benchmarks" / ".cache" / "pack_n1000_s1.txt"
HOMOGENIZE = ["homogenize", str(PACKING), "--rint-ratio", "1.6", "--ks-kn", "0.2"]
CASES = {
    "python -c pass": None,
    "micromacro --version": ["--version"],
    "micromacro --help": ["--help"],
    "micromacro homogenize --help": ["homogenize", "--help"],
    "micromacro homogenize (N = 1000, 1.6, 0.2)": HOMOGENIZE,
}


def entry_point() -> list[str]:
    """The ``micromacro`` console script beside this interpreter (else ``python -m``)."""
    script = Path(sys.executable).with_name("micromacro")
    return [str(script)] if script.exists() else [sys.executable, "-m", "micromacro"]


def wall(argv: list[str], env: dict) -> float:
    """Wall time of one run of ``argv`` (output discarded; a failure is an error)."""
    t0 = time.perf_counter()
    subprocess.run(argv, env=env, check=True, stdout=subprocess.DEVNULL, cwd=ROOT)
    return time.perf_counter() - t0


def source_tree(rev: str, into: Path) -> Path:
    """``src/`` of git revision ``rev``, extracted under ``into``."""
    into.mkdir(parents=True)
    archive = into / "src.tar"
    subprocess.run(["git", "archive", "-o", str(archive), rev, "src"], cwd=ROOT, check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(into, filter="data")
    return into / "src"


def byte_compile(src: Path) -> None:
    """Write ``__pycache__`` for every module under ``src`` (regardless of
    ``PYTHONDONTWRITEBYTECODE``), so that no timed run compiles a source file."""
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(src)], check=True)


def measure(trees: dict[str, dict], runs: int) -> dict[tuple[str, str], float]:
    """Median wall time per (case, tree); the trees' runs interleaved."""
    times: dict[tuple[str, str], list[float]] = {}
    for case, args in CASES.items():
        for _ in range(runs):
            for tree, env in trees.items():
                argv = [sys.executable, "-c", "pass"] if args is None else entry_point() + args
                times.setdefault((case, tree), []).append(wall(argv, env))
    return {key: statistics.median(v) for key, v in times.items()}


def print_table(med: dict[tuple[str, str], float], trees: list[str], runs: int) -> None:
    """One row per command: seconds per tree, now / python, and each ref / now."""
    now, refs = trees[0], trees[1:]
    base = med[("python -c pass", now)]
    width = max(len(c) for c in CASES)
    threads = os.environ.get("OMP_NUM_THREADS", "unset")
    print(
        f"wall time [s], median of {runs}; load average {os.getloadavg()[0]:.2f}, "
        f"OMP_NUM_THREADS {threads}"
    )
    head = "".join(f"{t:>12s}" for t in trees) + f"{'now/python':>12s}"
    head += "".join(f"{r[:7] + '/now':>12s}" for r in refs)
    print(f"{'command':<{width}s}{head}")
    for case in CASES:
        row = "".join(f"{med[(case, t)]:12.3f}" for t in trees)
        row += f"{med[(case, now)] / base:12.1f}"
        row += "".join(f"{med[(case, r)] / med[(case, now)]:12.2f}" for r in refs)
        print(f"{case:<{width}s}{row}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5, help="runs per command (default 5)")
    ap.add_argument(
        "--ref", action="append", default=[], metavar="GITREV", help="also time this revision"
    )
    args = ap.parse_args()
    env = dict(os.environ)
    if not PACKING.exists():
        PACKING.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run(
            entry_point() + ["pack", "--n", "1000", "--seed", "1", "-o", str(PACKING), "--quiet"],
            check=True,
            cwd=ROOT,
        )
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"now": env}
        byte_compile(ROOT / "src")
        for k, rev in enumerate(args.ref):
            src = source_tree(rev, Path(tmp) / str(k))
            byte_compile(src)
            path = os.pathsep.join(filter(None, [str(src), env.get("PYTHONPATH")]))
            trees[rev] = {**env, "PYTHONPATH": path}
        print_table(measure(trees, args.runs), list(trees), args.runs)


if __name__ == "__main__":
    main()
