//! Issue 17's "keep optimizing": a transformation goes on from where it stopped
//! (`TransformOptions::resume`, `Transformed::resume`), a window's padded span included.

use sinew::model::fatigue::FatigueModel;
use sinew::spacetime::{Control, Status};
use sinew::transform::{
    Conditions, Repetitions, TransformError, TransformOptions, Transformed, WINDOW_PADDING, transform_window,
};

const WINDOW: (f64, f64) = (0.4, 1.4);

fn weak_leg() -> Conditions {
    Conditions { strength: vec![("right_leg".into(), 0.5)], ..Conditions::default() }
}

/// Every iterate seen: the pass, the iteration, the total.
type Seen = Vec<(usize, u64, f64)>;

/// The window transformed with `options`, and every iterate it reported.
fn run(conditions: &Conditions, options: &TransformOptions) -> (Result<Transformed, TransformError>, Seen) {
    let walk = sinew::input::open_motion("walk", &sinew::gait2392(), "gait2392", &Default::default()).unwrap();
    let mut seen = Vec::new();
    let result = transform_window(&walk.spec, &walk.motion, WINDOW, WINDOW_PADDING, conditions, options, &mut |p| {
        seen.push((p.pass, p.iterate.iteration, p.iterate.terms.total));
        Control::Continue
    });
    (result, seen)
}

/// A second pass stopped after 3 iterations goes on from its last iterate: the continued pass
/// starts at exactly the total where the first run stopped, the first pass is not run again,
/// and the continued run ends lower, converged.
#[test]
fn keep_optimizing_goes_on_from_the_last_iterate() {
    let short = TransformOptions { sample_rate: 40.0, iterations: 3, ..Default::default() };
    let (stopped, _) = run(&weak_leg(), &short);
    let stopped = stopped.unwrap();
    let last = stopped.report.passes.last().unwrap();
    assert_eq!(last.name, "second pass");
    assert_eq!(last.status, Status::MaxIterations, "{}", last.reason);
    let stopped_total = last.after.total;

    let more = TransformOptions { resume: Some(stopped.resume.clone()), ..short.clone() };
    let more = TransformOptions { iterations: 400, ..more };
    let (resumed, seen) = run(&weak_leg(), &more);
    let resumed = resumed.unwrap();
    // The first pass is not run again: its motion and report are the stopped run's.
    let names: Vec<&str> = resumed.report.passes.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["first pass", "second pass"]);
    assert_eq!(resumed.report.passes[0].iterations, stopped.report.passes[0].iterations);
    assert_eq!(resumed.report.passes[0].after.total, stopped.report.passes[0].after.total);
    assert!(seen.iter().all(|&(pass, _, _)| pass == 1), "only the second pass iterates");
    assert_eq!(resumed.resume.first_pass, stopped.resume.first_pass);
    assert_eq!(resumed.first_pass, stopped.first_pass);
    let (_, iteration, start_total) = seen[0];
    assert_eq!(iteration, 0);
    let rel = (start_total - stopped_total).abs() / stopped_total;
    println!(
        "stopped after 3 iterations at {stopped_total:.6e}; continued from {start_total:.6e} (rel {rel:.1e}) to {:.6e}, {:?} in {} iterations",
        resumed.report.passes[1].after.total, resumed.report.passes[1].status, resumed.report.passes[1].iterations
    );
    assert!(rel < 1e-9, "the continued pass starts at {start_total}, the stopped one ended at {stopped_total}");
    let after = &resumed.report.passes[1];
    assert!(after.after.total < stopped_total, "{} vs {stopped_total}", after.after.total);
    assert_eq!(after.status, Status::Converged, "{}", after.reason);
    // The result is the window, as before (its duration is a variable of the problem).
    let window = WINDOW.1 - WINDOW.0;
    for d in [stopped.motion.duration, resumed.motion.duration] {
        assert!((d - window).abs() < 0.1 * window, "duration {d} s for a {window} s window");
    }
}

/// Repetitions are refused (each depends on the fatigue of the ones before), and so is a resume
/// point from another window.
#[test]
fn keep_optimizing_refuses_repetitions_and_a_result_of_another_window() {
    let short = TransformOptions { sample_rate: 40.0, iterations: 2, first_pass_iterations: 2, ..Default::default() };
    let (stopped, _) = run(&weak_leg(), &short);
    let stopped = stopped.unwrap();
    let more = TransformOptions { resume: Some(stopped.resume.clone()), ..short.clone() };
    let reps = Conditions {
        repetitions: Some(Repetitions {
            count: 3,
            rest: 1.0,
            model: FatigueModel::ThreeCompartment,
            fatigability: 10.0,
        }),
        ..weak_leg()
    };
    let err = run(&reps, &more).0.unwrap_err();
    assert!(matches!(err, TransformError::Resume(_)), "{err}");
    assert!(err.to_string().contains("repetitions"), "{err}");

    let walk = sinew::input::open_motion("walk", &sinew::gait2392(), "gait2392", &Default::default()).unwrap();
    let err = transform_window(&walk.spec, &walk.motion, (0.2, 0.9), WINDOW_PADDING, &weak_leg(), &more, &mut |_| {
        Control::Continue
    })
    .unwrap_err();
    assert!(matches!(err, TransformError::Resume(_)), "{err}");
    assert!(err.to_string().contains("transform it anew"), "{err}");
}
