#!/usr/bin/env python3
"""Generate Scale-tool golden fixtures for Sinew from OpenSim 4.6.

The generic gait2392 model is scaled with fixed, manual, non-uniform
per-body factors by Model.scale() (what the Scale tool's ModelScaler calls),
target mass 80 kg, once with preserve_mass_distribution = true (tag
"scaled") and once with false (tag "scaled_nopreserve"). Written into
<repo>/tests/golden/:

  golden_scaled_factors.csv     body,sx,sy,sz                    (input)
  golden_scaled_mass.csv        quantity,value                   (input)
  golden_scaled_bodies.csv      body,mass,cx,cy,cz,Ixx,Iyy,Izz,Ixy,Ixz,Iyz
  golden_scaled_frames.csv      joint,frame,translation_x..z,orientation_x..z
  golden_scaled_muscles.csv     muscle,optimal_fiber_length,tendon_slack_length,
                                max_isometric_force
  golden_scaled_pathpoints.csv  muscle,point,type,body,x,y,z
  golden_scaled_multipliers.csv owner,element,coordinate,function,scale
  golden_scaled_poses.csv       pose_id,<23 coordinates>          (rad, m)
  golden_scaled_bodies_pose.csv pose_id,body,px,py,pz,R00..R22
  golden_scaled_kinematics.csv  pose_id,muscle,quantity,coordinate,value
  golden_scaled_nopreserve_mass.csv    (as golden_scaled_mass.csv)
  golden_scaled_nopreserve_bodies.csv  (as golden_scaled_bodies.csv)

Everything except mass and inertia is independent of
preserve_mass_distribution (checked here), so the nopreserve variant only
has its own mass and bodies files.

The script also re-derives every scaled quantity from the generic model and
the factors with candidate rules and prints which rule reproduces OpenSim's
numbers and how closely (see tools/golden/README.md), and runs a few probes
on modified in-memory copies of the model for rules gait2392 does not
exercise (non-zero child offsets, inertia products, uniform factors, ...).
Nothing from the probes is written.

Usage:  python3 tools/golden/gen_scale_golden.py [--shared PATH] [--out DIR]

--shared defaults to <repo>/../shared (the model is read from
<shared>/data/opensim/models/gait2392_thelen2003muscle.osim).
"""
import argparse
import math
import os
import sys

import numpy as np
import opensim as osim

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MODEL_REL = os.path.join("data", "opensim", "models", "gait2392_thelen2003muscle.osim")

FINAL_MASS = 80.0
# Manual scale factors (sx, sy, sz) in each body's own frame.
FACTORS = [
    ("pelvis",  (1.05, 1.02, 1.08)),
    ("femur_r", (1.10, 1.15, 1.05)),
    ("tibia_r", (1.08, 1.12, 0.95)),
    ("talus_r", (0.92, 1.04, 1.01)),
    ("calcn_r", (1.06, 0.90, 1.13)),
    ("toes_r",  (0.97, 1.09, 0.88)),
    ("femur_l", (1.07, 1.18, 0.99)),
    ("tibia_l", (1.03, 1.09, 1.16)),
    ("talus_l", (1.11, 0.94, 0.87)),
    ("calcn_l", (0.89, 1.02, 1.07)),
    ("toes_l",  (1.14, 0.86, 1.05)),
    ("torso",   (1.12, 0.96, 1.19)),
]
POSE_SEED = 80
N_RANDOM_POSES = 5
PELVIS_COORDS = ["pelvis_tilt", "pelvis_list", "pelvis_rotation",
                 "pelvis_tx", "pelvis_ty", "pelvis_tz"]
PELVIS_TRANSLATION_RANGE = {"pelvis_tx": (-1.0, 1.0), "pelvis_ty": (0.8, 1.1),
                            "pelvis_tz": (-1.0, 1.0)}


def g(x):
    return "%.17g" % x


def vec(v, n=3):
    return np.array([v.get(i) for i in range(n)], float)


def load(path):
    m = osim.Model(path)
    s = m.initSystem()
    return m, s


def make_scaleset(factors):
    ss = osim.ScaleSet()
    for name, f in factors:
        sc = osim.Scale()
        sc.setName(name)
        sc.setSegmentName(name)
        sc.setScaleFactors(osim.Vec3(*f))
        sc.setApply(True)
        ss.cloneAndAppend(sc)
    return ss


def scaled_model(path, factors, preserve, final_mass, prepare=None, pose=None):
    """Load, optionally modify (prepare(model) before initSystem), scale.
    pose: optional {coordinate: value} set in the state handed to scale()."""
    m = osim.Model(path)
    if prepare is not None:
        prepare(m)
    s = m.initSystem()
    if pose:
        for cn, v in pose.items():
            m.getCoordinateSet().get(cn).setValue(s, v, False)
        m.realizePosition(s)
    ok = m.scale(s, make_scaleset(factors), preserve, final_mass)
    if not ok:
        raise RuntimeError("Model.scale returned false")
    s2 = m.initSystem()
    return m, s2


# ---------------------------------------------------------------- extraction
def bodies_props(m):
    out = {}
    bs = m.getBodySet()
    for i in range(bs.getSize()):
        b = bs.get(i)
        out[b.getName()] = (b.getMass(), vec(b.getMassCenter()), vec(b.get_inertia(), 6))
    return out


