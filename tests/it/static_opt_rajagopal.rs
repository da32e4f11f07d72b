//! Static optimization on Rajagopal 2016 against OpenSim 4.6's StaticOptimization (issue 16),
//! on the states OpenSim used (fixtures by `tools/golden/gen_so_rajagopal_golden.py`: Sinew's
//! transform of the CMU 02_01 walk, every 4th row at 30 Hz, no external loads, six pelvis
//! residual `CoordinateActuator`s of optimal force 1e4 added, the model's own lumbar and arm
//! actuators kept, activation exponent 2, muscle physiology on, no coordinate filtering).
//!
//! Formulations. OpenSim: min Σ aᵢ² + Σ uⱼ² subject to the accelerations exactly, muscle force
//! `aᵢ · F_act,i` (`calcInextensibleTendonActiveFiberForce(s, 1)`: rigid tendon, active part,
//! no passive force), `0.01 ≤ aᵢ ≤ 1` (Millard's `min_control`), actuator force `uⱼ F0ⱼ`.
//! Sinew's SO: min ‖τ_ext‖² + w_root ‖r_root‖² + ε [Σ (fᵢ/F0ᵢ)² + Σ uⱼ²], 0 ≤ fᵢ ≤ F_act,i (its
//! rigid-tendon capacity, active part: `passive_forces` false), so its effort is the force over
//! the *isometric* force, not over the capacity at the current length and speed, and its lower
//! bound is 0. A small ε makes the residuals dear, so the equality holds to a few hundredths of
//! a newton-metre. The second test keeps Sinew's QP (its moment arms, capacities, inverse
//! dynamics, coupler and lock columns) and swaps in OpenSim's cost and bounds, so what differs
//! there is the model, not the formulation.
//!
//! OpenSim's optimizer fails ("Ipopt: Maximum iterations exceeded", "The model appears too weak
//! for static optimization") on some frames: those with a constraint violation above 1e-6 in
//! the fixture are left out of the comparison and counted.

use sinew::dynamics::Environment;
use sinew::frame::{BalanceMode, Contacts, FrameInput, FrameOptions, FrameProblem, Request};
use sinew::model::Model;
use sinew::model::spec::ActuatorSpec;
use sinew::solver::qp::{ActiveSetSolver, QpOptions};
use sinew::states::{MotionStates, states_from_long_table};
use sinew::static_opt::static_optimization;

use crate::common::{golden, shared, table};
use crate::static_opt::{corr, rms};

const PELVIS: [&str; 6] = ["pelvis_tilt", "pelvis_list", "pelvis_rotation", "pelvis_tx", "pelvis_ty", "pelvis_tz"];
/// The residual actuators' optimal force, as in the generator.
const RESIDUAL_F0: f64 = 1e4;
/// Millard's `min_control`: OpenSim's lower bound on SO activations.
const MIN_ACTIVATION: f64 = 0.01;
/// Effort weight ε: effort against squared residuals in N²·m², so residuals cost about
/// 1e3 times more than in the default (ε = 1).
const EFFORT: f64 = 1e-3;

struct Inputs {
    model: Model,
    states: MotionStates,
    /// OpenSim's activations and actuator forces.
    activations: sinew::io::Storage,
    forces: sinew::io::Storage,
    /// Frames where OpenSim's optimizer converged.
    converged: Vec<usize>,
}

/// Rajagopal 2016 from the shared data with the generator's six pelvis residual actuators and
/// no contact points (no ground reaction is chosen: the residuals carry the body, as in
/// OpenSim's run), on OpenSim's states.
fn inputs(test: &str) -> Option<Inputs> {
    let dir = shared("opensim/models", test)?;
    let mut spec = sinew::io::read_osim(&dir.join("Rajagopal2016.osim")).unwrap().spec;
    spec.contact_points.clear();
    for c in PELVIS {
        spec.actuators.push(ActuatorSpec {
            name: format!("res_{c}"),
            coordinate: c.to_string(),
            optimal_force: RESIDUAL_F0,
            min_control: f64::NEG_INFINITY,
            max_control: f64::INFINITY,
        });
    }
    let model = spec.compile().unwrap();
    let states = states_from_long_table(&model, &table("golden_so_rajagopal_states.csv"), "frame", "time").unwrap();
    let activations = sinew::io::read_storage(&golden("golden_so_rajagopal_activations.sto")).unwrap();
    let forces = sinew::io::read_storage(&golden("golden_so_rajagopal_forces.sto")).unwrap();
    assert_eq!(activations.nrows(), states.time.len());
    // The same actuators as OpenSim's run (the model's own, then the residuals).
    let theirs: Vec<&str> =
        forces.labels().iter().map(String::as_str).filter(|l| *l != "constraint_violation").collect();
    let mut ours: Vec<&str> = model.actuators().iter().map(|a| a.name.as_str()).collect();
    let mut sorted = theirs.clone();
    sorted.sort_unstable();
    ours.sort_unstable();
    assert_eq!(ours, sorted, "actuators");
    let violation = forces.column("constraint_violation").unwrap();
    let converged = (0..violation.len()).filter(|&f| violation[f] < 1e-6).collect();
    Some(Inputs { model, states, activations, forces, converged })
}

