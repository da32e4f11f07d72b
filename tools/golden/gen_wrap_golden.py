#!/usr/bin/env python3
"""Generate golden fixtures for OpenSim 4.6's WrapCylinder and WrapSphere (crates/model/src/wrap.rs).

Builds, with the OpenSim API (nothing read from ../shared), one tiny model per wrap object:
ground; a body welded to ground that carries the wrap object; a chain of three SliderJoints
(x, y, z of ground) that moves a point; a PathActuator whose path runs from a path point on
ground (p, moved by editing its location) to the slider body's origin (s) and has the wrap
object in its PathWrapSet. At 31 to 33 point pairs per object (random ones, pairs whose line
crosses the object, near-tangent lines 2^-20 m either side of the surface, a point inside the
radius, lines crossing a cylinder's axis line beyond its ends; for the sphere with a quadrant,
two pairs found by OpenSim to give its far-side wrap, whose surface length it makes negative)
it writes <repo>/tests/golden/golden_wrap.csv (250 rows, < 60 KB):

  object,shape,radius,cylinder_length,quadrant,path_wraps,
  px,py,pz,sx,sy,sz,path_length,wrapped,surface_length,t1x,t1y,t1z,t2x,t2y,t2z

  object          the object's name below; shape `cylinder` or `sphere`; radius and the
                  cylinder's `length` property [m]; quadrant as OpenSim spells it
  path_wraps      PathWraps in the path: 1, or 2 (a second PathWrap over a small sphere 17 m
                  away that never wraps; OpenSim 4.6 refines cylinder tangent points only in
                  paths with two or more PathWraps)
  p, s            the two path points in the wrap object's frame, as OpenSim converts them
                  (Frame.findStationLocationInAnotherFrame, then the wrap object's transform)
  path_length     GeometryPath.getLength
  wrapped         1 if the current path holds the two PathWrapPoints, else 0
  surface_length  the second PathWrapPoint's getWrapLength (empty when not wrapped)
  t1, t2          the PathWrapPoints' locations in the wrap object's frame (t1 on p's side)

Points of the objects without a pose are rounded to multiples of 2^-12 m (short, exact
numbers); the posed cylinder has a non-trivial weld offset, translation and
xyz_body_rotation. Numbers are written with %.17g.

Usage:  python3 tools/golden/gen_wrap_golden.py [--out DIR]
"""
import argparse
import math
import os

import numpy as np
import opensim as osim

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SEED = 4646
GRID = 2.0 ** -12
NEAR = 2.0 ** -20
CYL_R = 3.0 / 64.0
CYL_L = 0.25
SPH_R = 1.0 / 16.0
# name, shape, radius, cylinder length, quadrant, path wraps, pose (weld offset in ground,
# weld orientation, wrap translation, wrap xyz_body_rotation) or None
OBJECTS = [
    ("cyl", "cylinder", CYL_R, CYL_L, "all", 1, None),
    ("cyl_px", "cylinder", CYL_R, CYL_L, "+x", 1, None),
    ("cyl_my", "cylinder", CYL_R, CYL_L, "-y", 1, None),
    ("cyl_posed", "cylinder", CYL_R, CYL_L, "all", 1,
     ((0.02, -0.03, 0.01), (0.2, 0.1, -0.3), (0.015, 0.02, -0.01), (0.4, -0.6, 0.9))),
    ("cyl_refined", "cylinder", CYL_R, CYL_L, "all", 2, None),
    ("cyl_px_refined", "cylinder", CYL_R, CYL_L, "+x", 2, None),
    ("sph", "sphere", SPH_R, 0.0, "all", 1, None),
    ("sph_py", "sphere", SPH_R, 0.0, "+y", 1, None),
]
HEADER = ["object", "shape", "radius", "cylinder_length", "quadrant", "path_wraps",
          "px", "py", "pz", "sx", "sy", "sz", "path_length", "wrapped", "surface_length",
          "t1x", "t1y", "t1z", "t2x", "t2y", "t2z"]


def g(x):
    return "%.17g" % x


def vec3(v):
    return np.array([v.get(0), v.get(1), v.get(2)])


def V(x):
    return osim.Vec3(float(x[0]), float(x[1]), float(x[2]))


