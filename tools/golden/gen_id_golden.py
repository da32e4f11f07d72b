#!/usr/bin/env python3
"""Generate inverse-dynamics golden fixtures for Sinew from OpenSim 4.6.

Writes into <repo>/tests/golden/:

  Random states (tags generic, subject01; muscles disabled, gravity only):
    golden_id_states_<tag>.csv   state_id,coordinate,q,qdot,qddot
    golden_id_tau_<tag>.csv      state_id,coordinate,tau
    golden_id_gravity_<tag>.csv  state_id,gx,gy,gz
    golden_id_forces_generic.csv state_id,body,Fx,Fy,Fz,px,py,pz,Tx,Ty,Tz
                                 (external forces of states 100..104, generic only;
                                  force, point and free torque in ground)
  subject01 walk (ID tool with the shipped setup):
    golden_id_subject01_walk.sto  the ID tool's output (OpenSim 4.6)
    golden_id_walk_times.csv      state_id,time
    golden_id_walk_states.csv     state_id,coordinate,q,qdot,qddot  (tool's filtered splines)
    golden_id_walk_forces.csv     state_id,body,Fx,Fy,Fz,px,py,pz,Tx,Ty,Tz (ExternalLoads)
    golden_id_walk_tau.csv        state_id,coordinate,tau  (InverseDynamicsSolver on the above)

Usage:  python3 tools/golden/gen_id_golden.py [--shared PATH] [--out DIR]
"""
import argparse
import math
import os
import shutil
import sys
import tempfile

import numpy as np
import opensim as osim

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MODELS = {
    "generic": "models/gait2392_thelen2003muscle.osim",
    "subject01": "subject01_walk1/subject01_simbody.osim",
    # Issue 16: PinJoint and WeldJoint, Millard2012EquilibriumMuscle (planar, 10 dof).
    "gait10dof18musc": "models/gait10dof18musc.osim",
    # Issue 16: a CoordinateCouplerConstraint (the patella's angle follows the knee's). The ID
    # solver ignores constraints (Simbody's calcResidualForceIgnoringConstraints): the dependent
    # coordinate's row is the generalized force its own mobility needs.
    "leg6dof9musc": "models/leg6dof9musc.osim",
    # Issue 16: couplers, wrap objects (no effect on ID), torque actuators (disabled).
    "rajagopal2016": "models/Rajagopal2016.osim",
    "arm26": "models/arm26.osim",
}
# Models whose CustomJoints turn several rotation axes with one coordinate through splines
# (Rajagopal's knees): OpenSim 4.6's velocity-product term there disagrees with its own mass
# matrix (by up to 7e-3 N·m at 2.5 rad/s of knee speed). Their fixtures take OpenSim's inverse
# dynamics at zero speed (gravity and accelerations: exact) plus the Coriolis and centrifugal
# forces from central differences of OpenSim's mass matrix (Christoffel symbols), and the
# generator prints how far OpenSim's own inverse dynamics is from that.
LAGRANGE_BIAS_TAGS = ("rajagopal2016",)
LAGRANGE_STEP = 1e-6
SEED = 7
N_STATES = 10
TILTED_STATES = range(5, 10)
G = 9.80665
GRAVITY = (0.0, -G, 0.0)
GRAVITY_TILTED = (G * math.sin(math.radians(30.0)), -G * math.cos(math.radians(30.0)), 0.0)
PELVIS_TRANSLATION_RANGE = {"pelvis_tx": (-1.0, 1.0), "pelvis_ty": (0.8, 1.1),
                            "pelvis_tz": (-1.0, 1.0)}
EXT_STATE_IDS = range(100, 105)
EXT_BODIES = ("calcn_r", "calcn_l")
WALK_FILES = ("subject01_Setup_InverseDynamics.xml", "subject01_simbody.osim",
              "subject01_walk1_grf.xml", "subject01_walk1_grf.mot", "subject01_walk1_ik.mot")
FORCE_HEADER = ["state_id", "body", "Fx", "Fy", "Fz", "px", "py", "pz", "Tx", "Ty", "Tz"]


def g(x):
    return "%.17g" % x