def offset_frames(m):
    """[(joint, 'parent'|'child', base body, translation, orientation)]"""
    rows = []
    js = m.getJointSet()
    for i in range(js.getSize()):
        j = js.get(i)
        for tag, fr in (("parent", j.getParentFrame()), ("child", j.getChildFrame())):
            of = osim.PhysicalOffsetFrame.safeDownCast(fr)
            if of is None:
                raise RuntimeError("%s %s frame is not a PhysicalOffsetFrame" % (j.getName(), tag))
            rows.append((j.getName(), tag, fr.findBaseFrame().getName(),
                         vec(of.get_translation()), vec(of.get_orientation())))
    return rows


def muscle_list(m):
    ms = m.getMuscles()
    return [ms.get(i) for i in range(ms.getSize())]


def point_kind(pp):
    if osim.MovingPathPoint.safeDownCast(pp) is not None:
        return "moving"
    if osim.ConditionalPathPoint.safeDownCast(pp) is not None:
        return "conditional"
    if osim.PathPoint.safeDownCast(pp) is not None:
        return "fixed"
    raise RuntimeError("unknown path point type %s" % pp.getConcreteClassName())


def path_points(m, s):
    """[(muscle, point, kind, body, location)]; moving points at state s."""
    rows = []
    m.realizePosition(s)
    for mu in muscle_list(m):
        pps = mu.getGeometryPath().getPathPointSet()
        for k in range(pps.getSize()):
            pp = pps.get(k)
            kind = point_kind(pp)
            body = pp.getParentFrame().findBaseFrame().getName()
            if kind == "moving":
                loc = vec(osim.MovingPathPoint.safeDownCast(pp).getLocation(s))
            else:
                loc = vec(osim.PathPoint.safeDownCast(pp).get_location())
            rows.append((mu.getName(), pp.getName(), kind, body, loc))
    return rows


def describe_function(f):
    """(outer class, multiplier scale or None, inner class)"""
    mf = osim.MultiplierFunction.safeDownCast(f)
    if mf is None:
        return f.getConcreteClassName(), None, f.getConcreteClassName()
    inner = mf.getFunction()
    if osim.MultiplierFunction.safeDownCast(inner) is not None:
        raise RuntimeError("nested MultiplierFunction")
    return "MultiplierFunction", mf.getScale(), inner.getConcreteClassName()


def function_table(m):
    """Joint translation axes and MovingPathPoint location functions:
    [(owner, element, coordinate, axis or component, outer, scale, inner, fn)]"""
    rows = []
    js = m.getJointSet()
    for i in range(js.getSize()):
        j = osim.CustomJoint.safeDownCast(js.get(i))
        st = j.getSpatialTransform()
        for k in range(6):
            ax = st.getTransformAxis(k)
            names = ax.getCoordinateNamesInArray()
            cn = names.get(0) if names.getSize() else ""
            f = ax.get_function()
            outer, sc, inner = describe_function(f)
            rows.append((j.getName(), ax.getName(), cn, vec(ax.get_axis()), outer, sc, inner, f))
    for mu in muscle_list(m):
        pps = mu.getGeometryPath().getPathPointSet()
        for k in range(pps.getSize()):
            mp = osim.MovingPathPoint.safeDownCast(pps.get(k))
            if mp is None:
                continue
            for comp, has, getc, getf in (
                    (0, mp.hasXCoordinate, mp.getXCoordinate, mp.get_x_location),
                    (1, mp.hasYCoordinate, mp.getYCoordinate, mp.get_y_location),
                    (2, mp.hasZCoordinate, mp.getZCoordinate, mp.get_z_location)):
                cn = getc().getName() if has() else ""
                f = getf()
                outer, sc, inner = describe_function(f)
                rows.append((mu.getName(), "%s.%s" % (mp.getName(), "xyz"[comp]), cn, comp,
                             outer, sc, inner, f))
    return rows


def muscle_params(m):
    out = {}
    for mu in muscle_list(m):
        out[mu.getName()] = (mu.getOptimalFiberLength(), mu.getTendonSlackLength(),
                             mu.getMaxIsometricForce())
    return out


def default_lengths(m, s):
    for c in coord_list(m):
        c.setValue(s, c.getDefaultValue(), False)
    m.realizePosition(s)
    return {mu.getName(): mu.getLength(s) for mu in muscle_list(m)}


def coord_list(m):
    cs = m.getCoordinateSet()
    return [cs.get(i) for i in range(cs.getSize())]


# ---------------------------------------------------------------- kinematics
def body_tree(m):
    parent = {}
    js = m.getJointSet()
    for i in range(js.getSize()):
        j = js.get(i)
        parent[j.getChildFrame().findBaseFrame().getName()] = (
            j, j.getParentFrame().findBaseFrame().getName())
    return parent


def chain_to_root(parent, body):
    out = [body]
    while body in parent:
        body = parent[body][1]
        out.append(body)
    return out


def crossed_coordinates(mu, parent, cnames):
    """Coordinates of every joint whose child body lies on the tree path
    between two bodies that carry path points of the muscle (fixed,
    conditional and moving points), plus the coordinates that drive
    MovingPathPoints; in model order."""
    pps = mu.getGeometryPath().getPathPointSet()
    bodies, names = set(), set()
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
            ca, cb = chain_to_root(parent, bodies[a]), chain_to_root(parent, bodies[b])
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
    return [c for c in cnames if c in names]


