# ruff: noqa: F821
"""D_e of a periodic packing measured with YADE (dynamic relaxation, Love–Weber stress).

Run (one core):

    yade -n -x -j1 yade_stiffness.py PACKING.txt LAW KS_KN RATCHET OUT.json [F] [EPS]

LAW is ``cpm`` (CpmMat, young = k_N = 1, poisson = k_S/k_N, unbreakable) or ``cohfrict``
(CohFrictMat; kn = k_N A/L0, ks = k_S A/L0, A = pi min(R)^2 and unp = the initial
penetration depth set on every interaction after step 0, momentRotationLaw False).
RATCHET is 1 or 0 (Ig2 ``avoidGranularRatcheting``). F is the interactionDetectionFactor
(default 1.5), EPS the strain amplitude (default 1e-5).

Links are created in step 0 with Ig2 interactionDetectionFactor = Bo1 aabbEnlargeFactor = F
(the integrator is disabled in that step, so nothing moves), then both are reset to 1. For
each Voigt component (xx, yy, zz, yz, zx, xy; engineering shear) the cell is strained by
+EPS and by -EPS from the saved reference state through ``O.cell.velGrad`` (symmetric, over
RAMP steps), the packing is relaxed with NewtonIntegrator damping to static equilibrium
(largest |F_i| and |T_i|/R_i below TOL times the mean link force; masses and inertias are
scaled to the link stiffnesses so that one time step DT is stable for all particles, which
does not change the static equilibrium) and the stress is
``utils.getStress()`` symmetrised. D_e = dS dE^-1 with the strains read back from
``O.cell.trsf`` (central differences: the quadratic terms cancel).
"""

import json
import math
import os
import sys
import time

from yade import utils

RAMP = 50  # steps of the strain ramp
TOL = 2e-9  # equilibrium: max(|F|, |T|/R) / mean link force (round-off floor ~3e-10)
CHUNK = 200  # steps between equilibrium checks
MAX_STEPS = 100000
MASS = 1.0  # mass = MASS * sum of link stiffnesses (see scale_masses)
DT = 0.5
VOIGT = ((0, 0), (1, 1), (2, 2), (1, 2), (2, 0), (0, 1))
BIG = 1e30


def read_packing(path):
    cell, rows = None, []
    with open(path) as fh:
        for line in fh:
            if line.startswith("#"):
                if line[1:].strip().startswith("cell"):
                    cell = float(line.split()[2])
                continue
            if line.strip():
                rows.append([float(v) for v in line.split()])
    return cell, rows


def build(path, law, ks_kn, ratchet, f):
    cell, rows = read_packing(path)
    O.reset()
    O.periodic = True
    O.cell.setBox(cell, cell, cell)
    if law == "cpm":
        mat = CpmMat(
            young=1.0,
            poisson=ks_kn,
            density=1.0,
            sigmaT=BIG,
            epsCrackOnset=BIG,
            relDuctility=BIG,
            neverDamage=True,
            frictionAngle=0.5,
        )
        ig2 = Ig2_Sphere_Sphere_ScGeom(interactionDetectionFactor=f)
        ip2 = Ip2_CpmMat_CpmMat_CpmPhys(cohesiveThresholdIter=10)
        law2 = Law2_ScGeom_CpmPhys_Cpm()
    elif law == "cohfrict":
        mat = CohFrictMat(
            young=1.0,
            poisson=ks_kn,
            density=1.0,
            isCohesive=True,
            normalCohesion=BIG,
            shearCohesion=BIG,
            momentRotationLaw=False,
            fragile=False,
            frictionAngle=0.5,
        )
        ig2 = Ig2_Sphere_Sphere_ScGeom6D(interactionDetectionFactor=f)
        ip2 = Ip2_CohFrictMat_CohFrictMat_CohFrictPhys(setCohesionNow=True)
        law2 = Law2_ScGeom6D_CohFrictPhys_CohesionMoment()
    else:
        raise SystemExit(f"unknown law {law!r}")
    ig2.avoidGranularRatcheting = bool(ratchet)
    O.materials.append(mat)
    for x, y, z, r in rows:
        O.bodies.append(utils.sphere((x, y, z), r, material=mat))
    bo1 = Bo1_Sphere_Aabb(aabbEnlargeFactor=f)
    O.engines = [
        ForceResetter(),
        InsertionSortCollider([bo1]),
        InteractionLoop([ig2], [ip2], [law2]),
        NewtonIntegrator(damping=0.8),
    ]
    O.engines[-1].dead = True  # step 0: links only, nothing moves
    O.step()
    O.engines[-1].dead = False
    ig2.interactionDetectionFactor = 1.0
    bo1.aabbEnlargeFactor = 1.0
    if law == "cohfrict":  # the paper's link: kn = k_N A/L0, ks = k_S A/L0, no initial force
        for i in O.interactions:
            r1, r2 = O.bodies[i.id1].shape.radius, O.bodies[i.id2].shape.radius
            length0 = r1 + r2 - i.geom.penetrationDepth
            area = math.pi * min(r1, r2) ** 2
            i.phys.kn = area / length0
            i.phys.ks = ks_kn * area / length0
            i.phys.unp = i.geom.penetrationDepth
            i.phys.shearForce = Vector3(0, 0, 0)
            i.phys.normalForce = Vector3(0, 0, 0)
    scale_masses()
    return cell