def write_csv(path, header, rows, written):
    with open(path, "w", newline="\n") as fh:
        fh.write(",".join(header) + "\n")
        for r in rows:
            fh.write(",".join(g(v) if isinstance(v, (float, np.floating)) else str(v)
                              for v in r) + "\n")
    written.append((path, len(rows), os.path.getsize(path)))
    print("  wrote %-45s %6d rows %9d bytes" % (os.path.relpath(path, REPO), len(rows),
                                                os.path.getsize(path)))


def vec3(v):
    return np.array([v.get(0), v.get(1), v.get(2)])


def load_model(path, gravity, disable_muscles=True):
    model = osim.Model(path)
    model.setGravity(osim.Vec3(*gravity))
    if disable_muscles:
        fs = model.updForceSet()
        for i in range(fs.getSize()):
            f = fs.get(i)
            if osim.Muscle.safeDownCast(f) is None and osim.Actuator.safeDownCast(f) is None:
                raise RuntimeError("unexpected force %s (neither muscle nor actuator)" % f.getName())
            f.set_appliesForce(False)
    # Locks are constraints, which inverse dynamics ignores; unlocked here so the mass matrix
    # can be differenced in every coordinate (the states keep locked coordinates at rest).
    cs = model.updCoordinateSet()
    for i in range(cs.getSize()):
        cs.get(i).set_locked(False)
    state = model.initSystem()
    return model, state


def lagrange_bias(model, state, coords, uidx, q, qd):
    """Coriolis and centrifugal generalized forces from central differences of the mass
    matrix: tau_i = sum_jk (dM_ij/dq_k - 1/2 dM_jk/dq_i) u_j u_k (model order)."""
    n = len(coords)

    def mass(qq):
        set_state(model, state, coords, uidx, qq, np.zeros(n))
        M = osim.Matrix()
        model.getMatterSubsystem().calcM(state, M)
        return np.array([[M.get(uidx[i], uidx[j]) for j in range(n)] for i in range(n)])

    dM = []
    for k in range(n):
        qp, qm = q.copy(), q.copy()
        qp[k] += LAGRANGE_STEP
        qm[k] -= LAGRANGE_STEP
        dM.append((mass(qp) - mass(qm)) / (2 * LAGRANGE_STEP))
    mdot = sum(dM[k] * qd[k] for k in range(n))
    return mdot @ qd - 0.5 * np.array([qd @ dM[i] @ qd for i in range(n)])


def coords_of(model):
    cs = model.getCoordinateSet()
    return [cs.get(i) for i in range(cs.getSize())]


def mobility_order_names(coords, uidx):
    """Coordinate names in u (mobility / multibody-tree) order."""
    return [coords[uidx.index(i)].getName() for i in range(len(uidx))]


def u_index_map(model, state, coords):
    """For each coordinate (model order) its index in the state's u vector, which
    is the mobility (multibody-tree) order used by InverseDynamicsSolver."""
    out = []
    saved = osim.Vector(state.getU())
    for c in coords:
        state.updU().setToZero()
        c.setSpeedValue(state, 1.0)
        u = state.getU()
        nz = [i for i in range(u.size()) if u.get(i) != 0.0]
        assert len(nz) == 1, (c.getName(), nz)
        out.append(nz[0])
    state.setU(saved)
    assert sorted(out) == list(range(state.getNU()))
    return out


def set_state(model, state, coords, uidx, q, qd, time=0.0):
    state.setTime(time)
    for c, v in zip(coords, q):
        c.setValue(state, float(v), False)
    for c, v in zip(coords, qd):
        c.setSpeedValue(state, float(v))
    model.realizeVelocity(state)
    for c, v in zip(coords, q):
        assert c.getValue(state) == float(v)


def udot_vector(uidx, qdd):
    udot = osim.Vector(len(uidx), 0.0)
    for i, v in zip(uidx, qdd):
        udot.set(i, float(v))
    return udot


def tau_in_model_order(tau_vec, uidx):
    return [tau_vec.get(i) for i in uidx]


