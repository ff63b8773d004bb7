"""Shared pieces of the study tests: a tiny study, its uninterrupted run, helpers."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pandas as pd
import pytest

from micromacro import provenance
from micromacro.errors import InputError
from micromacro.studies import load_study

# A tiny study: N <= 200, 2 seeds, a 2 x 3 grid of rint_ratio x ks_kn (with both limits)
TINY = """\
[study]
name = "tiny"

[defaults]
seeds = 2

[[sweep]]
name = "grid"
N = [60, 120]
rint_ratio = [1.05, 1.6]
ks_kn = [0, 0.5, inf]
"""
N_POINTS = 2 * 2 * 2 * 3
N_TASKS = 2 * 2 * 2  # (packing, rint_ratio) pairs

VOLATILE = ("time_", "timing_", "worker_", "host", "task")


def stable(df: pd.DataFrame) -> pd.DataFrame:
    cols = [c for c in df.columns if not c.startswith(VOLATILE)]
    return df[cols].reset_index(drop=True)


def write(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def spec_error(tmp_path, text) -> str:
    path = write(tmp_path, text)
    with pytest.raises(InputError) as exc:
        load_study(path)
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


GOOD_SWEEP = """\
[[sweep]]
name = "a"
N = [100]
rint_ratio = [1.6]
ks_kn = [0.2]
"""


def mtimes(out: Path) -> dict:
    """Modification times of the stored results, by file name."""
    return {p.name: p.stat().st_mtime_ns for p in (out / "store" / "results").glob("*.json")}


@pytest.fixture(name="pinned_code")
def pinned_code_fixture(monkeypatch):
    """One code version for this process and the processes it starts (the sources may be
    edited while the tests run; the key of a stored point must not change under them)."""
    monkeypatch.setenv("MICROMACRO_CODE_VERSION", "test-pinned")
    monkeypatch.setattr(provenance, "_CODE_VERSIONS", {})