def scale_masses():
    """Masses and inertias proportional to the link stiffnesses: one critical time step.

    Only the static equilibrium is measured, which does not depend on the masses; this is a
    manual density scaling (as GlobalStiffnessTimeStepper's) that makes O.dt = DT stable.
    """
    k = [0.0] * len(O.bodies)
    rot = [0.0] * len(O.bodies)
    for i in O.interactions:
        r1, r2 = O.bodies[i.id1].shape.radius, O.bodies[i.id2].shape.radius
        kn, ks = i.phys.kn, i.phys.ks
        for a, ra in ((i.id1, r1), (i.id2, r2)):
            k[a] += kn + ks
            rot[a] += ks * ra * (r1 + r2 + 2.0)
    for b in O.bodies:
        m = MASS * max(k[b.id], 1e-3)
        inertia = MASS * max(rot[b.id], 1e-3)
        b.state.mass = m
        b.state.inertia = Vector3(inertia, inertia, inertia)
    O.dt = DT


def phys_check(ks_kn):
    """Largest relative deviation of YADE's kn, ks from pi min(R)^2 / L0 and k_S/k_N times it."""
    worst = 0.0
    for i in O.interactions:
        r1, r2 = O.bodies[i.id1].shape.radius, O.bodies[i.id2].shape.radius
        length0 = r1 + r2 - i.geom.penetrationDepth
        kn = math.pi * min(r1, r2) ** 2 / length0
        worst = max(worst, abs(i.phys.kn / kn - 1.0), abs(i.phys.ks / (ks_kn * kn) - 1.0))
    return worst


def link_list():
    out = []
    for i in O.interactions:
        if i.isReal:
            d = i.cellDist
            out.append([i.id1, i.id2, int(d[0]), int(d[1]), int(d[2])])
    return sorted(out)


def residual():
    forces = [i.phys.normalForce.norm() for i in O.interactions if i.isReal]
    scale = sum(forces) / max(len(forces), 1)
    worst = 0.0
    for b in O.bodies:
        worst = max(worst, O.forces.f(b.id).norm(), O.forces.t(b.id).norm() / b.shape.radius)
    return worst / scale if scale > 0 else 0.0


def stress():
    s = utils.getStress()
    sym = [[0.5 * (s[a][b] + s[b][a]) for b in range(3)] for a in range(3)]
    asym = max(abs(s[a][b] - s[b][a]) for a in range(3) for b in range(3))
    return [sym[a][b] for a, b in VOIGT], asym