def body_forces(model, state, forces):
    """Gravity body forces + external forces. forces: list of
    (body_name, F(ground), point(ground), T(ground)). Same as ExternalForce:
    force applied at the station (point converted to the body frame), free torque."""
    bf = model.getGravityBodyForces(state)
    for name, F, p, T in forces:
        body = model.getBodySet().get(name)
        mb = body.getMobilizedBodyIndex()
        station = vec3(model.getGround().findStationLocationInAnotherFrame(
            state, osim.Vec3(*p), body))
        X = body.getTransformInGround(state)
        R = np.array([[X.R().get(r, c) for c in range(3)] for r in range(3)])
        r = R @ station                          # station offset from body origin, in ground
        old = bf.get(mb)
        tq = vec3(old.get(0)) + np.cross(r, F) + np.asarray(T)
        fo = vec3(old.get(1)) + np.asarray(F)
        bf.set(mb, osim.SpatialVec(osim.Vec3(*tq), osim.Vec3(*fo)))
    return bf


def solve_with_forces(model, state, solver, udot, forces):
    zero_mob = osim.Vector(state.getNU(), 0.0)
    return solver.solve(state, udot, zero_mob, body_forces(model, state, forces))


def draw_state(rng, coords):
    q, qd, qdd = [], [], []
    for c in coords:
        lo, hi = PELVIS_TRANSLATION_RANGE.get(c.getName(), (c.getRangeMin(), c.getRangeMax()))
        q.append(rng.uniform(lo, hi))
    rot = [c.getMotionType() == osim.Coordinate.Rotational for c in coords]
    for r in rot:
        qd.append(rng.uniform(-3, 3) if r else rng.uniform(-1, 1))
    for r in rot:
        qdd.append(rng.uniform(-20, 20) if r else rng.uniform(-5, 5))
    return np.array(q), np.array(qd), np.array(qdd)


def apply_couplers(model, coords, q, qd, qdd):
    """Each enforced coupler's dependent coordinate from its independent one, in place:
    q_d = s f(q_i), u_d = s f' u_i, u̇_d = s (f'' u_i² + f' u̇_i)."""
    cnames = [c.getName() for c in coords]
    cs = model.getConstraintSet()
    d1, d2 = osim.StdVectorInt([0]), osim.StdVectorInt([0, 0])
    for k in range(cs.getSize()):
        c = osim.CoordinateCouplerConstraint.safeDownCast(cs.get(k))
        if c is None or not c.get_isEnforced():
            continue
        names = c.getIndependentCoordinateNames()
        assert names.getSize() == 1
        i, d = cnames.index(names.get(0)), cnames.index(c.getDependentCoordinateName())
        s = float(c.getPropertyByName("scale_factor").toString())
        f, x = c.getFunction(), osim.Vector(1, float(q[i]))
        f1, f2 = f.calcDerivative(d1, x), f.calcDerivative(d2, x)
        q[d] = s * f.calcValue(x)
        qd[d] = s * f1 * qd[i]
        qdd[d] = s * (f2 * qd[i] ** 2 + f1 * qdd[i])


def prescribed_force_check(model_path, q, qd, qdd, forces):
    """Independent check of the external-force application: a model without
    any ForceSet, with the external forces as PrescribedForces (global force,
    point and torque), solved with the 2-argument solver (model forces)."""
    model = osim.Model(model_path)
    model.updForceSet().clearAndDestroy()
    for k, (name, F, p, T) in enumerate(forces):
        pf = osim.PrescribedForce("ext%d" % k, model.getBodySet().get(name))
        pf.setForceFunctions(*[osim.Constant(float(v)) for v in F])
        pf.setPointFunctions(*[osim.Constant(float(v)) for v in p])
        pf.setTorqueFunctions(*[osim.Constant(float(v)) for v in T])
        pf.set_forceIsGlobal(True)
        pf.set_pointIsGlobal(True)
        model.addForce(pf)
    state = model.initSystem()
    coords = coords_of(model)
    uidx = u_index_map(model, state, coords)
    set_state(model, state, coords, uidx, q, qd)
    tau = osim.InverseDynamicsSolver(model).solve(state, udot_vector(uidx, qdd))
    return np.array(tau_in_model_order(tau, uidx))