def draw_poses(coords):
    """Pose 0 default; poses 1..5: one uniform draw per coordinate in model
    order from numpy.random.default_rng(80) (pelvis translations from
    PELVIS_TRANSLATION_RANGE, the rest from the coordinate range)."""
    rng = np.random.default_rng(POSE_SEED)
    Q = np.zeros((N_RANDOM_POSES + 1, len(coords)))
    Q[0] = [c.getDefaultValue() for c in coords]
    for p in range(1, N_RANDOM_POSES + 1):
        for i, c in enumerate(coords):
            lo, hi = PELVIS_TRANSLATION_RANGE.get(c.getName(), (c.getRangeMin(), c.getRangeMax()))
            Q[p, i] = rng.uniform(lo, hi)
    return Q


def set_pose(m, s, coords, q):
    for c, v in zip(coords, q):
        c.setValue(s, float(v), False)
    m.realizePosition(s)
    for c, v in zip(coords, q):
        assert c.getValue(s) == float(v), c.getName()


def kinematics(m, s):
    coords = coord_list(m)
    cnames = [c.getName() for c in coords]
    assert len(cnames) == 23, cnames
    Q = draw_poses(coords)
    parent = body_tree(m)
    muscles = muscle_list(m)
    crossed = {mu.getName(): crossed_coordinates(mu, parent, cnames) for mu in muscles}
    for mu in muscles:
        bad = set(crossed[mu.getName()]) & set(PELVIS_COORDS)
        if bad:
            raise RuntimeError("%s crosses %s" % (mu.getName(), bad))
    bodies = [m.getBodySet().get(i) for i in range(m.getBodySet().getSize())]
    pose_rows, body_rows, kin_rows = [], [], []
    for p in range(Q.shape[0]):
        set_pose(m, s, coords, Q[p])
        pose_rows.append([p] + list(Q[p]))
        for b in bodies:
            X = b.getTransformInGround(s)
            body_rows.append([p, b.getName()] + [X.p().get(i) for i in range(3)]
                             + [X.R().get(r, c) for r in range(3) for c in range(3)])
        for mu in muscles:
            kin_rows.append([p, mu.getName(), "mt_length", "", mu.getLength(s)])
            for cn in crossed[mu.getName()]:
                kin_rows.append([p, mu.getName(), "moment_arm", cn,
                                 mu.computeMomentArm(s, coords[cnames.index(cn)])])
    # finite-difference sanity check of the moment arms at pose 1
    h, worst = 1e-6, 0.0
    for mu in muscles:
        for cn in crossed[mu.getName()]:
            i = cnames.index(cn)
            set_pose(m, s, coords, Q[1])
            ma = mu.computeMomentArm(s, coords[i])
            q = Q[1].copy(); q[i] += h; set_pose(m, s, coords, q); Lp = mu.getLength(s)
            q = Q[1].copy(); q[i] -= h; set_pose(m, s, coords, q); Lm = mu.getLength(s)
            worst = max(worst, abs(ma + (Lp - Lm) / (2 * h)))
    print("  sanity: max |moment_arm + dL/dq (central FD, h=1e-6)| at pose 1: %.3g" % worst)
    set_pose(m, s, coords, Q[0])
    return cnames, pose_rows, body_rows, kin_rows


# -------------------------------------------------------------- rule checks
def rel_err(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))


def abs_err(a, b):
    return float(np.max(np.abs(np.asarray(a, float) - np.asarray(b, float))))


def cylinder_inertia(I6, m_old, m_new, s):
    """Legacy OpenSim/SIMM 'cylinder' rule, this script's own formulation,
    with the evaluation order that reproduces OpenSim 4.6 bit for bit.
    I6 = (Ixx,Iyy,Izz,Ixy,Ixz,Iyz) about the mass centre; m_old = generic
    mass (radius and length are solved with it); m_new = the mass the new
    inertia is built with (m_old if the mass distribution is preserved,
    m_old*|sx sy sz| otherwise; the final-mass renormalisation factor is
    applied afterwards); s = (sx,sy,sz)."""
    d = [float(x) for x in I6[:3]]
    s = [float(x) for x in s]
    vol = m_new / m_old
    if math.isclose(s[0], s[1], rel_tol=1e-14) and math.isclose(s[1], s[2], rel_tol=1e-14):
        return np.array(I6, float) * vol * (s[0] * s[0])
    # cylinder axis = smallest diagonal entry, ties resolved towards x, then y
    if d[0] <= d[1]:
        a = 0 if d[0] <= d[2] else 2
    elif d[1] <= d[2]:
        a = 1
    else:
        a = 2
    term = 2.0 * d[a] / m_old                              # I_axis = m r^2 / 2
    radius = math.sqrt(term) if term >= 0.0 else 0.0
    o = 1 if a == 0 else 0                                 # the other diagonal used
    term = 12.0 * (d[o] - 0.25 * m_old * radius * radius) / m_old   # I_perp = m(L^2/12 + r^2/4)
    length = math.sqrt(term) if term >= 0.0 else 0.0
    length *= s[a]
    b, c = [k for k in range(3) if k != a]
    r2 = radius * s[b] * radius * s[c]
    out = np.empty(6)
    for k in range(3):
        out[k] = 0.5 * m_new * r2 if k == a else m_new * ((length * length / 12.0) + 0.25 * r2)
    # products (all zero in gait2392; rule confirmed by probe A)
    out[3] = I6[3] * (s[0] * s[1]) * vol
    out[4] = I6[4] * (s[0] * s[2]) * vol
    out[5] = I6[5] * (s[1] * s[2]) * vol
    return out


