"""The public API of micromacro, listed from the ``__all__`` of its packages (issue 29).

The public objects are the functions and classes named in the ``__all__`` of
``micromacro`` and of every subpackage (``micromacro.core.solver``,
``micromacro.calibration``, ``micromacro.engines``, ...), those of the public modules in
:data:`EXTRA_MODULES`, and the public methods (and ``__call__``) and properties that those
classes define themselves. Constants in an ``__all__`` (``ENGINES``, ``PHI_MAX``, ...)
are documented by their ``#:`` comments and are not listed.

docs/conf.py validates these docstrings with numpydoc; tests/test_api_docs.py checks the
same list (Parameters, Returns, Examples) and runs numpydoc's validator on it.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from dataclasses import dataclass
from typing import Any

#: public modules that are not packages but have an API page of their own
EXTRA_MODULES = ("micromacro.io.network_vtk",)


@dataclass(frozen=True)
class PublicObject:
    """One public object: every name it is documented under, and what it is."""

    name: str  # the first public name, e.g. "micromacro.Cell.wrap"
    names: tuple[str, ...]  # every public name and the defining one
    kind: str  # "function", "class", "method" or "property"
    obj: Any


def packages() -> list[str]:
    """``micromacro`` and every subpackage, top-level first."""
    import micromacro

    subs = [m.name for m in pkgutil.walk_packages(micromacro.__path__, "micromacro.") if m.ispkg]
    return ["micromacro", *sorted(subs)]


def _members(cls: type) -> list[tuple[str, Any, str]]:
    """(name, object, kind) of the methods and properties ``cls`` defines itself."""
    out = []
    for key, value in vars(cls).items():
        if key.startswith("_") and key != "__call__":
            continue
        if isinstance(value, (staticmethod, classmethod)):
            value = value.__func__
        if isinstance(value, property):
            out.append((key, value, "property"))
        elif inspect.isfunction(value):
            out.append((key, value, "method"))
    return out


def public_objects() -> list[PublicObject]:
    """Every public function, class, method and property, once each (by identity)."""
    found: dict[int, dict] = {}
    order: list[int] = []

    def add(name: str, defining: str, kind: str, obj: Any) -> None:
        entry = found.get(id(obj))
        if entry is None:
            entry = found[id(obj)] = {"name": name, "names": [], "kind": kind, "obj": obj}
            order.append(id(obj))
        for n in (name, defining):
            if n not in entry["names"]:
                entry["names"].append(n)

    for modname in [*packages(), *EXTRA_MODULES]:
        module = importlib.import_module(modname)
        for attr in getattr(module, "__all__", ()):
            obj = getattr(module, attr)
            if not (inspect.isclass(obj) or inspect.isfunction(obj)):
                continue
            defining = f"{obj.__module__}.{obj.__qualname__}"
            kind = "class" if inspect.isclass(obj) else "function"
            add(f"{modname}.{attr}", defining, kind, obj)
            if kind == "class" and not issubclass(obj, BaseException):
                for key, member, mkind in _members(obj):
                    add(f"{modname}.{attr}.{key}", f"{defining}.{key}", mkind, member)
    return [
        PublicObject(e["name"], tuple(e["names"]), e["kind"], e["obj"])
        for e in (found[i] for i in order)
    ]
