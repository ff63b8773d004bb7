"""Start-up: ``import micromacro`` and the CLI's parser load no heavy library (issue 16.4).

Each check runs a fresh interpreter and reads its ``sys.modules``: what a command
imports is deterministic, so these are exact tests, not timings. The timings are in
``benchmarks/bench_startup.py``.
"""

import importlib
import json
import subprocess
import sys

import pytest

import micromacro as mm

from .lattices import random_dense, simple_cubic

#: libraries that only the commands (or API calls) that use them may load
HEAVY = (
    "numba",
    "dask",
    "distributed",
    "pandas",
    "matplotlib",
    "vtk",
    "vtkmodules",
    "meshio",
    "pyamg",
)
#: also absent from the parser: `micromacro --version` in < 0.3 s leaves no room for NumPy
PARSER_FREE = (*HEAVY, "numpy", "scipy", "pydantic")

COMMANDS = (
    "homogenize",
    "pack",
    "quality",
    "study",
    "plot",
    "calibrate",
    "export-yade",
    "export-oofem",
    "export-lammps",
)


def loaded(code: str) -> dict:
    """Run ``code`` in a fresh interpreter; its JSON on stdout, plus the top-level modules."""
    script = (
        "import contextlib, io, json, sys\n"
        "out = {}\n"
        f"{code}\n"
        "out['modules'] = sorted({m.split('.')[0] for m in sys.modules})\n"
        "sys.__stdout__.write(json.dumps(out))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True, timeout=300
    )
    return json.loads(proc.stdout)


def cli(argv: list[str]) -> str:
    """Code that runs ``micromacro ARGV`` and records its exit status in ``out``."""
    return (
        "from micromacro.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n"
        f"        out['status'] = main({argv!r})\n"
        "    except SystemExit as exc:\n"
        "        out['status'] = exc.code\n"
    )


def test_import_micromacro_is_light():
    mods = loaded("import micromacro")["modules"]
    assert not set(PARSER_FREE) & set(mods)


@pytest.mark.parametrize("argv", [["--version"], ["--help"], *([c, "--help"] for c in COMMANDS)])
def test_parser_is_light(argv):
    res = loaded(cli(argv))
    assert res["status"] == 0
    assert not set(PARSER_FREE) & set(res["modules"])


def test_parser_lists_every_command():
    res = loaded(
        "from micromacro.cli import build_parser\n"
        "sub = build_parser()._subparsers._group_actions[0]\n"
        "out['commands'] = list(sub.choices)\n"
    )
    assert res["commands"] == list(COMMANDS)


def test_homogenize_loads_no_plotting_tables_or_vtk(tmp_path):
    path = tmp_path / "sc.txt"
    mm.write_packing(simple_cubic(3), path)
    res = loaded(cli(["homogenize", str(path), "--rint-ratio", "1.05", "--ks-kn", "0.2"]))
    assert res["status"] == 0
    assert "numpy" in res["modules"]  # the command did run
    assert not {"dask", "distributed", "pandas", "matplotlib", "vtk", "meshio"} & set(
        res["modules"]
    )


def test_homogenize_defers_numpy_f2py_and_testing(tmp_path):
    """SciPy's import touches numpy.f2py, numpy.testing, numpy.ma, ...; the CLI loads them on first use
    (65-85 ms of a 0.5 s command, issue 27.2), and they still work when used."""
    path = tmp_path / "sc.txt"
    mm.write_packing(simple_cubic(3), path)
    res = loaded(
        cli(["homogenize", str(path), "--rint-ratio", "1.05", "--ks-kn", "0.2"])
        + "out['run'] = sorted(m for m in sys.modules if m.startswith(('numpy.f2py.', "
        "'numpy.testing.', 'numpy.ma.', 'numpy.polynomial.')))\n"
        "import numpy as np\n"
        "np.testing.assert_allclose(1.0, 1.0)\n"
        "from numpy.f2py import run_main\n"
        "out['masked'] = int(np.ma.masked_array([1.0, 2.0], mask=[0, 1]).sum())\n"
        "out['used'] = sorted(m for m in sys.modules if m.startswith(('numpy.f2py.', "
        "'numpy.testing.', 'numpy.ma.')))\n"
    )
    assert res["status"] == 0
    assert "scipy" in res["modules"]  # the command did import SciPy
    assert res["run"] == []
    assert "numpy.f2py.crackfortran" in res["used"]
    assert "numpy.testing._private.utils" in res["used"]
    assert res["masked"] == 1 and "numpy.ma.core" in res["used"]


