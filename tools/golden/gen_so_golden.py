#!/usr/bin/env python3
"""Generate static-optimization golden fixtures for Sinew from OpenSim 4.6.

Runs the shipped subject01 setup `setup_static_optimization.xml` (AnalyzeTool +
StaticOptimization) on a temporary copy with the two fixes SOURCES.md names
(external loads -> subject01_walk1_grf.xml; RRA kinematics header
inDegrees=no -> inDegrees=yes) and writes into <repo>/tests/golden/:

    golden_so_activations.sto  time + one column per muscle (SO activations)
    golden_so_forces.sto       time + muscles (tendon force, N) + FX FY FZ MX MY MZ
    golden_so_kinematics.csv   frame,time,coordinate,q,qdot,qddot (the exact states and
                               target accelerations SO used, SI / rad)
    golden_so_grf.csv          frame,time,body,Fx,Fy,Fz,px,py,pz,Tx,Ty,Tz (ExternalLoads
                               at the SO times, in ground)

It also times `AnalyzeTool.run()` (--repeat runs, default 3) and prints the machine.

Usage:  python3 tools/golden/gen_so_golden.py [--shared PATH] [--out DIR] [--repeat N]
"""
import argparse
import ctypes
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time
import xml.etree.ElementTree as ET

import numpy as np
import opensim as osim

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SETUP = "setup_static_optimization.xml"
MODEL = "subject01_simbody_adjusted.osim"
RESIDUALS = "gait2392_SO_weak_Residual_Actuators.xml"
GRF_XML = "subject01_walk1_grf.xml"
GRF_MOT = "subject01_walk1_grf.mot"
KIN = "subject01_walk1_RRA_Kinematics_q.sto"
FILES = (SETUP, MODEL, RESIDUALS, GRF_XML, GRF_MOT, KIN)
RESIDUAL_NAMES = ("FX", "FY", "FZ", "MX", "MY", "MZ")
MAX_BYTES = 400_000
FORCE_HEADER = ["frame", "time", "body", "Fx", "Fy", "Fz", "px", "py", "pz", "Tx", "Ty", "Tz"]
STANCE_FY = 20.0  # N, vertical GRF threshold for "foot in stance" (summary only)


def g(x):
    return "%.17g" % x


def write_csv(path, header, rows, written):
    with open(path, "w", newline="\n") as fh:
        fh.write(",".join(header) + "\n")
        for r in rows:
            fh.write(",".join(g(v) if isinstance(v, (float, np.floating)) else str(v)
                              for v in r) + "\n")
    written.append((path, len(rows), os.path.getsize(path)))
    print("  wrote %-40s %6d rows %9d bytes" % (os.path.relpath(path, REPO), len(rows),
                                               os.path.getsize(path)))


def vec3(v):
    return np.array([v.get(0), v.get(1), v.get(2)])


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


def read_sto(path):
    with open(path) as fh:
        lines = fh.read().splitlines()
    k = next(i for i, l in enumerate(lines) if l.strip().lower() == "endheader")
    header = lines[k + 1].split("\t")
    data = np.array([[float(x) for x in l.split()] for l in lines[k + 2:] if l.strip()])
    return lines[:k], header, data


def write_sto(path, header_lines, labels, times, data, fmt):
    """OpenSim .sto: OpenSim's own header lines (nRows/nColumns updated), tab-separated."""
    out = []
    for l in header_lines:
        if l.startswith("nRows="):
            l = "nRows=%d" % len(times)
        elif l.startswith("nColumns="):
            l = "nColumns=%d" % (len(labels) + 1)
        out.append(l)
    # free-form header line (OpenSim ignores it), before the blank line / endheader
    while out and out[-1] == "":
        out.pop()
    out.append("Sinew golden fixture (tools/golden/gen_so_golden.py): columns trimmed, "
               "values printed with %s from OpenSim's in-memory Storage." % fmt)
    out.append("")
    out.append("endheader")
    out.append("\t".join(["time"] + list(labels)))
    for t, row in zip(times, data):
        out.append("\t".join([fmt % t] + [fmt % v for v in row]))
    text = "\n".join(out) + "\n"
    with open(path, "w", newline="\n") as fh:
        fh.write(text)
    return len(text.encode())


