//! Issue 13: a pass's result checked between its frames, and refined onto frames and knots
//! twice as dense (`sinew::transform::resolution`, `TransformOptions::refinements`).

use sinew::input::{OpenOptions, open_motion};
use sinew::spacetime::Control;
use sinew::transform::{Conditions, TransformOptions, transform};

/// The embedded front kick at a resolution too coarse for it (30 Hz, knots every 0.1 s): the first
/// pass is refined once onto 60 Hz and 0.05 s knots, from its own result, and the refinement is
/// kept only if its residual between its frames is lower; with `refinements: 0` nothing is
/// (the tracking is not relaxed here: `relaxations: 0`, so that only refinement acts).
#[test]
fn issue_13_a_coarse_first_pass_is_refined_onto_frames_and_knots_twice_as_dense() {
    let gait = sinew::gait2392();
    let opened = open_motion("kick_front", &gait, "gait2392", &OpenOptions::default()).unwrap();
    let run = |refinements: usize| {
        let options =
            TransformOptions { sample_rate: 30.0, spacing: 0.1, refinements, relaxations: 0, ..Default::default() };
        transform(&opened.spec, &opened.motion, &Conditions::default(), &options, &mut |_| Control::Continue).unwrap()
    };
    let show = |r: &sinew::transform::Transformed| {
        for p in &r.report.passes {
            println!(
                "  {}: {:?}, {} iterations, residual RMS {:.3}, {:?}, superseded {}",
                p.name, p.status, p.iterations, p.residual.rms, p.resolution, p.superseded
            );
        }
        println!("  verdict: {:?}", r.report.verdict());
    };
    let plain = run(0);
    show(&plain);
    assert_eq!(plain.report.passes.len(), 1);
    let coarse = plain.report.passes[0].clone();
    let res = coarse.resolution.expect("the pass records its resolution");
    assert_eq!((res.sample_rate, res.spacing), (30.0, 0.1));
    let coarse_between = res.between_frames_rms.expect("checked between its frames");
    assert!(coarse_between.is_finite() && coarse_between > 0.0);
    let nf = plain.frames.time.len();

    let refined = run(1);
    show(&refined);
    let passes = &refined.report.passes;
    assert_eq!(passes.len(), 2, "one refinement");
    // The coarse pass is the same as without refinement (same start, same iterations).
    let same = passes.iter().find(|p| p.resolution.unwrap().sample_rate == 30.0).unwrap();
    assert_eq!(same.after.total.to_bits(), coarse.after.total.to_bits());
    let fine = passes.iter().find(|p| p.resolution.unwrap().sample_rate != 30.0).unwrap();
    let fr = fine.resolution.unwrap();
    // Knots halved, and the same whole number of frame steps in every span.
    let spans = plain.motion.n_control() - 3;
    let per_span = ((nf - 1) as f64 / spans as f64).round() as usize;
    let steps = 2 * spans * per_span;
    assert!((fr.sample_rate - steps as f64 / opened.motion.duration).abs() < 1e-9, "{}", fr.sample_rate);
    assert!((fr.spacing - 0.05).abs() < 0.01, "knots halved: {}", fr.spacing);
    let fine_between = fr.between_frames_rms.unwrap();
    // Exactly one of the two is superseded, the last is the result, and the result is the one
    // more feasible between its frames.
    assert_eq!(passes.iter().filter(|p| p.superseded).count(), 1);
    let last = passes.last().unwrap();
    assert!(!last.superseded && last.name == "first pass");
    if fine_between < coarse_between {
        assert_eq!(last.resolution.unwrap().sample_rate, fr.sample_rate);
        assert_eq!(refined.frames.time.len(), steps + 1, "frames doubled");
        assert_eq!(refined.motion.n_control(), 2 * plain.motion.n_control() - 3, "knots doubled");
    } else {
        assert_eq!(last.resolution.unwrap().sample_rate, 30.0);
        assert_eq!(refined.frames.time.len(), nf);
    }
}

/// Issue 13: a first pass that converges but is not feasible at its frames (the embedded kick
/// at 30 Hz and 0.1 s knots, not refined) halves its tracking weight and goes on from its
/// result, up to `relaxations` times, until it is feasible; every relaxed pass is in the report
/// under its weight, the result is the most feasible, and keeping optimizing goes on at the
/// weight it ended with.
#[test]
fn issue_13_an_infeasible_first_pass_relaxes_its_tracking() {
    let gait = sinew::gait2392();
    let opened = open_motion("kick_front", &gait, "gait2392", &OpenOptions::default()).unwrap();
    let options = |relaxations: usize| TransformOptions {
        sample_rate: 30.0,
        spacing: 0.1,
        refinements: 0,
        relaxations,
        ..Default::default()
    };
    let run = |o: &TransformOptions| {
        transform(&opened.spec, &opened.motion, &Conditions::default(), o, &mut |_| Control::Continue).unwrap()
    };
    let plain = run(&options(0));
    assert_eq!(plain.report.passes.len(), 1);
    let tight = plain.report.passes[0].residual.rms;
    let relaxed = run(&options(3));
    for p in &relaxed.report.passes {
        println!(
            "  {}: {:?}, {} iterations, residual RMS {:.3}, superseded {}",
            p.name, p.status, p.iterations, p.residual.rms, p.superseded
        );
    }
    assert!(tight > sinew::transform::FEASIBLE_RESIDUAL_RMS, "the case is meant to start infeasible: {tight}");
    let passes = &relaxed.report.passes;
    assert!(passes.len() >= 2 && passes.len() <= 4, "{} passes", passes.len());
    // The first is the plain pass, under its weight; each relaxed one halves it.
    assert_eq!(passes[0].name, "first pass, tracking 2000");
    assert_eq!(passes[0].after.total.to_bits(), plain.report.passes[0].after.total.to_bits());
    for (k, p) in passes[..passes.len() - 1].iter().enumerate() {
        assert!(p.superseded);
        assert_eq!(p.name, format!("first pass, tracking {:.0}", 2000.0 / f64::from(1 << k)));
    }
    let last = passes.last().unwrap();
    assert!(!last.superseded && last.name == "first pass");
    assert_eq!(last.status, sinew::spacetime::Status::Converged, "{}", last.reason);
    assert!(last.residual.rms < tight, "{} against {tight}", last.residual.rms);
    // A relaxation continues while infeasible: fewer than three means it became feasible.
    if passes.len() < 4 {
        assert!(last.residual.rms <= sinew::transform::FEASIBLE_RESIDUAL_RMS, "{}", last.residual.rms);
    }
    let weight = relaxed.resume.first_tracking.expect("the weight it ended with");
    assert_eq!(weight, 2000.0 / f64::from(1 << (passes.len() - 1)));
    // Keep optimizing: at the relaxed weight the converged result is where it was (at the
    // default weight it would be pulled back towards the capture and its residual would rise).
    let mut again = options(3);
    again.resume = Some(relaxed.resume.clone());
    let resumed = run(&again);
    let r = resumed.report.passes.last().unwrap();
    println!("  resumed: {:?}, {} iterations, residual RMS {:.3}", r.status, r.iterations, r.residual.rms);
    assert_eq!(resumed.report.passes.len(), 1);
    assert!(r.iterations <= 5 && (r.residual.rms - last.residual.rms).abs() < 0.05 * last.residual.rms, "{r:?}");
}
