#!/usr/bin/env python3
"""Generate model-kinematics golden fixtures for Sinew from OpenSim 4.6.

Writes into <repo>/tests/golden/ for each model tag (generic = gait2392,
subject01 = scaled subject01 model):

  golden_poses_<tag>.csv       pose_id,<23 coordinates>           (rad, m)
  golden_speeds_<tag>.csv      pose_id,<23 coordinates>           (rad/s, m/s)
  golden_bodies_<tag>.csv      pose_id,body,px,py,pz,R00..R22     (body origin in
                               ground, rotation body->ground, row-major)
  golden_kinematics_<tag>.csv  pose_id,muscle,quantity,coordinate,value
                               quantity = mt_length | mt_speed | moment_arm
  golden_functions_<tag>.csv   owner,element,coordinate,x,value,d1,d2

Usage:  python3 tools/golden/gen_model_golden.py [--shared PATH] [--out DIR]

--shared defaults to <repo>/../shared (the data are read from
<shared>/data/opensim/...). Nothing from the data directory is copied.
"""
import argparse
import math
import os
import sys

import numpy as np
import opensim as osim

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

MODELS = {
    # tag: (relative path below <shared>/data/opensim, random seed)
    "generic": ("models/gait2392_thelen2003muscle.osim", 2392),
    "subject01": ("subject01_walk1/subject01_simbody.osim", 1),
    # Issue 16: OpenSim's PinJoint and WeldJoint, Millard2012EquilibriumMuscle (planar, 10 dof).
    "gait10dof18musc": ("models/gait10dof18musc.osim", 10),
    # Issue 16: a CoordinateCouplerConstraint (the patella's angle follows the knee's).
    "leg6dof9musc": ("models/leg6dof9musc.osim", 6),
    # Issue 16: 40 WrapCylinders (quadrants), couplers for the patellae, Millard muscles.
    "rajagopal2016": ("models/Rajagopal2016.osim", 2016),
    "rajagopal2023": ("models/RajagopalLaiUhlrich2023.osim", 2023),
    # Issue 16: WrapCylinders and WrapEllipsoids (a three-wrap triceps), a welded base.
    "arm26": ("models/arm26.osim", 26),
}
# Tags whose ground_pelvis is gait2392's six-axis custom joint (23 coordinates).
GAIT2392_FAMILY = ("generic", "subject01")
N_RANDOM_POSES = 10
PELVIS_COORDS = ["pelvis_tilt", "pelvis_list", "pelvis_rotation",
                 "pelvis_tx", "pelvis_ty", "pelvis_tz"]
# Sampling ranges for the pelvis translations (overrides the coordinate range).
PELVIS_TRANSLATION_RANGE = {"pelvis_tx": (-1.0, 1.0), "pelvis_ty": (0.8, 1.1),
                            "pelvis_tz": (-1.0, 1.0)}
N_FUNCTION_SAMPLES = 25
FUNCTION_MARGIN = 0.3


def g(x):
    """Full-precision number formatting (round-trips to the same double)."""
    return "%.17g" % x


def quiet_opensim():
    osim.Logger.removeFileSink()          # no opensim.log in the cwd
    osim.Logger.setLevelString("warn")


def coordinate_list(model):
    cs = model.getCoordinateSet()
    return [cs.get(i) for i in range(cs.getSize())]


def is_rotational(coord):
    return coord.getMotionType() == osim.Coordinate.Rotational


def couplers_of(model):
    """Enforced CoordinateCouplerConstraints as (dependent, independent, scale, function)
    with one independent coordinate each."""
    out = []
    cs = model.getConstraintSet()
    for i in range(cs.getSize()):
        c = osim.CoordinateCouplerConstraint.safeDownCast(cs.get(i))
        if c is None:
            raise RuntimeError("unsupported constraint %s" % cs.get(i).getName())
        if not c.get_isEnforced():
            continue
        names = c.getIndependentCoordinateNames()
        assert names.getSize() == 1, c.getName()
        scale = float(c.getPropertyByName("scale_factor").toString())
        out.append((c.getDependentCoordinateName(), names.get(0), scale,
                    c.getFunction()))
    return out


