"""Re-measure D_e, E and nu of a packing with YADE and compare them with micromacro's.

Written by ``micromacro export-yade``; run with one thread:

    yade -n -x -j1 check.py [RESULT.json]

Everything the run needs is in ``DATA`` below: the periodic cell and the spheres, the
micromacro link list, the YADE parameter blocks (the same text ``micromacro calibrate
--engine`` prints, executed here as they are), the strain increment and micromacro's D_e.

1. The cell and the spheres are made; the ``material`` block defines ``mat``; the
   ``links`` block sets up the engines and makes the links in one step with
   interactionDetectionFactor = aabbEnlargeFactor = f (nothing moves), then resets f to 1.
   YADE's interactions (id1, id2, cellDist) must equal micromacro's links, else exit 2.
2. Masses and inertias are scaled so that one time step is stable for every particle:
   a Gershgorin bound on the rows of the link stiffness, with each rotation measured as
   the arc R_i*phi_i so that every entry is a force per length (translations: the sum
   over the particle's links of sqrt(3)*(2*(kn + beta^2*ks) + beta*ks*(b_i/R_i + b_j/R_j));
   rotations: sqrt(3)*ks*(b_i/R_i)*(2*beta + b_i/R_i + b_j/R_j)) is the mass, and that
   row times R_i^2 the inertia, so the bound of M^-1 K is 1 and dt = DT < 2 is stable in
   any unit of length (a row that added ks*b to kn made the rotations slow in small
   units: 2-mm grains in metres took 20 times the steps). The static equilibrium, which
   is all that is measured, does not depend on the masses.
3. For each Voigt component (xx, yy, zz, yz, zx, xy; engineering shear) the cell is
   strained by +EPS and by -EPS from the saved reference through a symmetric
   ``O.cell.velGrad`` over RAMP steps, relaxed with NewtonIntegrator damping until the
   largest |F_i| and |T_i|/R_i are below TOL times the mean link force, and the
   symmetrised Love-Weber stress ``utils.getStress()`` is read. D_e = dS dE^-1 with the
   strains read back from ``O.cell.trsf`` (central differences: the quadratic terms
   cancel).
4. D_e, E_i and nu_ij (eq. 25 on the raw D_e) are printed next to micromacro's with the
   relative difference max|D - D_mm| / max|D_mm|; exit 1 if it exceeds the tolerance.
"""

import json
import math
import sys
import time

import numpy as np

try:
    from yade import Matrix3, O, Vector3, utils
except ImportError:  # run by python, not by yade
    print(f"error: {sys.argv[0]} is a YADE script: run it with yade -n -x -j1 {sys.argv[0]} "
          "[RESULT.json]", file=sys.stderr)  # fmt: skip
    sys.exit(2)

DATA: dict = {}  # filled in by micromacro export-yade

VOIGT = ((0, 0), (1, 1), (2, 2), (1, 2), (2, 0), (0, 1))
NU_IJ = ((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1))
RAMP = 20  # steps of the strain ramp
CHUNK = 100  # steps between equilibrium checks
DT = 1.5  # time step (stable below 2: the scaled masses bound the spectrum of M^-1 K by 1)
BIG = 1e30


def namespace():
    """YADE's classes, O, Vector3 and math: what the parameter blocks use."""
    ns = {"math": math, "Vector3": Vector3, "Matrix3": Matrix3}
    exec("from yade import *", ns)
    return ns


def build():
    """Cell, spheres (material block), links (links block); returns the material."""
    ns = namespace()
    O.reset()
    O.periodic = True
    H = DATA["cell"]  # rows of H; its columns are the cell vectors, as O.cell.hSize
    O.cell.hSize = Matrix3(*[v for row in H for v in row])
    exec(DATA["material"], ns)
    mat = ns["mat"]
    if DATA["engine"] == "yade-cpm":  # elastic only: no damage, no plasticity
        mat.neverDamage = True
        mat.sigmaT = mat.epsCrackOnset = mat.relDuctility = BIG
    O.materials.append(mat)
    for x, y, z, r in DATA["spheres"]:
        O.bodies.append(utils.sphere((x, y, z), r, material=mat))
    exec(DATA["links_setup"], ns)
    return mat


