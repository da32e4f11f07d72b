#!/usr/bin/env python3
"""Generate golden fixtures for OpenSim 4.6's WrapEllipsoid (crates/model/src/wrap_ellipsoid.rs).

Builds, with the OpenSim API (nothing read from ../shared), one tiny model per case: ground; a
body welded to ground that carries a WrapEllipsoid; a chain of three SliderJoints (x, y, z of
ground) that moves a point; a PathActuator whose path runs from a path point on ground (p, moved
by editing its location) to the slider body's origin (s) and has the ellipsoid in its
PathWrapSet (one PathWrap, its `method` set per case). At 27 point pairs per case (random ones,
lines through the ellipsoid in random directions and in directions nearly parallel to an axis,
so that the hybrid method's fan, blend and axial ("Frans") branches all run, two such lines
whose chord lies on one side of the plane across that axis, p on the surface, near-tangent lines
2^-20 m either side of the surface, a point inside) it writes
<repo>/tests/golden/golden_wrap_ellipsoid.csv (< 60 KB):

  case,rx,ry,rz,quadrant,method,px,py,pz,sx,sy,sz,path_length,wrapped,surface_length,
  t1x,t1y,t1z,t2x,t2y,t2z

  case            the case's name below; rx, ry, rz the `dimensions` (semi-axes) [m];
                  quadrant and method as OpenSim spells them
  p, s            the two path points in the ellipsoid's frame, as OpenSim converts them
                  (Frame.findStationLocationInAnotherFrame, then the wrap object's transform)
  path_length     GeometryPath.getLength
  wrapped         1 if the current path holds the two PathWrapPoints, else 0
  surface_length  the second PathWrapPoint's getWrapLength (empty when not wrapped)
  t1, t2          the PathWrapPoints' locations in the ellipsoid's frame (t1 on p's side)

Points of the cases without a pose are rounded to multiples of 2^-12 m (short, exact numbers);
the posed case is arm26's TRIlonghh (dimensions, quadrant z, translation, xyz_body_rotation)
on a weld with a non-trivial offset. Numbers are written with %.17g.

OpenSim's PathWrap keeps the previous wrap's result and WrapEllipsoid::wrapLine copies it in
first; the script re-evaluates every case's pairs in reverse order on the same model and
asserts bit-identical lengths (the previous wrap does not change the result).

Usage:  python3 tools/golden/gen_ellipsoid_golden.py [--out DIR]
"""
import argparse
import math
import os

import numpy as np
import opensim as osim

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SEED = 4647
GRID = 2.0 ** -12
NEAR = 2.0 ** -20
# name, radii, quadrant, method, pose (weld offset in ground, weld orientation, wrap
# translation, wrap xyz_body_rotation) or None
ARM26_TRILONGHH = ((0.01, -0.02, 0.015), (0.3, -0.2, 0.1),
                   (-0.0078, -0.0041, -0.0014), (3.00162, -0.853466, 2.57419))
CASES = [
    ("hyb", (0.035, 0.02, 0.02), "all", "hybrid", None),
    ("hyb_px", (0.03, 0.05, 0.025), "+x", "hybrid", None),
    ("hyb_my", (0.04, 0.03, 0.02), "-y", "hybrid", None),
    ("mid", (0.03, 0.02, 0.025), "all", "midpoint", None),
    ("mid_my", (0.025, 0.04, 0.03), "-y", "midpoint", None),
    ("axial", (0.03, 0.025, 0.04), "all", "axial", None),
    ("axial_px", (0.035, 0.02, 0.03), "+x", "axial", None),
    ("posed", (0.035, 0.02, 0.02), "z", "hybrid", ARM26_TRILONGHH),
]
HEADER = ["case", "rx", "ry", "rz", "quadrant", "method",
          "px", "py", "pz", "sx", "sy", "sz", "path_length", "wrapped", "surface_length",
          "t1x", "t1y", "t1z", "t2x", "t2y", "t2z"]


def g(x):
    return "%.17g" % x


def vec3(v):
    return np.array([v.get(0), v.get(1), v.get(2)])


def V(x):
    return osim.Vec3(float(x[0]), float(x[1]), float(x[2]))


