"""Tests of micromacro.generate.compaction.pack (issue 3): jammed band, overlaps, isostaticity,
fraction mode, reproducibility, small N, bad input."""

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from micromacro import __version__, parallel
from micromacro.errors import InputError
from micromacro.generate import cells, kernels, system, threads
from micromacro.generate.compaction import OVERLAP_TOLERANCE, pack
from micromacro.generate.quality import quality_report

PHI_BAND = (0.63, 0.645)


def min_distance(p):
    """Smallest centre distance over all periodic images (brute force for small cells)."""
    x, C = p.positions, p.cell.edge
    if 2.2 * p.radius * 2 < C:
        d, _ = cKDTree(x, boxsize=C).query(x, k=2)
        return float(d[:, 1].min())
    r = np.arange(-2, 3)
    shifts = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3) * C
    d = x[None, :, None, :] + shifts[None, None] - x[:, None, None, :]
    dist = np.linalg.norm(d, axis=-1)
    n = p.n
    dist[np.arange(n), np.arange(n), len(shifts) // 2] = np.inf
    return float(dist.min())


@pytest.fixture(scope="module")
def jammed500():
    return {seed: pack(500, seed=seed) for seed in (0, 1, 2)}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_jammed_band_overlap_isostatic(jammed500, seed):
    p = jammed500[seed]
    assert p.n == 500 and p.radius == 1.0
    assert PHI_BAND[0] <= p.packing_fraction <= PHI_BAND[1]
    overlap = 2.0 - min_distance(p)
    assert overlap < OVERLAP_TOLERANCE
    rep = quality_report(p)
    assert rep["max_overlap_R"] < OVERLAP_TOLERANCE
    assert abs(rep["coordination_nonrattlers"] - 6.0) <= 0.3
    assert rep["rattler_fraction"] < 0.1
    assert p.meta["jammed"] is True


def test_meta_records_provenance(jammed500):
    m = jammed500[1].meta
    assert m["seed"] == 1 and m["protocol"] == "jam" and m["version"] == __version__
    assert m["options"]["phi_start"] == 0.70 and m["overlap_tolerance"] == OVERLAP_TOLERANCE


def test_same_seed_identical_other_seed_different(jammed500):
    again = pack(500, seed=1)
    assert np.array_equal(again.positions, jammed500[1].positions)
    assert again.cell == jammed500[1].cell
    assert not np.array_equal(jammed500[0].positions, jammed500[1].positions)


def test_fraction_mode_exact_and_no_overlap():
    p = pack(500, seed=4, fraction=0.60)
    assert abs(p.packing_fraction - 0.60) <= 0.002
    assert min_distance(p) >= 2.0  # zero overlaps, not just below tolerance
    assert p.meta["fraction_target"] == 0.60
    assert pack(500, seed=4, fraction=0.60).positions.tobytes() == p.positions.tobytes()


def test_radius_scales_the_packing():
    a = pack(60, seed=3)
    b = pack(60, seed=3, radius=2.5)
    assert b.radius == 2.5
    assert math.isclose(a.packing_fraction, b.packing_fraction, rel_tol=1e-12)
    np.testing.assert_allclose(b.positions, 2.5 * a.positions, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("n", [2, 3, 5, 12, 40])
def test_small_n_gives_valid_packing(n):
    p = pack(n, seed=7)
    assert p.n == n
    assert 2.0 - min_distance(p) < OVERLAP_TOLERANCE
    assert 0.4 < p.packing_fraction <= math.pi / math.sqrt(18.0)


def test_small_n_fraction_mode():
    p = pack(8, seed=1, fraction=0.5)
    assert abs(p.packing_fraction - 0.5) < 1e-12
    assert min_distance(p) >= 2.0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(n=1), "N must be"),
        (dict(n=0), "N must be"),
        (dict(n=2.5), "N must be"),
        (dict(n="100"), "N must be"),
        (dict(n=10, radius=0.0), "radius"),
        (dict(n=10, radius=-1.0), "radius"),
        (dict(n=10, radius=float("nan")), "radius"),
        (dict(n=10, fraction=0.0), "fraction"),
        (dict(n=10, fraction=-0.1), "fraction"),
        (dict(n=10, fraction=0.75), "0.645"),
        (dict(n=10, fraction=0.70), "0.645"),
        (dict(n=10, protocol="nope"), "protocol"),
        (dict(n=10, seed=-1), "seed"),
        (dict(n=10, seed=1.5), "seed"),
        (dict(n=10, bogus=1), "unknown option"),
        (dict(n=10, ftol_share=-0.1), "ftol_share"),
        (dict(n=10, ftol_share=1.0), "ftol_share"),
        (dict(n=10, threads=0), "threads"),
        (dict(n=10, threads=1.5), "threads"),
    ],
)
def test_bad_input(kwargs, match):
    with pytest.raises(InputError, match=match):
        pack(**kwargs)


