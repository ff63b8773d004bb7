"""Studies with the moment-spring axes kb_kn, kt_ks (issue 18): keys, grid, records."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from micromacro import homogenize, links, read_packing
from micromacro.plotting.study import plot_study
from micromacro.studies import parse_study, plan, run_study

from .studies_helpers import GOOD_SWEEP, TINY, pinned_code_fixture, spec_error  # noqa: F401

MOMENTS = """\
[study]
name = "moments"

[defaults]
seeds = 1

[[sweep]]
name = "m"
figures = ["moments"]
N = [120]
rint_ratio = [1.3]
ks_kn = [0.1, 0.5]
kb_kn = [0, 2.0]
kt_ks = 1.0
"""


def test_zero_ratios_keep_the_keys(pinned_code):
    """kb_kn = kt_ks = 0 written out gives the keys of a study without them."""
    plain = plan.points(parse_study(TINY, source="t.toml"), Path("store"))
    zero = TINY.replace("[[sweep]]", "[[sweep]]\nkb_kn = 0\nkt_ks = [0.0]", 1)
    spec = parse_study(zero, source="t.toml")
    assert list(plan.points(spec, Path("store"))) == list(plain)
    assert all("kb_kn" not in s.as_dict() for s in spec.sweeps)


def test_ratios_are_grid_axes_with_their_own_keys(pinned_code):
    spec = parse_study(MOMENTS, source="m.toml")
    pts = plan.points(spec, Path("store"))
    assert spec.n_points == plan.count_points(spec) == len(pts) == 4
    assert {(p.ks_kn, p.kb_kn, p.kt_ks) for p in pts.values()} == {
        (a, b, 1.0) for a in (0.1, 0.5) for b in (0.0, 2.0)
    }
    (task,) = plan.tasks(pts.values())  # one network, four homogenizations
    assert [p.get("kb_kn", 0.0) for p in task["points"]] == [0.0, 2.0, 0.0, 2.0]
    assert spec.sweeps[0].as_dict()["kb_kn"] == [0.0, 2.0]


@pytest.mark.parametrize(
    "line, words",
    [
        ("kb_kn = -1", "kb_kn must be a finite number >= 0"),
        ('kt_ks = "x"', "kt_ks must be a finite number >= 0"),
        ("kb_kn = [1, 1]", "kb_kn values must be distinct"),
        ("kt_ks = [1, 1e7]", "kt_ks must be a finite number >= 0 and <= 1e+06"),
    ],
)
def test_bad_ratios_one_line_errors(tmp_path, line, words):
    assert words in spec_error(tmp_path, GOOD_SWEEP + line + "\n")


def test_moment_study_records_and_results(tmp_path):
    out = tmp_path / "out"
    df = run_study(parse_study(MOMENTS, source="m.toml"), out, scheduler="synchronous", quiet=True)
    assert len(df) == 4 and set(df["status"]) == {"ok"}
    assert {"kb_kn", "kt_ks"} <= set(df.columns)
    row = df[(df["ks_kn"] == 0.5) & (df["kb_kn"] == 2.0)].iloc[0]
    packing = read_packing(next((out / "store" / "packings").glob("*.txt")))
    res = homogenize(links(packing, 1.3), 1.0, 0.5, kb_kn=2.0, kt_ks=1.0)
    assert row["nu_mean"] == pytest.approx(res.nu_mean, abs=1e-6)
    stiff = df[df["ks_kn"] == 0.5].sort_values("kb_kn")["E_mean"].to_numpy()
    assert np.all(np.diff(stiff) > 0)  # bending springs stiffen
    manifest = plot_study(out, formats=("png",), dpi=50)
    panels = manifest["moments"]["panels"]
    top = panels["Poisson ratio $\\nu$"]
    assert top["$k_T/k_S = 1$"] == 2 and top["$k_B/k_N = 2$, $k_T/k_S = 1$"] == 2
    assert (out / "figures" / "moments.png").exists()
    assert "fig9" not in manifest or manifest["fig9"].get("skipped")
