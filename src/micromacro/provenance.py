"""Code versions: which source produced a stored number.

Every store key (study results, the packing checkpoint, the calibration packing cache)
carries ``code_version(stage)``, ``<version>+<hash>``: the package version and a hash of
the source files of the modules that compute that stage, found by following their
``micromacro`` imports statically. An edit to one of those files changes the key, so a
stale packing or result is never reused; an edit elsewhere (CLI, plots, studies) does not.
The environment variable ``MICROMACRO_CODE_VERSION`` replaces the hash (e.g. to keep a
store after an edit known not to change any number).
"""

from __future__ import annotations

import ast
import hashlib
import os
from pathlib import Path

from micromacro._version import __version__

_PKG = Path(__file__).resolve().parent

#: the modules whose code produces each stage's numbers; their imports are followed
STAGE_ROOTS: dict[str, tuple[str, ...]] = {
    "packing": ("micromacro.generate.compaction", "micromacro.core.packing"),
    "result": (
        "micromacro.generate.compaction",
        "micromacro.core.packing",
        "micromacro.core.network",
        "micromacro.core.homogenization",
    ),
}

_CODE_VERSIONS: dict[str, str] = {}


def _module_file(name: str) -> Path | None:
    """Source file of ``micromacro.a.b`` (a module or a package's ``__init__``)."""
    parts = name.split(".")[1:]
    base = _PKG.joinpath(*parts)
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _imports(path: Path, name: str) -> list[str]:
    """Names of the ``micromacro`` modules imported by one source file."""
    is_pkg = path.name == "__init__.py"
    package = name if is_pkg else name.rpartition(".")[0]
    out: list[str] = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names if a.name.startswith("micromacro")]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                mod = f"{base}.{node.module}" if node.module else base
            else:
                mod = node.module or ""
            if mod.startswith("micromacro"):
                # `from pkg import module` depends on the module, not on pkg/__init__.py
                subs = [f"{mod}.{a.name}" for a in node.names]
                modules = [m for m in subs if _module_file(m) is not None]
                out += modules if len(modules) == len(subs) else [mod, *modules]
    return out


def stage_files(stage: str) -> list[Path]:
    """Source files of a stage: its root modules and every module they import."""
    todo, seen, files = list(STAGE_ROOTS[stage]), set(), set()
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        path = _module_file(name)
        if path is None or path in files:
            continue
        files.add(path)
        todo += _imports(path, name)
    return sorted(files)


def source_hash(stage: str) -> str:
    """12 hex digits of SHA-256 over the stage's file names (relative) and contents."""
    h = hashlib.sha256()
    for p in stage_files(stage):
        h.update(p.relative_to(_PKG).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:12]


def code_version(stage: str = "result") -> str:
    """``<version>+<hash of the sources of that stage>``, computed once per process.

    Parameters
    ----------
    stage : {"packing", "result"}
        ``"packing"``: the compaction and packing modules and what they import (an
        edit of the homogenization does not regenerate packings); ``"result"``: those
        plus the network and homogenization and everything they import.

    Returns
    -------
    str
        The package version, ``+`` and 12 hex digits of the SHA-256 of those sources
        (or ``$MICROMACRO_CODE_VERSION`` when set).

    Raises
    ------
    ValueError
        An unknown stage.

    Examples
    --------
    >>> from micromacro.studies import code_version
    >>> version = code_version("packing")
    >>> version.split("+")[0] == __import__("micromacro").__version__
    True
    >>> code_version("paper")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: unknown stage 'paper'; expected one of ['packing', 'result']
    """
    if stage not in STAGE_ROOTS:
        raise ValueError(f"unknown stage {stage!r}; expected one of {sorted(STAGE_ROOTS)}")
    cv = _CODE_VERSIONS.get(stage)
    if cv is None:
        tag = os.environ.get("MICROMACRO_CODE_VERSION") or source_hash(stage)
        cv = _CODE_VERSIONS[stage] = f"{__version__}+{tag}"
    return cv
