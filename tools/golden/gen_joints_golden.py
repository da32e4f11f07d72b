#!/usr/bin/env python3
"""Generate golden fixtures for OpenSim's fixed-layout joints (issue 16) from OpenSim 4.6.

Builds two small models with the OpenSim API (nothing read from ../shared) and writes into
<repo>/tests/golden/:

  joint_zoo.osim                  a chain ground -FreeJoint- b1 -BallJoint- b2 -GimbalJoint- b3
                                  -UniversalJoint- b4 -SliderJoint- b5 -PinJoint- b6 -WeldJoint- b7,
                                  every joint with random parent and child offset frames
  golden_poses_joint_zoo.csv      pose_id,<16 coordinates>   (rad, m): pose 0 all zero, 1..10
                                  uniform in [-1, 1]
  golden_bodies_joint_zoo.csv     pose_id,body,px,py,pz,R00..R22 (Body.getTransformInGround)
  joint_chain.osim                ground -GimbalJoint- b1 -UniversalJoint- b2 -SliderJoint- b3
                                  -PinJoint- b4 -WeldJoint- b5 (no quaternions: Simbody's speeds
                                  of these joints are the coordinates' rates, so inverse dynamics
                                  compares one to one; a ball or free joint's speeds are angular
                                  velocities instead)
  golden_id_states_joint_chain.csv   state_id,coordinate,q,qdot,qddot
  golden_id_tau_joint_chain.csv      state_id,coordinate,tau   (InverseDynamicsSolver)
  golden_id_gravity_joint_chain.csv  state_id,gx,gy,gz

Usage:  python3 tools/golden/gen_joints_golden.py [--out DIR]
"""
import argparse
import os
import sys

import numpy as np
import opensim as osim

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gen_id_golden as idg  # noqa: E402  (helpers: state set-up, u order, CSV writing)

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ZOO = ["FreeJoint", "BallJoint", "GimbalJoint", "UniversalJoint", "SliderJoint", "PinJoint", "WeldJoint"]
CHAIN = ["GimbalJoint", "UniversalJoint", "SliderJoint", "PinJoint", "WeldJoint"]
N_POSES = 10
N_STATES = 10


def build(name, kinds, seed):
    """A chain of unit bodies joined by `kinds`, with random offsets (numpy seed)."""
    rng = np.random.default_rng(seed)
    m = osim.Model()
    m.setName(name)
    prev = m.getGround()
    for k, kind in enumerate(kinds):
        com = osim.Vec3(*rng.uniform(-0.1, 0.1, 3))
        inertia = osim.Inertia(*rng.uniform(0.05, 0.15, 3), *rng.uniform(-0.01, 0.01, 3))
        b = osim.Body("b%d" % (k + 1), float(rng.uniform(0.5, 3.0)), com, inertia)
        m.addBody(b)
        pt, po, ct, co = (osim.Vec3(*rng.uniform(lo, hi, 3))
                          for lo, hi in ((-0.3, 0.3), (-1, 1), (-0.3, 0.3), (-1, 1)))
        j = getattr(osim, kind)("j%d_%s" % (k + 1, kind.replace("Joint", "").lower()), prev, pt, po, b, ct, co)
        m.addJoint(j)
        prev = b
    state = m.initSystem()
    return m, state


def build_and_write(name, kinds, seed, outdir, written):
    """`build`, then the model written as <outdir>/<name>.osim (committed with its fixtures)."""
    m, state = build(name, kinds, seed)
    path = os.path.join(outdir, "%s.osim" % name)
    m.printToXML(path)
    written.append((path, 0, os.path.getsize(path)))
    return m, state


def zoo(outdir, written):
    m, state = build_and_write("joint_zoo", ZOO, 16, outdir, written)
    coords = idg.coords_of(m)
    names = [c.getName() for c in coords]
    rng = np.random.default_rng(17)
    pose_rows, body_rows = [], []
    for p in range(N_POSES + 1):
        q = np.zeros(len(coords)) if p == 0 else rng.uniform(-1, 1, len(coords))
        for c, v in zip(coords, q):
            c.setValue(state, float(v), False)
        m.realizePosition(state)
        assert max(abs(c.getValue(state) - v) for c, v in zip(coords, q)) == 0.0
        pose_rows.append([p] + list(q))
        for i in range(m.getBodySet().getSize()):
            b = m.getBodySet().get(i)
            X = b.getTransformInGround(state)
            body_rows.append([p, b.getName()] + [X.p().get(k) for k in range(3)]
                             + [X.R().get(r, c) for r in range(3) for c in range(3)])
    idg.write_csv(os.path.join(outdir, "golden_poses_joint_zoo.csv"), ["pose_id"] + names, pose_rows, written)
    idg.write_csv(os.path.join(outdir, "golden_bodies_joint_zoo.csv"),
                  ["pose_id", "body", "px", "py", "pz"] + ["R%d%d" % (r, c) for r in range(3) for c in range(3)],
                  body_rows, written)


def chain(outdir, written):
    m, state = build_and_write("joint_chain", CHAIN, 18, outdir, written)
    coords = idg.coords_of(m)
    uidx = idg.u_index_map(m, state, coords)
    rng = np.random.default_rng(19)
    st_rows, tau_rows, grav_rows = [], [], []
    solver = osim.InverseDynamicsSolver(m)
    grav = tuple(idg.vec3(m.getGravity()))
    for sid in range(N_STATES):
        q = rng.uniform(-1, 1, len(coords))
        qd = rng.uniform(-3, 3, len(coords))
        qdd = rng.uniform(-20, 20, len(coords))
        idg.set_state(m, state, coords, uidx, q, qd)
        tau = idg.tau_in_model_order(solver.solve(state, idg.udot_vector(uidx, qdd)), uidx)
        for i, c in enumerate(coords):
            st_rows.append([sid, c.getName(), q[i], qd[i], qdd[i]])
            tau_rows.append([sid, c.getName(), tau[i]])
        grav_rows.append([sid] + list(grav))
    idg.write_csv(os.path.join(outdir, "golden_id_states_joint_chain.csv"),
                  ["state_id", "coordinate", "q", "qdot", "qddot"], st_rows, written)
    idg.write_csv(os.path.join(outdir, "golden_id_tau_joint_chain.csv"),
                  ["state_id", "coordinate", "tau"], tau_rows, written)
    idg.write_csv(os.path.join(outdir, "golden_id_gravity_joint_chain.csv"),
                  ["state_id", "gx", "gy", "gz"], grav_rows, written)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=os.path.join(REPO, "tests", "golden"),
                    help="output directory (default: <repo>/tests/golden)")
    args = ap.parse_args()
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("warn")
    print("OpenSim %s" % osim.__version__)
    os.makedirs(args.out, exist_ok=True)
    written = []
    zoo(args.out, written)
    chain(args.out, written)
    print("total: %d files, %d bytes" % (len(written), sum(s for _, _, s in written)))


if __name__ == "__main__":
    main()
