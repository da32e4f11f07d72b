//! Issue 6's and 13's speed targets: the spacetime objective and its exact gradient (and the
//! Gauss–Newton normal equations) for a 1.2 s walk
//! sampled at 100 Hz (at most 10 ms on this 2-core machine), the limp transformation end to
//! end (at most 10 s), and one fatigued front-kick repetition (the 50-kick experiment, at most
//! 2 minutes, is 50 of them plus the first pass; its wall time is recorded from `sinew demo`).
//!
//! Issue 14's: a transform of a 1.6 s window of a 30-minute `.mot` (the embedded walk's cycle
//! repeated, written to the temporary folder) in under a second.
//!
//! `cargo bench --bench spacetime` (embedded assets only).

use std::hint::black_box;
use std::path::Path;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::DVector;
use sinew::input::crop;
use sinew::job::TransformJob;
use sinew::spacetime::{Control, Problem, SpacetimeOptions, World};
use sinew::transform::{Conditions, Repetitions};
use sinew::transform::{TransformOptions, kick_window, transform};

#[path = "../tests/support/long_clip.rs"]
mod long_clip;

fn clip(name: &str) -> (sinew::model::ModelSpec, Arc<sinew::model::Model>, sinew::solver::motion::Motion) {
    let mf = sinew::input::motion_file::embedded(name).unwrap();
    let spec = mf.scaled_model(&sinew::gait2392()).unwrap();
    let model = Arc::new(spec.compile().unwrap());
    let motion = mf.motion_for(&model, Path::new(name)).unwrap();
    (spec, model, motion)
}

fn bench(c: &mut Criterion) {
    let (spec, model, walk) = clip("walk");
    let mut g = c.benchmark_group("spacetime");
    // J and its gradient: 1.2 s of the walk at 100 Hz (121 frames), warm QPs (an optimizer
    // evaluates near the previous point).
    let m = crop(&walk, 0.0, 1.2).unwrap();
    let mut o = SpacetimeOptions::new(&model);
    o.sample_rate = 100.0;
    let problem = Problem::new(model.clone(), World::default_for(&model), &m, o).unwrap();
    let x = problem.start().clone();
    let mut grad = DVector::zeros(x.len());
    problem.evaluate(&x, Some(&mut grad)).unwrap();
    g.bench_function("objective_and_gradient/walk_1.2s_100Hz", |b| {
        b.iter(|| black_box(problem.evaluate(black_box(&x), Some(&mut grad)).unwrap()))
    });
    // The same with the Gauss–Newton normal equations (what one Levenberg–Marquardt step costs
    // besides its banded solve).
    let mut normal = problem.normal_equations();
    g.bench_function("objective_gradient_normal/walk_1.2s_100Hz", |b| {
        b.iter(|| black_box(problem.evaluate_normal(black_box(&x), &mut grad, &mut normal).unwrap()))
    });
    g.sample_size(10);
    // Issue 13: a converged base transform of 1.6 s of the walk at 60 Hz (one pass).
    let base_window = crop(&walk, 0.0, 1.6).unwrap();
    g.bench_function("transform/base_walk_1.6s", |b| {
        b.iter(|| {
            black_box(
                transform(&spec, &base_window, &Conditions::default(), &TransformOptions::default(), &mut |_| {
                    Control::Continue
                })
                .unwrap(),
            )
        })
    });
    // The limp, end to end: both passes on the demo's 1.6 s of the walk.
    let limp = crop(&walk, 0.0, 1.6).unwrap();
    let cond = Conditions { strength: vec![("right_leg".into(), 0.2)], ..Conditions::default() };
    let options = TransformOptions::default();
    g.bench_function("transform/limp", |b| {
        b.iter(|| black_box(transform(&spec, &limp, &cond, &options, &mut |_| Control::Continue).unwrap()))
    });
    // One fatigued kick repetition (second pass + fatigue integration), from the first pass.
    let (kspec, kmodel, kick) = clip("kick_front");
    let (t0, t1, _) = kick_window(&kmodel, &kick, 0.15).unwrap();
    let kick = crop(&kick, t0, t1).unwrap();
    let first = transform(&kspec, &kick, &Conditions::default(), &options, &mut |_| Control::Continue).unwrap();
    let one = Conditions {
        repetitions: Some(Repetitions {
            count: 1,
            rest: 1.0,
            model: sinew::model::fatigue::FatigueModel::ThreeCompartment,
            fatigability: 10.0,
        }),
        ..Conditions::default()
    };
    let rep_options = TransformOptions { skip_first_pass: true, ..TransformOptions::default() };
    g.bench_function("transform/fatigued_kick_repetition", |b| {
        b.iter(|| {
            black_box(transform(&kspec, &first.first_pass, &one, &rep_options, &mut |_| Control::Continue).unwrap())
        })
    });
    // Issue 14: `sinew transform --motion walk_30min.mot --window 1000.6,1002.2` without its
    // output: open the window (padded) of a seamless 30-minute .mot, plan contacts, transform.
    let long = std::env::temp_dir().join(format!("sinew-bench-walk-30min-{}.mot", std::process::id()));
    long_clip::write_long_walk(&long, 30.0);
    let mut job = TransformJob::new(long.to_str().unwrap());
    job.window = Some([1000.6, 1002.2]);
    g.bench_function("transform/window_of_30_min_mot", |b| {
        b.iter(|| black_box(sinew::job::run(&job, &mut |_| Control::Continue).unwrap()))
    });
    let _ = std::fs::remove_file(&long);
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