def strain():
    t = O.cell.trsf
    e = [[0.5 * (t[a][b] + t[b][a]) - (1.0 if a == b else 0.0) for b in range(3)] for a in range(3)]
    return [e[a][b] * (1.0 if a == b else 2.0) for a, b in VOIGT]


def load(component, amount):
    """Strain the cell by ``amount`` of Voigt ``component`` (engineering shear), then relax."""
    a, b = VOIGT[component]
    rate = amount / (RAMP * O.dt)
    grad = Matrix3(0, 0, 0, 0, 0, 0, 0, 0, 0)
    if a == b:
        grad[a, a] = rate
    else:
        grad[a, b] = grad[b, a] = 0.5 * rate
    O.cell.velGrad = grad
    O.run(RAMP, True)
    O.cell.velGrad = Matrix3(0, 0, 0, 0, 0, 0, 0, 0, 0)
    steps, res = 0, math.inf
    while steps < MAX_STEPS:
        O.run(CHUNK, True)
        steps += CHUNK
        res = residual()
        if res < TOL:
            break
    return steps, res


def solve(dS, dE):
    """D with dS = D dE (6x6 lists), by Gauss-Jordan on dE^T."""
    n = 6
    a = [[dE[r][c] for r in range(n)] + [dS[k][c] for k in range(n)] for c in range(n)]
    for p in range(n):
        q = max(range(p, n), key=lambda r: abs(a[r][p]))
        a[p], a[q] = a[q], a[p]
        piv = a[p][p]
        a[p] = [v / piv for v in a[p]]
        for r in range(n):
            if r != p and a[r][p] != 0.0:
                fac = a[r][p]
                a[r] = [v - fac * w for v, w in zip(a[r], a[p])]
    # rows of a[:, n:] are D^T
    return [[a[c][n + k] for c in range(n)] for k in range(n)]


def main():
    path, law, ks_kn, ratchet, out = sys.argv[1:6]
    f = float(sys.argv[6]) if len(sys.argv) > 6 else 1.5
    eps = float(sys.argv[7]) if len(sys.argv) > 7 else 1e-5
    ks_kn, ratchet = float(ks_kn), int(ratchet)
    t0 = time.time()
    cell = build(path, law, ks_kn, ratchet, f)
    s0, _ = stress()
    links = link_list()
    kcheck = phys_check(ks_kn)
    O.saveTmp("ref")
    dS = [[0.0] * 6 for _ in range(6)]
    dE = [[0.0] * 6 for _ in range(6)]
    log = []
    for c in range(6):
        res = {}
        for sign in (1, -1):
            O.loadTmp("ref")
            steps, r = load(c, sign * eps)
            s, asym = stress()
            res[sign] = (s, strain())
            log.append(
                {"component": c, "sign": sign, "steps": steps, "residual": r, "stress_asym": asym}
            )
            print(
                f"column {c} sign {sign:+d}: {steps} steps, residual {r:.2e}, dt {O.dt:.3g}",
                flush=True,
            )
        for k in range(6):
            dS[k][c] = res[1][0][k] - res[-1][0][k]
            dE[k][c] = res[1][1][k] - res[-1][1][k]
    D = solve(dS, dE)
    data = {
        "yade_version": version,
        "packing": os.path.basename(path),
        "law": law,
        "ks_kn": ks_kn,
        "kn": 1.0,
        "avoidGranularRatcheting": bool(ratchet),
        "interactionDetectionFactor": f,
        "eps": eps,
        "tol": TOL,
        "damping": 0.8,
        "cell": cell,
        "n": len(O.bodies),
        "initial_stress": s0,
        "D": D,
        "kn_ks_vs_pi_minR2_over_L0": kcheck,
        "links": links,
        "log": log,
        "seconds": time.time() - t0,
    }
    with open(out, "w") as fh:
        json.dump(data, fh)
    print("D =")
    for row in D:
        print(" ".join(f"{v: .6e}" for v in row))
    print(f"{len(links)} links, {time.time() - t0:.0f} s")


main()
