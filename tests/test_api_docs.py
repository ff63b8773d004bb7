"""The public API (``micromacro.__all__``) is documented in numpydoc form (issue 29).

Every object has a summary line and an Examples section; callables document each of
their parameters, functions their return value. The checks are those of numpydoc's own
validator (:func:`numpydoc.validate.validate`), as the docs build runs them
(``numpydoc_validation_checks`` in docs/conf.py); the examples run as doctests
(``--doctest-modules`` on the modules listed in pyproject's ``testpaths``).
"""

from __future__ import annotations

import inspect

import pytest

import micromacro

numpydoc_validate = pytest.importorskip("numpydoc.validate")

#: the public objects: the top-level names (``__version__`` is a string)
PUBLIC = [name for name in micromacro.__all__ if name != "__version__"]

#: numpydoc's codes that every public object must pass: no docstring (GL08), summary
#: line (SS01..SS03, SS05), every parameter documented (PR01) and none unknown (PR02),
#: no unknown section (GL06), section order (GL07), an Examples section (EX01).
CHECKS = {"GL08", "SS01", "SS02", "SS03", "SS05", "PR01", "PR02", "GL06", "GL07", "EX01"}


def _errors(name: str) -> list[tuple[str, str]]:
    result = numpydoc_validate.validate(f"micromacro.{name}")
    return [(code, msg) for code, msg in result["errors"] if code in CHECKS]


@pytest.mark.parametrize("name", PUBLIC)
def test_numpydoc_sections(name: str) -> None:
    errors = _errors(name)
    assert not errors, "\n".join(f"micromacro.{name}: {c} {m}" for c, m in errors)


@pytest.mark.parametrize("name", PUBLIC)
def test_parameters_returns_examples(name: str) -> None:
    """Parameters for callables with parameters, Returns for functions, Examples for all."""
    obj = getattr(micromacro, name)
    doc = numpydoc_validate.Validator(numpydoc_validate.get_doc_object(obj))
    assert doc.examples, f"micromacro.{name}: no Examples section"
    assert ">>>" in "\n".join(doc.examples), f"micromacro.{name}: Examples without >>>"
    try:
        params = (
            [
                p
                for p in inspect.signature(obj).parameters
                if p not in ("self", "cls") and not issubclass(obj, BaseException)
            ]
            if inspect.isclass(obj)
            else list(inspect.signature(obj).parameters)
        )
    except (TypeError, ValueError):
        params = []
    if params:
        assert doc.doc_parameters, f"micromacro.{name}: no Parameters section"
    if inspect.isfunction(obj):
        assert doc.returns or doc.yields, f"micromacro.{name}: no Returns section"


def test_public_list() -> None:
    """The test covers the names the issue lists."""
    for name in (
        "Cell",
        "Packing",
        "read_packing",
        "write_packing",
        "pack",
        "links",
        "homogenize",
        "Homogenizer",
        "Homogenization",
        "calibrate",
        "quality_report",
        "load_study",
        "run_study",
        "InputError",
    ):
        assert name in PUBLIC