def link_mismatch():
    """Links of micromacro missing in YADE and the other way round (as (i, j, k) sets)."""
    ours = {tuple(row) for row in DATA["link_list"]}
    theirs = set()
    for i in O.interactions:
        if not i.isReal:
            continue
        a, b, k = i.id1, i.id2, [int(v) for v in i.cellDist]
        if a > b:
            a, b, k = b, a, [-v for v in k]
        theirs.add((a, b, *k))
    return len(ours - theirs), len(theirs - ours)


def scale_masses():
    """Masses and inertias = Gershgorin row bounds of the link stiffness (module doc, 2)."""
    n = len(O.bodies)
    k_t, k_r = [0.0] * n, [0.0] * n
    for i in O.interactions:
        r1, r2 = O.bodies[i.id1].shape.radius, O.bodies[i.id2].shape.radius
        length = r1 + r2 - i.geom.penetrationDepth
        beta = max(1.0, (r1 + r2) / length)
        arm1, arm2 = max(r1, r1 + 0.5 * (length - r1 - r2)), max(r2, r2 + 0.5 * (length - r1 - r2))
        kn, ks = i.phys.kn, i.phys.ks
        q1, q2 = arm1 / r1, arm2 / r2  # arms over radii: the rotations as arcs R*phi
        k_row = math.sqrt(3.0) * (2.0 * (kn + beta * beta * ks) + beta * ks * (q1 + q2))
        for a, q, r in ((i.id1, q1, r1), (i.id2, q2, r2)):
            k_t[a] += k_row
            k_r[a] += math.sqrt(3.0) * ks * q * (2.0 * beta + q1 + q2) * r * r
    linked = [v for v in k_t if v > 0] or [1.0]
    floor = sum(linked) / len(linked)
    for b in O.bodies:
        m = k_t[b.id] or floor
        inertia = k_r[b.id] or floor * b.shape.radius**2
        b.state.mass = m
        b.state.inertia = Vector3(inertia, inertia, inertia)
    O.dt = DT


def residual():
    """Largest |F_i|, |T_i|/R_i over the particles, relative to the mean link force."""
    forces = [i.phys.normalForce.norm() for i in O.interactions if i.isReal]
    scale = sum(forces) / max(len(forces), 1)
    worst = 0.0
    for b in O.bodies:
        worst = max(worst, O.forces.f(b.id).norm(), O.forces.t(b.id).norm() / b.shape.radius)
    return worst / scale if scale > 0 else 0.0


def stress():
    """The symmetrised Love-Weber stress in Voigt order."""
    s = utils.getStress()
    return [0.5 * (s[a][b] + s[b][a]) for a, b in VOIGT]


def strain():
    """The cell strain from O.cell.trsf, Voigt order, engineering shear."""
    t = O.cell.trsf
    e = [[0.5 * (t[a][b] + t[b][a]) - (1.0 if a == b else 0.0) for b in range(3)] for a in range(3)]
    return [e[a][b] * (1.0 if a == b else 2.0) for a, b in VOIGT]


def load(component, amount):
    """Strain the cell by ``amount`` of Voigt ``component``, relax; (steps, residual)."""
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
    while steps < DATA["max_steps"]:
        O.run(CHUNK, True)
        steps += CHUNK
        res = residual()
        if res < DATA["equilibrium_tol"]:
            break
    return steps, res


def measure():
    """D_e by central differences over the six Voigt strains; (D, total steps, worst res)."""
    eps = DATA["strain"]
    O.saveTmp("ref")
    dS, dE = np.zeros((6, 6)), np.zeros((6, 6))
    total, worst = 0, 0.0
    for c in range(6):
        got = {}
        for sign in (1, -1):
            O.loadTmp("ref")
            steps, res = load(c, sign * eps)
            total, worst = total + steps + RAMP, max(worst, res)
            got[sign] = (np.array(stress()), np.array(strain()))
            print(f"strain {c} {sign:+d}: {steps} steps, residual {res:.1e}", flush=True)
        dS[:, c] = got[1][0] - got[-1][0]
        dE[:, c] = got[1][1] - got[-1][1]
    return dS @ np.linalg.inv(dE), total, worst