def build(name, radii, quadrant, method, pose):
    m = osim.Model()
    m.setName("ellipsoid_" + name)
    ground = m.getGround()
    inertia = osim.Inertia(0.1, 0.1, 0.1)
    wb = osim.Body("wrap_body", 1.0, osim.Vec3(0), inertia)
    m.addBody(wb)
    weld_p, weld_o = ((0, 0, 0), (0, 0, 0)) if pose is None else (pose[0], pose[1])
    m.addJoint(osim.WeldJoint("weld", ground, V(weld_p), V(weld_o), wb, osim.Vec3(0), osim.Vec3(0)))
    prev = ground
    # A SliderJoint slides along its frames' x axis: turn the frames so the three slide along
    # ground's x, y, z; parent and child frames share the turn, so the bodies do not rotate.
    for axis, orient in (("x", (0, 0, 0)), ("y", (0, 0, math.pi / 2)), ("z", (0, -math.pi / 2, 0))):
        b = osim.Body("slide_" + axis, 1.0, osim.Vec3(0), inertia)
        m.addBody(b)
        m.addJoint(osim.SliderJoint("slider_" + axis, prev, osim.Vec3(0), V(orient), b, osim.Vec3(0), V(orient)))
        prev = b
    wo = osim.WrapEllipsoid()
    wo.set_dimensions(V(radii))
    wo.setName(name)
    wo.set_quadrant(quadrant)
    if pose is not None:
        wo.set_translation(V(pose[2]))
        wo.set_xyz_body_rotation(V(pose[3]))
    wb.addWrapObject(wo)
    act = osim.PathActuator()
    act.setName("actuator")
    act.addNewPathPoint("p", ground, osim.Vec3(0))
    act.addNewPathPoint("s", prev, osim.Vec3(0))
    m.addForce(act)
    path = act.updGeometryPath()
    path.addPathWrap(wo)
    pw = path.updWrapSet().get(0)
    pw.setName("wrap")
    pw.set_method(method)
    state = m.initSystem()
    return m, state, act, wo, wb


def direction_with_mu(rng, lo, hi):
    """A random unit vector whose largest absolute component lies in [lo, hi)."""
    while True:
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        if lo <= np.max(np.abs(d)) < hi:
            return d


def chord_beside_plane(rng, r, wanted):
    """Lines through the ellipsoid nearly parallel to an axis whose chord lies on one side of
    the plane across that axis (the axial point beyond the chord: the axial method starts its
    tangent points at the chord's ends, the hybrid one fades the axial point out)."""
    out = []
    big = max(r)
    while len(out) < wanted:
        d = direction_with_mu(rng, 0.75, 1.0)
        c = rng.uniform(-0.9, 0.9, 3) * r
        p, s = c - 3.0 * big * d, c + 3.0 * big * d
        f1, f2 = (p - s) / r, s / r
        aa, bb, cc = f1 @ f1, 2.0 * f1 @ f2, f2 @ f2 - 1.0
        disc = bb * bb - 4.0 * aa * cc
        if disc <= 0.0:
            continue
        l1, l2 = (-bb + math.sqrt(disc)) / (2.0 * aa), (-bb - math.sqrt(disc)) / (2.0 * aa)
        r1, r2 = s + l1 * (p - s), s + l2 * (p - s)
        k = int(np.argmax(np.abs(d)))
        tk = -r1[k] / (r2[k] - r1[k])
        if (tk < -0.05 or tk > 1.05) and np.linalg.norm(r2 - r1) > 0.3 * big:
            out.append((p, s, False))
    return out


def samples(rng, radii):
    """Point pairs in the ellipsoid's frame: (p, s, exact) where exact pairs (dyadic by
    construction, or a point on the surface) must not be rounded to the grid."""
    r = np.array(radii)
    big = max(radii)
    box = 3.2 * r
    out = []
    for _ in range(5):  # random
        out.append((rng.uniform(-box, box), rng.uniform(-box, box), False))
    # lines through the ellipsoid: random directions (mostly the fan), nearly parallel to an
    # axis (the blend, then Frans), each through a point well inside
    for lo, hi, n in ((0.0, 0.7073, 3), (0.72, 0.88, 4), (0.92, 1.0, 4)):
        for _ in range(n):
            d = direction_with_mu(rng, lo, hi)
            c = rng.uniform(-0.5, 0.5, 3) * r
            l1, l2 = rng.uniform(1.3 * big, 3.0 * big, 2)
            out.append((c - l1 * d, c + l2 * d, False))
    out += chord_beside_plane(rng, r, 2)
    # p on the surface (its own tangent point), s beyond the far side
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    p = r * u * (1.0 + 1e-7)
    out.append((p, -2.5 * p + rng.uniform(-0.3, 0.3, 3) * r, True))
    # near-tangent: lines along y at x = ±(rx ± 2^-20), z = 0
    for x0 in (r[0] + NEAR, r[0] - NEAR, -r[0] + NEAR, -r[0] - NEAR):
        y = 4.0 * r[1]
        out.append((np.array([x0, -y, 0.0]), np.array([x0, y, 0.0]), True))
    for _ in range(2):  # a point inside
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        p = u * r * rng.uniform(0.2, 0.9)
        s = rng.uniform(-box, box)
        out.append((p, s, False))
    # a segment that stops short of the ellipsoid, one that misses it
    d = direction_with_mu(rng, 0.0, 0.7073)
    out.append((-3.0 * big * d, -1.5 * big * d, False))
    n = np.cross(d, rng.normal(size=3))
    n /= np.linalg.norm(n)
    out.append((1.3 * big * n - 3.0 * big * d, 1.3 * big * n + 3.0 * big * d, False))
    return out