def apply_couplers(couplers, cnames, q, u):
    """Sets each dependent coordinate's value and speed from its independent one:
    q_d = s f(q_i), u_d = s f'(q_i) u_i (in place)."""
    d1 = osim.StdVectorInt([0])
    for dep, ind, scale, f in couplers:
        i, d = cnames.index(ind), cnames.index(dep)
        x = osim.Vector(1, float(q[i]))
        q[d] = scale * f.calcValue(x)
        u[d] = scale * f.calcDerivative(d1, x) * u[i]


def draw_poses(coords, seed):
    """Pose 0 = default pose; poses 1..N random. Returns (Q, U) arrays
    of shape (N+1, ncoord). Per random pose: first all q (model order),
    then all u (model order), from numpy.random.default_rng(seed)."""
    rng = np.random.default_rng(seed)
    n = len(coords)
    Q = np.zeros((N_RANDOM_POSES + 1, n))
    U = np.zeros((N_RANDOM_POSES + 1, n))
    Q[0] = [c.getDefaultValue() for c in coords]
    for p in range(1, N_RANDOM_POSES + 1):
        for i, c in enumerate(coords):
            lo, hi = PELVIS_TRANSLATION_RANGE.get(
                c.getName(), (c.getRangeMin(), c.getRangeMax()))
            Q[p, i] = rng.uniform(lo, hi)
        for i, c in enumerate(coords):
            lim = 3.0 if is_rotational(c) else 1.0
            U[p, i] = rng.uniform(-lim, lim)
    return Q, U


def set_state(model, state, coords, q, u):
    for c, v in zip(coords, q):
        c.setValue(state, float(v), False)   # no constraint enforcement / assembly
    for c, v in zip(coords, u):
        c.setSpeedValue(state, float(v))
    model.realizeVelocity(state)
    # setValue clamps only if the coordinate is clamped; verify nothing moved.
    for c, v in zip(coords, q):
        assert c.getValue(state) == float(v), (c.getName(), c.getValue(state), v)


def body_tree(model):
    """child body name -> (joint, parent body name)"""
    parent = {}
    js = model.getJointSet()
    for i in range(js.getSize()):
        j = js.get(i)
        child = j.getChildFrame().findBaseFrame().getName()
        par = j.getParentFrame().findBaseFrame().getName()
        parent[child] = (j, par)
    return parent


def chain_to_root(parent, body):
    out = [body]
    while body in parent:
        body = parent[body][1]
        out.append(body)
    return out


def crossed_coordinates(model, muscle, parent, coord_order, couplers=()):
    """Coordinates of every joint whose child body lies on the tree path
    between two bodies carrying path points (all point kinds, active or not),
    plus the coordinates driving MovingPathPoints. Returned in model order."""
    pps = muscle.getGeometryPath().getPathPointSet()
    bodies = set()
    names = set()
    for k in range(pps.getSize()):
        pp = pps.get(k)
        bodies.add(pp.getParentFrame().findBaseFrame().getName())
        mp = osim.MovingPathPoint.safeDownCast(pp)
        if mp is not None:
            for has, get in ((mp.hasXCoordinate, mp.getXCoordinate),
                             (mp.hasYCoordinate, mp.getYCoordinate),
                             (mp.hasZCoordinate, mp.getZCoordinate)):
                if has():
                    names.add(get().getName())
    bodies = sorted(bodies)
    on_path = set()
    for a in range(len(bodies)):
        for b in range(a + 1, len(bodies)):
            ca = chain_to_root(parent, bodies[a])
            cb = chain_to_root(parent, bodies[b])
            common = set(ca) & set(cb)
            for chain in (ca, cb):
                for body in chain:
                    if body in common:
                        break
                    on_path.add(body)
    for body in on_path:
        j = parent[body][0]
        for i in range(j.numCoordinates()):
            names.add(j.get_coordinates(i).getName())
    # A coupled coordinate is no degree of freedom: its moment arm is its independent one's
    # (OpenSim's MomentArmSolver projects the unit speed onto the constraint).
    for dep, ind, _, _ in couplers:
        if dep in names:
            names.discard(dep)
            names.add(ind)
    return [c for c in coord_order if c in names]