/// Per-muscle comparison over the converged frames: (RMS difference, correlation, name) per
/// muscle, the pooled RMS difference and the pooled correlation; printed.
fn compare(label: &str, inp: &Inputs, ours: &[Vec<f64>]) -> (Vec<(f64, f64, String)>, f64, f64) {
    let (mut pa, mut pb) = (Vec::new(), Vec::new());
    let mut per = Vec::new();
    for (m, muscle) in inp.model.muscles().iter().enumerate() {
        let b: Vec<f64> = inp.converged.iter().map(|&f| inp.activations.column(&muscle.name).unwrap()[f]).collect();
        let a: Vec<f64> = inp.converged.iter().map(|&f| ours[f][m]).collect();
        per.push((rms(&a, &b), corr(&a, &b), muscle.name.clone()));
        pa.extend_from_slice(&a);
        pb.extend_from_slice(&b);
    }
    let pooled_rms = rms(&pa, &pb);
    let pooled_corr = corr(&pa, &pb);
    per.sort_by(|x, y| y.0.total_cmp(&x.0));
    let mut r: Vec<f64> = per.iter().map(|p| p.0).collect();
    r.sort_by(f64::total_cmp);
    println!(
        "{label}: {} of {} frames (OpenSim converged), {} muscles: activation RMS difference pooled {pooled_rms:.4}, per muscle median {:.4}, max {:.4}; pooled correlation {pooled_corr:.3}",
        inp.converged.len(),
        inp.states.time.len(),
        per.len(),
        r[r.len() / 2],
        r[r.len() - 1],
    );
    println!(
        "  worst: {}",
        per.iter().take(8).map(|(r, c, n)| format!("{n} {r:.3} (corr {c:.2})")).collect::<Vec<_>>().join(", ")
    );
    (per, pooled_rms, pooled_corr)
}

/// Actuator forces against OpenSim's over the converged frames: (name, RMS ours, RMS theirs,
/// RMS difference); printed.
fn compare_actuators(label: &str, inp: &Inputs, ours: &[Vec<f64>]) -> Vec<(String, f64, f64, f64)> {
    let mut out = Vec::new();
    for (k, act) in inp.model.actuators().iter().enumerate() {
        let b: Vec<f64> = inp.converged.iter().map(|&f| inp.forces.column(&act.name).unwrap()[f]).collect();
        let a: Vec<f64> = inp.converged.iter().map(|&f| ours[f][k]).collect();
        let z = vec![0.0; a.len()];
        out.push((act.name.clone(), rms(&a, &z), rms(&b, &z), rms(&a, &b)));
    }
    println!(
        "{label} actuators (RMS ours / theirs / difference): {}",
        out.iter().map(|(n, a, b, d)| format!("{n} {a:.2}/{b:.2}/{d:.2}")).collect::<Vec<_>>().join(", ")
    );
    out
}

#[test]
fn rajagopal_walk_static_optimization_against_opensim() {
    let Some(inp) = inputs("Rajagopal 2016 SO vs OpenSim") else { return };
    let mut options = FrameOptions::new(&inp.model);
    options.effort_weight = EFFORT;
    let run = static_optimization(&inp.model, &inp.states, None, options, None).unwrap();
    assert!(run.frames.iter().all(|f| f.optimal));
    let worst_residual = run.frames.iter().flat_map(|f| f.residuals.iter().map(|r| r.abs())).fold(0.0, f64::max);
    println!(
        "Sinew SO: {} frames in {:.1} ms; largest residual {worst_residual:.4} N·m",
        run.frames.len(),
        run.seconds * 1e3
    );
    let acts: Vec<Vec<f64>> = run.frames.iter().map(|f| f.activations.clone()).collect();
    let (_per, pooled_rms, pooled_corr) = compare("Sinew SO vs OpenSim SO", &inp, &acts);
    let forces: Vec<Vec<f64>> = run.frames.iter().map(|f| f.actuators.clone()).collect();
    let actuators = compare_actuators("Sinew SO", &inp, &forces);
    // Measured (49 converged frames): largest residual 0.64 N·m; activation RMS difference
    // pooled 0.053, per muscle median 0.021, max 0.224 (gaslat_l; the gastrocnemii and
    // semimem_r are the worst: Sinew's effort divides by F0, OpenSim's by the capacity at the
    // current length and speed, so a muscle far from its optimal length is cheaper in Sinew);
    // pooled correlation 0.814. Torque actuators and residuals: RMS differences ≤ 0.16 N·m or N
    // (residuals of up to 750 N RMS).
    assert!(worst_residual < 1.0, "{worst_residual}");
    assert!(pooled_rms < 0.06, "{pooled_rms}");
    assert!(pooled_corr > 0.8, "{pooled_corr}");
    for (name, _, _, d) in actuators {
        assert!(d < 0.5, "{name}: {d}");
    }
}

