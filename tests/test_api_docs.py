"""The public API is documented in numpydoc form (issue 29).

The public API is listed from the ``__all__`` of ``micromacro`` and of every subpackage
(docs/public_api.py, which docs/conf.py validates too): functions, classes, the public
methods (and ``__call__``) the classes define, their properties. Every function, class
and method has a summary line, documents each of its parameters, has a Returns section
(functions and methods) and an Examples section with ``>>>`` lines; every property has a
summary line (properties are listed under the class's *Attributes*). The checks are
those of numpydoc's own validator (:func:`numpydoc.validate.validate`), as the docs build
runs them; the examples run as doctests (``--doctest-modules`` on the modules listed in
pyproject's ``testpaths``, every module with an example: :func:`test_examples_collected`).
"""

from __future__ import annotations

import inspect
import sys
import tomllib
from pathlib import Path

import pytest

import micromacro

numpydoc_validate = pytest.importorskip("numpydoc.validate")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs"))
from public_api import public_objects  # noqa: E402

#: every public object, once each (top-level name first)
OBJECTS = public_objects()
#: the public functions, classes and methods
CALLABLES = [p for p in OBJECTS if p.kind != "property"]
PROPERTIES = [p for p in OBJECTS if p.kind == "property"]

#: numpydoc's codes that every public callable must pass: no docstring (GL08), summary
#: line (SS01..SS03, SS05), every parameter documented (PR01) and none unknown (PR02),
#: no unknown section (GL06), section order (GL07), an Examples section (EX01).
CHECKS = {"GL08", "SS01", "SS02", "SS03", "SS05", "PR01", "PR02", "GL06", "GL07", "EX01"}
#: properties: a docstring with a summary line
PROPERTY_CHECKS = {"GL08", "SS01", "SS02", "SS03"}


def _errors(name: str, checks: set[str]) -> list[tuple[str, str]]:
    result = numpydoc_validate.validate(name)
    return [(code, msg) for code, msg in result["errors"] if code in checks]


def _parameters(obj) -> list[str]:
    """The documented-to-be parameters of a function, method or class."""
    if inspect.isclass(obj) and issubclass(obj, BaseException):
        return []
    try:
        params = inspect.signature(obj).parameters
    except (TypeError, ValueError):
        return []
    return [p for p in params if p not in ("self", "cls")]


@pytest.mark.parametrize("name", [p.name for p in CALLABLES])
def test_numpydoc_sections(name: str) -> None:
    errors = _errors(name, CHECKS)
    assert not errors, "\n".join(f"{name}: {c} {m}" for c, m in errors)


@pytest.mark.parametrize("name", [p.name for p in PROPERTIES])
def test_property_summaries(name: str) -> None:
    errors = _errors(name, PROPERTY_CHECKS)
    assert not errors, "\n".join(f"{name}: {c} {m}" for c, m in errors)


@pytest.mark.parametrize("public", CALLABLES, ids=[p.name for p in CALLABLES])
def test_parameters_returns_examples(public) -> None:
    """Parameters if there are parameters, Returns for functions and methods, Examples."""
    obj, name = public.obj, public.name
    doc = numpydoc_validate.Validator(numpydoc_validate.get_doc_object(obj))
    assert doc.examples, f"{name}: no Examples section"
    assert ">>>" in "\n".join(doc.examples), f"{name}: Examples without >>>"
    if _parameters(obj):
        assert doc.doc_parameters, f"{name}: no Parameters section"
    if public.kind in ("function", "method"):
        assert doc.returns or doc.yields, f"{name}: no Returns section"


def test_public_list() -> None:
    """The list holds what the issue names, the subpackages' exports and the methods."""
    names = {n for p in OBJECTS for n in p.names}
    for name in (
        *(f"micromacro.{n}" for n in micromacro.__all__ if n != "__version__"),
        "micromacro.Homogenization.to_dict",
        "micromacro.Homogenizer.__call__",
        "micromacro.Packing.transformed",
        "micromacro.Packing.tile",
        "micromacro.Cell.wrap",
        "micromacro.LinkNetwork.stats",
        "micromacro.calibration.Calibration.for_engine",
        "micromacro.calibration.calibration_map",
        "micromacro.engines.engine_parameters",
        "micromacro.io.network_vtk.write_network_vtk",
        "micromacro.io.read_any",
        "micromacro.core.solver.condense",
        "micromacro.studies.parse_study",
        "micromacro.generate.PackOptions",
        "micromacro.plotting.plot_study",
    ):
        assert name in names, name
    assert len(CALLABLES) >= 70 and len(PROPERTIES) >= 25


def _testpaths() -> list[Path]:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return [ROOT / p for p in config["tool"]["pytest"]["ini_options"]["testpaths"]]


def test_examples_collected() -> None:
    """Every module with a ``>>>`` example is run by ``pytest`` (``make test``).

    ``--doctest-modules`` imports only the modules under ``testpaths``; a module with
    examples that is not listed would never run them, so a wrong number would pass.
    """
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "--doctest-modules" in config["tool"]["pytest"]["ini_options"]["addopts"]
    listed = _testpaths()
    missing = [
        str(path.relative_to(ROOT))
        for path in sorted((ROOT / "src" / "micromacro").rglob("*.py"))
        if ">>>" in path.read_text(encoding="utf-8")
        and not any(path == p or p in path.parents for p in listed)
    ]
    assert not missing, f"modules with examples missing from pyproject's testpaths: {missing}"


def test_public_modules_have_examples() -> None:
    """Every module that defines a public callable is one whose examples run."""
    listed = set(_testpaths())
    files = {Path(inspect.getfile(inspect.unwrap(p.obj))) for p in CALLABLES if p.kind != "method"}
    missing = sorted(str(f.relative_to(ROOT)) for f in files if f not in listed)
    assert not missing, missing
