//! Inverse dynamics against OpenSim 4.6's `InverseDynamicsSolver` (fixtures from
//! `tools/golden/gen_id_golden.py`): random states with upright and 30°-tilted gravity, states
//! with external forces on both feet, and the subject01 walk from the ID tool's own filtered
//! states and ground reactions. The targets are 1e-8 relative (1e-6 N·m absolute) on
//! random states and 1e-6 N·m on the walk from the same states; the fixtures are fixed numbers,
//! so the tests hold each comparison to ~20× its measured residual (docs/validation.md).

use std::collections::BTreeMap;

use nalgebra::Vector3;
use sinew::dynamics::{Data, Environment, PointLoad, rnea};
use sinew::model::Model;

use crate::common::{Residual, shared, table};

/// One state: q, v, a (model order), gravity, loads.
pub struct State {
    pub q: Vec<f64>,
    pub v: Vec<f64>,
    pub a: Vec<f64>,
    pub gravity: Vector3<f64>,
    pub loads: Vec<PointLoad>,
}

pub fn states(model: &Model, states_file: &str) -> BTreeMap<String, State> {
    let t = table(states_file);
    let [sid, coord, q, qd, qdd] =
        ["state_id", "coordinate", "q", "qdot", "qddot"].map(|c| t.require_column(c).unwrap());
    let mut out = BTreeMap::new();
    for (r, row) in t.rows.iter().enumerate() {
        let s = out.entry(row[sid].clone()).or_insert_with(|| State {
            q: model.default_q().iter().copied().collect(),
            v: vec![0.0; model.nv()],
            a: vec![0.0; model.nv()],
            gravity: model.gravity,
            loads: Vec::new(),
        });
        let c = model.coordinate_id(&row[coord]).unwrap_or_else(|| panic!("{}", row[coord])).index();
        s.q[c] = t.number(r, q).unwrap();
        s.v[c] = t.number(r, qd).unwrap();
        s.a[c] = t.number(r, qdd).unwrap();
    }
    out
}

pub fn add_gravity(states: &mut BTreeMap<String, State>, file: &str) {
    let t = table(file);
    for (r, row) in t.rows.iter().enumerate() {
        if let Some(s) = states.get_mut(&row[0]) {
            s.gravity = Vector3::new(t.number(r, 1).unwrap(), t.number(r, 2).unwrap(), t.number(r, 3).unwrap());
        }
    }
}

pub fn add_forces(model: &Model, states: &mut BTreeMap<String, State>, file: &str) {
    let t = table(file);
    for (r, row) in t.rows.iter().enumerate() {
        let n = |k: usize| t.number(r, k).unwrap();
        let s = states.get_mut(&row[0]).expect("state of a force row");
        s.loads.push(PointLoad {
            body: model.body_id(&row[1]).unwrap(),
            force: Vector3::new(n(2), n(3), n(4)),
            point: Vector3::new(n(5), n(6), n(7)),
            torque: Vector3::new(n(8), n(9), n(10)),
        });
    }
}

pub(crate) fn check_tau(model: &Model, states: &BTreeMap<String, State>, tau_file: &str, abs_tol: f64, rel_tol: f64) {
    let t = table(tau_file);
    let mut data = Data::new(model);
    let mut res = Residual::new(&format!("{tau_file} generalized force [N·m or N], relative"), rel_tol);
    let mut abs = Residual::new(&format!("{tau_file} generalized force [N·m or N], absolute"), abs_tol);
    let mut current = String::new();
    let mut tau = nalgebra::DVector::zeros(model.nv());
    for (r, row) in t.rows.iter().enumerate() {
        if row[0] != current {
            current = row[0].clone();
            let s = &states[&current];
            let env = Environment { gravity: s.gravity, loads: &s.loads, bands: &[] };
            tau = rnea(model, &mut data, &s.q, &s.v, &s.a, &env).clone();
        }
        let c = model.coordinate_id(&row[1]).unwrap().index();
        let theirs = t.number(r, 2).unwrap();
        let at = || format!("state {} {}", row[0], row[1]);
        abs.add(tau[c], theirs, at);
        // Relative to the size of the largest generalized force of the state (1e-8 relative).
        res.add(tau[c] / (1.0 + theirs.abs()), theirs / (1.0 + theirs.abs()), at);
    }
    abs.check();
    res.check();
}