def opensim_total(m, masses):
    """Total mass summed in Simbody mobilized-body order (= getTotalMass)."""
    order = sorted((m.getBodySet().get(i).getMobilizedBodyIndex(), m.getBodySet().get(i).getName())
                   for i in range(m.getBodySet().getSize()))
    t = 0.0
    for _, n in order:
        t += masses[n]
    return t, [n for _, n in order]


def affine_inertia(I6, mass_ratio, s):
    """Exact inertia of a body whose points are stretched by diag(s)."""
    I = np.array([[I6[0], I6[3], I6[4]], [I6[3], I6[1], I6[5]], [I6[4], I6[5], I6[2]]])
    S = 0.5 * np.trace(I) * np.eye(3) - I          # second moment tensor
    D = np.diag(s)
    S2 = D @ S @ D
    I2 = (np.trace(S2) * np.eye(3) - S2) * mass_ratio
    return np.array([I2[0, 0], I2[1, 1], I2[2, 2], I2[0, 1], I2[0, 2], I2[1, 2]])


def eval_fn(f, x):
    return f.calcValue(osim.Vector(1, float(x)))


class Report:
    def __init__(self):
        self.lines = []
        self.failed = []

    def check(self, label, err, tol):
        ok = err <= tol
        self.lines.append("  [%s] %-78s %.3g (tol %.0e)" % ("ok" if ok else "XX", label, err, tol))
        if not ok:
            self.failed.append(label)
        print(self.lines[-1])

    def info(self, text):
        self.lines.append("  " + text)
        print(self.lines[-1])