@pytest.mark.parametrize("kwargs", [dict(n=10**12), dict(n=10**12, psd="uniform:0.3")])
def test_a_packing_larger_than_the_memory_is_refused_before_any_work(kwargs):
    """pack(10**9) grew until the kernel's out-of-memory killer stopped it."""
    from micromacro.util import physical_memory

    if physical_memory() is None:
        pytest.skip("the OS does not report its memory")
    with pytest.raises(InputError, match=r"needs about .* GiB of memory to pack"):
        pack(**kwargs)


@pytest.mark.slow
def test_thread_count_does_not_change_the_result():
    """Forces, FIRE sums and neighbour search run in NCHUNK fixed chunks: 1 or 2 threads
    give the same trajectory bit for bit (the cell-list path, L >= 3 cutoffs)."""
    import numba

    a = pack(700, seed=4, threads=1)
    b = pack(700, seed=4, threads=2)
    assert np.array_equal(a.positions, b.positions) and a.cell == b.cell
    assert a.meta["steps"] == b.meta["steps"]
    assert b.meta["threads"] == min(2, numba.config.NUMBA_NUM_THREADS)


def test_progress_bar_does_not_change_the_result(capsys):
    a = pack(300, seed=8, progress=True)
    b = pack(300, seed=8, progress=False)
    assert "pack N=300" in capsys.readouterr().err  # the bar went to stderr
    assert np.array_equal(a.positions, b.positions) and a.cell == b.cell


@pytest.mark.parametrize(
    "n, phi, cutoff",
    [
        pytest.param(3000, 0.64, 2.15, marks=pytest.mark.slow),  # 13 s
        (400, 0.70, 2.3),
        (60, 0.60, 2.3),
        (30, 0.60, 2.3),
    ],
)
def test_cell_list_finds_exactly_the_kdtree_pairs(n, phi, cutoff):
    from micromacro.generate.cells import _pairs

    rng = np.random.default_rng(5)
    L = (n * 4.0 * math.pi / 3.0 / phi) ** (1.0 / 3.0)
    x = rng.random((n, 3)) * L
    pi, pj, sh = _pairs(x, L, np.ones(n), cutoff - 2.0)  # cell list (L >= 3 cutoff) or tree
    assert pi.dtype == np.int32 and pj.dtype == np.int32 and sh.dtype == np.int8
    d = x[pj] - x[pi] + sh * L
    assert np.all(np.einsum("pc,pc->p", d, d) < cutoff**2)
    ref = cKDTree(x, boxsize=L).query_pairs(cutoff, output_type="ndarray")
    got = np.stack([np.minimum(pi, pj), np.maximum(pi, pj)], 1)
    assert len(pi) == len(ref)
    assert set(map(tuple, got.tolist())) == set(map(tuple, ref.tolist()))
    assert np.all(np.diff(pi) >= 0)  # sorted by i: the force loop walks particles in order


