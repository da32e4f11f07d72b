#!/usr/bin/env python3
"""Generate golden fixtures for OpenSim 4.6's WrapTorus (crates/model/src/wrap_torus.rs).

Builds, with the OpenSim API, one tiny model per case: ground; a body welded to ground that
carries a WrapTorus (`inner_radius` the tube's radius, `outer_radius` the ring's: the distance
from the torus's centre to the tube's centre line, in the torus's z = 0 plane); a chain of three
SliderJoints (x, y, z of ground) that moves a point; a PathActuator whose path runs from a path
point on ground (p, moved by editing its location) to the slider body's origin (s) and has the
torus in its PathWrapSet. One case adds a second PathWrap, over a sphere far away that is never
touched, so that the path has two PathWraps (OpenSim then refines a cylinder's tangent points,
and WrapTorus hands its segment to a cylinder). At about 28 point pairs per case (random ones,
lines through the hole, through the tube, beyond the ring, vertical lines 2^-20 m either side of
the tube's inner surface, a point inside the tube, a line along the torus's axis, a line in the
ring's plane, a short segment inside the hole) it writes
<repo>/tests/golden/golden_wrap_torus.csv (< 60 KB):

  case,inner_radius,outer_radius,quadrant,path_wraps,px,py,pz,sx,sy,sz,path_length,wrapped,
  surface_length,t1x,t1y,t1z,t2x,t2y,t2z

  case            the case's name below; inner_radius, outer_radius the torus's [m]; quadrant
                  as OpenSim spells it; path_wraps the number of PathWraps of the path
  p, s            the two path points in the torus's frame, as OpenSim converts them
                  (Frame.findStationLocationInAnotherFrame, then the wrap object's transform)
  path_length     GeometryPath.getLength
  wrapped         1 if the current path holds the torus's two PathWrapPoints, else 0
  surface_length  the second PathWrapPoint's getWrapLength (empty when not wrapped)
  t1, t2          the PathWrapPoints' locations in the torus's frame (t1 on p's side)

Points of the cases without a pose are rounded to multiples of 2^-12 m (short, exact numbers);
the posed case puts the torus on a weld with a non-trivial offset and gives it a translation
and an xyz_body_rotation (its line in the ring's plane is lifted 2^-10 m off the plane: see
samples()). Numbers are written with %.17g.

The script re-evaluates every case's pairs in reverse order on the same model and asserts
bit-identical lengths (nothing is carried from one pose to the next).

Usage:  python3 tools/golden/gen_torus_golden.py [--out DIR]
"""
import argparse
import math
import os

import numpy as np
import opensim as osim

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SEED = 4648
GRID = 2.0 ** -12
NEAR = 2.0 ** -20
POSE = ((0.02, -0.03, 0.01), (0.4, -0.25, 0.15), (0.006, -0.004, 0.009), (0.7, -1.1, 0.35))
# name, inner_radius, outer_radius, quadrant, pose or None, second PathWrap
CASES = [
    ("ring", 0.02, 0.06, "all", None, False),
    ("thin", 0.01, 0.08, "all", None, False),
    ("ring_px", 0.02, 0.06, "+x", None, False),
    ("ring_my", 0.015, 0.05, "-y", None, False),
    ("ring_2pw", 0.02, 0.06, "all", None, True),
    ("posed", 0.02, 0.06, "all", POSE, False),
]
HEADER = ["case", "inner_radius", "outer_radius", "quadrant", "path_wraps",
          "px", "py", "pz", "sx", "sy", "sz", "path_length", "wrapped", "surface_length",
          "t1x", "t1y", "t1z", "t2x", "t2y", "t2z"]


def g(x):
    return "%.17g" % x


def vec3(v):
    return np.array([v.get(0), v.get(1), v.get(2)])


def V(x):
    return osim.Vec3(float(x[0]), float(x[1]), float(x[2]))


def build(name, inner, outer, quadrant, pose, second):
    m = osim.Model()
    m.setName("torus_" + name)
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
    wo = osim.WrapTorus()
    wo.set_inner_radius(inner)
    wo.set_outer_radius(outer)
    wo.setName(name)
    wo.set_quadrant(quadrant)
    if pose is not None:
        wo.set_translation(V(pose[2]))
        wo.set_xyz_body_rotation(V(pose[3]))
    wb.addWrapObject(wo)
    far = None
    if second:
        far = osim.WrapSphere()
        far.set_radius(0.01)
        far.setName("far_sphere")
        far.set_translation(osim.Vec3(5.0, 5.0, 5.0))
        wb.addWrapObject(far)
    act = osim.PathActuator()
    act.setName("actuator")
    act.addNewPathPoint("p", ground, osim.Vec3(0))
    act.addNewPathPoint("s", prev, osim.Vec3(0))
    m.addForce(act)
    path = act.updGeometryPath()
    path.addPathWrap(wo)
    path.updWrapSet().get(0).setName("wrap")
    if far is not None:
        path.addPathWrap(far)
        path.updWrapSet().get(1).setName("far")
    state = m.initSystem()
    return m, state, act, wo, wb


def unit(v):
    return v / np.linalg.norm(v)


