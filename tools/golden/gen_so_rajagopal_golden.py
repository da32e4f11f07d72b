#!/usr/bin/env python3
"""Generate Rajagopal 2016 static-optimization golden fixtures for Sinew from OpenSim 4.6.

Runs OpenSim's StaticOptimization (AnalyzeTool + StaticOptimization + StatesReporter, built
in code) on Rajagopal2016.osim over a walk with NO external loads: six residual
CoordinateActuators on the pelvis coordinates (optimal force RESIDUAL_F0, controls
unbounded) are added to the model, which keeps its own lumbar and arm CoordinateActuators.
Activation exponent 2, use_muscle_physiology true, no coordinate filtering
(lowpass_cutoff_frequency_for_coordinates = -1). Writes into <repo>/tests/golden/:

    golden_so_rajagopal_motion.mot        the input motion (Sinew's transform of CMU 02_01
                                          onto Rajagopal2016), rewritten in radians (see
                                          write_motion_fixture) with %.9g; OpenSim runs on
                                          exactly this file
    golden_so_rajagopal_activations.sto   time + one column per muscle (SO activations)
    golden_so_rajagopal_forces.sto        time + every non-muscle actuator's force (the
                                          model's CoordinateActuators, then the residuals
                                          res_<pelvis coordinate>), N or N*m, and SO's
                                          'Constraint violation' of the frame (2-norm of
                                          the acceleration error; > 1e-6 where it failed)
    golden_so_rajagopal_states.csv        frame,time,coordinate,q,qdot,qddot: the states the
                                          SO frames were solved at (q, qdot from a
                                          StatesReporter in the same run; qddot the SO's
                                          target, d/dt of GCVSplineSet(5) of the speeds)

Every STEP-th row of the motion is an SO frame (step_interval). Values are printed with
%.10g (motion and states %.9g) to keep the fixtures small (< 300 KB in all).

Usage:  python3.11 tools/golden/gen_so_rajagopal_golden.py [--shared PATH] [--motion MOT]
                                                         [--out DIR] [--step N]
"""
import argparse
import ctypes
import os
import shutil
import sys
import tempfile
import time

import numpy as np
import opensim as osim

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MODEL_REL = os.path.join("data", "opensim", "models", "Rajagopal2016.osim")
MOTION_FIXTURE = "golden_so_rajagopal_motion.mot"
DEFAULT_MOTION = "/tmp/rajrun/raj_walk.mot"
PELVIS = ("pelvis_tilt", "pelvis_list", "pelvis_rotation", "pelvis_tx", "pelvis_ty",
          "pelvis_tz")
RESIDUAL_F0 = 10000.0   # N or N*m per unit control: residuals cost (F/1e4)^2, i.e. cheap
STEP = 4                # SO on every 4th row of the 120 Hz motion (30 Hz)
FMT = "%.10g"
MOT_FMT = "%.9g"    # the motion and the states


def storage_arrays(sto):
    """(labels without time, times, data[n_rows, n_cols]) of an OpenSim Storage."""
    lab = sto.getColumnLabels()
    labels = [lab.get(i) for i in range(1, lab.getSize())]
    times, rows = [], []
    for i in range(sto.getSize()):
        sv = sto.getStateVector(i)
        d = sv.getData()
        times.append(sv.getTime())
        rows.append([d.get(k) for k in range(d.getSize())])
    return labels, np.array(times), np.array(rows)


