"""Which kernels a small cell runs on: Numba's (the default) or NumPy's (start-up bound work).

The compiled kernels are the fastest once loaded, but a fresh process pays for importing
Numba and loading its cached kernels (about 0.8 s on the 2-core machine) before the first
product; a 1000-particle cell's whole assembly and solve take 0.1–0.3 s. A one-shot
command (``micromacro homogenize``) therefore runs small cells on the NumPy/SciPy
versions (:mod:`micromacro.core.link_blocks`, :mod:`micromacro.core.solver.kernels_numpy`,
:mod:`micromacro.core.solver.aggregation`) inside :func:`numpy_kernels`, while API calls,
studies and calibrations, which solve many cells per process, keep the compiled ones.
The two agree to rounding (D_e to about 1e-14, the same CG iterations; issue 27.2).
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Iterator

__all__ = ["numpy_kernels", "use_numpy"]

_NUMPY = contextvars.ContextVar("micromacro_numpy_kernels", default=False)


@contextlib.contextmanager
def numpy_kernels(on: bool = True) -> Iterator[None]:
    """Run small cells on the NumPy kernels inside the block (``on=False``: the compiled).

    Parameters
    ----------
    on : bool, optional
        True (default): cells below each stage's size limit use NumPy and SciPy only.

    Examples
    --------
    >>> from micromacro.core.kernel_set import numpy_kernels, use_numpy
    >>> with numpy_kernels():
    ...     use_numpy(1000, limit=3000), use_numpy(5000, limit=3000)
    (True, False)
    >>> use_numpy(1000, limit=3000)
    False
    """
    token = _NUMPY.set(on)
    try:
        yield
    finally:
        _NUMPY.reset(token)


def use_numpy(size: int, limit: int) -> bool:
    """True inside :func:`numpy_kernels` for work of ``size`` below ``limit``.

    Parameters
    ----------
    size : int
        The size that sets the choice (particles, links).
    limit : int
        The stage's limit (e.g. :data:`micromacro.core.solver.sa.NUMPY_BLOCKS`).

    Returns
    -------
    bool
        Whether the stage runs on NumPy.
    """
    return _NUMPY.get() and size < limit
