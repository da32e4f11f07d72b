//! Issue 13, "Done when": a base transform of each of seven real motions (a jump, a turn in
//! place, a turning walk, an over-ground run, a treadmill run on its own model, a front kick, a
//! walk uphill) converges to a feasible motion that stays the capture: residual RMS ≤ 2 at
//! its frames and between them (at twice its frame rate), status `converged`, heading within 15°, coordinates within range, hips and knees within
//! 25°, the jump as high, uphill without the trunk swing (targets and windows in
//! `tests/support/any_motion_cases.rs`).
//!
//! Every test prints all its figures, pass or fail; follow the optimizer's progress with
//! `cargo test --release --test it any_motion -- --nocapture` (or the table of
//! `cargo run --release --example any_motion`). All seven meet every target since the first
//! pass relaxes its tracking while it is not feasible (`TransformOptions::relaxations`; the
//! run and the kick).

#[path = "../support/any_motion_cases.rs"]
mod cases;

use cases::Case;

use crate::common::shared;

fn check(case: Case) {
    let test = format!("any_motion: {}", case.name());
    for file in case.files() {
        if shared(file, &test).is_none() {
            return;
        }
    }
    let prepared = cases::prepare(case, &cases::data_dir()).unwrap_or_else(|e| panic!("{e}"));
    let outcome = cases::run(&prepared).unwrap_or_else(|e| panic!("{e}"));
    println!("{outcome}");
    let failures = outcome.failures();
    assert!(
        failures.is_empty(),
        "{outcome}\n{} misses {} target(s):\n  {}",
        case.name(),
        failures.len(),
        failures.join("\n  ")
    );
}

#[test]
fn any_motion_jump() {
    check(Case::Jump);
}

#[test]
fn any_motion_turn_in_place() {
    check(Case::TurnInPlace);
}

#[test]
fn any_motion_turning_walk() {
    check(Case::TurningWalk);
}

#[test]
fn any_motion_over_ground_run() {
    check(Case::Run);
}

#[test]
fn any_motion_treadmill_run() {
    check(Case::TreadmillRun);
}

#[test]
fn any_motion_front_kick() {
    check(Case::FrontKick);
}

#[test]
fn any_motion_uphill() {
    check(Case::Uphill);
}

/// `TransformOptions::stance_replans` (issue 13's stance-edge lead): on the front kick the
/// residual sits partly at stance edges; two re-plans lower it (measured 2.98 → 2.38 N·m RMS at
/// 60 Hz, not refined) and the pass stays converged, the motion the capture.
#[test]
fn issue_13_stance_replans_lower_the_kick_s_residual_and_it_stays_converged() {
    let case = Case::FrontKick;
    for file in case.files() {
        if shared(file, "stance re-planning on the front kick").is_none() {
            return;
        }
    }
    let data = cases::data_dir();
    // At the resolution and the tracking weight given (not refined, not relaxed), so that the
    // two first passes compare.
    let base = cases::run(
        &cases::prepare_with(case, &data, |o| {
            o.refinements = 0;
            o.relaxations = 0;
        })
        .unwrap(),
    )
    .unwrap();
    let replanned = cases::run(
        &cases::prepare_with(case, &data, |o| {
            o.stance_replans = 2;
            o.refinements = 0;
            o.relaxations = 0;
        })
        .unwrap_or_else(|e| panic!("{e}")),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let (a, b) = (&base.passes[0], &replanned.passes[0]);
    println!("front kick: residual RMS {:.3} → {:.3} with 2 re-plans ({})", a.residual_rms, b.residual_rms, b.reason);
    assert!(b.residual_rms < 0.95 * a.residual_rms, "{} → {}", a.residual_rms, b.residual_rms);
    assert_eq!(b.status, sinew::spacetime::Status::Converged, "{}", b.reason);
    assert!(b.reason.contains("stance re-planned"), "{}", b.reason);
    // Still the capture: every target but the residual's holds as before.
    let others = |o: &cases::Outcome| o.failures().into_iter().filter(|f| !f.contains("residual")).collect::<Vec<_>>();
    assert_eq!(others(&replanned), others(&base), "{replanned}");
}

/// Where no frame beside a stance keeps a residual above the feasibility level (the embedded
/// walk), re-planning changes nothing.
#[test]
fn issue_13_stance_replans_leave_a_feasible_walk_alone() {
    let walk = sinew::input::open_motion("walk", &sinew::gait2392(), "gait2392", &Default::default()).unwrap();
    let window = sinew::input::crop(&walk.motion, 0.0, 1.2).unwrap();
    let run = |n: usize| {
        let options = sinew::transform::TransformOptions { stance_replans: n, ..Default::default() };
        sinew::transform::transform(&walk.spec, &window, &Default::default(), &options, &mut |_| {
            sinew::spacetime::Control::Continue
        })
        .unwrap()
    };
    let (plain, replanned) = (run(0), run(3));
    assert_eq!(plain.motion.control, replanned.motion.control);
    assert_eq!(plain.report.passes[0].reason, replanned.report.passes[0].reason);
    assert_eq!(plain.report.passes[0].iterations, replanned.report.passes[0].iterations);
}
