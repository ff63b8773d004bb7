"""The core is a layer: no module of micromacro.core imports io, cli, plotting or studies;
the figure modules share plotting/common.py without importing each other both ways.

Two checks that fail differently: a static scan of every ``import`` statement of
src/micromacro/core/** (function-level ones included, which an import-time check cannot
see) and, in a fresh interpreter, the modules that importing every core module loads.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import micromacro

CORE = Path(micromacro.__file__).parent / "core"
#: packages that sit on top of the core (the core must not import them)
ABOVE = ("micromacro.io", "micromacro.cli", "micromacro.plotting", "micromacro.studies")


def _module_name(path: Path) -> str:
    rel = path.relative_to(CORE.parent.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path) -> list[tuple[int, str]]:
    """Every module name an ``import``/``from … import`` in ``path`` names (relative ones
    resolved), with its line."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = _module_name(path).rsplit(".", 0 if path.name == "__init__.py" else 1)[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*up, base] if base else up)
            out.append((node.lineno, base))
            # ``from micromacro import io`` names the subpackage itself
            out += [(node.lineno, f"{base}.{a.name}") for a in node.names]
    return out


def _forbidden(name: str) -> bool:
    return any(name == p or name.startswith(p + ".") for p in ABOVE)


CORE_FILES = sorted(CORE.rglob("*.py"))


def test_the_scan_sees_the_core():
    names = {_module_name(p) for p in CORE_FILES}
    assert {"micromacro.core.packing", "micromacro.core.homogenization"} <= names
    assert "micromacro.core.solver" in names
    # and the scan itself finds an import of the layers above where there is one
    src = CORE.parent / "io" / "network_vtk.py"  # imports micromacro.io.vtk
    assert any(_forbidden(n) for _, n in _imports(src))


@pytest.mark.parametrize("path", CORE_FILES, ids=lambda p: str(p.relative_to(CORE)))
def test_core_module_imports_nothing_above_the_core(path):
    bad = [f"line {line}: {name}" for line, name in _imports(path) if _forbidden(name)]
    assert not bad, f"{path.relative_to(CORE.parent)} imports " + ", ".join(bad)


def test_importing_the_core_loads_nothing_above_it():
    mods = [_module_name(p) for p in CORE_FILES]
    code = (
        "import importlib, sys\n"
        f"for m in {mods!r}:\n"
        "    importlib.import_module(m)\n"
        f"bad = sorted(m for m in sys.modules if m.startswith({ABOVE!r}))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300
    )
    assert out.stdout.strip() == "", f"importing micromacro.core loads {out.stdout.strip()}"


def test_the_validators_are_a_leaf():
    """core/checks.py imports nothing of micromacro but errors, and names all three."""
    names = {n for _, n in _imports(CORE / "checks.py") if n.startswith("micromacro")}
    # the one function-level import is the re-export of check_rint_ratio on first use
    assert names <= {"micromacro.errors", "micromacro.errors.InputError"} | {
        "micromacro.core.network",
        "micromacro.core.network.check_rint_ratio",
    }
    code = (
        "import sys\n"
        "from micromacro.core import checks\n"
        "loaded = sorted(m for m in sys.modules if m.startswith('micromacro.')"
        " and m not in ('micromacro.core', 'micromacro.core.checks'))\n"
        "assert loaded == ['micromacro._lazy', 'micromacro._version', 'micromacro.errors'],"
        " loaded\n"
        "assert 'numpy' not in sys.modules\n"
        "from micromacro.core.network import check_rint_ratio\n"
        "from micromacro.core.homogenization import check_moments, check_stiffnesses\n"
        "assert checks.check_rint_ratio is check_rint_ratio\n"
        "assert checks.check_moments is check_moments\n"
        "assert checks.check_stiffnesses is check_stiffnesses\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)


def test_the_figure_modules_share_one_helper_module_without_a_cycle():
    plotting = CORE.parent / "plotting"

    def named(name: str) -> set[str]:
        return {n for _, n in _imports(plotting / name) if n.startswith("micromacro.plotting")}

    study, moments, common = named("study.py"), named("moments.py"), named("common.py")
    assert "micromacro.plotting.common" in study and "micromacro.plotting.common" in moments
    assert not any(n.startswith("micromacro.plotting.study") for n in moments)
    assert not any(
        n.startswith(("micromacro.plotting.study", "micromacro.plotting.moments")) for n in common
    )
