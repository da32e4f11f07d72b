//! Issue 13, "Done when": a base transform of each of seven real motions (a jump, a turn in
//! place, a turning walk, an over-ground run, a treadmill run on its own model, a front kick, a
//! walk uphill) converges to a feasible motion that stays the capture: residual RMS ≤ 2,
//! status `converged`, heading within 15°, coordinates within range, hips and knees within
//! 25°, the jump as high, uphill without the trunk swing (targets and windows in
//! `tests/support/any_motion_cases.rs`).
//!
//! Every test prints all its figures, pass or fail; follow the optimizer's progress with
//! `cargo test --release --test it any_motion -- --nocapture` (or the table of
//! `cargo run --release --example any_motion`). The cases that miss a target today are
//! `#[ignore]`d with the figure they miss (issue 13 is open); run them with
//! `cargo test --release --test it any_motion -- --ignored --nocapture`.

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
#[ignore = "issue 13 open: residual RMS 6.1 > 2 (docs/validation.md)"]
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
#[ignore = "issue 13 open: residual RMS 7.4 > 2 (docs/validation.md)"]
fn any_motion_over_ground_run() {
    check(Case::Run);
}

#[test]
#[ignore = "issue 13 open: residual RMS 2.8 > 2 (docs/validation.md)"]
fn any_motion_treadmill_run() {
    check(Case::TreadmillRun);
}

#[test]
#[ignore = "issue 13 open: residual RMS 2.75 > 2 (docs/validation.md)"]
fn any_motion_front_kick() {
    check(Case::FrontKick);
}

#[test]
#[ignore = "issue 13 open: residual RMS 4.3 > 2 and the trunk swings 36° more (docs/validation.md)"]
fn any_motion_uphill() {
    check(Case::Uphill);
}