def build(name, shape, radius, length, quadrant, path_wraps, pose):
    m = osim.Model()
    m.setName("wrap_" + name)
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
    if shape == "cylinder":
        wo = osim.WrapCylinder()
        wo.set_radius(radius)
        wo.set_length(length)
    else:
        wo = osim.WrapSphere()
        wo.set_radius(radius)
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
    path.updWrapSet().get(0).setName("wrap")
    if path_wraps == 2:
        far = osim.WrapSphere()
        far.set_radius(0.01)
        far.setName("far_sphere")
        far.set_translation(osim.Vec3(10.0))
        wb.addWrapObject(far)
        path.addPathWrap(far)
        path.updWrapSet().get(1).setName("far_wrap")
    state = m.initSystem()
    return m, state, act, wo, wb


def samples(rng, shape, radius, length):
    """Point pairs in the wrap object's frame: (p, s, exact) where exact pairs are dyadic by
    construction and must not be rounded."""
    out = []
    box = 3.2 * radius
    zbox = 0.6 * length if shape == "cylinder" else box
    for _ in range(11):  # random
        out.append((rng.uniform([-box, -box, -zbox], [box, box, zbox]),
                    rng.uniform([-box, -box, -zbox], [box, box, zbox]), False))
    for _ in range(10):  # the line crosses the object (or passes close)
        phi = rng.uniform(0, 2 * math.pi)
        rho1, rho2 = rng.uniform(1.2 * radius, 3.0 * radius, 2)
        phi2 = phi + math.pi + rng.uniform(-0.7, 0.7)
        zr = 0.4 * length if shape == "cylinder" else 0.6 * radius
        z1, z2 = rng.uniform(-zr, zr, 2)
        out.append((np.array([rho1 * math.cos(phi), rho1 * math.sin(phi), z1]),
                    np.array([rho2 * math.cos(phi2), rho2 * math.sin(phi2), z2]), False))
    # near-tangent: the line x = x0 (plane perpendicular to the cylinder's axis or through the
    # sphere's centre), 2^-20 m outside and inside the surface, on both sides
    for x0 in (radius + NEAR, radius - NEAR, -radius + NEAR, -radius - NEAR):
        y = 4 * radius
        z1, z2 = (0.0625, -0.03125) if shape == "cylinder" else (0.0, 0.0)
        out.append((np.array([x0, -y, z1]), np.array([x0, y, z2]), True))
    for _ in range(3):  # a point inside the radius (beyond a cylinder's end for one of them)
        a = rng.uniform(0, 2 * math.pi)
        r = rng.uniform(0.2, 0.9) * radius
        p = np.array([r * math.cos(a), r * math.sin(a), rng.uniform(-0.5, 0.5) * radius])
        s = rng.uniform([-box, -box, -zbox], [box, box, zbox])
        if shape == "sphere":
            s = s * (2.0 * radius / max(np.linalg.norm(s), 1e-9))
        out.append((p, s, False))
    if shape == "cylinder":
        out[-1][0][2] = 0.6 * length
    for _ in range(3):  # a cylinder: the line crosses the axis beyond an end; a sphere: misses
        if shape == "cylinder":
            zc = rng.choice([-1.0, 1.0]) * rng.uniform(0.55, 0.8) * length
            phi = rng.uniform(0, 2 * math.pi)
            d = np.array([math.cos(phi), math.sin(phi), rng.uniform(-0.2, 0.2)])
            # passing 0.3 radius from the axis (a line through the axis leaves OpenSim's
            # tangent-height estimate undefined: rounding noise)
            c = np.array([-0.3 * radius * math.sin(phi), 0.3 * radius * math.cos(phi), zc])
            out.append((c - 2.5 * radius * d, c + 2.5 * radius * d, False))
        else:
            n = rng.normal(size=3)
            n /= np.linalg.norm(n)
            e = np.cross(n, rng.normal(size=3))
            e /= np.linalg.norm(e)
            c = n * 1.3 * radius
            out.append((c - 3 * radius * e, c + 3 * radius * e, False))
    return out