def write_sto_limited(path, header_lines, labels, times, data, written):
    n = write_sto(path, header_lines, labels, times, data, "%.17g")
    fmt = "%.17g"
    if n > MAX_BYTES:
        fmt = "%.10g"
        n = write_sto(path, header_lines, labels, times, data, fmt)
    written.append((path, len(times), n))
    print("  wrote %-40s %6d rows %9d bytes (%d columns + time, %s)"
          % (os.path.relpath(path, REPO), len(times), n, len(labels), fmt))
    return fmt


class TimedSink(osim.LogSink):
    """Collects (perf_counter, message) of every OpenSim log message."""

    def __init__(self):
        super().__init__()
        self.msgs = []

    def sinkImpl(self, msg):
        self.msgs.append((time.perf_counter(), msg))


def run_tool(tmp, log_path):
    """Construct the AnalyzeTool (not timed) and time tool.run(). The C++ console
    output is redirected into log_path."""
    tool = osim.AnalyzeTool(os.path.join(tmp, SETUP))
    sink = TimedSink()
    osim.Logger.addSink(sink)
    libc = ctypes.CDLL(None)
    sys.stdout.flush()
    libc.fflush(None)
    saved = os.dup(1)
    fd = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(fd, 1)
    os.close(fd)
    try:
        t0 = time.perf_counter()
        ok = tool.run()
        t1 = time.perf_counter()
    finally:
        libc.fflush(None)
        os.dup2(saved, 1)
        os.close(saved)
        osim.Logger.removeSink(sink)
    assert ok, "AnalyzeTool.run() failed"
    frames = [(t, m) for t, m in sink.msgs if m.startswith("time = ")]
    starts = [t for t, m in sink.msgs if m.startswith("Executing the analyses")]
    info = {"wall": t1 - t0, "n_frames_logged": len(frames),
            "t_first_frame": frames[0][0] - t0 if frames else float("nan"),
            "t_after_last_frame": t1 - frames[-1][0] if frames else float("nan"),
            "frame_loop": frames[-1][0] - frames[0][0] if frames else float("nan"),
            "t_exec_start": (starts[0] - t0) if starts else float("nan"),
            "msgs": sink.msgs}
    return tool, info


def setup_values(path):
    root = ET.parse(path).getroot()
    at = root.find("AnalyzeTool")
    so = at.find(".//StaticOptimization")

    def txt(node, tag):
        return node.find(tag).text.strip()
    return {
        "model_file": txt(at, "model_file"),
        "force_set_files": txt(at, "force_set_files"),
        "replace_force_set": txt(at, "replace_force_set"),
        "initial_time": float(txt(at, "initial_time")),
        "final_time": float(txt(at, "final_time")),
        "coordinates_file": txt(at, "coordinates_file"),
        "speeds_file": (at.find("speeds_file").text or "").strip(),
        "external_loads_file": txt(at, "external_loads_file"),
        "lowpass_cutoff_frequency_for_coordinates":
            float(txt(at, "lowpass_cutoff_frequency_for_coordinates")),
        "solve_for_equilibrium_for_auxiliary_states":
            txt(at, "solve_for_equilibrium_for_auxiliary_states"),
        "output_precision": txt(at, "output_precision"),
        "step_interval": int(txt(so, "step_interval")),
        "so_start_time": float(txt(so, "start_time")),
        "so_end_time": float(txt(so, "end_time")),
        "activation_exponent": float(txt(so, "activation_exponent")),
        "use_muscle_physiology": txt(so, "use_muscle_physiology"),
        "use_model_force_set": txt(so, "use_model_force_set"),
    }