def constants(D):
    """E_i (3) and nu_ij (6, order 12 13 21 23 31 32) from C = D^-1 (eq. 25)."""
    C = np.linalg.inv(np.asarray(D))
    E = [1.0 / C[i, i] for i in range(3)]
    nu = [-C[j, i] / C[i, i] for i, j in NU_IJ]
    return E, nu


def report(D, seconds, steps, worst):
    """Print YADE's and micromacro's D_e, E, nu and their differences; the result dict."""
    Dm = np.array(DATA["D"])
    E, nu = constants(D)
    rel = float(np.abs(D - Dm).max() / np.abs(Dm).max())
    E_mean, nu_mean = float(np.mean(E)), float(np.mean(nu))
    print(f"\nD_e measured by YADE {DATA['engine']} (rule {DATA['link_rule']}), then micromacro:")
    for row_y, row_m in zip(D, Dm):
        print(" ".join(f"{v: .8e}" for v in row_y) + "  |  " + " ".join(f"{v: .8e}" for v in row_m))
    print(
        f"max|D - D_micromacro| / max|D_micromacro| = {rel:.2e} (tolerance {DATA['tolerance']:g})"
    )
    print(
        f"E_mean  YADE {E_mean:.8g}  micromacro {DATA['E_mean']:.8g}  rel. diff "
        f"{E_mean / DATA['E_mean'] - 1.0:+.2e}"
    )
    print(
        f"nu_mean YADE {nu_mean:.8g}  micromacro {DATA['nu_mean']:.8g}  diff "
        f"{nu_mean - DATA['nu_mean']:+.2e}"
    )
    print(
        f"time: YADE {seconds:.1f} s ({steps} steps, worst residual {worst:.1e}), "
        f"micromacro {DATA['micromacro_seconds']:.3f} s"
    )
    return {
        "D": D.tolist(),
        "E": E,
        "nu": nu,
        "E_mean": E_mean,
        "nu_mean": nu_mean,
        "rel_diff_D": rel,
        "seconds": seconds,
        "steps": steps,
        "residual": worst,
        "micromacro": {k: DATA[k] for k in ("D", "E", "nu", "E_mean", "nu_mean")},
        "micromacro_seconds": DATA["micromacro_seconds"],
        "tolerance": DATA["tolerance"],
        "engine": DATA["engine"],
        "link_rule": DATA["link_rule"],
        "yade_version": version(),
    }


def version():
    """YADE's version string."""
    import yade.config

    return getattr(yade.config, "version", "unknown")


def main():
    t0 = time.time()
    try:
        build()
    except RuntimeError as err:  # YADE's collider refuses the cell (InsertionSortCollider)
        if "larger than half of the cell" not in str(err):
            raise
        print(
            "error: YADE's collider refuses this cell: a sphere's bounding box, enlarged by "
            f"f = {DATA['rint_ratio']:g} and by the cell's shear, spans over half the cell "
            "along an axis (the cell is already its lattice's least sheared); use a "
            "larger packing",
            file=sys.stderr,
        )
        return 2
    missing, extra = link_mismatch()
    print(f"{len(DATA['link_list'])} micromacro links; YADE misses {missing}, adds {extra}")
    if missing or extra:
        print("error: YADE's links are not micromacro's", file=sys.stderr)
        return 2
    scale_masses()
    D, steps, worst = measure()
    result = report(D, time.time() - t0, steps, worst)
    if len(sys.argv) > 1:
        with open(sys.argv[1], "w") as fh:
            json.dump(result, fh, indent=1)
    if worst >= DATA["equilibrium_tol"]:
        print(f"error: no static equilibrium within {DATA['max_steps']} steps", file=sys.stderr)
        return 2
    if not result["rel_diff_D"] <= DATA["tolerance"]:
        print("error: YADE and micromacro differ by more than the tolerance", file=sys.stderr)
        return 1
    print("agreement within the tolerance")
    return 0


if __name__ == "__main__":
    sys.exit(main())