def write_motion_fixture(src, dst, model_path):
    """Copy of `src` in SI units (inDegrees=no), numbers printed with MOT_FMT.

    OpenSim's degree conversion (SimbodyEngine::convertDegreesToRadians) skips coordinates
    whose motion type is not Rotational, and Rajagopal's patella coordinates
    knee_angle_*_beta are "Coupled": from a file in degrees the tool keeps them in degrees,
    assembly pulls q back onto the coupler but the speeds stay 57 times too large (the
    quadriceps' lengthening speeds with them). In radians nothing is converted."""
    m = osim.Model(model_path)
    cs = m.getCoordinateSet()
    translational = {cs.get(i).getName() for i in range(cs.getSize())
                     if cs.get(i).getMotionType() == osim.Coordinate.Translational}
    with open(src) as fh:
        lines = fh.read().splitlines()
    k = next(i for i, l in enumerate(lines) if l.strip().lower() == "endheader")
    head = lines[:k]
    deg = any(l.strip().lower() == "indegrees=yes" for l in head)
    head = ["inDegrees=no" if l.strip().lower().startswith("indegrees=") else l for l in head]
    labels = lines[k + 1].split("\t")
    scale = [1.0 if (c == "time" or c in translational or not deg) else np.pi / 180.0
             for c in labels]
    out = head + [lines[k], lines[k + 1]]
    for l in lines[k + 2:]:
        if l.strip():
            out.append("\t".join(MOT_FMT % (float(x) * s) for x, s in zip(l.split(), scale)))
    with open(dst, "w", newline="\n") as fh:
        fh.write("\n".join(out) + "\n")