def prepare_tmp(src):
    tmp = tempfile.mkdtemp(prefix="sinew_so_")
    for f in FILES:
        shutil.copy(os.path.join(src, f), tmp)
        os.chmod(os.path.join(tmp, f), 0o644)
    # Fix 1: external loads (the shipped foot_floor_loads.xml is a pre-4.0 stub).
    p = os.path.join(tmp, SETUP)
    with open(p) as fh:
        text = fh.read()
    old = "<external_loads_file> foot_floor_loads.xml </external_loads_file>"
    assert text.count(old) == 1
    with open(p, "w") as fh:
        fh.write(text.replace(old, "<external_loads_file> %s </external_loads_file>" % GRF_XML))
    # Fix 2: the RRA kinematics are in degrees although the header says no.
    p = os.path.join(tmp, KIN)
    with open(p) as fh:
        lines = fh.read().split("\n")
    k = next(i for i, l in enumerate(lines) if l.strip() == "endheader")
    hits = [i for i in range(k) if lines[i].strip() == "inDegrees=no"]
    assert len(hits) == 1
    lines[hits[0]] = "inDegrees=yes"
    with open(p, "w") as fh:
        fh.write("\n".join(lines))
    return tmp


def machine_string():
    cpu = platform.processor() or "?"
    try:
        with open("/proc/cpuinfo") as fh:
            for l in fh:
                if l.startswith("model name"):
                    cpu = l.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    mem = ""
    try:
        with open("/proc/meminfo") as fh:
            kb = int(fh.readline().split()[1])
            mem = ", %.0f GB RAM" % (kb / 1024 ** 2)
    except (OSError, ValueError, IndexError):
        pass
    return "%s, %d logical CPUs%s, %s %s, Python %s, OpenSim %s" % (
        cpu, os.cpu_count() or 0, mem, platform.system(), platform.release(),
        platform.python_version(), osim.__version__)


def coord_labels(model):
    cs = model.getCoordinateSet()
    out = []
    for i in range(cs.getSize()):
        c = cs.get(i)
        j = c.getJoint().getName()
        out.append((c.getName(), "/jointset/%s/%s/value" % (j, c.getName()),
                    "/jointset/%s/%s/speed" % (j, c.getName()),
                    c.getMotionType() == osim.Coordinate.Rotational))
    return out