def base_function(f):
    """Unwrap MultiplierFunction chains; returns the innermost function."""
    while f.getConcreteClassName() == "MultiplierFunction":
        f = osim.MultiplierFunction.safeDownCast(f).getFunction()
    return f


def function_knots(f):
    b = base_function(f)
    if b.getConcreteClassName() == "SimmSpline":
        s = osim.SimmSpline.safeDownCast(b)
        return [s.getX(i) for i in range(s.getSize())]
    return []


def sample_function(f, coord):
    knots = function_knots(f)
    if knots:
        lo, hi = min(knots), max(knots)
    else:
        lo, hi = coord.getRangeMin(), coord.getRangeMax()
    xs = list(np.linspace(lo - FUNCTION_MARGIN, hi + FUNCTION_MARGIN, N_FUNCTION_SAMPLES))
    xs = sorted(set(float(x) for x in xs) | set(float(k) for k in knots))
    d1 = osim.StdVectorInt([0])
    d2 = osim.StdVectorInt([0, 0])
    rows = []
    for x in xs:
        v = osim.Vector(1, x)
        rows.append((x, f.calcValue(v), f.calcDerivative(d1, v), f.calcDerivative(d2, v)))
    return rows


def functions_rows(model):
    rows = []
    cs = model.getCoordinateSet()
    js = model.getJointSet()
    for i in range(js.getSize()):
        j = osim.CustomJoint.safeDownCast(js.get(i))
        if j is None:
            continue
        st = j.getSpatialTransform()
        for k in range(6):
            ax = st.getTransformAxis(k)
            names = ax.getCoordinateNamesInArray()
            if names.getSize() == 0:
                continue                      # constant (maybe scaled) axis
            if names.getSize() != 1:
                raise RuntimeError("multi-coordinate transform axis not supported")
            f = ax.get_function()
            if base_function(f).getConcreteClassName() == "Constant":
                continue
            cname = names.get(0)
            for r in sample_function(f, cs.get(cname)):
                rows.append((j.getName(), ax.getName(), cname) + r)
    ms = model.getMuscles()
    for i in range(ms.getSize()):
        mu = ms.get(i)
        pps = mu.getGeometryPath().getPathPointSet()
        for k in range(pps.getSize()):
            mp = osim.MovingPathPoint.safeDownCast(pps.get(k))
            if mp is None:
                continue
            for comp, has, getc, getf in (
                    ("x", mp.hasXCoordinate, mp.getXCoordinate, mp.get_x_location),
                    ("y", mp.hasYCoordinate, mp.getYCoordinate, mp.get_y_location),
                    ("z", mp.hasZCoordinate, mp.getZCoordinate, mp.get_z_location)):
                if not has():
                    continue
                f = getf()
                if base_function(f).getConcreteClassName() == "Constant":
                    continue
                c = getc()
                for r in sample_function(f, c):
                    rows.append((mu.getName(), "%s.%s" % (mp.getName(), comp), c.getName()) + r)
    return rows


def write_csv(path, header, rows, written):
    with open(path, "w", newline="\n") as fh:
        fh.write(",".join(header) + "\n")
        for r in rows:
            fh.write(",".join(g(v) if isinstance(v, (float, np.floating)) else str(v)
                              for v in r) + "\n")
    size = os.path.getsize(path)
    written.append((path, len(rows), size))
    print("  wrote %-45s %6d rows %9d bytes" % (os.path.relpath(path, REPO), len(rows), size))


def rot_xyz(axis, a):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K