def random_states(tag, model_path, outdir, written):
    print("[%s] random states, %s" % (tag, model_path))
    models = {GRAVITY: load_model(model_path, GRAVITY),
              GRAVITY_TILTED: load_model(model_path, GRAVITY_TILTED)}
    mus_model, mus_state = load_model(model_path, GRAVITY, disable_muscles=False)
    model, state = models[GRAVITY]
    coords = coords_of(model)
    cnames = [c.getName() for c in coords]
    uidx = u_index_map(model, state, coords)
    print("  mobility (u) order: %s" % " ".join(mobility_order_names(coords, uidx)))
    rng = np.random.default_rng(SEED)
    st_rows, tau_rows, grav_rows, f_rows = [], [], [], []
    worst_4arg = 0.0
    checks = []

    def emit(sid, q, qd, qdd, tau, grav):
        for i, c in enumerate(cnames):
            st_rows.append([sid, c, q[i], qd[i], qdd[i]])
            tau_rows.append([sid, c, tau[i]])
        grav_rows.append([sid] + list(grav))

    worst_direct = 0.0
    as_filed = osim.Model(model_path)
    filed = as_filed.getCoordinateSet()
    locked = {filed.get(i).getName() for i in range(filed.getSize()) if filed.get(i).get_locked()}
    for sid in range(N_STATES):
        q, qd, qdd = draw_state(rng, coords)
        # A locked coordinate stays at its default value, at rest (as the model holds it).
        for i, c in enumerate(coords):
            if cnames[i] in locked:
                q[i], qd[i], qdd[i] = c.getDefaultValue(), 0.0, 0.0
        apply_couplers(model, coords, q, qd, qdd)
        grav = GRAVITY_TILTED if sid in TILTED_STATES else GRAVITY
        m, s = models[grav]
        assert tuple(vec3(m.getGravity())) == grav
        solver = osim.InverseDynamicsSolver(m)
        set_state(m, s, coords_of(m), uidx, q, qd)
        udot = udot_vector(uidx, qdd)
        tau = np.array(tau_in_model_order(solver.solve(s, udot), uidx))
        tau4 = np.array(tau_in_model_order(solve_with_forces(m, s, solver, udot, []), uidx))
        worst_4arg = max(worst_4arg, np.abs(tau - tau4).max())
        if tag in LAGRANGE_BIAS_TAGS:
            direct = tau
            set_state(m, s, coords_of(m), uidx, q, np.zeros(len(q)))
            tau = np.array(tau_in_model_order(solver.solve(s, udot), uidx)) + lagrange_bias(
                m, s, coords_of(m), uidx, q, qd)
            worst_direct = max(worst_direct, np.abs(direct - tau).max())
            set_state(m, s, coords_of(m), uidx, q, qd)
        emit(sid, q, qd, qdd, tau, grav)

    if tag in LAGRANGE_BIAS_TAGS:
        checks.append("OpenSim's own inverse dynamics vs zero-speed ID + mass-matrix Christoffel "
                      "forces: %.3g (its velocity-product term on spline-driven rotations)" % worst_direct)
    # Sanity 1: static pose -> pelvis translation forces = -total mass * g.
    for grav, (m, s) in models.items():
        set_state(m, s, coords_of(m), uidx, np.array([c.getDefaultValue() for c in coords]),
                  np.zeros(len(coords)))
        tau = np.array(tau_in_model_order(osim.InverseDynamicsSolver(m).solve(
            s, osim.Vector(len(coords), 0.0)), uidx))
        mass = m.getTotalMass(s)
        axes = [(cnames.index(n), k) for k, n in enumerate(("pelvis_tx", "pelvis_ty", "pelvis_tz"))
                if n in cnames]
        it, ik = [a for a, _ in axes], [k for _, k in axes]
        if not axes:
            continue                  # a model fixed to ground (arm26)
        checks.append("static pelvis force vs -m*g (g=%s): %.3g N" % (
            tuple(round(x, 4) for x in grav), np.abs(tau[it] + mass * np.array(grav)[ik]).max()))
    # Sanity 2: one nonzero qddot -> tau = column of M (mapping check) vs calcM.
    m, s = models[GRAVITY]
    set_state(m, s, coords, uidx, np.array([c.getDefaultValue() for c in coords]),
              np.zeros(len(coords)))
    M = osim.Matrix()
    m.getMatterSubsystem().calcM(s, M)
    solver = osim.InverseDynamicsSolver(m)
    tau0 = np.array(tau_in_model_order(solver.solve(s, osim.Vector(len(coords), 0.0)), uidx))
    worst_M = 0.0
    for j in range(len(coords)):
        qdd = np.zeros(len(coords)); qdd[j] = 1.0
        col = np.array(tau_in_model_order(solver.solve(s, udot_vector(uidx, qdd)), uidx)) - tau0
        ref = np.array([M.get(uidx[i], uidx[j]) for i in range(len(coords))])
        worst_M = max(worst_M, np.abs(col - ref).max())
    checks.append("unit-qddot tau columns vs calcM (mapped): %.3g" % worst_M)
    # Sanity 3: muscles really contribute nothing: the same state with muscles enabled
    # (default activation/fiber states) gives different tau, disabled gives the 4-arg result.
    checks.append("2-arg solve (muscles disabled) vs 4-arg (gravity body forces only): %.3g"
                  % worst_4arg)
    q0, qd0, qdd0 = [np.array([r[k] for r in st_rows[:len(cnames)]]) for k in (2, 3, 4)]
    set_state(mus_model, mus_state, coords_of(mus_model), uidx, q0, qd0)
    tau_mus = np.array(tau_in_model_order(osim.InverseDynamicsSolver(mus_model).solve(
        mus_state, udot_vector(uidx, qdd0)), uidx))
    checks.append("state 0 with muscles ENABLED differs by up to %.3g (passive/default muscle "
                  "forces; excluded from the fixtures)"
                  % np.abs(tau_mus - np.array([r[2] for r in tau_rows[:len(cnames)]])).max())

    if tag == "generic":
        worst_pf = 0.0
        for sid in EXT_STATE_IDS:
            q, qd, qdd = draw_state(rng, coords)
            set_state(model, state, coords, uidx, q, qd)
            forces = []
            for bname in EXT_BODIES:
                F = rng.uniform(-800, 800, 3)
                origin = vec3(model.getBodySet().get(bname).getPositionInGround(state))
                p = origin + rng.uniform(-0.1, 0.1, 3)
                T = rng.uniform(-10, 10, 3)
                forces.append((bname, F, p, T))
                f_rows.append([sid, bname] + list(F) + list(p) + list(T))
            solver = osim.InverseDynamicsSolver(model)
            tau = np.array(tau_in_model_order(
                solve_with_forces(model, state, solver, udot_vector(uidx, qdd), forces), uidx))
            tau_pf = prescribed_force_check(model_path, q, qd, qdd, forces)
            worst_pf = max(worst_pf, np.abs(tau - tau_pf).max())
            emit(sid, q, qd, qdd, tau, GRAVITY)
        checks.append("external forces: manual body forces vs PrescribedForce model: %.3g"
                      % worst_pf)
    for c in checks:
        print("  sanity: " + c)
    write_csv(os.path.join(outdir, "golden_id_states_%s.csv" % tag),
              ["state_id", "coordinate", "q", "qdot", "qddot"], st_rows, written)
    write_csv(os.path.join(outdir, "golden_id_tau_%s.csv" % tag),
              ["state_id", "coordinate", "tau"], tau_rows, written)
    write_csv(os.path.join(outdir, "golden_id_gravity_%s.csv" % tag),
              ["state_id", "gx", "gy", "gz"], grav_rows, written)
    if f_rows:
        write_csv(os.path.join(outdir, "golden_id_forces_%s.csv" % tag), FORCE_HEADER,
                  f_rows, written)
    return checks