def far_side_pairs(rng, radius, m, state, path, ppoint, coords, wanted=2):
    """Random pairs (wrap frame = ground here) until `wanted` of them give OpenSim's far-side
    sphere wrap, whose surface length OpenSim makes negative."""
    found = []
    box = 3.2 * radius
    for _ in range(20000):
        p = np.round(rng.uniform(-box, box, 3) / GRID) * GRID
        s = np.round(rng.uniform(-box, box, 3) / GRID) * GRID
        ppoint.setLocation(V(p))
        for c, v in zip(coords, s):
            c.setValue(state, float(v), False)
        m.realizePosition(state)
        path.getLength(state)
        current = path.getCurrentPath(state)
        if current.getSize() == 4 and osim.PathWrapPoint.safeDownCast(current.get(2)).getWrapLength(state) < 0:
            found.append((p, s, True))
            if len(found) == wanted:
                break
    assert len(found) == wanted, "no far-side sphere wraps found"
    return found


def rows_for(obj, rng, written_rows):
    name, shape, radius, length, quadrant, path_wraps, pose = obj
    m, state, act, wo, wb = build(*obj)
    path = act.getGeometryPath()
    ppoint = osim.PathPoint.safeDownCast(path.getPathPointSet().get(0))
    spoint = path.getPathPointSet().get(1)
    coords = [m.getCoordinateSet().get(i) for i in range(m.getCoordinateSet().getSize())]
    X_BW = wo.getTransform()
    m.realizePosition(state)
    X_GB = wb.getTransformInGround(state)
    ground = m.getGround()
    n_wrapped = 0
    pairs = samples(rng, shape, radius, length)
    if shape == "sphere" and quadrant != "all":
        pairs += far_side_pairs(rng, radius, m, state, path, ppoint, coords)
    for p_w, s_w, exact in pairs:
        # wrap frame -> ground (the sliders and the ground point live in ground)
        p_g = vec3(X_GB.shiftFrameStationToBase(X_BW.shiftFrameStationToBase(V(p_w))))
        s_g = vec3(X_GB.shiftFrameStationToBase(X_BW.shiftFrameStationToBase(V(s_w))))
        if pose is None and not exact:
            p_g = np.round(p_g / GRID) * GRID
            s_g = np.round(s_g / GRID) * GRID
        ppoint.setLocation(V(p_g))
        for c, v in zip(coords, s_g):
            c.setValue(state, float(v), False)
        m.realizePosition(state)
        assert np.array_equal(vec3(ppoint.getLocationInGround(state)), p_g)
        # the slider chain's turned frames cost a few 1e-17 m: use the point OpenSim has
        s_g = vec3(spoint.getLocationInGround(state))
        length_os = path.getLength(state)
        # the points as OpenSim's WrapObject::wrapPathSegment sees them
        p_o = vec3(X_BW.shiftBaseStationToFrame(ground.findStationLocationInAnotherFrame(state, V(p_g), wb)))
        s_o = vec3(X_BW.shiftBaseStationToFrame(ground.findStationLocationInAnotherFrame(state, V(s_g), wb)))
        current = path.getCurrentPath(state)
        wraps = [osim.PathWrapPoint.safeDownCast(current.get(i)) for i in range(current.getSize())]
        wraps = [w for w in wraps if w is not None]
        row = [name, shape, radius, length, quadrant, path_wraps] + list(p_o) + list(s_o) + [length_os]
        if wraps:
            assert len(wraps) == 2 and current.getSize() == 4
            t1 = vec3(X_BW.shiftBaseStationToFrame(wraps[0].getLocation(state)))
            t2 = vec3(X_BW.shiftBaseStationToFrame(wraps[1].getLocation(state)))
            row += [1, wraps[1].getWrapLength(state)] + list(t1) + list(t2)
            n_wrapped += 1
        else:
            assert current.getSize() == 2
            row += [0] + [""] * 7
        written_rows.append(row)
    print("  %-15s %3d pairs, %3d wrapped" % (name, len(written_rows), n_wrapped))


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
    for obj in OBJECTS:
        obj_rows = []
        rows_for(obj, rng, obj_rows)
        rows += obj_rows
    path = os.path.join(args.out, "golden_wrap.csv")
    with open(path, "w", newline="\n") as fh:
        fh.write(",".join(HEADER) + "\n")
        for r in rows:
            fh.write(",".join(g(v) if isinstance(v, (float, np.floating)) else str(v) for v in r) + "\n")
    print("  wrote %-45s %6d rows %9d bytes" % (os.path.relpath(path, REPO), len(rows), os.path.getsize(path)))


if __name__ == "__main__":
    main()