def test_a_command_builds_only_its_parser():
    res = loaded(
        "from micromacro.cli import build_parser\n"
        "sub = build_parser(['export-yade', 'x'])._subparsers._group_actions[0]\n"
        "out['commands'] = list(sub.choices)\n"
        "sub = build_parser(['export_yade'])._subparsers._group_actions[0]\n"
        "out['other'] = list(sub.choices)\n"
    )
    assert res["commands"] == ["export-yade"]
    assert res["other"] == list(COMMANDS)  # not a command: every choice in the error


def test_public_names_resolve_to_their_modules():
    assert set(mm.__all__) <= set(dir(mm))
    errors = {"InputError", "SingularNetworkError", "IllConditionedError"}
    assert set(mm._LAZY) | {"__version__"} | errors == set(mm.__all__)
    for name, module in mm._LAZY.items():
        obj = getattr(importlib.import_module(f"micromacro.{module}"), name)
        assert getattr(mm, name) is obj
    from micromacro import Homogenizer, Packing, homogenize, links, pack  # noqa: F401

    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        _ = mm.nonsense


def test_engines_names_resolve():
    import micromacro.engines as engines

    assert set(engines.__all__) == set(engines._LAZY)
    assert set(engines.__all__) <= set(dir(engines))
    for name, module in engines._LAZY.items():
        obj = getattr(importlib.import_module(f"micromacro.engines.{module}"), name)
        assert getattr(engines, name) is obj
    with pytest.raises(AttributeError):
        _ = engines.nonsense


def test_energy_based_homogenize_loads_no_force_based_solver(tmp_path):
    """The paper's rule never needs the GMRES of the force-based rules (issue 27.2)."""
    path = tmp_path / "sc.txt"
    mm.write_packing(simple_cubic(3), path)
    res = loaded(
        cli(["homogenize", str(path), "--rint-ratio", "1.05", "--ks-kn", "0.2"])
        + "out['full'] = sorted(m for m in sys.modules if m.startswith('micromacro'))\n"
    )
    assert res["status"] == 0
    assert "micromacro.core.link_systems" in res["full"]  # the solve did run
    assert "micromacro.core.solver.nonsymmetric" not in res["full"]
    assert "micromacro.core.solver.general" not in res["full"]


@pytest.mark.parametrize("n, backend", [(300, "kernels_numpy"), (100, "direct")])
def test_small_cell_homogenize_loads_no_numba_spatial_or_pyamg(tmp_path, n, backend):
    """A cell below the size thresholds runs on NumPy and SciPy's sparse module alone: the
    imports of Numba, its cached kernels, scipy.spatial and PyAMG took longer than the
    solve (issue 27.2). The loaded modules are what a fresh process imports: exact."""
    path = tmp_path / "p.txt"
    mm.write_packing(random_dense(n, seed=1), path)
    code = cli(["homogenize", str(path), "--rint-ratio", "1.6", "--ks-kn", "0.2"])
    res = loaded(code + "out['full'] = sorted(sys.modules)\n")
    assert res["status"] == 0
    assert f"micromacro.core.solver.{backend}" in res["full"]  # the solve ran
    heavy = {"numba", "pyamg", "llvmlite", "scipy.spatial"}
    if backend != "direct":  # SuperLU is scipy.sparse.linalg's (which loads scipy.linalg)
        heavy |= {"scipy.sparse.linalg", "scipy.linalg"}
    assert not heavy & set(res["full"])