def sanity_pelvis(model, state, coords):
    """Hand check: ground_pelvis has parent/child offset frames at identity,
    rotations about the transform axes applied in sequence (body-fixed)."""
    j = osim.CustomJoint.safeDownCast(model.getJointSet().get("ground_pelvis"))
    st = j.getSpatialTransform()
    val = {c.getName(): c.getValue(state) for c in coords}
    R = np.eye(3)
    for k in range(3):
        ax = st.getTransformAxis(k)
        a = ax.get_axis()
        R = R @ rot_xyz([a.get(0), a.get(1), a.get(2)], val[ax.getCoordinateNamesInArray().get(0)])
    X = model.getBodySet().get("pelvis").getTransformInGround(state)
    Ro = np.array([[X.R().get(r, c) for c in range(3)] for r in range(3)])
    p = np.array([X.p().get(i) for i in range(3)])
    return (np.abs(R - Ro).max(),
            np.abs(p - [val["pelvis_tx"], val["pelvis_ty"], val["pelvis_tz"]]).max())


def generate(tag, model_path, seed, outdir, written):
    print("[%s] %s" % (tag, model_path))
    model = osim.Model(model_path)
    state = model.initSystem()
    coords = coordinate_list(model)
    cnames = [c.getName() for c in coords]
    if tag in GAIT2392_FAMILY:
        assert len(cnames) == 23, cnames
    clamped = [c.getName() for c in coords if c.get_clamped()]
    locked = [c.getName() for c in coords if c.get_locked()]
    print("  clamped coordinates: %s, locked: %s" % (clamped, locked))
    Q, U = draw_poses(coords, seed)
    couplers = couplers_of(model)
    for p in range(Q.shape[0]):
        # A locked coordinate stays at its default value (OpenSim refuses another).
        for i, c in enumerate(coords):
            if c.get_locked():
                Q[p, i], U[p, i] = c.getDefaultValue(), 0.0
        apply_couplers(couplers, cnames, Q[p], U[p])
    if couplers:
        print("  couplers: %s" % ", ".join("%s <- %s" % (d, i) for d, i, _, _ in couplers))
    bodies = [model.getBodySet().get(i) for i in range(model.getBodySet().getSize())]
    muscles = [model.getMuscles().get(i) for i in range(model.getMuscles().getSize())]
    parent = body_tree(model)
    crossed = {m.getName(): crossed_coordinates(model, m, parent, cnames, couplers) for m in muscles}
    for m in muscles:
        for c in crossed[m.getName()]:
            if c in PELVIS_COORDS:
                raise RuntimeError("muscle %s crosses %s" % (m.getName(), c))

    pose_rows, speed_rows, body_rows, kin_rows = [], [], [], []
    worst_zero = 0.0          # |moment arm| about non-crossed coordinates
    worst_speed = 0.0         # |mt_speed + sum(MA*u)|
    worst_pelvis = (0.0, 0.0)
    n_zero_checked = 0
    check_noncrossed = [muscles[i] for i in (0, 10, 30, 45, 90) if i < len(muscles)]
    for p in range(Q.shape[0]):
        set_state(model, state, coords, Q[p], U[p])
        pose_rows.append([p] + list(Q[p]))
        speed_rows.append([p] + list(U[p]))
        if tag in GAIT2392_FAMILY:
            dp = sanity_pelvis(model, state, coords)
            worst_pelvis = (max(worst_pelvis[0], dp[0]), max(worst_pelvis[1], dp[1]))
        for b in bodies:
            X = b.getTransformInGround(state)
            pos = [X.p().get(i) for i in range(3)]
            R = [X.R().get(r, c) for r in range(3) for c in range(3)]
            body_rows.append([p, b.getName()] + pos + R)
        for m in muscles:
            L = m.getLength(state)
            Ldot = m.getLengtheningSpeed(state)
            kin_rows.append([p, m.getName(), "mt_length", "", L])
            kin_rows.append([p, m.getName(), "mt_speed", "", Ldot])
            ma_sum = 0.0
            for cn in crossed[m.getName()]:
                i = cnames.index(cn)
                ma = m.computeMomentArm(state, coords[i])
                ma_sum += ma * U[p, i]
                kin_rows.append([p, m.getName(), "moment_arm", cn, ma])
            worst_speed = max(worst_speed, abs(Ldot + ma_sum))
        if p in (0, 1, 2):
            for m in check_noncrossed:
                for i, c in enumerate(coords):
                    if cnames[i] in crossed[m.getName()] or any(cnames[i] == d for d, _, _, _ in couplers):
                        continue
                    worst_zero = max(worst_zero, abs(m.computeMomentArm(state, c)))
                    n_zero_checked += 1
        model.realizeVelocity(state)

    # Finite-difference check of the moment arms (-dL/dq) at pose 1.
    h = 1e-6
    worst_fd = (0.0, "", "")
    for m in muscles:
        for cn in crossed[m.getName()]:
            i = cnames.index(cn)
            if coords[i].get_locked():
                continue
            set_state(model, state, coords, Q[1], U[1])
            ma = m.computeMomentArm(state, coords[i])
            qp = Q[1].copy(); qp[i] += h; up = U[1].copy()
            apply_couplers(couplers, cnames, qp, up)
            set_state(model, state, coords, qp, up); Lp = m.getLength(state)
            qm = Q[1].copy(); qm[i] -= h; um = U[1].copy()
            apply_couplers(couplers, cnames, qm, um)
            set_state(model, state, coords, qm, um); Lm = m.getLength(state)
            d = abs(ma + (Lp - Lm) / (2 * h))
            if d > worst_fd[0]:
                worst_fd = (d, m.getName(), cn)

    print("  sanity: pelvis transform vs hand computation: |dR|max=%.3g |dp|max=%.3g"
          % worst_pelvis)
    print("  sanity: max |moment arm| about %d non-crossed (muscle,coord,pose) triples: %.3g"
          % (n_zero_checked, worst_zero))
    print("  sanity: max |mt_speed + sum_j MA_j*u_j| over poses/muscles: %.3g" % worst_speed)
    print("  sanity: max |computeMomentArm + dL/dq (central FD, h=1e-6)| at pose 1: %.3g (%s, %s)"
          % worst_fd)

    write_csv(os.path.join(outdir, "golden_poses_%s.csv" % tag), ["pose_id"] + cnames,
              pose_rows, written)
    write_csv(os.path.join(outdir, "golden_speeds_%s.csv" % tag), ["pose_id"] + cnames,
              speed_rows, written)
    write_csv(os.path.join(outdir, "golden_bodies_%s.csv" % tag),
              ["pose_id", "body", "px", "py", "pz"] +
              ["R%d%d" % (r, c) for r in range(3) for c in range(3)], body_rows, written)
    write_csv(os.path.join(outdir, "golden_kinematics_%s.csv" % tag),
              ["pose_id", "muscle", "quantity", "coordinate", "value"], kin_rows, written)
    write_csv(os.path.join(outdir, "golden_functions_%s.csv" % tag),
              ["owner", "element", "coordinate", "x", "value", "d1", "d2"],
              functions_rows(model), written)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shared", default=os.path.join(REPO, "..", "shared"),
                    help="shared directory (default: <repo>/../shared)")
    ap.add_argument("--out", default=os.path.join(REPO, "tests", "golden"),
                    help="output directory (default: <repo>/tests/golden)")
    ap.add_argument("--tags", default=",".join(MODELS),
                    help="comma-separated model tags (default: all: %s)" % ",".join(MODELS))
    args = ap.parse_args()
    quiet_opensim()
    print("OpenSim %s" % osim.__version__)
    os.makedirs(args.out, exist_ok=True)
    written = []
    for tag in args.tags.split(","):
        rel, seed = MODELS[tag]
        path = os.path.join(args.shared, "data", "opensim", rel)
        if not os.path.isfile(path):
            sys.exit("model not found: %s (use --shared)" % path)
        generate(tag, os.path.abspath(path), seed, args.out, written)
    total = sum(s for _, _, s in written)
    print("total: %d files, %d bytes (largest %d bytes)"
          % (len(written), total, max(s for _, _, s in written)))


if __name__ == "__main__":
    main()
