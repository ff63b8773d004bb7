"""The calibration's packing cache: jammed packings on disk, keyed on the packing code.

A packing is stored as ``pack-n{N}-seed{S}-{options}-{code}.txt`` where ``options`` hashes
the keyword options of :func:`micromacro.generate.compaction.pack` and the grading ``psd``
(its canonical spec, or for ``sieve:FILE`` the SHA-256 of the table:
:func:`micromacro.studies.axes.psd_key`; equal spheres add nothing) and ``code`` is
:func:`micromacro.provenance.code_version` ``("packing")``, the same code hash the study
store uses: an edited packing code never serves a stale packing.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from micromacro.calibration.options import CalibrationWarning
from micromacro.errors import InputError
from micromacro.provenance import code_version

if TYPE_CHECKING:
    from micromacro.core.packing import Packing

__all__ = ["default_cache_dir", "get_packing"]


def default_cache_dir() -> Path:
    """The folder of the packing cache.

    Returns
    -------
    pathlib.Path
        ``$MICROMACRO_CACHE``, else ``$XDG_CACHE_HOME/micromacro/packings``
        (``~/.cache/micromacro/packings``).

    Examples
    --------
    >>> import os
    >>> from unittest import mock
    >>> from micromacro.calibration import default_cache_dir
    >>> with mock.patch.dict(os.environ, {"MICROMACRO_CACHE": "/tmp/packings"}):
    ...     default_cache_dir()
    PosixPath('/tmp/packings')
    """
    env = os.environ.get("MICROMACRO_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "micromacro" / "packings"


def cache_path(
    n: int,
    seed: int,
    cache: str | os.PathLike | bool | None,
    options: dict,
    psd: str | None = None,
) -> Path | None:
    """Where the packing (n, seed, options, psd) is cached; None when ``cache`` is False."""
    if cache is False:
        return None
    folder = default_cache_dir() if cache is None or cache is True else Path(cache)
    inputs = dict(options)
    if psd is not None:
        from micromacro.studies.axes import psd_key

        inputs["psd"] = psd_key(psd, None)
    okey = (
        hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()[:8]
        if inputs
        else "default"
    )
    return folder / f"pack-n{int(n)}-seed{int(seed)}-{okey}-{code_version('packing')}.txt"


def get_packing(
    n: int,
    seed: int,
    cache: str | os.PathLike | bool | None = None,
    pack_options: dict | None = None,
    psd: str | None = None,
) -> Packing:
    """Jammed packing of ``n`` spheres (seed ``seed``, grading ``psd``), from the cache.

    Parameters
    ----------
    n, seed : int
        Particle count and random seed of :func:`micromacro.generate.compaction.pack`.
    cache : folder, None or bool
        A folder, None or True (the default folder, :func:`default_cache_dir`) or False
        (no caching). The key hashes n, seed, the options and the packing code.
    pack_options : dict, optional
        Keyword options of :func:`~micromacro.generate.compaction.pack`.
    psd : str, optional
        Grading spec (:mod:`micromacro.generate.psd`); None: equal unit spheres.

    Returns
    -------
    Packing
        The cached packing, or a new one (then stored, with its seed and options in
        the header).

    Raises
    ------
    InputError
        Bad ``n``, options or grading (:func:`~micromacro.generate.compaction.pack`).

    Warns
    -----
    CalibrationWarning
        A cached file that cannot be read (it is regenerated), or a cache folder that
        cannot be written.

    Examples
    --------
    >>> import os, tempfile
    >>> from micromacro.calibration import get_packing
    >>> folder = tempfile.mkdtemp()
    >>> get_packing(30, seed=0, cache=folder)
    Packing(n=30, cell=cube 5.90155, radius=1, packing_fraction=0.6114)
    >>> [name.split("-")[:3] for name in os.listdir(folder)]
    [['pack', 'n30', 'seed0']]
    """
    from micromacro.generate.compaction import pack
    from micromacro.io import read_packing

    options = dict(pack_options or {})
    path = cache_path(n, seed, cache, options, psd)
    if path is not None and path.exists():
        try:
            return read_packing(path)
        except InputError as err:
            warnings.warn(
                f"cached packing {path} is unreadable ({err}); regenerating it",
                CalibrationWarning,
                stacklevel=2,
            )
    if psd is not None:
        options["psd"] = psd  # a keyword of pack (the cache key holds it apart)
    packing = pack(int(n), seed=int(seed), progress=False, **options)
    if path is not None:
        _store(packing, path, int(seed), options)
    return packing


def _store(packing: Packing, path: Path, seed: int, options: dict) -> None:
    from micromacro.io import write_packing

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_packing(
            packing,
            path,
            header={
                "seed": seed,
                "packing_version": code_version("packing"),
                "options": json.dumps(options, sort_keys=True),
                "packing_fraction": repr(packing.packing_fraction),
            },
        )
    except (OSError, InputError) as exc:
        warnings.warn(
            f"cannot cache packing in {path.parent}: {exc}", CalibrationWarning, stacklevel=3
        )
