"""The on-disk result store of a study (inside its output folder)::

    OUT/store/packings/<key>.txt    packing (micromacro text format)
    OUT/store/packings/<key>.json   its stats and the SHA-256 of the .txt file
    OUT/store/results/<key>.json    one point: a flat record, or a failure with its error

Every file is written once, atomically (temporary name, then rename); a packing's
``.json`` is written last and marks it complete. What is read back is verified: a
result file that is not valid JSON counts as missing (with a warning) and is
recomputed; a packing whose content hash does not match its ``.json`` (truncated,
edited) is regenerated, never used and never recorded as the user's failure.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

from micromacro.conventions import parse_ks_kn
from micromacro.errors import InputError
from micromacro.util import atomic_write, json_ready

if TYPE_CHECKING:
    from micromacro.core.packing import Packing

__all__ = [
    "StoreError",
    "StoreWarning",
    "write_json",
    "read_json",
    "file_sha256",
    "packing_info",
    "packing_stored",
    "load_packing",
    "is_done",
]


class StoreError(RuntimeError):
    """A file of the store is missing or damaged (infrastructure: retried, not 'failed')."""


class StoreWarning(UserWarning):
    """A file of the store could not be used as it is (it is recomputed)."""


def write_json(path: Path, obj: dict) -> None:
    """Write ``obj`` as JSON, atomically (NaN and inf kept as JSON extensions)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, "w") as fh:
        json.dump(json_ready(obj, nan_as_none=False), fh, indent=1, allow_nan=True)


def read_json(path: Path) -> dict | None:
    """The JSON object in ``path``; None if absent, or damaged (with a warning)."""
    try:
        with open(path) as fh:
            obj = json.load(fh)
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        warnings.warn(
            f"{path}: damaged store file ({err.__class__.__name__}: {err}); recomputing it",
            StoreWarning,
            stacklevel=2,
        )
        return None
    if not isinstance(obj, dict):
        warnings.warn(f"{path}: not a store record; recomputing it", StoreWarning, stacklevel=2)
        return None
    return obj


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of the file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def packing_info(path: str | Path) -> dict | None:
    """The ``.json`` of a stored packing if the packing file matches its hash, else None.

    A missing pair is silent (not generated yet); a mismatch or an unreadable file
    warns with the reason.
    """
    path = Path(path)
    info = read_json(path.with_suffix(".json"))
    if info is None:
        return None
    stored = info.get("sha256")
    try:
        actual = file_sha256(path)
    except FileNotFoundError:
        actual = None
    except OSError as err:
        warnings.warn(f"{path}: cannot read ({err}); regenerating it", StoreWarning, stacklevel=2)
        return None
    if actual is not None and actual == stored:
        return info
    reason = (
        "file missing"
        if actual is None
        else "no content hash recorded"
        if stored is None
        else "content does not match its hash (truncated or edited)"
    )
    warnings.warn(
        f"{path}: stored packing unusable ({reason}); regenerating it", StoreWarning, stacklevel=2
    )
    return None


def packing_stored(path: str | Path) -> bool:
    """True if the packing at ``path`` is complete and verified."""
    return packing_info(path) is not None


def load_packing(path: str | Path) -> tuple[Packing, dict]:
    """The verified packing at ``path`` and its info; :class:`StoreError` otherwise."""
    from micromacro.io import read_packing

    info = packing_info(path)
    if info is None:
        raise StoreError(f"{path}: packing missing or damaged in the store")
    try:
        return read_packing(path), info
    except (InputError, OSError, ValueError) as err:
        raise StoreError(f"{path}: stored packing unreadable ({err})") from err


def is_done(rec: dict[str, Any] | None, retry_failed: bool) -> bool:
    """A stored point that needs no recomputation: ok, or failed (the user's input)."""
    if rec is None:
        return False
    status = rec.get("status")
    return status == "ok" or (status == "failed" and not retry_failed)


def as_ks_kn(value: Any) -> float:
    """k_S/k_N of a stored record (JSON writes ∞ as "inf" or Infinity)."""
    return parse_ks_kn(value)
