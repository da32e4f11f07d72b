//! Inverse dynamics against OpenSim 4.6's `InverseDynamicsSolver` (fixtures from
//! `tools/golden/gen_id_golden.py`): random states with upright and 30°-tilted gravity, states
//! with external forces on both feet, and the subject01 walk from the ID tool's own filtered
//! states and ground reactions. Targets: 1e-8 relative (1e-6 N·m absolute) on random states,
//! 1e-6 N·m on the walk from the same states.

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

fn check_tau(model: &Model, states: &BTreeMap<String, State>, tau_file: &str, abs_tol: f64, rel_tol: f64) {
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
    check_tau(&model, &s, "golden_id_tau_generic.csv", 1e-6, 1e-8);
}

#[test]
fn subject01_random_states_match_opensim_inverse_dynamics() {
    let Some(path) = shared("opensim/subject01_walk1/subject01_simbody.osim", "subject01 ID golden") else { return };
    let model = sinew::io::read_osim(&path).unwrap().spec.compile().unwrap();
    let mut s = states(&model, "golden_id_states_subject01.csv");
    add_gravity(&mut s, "golden_id_gravity_subject01.csv");
    check_tau(&model, &s, "golden_id_tau_subject01.csv", 1e-6, 1e-8);
}

#[test]
fn subject01_walk_from_opensims_filtered_states_matches_the_id_tool() {
    let Some(path) = shared("opensim/subject01_walk1/subject01_simbody.osim", "subject01 walk ID golden") else {
        return;
    };
    let model = sinew::io::read_osim(&path).unwrap().spec.compile().unwrap();
    let mut s = states(&model, "golden_id_walk_states.csv");
    add_forces(&model, &mut s, "golden_id_walk_forces.csv");
    check_tau(&model, &s, "golden_id_walk_tau.csv", 1e-6, 1e-8);
}
