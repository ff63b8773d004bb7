"""Checkpoints of the jamming search: resume a long packing where it stopped.

At the top of every round the search state (positions, cell, the search's bracket and
last measurement, the lowest jammed state) is written atomically to a ``.npz`` file. A
later run resumes from it only if its key matches: N, seed, protocol, options and the
code version of the packing stage (:func:`micromacro.provenance.code_version`), so a
checkpoint written by other code (an edited compaction) is never resumed. A resumed run
gives the same packing bit for bit as an uninterrupted one.
"""

from __future__ import annotations

import json
import os
import sys
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from micromacro.provenance import code_version
from micromacro.util import atomic_write, json_ready

if TYPE_CHECKING:
    from micromacro.generate.system import _System

__all__ = ["checkpoint_key", "save_checkpoint", "load_checkpoint"]


def checkpoint_key(n: int, seed: int, protocol: str, opts: dict) -> dict[str, Any]:
    """What a checkpoint must have been written for to be resumed."""
    return {
        "n": n,
        "seed": int(seed),
        "protocol": protocol,
        "code_version": code_version("packing"),
        "options": {k: opts[k] for k in sorted(opts)},
    }


def save_checkpoint(path, key: dict, sysm: _System, state: dict, hi_state) -> None:
    """State of the jamming search at the top of a round, written atomically (.npz)."""
    meta = {
        "key": key,
        "state": json_ready(state, nan_as_none=False),
        "system": {
            "L": [float(v) for v in sysm.L],  # the box edges (3,)
            "skin": sysm.skin,
            "total_steps": sysm.total_steps,
            "rebuilds": sysm.rebuilds,
            "elapsed": sysm.elapsed + time.perf_counter() - sysm.t_start,
        },
        "hi_state": None
        if hi_state is None
        else json_ready(
            {"L": hi_state[1], "phi": hi_state[2], "res": hi_state[3]}, nan_as_none=False
        ),
    }
    arrays: dict[str, Any] = {"x": sysm.x}
    if hi_state is not None:
        arrays["hi_x"] = hi_state[0]
    with atomic_write(path, "wb") as fh:
        np.savez(fh, meta=np.array(json.dumps(meta)), **arrays)


def load_checkpoint(path, key: dict | None):
    """(meta, arrays) of a checkpoint written for the same ``key``, else None (and why)."""
    if path is None or not os.path.exists(path):
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            arrays = {k: z[k].copy() for k in z.files if k != "meta"}
    except Exception as exc:  # unreadable: start afresh, say so
        print(f"pack: ignoring unreadable checkpoint {path} ({exc})", file=sys.stderr)
        return None
    stored, wanted = meta.get("key") or {}, json.loads(json.dumps(key))
    if stored != wanted:
        why = "other inputs"
        if {k: v for k, v in stored.items() if k != "code_version"} == {
            k: v for k, v in wanted.items() if k != "code_version"
        }:
            why = f"other code ({stored.get('code_version')}, now {wanted['code_version']})"
        print(f"pack: ignoring checkpoint {path}: it was written for {why}", file=sys.stderr)
        return None
    return meta, arrays