def test_sort_pairs_is_a_stable_permutation():
    from micromacro.generate.cells import _sort_pairs

    rng = np.random.default_rng(2)
    pi = rng.integers(0, 50, 400).astype(np.int32)
    pj = np.arange(400, dtype=np.int32)  # tags the original position
    sh = rng.integers(-1, 2, (400, 3)).astype(np.int8)
    qi, qj, qs = _sort_pairs(50, pi, pj, sh)
    order = np.argsort(pi, kind="stable")
    assert (
        np.array_equal(qi, pi[order])
        and np.array_equal(qj, pj[order])
        and np.array_equal(qs, sh[order])
    )


@pytest.mark.slow
def test_checkpoint_resume_is_bit_identical(tmp_path, monkeypatch, capsys):
    """A jamming search killed mid-way and resumed from its checkpoint ends in the same
    packing as an uninterrupted run (and as a run without checkpoint)."""
    ref = pack(800, seed=6)
    ck = tmp_path / "state.npz"
    calls = {"n": 0}
    original = system._System.minimize

    def dying(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 4:  # after the first minimisation and two search rounds
            raise KeyboardInterrupt
        return original(self, *a, **k)

    monkeypatch.setattr(system._System, "minimize", dying)
    with pytest.raises(KeyboardInterrupt):
        pack(800, seed=6, checkpoint=str(ck))
    assert ck.exists()
    counted = {"n": 0}

    def counting(self, *a, **k):
        counted["n"] += 1
        return original(self, *a, **k)

    monkeypatch.setattr(system._System, "minimize", counting)
    resumed = pack(800, seed=6, checkpoint=str(ck))
    assert "resumed from" in capsys.readouterr().err
    resumed_calls = counted["n"]
    counted["n"] = 0
    pack(800, seed=6)
    assert resumed_calls == counted["n"] - 3  # the three finished minimisations were not redone
    assert np.array_equal(resumed.positions, ref.positions) and resumed.cell == ref.cell
    assert (
        resumed.meta["steps"] == ref.meta["steps"] and resumed.meta["rounds"] == ref.meta["rounds"]
    )
    # the time of the interrupted process (up to its last checkpoint) is counted in the total
    assert resumed.meta["time_total_s"] > resumed.meta["time_s"]
    assert ref.meta["time_total_s"] == ref.meta["time_s"]
    # a checkpoint of other inputs is ignored (and says so), not resumed
    other = pack(800, seed=7, checkpoint=str(ck))
    assert not np.array_equal(other.positions, ref.positions)
    assert np.array_equal(other.positions, pack(800, seed=7).positions)


def test_verlet_list_stays_exact_during_fire():
    """Between rebuilds (two largest displacements < skin) the list holds every touching
    pair: forces from the list equal forces from a fresh list, at every checked step."""
    rng = np.random.default_rng(2)
    n, phi = 600, 0.70
    L = (n * 4.0 * math.pi / 3.0 / phi) ** (1.0 / 3.0)
    sysm = system._System(rng.random((n, 3)) * L, L, skin=0.3)
    sysm._rebuild(sysm.rad)
    checked = 0
    for _ in range(40):
        st = np.array([0.05, kernels.FIRE[0], 0.0, 0.0] + list(kernels.FIRE))
        pi, pj, sh = sysm.pairs
        status = kernels._fire(
            sysm.x,
            sysm.v,
            sysm.F,
            sysm.ref,
            sysm.L,
            sysm.rad,
            sysm.mass,
            pi,
            pj,
            sh,
            *sysm.plan,
            0.5 * sysm.skin,
            0.0,
            0.0,
            0,
            25,
            st,
            0.5,
        )
        # the list expires exactly when the two largest displacements reach the skin
        moved = kernels._displacement_bound(sysm.x, sysm.ref, kernels.NCHUNK)
        assert (moved > sysm.skin) if status == 1 else (moved <= sysm.skin)
        F_list = np.empty_like(sysm.x)
        e_list = kernels._forces(sysm.x, sysm.L, sysm.rad, pi, pj, sh, F_list)
        F_new = np.empty_like(sysm.x)
        xw = sysm.x.copy()  # _pairs wraps its input into the cell
        fresh = cells._pairs(xw, sysm.L, sysm.rad, 0.0)
        e_new = kernels._forces(xw, sysm.L, sysm.rad, *fresh, F_new)
        assert e_list[3] == e_new[3]  # same number of touching pairs
        np.testing.assert_allclose(F_list, F_new, rtol=0, atol=1e-12)
        checked += 1
        if status == 1:
            sysm._rebuild(sysm.rad)
    assert checked == 40 and sysm.rebuilds > 3  # the list did expire and get rebuilt


def test_rms_stop_of_the_first_minimisation():
    """FIRE stops at rms |F| < rtol (first minimisation), not before, and earlier than
    with the max-force criterion alone."""
    rng = np.random.default_rng(5)
    n, phi = 800, 0.70
    L = (n * 4.0 * math.pi / 3.0 / phi) ** (1.0 / 3.0)
    x0 = rng.random((n, 3)) * L
    ftol, rtol = 3e-4, 3e-4
    strict = system._System(x0.copy(), L, skin=0.3).minimize(1.0, ftol, 10**6)
    loose_sys = system._System(x0.copy(), L, skin=0.3)
    loose = loose_sys.minimize(1.0, ftol, 10**6, rtol=rtol)
    rms = float(np.sqrt((loose_sys.F**2).sum(1).mean()))
    assert strict["converged"] and loose["converged"]
    assert rms < rtol < loose["residual"]  # stopped by the rms criterion
    assert loose["steps"] < strict["steps"]
    assert strict["residual"] < ftol


def test_fire_kick_is_force_over_mass():
    """With FIRE masses (unequal spheres) the first step from rest moves each sphere by
    dt²·F/m: two overlapping spheres of masses 1 and 4 move apart in the ratio 4 : 1,
    and with unit masses symmetrically."""
    x0 = np.array([[4.0, 5.0, 5.0], [5.5, 5.0, 5.0]])
    moved = {}
    for mass in (None, np.array([1.0, 4.0])):
        sysm = system._System(x0.copy(), 10.0, skin=0.3, mass=mass)
        sysm.minimize(1.0, 0.0, 1)
        moved[mass is None] = (sysm.x - x0)[:, 0]
    assert moved[True][0] == pytest.approx(-moved[True][1], rel=1e-12)
    assert moved[False][0] == pytest.approx(-4.0 * moved[False][1], rel=1e-12)
    assert moved[False][0] < 0.0 < moved[False][1]


def test_polydisperse_masses_only_for_unequal_radii():
    """Equal radii and gradings within a size ratio of 2 keep unit masses (equal-sphere
    packings bit-identical); wider ones get m = max(1, r / 2 r_min); only unequal radii
    stop search rounds on rms |F|."""
    from micromacro.generate import protocols

    assert system.polydisperse_masses(None) is None
    assert system.polydisperse_masses(np.ones(5)) is None
    assert system.polydisperse_masses(np.array([1.0, 1.9, 2.0])) is None
    rad = np.array([1.0, 5.0, 1.7, 3.0])
    assert np.array_equal(system.polydisperse_masses(rad), [1.0, 2.5, 1.0, 1.5])
    assert np.array_equal(system.polydisperse_masses(2.0 * rad), [1.0, 2.5, 1.0, 1.5])
    from micromacro.generate.compaction import PROTOCOLS

    assert protocols._Controls(100, PROTOCOLS["jam"], 1.0).rms_search == 0.0
    c = protocols._Controls(100, PROTOCOLS["jam"], protocols.overlap_scale(rad))
    assert c.rms_search == protocols.RMS_SEARCH > 0.0


@pytest.mark.parametrize("nover", [8, pytest.param(800, marks=pytest.mark.slow)])
def test_share_stop_lets_a_few_particles_stay_above_ftol(nover):
    """With ``nover`` FIRE stops once at most nover particles have |F| >= ftol and all
    have |F| < FTOL_CAP·ftol (nover = n: the cap alone decides), not a step before, and
    earlier than the max-force criterion."""
    rng = np.random.default_rng(6)
    n, phi = 800, 0.70
    L = (n * 4.0 * math.pi / 3.0 / phi) ** (1.0 / 3.0)
    x0 = rng.random((n, 3)) * L
    ftol = 3e-4
    strict = system._System(x0.copy(), L, skin=0.3).minimize(1.0, ftol, 10**6)
    share_sys = system._System(x0.copy(), L, skin=0.3)
    share = share_sys.minimize(1.0, ftol, 10**6, nover=nover)
    f = np.sqrt((share_sys.F**2).sum(1))
    assert strict["converged"] and share["converged"]
    assert strict["residual"] < ftol
    assert 0 < (f >= ftol).sum() <= nover
    assert f.max() < kernels.FTOL_CAP * ftol
    assert share["steps"] < strict["steps"]
    early = system._System(x0.copy(), L, skin=0.3).minimize(
        1.0, ftol, share["steps"] - 1, nover=nover
    )
    assert not early["converged"]


@pytest.mark.slow
def test_progress_ticks_keep_their_clock_through_list_rebuilds():
    """The progress callback fires every `chunk` FIRE steps even when the Verlet list is
    rebuilt more often than that (first minimisation), and does not change the result."""
    rng = np.random.default_rng(3)
    n, phi = 600, 0.70
    L = (n * 4.0 * math.pi / 3.0 / phi) ** (1.0 / 3.0)
    x0 = rng.random((n, 3)) * L
    ticked = system._System(x0.copy(), L, skin=0.3)
    ticks = []
    ticked.tick = lambda steps, residual: ticks.append(steps)
    res = ticked.minimize(1.0, 3e-4, 10**6, chunk=50)
    plain = system._System(x0.copy(), L, skin=0.3)
    res_plain = plain.minimize(1.0, 3e-4, 10**6)
    assert ticked.rebuilds > res["steps"] // 50  # rebuilt more often than it ticked
    assert ticks == list(range(50, res["steps"] + 1, 50))
    assert res["steps"] == res_plain["steps"] and np.array_equal(ticked.x, plain.x)


def test_default_threads_follow_idle_cores(monkeypatch, capsys):
    """Two threads only on two idle cores: a busy core would stall every FIRE barrier."""
    import os

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    monkeypatch.setattr(parallel, "other_load", lambda: 0.2)
    assert threads._default_threads(20_000, progress=True) == 2
    assert threads._default_threads(1000, progress=True) == 1  # small: not worth a thread
    monkeypatch.setattr(parallel, "other_load", lambda: 1.9)
    assert threads._default_threads(20_000, progress=True) == 1
    assert "machine busy (load 1.9 on 2 cores)" in capsys.readouterr().err
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0}, raising=False)
    monkeypatch.setattr(parallel, "other_load", lambda: 0.0)
    assert threads._default_threads(20_000, progress=True) == 1