def u_index_map(model, state):
    cs = model.getCoordinateSet()
    out = []
    saved = osim.Vector(state.getU())
    for i in range(cs.getSize()):
        state.updU().setToZero()
        cs.get(i).setSpeedValue(state, 1.0)
        u = state.getU()
        nz = [k for k in range(u.size()) if u.get(k) != 0.0]
        assert len(nz) == 1
        out.append(nz[0])
    state.setU(saved)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shared", default=os.path.join(REPO, "..", "shared"),
                    help="shared directory (default: <repo>/../shared)")
    ap.add_argument("--out", default=os.path.join(REPO, "tests", "golden"),
                    help="output directory (default: <repo>/tests/golden)")
    ap.add_argument("--repeat", type=int, default=3,
                    help="number of timed AnalyzeTool.run() calls (default 3)")
    args = ap.parse_args()
    osim.Logger.removeFileSink()
    print("OpenSim %s" % osim.__version__)
    src = os.path.join(os.path.abspath(args.shared), "data", "opensim", "subject01_walk1")
    if not os.path.isfile(os.path.join(src, SETUP)):
        sys.exit("setup not found: %s (use --shared)" % os.path.join(src, SETUP))
    outdir = os.path.abspath(args.out)
    os.makedirs(outdir, exist_ok=True)
    written, checks = [], []
    cwd = os.getcwd()
    tmp = prepare_tmp(src)
    try:
        os.chdir(tmp)
        sv = setup_values(os.path.join(tmp, SETUP))
        print("[setup] " + ", ".join("%s=%s" % kv for kv in sv.items()))
        assert sv["lowpass_cutoff_frequency_for_coordinates"] < 0, "setup filters coordinates"
        print("[setup] lowpass_cutoff_frequency_for_coordinates = %g -> no filtering (kept as "
              "shipped)" % sv["lowpass_cutoff_frequency_for_coordinates"])

        # ---- run (and time) the tool
        runs = []
        for r in range(max(1, args.repeat)):
            tool, info = run_tool(tmp, os.path.join(tmp, "run%d.log" % r))
            la = os.getloadavg()
            print("[run %d] tool.run() %.3f s (first SO frame done after %.3f s, 151-frame loop "
                  "%.3f s, after last frame %.3f s; load avg %.2f %.2f %.2f)"
                  % (r, info["wall"], info["t_first_frame"], info["frame_loop"],
                     info["t_after_last_frame"], *la))
            info["loadavg"] = la
            runs.append((tool, info))
        walls = [i["wall"] for _, i in runs]
        print("[timing] AnalyzeTool.run() wall time over %d runs: min %.3f s, median %.3f s, "
              "max %.3f s" % (len(walls), min(walls), statistics.median(walls), max(walls)))
        per = [i["frame_loop"] / (i["n_frames_logged"] - 1) for _, i in runs]
        print("[timing] SO per frame (log timestamps of consecutive frames): min %.1f ms, "
              "median %.1f ms (x151 = %.3f s)" % (min(per) * 1e3, statistics.median(per) * 1e3,
                                                 151 * min(per)))
        print("[timing] machine: %s" % machine_string())

        tool, info = runs[0]
        log_text = open(os.path.join(tmp, "run0.log")).read()
        warns = [l for l in log_text.splitlines()
                 if l.startswith("[warning]") and ".vtp'" not in l]
        n_vtp = sum(1 for l in log_text.splitlines() if ".vtp'" in l)
        print("[log] during tool.run(): %d warnings (plus %d missing-.vtp ones)%s" % (
            len(warns), n_vtp, (": " + " | ".join(warns[:10])) if warns else ""))
        perf = [l for l in log_text.splitlines() if l.startswith("time = ")]
        viol = np.array([float(l.rsplit("=", 1)[1]) for l in perf])
        checks.append("SO log: %d frames, 'Constraint violation' (2-norm of udot_target - udot) "
                      "max over frames %.3g" % (len(perf), viol.max()))
        fails = [l for l in log_text.splitlines() if "OPTIMIZATION FAILED" in l
                 or "could not find a solution" in l]
        checks.append("optimizer failures reported: %d" % len(fails))

        model = tool.getModel()
        so = osim.StaticOptimization.safeDownCast(model.getAnalysisSet().get("StaticOptimization"))
        a_lab, a_t, a_dat = storage_arrays(so.getActivationStorage())
        f_lab, f_t, f_dat = storage_arrays(so.getForceStorage())
        assert np.array_equal(a_t, f_t)
        n = len(a_t)
        # determinism over the runs
        worst = 0.0
        for t2, _ in runs[1:]:
            so2 = osim.StaticOptimization.safeDownCast(
                t2.getModel().getAnalysisSet().get("StaticOptimization"))
            _, _, a2 = storage_arrays(so2.getActivationStorage())
            _, _, f2 = storage_arrays(so2.getForceStorage())
            worst = max(worst, np.abs(a2 - a_dat).max(), np.abs(f2 - f_dat).max())
        checks.append("repeat runs give identical activations/forces: max diff %.3g" % worst)

        # in-memory storages vs the tool's printed files (output_precision 20)
        res_dir = os.path.join(tmp, "ResultsStaticOptimization")
        a_hdr, a_ph, a_pd = read_sto(os.path.join(res_dir, "subject01_StaticOptimization_activation.sto"))
        f_hdr, f_ph, f_pd = read_sto(os.path.join(res_dir, "subject01_StaticOptimization_force.sto"))
        assert a_ph[1:] == a_lab and f_ph[1:] == f_lab
        checks.append("in-memory storages vs printed .sto (20 decimals): activations %.3g, "
                      "forces %.3g" % (np.abs(a_pd[:, 1:] - a_dat).max(),
                                       np.abs(f_pd[:, 1:] - f_dat).max()))

        muscles = [model.getMuscles().get(i).getName() for i in range(model.getMuscles().getSize())]
        assert a_lab == muscles + list(RESIDUAL_NAMES), a_lab
        # activations: muscles only; forces: muscles + residuals (drop the ExternalForce columns)
        ia = [a_lab.index(m) for m in muscles]
        fcols = muscles + list(RESIDUAL_NAMES)
        iff = [f_lab.index(c) for c in fcols]
        # residual "activations" (controls) equal their forces (optimal_force 1)
        ir_a = [a_lab.index(c) for c in RESIDUAL_NAMES]
        ir_f = [f_lab.index(c) for c in RESIDUAL_NAMES]
        checks.append("residual controls == residual forces (optimal_force 1): %.3g"
                      % np.abs(a_dat[:, ir_a] - f_dat[:, ir_f]).max())
        fa = write_sto_limited(os.path.join(outdir, "golden_so_activations.sto"), a_hdr, muscles,
                               a_t, a_dat[:, ia], written)
        ff = write_sto_limited(os.path.join(outdir, "golden_so_forces.sto"), f_hdr, fcols,
                               f_t, f_dat[:, iff], written)

        # the written .sto files read back with OpenSim's own Storage reader
        for name, cols, ref in (("golden_so_activations.sto", muscles, a_dat[:, ia]),
                                ("golden_so_forces.sto", fcols, f_dat[:, iff])):
            rl_, rt_, rd_ = storage_arrays(osim.Storage(os.path.join(outdir, name)))
            assert rl_ == cols and np.array_equal(rt_, a_t)
            checks.append("%s read back by osim.Storage: max diff %.3g (%s)"
                          % (name, np.abs(rd_ - ref).max(), fa if "activ" in name else ff))

        # ---- kinematics the SO used
        ss = tool.getStatesStorage()
        s_lab, s_t, s_dat = storage_arrays(ss)
        assert not ss.isInDegrees()
        coords = coord_labels(model)
        rows_of = []
        for t in a_t:
            k = int(np.argmin(np.abs(s_t - t)))
            assert s_t[k] == t, (t, s_t[k])
            rows_of.append(k)
        checks.append("SO times = states-storage times (exact); first %.17g last %.17g; "
                      "step %d rows of the %d-row storage" % (a_t[0], a_t[-1],
                                                            rows_of[1] - rows_of[0], len(s_t)))
        # StaticOptimization::begin: GCVSplineSet(5, statesStore); target udot = d/dt of the
        # spline through the speed columns (constructStorage(1), read back at the state time).
        t0c = time.perf_counter()
        splines = osim.GCVSplineSet(5, ss)
        t_spl = time.perf_counter() - t0c
        Q = np.zeros((n, len(coords)))
        U = np.zeros_like(Q)
        A = np.zeros_like(Q)
        for j, (c, ql, ul, rot) in enumerate(coords):
            iq, iu = s_lab.index(ql), s_lab.index(ul)
            sp = splines.get(ul)
            for f, k in enumerate(rows_of):
                Q[f, j] = s_dat[k, iq]
                U[f, j] = s_dat[k, iu]
                A[f, j] = sp.calcDerivative(osim.StdVectorInt([0]), osim.Vector(1, float(a_t[f])))
        checks.append("GCVSplineSet(5, states storage of %d columns) built in %.2f s"
                      % (len(s_lab), t_spl))

        # independent reproduction from the RRA file (AnalyzeTool::loadStatesFromFile ->
        # SimbodyEngine::formCompleteStorages -> Model::formStateStorage)
        eng_model = osim.Model(os.path.join(tmp, MODEL))
        eng_model.initSystem()
        eng = eng_model.getSimbodyEngine()
        raw = osim.Storage(os.path.join(tmp, KIN))
        assert raw.isInDegrees()
        r_lab, r_t, r_dat = storage_arrays(raw)
        rad = osim.Storage(raw)
        eng.convertDegreesToRadians(rad)
        rl, rt, rd = storage_arrays(rad)
        qspl = osim.GCVSplineSet(5, rad)
        ustore = osim.Storage()
        lab = osim.ArrayStr()
        lab.append("time")
        for c in rl:
            lab.append(c)
        ustore.setColumnLabels(lab)
        U_rad = np.zeros_like(rd)
        for j, c in enumerate(rl):
            sp = qspl.get(c)
            for k, t in enumerate(rt):
                U_rad[k, j] = sp.calcDerivative(osim.StdVectorInt([0]), osim.Vector(1, float(t)))
        for k, t in enumerate(rt):
            ustore.append(float(t), osim.Vector(U_rad[k].tolist()))
        uspl = osim.GCVSplineSet(5, ustore)
        d2r = np.pi / 180.0
        worst_q = worst_u = worst_a = worst_qfile = 0.0
        worst_qa = 0.0
        for j, (c, ql, ul, rot) in enumerate(coords):
            jr = rl.index(c)
            for f, k in enumerate(rows_of):
                assert rt[k] == a_t[f]
                q_rep, u_rep = rd[k, jr], U_rad[k, jr]
                worst_q = max(worst_q, abs(q_rep - Q[f, j]))
                worst_u = max(worst_u, abs(u_rep - U[f, j]))
                a_rep = uspl.get(c).calcDerivative(osim.StdVectorInt([0]),
                                                   osim.Vector(1, float(a_t[f])))
                worst_a = max(worst_a, abs(a_rep - A[f, j]))
                worst_qa = max(worst_qa, abs(A[f, j]))
                qf = r_dat[k, r_lab.index(c)] * (d2r if rot else 1.0)
                worst_qfile = max(worst_qfile, abs(qf - Q[f, j]))
        checks.append("q vs RRA file at the SO times (deg * pi/180): max %.3g rad" % worst_qfile)
        checks.append("re-derivation from the RRA file: q %.3g, qdot %.3g, qddot %.3g "
                      "(max |qddot| %.3g)" % (worst_q, worst_u, worst_a, worst_qa))

        krows = []
        for f in range(n):
            for j, (c, _, _, _) in enumerate(coords):
                krows.append([f, a_t[f], c, Q[f, j], U[f, j], A[f, j]])
        write_csv(os.path.join(outdir, "golden_so_kinematics.csv"),
                  ["frame", "time", "coordinate", "q", "qdot", "qddot"], krows, written)

        # ---- a model like the tool's: muscles + residuals + ExternalLoads
        eq = osim.Model(os.path.join(tmp, MODEL))
        rs = osim.ForceSet(os.path.join(tmp, RESIDUALS))
        for i in range(rs.getSize()):
            eq.addForce(rs.get(i).clone())
        eq_loads = osim.ExternalLoads(os.path.join(tmp, GRF_XML), True)
        eq.addModelComponent(eq_loads)
        st = eq.initSystem()
        # ---- ground reactions at the SO times
        # (ExternalForces need a model: the data splines are built when connected)
        efs = [osim.ExternalForce.safeDownCast(eq_loads.get(i)) for i in range(eq_loads.getSize())]
        bodies = [ef.get_applied_to_body() for ef in efs]
        assert bodies == ["calcn_r", "calcn_l"], bodies
        for ef in efs:
            assert ef.getForceExpressedInBodyName() == "ground"
            assert ef.getPointExpressedInBodyName() == "ground"
        grf = np.zeros((n, 2, 9))
        grows = []
        for f, t in enumerate(a_t):
            for b, ef in enumerate(efs):
                F = vec3(ef.getForceAtTime(float(t)))
                p = vec3(ef.getPointAtTime(float(t)))
                T = vec3(ef.getTorqueAtTime(float(t)))
                grf[f, b] = np.concatenate([F, p, T])
                grows.append([f, t, bodies[b]] + list(F) + list(p) + list(T))
        # the SO force storage also reports the ExternalForces as OpenSim applied them
        # (force and torque in ground; the point in the applied-to body's frame, checked below)
        worst_g = 0.0
        so_ext = []
        for b, ef in enumerate(efs):
            pre = "%s_%s_" % (bodies[b], ef.getName())
            cols = [f_lab.index(pre + c) for c in ("Fx", "Fy", "Fz", "px", "py", "pz",
                                                  "Tx", "Ty", "Tz")]
            so_ext.append(f_dat[:, cols])
            for k in (0, 1, 2, 6, 7, 8):
                worst_g = max(worst_g, np.abs(so_ext[b][:, k] - grf[:, b, k]).max())
        checks.append("ExternalForce.getForceAtTime/getTorqueAtTime vs the SO force storage's "
                      "ExternalForce columns: %.3g" % worst_g)
        write_csv(os.path.join(outdir, "golden_so_grf.csv"), FORCE_HEADER, grows, written)

        # ---- equilibrium check: InverseDynamicsSolver with the SO forces applied
        eq_mus = [eq.getMuscles().get(i) for i in range(eq.getMuscles().getSize())]
        assert [m.getName() for m in eq_mus] == muscles
        acts = eq.getActuators()
        act_names = [acts.get(i).getName() for i in range(acts.getSize())]
        assert act_names == fcols, act_names
        sacts = [osim.ScalarActuator.safeDownCast(acts.get(i)) for i in range(acts.getSize())]
        for a in sacts:
            a.overrideActuation(st, True)
        eq_coords = [eq.getCoordinateSet().get(i) for i in range(eq.getCoordinateSet().getSize())]
        uidx = u_index_map(eq, st)
        solver = osim.InverseDynamicsSolver(eq)
        max_res, max_tau = np.zeros(len(coords)), np.zeros(len(coords))
        sign_chk = 0.0
        worst_fopt = 0.0
        worst_pt = 0.0
        fsel = f_dat[:, iff]
        names = [c for c, _, _, _ in coords]
        itx = [names.index(x) for x in ("pelvis_tx", "pelvis_ty", "pelvis_tz")]
        for f in range(n):
            st.setTime(float(a_t[f]))
            for j, c in enumerate(eq_coords):
                c.setValue(st, float(Q[f, j]), False)
                c.setSpeedValue(st, float(U[f, j]))
            udot = osim.Vector(len(uidx), 0.0)
            for j, k in enumerate(uidx):
                udot.set(k, float(A[f, j]))
            for a in sacts:
                a.setOverrideActuation(st, 0.0)
            eq.realizeVelocity(st)
            for b, ef in enumerate(efs):
                loc = vec3(eq.getGround().findStationLocationInAnotherFrame(
                    st, osim.Vec3(*grf[f, b, 3:6]), eq.getBodySet().get(bodies[b])))
                worst_pt = max(worst_pt, np.abs(loc - so_ext[b][f, 3:6]).max())
            # StaticOptimizationTarget::prepareToOptimize (use_muscle_physiology):
            # force = activation * calcInextensibleTendonActiveFiberForce(s, 1.0)
            for i, m in enumerate(eq_mus):
                fo = m.calcInextensibleTendonActiveFiberForce(st, 1.0)
                fo_so = fsel[f, i] / a_dat[f, ia[i]]
                worst_fopt = max(worst_fopt, abs(fo - fo_so) / max(abs(fo), 1.0))
            tau_id = solver.solve(st, udot)
            tau_id = np.array([tau_id.get(k) for k in uidx])
            if f == 0:  # residual sign convention: FX/FY/FZ = -1 * ground-frame force on pelvis
                for r, jx in zip(("FX", "FY", "FZ"), itx):
                    sacts[fcols.index(r)].setOverrideActuation(st, 1.0)
                    eq.realizeVelocity(st)
                    t1v = solver.solve(st, udot)
                    t1v = np.array([t1v.get(k) for k in uidx])
                    e = np.zeros(len(coords)); e[jx] = -1.0   # generalized force of the unit FX
                    sign_chk = max(sign_chk, np.abs((tau_id - t1v)[itx] - e[itx]).max())
                    sacts[fcols.index(r)].setOverrideActuation(st, 0.0)
            for a, v in zip(sacts, fsel[f]):
                a.setOverrideActuation(st, float(v))
            eq.realizeVelocity(st)
            res = solver.solve(st, udot)
            res = np.array([res.get(k) for k in uidx])
            max_res = np.maximum(max_res, np.abs(res))
            max_tau = np.maximum(max_tau, np.abs(tau_id))
        checks.append("residual sign: a unit FX/FY/FZ actuation = force -1 along ground x/y/z "
                      "on the pelvis: %.3g" % sign_chk)
        checks.append("ExternalForce point: the SO force storage's px,py,pz = our ground point "
                      "expressed in the calcn frame: %.3g m" % worst_pt)
        checks.append("muscle force / activation vs calcInextensibleTendonActiveFiberForce"
                      "(state, 1.0): max rel. diff %.3g" % worst_fopt)
        checks.append("ID with the SO forces applied (golden kinematics + ExternalLoads): "
                      "max |unbalanced generalized force| %.3g (N, N*m; max |ID tau| %.3g)"
                      % (max_res.max(), max_tau.max()))

        # ---- summary (not written to the fixtures)
        print("[summary] residuals (N, N*m; forces file values, applied as -value along "
              "ground axes):")
        for r in RESIDUAL_NAMES:
            v = f_dat[:, f_lab.index(r)]
            print("    %s: RMS %.3g, max |.| %.3g, mean %.3g" % (r, np.sqrt(np.mean(v ** 2)),
                                                             np.abs(v).max(), v.mean()))
        for b, side in ((0, "r"), (1, "l")):
            stance = grf[:, b, 1] > STANCE_FY
            act = a_dat[:, ia]
            ms = [m for m in muscles if m.endswith("_" + side)]
            mi = [muscles.index(m) for m in ms]
            st_mean = act[stance][:, mi].mean(axis=0)
            sw_mean = act[~stance][:, mi].mean(axis=0)
            top_st = sorted(zip(st_mean, ms), reverse=True)[:8]
            top_sw = sorted(zip(sw_mean, ms), reverse=True)[:8]
            print("[summary] %s foot: %d stance frames (Fy > %g N), %d swing" % (
                side, stance.sum(), STANCE_FY, (~stance).sum()))
            print("    stance top mean activation: " + ", ".join("%s %.2f" % (m, v) for v, m in top_st))
            print("    swing  top mean activation: " + ", ".join("%s %.2f" % (m, v) for v, m in top_sw))
        sat = a_dat[:, ia] > 0.999
        for i in np.nonzero(sat.any(axis=0))[0]:
            ts = a_t[sat[:, i]]
            print("    saturated (a > 0.999): %-12s %2d frames, t = %.3f ... %.3f"
                  % (muscles[i], len(ts), ts.min(), ts.max()))
        at_bound = (a_dat[:, ia] > 0.999).sum()
        at_lower = (a_dat[:, ia] < 0.0101).mean()
        print("[summary] muscle activations: max %.4f, %d (frame,muscle) pairs > 0.999, "
              "%.1f %% at the 0.01 lower bound (< 0.0101)" % (a_dat[:, ia].max(), at_bound,
                                                              100 * at_lower))
    finally:
        os.chdir(cwd)
        shutil.rmtree(tmp, ignore_errors=True)
    for c in checks:
        print("  sanity: " + c)
    total = sum(s for _, _, s in written)
    print("total: %d files, %d bytes (largest %d bytes)"
          % (len(written), total, max(s for _, _, s in written)))


if __name__ == "__main__":
    main()
