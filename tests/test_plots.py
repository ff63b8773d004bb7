"""Figures: files exist, are real PNG/PDF, and every series has the expected number of points."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pandas as pd
import pytest

from micromacro.cli import main
from micromacro.errors import InputError
from micromacro.plotting.study import plot_study
from micromacro.plotting.style import style

KS = [0.0] + list(np.logspace(-2, 2, 5)) + [math.inf]
N_SIZE = [50, 100, 200, 500]
SEEDS = [0, 1, 2]


def _row(n, seed, r, a, sweeps, rng):
    kn, ks = (0.0, 1.0) if a == math.inf else (1.0, a)
    pref = {1.05: 0.6, 1.3: 1.0, 1.6: 1.6, 5.0: 40.0}[r] * (1 + 0.01 * rng.standard_normal())
    nu_t = -1.0 if a == math.inf else (1 - a) / (4 + a)
    E_t = 0.0 if a == math.inf else pref * (2 + 3 * a) / (4 + a)
    return {
        "N": n,
        "seed": seed,
        "packing_fraction": 0.64 - 1 / n + 0.002 * rng.standard_normal(),
        "rint_ratio": r,
        "ks_kn": a,
        "kn": kn,
        "ks": ks,
        "E_mean": 0.95 * E_t,
        "nu_mean": nu_t + 0.02,
        "G_mean": 0.4 * E_t,
        "dE_E": 1 / math.sqrt(n) * (1 + 0.1 * rng.random()),
        "dnu_nu": 2 / math.sqrt(n),
        "dG_G": 1.5 / math.sqrt(n),
        "Delta_D": 0.5 / math.sqrt(n),
        "E_theory": E_t,
        "nu_theory": nu_t,
        "theory_prefactor": pref,
        "links_per_particle": 8.0,
        "packing_key": f"p{n}-{seed}",
        "sweeps": sweeps,
        "status": "ok",
        "error": "",
    }


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """A results table shaped like examples/paper.toml's, with known point counts."""
    out = tmp_path_factory.mktemp("synthetic")
    rng = np.random.default_rng(0)
    rows = []
    for n in N_SIZE:
        for s in SEEDS:
            for r in (1.05, 1.6):
                for a in (0.2, 1.0):
                    rows.append(_row(n, s, r, a, "size", rng))
    for r, n in ((1.05, 1000), (1.3, 1000), (1.6, 1000), (5.0, 1500)):
        for s in SEEDS:
            for a in KS:
                rows.append(_row(n, s, r, a, "ks", rng))
    df = pd.DataFrame(rows)
    bad = df.index[
        (df["sweeps"] == "ks") & (df["rint_ratio"] == 1.3) & np.isclose(df["ks_kn"], 1.0)
    ]
    df.loc[bad, ["status", "error"]] = [
        "failed",
        "SingularNetworkError: test",
    ]  # 3 seeds of one point
    df.loc[bad, ["E_mean", "nu_mean"]] = np.nan
    df.to_parquet(out / "results.parquet")
    study = {
        "name": "synthetic",
        "sweeps": [
            {"name": "size", "figures": ["fig2", "fig3"]},
            {"name": "ks", "figures": ["fig5", "fig6", "fig7", "fig8", "fig9"]},
        ],
    }
    (out / "study.json").write_text(json.dumps(study))
    manifest = plot_study(out, dpi=100)
    return out, manifest


def test_all_figures_exist_as_png_and_pdf(synthetic):
    out, manifest = synthetic
    for name in ("fig2", "fig3", "fig3b", "fig5", "fig6", "fig7", "fig8", "fig9"):
        png = out / "figures" / f"{name}.png"
        pdf = out / "figures" / f"{name}.pdf"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000, name
        assert pdf.read_bytes()[:5] == b"%PDF-" and pdf.stat().st_size > 5_000, name
        assert manifest[name]["files"] == [str(png), str(pdf)]
    assert json.loads((out / "figures" / "figures.json").read_text()) == manifest
    assert not list((out / "figures").glob(".*tmp*"))