def test_other_load_ignores_a_job_that_has_ended(monkeypatch):
    """Load = min(1-minute average, processes runnable now besides this one)."""
    import os

    monkeypatch.setattr(os, "getloadavg", lambda: (1.6, 1.2, 0.9))
    assert parallel.other_load("1.60 1.20 0.90 1/118 30243\n") == 0.0  # only this process runs
    assert parallel.other_load("1.60 1.20 0.90 3/118 30243\n") == 1.6  # two others run
    monkeypatch.setattr(os, "getloadavg", lambda: (0.3, 0.2, 0.1))
    assert parallel.other_load("0.30 0.20 0.10 2/118 30243\n") == 0.3  # a short-lived one
    assert parallel.other_load("garbled") == 0.3  # falls back to the load average


@pytest.mark.parametrize("shuffle", [False, True])
def test_owner_computes_forces_equal_the_serial_forces(shuffle):
    """Each chunk adds the forces of the particles it owns; cross pairs (j owned by the
    other chunk) go through slots. Shuffled particles make about half the pairs cross."""
    rng = np.random.default_rng(5)
    n, phi = 3000, 0.66
    L = (n * 4.0 * math.pi / 3.0 / phi) ** (1.0 / 3.0)
    x = rng.random((n, 3)) * L
    x = x[cells._spatial_sort(x, L)]
    if shuffle:
        x = x[rng.permutation(n)]
    ones = np.ones(n)
    pi, pj, sh = cells._pairs(x, L, ones, 0.3)
    pp, cs = kernels._chunk_plan(n, pi, pj, kernels.NCHUNK)
    assert pp[0] == 0 and pp[-1] == len(pi)  # every pair belongs to one chunk
    share = cs[-1] / len(pi)
    assert (share > 0.3) if shuffle else (0 < share < 0.1)
    F = np.full_like(x, np.nan)
    L = np.full(3, L)  # the kernels take the box edges
    kernels._forces_owned(
        x, L, ones, pi, pj, sh, F, pp, cs, np.empty(cs[-1], np.int32), np.empty((cs[-1], 3))
    )
    F_ref = np.empty_like(x)
    kernels._forces(x, L, ones, pi, pj, sh, F_ref)
    assert np.abs(F_ref).max() > 0.1  # overlapping start: forces are not trivially zero
    np.testing.assert_allclose(F, F_ref, rtol=0, atol=1e-12)


