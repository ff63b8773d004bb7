"""Benchmark of the link rules on one network (issue 27.1): the force-based rules on the
six-column GMRES with the ``sa`` hierarchy of the ``gap`` reference against the
``paper`` rule, measured in the same run.

For each N and rule: ``micromacro.homogenize(net, 1, 0.2, solver="auto")`` is called
once to warm up, then ``--repeat`` times on the same packing (R_int/R = 1.6), the rules
taking turns, and the fastest warm call is reported (the machine may be shared): the
backend, threads, set-up s (preconditioner), iterations (forward; ``+`` adjoint for
the force-based rules), solve s (set-up included), total s (assembly + solve +
constants), and the solve and total as ratios against the ``paper`` rule of the same
N; |ΔD|/|D| = max|D − D_old|/max|D_old| against the old path (GMRES with the ``amg``
V-cycle one column at a time, :func:`~micromacro.core.solver.general.condense_general`,
on the same system; force-based rules only). ``--method bicgstab`` runs the
force-based rules on BiCGSTAB instead.

    python benchmarks/bench_rules.py --packing /tmp/pack_n10000_s1.txt
    python benchmarks/bench_rules.py --packing a.txt --packing b.txt --threads 2

Packings: ``micromacro pack --n N --seed 1 -o FILE`` (see benchmarks/bench_solver.py).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

RULES = ("paper", "gap", "yade-cpm", "yade-cpm-noratchet", "yade-cohfrict")
FORCE_BASED = {"yade-cpm", "yade-cpm-noratchet", "yade-cohfrict"}


def _old_D(net, kn: float, ks: float, positions: np.ndarray, fixed: int, rtol: float):
    """D_e of the old path (per-column GMRES + amg V-cycle) on the same system, and its time."""
    from micromacro.core import link_systems
    from micromacro.core.solver.general import condense_general

    rule, ref = link_systems.systems_of(net, kn, ks, "symmetric")
    t0 = time.perf_counter()
    D, _ = condense_general(rule, fixed, ref.K_uu, rtol=rtol, positions=positions, warn=False)
    return D, time.perf_counter() - t0


def rows(
    p, rules: list[str], threads: int | None, method: str | None, rtol: float, repeat: int,
    old: bool = True,
):  # fmt: skip
    """Per rule: one warm-up call, then ``repeat`` rounds over all rules (so a change of
    load on a shared machine hits every rule alike); the row of each rule's fastest call."""
    import micromacro as mm
    from micromacro.core.homogenization import _check_network
    from micromacro.core.solver import nonsymmetric

    if method:
        nonsymmetric.METHOD = method
    kw = dict(solver="auto", positions=p.positions, threads=threads, rtol=rtol)
    nets = {rule: mm.links(p, 1.6, link_rule=rule) for rule in rules}
    for net in nets.values():
        mm.homogenize(net, 1.0, 0.2, **kw)
    best: dict[str, tuple[float, object]] = {rule: (np.inf, None) for rule in rules}
    for _ in range(repeat):
        for rule, net in nets.items():
            t0 = time.perf_counter()
            call = mm.homogenize(net, 1.0, 0.2, **kw)
            took = time.perf_counter() - t0
            if took < best[rule][0]:
                best[rule] = (took, call)
    for rule, (total, res) in best.items():
        net = nets[rule]
        sv = res.solver
        its = f"{max(sv['iterations'])}"
        if rule in FORCE_BASED:
            its += f"+{max(sv['adjoint_iterations'])}"
        row = dict(
            N=net.n_particles,
            rule=rule,
            backend=sv.get("backend", sv["name"]),
            threads=sv.get("threads", 1),
            setup=sv.get("t_setup", 0.0),
            its=its,
            solve=res.timings["solve"],
            total=total,
            dD=None,
            t_old=None,
        )
        if old and rule in FORCE_BASED:
            fixed = _check_network(net, "symmetric", None)
            D_old, row["t_old"] = _old_D(net, 1.0, 0.2, p.positions, fixed, rtol)
            row["dD"] = float(np.abs(res.D - D_old).max() / np.abs(D_old).max())
        yield row


def main(argv: list[str] | None = None) -> None:
    import micromacro as mm

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--packing", action="append", required=True, help="packing file(s)")
    ap.add_argument("--rules", default=",".join(RULES))
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--method", choices=("gmres", "bicgstab"), default=None)
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--repeat", type=int, default=3, help="warm calls per rule (fastest kept)")
    ap.add_argument("--no-old", action="store_true", help="skip the old per-column GMRES path")
    args = ap.parse_args(argv)
    head = (
        f"{'N':>7} {'rule':<19} {'backend':<7} {'thr':>3} {'set-up':>7} {'its':>6} "
        f"{'solve':>7} {'total':>7} {'solve/p':>7} {'total/p':>7} {'old s':>7} {'|dD|/|D|':>9}"
    )
    print(head)
    for path in args.packing:
        p = mm.read_packing(path)
        ref = None
        rules = args.rules.split(",")
        if "paper" in rules:  # first: the reference of the ratios
            rules = ["paper"] + [r for r in rules if r != "paper"]
        for r in rows(p, rules, args.threads, args.method, args.rtol, args.repeat, not args.no_old):
            ref = r if r["rule"] == "paper" else ref
            ratio_s = f"{r['solve'] / ref['solve']:7.2f}" if ref else f"{'-':>7}"
            ratio_t = f"{r['total'] / ref['total']:7.2f}" if ref else f"{'-':>7}"
            old = f"{r['t_old']:7.2f}" if r["t_old"] is not None else f"{'-':>7}"
            dD = f"{r['dD']:9.1e}" if r["dD"] is not None else f"{'-':>9}"
            print(
                f"{r['N']:>7} {r['rule']:<19} {r['backend']:<7} {r['threads']:>3} "
                f"{r['setup']:7.2f} {r['its']:>6} {r['solve']:7.2f} {r['total']:7.2f} "
                f"{ratio_s} {ratio_t} {old} {dD}",
                flush=True,
            )


if __name__ == "__main__":
    main()
