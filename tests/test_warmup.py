"""The kernels' warm-up (issue 27.3): compile once per machine, before the workers start."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from micromacro import warmup

SRC = Path(warmup.__file__).resolve().parent


@pytest.fixture(name="cache_home")
def cache_home_fixture(tmp_path, monkeypatch):
    """A stamp folder of this test's own (no stamp yet); Numba left on."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.delenv("NUMBA_DISABLE_JIT", raising=False)
    return tmp_path


def test_kernel_modules_are_every_module_with_cached_kernels():
    cached = {
        p.relative_to(SRC).as_posix()
        for p in SRC.rglob("*.py")
        if re.search(r"jit\([^)]*cache\s*=\s*True", p.read_text())
    }
    assert cached == set(warmup.KERNEL_MODULES)


def test_a_cold_machine_compiles_once_and_says_so(cache_home):
    calls, notes = [], []
    assert not warmup.is_warm()
    seconds = warmup.warm_kernels(notes.append, run=lambda: calls.append(1))
    assert seconds is not None and calls == [1] and warmup.is_warm()
    assert notes[0].startswith("compiling kernels, once per machine, ~")
    assert notes[1].startswith("kernels compiled in")
    assert list((cache_home / "micromacro").glob("kernels-*.json"))
    assert warmup.warm_kernels(notes.append, run=lambda: calls.append(2)) is None
    assert calls == [1] and len(notes) == 2  # a warm machine: nothing run, nothing said


def test_the_key_follows_numbas_cache_location(cache_home, monkeypatch):
    warmup.warm_kernels(run=lambda: None)
    key = warmup.cache_key()
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(cache_home / "elsewhere"))
    assert warmup.cache_key() != key and not warmup.is_warm()


def test_without_numba_jit_there_is_nothing_to_compile(cache_home, monkeypatch):
    monkeypatch.setenv("NUMBA_DISABLE_JIT", "1")
    assert warmup.is_warm()
    assert warmup.warm_kernels(run=lambda: pytest.fail("ran")) is None


def test_a_failed_workload_is_an_error_and_leaves_no_stamp(cache_home):
    def fail() -> None:
        raise RuntimeError("compiling the kernels failed (pack: boom)")

    with pytest.raises(RuntimeError, match="boom"):
        warmup.warm_kernels(run=fail)
    assert not warmup.is_warm()


def test_the_lattice_is_a_valid_cutoff_network():
    from micromacro import homogenize, links

    packing = warmup._lattice(3, seed=3)
    net = links(packing, rint_ratio=1.6)
    assert packing.n == 108
    assert homogenize(net, 1.0, 0.2).E_mean > 0


def test_usage(capsys):
    assert warmup.main(["--bogus"]) == 2
    assert "usage" in capsys.readouterr().err


def test_a_study_warms_up_before_its_tasks(cache_home, monkeypatch, tmp_path, capsys):
    from micromacro.studies import parse_study, run_study

    ran = []
    monkeypatch.setattr(warmup, "_run_workloads", lambda: ran.append(1))
    spec = parse_study(
        '[[sweep]]\nname = "s"\nN = [30]\nseeds = 1\nrint_ratio = [1.3]\nks_kn = [1]\n'
    )
    run_study(spec, tmp_path / "a", scheduler="synchronous")
    assert ran == [1] and "compiling kernels, once per machine" in capsys.readouterr().err
    run_study(spec, tmp_path / "b", scheduler="synchronous", quiet=True)
    assert ran == [1]


@pytest.mark.slow
def test_the_workloads_run_in_their_processes(cache_home):
    """The real thing (fast where Numba's cache is warm, ~45 s on a new machine)."""
    assert warmup.warm_kernels() is not None and warmup.is_warm()


def test_an_unwritable_stamp_folder_is_not_an_error(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))  # a file: no folder can be made in it
    monkeypatch.delenv("NUMBA_DISABLE_JIT", raising=False)
    assert warmup.warm_kernels(run=lambda: None) is not None
    assert not warmup.is_warm()


_SIGNATURES = """
import importlib, json, sys
from micromacro import warmup
{run}
out = {{}}
for rel in warmup.KERNEL_MODULES:
    mod = importlib.import_module("micromacro." + rel[:-3].replace("/", "."))
    for name, obj in vars(mod).items():
        obj = getattr(obj, "dispatcher", obj)  # micromacro._jit.njit wraps the dispatcher
        if hasattr(obj, "signatures") and hasattr(obj, "py_func"):
            out[rel + ":" + name] = sorted(map(str, obj.signatures))
print(json.dumps(out))
"""


def _signatures(run: str) -> dict[str, list[str]]:
    """The Numba signatures a fresh process has compiled or loaded after ``run``."""
    import json
    import subprocess
    import sys

    env = os.environ | warmup._ENV
    code = _SIGNATURES.format(run=run)
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.splitlines()[-1])


@pytest.mark.slow
def test_the_workloads_cover_a_force_based_homogenize():
    """A yade-cpm and a paper homogenize of 864 spheres (the ``sa`` backend) call no kernel
    signature the warm-up's workloads did not (a first YADE-rule run compiled four more,
    9.7 s)."""
    used = _signatures(
        "import micromacro as mm\n"
        "p = warmup._lattice(6, seed=1)\n"
        "for rule in ('yade-cpm', 'yade-cohfrict', 'paper'):\n"
        "    mm.homogenize(mm.links(p, rint_ratio=1.6, link_rule=rule), 1.0, 0.2)\n"
    )
    warm = _signatures("for f in warmup.WORKLOADS.values():\n    f()\n")
    missing = {k: sorted(set(v) - set(warm.get(k, []))) for k, v in used.items()}
    assert not {k: v for k, v in missing.items() if v}
    assert used["core/solver/kernels.py:gram_schmidt"]  # the force-based path was taken