def verify_rules(path, gen, gs, sc, ss_, nop, factors, rep):
    F = {n: np.array(f) for n, f in factors}
    gb, sb, nb = bodies_props(gen), bodies_props(sc), bodies_props(nop)
    names = [n for n, _ in factors]
    print("mass")
    rep.check("total generic mass (kg) = %.17g; scaled total - 80" % gen.getTotalMass(gs),
              abs(sc.getTotalMass(ss_) - FINAL_MASS), 1e-12)
    m0 = {n: gb[n][0] for n in names}
    tot, order = opensim_total(gen, m0)
    rep.info("OpenSim sums the masses in mobilized-body order: " + " ".join(order))
    rep.info("  sum in that order %.17g (getTotalMass %.17g); sequential sum in body-set order %.17g"
             % (tot, gen.getTotalMass(gs), sum(m0[n] for n in names)))
    fac = FINAL_MASS / tot
    rep.check("preserve: m' = m * (80 / sum m)   (rel; bit-exact expected)",
              max(abs(sb[n][0] / (m0[n] * fac) - 1) for n in names), 0)
    mv = {n: m0[n] * abs(F[n][0] * F[n][1] * F[n][2]) for n in names}
    totv, _ = opensim_total(gen, mv)
    facv = FINAL_MASS / totv
    rep.check("nopreserve: mv = m*|sx sy sz|; m' = mv * (80 / sum mv)   (rel; bit-exact expected)",
              max(abs(nb[n][0] / (mv[n] * facv) - 1) for n in names), 0)
    rep.check("nopreserve total - 80", abs(nop.getTotalMass(nop.initSystem()) - FINAL_MASS), 1e-12)
    bs_sum = sum(m0[n] for n in names)
    rep.info("(renormalising with the body-set-order sum instead: max rel err %.3g)"
             % max(abs(sb[n][0] / (m0[n] * (FINAL_MASS / bs_sum)) - 1) for n in names))
    rep.info("(candidate 'preserve also scales by |sx sy sz|': max rel err %.3g, rejected)"
             % max(abs(sb[n][0] / (mv[n] * facv) - 1) for n in names))

    print("mass centre")
    rep.check("c' = s (elementwise) c, both variants (abs, m)",
              max(abs_err(sb[n][1], F[n] * gb[n][1]) for n in names)
              + max(abs_err(nb[n][1], F[n] * gb[n][1]) for n in names), 0)

    print("inertia (about the mass centre, body frame)")
    cands = {
        "I' = I * m'/m (mass ratio only)":
            lambda n, mr: np.array(gb[n][2]) * mr,
        "I' = I * m'/m * (sx sy sz)^(2/3)":
            lambda n, mr: np.array(gb[n][2]) * mr * np.prod(F[n]) ** (2.0 / 3.0),
        "I'_xx = I_xx * m'/m * (sy^2+sz^2)/2 (per-axis)":
            lambda n, mr: np.array(gb[n][2]) * mr * np.array(
                [(F[n][1]**2 + F[n][2]**2) / 2, (F[n][0]**2 + F[n][2]**2) / 2,
                 (F[n][0]**2 + F[n][1]**2) / 2, F[n][0]*F[n][1], F[n][0]*F[n][2], F[n][1]*F[n][2]]),
        "affine-exact: S=tr(I)/2-I, S'=DSD, I'=m'/m (tr S' - S')":
            lambda n, mr: affine_inertia(gb[n][2], mr, F[n]),
        "cylinder rule (see README) * m'/m":
            lambda n, mr: cylinder_inertia(gb[n][2], gb[n][0], gb[n][0] * mr, F[n]),
    }
    for label, fn in cands.items():
        e_p = max(rel_err(sb[n][2][:3], fn(n, sb[n][0] / m0[n])[:3]) for n in names)
        e_n = max(rel_err(nb[n][2][:3], fn(n, nb[n][0] / m0[n])[:3]) for n in names)
        rep.info("candidate %-56s max rel err diag: preserve %.3g, nopreserve %.3g" % (label, e_p, e_n))
    e_p = max(rel_err(sb[n][2][:3], cylinder_inertia(gb[n][2], m0[n], m0[n], F[n])[:3] * fac)
              for n in names)
    e_n = max(rel_err(nb[n][2][:3], cylinder_inertia(gb[n][2], m0[n], mv[n], F[n])[:3] * facv)
              for n in names)
    rep.check("cylinder rule built with m (preserve), then * 80/sum  (rel, diagonal)", e_p, 0)
    rep.check("cylinder rule built with m*|sx sy sz| (nopreserve), then * 80/sum (rel, diag)", e_n, 0)
    rep.check("products of inertia stay 0 (generic products are all 0)",
              max(abs_err(sb[n][2][3:], [0, 0, 0]) + abs_err(nb[n][2][3:], [0, 0, 0]) for n in names), 0)
    axes = []
    for n in names:
        d = gb[n][2][:3]
        a = (0 if d[0] <= d[2] else 2) if d[0] <= d[1] else (1 if d[1] <= d[2] else 2)
        axes.append("%s:%s" % (n, "xyz"[a]))
    rep.info("cylinder axes used: " + " ".join(axes))

    print("joint offset frames")
    gf, sf = offset_frames(gen), offset_frames(sc)
    e_t = e_o = 0.0
    nonzero = {"parent": 0, "child": 0}
    for (j, tag, body, t0, o0), (j2, tag2, body2, t1, o1) in zip(gf, sf):
        assert (j, tag, body) == (j2, tag2, body2)
        fac = F.get(body, np.ones(3))            # ground: not in the ScaleSet
        e_t = max(e_t, abs_err(t1, fac * t0))
        e_o = max(e_o, abs_err(o1, o0))
        if np.any(t0 != 0):
            nonzero[tag] += 1
    rep.check("offset translation' = s(frame's base body) * translation (abs, m)", e_t, 0)
    rep.check("offset orientation unchanged (abs, rad)", e_o, 0)
    rep.info("frames with non-zero generic translation: parent %d, child %d "
             "(child rule checked by probe A)" % (nonzero["parent"], nonzero["child"]))

    print("path points")
    gp, sp = path_points(gen, gs), path_points(sc, ss_)
    e = {"fixed": 0.0, "conditional": 0.0, "moving": 0.0}
    for (mu, pn, k, b, l0), (mu2, pn2, k2, b2, l1) in zip(gp, sp):
        assert (mu, pn, k, b) == (mu2, pn2, k2, b2)
        e[k] = max(e[k], abs_err(l1, F[b] * l0))
    for k in ("fixed", "conditional"):
        rep.check("%s point location' = s(body) * location (abs, m)" % k, e[k], 0)
    rep.check("moving point location'(default pose) = s(body) * location(default) (abs, m)",
              e["moving"], 0)

    print("transform-axis and MovingPathPoint functions")
    gt, st = function_table(gen), function_table(sc)
    pbody = {j: body for j, tag, body, _, _ in gf if tag == "parent"}
    mbody = {(mu, pn): b for mu, pn, k, b, _ in gp}
    e_sc = e_val = 0.0
    counts = {}
    for r0, r1 in zip(gt, st):
        owner, elem, cn, ax, outer0, sc0, inner0, f0 = r0
        _, _, _, _, outer1, sc1, inner1, f1 = r1
        is_joint = elem.startswith(("rotation", "translation"))
        if is_joint and elem.startswith("rotation"):
            key = "rotation axes"
            assert outer1 == outer0, (owner, elem)
            continue
        if is_joint:
            body = pbody[owner]
            if body not in F:
                key = "translation axes of joints with parent ground"
                assert outer1 == outer0 and outer0 != "MultiplierFunction", (owner, elem)
                counts[key] = counts.get(key, 0) + 1
                continue
            expected = float(np.dot(ax, F[body]))
            key = "translation axes (%s)" % inner0
        else:
            body = mbody[(owner, elem.rsplit(".", 1)[0])]
            expected = float(F[body][ax])
            key = "MovingPathPoint %s functions" % inner0
        counts[key] = counts.get(key, 0) + 1
        assert outer0 != "MultiplierFunction" and outer1 == "MultiplierFunction" \
            and inner1 == inner0, (owner, elem, outer0, outer1, inner1)
        e_sc = max(e_sc, abs(sc1 - expected))
        for x in np.linspace(-2.0, 0.5, 11):
            e_val = max(e_val, abs(eval_fn(f1, x) - expected * eval_fn(f0, x)))
    rep.info("functions seen: " + ", ".join("%s: %d" % kv for kv in sorted(counts.items())))
    rep.check("MultiplierFunction scale = axis . s(joint parent body) or s(point body)[comp]",
              e_sc, 0)
    rep.check("f'(x) = scale * f(x) on 11 points in [-2, 0.5] (abs)", e_val, 0)

    print("default-pose body origins from the rules (all joint angles are 0 there, so R = I)")
    L0 = default_lengths(gen, gs)
    L1 = default_lengths(sc, ss_)
    origin = {"ground": np.zeros(3)}
    js = gen.getJointSet()
    cvals = {c.getName(): c.getDefaultValue() for c in coord_list(gen)}
    frames = {(j, tag): (body, t) for j, tag, body, t, _ in gf}
    for i in range(js.getSize()):                   # joints are listed parent first
        j = osim.CustomJoint.safeDownCast(js.get(i))
        pb, tp = frames[(j.getName(), "parent")]
        cb, tc = frames[(j.getName(), "child")]
        fp, fc = F.get(pb, np.ones(3)), F.get(cb, np.ones(3))
        st = j.getSpatialTransform()
        T = np.zeros(3)
        for k in range(3, 6):
            ax = st.getTransformAxis(k)
            axis = vec(ax.get_axis())
            names_k = ax.getCoordinateNamesInArray()
            x = cvals[names_k.get(0)] if names_k.getSize() else 0.0
            mult = float(np.dot(axis, fp)) if pb in F else 1.0
            T += mult * eval_fn(ax.get_function(), x) * axis
        origin[cb] = origin[pb] + fp * tp + T - fc * tc
    e = 0.0
    for n in names:
        X = sc.getBodySet().get(n).getTransformInGround(ss_)
        e = max(e, abs_err([X.p().get(k) for k in range(3)], origin[n]))
    rep.check("scaled model: body origins at the default pose vs. rules (abs, m)", e, 1e-15)

    print("muscles")
    gm, sm, nm = muscle_params(gen), muscle_params(sc), muscle_params(nop)
    e_l = e_f = 0.0
    for n in gm:
        ratio = L1[n] / L0[n]
        e_l = max(e_l, rel_err(sm[n][:2], np.array(gm[n][:2]) * ratio))
        e_f = max(e_f, abs(sm[n][2] - gm[n][2]))
    rep.check("l_opt', l_ts' = (l, l_ts) * (L_mt'(default)/L_mt(default))  (rel; bit-exact)", e_l, 0)
    rep.check("max_isometric_force unchanged (abs, N)", e_f, 0)
    rep.check("nopreserve muscles identical to preserve",
              max(abs_err(sm[n], nm[n]) for n in gm), 0)
    ratios = np.array([L1[n] / L0[n] for n in gm])
    rep.info("muscle length ratios: min %.6f max %.6f" % (ratios.min(), ratios.max()))

    print("nopreserve vs preserve (non-mass properties)")
    nf = offset_frames(nop)
    rep.check("frames identical", max(abs_err(a[3], b[3]) + abs_err(a[4], b[4])
                                      for a, b in zip(sf, nf)), 0)
    np_ = path_points(nop, nop.initSystem())
    rep.check("path points identical", max(abs_err(a[4], b[4]) for a, b in zip(sp, np_)), 0)