def test_fig2_points(synthetic):
    panels = synthetic[1]["fig2"]["panels"]
    (series,) = panels.values()
    numeric = [k for k in series if k.startswith("jammed")]
    assert len(numeric) == 1 and series[numeric[0]] == len(N_SIZE)
    assert "3 seeds" in numeric[0]


def test_fig3_points(synthetic):
    panels = synthetic[1]["fig3"]["panels"]
    assert set(panels) == {r"$\Delta E/E$", r"$\Delta\nu/\nu$", r"$\Delta G/G$", r"$\Delta/D$"}
    for series in panels.values():
        assert series == {"$k_S/k_N = 0.2$": len(N_SIZE), "$k_S/k_N = 1$": len(N_SIZE)}
    (series,) = synthetic[1]["fig3b"]["panels"].values()
    assert series == {"$R_{int}/R = 1.05$": len(N_SIZE), "$R_{int}/R = 1.6$": len(N_SIZE)}


@pytest.mark.parametrize(
    "name,n,failed", [("fig5", 1000, 0), ("fig6", 1000, 1), ("fig7", 1000, 0), ("fig8", 1500, 0)]
)
def test_figs_5_to_8_points(synthetic, name, n, failed):
    panels = synthetic[1][name]["panels"]
    E, nu = panels["$E/k_N$"], panels[r"Poisson ratio $\nu$"]
    num = f"numerical ($N = {n}$, 3 seeds)"
    # E/k_N: every finite ratio and the limit 0 (E/k_N is undefined at k_N = 0)
    assert E[num] == len(KS) - 1 - failed
    assert nu[num] == len(KS) - failed  # nu: both limits
    assert E["theory, eq. (17)"] == 200 and nu["theory, eq. (16)"] == 200


def test_fig9_points(synthetic):
    (series,) = synthetic[1]["fig9"]["panels"].values()
    assert series["$R_{int}/R = 1.05$ ($N = 1000$)"] == len(KS)
    assert series["$R_{int}/R = 1.3$ ($N = 1000$)"] == len(KS) - 1
    assert series["$R_{int}/R = 5$ ($N = 1500$)"] == len(KS)
    assert "theory, eq. (16)" in series and len(series) == 5


def test_plotted_values_are_the_means(synthetic, tmp_path):
    """The drawn y values equal the means over seeds (read back from the figure)."""
    from micromacro.plotting import study as plots

    out, _ = synthetic
    df = pd.read_parquet(out / "results.parquet")
    captured = {}
    orig = plots.save_figure

    def spy(fig, name, out):
        captured[name] = [(ax.get_ylabel(), c) for ax in fig.axes for c in ax.containers]
        return orig(fig, name, dataclasses.replace(out, figdir=tmp_path, formats=("png",)))

    plots.save_figure = spy
    try:
        plots.plot_study(out, formats=("png",), dpi=50)
    finally:
        plots.save_figure = orig
    ((lab, c),) = [(l, c) for l, c in captured["fig7"] if l == "$E/k_N$"]
    y = np.asarray(c.lines[0].get_ydata(), float)
    sub = df[(df["rint_ratio"] == 1.6) & (df["sweeps"] == "ks") & (df["ks_kn"] < math.inf)]
    expect = sub.groupby("ks_kn")["E_mean"].mean().to_numpy()
    assert np.allclose(y, expect)


def test_plot_cli_and_errors(synthetic, tmp_path, capsys):
    out, _ = synthetic
    assert main(["plot", str(out), "--format", "png", "--dpi", "50", "--quiet"]) == 0
    assert main(["plot", str(tmp_path / "nowhere")]) == 2
    assert "no such study output folder" in capsys.readouterr().err
    with pytest.raises(InputError):
        plot_study(tmp_path)  # a folder without results