def samples(rng, inner, outer, posed):
    """Point pairs in the torus's frame: (p, s, exact) where exact pairs (dyadic by
    construction) must not be rounded to the grid."""
    R, r = outer, inner
    big = R + r
    out = []
    for _ in range(6):  # random, in a box around the torus
        box = np.array([1.6 * big, 1.6 * big, 2.0 * big])
        out.append((rng.uniform(-box, box), rng.uniform(-box, box), False))
    # through the hole: p above the ring's plane, s below, crossing it at a random radius
    # (inside the hole, or through the tube)
    for lo, hi, n in ((0.0, R - r, 6), (R - r, R + r, 4)):
        for _ in range(n):
            phi = rng.uniform(0, 2 * math.pi)
            rho = rng.uniform(lo, hi)
            c = np.array([rho * math.cos(phi), rho * math.sin(phi), 0.0])
            d = unit(np.array([0.0, 0.0, 1.0]) + rng.uniform(-0.6, 0.6, 3) * np.array([1, 1, 0]))
            l1, l2 = rng.uniform(1.5 * r, 4.0 * r, 2)
            out.append((c + l1 * d, c - l2 * d, False))
    for _ in range(2):  # beyond the ring, above to below
        phi = rng.uniform(0, 2 * math.pi)
        rho = rng.uniform(R + 1.5 * r, R + 4 * r)
        e = np.array([math.cos(phi), math.sin(phi), 0.0])
        out.append((rho * e + np.array([0, 0, 3 * r]), rho * e + np.array([0.0, 0.0, -3.5 * r]), False))
    # near-tangent: vertical lines beside the tube's inner surface, at y = 0 and at x = 0
    for x0 in (R - r + NEAR, R - r - NEAR):
        out.append((np.array([x0, 0.0, -4 * r]), np.array([x0, 0.0, 4 * r]), True))
    out.append((np.array([0.0, -(R - r) + NEAR, 3 * r]), np.array([0.0, -(R - r) + NEAR, -5 * r]), True))
    for _ in range(2):  # a point inside the tube
        phi = rng.uniform(0, 2 * math.pi)
        e = np.array([math.cos(phi), math.sin(phi), 0.0])
        p = R * e + rng.uniform(-0.6, 0.6) * r * e + np.array([0, 0, rng.uniform(-0.6, 0.6) * r])
        out.append((p, np.array([0.0, 0.0, -4 * r]) + rng.uniform(-0.3, 0.3, 3) * r, False))
    # along the torus's axis (the closest point of the ring is undefined)
    out.append((np.array([0.0, 0.0, 4 * r]), np.array([0.0, 0.0, -4 * r]), True))
    # in the ring's plane, across the hole (through the tube twice). Exactly in the plane only
    # without a pose: the line then meets the axis of the cylinder OpenSim wraps over, and a
    # line within rounding of that axis gets tangent points whose heights are rounding noise
    # (posed, this line lies ~3e-17 m off the plane and OpenSim's surface length changes from
    # 0.040 to 0.006 m); posed, it is lifted 2^-10 m off the plane.
    lift = 0.0 if not posed else 2.0 ** -10
    out.append((np.array([-2 * big, 0.25 * R, lift]), np.array([2 * big, 0.25 * R, lift]), True))
    # a short segment inside the hole
    out.append((np.array([-0.25 * R, 0.1 * R, 0.5 * r]), np.array([0.25 * R, -0.1 * R, -0.5 * r]), True))
    return out


class Evaluator:
    def __init__(self, case):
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
    name, inner, outer, quadrant, pose, second = case
    ev = Evaluator(case)
    st = ev.state
    n_wrapped = 0
    grounds = []
    path_wraps = ev.path.getWrapSet().getSize()
    for p_w, s_w, exact in samples(rng, inner, outer, pose is not None):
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
        row = [name, inner, outer, quadrant, path_wraps] + list(p_o) + list(s_o) + [length_os]
        if wraps:
            assert len(wraps) == 2 and current.getSize() == 4
            assert wraps[0].getWrapObject().getName() == name
            t1 = vec3(ev.X_BW.shiftBaseStationToFrame(wraps[0].getLocation(st)))
            t2 = vec3(ev.X_BW.shiftBaseStationToFrame(wraps[1].getLocation(st)))
            row += [1, wraps[1].getWrapLength(st)] + list(t1) + list(t2)
            n_wrapped += 1
        else:
            assert current.getSize() == 2
            row += [0] + [""] * 7
        written_rows.append(row)
    for p_g, s_g, length_os in reversed(grounds):
        ev.set(p_g, s_g)
        assert ev.length() == length_os, "%s: an earlier pose changed a length" % name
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
    path = os.path.join(args.out, "golden_wrap_torus.csv")
    with open(path, "w", newline="\n") as fh:
        fh.write(",".join(HEADER) + "\n")
        for r in rows:
            fh.write(",".join(g(v) if isinstance(v, (float, np.floating)) else str(v) for v in r) + "\n")
    print("  wrote %-45s %6d rows %9d bytes" % (os.path.relpath(path, REPO), len(rows), os.path.getsize(path)))


if __name__ == "__main__":
    main()