def write_sto(path, name, labels, times, data, written):
    out = [name, "version=1", "nRows=%d" % len(times), "nColumns=%d" % (len(labels) + 1),
           "inDegrees=no",
           "Sinew golden fixture (tools/golden/gen_so_rajagopal_golden.py): OpenSim 4.6 "
           "StaticOptimization on Rajagopal2016, printed with %s." % FMT,
           "endheader", "\t".join(["time"] + list(labels))]
    for t, row in zip(times, data):
        out.append("\t".join([FMT % t] + [FMT % v for v in row]))
    with open(path, "w", newline="\n") as fh:
        fh.write("\n".join(out) + "\n")
    written.append((path, os.path.getsize(path)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shared", default=os.path.join(REPO, "..", "shared"))
    ap.add_argument("--motion", default=None,
                    help="input motion (default: the fixture if present, else %s)"
                    % DEFAULT_MOTION)
    ap.add_argument("--out", default=os.path.join(REPO, "tests", "golden"))
    ap.add_argument("--step", type=int, default=STEP)
    args = ap.parse_args()
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("info")
    print("OpenSim %s" % osim.__version__)
    model_path = os.path.join(os.path.abspath(args.shared), MODEL_REL)
    outdir = os.path.abspath(args.out)
    os.makedirs(outdir, exist_ok=True)
    fixture_mot = os.path.join(outdir, MOTION_FIXTURE)
    motion = args.motion or (fixture_mot if os.path.isfile(fixture_mot) else DEFAULT_MOTION)
    written, checks = [], []
    if os.path.abspath(motion) != fixture_mot:
        write_motion_fixture(motion, fixture_mot, model_path)
        print("motion %s -> %s" % (motion, fixture_mot))
    written.append((fixture_mot, os.path.getsize(fixture_mot)))

    tmp = tempfile.mkdtemp(prefix="sinew_so_raj_")
    cwd = os.getcwd()
    try:
        os.chdir(tmp)
        # ---- the model: Rajagopal2016 + six pelvis residual CoordinateActuators
        model = osim.Model(model_path)
        for c in PELVIS:
            a = osim.CoordinateActuator(c)
            a.setName("res_" + c)
            a.setOptimalForce(RESIDUAL_F0)
            a.setMinControl(-np.inf)
            a.setMaxControl(np.inf)
            model.addForce(a)
        model.finalizeConnections()
        model.printToXML(os.path.join(tmp, "model.osim"))
        shutil.copy(fixture_mot, os.path.join(tmp, "motion.mot"))
        mstore = osim.Storage(os.path.join(tmp, "motion.mot"))
        t0, t1 = mstore.getFirstTime(), mstore.getLastTime()

        # ---- the tool (written to XML and read back: the tool loads its model there)
        tool = osim.AnalyzeTool()
        tool.setName("raj")
        tool.setModelFilename("model.osim")
        tool.setCoordinatesFileName("motion.mot")
        tool.setLowpassCutoffFrequency(-1.0)
        tool.setInitialTime(t0)
        tool.setFinalTime(t1)
        tool.setResultsDir("results")
        tool.setReplaceForceSet(False)
        so = osim.StaticOptimization()
        so.setName("StaticOptimization")
        so.setStartTime(t0)
        so.setEndTime(t1)
        so.setStepInterval(args.step)
        so.setActivationExponent(2.0)
        so.setUseMusclePhysiology(True)
        so.setUseModelForceSet(True)
        tool.getAnalysisSet().cloneAndAppend(so)
        sr = osim.StatesReporter()
        sr.setName("StatesReporter")
        sr.setStartTime(t0)
        sr.setEndTime(t1)
        sr.setStepInterval(args.step)
        sr.setInDegrees(False)
        tool.getAnalysisSet().cloneAndAppend(sr)
        tool.printToXML(os.path.join(tmp, "setup.xml"))
        tool = osim.AnalyzeTool(os.path.join(tmp, "setup.xml"))
        # the C++ console output (SO's per-frame "time = ... Constraint violation = ..."
        # lines and its failure messages) goes to a log file, parsed below
        log_path = os.path.join(tmp, "run.log")
        libc = ctypes.CDLL(None)
        sys.stdout.flush()
        libc.fflush(None)
        saved = os.dup(1)
        fd = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.dup2(fd, 1)
        os.close(fd)
        try:
            w0 = time.perf_counter()
            ok = tool.run()
            wall = time.perf_counter() - w0
        finally:
            libc.fflush(None)
            os.dup2(saved, 1)
            os.close(saved)
        log = open(log_path).read().splitlines()
        perf = [l for l in log if l.startswith("time = ")]
        viol = np.array([float(l.rsplit("=", 1)[1]) for l in perf])
        failed = [l for l in log if "could not find a solution" in l]
        print("[log] %d SO frames logged, %d failures ('could not find a solution'); "
              "first failure lines: %s" % (len(perf), len(failed), " | ".join(
                  [l for l in log if "Optimizer failed" in l][:1] + failed[:2])))
        print("[log] frames with constraint violation > 1e-6: " + ", ".join(
            "%s (%.3g)" % (l.split()[2], v) for l, v in zip(perf, viol) if v > 1e-6))
        print("[run] AnalyzeTool.run() -> %s in %.1f s" % (ok, wall))
        m = tool.getModel()
        aset = m.getAnalysisSet()
        so = osim.StaticOptimization.safeDownCast(aset.get("StaticOptimization"))
        sr = osim.StatesReporter.safeDownCast(aset.get("StatesReporter"))
        a_lab, a_t, a_dat = storage_arrays(so.getActivationStorage())
        f_lab, f_t, f_dat = storage_arrays(so.getForceStorage())
        s_lab, s_t, s_dat = storage_arrays(sr.getStatesStorage())
        assert np.array_equal(a_t, f_t)
        n = len(a_t)
        assert len(viol) == n, (len(viol), n)
        for l, t in zip(perf, a_t):
            assert abs(float(l.split()[2]) - t) < 1e-8, (l, t)
        checks.append("SO frames %d, t = %.6g ... %.6g; states-reporter rows %d"
                      % (n, a_t[0], a_t[-1], len(s_t)))

        muscles = [m.getMuscles().get(i).getName() for i in range(m.getMuscles().getSize())]
        acts = m.getActuators()
        others = [acts.get(i).getName() for i in range(acts.getSize())
                  if osim.Muscle.safeDownCast(acts.get(i)) is None]
        assert a_lab == muscles + others, a_lab
        assert f_lab[:len(muscles) + len(others)] == muscles + others, f_lab
        ia = list(range(len(muscles)))
        io = [f_lab.index(c) for c in others]
        lo = [osim.Muscle.safeDownCast(acts.get(muscles[0])).getMinControl()]
        checks.append("muscles %d (min_control of the first: %g), other actuators %d: %s"
                      % (len(muscles), lo[0], len(others), " ".join(others)))
        write_sto(os.path.join(outdir, "golden_so_rajagopal_activations.sto"),
                  "Rajagopal2016 SO activations", muscles, a_t, a_dat[:, ia], written)
        write_sto(os.path.join(outdir, "golden_so_rajagopal_forces.sto"),
                  "Rajagopal2016 SO actuator forces", others + ["constraint_violation"], f_t,
                  np.column_stack([f_dat[:, io], viol]), written)

        # ---- states: q, qdot as the SO frames saw them; qddot the SO's spline target
        cs = m.getCoordinateSet()
        coords = []
        for i in range(cs.getSize()):
            c = cs.get(i)
            j = c.getJoint().getName()
            coords.append((c.getName(), "/jointset/%s/%s/value" % (j, c.getName()),
                           "/jointset/%s/%s/speed" % (j, c.getName()),
                           c.getMotionType() == osim.Coordinate.Rotational))
        ss = tool.getStatesStorage()
        ss_lab, ss_t, ss_dat = storage_arrays(ss)
        splines = osim.GCVSplineSet(5, ss)
        rows = []
        for t in a_t:
            k = int(np.argmin(np.abs(s_t - t)))
            assert s_t[k] == t, (t, s_t[k])
            rows.append(k)
        Q = np.zeros((n, len(coords)))
        U = np.zeros_like(Q)
        A = np.zeros_like(Q)
        dq_tool = 0.0
        for j, (c, ql, ul, rot) in enumerate(coords):
            sp = splines.get(ul)
            for f, k in enumerate(rows):
                Q[f, j] = s_dat[k, s_lab.index(ql)]
                U[f, j] = s_dat[k, s_lab.index(ul)]
                A[f, j] = sp.calcDerivative(osim.StdVectorInt([0]), osim.Vector(1, float(a_t[f])))
                kk = int(np.argmin(np.abs(ss_t - a_t[f])))
                dq_tool = max(dq_tool, abs(ss_dat[kk, ss_lab.index(ql)] - Q[f, j]),
                              abs(ss_dat[kk, ss_lab.index(ul)] - U[f, j]))
        checks.append("StatesReporter q, qdot vs the tool's states storage (before any "
                      "assembly): max %.3g" % dq_tool)
        # q against the motion file
        ml, mt, md = storage_arrays(mstore)
        worst = (0.0, "")
        for j, (c, _, _, rot) in enumerate(coords):
            for f, t in enumerate(a_t):
                k = int(np.argmin(np.abs(mt - t)))
                v = md[k, ml.index(c)]  # the fixture motion is in SI units
                if abs(v - Q[f, j]) > worst[0]:
                    worst = (abs(v - Q[f, j]), c)
        checks.append("q vs the motion file: max %.3g (%s)" % worst)
        krows = []
        for f in range(n):
            for j, (c, _, _, _) in enumerate(coords):
                krows.append("%d,%s,%s,%s,%s,%s" % (f, FMT % a_t[f], c, MOT_FMT % Q[f, j],
                                                   MOT_FMT % U[f, j], MOT_FMT % A[f, j]))
        p = os.path.join(outdir, "golden_so_rajagopal_states.csv")
        with open(p, "w", newline="\n") as fh:
            fh.write("frame,time,coordinate,q,qdot,qddot\n" + "\n".join(krows) + "\n")
        written.append((p, os.path.getsize(p)))

        # ---- summary
        act = a_dat[:, ia]
        print("[summary] activations: max %.4f, %.1f %% at the lower bound (< %.4g)"
              % (act.max(), 100 * (act < lo[0] + 1e-4).mean(), lo[0] + 1e-4))
        for c in others:
            v = f_dat[:, f_lab.index(c)]
            print("    %-16s RMS %9.3f  max |.| %9.3f" % (c, np.sqrt(np.mean(v ** 2)),
                                                        np.abs(v).max()))
        top = sorted(zip(act.mean(axis=0), muscles), reverse=True)[:10]
        print("    top mean activation: " + ", ".join("%s %.2f" % (m_, v) for v, m_ in top))
    finally:
        os.chdir(cwd)
        shutil.rmtree(tmp, ignore_errors=True)
    for c in checks:
        print("  sanity: " + c)
    for p, s in written:
        print("  %-50s %8d bytes" % (os.path.relpath(p, REPO), s))
    print("total %d bytes" % sum(s for _, s in written))


if __name__ == "__main__":
    main()