#[test]
fn generic_random_states_match_opensim_inverse_dynamics() {
    let model = sinew::gait2392().compile().unwrap();
    let mut s = states(&model, "golden_id_states_generic.csv");
    add_gravity(&mut s, "golden_id_gravity_generic.csv");
    add_forces(&model, &mut s, "golden_id_forces_generic.csv");
    assert!(s.values().any(|st| st.gravity.x != 0.0), "tilted gravity states present");
    assert_eq!(s.values().filter(|st| !st.loads.is_empty()).count(), 5);
    // Measured 5.1e-13 N·m absolute, 8.5e-14 relative.
    check_tau(&model, &s, "golden_id_tau_generic.csv", 1e-11, 2e-12);
}

#[test]
fn subject01_random_states_match_opensim_inverse_dynamics() {
    let Some(path) = shared("opensim/subject01_walk1/subject01_simbody.osim", "subject01 ID golden") else { return };
    let model = sinew::io::read_osim(&path).unwrap().spec.compile().unwrap();
    let mut s = states(&model, "golden_id_states_subject01.csv");
    add_gravity(&mut s, "golden_id_gravity_subject01.csv");
    // Measured 4.8e-13 N·m absolute, 2.8e-14 relative.
    check_tau(&model, &s, "golden_id_tau_subject01.csv", 1e-11, 5e-13);
}

#[test]
fn subject01_walk_from_opensims_filtered_states_matches_the_id_tool() {
    let Some(path) = shared("opensim/subject01_walk1/subject01_simbody.osim", "subject01 walk ID golden") else {
        return;
    };
    let model = sinew::io::read_osim(&path).unwrap().spec.compile().unwrap();
    let mut s = states(&model, "golden_id_walk_states.csv");
    add_forces(&model, &mut s, "golden_id_walk_forces.csv");
    // Measured 1.0e-12 N·m absolute, 1.7e-13 relative.
    check_tau(&model, &s, "golden_id_walk_tau.csv", 2e-11, 3e-12);
}

#[test]
fn subject01_walk_end_to_end_from_the_ik_motion_matches_opensim_4_6() {
    // The ID tool's setup (subject01_Setup_InverseDynamics.xml): model subject01_simbody.osim,
    // coordinates subject01_walk1_ik.mot low-pass filtered at 6 Hz, measured ground reactions
    // from subject01_walk1_grf.xml, muscles excluded, t = 0.4 … 1.6 s. The target is
    // 1 N·m; our processing reproduces OpenSim's exactly, so we hold it to 5e-8 N·m: the
    // fixture .sto prints 8 decimals, so the measured 5.0e-9 N·m is its rounding (times:
    // measured 1.0e-13 s).
    let Some(dir) = shared("opensim/subject01_walk1", "subject01 walk end-to-end ID") else { return };
    let model = sinew::io::read_osim(&dir.join("subject01_simbody.osim")).unwrap().spec.compile().unwrap();
    let motion_path = dir.join("subject01_walk1_ik.mot");
    let motion = sinew::io::read_storage(&motion_path).unwrap();
    let loads = sinew::io::read_external_loads(&dir.join("subject01_walk1_grf.xml")).unwrap();
    let states = sinew::states::motion_states(&model, &motion, &motion_path, Some(6.0), Some(0.4), Some(1.6)).unwrap();
    let tau = sinew::states::inverse_dynamics(&model, &states, Some(&loads), &model.gravity).unwrap();
    let ours = sinew::states::generalized_forces_storage(&model, &states.time, &tau);
    let theirs = sinew::io::read_storage(&crate::common::golden("golden_id_subject01_walk.sto")).unwrap();
    assert_eq!(ours.nrows(), theirs.nrows(), "same output frames as the ID tool");
    let mut time = Residual::new("walk end-to-end: output times [s]", 2e-12);
    for (a, b) in ours.time().iter().zip(theirs.time()) {
        time.add(*a, *b, || format!("t = {b}"));
    }
    time.check();
    let mut res = Residual::new("walk end-to-end from the .mot: generalized force [N·m or N]", 5e-8);
    for label in theirs.labels() {
        let (a, b) = (ours.column(label).unwrap_or_else(|| panic!("{label}")), theirs.column(label).unwrap());
        for (k, (x, y)) in a.iter().zip(b).enumerate() {
            res.add(*x, *y, || format!("{label} at t = {}", theirs.time()[k]));
        }
    }
    res.check();
}

