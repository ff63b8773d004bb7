"""Private helpers stay private (issue 29), by an AST scan of ``src/micromacro``.

* No ``_name`` in any ``__all__``.
* No ``from micromacro.x import _name`` in a module of another subpackage: a helper that
  two subpackages need is a public name of a neutral module (``micromacro.util``,
  ``micromacro.conventions``, ...). The subpackages are ``core``, ``io``, ``generate``,
  ``studies``, ``calibration``, ``engines``, ``plotting``, ``cli``; each top-level module
  (``micromacro.util``) counts as one of its own.
* Private *modules* are allowed anywhere: ``micromacro._jit``, ``micromacro._lazy`` and
  ``micromacro._version`` are private top-level modules used package-wide, and importing
  a module (``from micromacro import _jit``) is not importing a private name.
* The API page (docs/api.rst) lists only public names.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PACKAGE = SRC / "micromacro"
FILES = sorted(PACKAGE.rglob("*.py"))


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _unit(module: str) -> str:
    """The subpackage (or top-level module) a module belongs to: micromacro.core.x -> core."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _is_module(dotted: str) -> bool:
    path = SRC.joinpath(*dotted.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def _target(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    """The absolute module of ``from ... import`` in ``module``."""
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - node.level + 1]
    return ".".join([*base, node.module] if node.module else base)


def private_imports(path: Path, module: str | None = None) -> list[str]:
    """``file:line: module imports target._name`` for each private name crossing units.

    ``module``: the dotted name the file is scanned as (default: its own).
    """
    module = module or _module_name(path)
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.ImportFrom):
            continue
        target = _target(node, module, path.name == "__init__.py")
        if target.split(".")[0] != "micromacro":
            continue
        for alias in node.names:
            name = alias.name
            if not name.startswith("_") or name.startswith("__"):
                continue
            if _is_module(f"{target}.{name}"):
                continue  # a private module (micromacro._jit), not a private name
            if _unit(target) != _unit(module):
                found.append(f"{path}:{node.lineno}: {module} imports {target}.{name}")
    return found


def private_exports(path: Path) -> list[str]:
    """``file:line: name`` for each ``_name`` in the module's ``__all__``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = []
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else []
        if isinstance(node, (ast.AnnAssign, ast.AugAssign)):
            targets = [node.target]
        if not any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets):
            continue
        for elt in ast.walk(node.value) if node.value is not None else ():
            if isinstance(elt, ast.Constant) and isinstance(elt.value, str):
                if elt.value.startswith("_") and elt.value != "__version__":
                    found.append(f"{path}:{node.lineno}: {elt.value}")
    return found


@pytest.mark.parametrize("path", FILES, ids=[str(p.relative_to(SRC)) for p in FILES])
def test_no_private_name_crosses_subpackages(path: Path) -> None:
    bad = private_imports(path)
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("path", FILES, ids=[str(p.relative_to(SRC)) for p in FILES])
def test_no_private_name_in_all(path: Path) -> None:
    bad = private_exports(path)
    assert not bad, "\n".join(bad)


def test_scan_finds_violations(tmp_path: Path) -> None:
    """The scan is able to fail: a cross-subpackage private import and a private export."""
    fake = tmp_path / "vtk.py"
    fake.write_text(
        "from micromacro.util import _hidden\n"  # another unit: a violation
        "from micromacro.io.text import _local\n"  # the same subpackage: allowed
        "from micromacro import _jit\n"  # a private module: allowed
        "from .text import _relative\n"  # the same subpackage, relative: allowed
        "from ..util import _up\n"  # another unit, relative: a violation
        "__all__ = ['read_vtp', '_secret']\n"
    )
    found = [s.split(": ", 1)[1] for s in private_imports(fake, "micromacro.io.vtk")]
    assert found == [
        "micromacro.io.vtk imports micromacro.util._hidden",
        "micromacro.io.vtk imports micromacro.util._up",
    ]
    assert [s.rsplit(": ", 1)[1] for s in private_exports(fake)] == ["_secret"]


def test_api_page_lists_public_names_only() -> None:
    text = (ROOT / "docs" / "api.rst").read_text(encoding="utf-8")
    entries = re.findall(r"^\s{3}(~?[\w.]+)\s*$", text, flags=re.M)
    assert entries, "no autosummary entries found"
    private = [e for e in entries if any(part.startswith("_") for part in e.lstrip("~").split("."))]
    assert not private, private