def test_adapted_skin_follows_the_motion():
    base = 0.15
    assert system._adapted_skin(base, 10_000, base) == base  # slow: the base skin
    assert system._adapted_skin(base, 1, base) == system.SKIN_MAX  # fast: capped
    s = system._adapted_skin(0.4, 40, base)  # in between: √(c·u)
    assert s == pytest.approx(math.sqrt(system.SKIN_COST * 0.4 / 40))
    assert base < s < system.SKIN_MAX


def test_lists_with_adapted_skins_stay_exact(monkeypatch):
    """minimize() rebuilds with skins adapted to the motion: the list in use at the end
    gives the forces of a fresh list, and the adaptation did pick larger skins."""
    cutoffs = []
    orig = system._pairs

    def spy(x, L, rad, skin):
        cutoffs.append(2.0 * rad.max() + skin)
        return orig(x, L, rad, skin)

    monkeypatch.setattr(system, "_pairs", spy)
    rng = np.random.default_rng(3)
    n, phi = 2000, 0.70
    L = (n * 4.0 * math.pi / 3.0 / phi) ** (1.0 / 3.0)
    sysm = system._System(rng.random((n, 3)) * L, L, skin=0.15)
    res = sysm.minimize(1.0, 1e-12, 400)
    assert res["steps"] == 400 and sysm.rebuilds > 3
    assert cutoffs[0] == 2.15 and max(cutoffs) > 2.3 and max(cutoffs) <= 2.0 + system.SKIN_MAX
    F_list = np.empty_like(sysm.x)
    kernels._forces(sysm.x, sysm.L, sysm.rad, *sysm.pairs, F_list)
    xw = sysm.x.copy()
    F_new = np.empty_like(sysm.x)
    kernels._forces(xw, sysm.L, sysm.rad, *orig(xw, sysm.L, sysm.rad, 0.0), F_new)
    np.testing.assert_allclose(F_list, F_new, rtol=0, atol=1e-12)