class Evaluator:
    def __init__(self, case):
        name, radii, quadrant, method, pose = case
        self.m, self.state, act, self.wo, self.wb = build(*case)
        self.path = act.getGeometryPath()
        self.ppoint = osim.PathPoint.safeDownCast(self.path.getPathPointSet().get(0))
        self.spoint = self.path.getPathPointSet().get(1)
        cs = self.m.getCoordinateSet()
        self.coords = [cs.get(i) for i in range(cs.getSize())]
        self.X_BW = self.wo.getTransform()
        self.m.realizePosition(self.state)
        self.X_GB = self.wb.getTransformInGround(self.state)

    def to_ground(self, x_w):
        return vec3(self.X_GB.shiftFrameStationToBase(self.X_BW.shiftFrameStationToBase(V(x_w))))

    def to_wrap(self, x_g):
        ground = self.m.getGround()
        return vec3(self.X_BW.shiftBaseStationToFrame(
            ground.findStationLocationInAnotherFrame(self.state, V(x_g), self.wb)))

    def set(self, p_g, s_g):
        self.ppoint.setLocation(V(p_g))
        for c, v in zip(self.coords, s_g):
            c.setValue(self.state, float(v), False)
        self.m.realizePosition(self.state)

    def length(self):
        return self.path.getLength(self.state)


def rows_for(case, rng, written_rows):
    name, radii, quadrant, method, pose = case
    ev = Evaluator(case)
    st = ev.state
    n_wrapped = 0
    grounds = []
    for p_w, s_w, exact in samples(rng, radii):
        p_g, s_g = ev.to_ground(p_w), ev.to_ground(s_w)
        if pose is None and not exact:
            p_g = np.round(p_g / GRID) * GRID
            s_g = np.round(s_g / GRID) * GRID
        ev.set(p_g, s_g)
        assert np.array_equal(vec3(ev.ppoint.getLocationInGround(st)), p_g)
        length_os = ev.length()
        grounds.append((p_g, s_g, length_os))
        # the slider chain's turned frames cost a few 1e-17 m: use the point OpenSim has
        s_g = vec3(ev.spoint.getLocationInGround(st))
        p_o, s_o = ev.to_wrap(p_g), ev.to_wrap(s_g)
        current = ev.path.getCurrentPath(st)
        wraps = [osim.PathWrapPoint.safeDownCast(current.get(i)) for i in range(current.getSize())]
        wraps = [w for w in wraps if w is not None]
        row = [name] + list(radii) + [quadrant, method] + list(p_o) + list(s_o) + [length_os]
        if wraps:
            assert len(wraps) == 2 and current.getSize() == 4
            t1 = vec3(ev.X_BW.shiftBaseStationToFrame(wraps[0].getLocation(st)))
            t2 = vec3(ev.X_BW.shiftBaseStationToFrame(wraps[1].getLocation(st)))
            row += [1, wraps[1].getWrapLength(st)] + list(t1) + list(t2)
            n_wrapped += 1
        else:
            assert current.getSize() == 2
            row += [0] + [""] * 7
        written_rows.append(row)
    # the previous wrap kept by the PathWrap must not matter: the same pairs backwards
    for p_g, s_g, length_os in reversed(grounds):
        ev.set(p_g, s_g)
        assert ev.length() == length_os, "%s: the previous wrap changed a length" % name
    print("  %-10s %3d pairs, %3d wrapped (reverse order: identical)" % (name, len(written_rows), n_wrapped))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=os.path.join(REPO, "tests", "golden"),
                    help="output directory (default: <repo>/tests/golden)")
    args = ap.parse_args()
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("warn")
    print("OpenSim %s" % osim.__version__)
    os.makedirs(args.out, exist_ok=True)
    rng = np.random.default_rng(SEED)
    rows = []
    for case in CASES:
        case_rows = []
        rows_for(case, rng, case_rows)
        rows += case_rows
    path = os.path.join(args.out, "golden_wrap_ellipsoid.csv")
    with open(path, "w", newline="\n") as fh:
        fh.write(",".join(HEADER) + "\n")
        for r in rows:
            fh.write(",".join(g(v) if isinstance(v, (float, np.floating)) else str(v) for v in r) + "\n")
    print("  wrote %-45s %6d rows %9d bytes" % (os.path.relpath(path, REPO), len(rows), os.path.getsize(path)))


if __name__ == "__main__":
    main()
