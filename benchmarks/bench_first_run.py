"""First-run benchmark of ``make run``'s study (issue 27.3): cold, warm and stored.

    python benchmarks/bench_first_run.py [--study examples/quick.toml] [--ref GITREV ...]

For each source tree (the working tree, "now", and each ``--ref``, extracted by ``git
archive`` into a temporary folder and put first on PYTHONPATH), in this order:

* ``warm-up``: ``python -m micromacro.warmup`` with an empty Numba cache
  (``NUMBA_CACHE_DIR`` and the stamp folder ``XDG_CACHE_HOME`` new; what ``make run``
  adds to the install; not for a tree without :mod:`micromacro.warmup`);
* ``cold study``: ``micromacro study`` into a new folder with an empty Numba cache (a
  fresh clone without the install's warm-up: the study compiles the kernels itself);
* ``warm study``: the same into another new folder, with the cache the cold run wrote;
* ``rerun``: the same command again into that folder (every point stored).

Each is timed as wall and CPU seconds (user + system of the command and its children:
the Dask workers), less sensitive to other jobs on the machine than the wall time.
Matplotlib keeps its own font cache (``MPLCONFIGDIR``). Takes ~10 min per tree on 2 cores.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_startup import ROOT, source_tree


def timed(argv: list[str], env: dict) -> tuple[float, float]:
    """(wall, CPU) seconds of one run of ``argv`` (output discarded; a failure is an error)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(
        argv, env=env, check=True, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def one_tree(name: str, env: dict, study: str, tmp: Path) -> list[tuple[str, float, float]]:
    """The four stages of one tree (the warm-up only where the tree has it)."""
    import matplotlib

    env = env | {"MPLCONFIGDIR": matplotlib.get_cachedir()}
    rows = []
    study_cmd = [sys.executable, "-m", "micromacro", "study", study, "-o"]
    src = Path(env.get("PYTHONPATH", str(ROOT / "src")).split(os.pathsep)[0])
    if (src / "micromacro" / "warmup.py").exists():
        cold = env | {"NUMBA_CACHE_DIR": str(tmp / "nc-w"), "XDG_CACHE_HOME": str(tmp / "xw")}
        rows.append(("warm-up", *timed([sys.executable, "-m", "micromacro.warmup"], cold)))
    cache = env | {"NUMBA_CACHE_DIR": str(tmp / "nc"), "XDG_CACHE_HOME": str(tmp / "x")}
    rows.append(("cold study", *timed(study_cmd + [str(tmp / "cold")], cache)))
    rows.append(("warm study", *timed(study_cmd + [str(tmp / "warm")], cache)))
    rows.append(("rerun (all stored)", *timed(study_cmd + [str(tmp / "warm")], cache)))
    return [(name, *r) for r in rows]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--study", default="examples/quick.toml", help="the study file")
    ap.add_argument("--ref", action="append", default=[], metavar="GITREV", help="also this")
    args = ap.parse_args()
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT / "src"), env.get("PYTHONPATH")]))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"now": env}
        for k, rev in enumerate(args.ref):
            src = source_tree(rev, Path(tmp) / f"ref{k}")
            trees[rev] = env | {"PYTHONPATH": os.pathsep.join([str(src), env["PYTHONPATH"]])}
        for k, (name, tree_env) in enumerate(trees.items()):
            print(f"{name}: load {os.getloadavg()[0]:.2f}", file=sys.stderr, flush=True)
            rows += one_tree(name, tree_env, args.study, Path(tmp) / f"run{k}")
    print(f"{'tree':<10s}{'stage':<20s}{'wall s':>9s}{'CPU s':>9s}")
    for name, stage, wall, cpu in rows:
        print(f"{name:<10s}{stage:<20s}{wall:9.1f}{cpu:9.1f}")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