def test_changed_code_version_does_not_resume_a_stale_checkpoint(tmp_path, monkeypatch, capsys):
    """The checkpoint key holds the packing stage's code hash (issue 13): a checkpoint
    written by other code is ignored, and the run gives the packing of a fresh start."""
    from micromacro.generate import checkpoint as ckmod
    from micromacro.provenance import code_version

    ck = tmp_path / "state.npz"
    original = system._System.minimize
    calls = {"n": 0}

    def dying(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return original(self, *a, **k)

    monkeypatch.setattr(system._System, "minimize", dying)
    with pytest.raises(KeyboardInterrupt):
        pack(400, seed=2, checkpoint=str(ck))
    monkeypatch.setattr(system._System, "minimize", original)
    assert ck.exists()
    capsys.readouterr()
    monkeypatch.setattr(ckmod, "code_version", lambda stage: code_version(stage) + "-edited")
    stale = pack(400, seed=2, checkpoint=str(ck))
    err = capsys.readouterr().err
    assert "resumed from" not in err and "written for other code" in err
    assert np.array_equal(stale.positions, pack(400, seed=2).positions)


@pytest.mark.parametrize("max_steps", [0, 10])
def test_too_few_steps_is_an_error_not_a_jammed_packing(max_steps):
    """max_steps = 0 wrote a phi = 0.012 packing marked jammed; 10 gave a traceback."""
    with pytest.raises(InputError, match="max_steps"):
        pack(300, seed=1, max_steps=max_steps)


@pytest.mark.parametrize(
    "option, value",
    [
        ("dt_max", 0.0),
        ("dt_max", -1.0),
        ("overlap_target", 0.0),
        ("max_overlap", -1.0),
        ("skin", -1.0),
        ("skin_jammed", 0.0),
        ("ftol_rel", 0.0),
        ("decompress", 1.5),
        ("max_rounds", 0),
        ("phi_start", float("inf")),
    ],
)
def test_options_are_checked_against_their_meaning(option, value):
    with pytest.raises(InputError, match=f"option {option}"):
        pack(50, **{option: value})


@pytest.mark.parametrize("radius", [1e-300, 1e300, True])
def test_radius_outside_the_representable_range(radius):
    with pytest.raises(InputError, match="radius"):
        pack(20, radius=radius)


def test_search_warning_only_above_the_aim():
    """A fallback state jammed below the aimed overlap is no reason to warn (issue 14.9:
    "stopped at 8.61e-07 R (target 5e-06 R)"); one above the band, or none jammed, is."""
    from micromacro.generate.protocols import _Search, _search_warning

    res = {"mean_overlap": 8.61e-7}
    jammed = _Search(0.64, 5e-8, 5e-6, res, rounds=60, hi_state=("x", 1.0, 0.64, res))
    assert _search_warning(jammed, res, 2000) is None
    high = {"mean_overlap": 2e-5}
    assert "2e-05 R (target 5e-06 R)" in _search_warning(jammed, high, 2000)
    unjammed = _Search(0.64, 5e-8, 5e-6, res, rounds=60)
    assert "without a jammed state" in _search_warning(unjammed, res, 2000)
    assert _search_warning(unjammed, res, 50) is None  # small N: jamming is history-dependent


def test_max_rounds_fallback_is_jammed_and_warns():
    with pytest.warns(UserWarning, match="jamming search stopped after 2 rounds"):
        p = pack(200, seed=3, max_rounds=2)
    assert p.meta["jammed"] is True and p.meta["target_reached"] is False


@pytest.mark.slow
def test_threading_layer_that_does_not_spin():
    """TBB spins at every barrier and on exit (issue 14.4): it comes last; OpenMP's
    workers wait passively unless the user said otherwise."""
    import os

    import numba

    assert numba.config.THREADING_LAYER_PRIORITY[-1] == "tbb"
    assert os.environ.get("OMP_WAIT_POLICY")
    pack(300, seed=1, threads=2)
    assert numba.threading_layer() in ("omp", "workqueue")