#[test]
fn rajagopal_walk_sinew_qp_with_opensim_cost_against_opensim() {
    let Some(inp) = inputs("Rajagopal 2016 QP with OpenSim's cost vs OpenSim") else { return };
    let model = &inp.model;
    let (nm, nv) = (model.nmuscles(), model.nv());
    let mut options = FrameOptions::new(model);
    options.effort_weight = EFFORT;
    let mut problem = FrameProblem::new(model, options);
    let strength = vec![1.0; nm];
    let request = Request { gradient: false, balance: BalanceMode::Off };
    let mut solver = None;
    let (mut acts, mut forces) = (Vec::new(), Vec::new());
    let (mut worst_residual, mut worst_at) = (0.0_f64, 0.0);
    let base = nm; // no contact points: the actuator columns follow the muscles
    for f in 0..inp.states.time.len() {
        let input = FrameInput {
            q: &inp.states.q[f],
            v: &inp.states.v[f],
            a: &inp.states.a[f],
            env: Environment { gravity: model.gravity, loads: &[], bands: &[] },
            strength: &strength,
            contacts: Contacts::None,
        };
        problem.assemble(model, &input, request);
        let mut qp = problem.snapshot();
        // OpenSim's cost ε Σ (f/F_act)² and bounds 0.01 F_act ≤ f ≤ F_act.
        let cap: Vec<f64> = qp.upper[..nm].to_vec();
        for m in 0..nm {
            if cap[m] > 0.0 {
                qp.regularization[m] = EFFORT / (cap[m] * cap[m]);
                qp.lower[m] = MIN_ACTIVATION * cap[m];
            }
        }
        let s = solver.get_or_insert_with(|| ActiveSetSolver::new(nv, qp.c.ncols()));
        let sol = s.solve(&qp.view(), &QpOptions::default()).unwrap();
        let frame_worst = sol.residual.iter().fold(0.0_f64, |w, r| w.max(r.abs()));
        if frame_worst > worst_residual {
            worst_residual = frame_worst;
            worst_at = inp.states.time[f];
        }
        acts.push((0..nm).map(|m| if cap[m] > 0.0 { sol.x[m] / cap[m] } else { 0.0 }).collect::<Vec<f64>>());
        forces.push(model.actuators().iter().enumerate().map(|(k, _)| sol.x[base + k]).collect::<Vec<f64>>());
    }
    println!("Sinew QP with OpenSim's cost: largest residual {worst_residual:.4} N·m at t = {worst_at:.3} s");
    let (per, pooled_rms, pooled_corr) = compare("Sinew QP, OpenSim's cost, vs OpenSim SO", &inp, &acts);
    let actuators = compare_actuators("Sinew QP, OpenSim's cost", &inp, &forces);
    let worst_muscle = per[0].0;
    // Measured (49 converged frames): activation RMS difference pooled 0.0034, per muscle
    // median 0.0019, max 0.0140 (sart_l, then glmed1_l 0.010); pooled correlation 0.999;
    // actuators and residuals within 0.16 N·m or N RMS. Largest residual 3.47 N·m at t = 0.499 s,
    // the frame where OpenSim fails too (constraint violation 12.1). What is left is the model (rigid-tendon
    // capacities, dynamics) and the residual rows' weight (Sinew's equality is a penalty).
    assert!(pooled_rms < 0.005, "{pooled_rms}");
    assert!(worst_muscle < 0.02, "{worst_muscle}");
    assert!(pooled_corr > 0.995, "{pooled_corr}");
    for (name, _, _, d) in actuators {
        assert!(d < 0.5, "{name}: {d}");
    }
}
