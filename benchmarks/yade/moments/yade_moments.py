# ruff: noqa: F821
"""D_e of a periodic packing with CohFrict's moment law, measured with YADE.

Run (one core, from benchmarks/yade/moments):

    yade -n -x -j1 yade_moments.py PACKING.txt KS_KN KB_KN KT_KS RATCHET OUT.json

The link laws, the relaxation and the stress measurement are those of
``../yade_stiffness.py`` (executed here without its ``main()``; law ``cohfrict``: kn =
k_N A/L0, ks = k_S A/L0, A = pi min(R)^2, unp = the initial penetration depth). In
addition every interaction gets ``momentRotationLaw = True`` (CohFrictPhys, total form,
``Law2_ScGeom6D_CohFrictPhys_CohesionMoment``) with the moment stiffnesses of
micromacro's moment springs,

    kr = k_B I/L0, ktw = k_T J/L0,  I = A^2/(4 pi), J = A^2/(2 pi),
    k_B = KB_KN * k_N, k_T = KT_KS * k_S,

set per interaction after step 0 (YADE's Ip2 would set kr = alphaKr R1 R2 ks and ktw =
alphaKtw R1 R2 ks from its own ks at creation). Inertias are raised by the moment
stiffnesses so that the time step stays stable.
"""

import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(sys.argv[0] if sys.argv[0].endswith(".py") else "."))
with open(os.path.join(HERE, "..", "yade_stiffness.py")) as fh:
    source = fh.read().rsplit("\nmain()", 1)[0]
exec(compile(source, "yade_stiffness.py", "exec"))  # read_packing, build, load, stress, ...


def set_moments(ks_kn, kb_kn, kt_ks):
    """momentRotationLaw with kr = k_B I/L0, ktw = k_T J/L0 on every interaction."""
    extra = [0.0] * len(O.bodies)
    for i in O.interactions:
        r1, r2 = O.bodies[i.id1].shape.radius, O.bodies[i.id2].shape.radius
        length0 = r1 + r2 - i.geom.penetrationDepth
        area = math.pi * min(r1, r2) ** 2
        inertia = area * area / (4.0 * math.pi)
        i.phys.momentRotationLaw = True
        i.phys.kr = kb_kn * 1.0 * inertia / length0
        i.phys.ktw = kt_ks * ks_kn * 2.0 * inertia / length0
        for a in (i.id1, i.id2):
            extra[a] += i.phys.kr + i.phys.ktw
    for b in O.bodies:
        b.state.inertia = b.state.inertia + Vector3(1, 1, 1) * (MASS * extra[b.id])


def measure(eps=1e-5):
    """D_e by central differences of the relaxed stress (as yade_stiffness.main)."""
    O.saveTmp("ref")
    dS = [[0.0] * 6 for _ in range(6)]
    dE = [[0.0] * 6 for _ in range(6)]
    log = []
    for c in range(6):
        res = {}
        for sign in (1, -1):
            O.loadTmp("ref")
            steps, r = load(c, sign * eps)
            res[sign] = (stress()[0], strain())
            log.append({"component": c, "sign": sign, "steps": steps, "residual": r})
            print(f"column {c} sign {sign:+d}: {steps} steps, residual {r:.2e}", flush=True)
        for k in range(6):
            dS[k][c] = res[1][0][k] - res[-1][0][k]
            dE[k][c] = res[1][1][k] - res[-1][1][k]
    return solve(dS, dE), log


def run():
    path, ks_kn, kb_kn, kt_ks, ratchet, out = sys.argv[1:7]
    ks_kn, kb_kn, kt_ks, ratchet = float(ks_kn), float(kb_kn), float(kt_ks), int(ratchet)
    t0 = time.time()
    cell = build(path, "cohfrict", ks_kn, ratchet, 1.5)
    set_moments(ks_kn, kb_kn, kt_ks)
    links = link_list()
    D, log = measure()
    data = {
        "yade_version": version,
        "packing": os.path.basename(path),
        "law": "cohfrict+momentRotationLaw",
        "ks_kn": ks_kn,
        "kb_kn": kb_kn,
        "kt_ks": kt_ks,
        "kn": 1.0,
        "avoidGranularRatcheting": bool(ratchet),
        "interactionDetectionFactor": 1.5,
        "cell": cell,
        "n": len(O.bodies),
        "D": D,
        "links": links,
        "log": log,
        "seconds": time.time() - t0,
    }
    with open(out, "w") as fh:
        json.dump(data, fh)
    print(f"{len(links)} links, {time.time() - t0:.0f} s")


run()
