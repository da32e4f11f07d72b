//! Issue 15: weakness that looks like weakness. The per-frame effort counts a weakened muscle's
//! force as the activation it needs (force over the strength it has left), and the targeted
//! weaknesses of the right leg (`sinew demo weak-…`) are checked against the signatures the
//! literature reports, on the embedded walk (no `../shared` needed).

use sinew::dynamics::Environment;
use sinew::experiments::Experiment;
use sinew::frame::{BalanceMode, Contacts, FrameInput, FrameOptions, FrameProblem, Request};

/// One frame of the embedded walk in right stance: with the right soleus at half strength
/// and its capacity nowhere near binding, the effort `(f/(s F0))²` costs its force four times
/// as much, so the problem hands load to the gastrocnemii (same plantarflexion torque).
#[test]
fn a_weakened_muscle_hands_its_load_to_its_synergists_before_its_capacity_binds() {
    let base = sinew::gait2392();
    let opened = sinew::input::open_motion("walk", &base, "gait2392", &Default::default()).unwrap();
    let model = opened.spec.compile().unwrap();
    let id = |n: &str| model.muscles().iter().position(|m| m.name == n).unwrap_or_else(|| panic!("no muscle {n}"));
    let (soleus, gas) = (id("soleus_r"), [id("med_gas_r"), id("lat_gas_r")]);
    let n = model.nq();
    let (mut q, mut v, mut a) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut problem = FrameProblem::new(&model, FrameOptions::new(&model));
    let mut solve = |t: f64, strength: &[f64]| {
        opened.motion.eval(t, &mut q, &mut v, &mut a);
        let input = FrameInput {
            q: &q,
            v: &v,
            a: &a,
            env: Environment { gravity: model.gravity, loads: &[], bands: &[] },
            strength,
            contacts: Contacts::Detect,
        };
        problem.solve(&model, &input, Request { gradient: false, balance: BalanceMode::Off }).unwrap();
        problem.solution().clone()
    };
    let full = vec![1.0; model.nmuscles()];
    // The frame of the first 1.2 s where the right soleus works hardest at no more than a third
    // of its capacity (early stance), so that half its strength still suffices.
    let t = (0..72)
        .map(|k| f64::from(k) / 60.0)
        .map(|t| (t, solve(t, &full)))
        .filter(|(_, s)| s.activations[soleus] <= 0.33)
        .max_by(|x, y| x.1.forces[soleus].total_cmp(&y.1.forces[soleus]))
        .unwrap()
        .0;
    let strong = solve(t, &full);
    let mut half = full.clone();
    half[soleus] = 0.5;
    let weak = solve(t, &half);
    let f_gas = |s: &sinew::frame::FrameSolution| gas.iter().map(|&m| s.forces[m]).sum::<f64>();
    println!(
        "t = {t:.3} s: soleus {:.0} -> {:.0} N (activation {:.2} -> {:.2}), gastrocnemii {:.0} -> {:.0} N",
        strong.forces[soleus],
        weak.forces[soleus],
        strong.activations[soleus],
        weak.activations[soleus],
        f_gas(&strong),
        f_gas(&weak)
    );
    assert!(strong.forces[soleus] > 100.0, "the soleus works in midstance: {} N", strong.forces[soleus]);
    assert!(weak.activations[soleus] < 0.9, "half the strength is enough, the bound does not bind");
    assert!(
        weak.forces[soleus] < 0.8 * strong.forces[soleus],
        "the weak soleus keeps its force: {} -> {} N",
        strong.forces[soleus],
        weak.forces[soleus]
    );
    assert!(
        f_gas(&weak) > f_gas(&strong) + 0.1 * (strong.forces[soleus] - weak.forces[soleus]),
        "no synergist took load"
    );
}

/// The experiment's checks all hold: the signature and both passes converged (the runner of
/// the paper's six, `experiments::run`, prints the figures and checks).
fn assert_all_hold(e: Experiment) {
    let outcome = crate::experiments::run(e);
    assert_eq!(outcome.checks.len(), 3, "the signature and two converged passes");
}

/// Right hip abductors ×0.1: the trunk leans over the stance leg (Trendelenburg compensation;
/// Moco's hip-abductor weakness example): lateral tilt range +3.9° (4.6° → 8.5°) on the CMU
/// walk. On a held-out walk (Bandai's turning walk) it is +0.6° only (docs/validation.md).
#[test]
fn weak_hip_abductors_lean_the_trunk_sideways() {
    assert_all_hold(Experiment::WeakAbductors);
}

/// Right dorsiflexors ×0.05: the foot should drop in swing (or the knee lift it: steppage).
/// Neither appears: the ankle in swing changes by −0.01°, the swing knee by +0.05°; the reserve
/// torque (residual RMS 0.32 N·m) carries what the dorsiflexors cannot (docs/validation.md).
#[test]
#[ignore = "issue 15 open: no foot drop (ankle in swing -0.0 deg, target <= -5; docs/validation.md)"]
fn weak_dorsiflexors_drop_the_foot_in_swing() {
    assert_all_hold(Experiment::WeakDorsiflexors);
}

/// Right plantarflexors ×0.2: push-off with less plantarflexion (Ong 2019). Not reached: the
/// peak changes by +0.01° (docs/validation.md).
#[test]
#[ignore = "issue 15 open: push-off plantarflexion +0.0 deg, target <= -5 (docs/validation.md)"]
fn weak_plantarflexors_push_off_less() {
    assert_all_hold(Experiment::WeakPlantarflexors);
}

/// A sanity check of the fatigue dynamics against a published repetition-to-failure figure:
/// Puchaud et al. 2024 report about 20 biceps curls to failure. Each curl is taken as 2 s under
/// a demand of 70 % of maximum (a heavy set, near 75 % of one repetition maximum) and 1 s
/// unloaded; failure is the first moment the capacity left, `1 − MF`, falls below the demand.
/// The calibrated three-compartment model (Frey-Law 2012's general rates, fatigability 1)
/// fails at curl 27, the same order as the measurement (the count moves to 17 with 3 s under
/// load, to 15 at 80 %: docs/validation.md).
#[test]
fn calibrated_fatigue_fails_a_heavy_curl_set_after_tens_of_repetitions() {
    use sinew::model::fatigue::{FatigueModel, FatigueState, PhParams, ThreeCompartmentParams, fatigue_step};
    let (three, ph) = (ThreeCompartmentParams::GENERAL, PhParams::default());
    let curls_to_failure = |demand: f64, load: f64| {
        let mut s = FatigueState::fresh(FatigueModel::ThreeCompartment, &ph);
        for curl in 1..=200 {
            for _ in 0..(load / 0.01).round() as usize {
                s = fatigue_step(&s, &three, &ph, 1.0, demand, 0.01);
                if s.capacity(&ph) < demand {
                    return curl;
                }
            }
            s = fatigue_step(&s, &three, &ph, 1.0, 0.0, 1.0);
        }
        usize::MAX
    };
    let (heavy, longer, heavier) = (curls_to_failure(0.7, 2.0), curls_to_failure(0.7, 3.0), curls_to_failure(0.8, 2.0));
    println!("curls to failure: {heavy} (70 %, 2 s), {longer} (70 %, 3 s), {heavier} (80 %, 2 s)");
    assert!((10..=40).contains(&heavy), "{heavy} curls: not the order of Puchaud 2024's ~20");
    assert!(longer < heavy && heavier < heavy, "more load must fail sooner");
}