def read_sto(path):
    with open(path) as fh:
        lines = fh.read().splitlines()
    k = next(i for i, l in enumerate(lines) if l.strip().lower() == "endheader")
    header = lines[k + 1].split("\t")
    data = np.array([[float(x) for x in l.split()] for l in lines[k + 2:] if l.strip()])
    return header, data


def walk(shared, outdir, written):
    src = os.path.join(shared, "data", "opensim", "subject01_walk1")
    tmp = tempfile.mkdtemp(prefix="sinew_id_")
    cwd = os.getcwd()
    checks = []
    try:
        for f in WALK_FILES:
            shutil.copy(os.path.join(src, f), tmp)
        os.chdir(tmp)
        print("[walk] running InverseDynamicsTool in %s" % tmp)
        tool = osim.InverseDynamicsTool(os.path.join(tmp, WALK_FILES[0]))
        assert tool.run()
        tool_sto = os.path.join(tmp, "ResultsInverseDynamics", "InverseDynamicsOutput.sto")
        shutil.copy(tool_sto, os.path.join(outdir, "golden_id_subject01_walk.sto"))
        with open(tool_sto) as fh:
            nlines = sum(1 for _ in fh)
        written.append((os.path.join(outdir, "golden_id_subject01_walk.sto"), nlines,
                        os.path.getsize(tool_sto)))
        print("  wrote %-45s %6d lines %8d bytes" % ("tests/golden/golden_id_subject01_walk.sto",
                                                   nlines, os.path.getsize(tool_sto)))
        tool_header, tool_data = read_sto(tool_sto)

        # --- Reproduce the tool: model + ExternalLoads, muscles excluded.
        model = osim.Model(os.path.join(tmp, "subject01_simbody.osim"))
        model.finalizeFromProperties()
        loads = osim.ExternalLoads(os.path.join(tmp, "subject01_walk1_grf.xml"), True)
        model.addModelComponent(loads)
        state = model.initSystem()
        fs = model.getForceSet()
        for i in range(fs.getSize()):
            if osim.Muscle.safeDownCast(fs.get(i)) is not None:
                fs.get(i).setAppliesForce(state, False)
        coords = coords_of(model)
        cnames = [c.getName() for c in coords]
        uidx = u_index_map(model, state, coords)

        # Same sequence as InverseDynamicsTool::run (OpenSim 4.6):
        sto = osim.Storage(os.path.join(tmp, "subject01_walk1_ik.mot"))
        sto.pad(sto.getSize() // 2)
        sto.lowpassIIR(6.0)
        if sto.isInDegrees():
            model.getSimbodyEngine().convertDegreesToRadians(sto)
        splines = osim.GCVSplineSet(5, sto)
        t0 = max(sto.getFirstTime(), 0.4)
        t1 = min(sto.getLastTime(), 1.6)
        i0, i1 = sto.findIndex(t0), sto.findIndex(t1)
        times = [sto.getStateVector(i).getTime() for i in range(i0, i1 + 1)]
        assert len(times) == tool_data.shape[0]
        checks.append("times vs tool output time column: %.3g s"
                      % np.abs(np.array(times) - tool_data[:, 0]).max())

        efs = [osim.ExternalForce.safeDownCast(loads.get(i)) for i in range(loads.getSize())]
        for ef in efs:
            assert ef.getForceExpressedInBodyName() == "ground"
            assert ef.getPointExpressedInBodyName() == "ground"
        solver = osim.InverseDynamicsSolver(model)
        time_rows, st_rows, f_rows, tau_rows = [], [], [], []
        tau_direct, tau_manual = [], []
        for sid, t in enumerate(times):
            d = {}
            for deriv in (0, 1, 2):
                d[deriv] = []
                for c in cnames:
                    f = splines.get(c)
                    x = osim.Vector(1, t)
                    if deriv == 0:
                        d[deriv].append(f.calcValue(x))
                    else:
                        d[deriv].append(f.calcDerivative(osim.StdVectorInt([0] * deriv), x))
            q, qd, qdd = (np.array(d[k]) for k in (0, 1, 2))
            set_state(model, state, coords, uidx, q, qd, time=t)
            udot = udot_vector(uidx, qdd)
            # (a) the tool's way: model forces (gravity + ExternalForces) from the state.
            tau_direct.append(tau_in_model_order(solver.solve(state, udot), uidx))
            # (b) explicit: gravity + the ExternalForce values written to the CSV.
            forces = []
            for ef in efs:
                F = vec3(ef.getForceAtTime(t))
                p = vec3(ef.getPointAtTime(t))
                T = vec3(ef.getTorqueAtTime(t))
                bname = ef.get_applied_to_body()
                forces.append((bname, F, p, T))
                f_rows.append([sid, bname] + list(F) + list(p) + list(T))
            tau = tau_in_model_order(solve_with_forces(model, state, solver, udot, forces), uidx)
            tau_manual.append(tau)
            time_rows.append([sid, t])
            for i, c in enumerate(cnames):
                st_rows.append([sid, c, q[i], qd[i], qdd[i]])
                tau_rows.append([sid, c, tau[i]])
        tau_direct = np.array(tau_direct)
        tau_manual = np.array(tau_manual)
        # tool output columns -> model order
        col = {}
        for k, h in enumerate(tool_header[1:], start=1):
            col[h.rsplit("_", 1)[0]] = k
        tool_mo = tool_data[:, [col[c] for c in cnames]]
        checks.append("tool .sto columns are in mobility order: %s"
                      % ([h.rsplit("_", 1)[0] for h in tool_header[1:]] ==
                         mobility_order_names(coords, uidx)))
        checks.append("solve(state) with ExternalLoads vs explicit body forces: %.3g N/N*m"
                      % np.abs(tau_direct - tau_manual).max())
        err = np.abs(tau_manual - tool_mo)
        rel = err / np.maximum(np.abs(tool_mo), 1.0)
        checks.append("golden_id_walk_tau vs tool .sto (printed with limited digits): "
                      "max abs %.3g, max abs/max(|tau|,1) %.3g" % (err.max(), rel.max()))
        ref_path = os.path.join(src, "reference_results", "InverseDynamicsOutput.sto")
        if os.path.isfile(ref_path):
            rh, rd = read_sto(ref_path)
            rcol = {h.rsplit("_", 1)[0]: k for k, h in enumerate(rh[1:], start=1)}
            ref_mo = rd[:, [rcol[c] for c in cnames]]
            checks.append("(info) 4.6 vs shipped older reference ID output: max abs %.3g"
                          % np.abs(ref_mo - tool_mo).max())
    finally:
        os.chdir(cwd)
        shutil.rmtree(tmp, ignore_errors=True)
    for c in checks:
        print("  sanity: " + c)
    write_csv(os.path.join(outdir, "golden_id_walk_times.csv"), ["state_id", "time"],
              time_rows, written)
    write_csv(os.path.join(outdir, "golden_id_walk_states.csv"),
              ["state_id", "coordinate", "q", "qdot", "qddot"], st_rows, written)
    write_csv(os.path.join(outdir, "golden_id_walk_forces.csv"), FORCE_HEADER, f_rows, written)
    write_csv(os.path.join(outdir, "golden_id_walk_tau.csv"), ["state_id", "coordinate", "tau"],
              tau_rows, written)
    return checks


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shared", default=os.path.join(REPO, "..", "shared"),
                    help="shared directory (default: <repo>/../shared)")
    ap.add_argument("--out", default=os.path.join(REPO, "tests", "golden"),
                    help="output directory (default: <repo>/tests/golden)")
    ap.add_argument("--tags", default=",".join(MODELS),
                    help="comma-separated model tags (default: all: %s); the subject01 walk "
                         "runs with subject01" % ",".join(MODELS))
    args = ap.parse_args()
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("warn")
    print("OpenSim %s" % osim.__version__)
    shared = os.path.abspath(args.shared)
    outdir = os.path.abspath(args.out)
    os.makedirs(outdir, exist_ok=True)
    written = []
    tags = args.tags.split(",")
    for tag in tags:
        path = os.path.join(shared, "data", "opensim", MODELS[tag])
        if not os.path.isfile(path):
            sys.exit("model not found: %s (use --shared)" % path)
        random_states(tag, path, outdir, written)
    if "subject01" in tags:
        walk(shared, outdir, written)
    total = sum(s for _, _, s in written)
    print("total: %d files, %d bytes (largest %d bytes)"
          % (len(written), total, max(s for _, _, s in written)))


if __name__ == "__main__":
    main()
