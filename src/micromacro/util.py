"""Small helpers shared by the stages: atomic file writes."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", **kwargs) -> Iterator[IO]:
    """Open a temporary file beside ``path``; rename it onto ``path`` only on success.

    Nothing half-written is ever left at ``path``: on any exception the temporary
    file is removed and ``path`` keeps its previous content (or stays absent).
    """
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def json_ready(v, nan_as_none: bool = True):
    """Nested NumPy containers -> plain Python for ``json.dump`` (non-finite floats -> None)."""
    import math

    import numpy as np

    if isinstance(v, np.ndarray):
        return json_ready(v.tolist(), nan_as_none)
    if isinstance(v, dict):
        return {str(k): json_ready(x, nan_as_none) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_ready(x, nan_as_none) for x in v]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (float, np.floating)):
        return None if nan_as_none and not math.isfinite(v) else float(v)
    if isinstance(v, np.integer):
        return int(v)
    return v


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """Limit BLAS/OpenMP pools to one thread (many small NumPy calls run faster so)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        yield
