"""Start-up time of a command: NumPy submodules that SciPy imports and nothing uses.

``import scipy.sparse`` loads SciPy's vendored ``array_api_compat``, which copies NumPy's
namespace with ``hasattr(numpy, name)`` for every name in ``dir(numpy)``; that imports
each submodule NumPy otherwise loads on first use, among them ``numpy.f2py`` (the Fortran
wrapper generator) and ``numpy.testing``: 65–85 ms of the 0.2 s ``scipy.sparse`` import
measured here (issue 27.2), in a command that runs for half a second; ``numpy.ma``,
``numpy.polynomial``, ``numpy.char``, ``numpy.rec`` and ``numpy.ctypeslib`` a further
20–40 ms.
"""

from __future__ import annotations

import importlib.util
import sys

#: modules a micromacro command never uses (NumPy's are loaded on first use anyway)
DEFERRED = (
    "numpy.f2py",
    "numpy.testing",
    "numpy.ma",
    "numpy.polynomial",
    "numpy.char",
    "numpy.rec",
    "numpy.ctypeslib",
)


def defer_unused_imports(names: tuple[str, ...] = DEFERRED) -> None:
    """Make each module of ``names`` not yet imported load on its first attribute access.

    The module is put in :data:`sys.modules` and on its parent package as a
    :class:`importlib.util.LazyLoader` module: ``import numpy.testing`` or
    ``numpy.testing.assert_allclose`` then runs the real module, so code that does use it
    sees no difference. Anything unexpected (a NumPy without the module, another loader)
    leaves the module to the normal import.
    """
    for name in names:
        if name in sys.modules:
            continue
        parent, _, child = name.rpartition(".")
        try:
            spec = importlib.util.find_spec(name)
            if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
                continue
            spec.loader = importlib.util.LazyLoader(spec.loader)
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module
            spec.loader.exec_module(module)
            setattr(sys.modules[parent], child, module)  # else numpy.__getattr__ imports it
        except Exception:  # noqa: BLE001 - start-up time is never worth a failure
            sys.modules.pop(name, None)