#[test]
fn subject01_walk_zmp_from_kinematics_tracks_the_measured_centre_of_pressure() {
    // The ZMP computed from the motion alone (inverse dynamics without the force plates) and the
    // centre of pressure of the measured ground reactions are the same point in theory; they
    // differ by marker, IK and body-segment-parameter errors. Compared where the measured
    // vertical force exceeds 100 N (t = 0.5 … 2.0 s, where the plates have data).
    let Some(dir) = shared("opensim/subject01_walk1", "subject01 ZMP vs CoP") else { return };
    let model = sinew::io::read_osim(&dir.join("subject01_simbody.osim")).unwrap().spec.compile().unwrap();
    let motion_path = dir.join("subject01_walk1_ik.mot");
    let motion = sinew::io::read_storage(&motion_path).unwrap();
    let loads = sinew::io::read_external_loads(&dir.join("subject01_walk1_grf.xml")).unwrap();
    let states = sinew::states::motion_states(&model, &motion, &motion_path, Some(6.0), Some(0.5), Some(2.0)).unwrap();
    let mut data = Data::new(&model);
    let (mut sum2, mut n, mut worst) = (0.0, 0, 0.0_f64);
    let (mut fy_err2, mut fy2) = (0.0, 0.0);
    for (f, &t) in states.time.iter().enumerate() {
        rnea(&model, &mut data, &states.q[f], &states.v[f], &states.a[f], &Environment::gravity(model.gravity));
        let w = data.root_wrench(&model);
        let measured = loads.loads_at(t).unwrap();
        let (mut fy, mut mx, mut mz) = (0.0, 0.0, 0.0);
        for l in &measured {
            let m = l.moment_about([0.0; 3]);
            fy += l.force[1];
            mx += m[0];
            mz += m[2];
        }
        if fy < 100.0 {
            continue;
        }
        let cop = (mz / fy, -mx / fy);
        let z = sinew::dynamics::zmp(&w).expect("the feet push");
        let d = ((z.x - cop.0).powi(2) + (z.z - cop.1).powi(2)).sqrt();
        sum2 += d * d;
        worst = worst.max(d);
        n += 1;
        fy_err2 += (w.f.y - fy).powi(2);
        fy2 += fy * fy;
    }
    let rms = (sum2 / f64::from(n)).sqrt();
    let fy_rel = (fy_err2 / fy2).sqrt();
    println!(
        "ZMP vs measured CoP over {n} frames: RMS {rms:.4} m, max {worst:.4} m; vertical force RMS relative error {fy_rel:.4}"
    );
    assert!(n > 50);
    assert!(rms < 0.05, "RMS {rms}");
    assert!(fy_rel < 0.1, "{fy_rel}");
}

/// Issue 16: the whole inverse-dynamics pipeline on the planar model against OpenSim's own
/// result shipped with it (`gait10dof18musc_subject01/subject01_walk_ID.sto`, from
/// `walk_Setup_ID.xml`: the IK coordinates filtered at 6 Hz, the walk's ground reactions, 0–2.5 s).
/// The states come out on OpenSim's resampled grid (its first stamp at −5e-7 s, before the force
/// data, as OpenSim's); every generalized force agrees to a few thousandths of a newton(-metre),
/// the precision of the filtered states and of the file's eight decimals (measured 1.7e-3 at
/// most, against RMS torques of 14–60 N·m).
#[test]
fn the_planar_subject01_walk_matches_opensim_s_inverse_dynamics_tool() {
    let Some(dir) = shared("opensim/gait10dof18musc_subject01", "gait10dof18musc ID") else { return };
    let model = sinew::io::read_osim(&dir.join("subject01.osim")).unwrap().spec.compile().unwrap();
    let path = dir.join("subject01_walk_IK.mot");
    let motion = sinew::io::read_storage(&path).unwrap();
    let loads = sinew::io::read_external_loads(&dir.join("subject01_walk_grf.xml")).unwrap();
    let states = sinew::states::motion_states(&model, &motion, &path, Some(6.0), Some(0.0), Some(2.5)).unwrap();
    let tau = sinew::states::inverse_dynamics(&model, &states, Some(&loads), &model.gravity).unwrap();
    let opensim = sinew::io::read_storage(&dir.join("subject01_walk_ID.sto")).unwrap();
    assert_eq!(opensim.time().len(), states.time.len(), "the same frames");
    for (a, b) in opensim.time().iter().zip(&states.time) {
        assert!((a - b).abs() < 1e-6, "frame times {a} vs {b}");
    }
    let mut worst: f64 = 0.0;
    for (c, coordinate) in model.coordinates().iter().enumerate() {
        let suffix =
            if coordinate.motion_type == sinew::model::spec::MotionType::Rotational { "moment" } else { "force" };
        let column = opensim.column(&format!("{}_{suffix}", coordinate.name)).expect("OpenSim's column");
        let err = column.iter().zip(&tau).map(|(o, t)| (o - t[c]).abs()).fold(0.0, f64::max);
        println!("{:20} largest difference {err:.2e}", coordinate.name);
        worst = worst.max(err);
    }
    assert!(worst < 5e-3, "{worst:.3e}");
}
