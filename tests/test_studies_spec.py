"""Study files: schema, line-located errors, option names and values, size and memory."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

from micromacro import studies
from micromacro.cli import main
from micromacro.studies import checks, load_study, parse_study, plan
from micromacro.util import physical_memory

from .studies_helpers import GOOD_SWEEP, spec_error, write


def test_ks_range_and_defaults(tmp_path):
    spec = load_study(
        write(
            tmp_path,
            """\
        [defaults]
        seeds = 3
        packing = { protocol = "jam" }

        [[sweep]]
        name = "ks"
        N = 300
        rint_ratio = 1.3
        ks_kn = { start = 0.01, stop = 100, num = 17, zero = true, infinity = true }

        [[sweep]]
        name = "size"
        N = [50, 100]
        rint_ratio = [1.05]
        ks_kn = ["inf", 0.2]
        seeds = [7, 8]
        """,
        )
    )
    ks, size = spec.sweeps
    assert ks.ks_kn[0] == 0 and ks.ks_kn[-1] == math.inf and len(ks.ks_kn) == 19
    assert np.allclose(ks.ks_kn[1:-1], np.logspace(-2, 2, 17))
    assert ks.seeds == (0, 1, 2) and size.seeds == (7, 8)
    assert ks.packing == {"protocol": "jam"}
    assert ks.figures == ("fig5", "fig6", "fig7", "fig8", "fig9") and size.figures == (
        "fig2",
        "fig3",
        "fig5",
        "fig6",
        "fig7",
        "fig8",
        "fig9",
    )
    assert size.ks_kn == (math.inf, 0.2)
    assert spec.n_points == 19 * 3 + 2 * 2 * 2


def test_unknown_key_names_key_and_line(tmp_path):
    msg = spec_error(tmp_path, GOOD_SWEEP + "rint_ratios = [1.3]\n")
    assert (
        "study.toml:6" in msg
        and "rint_ratios" in msg
        and "unknown key" in msg
        and "rint_ratio" in msg
    )
    msg = spec_error(tmp_path, "[defaults]\nseed = 3\n\n" + GOOD_SWEEP)
    assert "study.toml:2" in msg and "'seed'" in msg and "seeds" in msg


def test_wrong_type_names_key_and_line(tmp_path):
    msg = spec_error(tmp_path, GOOD_SWEEP.replace("N = [100]", 'N = ["many"]'))
    assert "study.toml:3" in msg and "sweep[0].N" in msg and "many" in msg
    msg = spec_error(
        tmp_path,
        GOOD_SWEEP
        + GOOD_SWEEP.replace('"a"', '"b"').replace(
            "ks_kn = [0.2]", "ks_kn = { start = 1, num = 3 }"
        ),
    )
    assert "sweep[1].ks_kn.stop" in msg and "study.toml:10" in msg


def test_empty_grid(tmp_path):
    msg = spec_error(tmp_path, GOOD_SWEEP.replace("ks_kn = [0.2]", "ks_kn = []"))
    assert "sweep[0].ks_kn" in msg and "empty" in msg and "study.toml:5" in msg
    msg = spec_error(tmp_path, GOOD_SWEEP.replace("N = [100]", "N = []"))
    assert "sweep[0].N" in msg and "study.toml:3" in msg
    msg = spec_error(tmp_path, "[study]\nname = 'x'\n")
    assert "sweep" in msg and "missing" in msg


def test_bad_values(tmp_path):
    assert "ks_kn" in spec_error(tmp_path, GOOD_SWEEP.replace("[0.2]", "[-1]"))
    assert "rint_ratio" in spec_error(tmp_path, GOOD_SWEEP.replace("[1.6]", "[0.5]"))
    assert "duplicate sweep name" in spec_error(tmp_path, GOOD_SWEEP + GOOD_SWEEP)
    assert "not valid TOML" in spec_error(tmp_path, GOOD_SWEEP + "N = \n")
    assert "packing.seed" in spec_error(tmp_path, GOOD_SWEEP + "packing = { seed = 3 }\n")


def test_grading_too_wide_for_smallest_n_fails_before_any_work(tmp_path, monkeypatch):
    """Any R_int fits a cell (pairs link at several images); a grading's largest sphere
    must fit the cell of the smallest N, checked before any packing is made."""
    from micromacro.generate import compaction

    def boom(*a, **k):
        raise AssertionError("no work may start")

    monkeypatch.setattr(compaction, "pack", boom)
    text = GOOD_SWEEP.replace("N = [100]", "N = [200, 2000]").replace("[1.6]", "[1.6, 5.0]")
    load_study(write(tmp_path, text))  # R_int/R = 5 at N = 200: a narrow cell, accepted
    text += 'psd = "fuller:1,10"\n'
    msg = spec_error(tmp_path, text)
    assert "fuller:1,10" in msg and "N = 200" in msg and "4*R_max" in msg and "study.toml:3" in msg
    out = tmp_path / "out"
    code = main(
        [
            "study",
            str(tmp_path / "study.toml"),
            "-o",
            str(out),
            "--scheduler",
            "synchronous",
            "--quiet",
        ]
    )
    assert code == 2 and not out.exists()
    assert studies.min_particles(5.0) > 1200 and studies.min_particles(1.6) < 60


def test_cli_error_is_one_line(tmp_path, capsys):
    path = write(tmp_path, GOOD_SWEEP + "bogus = 1\n")
    assert main(["study", str(path), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("micromacro: error:") and "bogus" in err[0]


def test_example_studies_are_valid():
    root = Path(__file__).resolve().parents[1] / "examples"
    paper = load_study(root / "paper.toml")
    figs = {f for s in paper.sweeps for f in s.figures}
    assert figs >= {"fig2", "fig3", "fig5", "fig6", "fig7", "fig8", "fig9"}
    fig2_n = {n for s in paper.sweeps if "fig2" in s.figures for n in s.N}
    assert min(fig2_n) <= 50 and max(fig2_n) >= 10_000
    for name, r in (("fig5", 1.05), ("fig6", 1.3), ("fig7", 1.6), ("fig8", 5.0)):
        ks = [a for s in paper.sweeps if name in s.figures and r in s.rint_ratio for a in s.ks_kn]
        fin = [a for a in ks if 0 < a < math.inf]
        assert (
            len(set(fin)) >= 15
            and min(fin) <= 0.01
            and max(fin) >= 100
            and 0 in ks
            and math.inf in ks
        )
    assert all(len(s.seeds) == 5 for s in paper.sweeps)
    load_study(root / "quick.toml")


# --- options of pack and homogenize (issue 13) ---------------------------------


def test_unknown_packing_option_is_reported_with_line_and_suggestion(tmp_path):
    msg = spec_error(tmp_path, "[defaults]\npacking = { max_stepz = 10 }\n\n" + GOOD_SWEEP)
    assert "study.toml:2:" in msg and "defaults.packing.max_stepz" in msg
    assert "unknown packing option 'max_stepz'" in msg and "did you mean 'max_steps'" in msg
    msg = spec_error(tmp_path, GOOD_SWEEP + "packing = { protocl = 'jam' }\n")
    assert "study.toml:6:" in msg and "sweep[0].packing.protocl" in msg
    assert "did you mean 'protocol'" in msg


def test_unknown_homogenize_option_is_reported_with_line_and_suggestion(tmp_path):
    msg = spec_error(tmp_path, GOOD_SWEEP + "homogenize = { solvr = 'auto' }\n")
    assert "study.toml:6:" in msg and "sweep[0].homogenize.solvr" in msg
    assert "unknown homogenize option 'solvr'" in msg and "did you mean 'solver'" in msg
    table = GOOD_SWEEP + "\n[sweep.homogenize]\nsolver = 'auto'\nrtoll = 1e-8\n"
    msg = spec_error(tmp_path, table)
    assert "study.toml:9:" in msg and "did you mean 'rtol'" in msg


def test_options_the_study_sets_are_refused(tmp_path):
    assert "set by the study itself" in spec_error(tmp_path, GOOD_SWEEP + "packing = {threads=2}\n")
    msg = spec_error(tmp_path, GOOD_SWEEP + "homogenize = { kn = 2.0 }\n")
    assert "sweep[0].homogenize.kn" in msg and "set by the study itself" in msg


def test_valid_options_are_those_of_pack_and_homogenize(tmp_path):
    import inspect

    from micromacro.core import homogenization

    spec = load_study(
        write(
            tmp_path,
            GOOD_SWEEP
            + "packing = { protocol = 'jam', phi_start = 0.68, max_rounds = 40 }\n"
            + "homogenize = { solver = 'auto', rtol = 1e-7, form = 'symmetric', check = true }\n",
        )
    )
    assert spec.sweeps[0].packing == {"max_rounds": 40, "phi_start": 0.68, "protocol": "jam"}
    keys = set(checks.valid_keys("homogenize"))
    assert {"solver", "rtol", "form", "fixed", "check"} <= keys
    assert keys <= set(inspect.signature(homogenization.homogenize).parameters)
    assert not keys & {"net", "kn", "ks", "positions", "_systems"}
    assert {"fraction", "protocol", "max_steps", "dt_max"} <= set(checks.valid_keys("packing"))


def test_packing_option_values_are_checked_at_check(tmp_path, capsys):
    path = write(tmp_path, GOOD_SWEEP + "packing = { max_steps = 0 }\n")
    assert main(["study", str(path), "-o", str(tmp_path / "out"), "--check"]) == 2
    err = capsys.readouterr().err
    assert "study.toml:6" in err and "max_steps" in err and not (tmp_path / "out").exists()
    msg = spec_error(tmp_path, "[defaults]\npacking = { dt_max = -1 }\n\n" + GOOD_SWEEP)
    assert "study.toml:2" in msg and "dt_max" in msg


# --- size of a study (issue 14.9) -------------------------------------------------


def test_huge_seed_count_is_refused_at_once(tmp_path, capsys):
    path = write(tmp_path, "[defaults]\nseeds = 100000000\n\n" + GOOD_SWEEP)
    t0 = time.perf_counter()
    assert main(["study", str(path), "-o", str(tmp_path / "out"), "--check"]) == 2
    assert time.perf_counter() - t0 < 5.0
    err = capsys.readouterr().err
    assert "seeds" in err and f"{checks.MAX_SEEDS}" in err and "study.toml:2" in err
    msg = spec_error(tmp_path, GOOD_SWEEP + f"seeds = {list(range(checks.MAX_SEEDS + 1))}\n")
    assert "at most" in msg and "seeds" in msg


def test_too_many_points_are_refused(tmp_path):
    grid = "ks_kn = { start = 0.01, stop = 100, num = 1000 }"
    text = GOOD_SWEEP.replace("ks_kn = [0.2]", grid).replace("N = [100]", "N = [100, 200]")
    msg = spec_error(tmp_path, text + "seeds = 1000\n")
    assert "2,000,000 points" in msg and f"{checks.MAX_POINTS:,}" in msg


def test_n_points_counts_distinct_points_without_keys():
    two = GOOD_SWEEP + GOOD_SWEEP.replace('"a"', '"b"').replace("[0.2]", "[0.2, 0.5]")
    spec = parse_study(two + "seeds = 3\n")  # a: 5 seeds x 1 ks_kn; b: 3 seeds x 2 ks_kn
    assert spec.n_points == 5 + 6 - 3 == len(plan.points(spec))  # 3 points are in both


@pytest.mark.parametrize("key", ["seeds = true", "N = true", "N = [100, false]", "seeds = [true]"])
def test_booleans_are_not_numbers(tmp_path, key):
    name = key.split()[0]
    text = GOOD_SWEEP.replace("N = [100]\n", "") if name == "N" else GOOD_SWEEP
    msg = spec_error(tmp_path, text + key + "\n")
    assert name in msg and "true/false" in msg


def test_a_point_too_large_for_this_machine_is_refused_at_check(tmp_path, capsys):
    path = write(tmp_path, GOOD_SWEEP.replace("N = [100]", "N = [100, 100000000000]"))
    assert main(["study", str(path), "-o", str(tmp_path / "out"), "--check"]) == 2
    err = capsys.readouterr().err
    assert "memory" in err and "N = 100000000000" in err and "study.toml:3" in err
    total = physical_memory()
    assert total is not None and checks.memory_per_point(10**11, 1.6) > total
    # the estimate is generous but lets through what this machine has run
    assert checks.memory_per_point(2000, 1.6) < 1e9 and checks.memory_per_point(1300, 5.0) < 4e9


@pytest.mark.parametrize(
    "line, value, words",
    [
        ('link_rule = "yade-cmp"', "'yade-cmp'", "unknown link_rule 'yade-cmp'"),
        ('area = "mni"', "'mni'", "unknown area 'mni'"),
        ("kb_kn = nan", "nan", "kb_kn must be a finite number >= 0"),
        ("seeds = -1", "-1", "(got -1)"),  # pydantic's own message: the value is added once
    ],
)
def test_a_bad_value_is_named_once(tmp_path, line, value, words):
    msg = spec_error(tmp_path, GOOD_SWEEP + line + "\n")
    text = msg.split("study.toml", 1)[-1]  # the temporary path may hold the value's digits
    assert words in text and text.count(value) == 1, msg


@pytest.mark.parametrize(
    "option, key",
    [
        ("solver = 'nope'", "solver"),
        ("form = 'eq21'", "form"),
        ("rtol = -1", "rtol"),
        ("rtol = 'x'", "rtol"),
        ("check = 'no'", "check"),
        ("fixed = 2.5", "fixed"),
        ("fixed = 100", "fixed"),  # GOOD_SWEEP has N = [100]: indices 0..99
    ],
)
def test_homogenize_option_values_are_checked_before_any_work(tmp_path, option, key):
    """Before: accepted by --check, then every point of the run failed (a bad rtol
    type as a transient error, retried on every rerun)."""
    msg = spec_error(tmp_path, GOOD_SWEEP + f"homogenize = {{ {option} }}\n")
    assert "study.toml:6:" in msg and f"sweep[0].homogenize.{key}" in msg
    msg = spec_error(tmp_path, f"[defaults]\nhomogenize = {{ {option} }}\n\n" + GOOD_SWEEP)
    assert f"homogenize.{key}" in msg


def test_moment_ratios_are_study_keys_not_homogenize_options(tmp_path):
    """homogenize = { kb_kn = 1 } used to fail every point with a TypeError (retried)."""
    msg = spec_error(tmp_path, GOOD_SWEEP + "homogenize = { kb_kn = 1.0 }\n")
    assert "sweep[0].homogenize.kb_kn" in msg and "the study key kb_kn" in msg
    spec = load_study(
        write(tmp_path, GOOD_SWEEP + "homogenize = { solver = 'sa', rtol = 1e-8, fixed = 99 }\n")
    )
    assert spec.sweeps[0].homogenize == {"fixed": 99, "rtol": 1e-8, "solver": "sa"}


def test_the_dense_solver_is_refused_above_its_size_in_the_file(tmp_path):
    """solver = 'dense' with an N above DENSE_MAX failed every point of the run (each an
    InputError of condense); now the file, naming the largest N, before any work."""
    from micromacro.core.solver import DENSE_MAX

    big = GOOD_SWEEP.replace("N = [100]", f"N = [100, {DENSE_MAX + 1}]")
    msg = spec_error(tmp_path, big + "homogenize = { solver = 'dense' }\n")
    assert "sweep[0].homogenize.solver" in msg and f"largest N here is {DENSE_MAX + 1}" in msg
    msg = spec_error(tmp_path, "[defaults]\nhomogenize = { solver = 'dense' }\n\n" + big)
    assert "homogenize.solver" in msg and "at most" in msg
    spec = load_study(write(tmp_path, GOOD_SWEEP + "homogenize = { solver = 'dense' }\n"))
    assert spec.sweeps[0].homogenize == {"solver": "dense"}  # N = 100 is fine


@pytest.mark.parametrize(
    "key", ['seeds = "2"', 'N = "100"', 'N = [100, "200"]', 'rint_ratio = "1.3"']
)
def test_quoted_numbers_are_not_numbers(tmp_path, key):
    """pydantic took "100" as 100: the file ran, and a typo with it (issue: new-user audit)."""
    name = key.split()[0]
    text = GOOD_SWEEP
    for line in ("N = [100]\n", "rint_ratio = [1.6]\n"):
        if line.startswith(name + " "):
            text = text.replace(line, "")
    msg = spec_error(tmp_path, text + key + "\n")
    assert name in msg and "not the text" in msg and "without quotes" in msg


def test_ks_kn_may_still_be_text():
    """k_S/k_N takes "inf" and numbers as text on purpose (parse_ks_kn)."""
    spec = parse_study(GOOD_SWEEP.replace("ks_kn = [0.2]", 'ks_kn = ["0.2", "inf"]'))
    assert list(spec.sweeps[0].ks_kn) == [0.2, math.inf]