def test_plots_from_a_real_study(tmp_path):
    from micromacro.studies import parse_study, run_study

    spec = parse_study("""
        [defaults]
        seeds = 2
        [[sweep]]
        name = "ks"
        N = [80]
        rint_ratio = [1.05, 1.6]
        ks_kn = { start = 0.1, stop = 10, num = 3, zero = true, infinity = true }
    """)
    run_study(spec, tmp_path, scheduler="synchronous", quiet=True)
    manifest = plot_study(tmp_path, formats=("png",), dpi=100)
    for name in ("fig5", "fig7", "fig9"):
        assert (tmp_path / "figures" / f"{name}.png").stat().st_size > 10_000
    assert manifest["fig7"]["panels"]["$E/k_N$"]["numerical ($N = 80$, 2 seeds)"] == 4
    assert manifest["fig7"]["panels"][r"Poisson ratio $\nu$"]["numerical ($N = 80$, 2 seeds)"] == 5
    assert manifest["fig6"]["files"] == [] and "skipped" in manifest["fig6"]


def _png_width(path) -> int:
    return int.from_bytes(path.read_bytes()[16:20], "big")


@pytest.mark.slow  # 14 s: every figure drawn twice (issue 27.5)
def test_dpi_applies_to_one_call_only(synthetic, tmp_path):
    """issue 13: plot_study rewrote a module-level DPI dict, so a setting leaked into
    later calls; now nothing in the plotting modules changes, and each call gets its dpi."""
    import copy
    import sys

    from micromacro.plotting import calibration
    from micromacro.plotting import study as plots

    out, _ = synthetic
    modules = [plots, calibration, sys.modules.get("micromacro.plotting.style", calibration)]

    def state():
        return [
            {
                k: copy.deepcopy(v)
                for k, v in vars(m).items()
                if isinstance(v, (dict, list, set)) and not k.startswith("__")
            }
            for m in modules
        ]

    before = state()
    plot_study(out, formats=("png",), dpi=40)
    assert state() == before
    w40 = _png_width(out / "figures" / "fig2.png")
    plot_study(out, formats=("png",), dpi=80)
    w80 = _png_width(out / "figures" / "fig2.png")
    assert abs(w80 / w40 - 2) < 0.05, (w40, w80)