def probes(path, factors, rep):
    """Rules that gait2392 itself does not exercise, on modified copies."""
    F = dict(factors)
    print("probe A: non-zero child offset, rotated parent offset, products of inertia, "
          "tilted translation axis")
    tilted = np.array([0.8, 0.6, 0.0])

    def prepare(m):
        knee = osim.CustomJoint.safeDownCast(m.getJointSet().get("knee_r"))
        ch = osim.PhysicalOffsetFrame.safeDownCast(knee.upd_frames(1))
        assert ch.getName() == "tibia_r_offset"
        ch.set_translation(osim.Vec3(0.011, -0.022, 0.033))
        ch.set_orientation(osim.Vec3(0.1, 0.2, 0.3))
        pa = osim.PhysicalOffsetFrame.safeDownCast(knee.upd_frames(0))
        assert pa.getName() == "femur_r_offset"
        pa.set_orientation(osim.Vec3(0.05, -0.04, 0.03))
        knee.updSpatialTransform().updTransformAxis(3).set_axis(osim.Vec3(*tilted))
        b = m.updBodySet().get("femur_l")
        b.set_inertia(osim.Vec6(0.1339, 0.0351, 0.1412, 0.004, -0.003, 0.002))
    gen = osim.Model(path)
    prepare(gen)
    gen.initSystem()
    sc, _ = scaled_model(path, factors, True, FINAL_MASS, prepare=prepare)
    knee0 = osim.CustomJoint.safeDownCast(gen.getJointSet().get("knee_r"))
    knee1 = osim.CustomJoint.safeDownCast(sc.getJointSet().get("knee_r"))
    t0 = vec(osim.PhysicalOffsetFrame.safeDownCast(knee0.get_frames(1)).get_translation())
    t1 = vec(osim.PhysicalOffsetFrame.safeDownCast(knee1.get_frames(1)).get_translation())
    o1 = vec(osim.PhysicalOffsetFrame.safeDownCast(knee1.get_frames(1)).get_orientation())
    rep.check("A: child offset translation' = s(child body tibia_r) * translation",
              abs_err(t1, np.array(F["tibia_r"]) * t0), 0)
    rep.info("A: (scaled by parent femur_r instead would differ by %.3g)"
             % abs_err(t1, np.array(F["femur_r"]) * t0))
    rep.check("A: child offset orientation unchanged", abs_err(o1, [0.1, 0.2, 0.3]), 0)
    mf = osim.MultiplierFunction.safeDownCast(
        knee1.getSpatialTransform().getTransformAxis(3).get_function())
    exp = float(np.dot(tilted, F["femur_r"]))
    rep.check("A: tilted axis (0.8,0.6,0), rotated parent offset: scale = axis . s(femur_r) "
              "(no rotation, no norm)", abs(mf.getScale() - exp), 1e-16)
    rep.info("A: (|diag(s) axis| would be %.17g, got %.17g)"
             % (np.linalg.norm(np.array(F["femur_r"]) * tilted), mf.getScale()))
    b0 = bodies_props(gen)
    b1 = bodies_props(sc)
    mr = b1["femur_l"][0] / b0["femur_l"][0]
    s = np.array(F["femur_l"])
    I0 = b0["femur_l"][2]
    pred_prod = I0[3:] * np.array([s[0] * s[1], s[0] * s[2], s[1] * s[2]]) * mr
    pred_avg = I0[3:] * np.array([(s[0] + s[1]) / 2, (s[0] + s[2]) / 2, (s[1] + s[2]) / 2]) * mr
    rep.check("A: products: I'_xy = I_xy * sx*sy * m'/m (and xz, yz alike)  (rel)",
              rel_err(b1["femur_l"][2][3:], pred_prod), 1e-14)
    rep.info("A: (average-factor candidate (si+sj)/2 rel err %.3g)"
             % rel_err(b1["femur_l"][2][3:], pred_avg))
    rep.check("A: diagonal unaffected by products (cylinder rule, rel)",
              rel_err(b1["femur_l"][2][:3], cylinder_inertia(I0, b0["femur_l"][0],
                                                            b1["femur_l"][0], s)[:3]), 1e-14)

    print("probe B: uniform factors on one body")
    fb = [(n, (1.1, 1.1, 1.1) if n == "torso" else f) for n, f in factors]
    gen, _ = load(path)
    sc, _ = scaled_model(path, fb, True, FINAL_MASS)
    b0, b1 = bodies_props(gen), bodies_props(sc)
    mr = b1["torso"][0] / b0["torso"][0]
    rep.check("B: uniform s: I' = I * s^2 * m'/m  (rel)",
              rel_err(b1["torso"][2][:3], np.array(b0["torso"][2][:3]) * 1.21 * mr), 1e-15)
    rep.info("B: (cylinder formula with equal factors would differ by rel %.3g)"
             % rel_err(b1["torso"][2][:3], cylinder_inertia(
                 b0["torso"][2], b0["torso"][0], b0["torso"][0], [1.1, 1.1, 1.1 * (1 + 1e-9)])[:3] * mr))

    print("probe C: no target mass (finalMass = -1)")
    names = [n for n, _ in factors]
    sc, _ = scaled_model(path, factors, True, -1.0)
    b1 = bodies_props(sc)
    rep.check("C: preserve, finalMass<=0: masses unchanged",
              max(abs(b1[n][0] - b0[n][0]) for n in names), 0)
    sc, _ = scaled_model(path, factors, False, -1.0)
    b1 = bodies_props(sc)
    rep.check("C: nopreserve, finalMass<=0: m' = m*|sx sy sz| (no renormalisation, rel)",
              max(abs(b1[n][0] / (b0[n][0] * abs(np.prod(F[n]))) - 1) for n in names), 1e-15)
    rep.check("C: nopreserve, finalMass<=0: cylinder rule with m' (rel)",
              max(rel_err(b1[n][2][:3], cylinder_inertia(b0[n][2], b0[n][0], b1[n][0], F[n])[:3])
                  for n in names), 1e-14)

    print("probe D: state handed to scale() is not in the default pose")
    ref, _ = scaled_model(path, factors, True, FINAL_MASS)
    sc, _ = scaled_model(path, factors, True, FINAL_MASS,
                         pose={"knee_angle_r": -1.2, "hip_flexion_l": 0.7, "ankle_angle_r": 0.3})
    a, b = muscle_params(ref), muscle_params(sc)
    rep.check("D: fiber/tendon lengths identical => ratio always taken at the default pose",
              max(abs_err(a[n], b[n]) for n in a), 0)

    print("probe E: scaling an already scaled model (existing MultiplierFunctions)")
    once = function_table(ref)
    twice_m, s2 = scaled_model(path, factors, True, FINAL_MASS)
    if not twice_m.scale(s2, make_scaleset(factors), True, FINAL_MASS):
        raise RuntimeError("second scale failed")
    twice_m.initSystem()
    twice = function_table(twice_m)     # describe_function raises on nesting
    e = 0.0
    for r1, r2 in zip(once, twice):
        if r1[4] == "MultiplierFunction":
            assert r2[4] == "MultiplierFunction" and r2[6] == r1[6], r1[:3]
            e = max(e, abs(r2[5] - r1[5] * r1[5]))
    rep.check("E: no nesting; existing scale multiplied: scale'' = scale' * factor", e, 0)