@pytest.mark.parametrize("dpi", ["0", "-5"])
def test_bad_dpi_is_a_one_line_error(synthetic, dpi, capsys):
    """issue 14.5: --dpi 0 and --dpi -5 gave tracebacks."""
    out, _ = synthetic
    assert main(["plot", str(out), "--dpi", dpi, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "dpi must be a positive integer" in err


@pytest.mark.parametrize("dpi", [0, -5, 2.5, True, "300", float("nan")])
def test_bad_dpi_in_python(synthetic, dpi):
    out, _ = synthetic
    with pytest.raises(InputError, match="dpi must be a positive integer"):
        plot_study(out, formats=("png",), dpi=dpi)


def test_single_seed_point_has_no_error_bar(tmp_path):
    """A point of one seed has no spread (NaN from stats.summarize): no bar, not a bar of 0."""
    from micromacro.plotting import study as plots

    rng = np.random.default_rng(1)
    rows = [
        _row(n, s, 1.6, 0.2, "size", rng)
        for n, seeds in ((50, [0]), (100, [0, 1, 2]))
        for s in seeds
    ]
    pd.DataFrame(rows).to_csv(tmp_path / "results.csv", index=False)
    captured = {}
    orig = plots.save_figure

    def spy(fig, name, out):
        captured[name] = fig
        return orig(fig, name, out)

    plots.save_figure = spy
    try:
        plot_study(tmp_path, formats=("png",), dpi=30)
    finally:
        plots.save_figure = orig
    (container,) = captured["fig2"].axes[0].containers
    segments = container.lines[2][0].get_segments()
    drawn = [len(seg) > 0 for seg in segments]  # a bar of length 0 is still a segment
    assert drawn == [False, True]  # N = 50 (one seed): no bar; N = 100 (three seeds): a bar


def test_moments_figure_draws_each_ratio_and_its_shift(tmp_path):
    """Synthetic rows: ν drops by 0.01·kb at each k_S/k_N > 0; the shift panel shows it."""
    from micromacro.plotting.common import Output
    from micromacro.plotting.moments import moment_series, moments_figure

    rows = []
    for seed in (0, 1):
        for a in (0.0, 0.1, 1.0):
            for kb in (0.0, 1.0, 3.0):
                nu = 0.3 - 0.2 * a - (0.01 * kb if a > 0 else 0.0) + 0.001 * seed
                rows.append(
                    dict(
                        seed=seed,
                        N=100,
                        rint_ratio=1.2,
                        ks_kn=a,
                        kb_kn=kb,
                        kt_ks=0.0,
                        nu_mean=nu,
                        nu_affine=0.25 - 0.2 * a,
                        sweeps="m",
                    )
                )
    df = pd.DataFrame(rows)
    assert moment_series(df) == [(0.0, 0.0), (1.0, 0.0), (3.0, 0.0)]
    out = Output(tmp_path, ("png",), 50, "std")
    study = {"sweeps": [{"name": "m", "figures": ["moments"]}]}
    with style():
        moments_figure(df, study, out)
    entry = out.manifest["moments"]
    assert entry["files"] and (tmp_path / "moments.png").exists()
    shifts = entry["panels"][r"$\nu - \nu$(no moment springs)"]
    assert shifts == {"$k_B/k_N = 1$": 3, "$k_B/k_N = 3$": 3, "affine": 3}
    empty = Output(tmp_path / "e", ("png",), 50, "std")
    moments_figure(df, {"sweeps": [{"name": "m", "figures": []}]}, empty)
    assert empty.manifest["moments"]["skipped"]


def test_model_folders_are_readable_and_titles_name_the_model():
    """Issue 28.10: not ``sieve_sieve.txt-min-paper``, and the model in every title."""
    from micromacro.plotting.study import _models

    df = pd.DataFrame(
        {
            "psd": ["sieve:lab/sand.csv", "sieve:lab/sand.csv", "none", "fuller:0.5,2"],
            "area": ["min"] * 4,
            "link_rule": ["paper", "yade-cpm", "paper", "paper"],
            "kb_kn": [0.0, 0.0, 10.0, 0.0],
        }
    )
    got = {folder: title for folder, title, _ in _models(df)}
    assert got == {
        "sieve-sand_min_paper_kb0": "psd sieve:lab/sand.csv, area min, link rule paper, "
        "$k_B/k_N$ = 0",
        "sieve-sand_min_yade-cpm_kb0": "psd sieve:lab/sand.csv, area min, link rule yade-cpm, "
        "$k_B/k_N$ = 0",
        "none_min_paper_kb10": "equal spheres, area min, link rule paper, $k_B/k_N$ = 10",
        "fuller0.5-2_min_paper_kb0": "psd fuller:0.5,2, area min, link rule paper, $k_B/k_N$ = 0",
    }
    assert [f for f, _, _ in _models(df.iloc[:1])] == [""]  # one model: no folder, no title


def test_reuse_keeps_figures_of_the_same_tables_and_redraws_after_a_change(tmp_path):
    """``micromacro study``'s rerun that computed nothing keeps its figures (issue 27.3)."""
    rng = np.random.default_rng(2)
    rows = [_row(n, s, 1.6, 0.2, "size", rng) for n in (50, 100) for s in (0, 1)]
    pd.DataFrame(rows).to_csv(tmp_path / "results.csv", index=False)
    first = plot_study(tmp_path, formats=("png",), dpi=30, reuse=True)
    png = tmp_path / "figures" / "fig2.png"
    stamp = png.stat().st_mtime_ns
    assert plot_study(tmp_path, formats=("png",), dpi=30, reuse=True) == first
    assert png.stat().st_mtime_ns == stamp
    rows[0]["E_mean"] *= 1.01  # other tables: drawn again
    pd.DataFrame(rows).to_csv(tmp_path / "results.csv", index=False)
    plot_study(tmp_path, formats=("png",), dpi=30, reuse=True)
    assert png.stat().st_mtime_ns > stamp