# ------------------------------------------------------------------- output
def write_csv(path, header, rows, written):
    with open(path, "w", newline="\n") as fh:
        fh.write(",".join(header) + "\n")
        for r in rows:
            fh.write(",".join(g(v) if isinstance(v, (float, np.floating)) else str(v)
                              for v in r) + "\n")
    size = os.path.getsize(path)
    written.append((path, len(rows), size))
    print("  wrote %-48s %6d rows %9d bytes" % (os.path.relpath(path, REPO), len(rows), size))


def write_model_files(tag, m, s, preserve, outdir, written, full):
    def p(kind):
        return os.path.join(outdir, "golden_%s_%s.csv" % (tag, kind))
    write_csv(p("mass"), ["quantity", "value"],
              [["final_mass", FINAL_MASS], ["preserve_mass_distribution", 1 if preserve else 0]],
              written)
    bp = bodies_props(m)
    write_csv(p("bodies"), ["body", "mass", "cx", "cy", "cz", "Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz"],
              [[n, v[0]] + list(v[1]) + list(v[2]) for n, v in bp.items()], written)
    if not full:
        return
    write_csv(p("factors"), ["body", "sx", "sy", "sz"],
              [[n] + [float(x) for x in f] for n, f in FACTORS], written)
    write_csv(p("frames"), ["joint", "frame", "translation_x", "translation_y", "translation_z",
                            "orientation_x", "orientation_y", "orientation_z"],
              [[j, tag_] + list(t) + list(o) for j, tag_, _, t, o in offset_frames(m)], written)
    mp = muscle_params(m)
    write_csv(p("muscles"), ["muscle", "optimal_fiber_length", "tendon_slack_length",
                             "max_isometric_force"],
              [[n] + list(v) for n, v in mp.items()], written)
    default_lengths(m, s)
    write_csv(p("pathpoints"), ["muscle", "point", "type", "body", "x", "y", "z"],
              [[mu, pn, k, b] + list(l) for mu, pn, k, b, l in path_points(m, s)], written)
    write_csv(p("multipliers"), ["owner", "element", "coordinate", "function", "scale"],
              [[o, e, cn, inner, sc] for o, e, cn, _, outer, sc, inner, _ in function_table(m)
               if outer == "MultiplierFunction"], written)
    cnames, pose_rows, body_rows, kin_rows = kinematics(m, s)
    write_csv(p("poses"), ["pose_id"] + cnames, pose_rows, written)
    write_csv(p("bodies_pose"), ["pose_id", "body", "px", "py", "pz"] +
              ["R%d%d" % (r, c) for r in range(3) for c in range(3)], body_rows, written)
    write_csv(p("kinematics"), ["pose_id", "muscle", "quantity", "coordinate", "value"],
              kin_rows, written)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shared", default=os.path.join(REPO, "..", "shared"),
                    help="shared directory (default: <repo>/../shared)")
    ap.add_argument("--out", default=os.path.join(REPO, "tests", "golden"),
                    help="output directory (default: <repo>/tests/golden)")
    ap.add_argument("--no-probes", action="store_true", help="skip the probe checks")
    args = ap.parse_args()
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("warn")
    print("OpenSim %s" % osim.__version__)
    path = os.path.abspath(os.path.join(args.shared, MODEL_REL))
    if not os.path.isfile(path):
        sys.exit("model not found: %s (use --shared)" % path)
    gen, gs = load(path)
    bs_names = [gen.getBodySet().get(i).getName() for i in range(gen.getBodySet().getSize())]
    assert sorted(bs_names) == sorted(n for n, _ in FACTORS), bs_names
    for n, f in FACTORS:
        assert len(set(f)) == 3 and all(0.85 <= x <= 1.2 for x in f), n
    sc, ss_ = scaled_model(path, FACTORS, True, FINAL_MASS)
    nop, ns = scaled_model(path, FACTORS, False, FINAL_MASS)

    rep = Report()
    print("rule checks (OpenSim output vs. re-derivation from the generic model)")
    verify_rules(path, gen, gs, sc, ss_, nop, FACTORS, rep)
    if not args.no_probes:
        probes(path, FACTORS, rep)

    os.makedirs(args.out, exist_ok=True)
    written = []
    print("[scaled] preserve_mass_distribution=true, final mass %g kg" % FINAL_MASS)
    write_model_files("scaled", sc, ss_, True, args.out, written, full=True)
    print("[scaled_nopreserve] preserve_mass_distribution=false, final mass %g kg" % FINAL_MASS)
    write_model_files("scaled_nopreserve", nop, ns, False, args.out, written, full=False)
    print("total: %d files, %d bytes (largest %d bytes)"
          % (len(written), sum(w[2] for w in written), max(w[2] for w in written)))
    if rep.failed:
        sys.exit("rule checks FAILED: %s" % rep.failed)


if __name__ == "__main__":
    main()
