//! The per-frame muscle-force problem (issue 4's targets: one warm-started frame of gait2392 in
//! at most 10 µs; the whole subject01 static optimization, 151 frames including muscle
//! kinematics and inverse dynamics, in at most 10 ms).
//!
//! `cargo bench --bench static_opt` (uses `../shared` for the subject01 run when present;
//! otherwise the generic gait2392 on the committed SO kinematics fixture, with the ground
//! reactions chosen by the problem).

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use sinew::dynamics::Environment;
use sinew::frame::{BalanceMode, Contacts, FrameInput, FrameOptions, FrameProblem, Request};
use sinew::states::MotionStates;
use sinew::static_opt::static_optimization;

/// States of the committed fixture `golden_so_kinematics.csv` (OpenSim's SO frames).
fn fixture_states(model: &sinew::model::Model) -> MotionStates {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/golden_so_kinematics.csv");
    let t = sinew::io::table::read_csv(&path).unwrap();
    sinew::states::states_from_long_table(model, &t, "frame", "time").unwrap()
}

fn bench(c: &mut Criterion) {
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/opensim/subject01_walk1");
    let (model, loads) = if shared.exists() {
        let model =
            sinew::io::read_osim(&shared.join("subject01_simbody_adjusted.osim")).unwrap().spec.compile().unwrap();
        (model, Some(sinew::io::read_external_loads(&shared.join("subject01_walk1_grf.xml")).unwrap()))
    } else {
        eprintln!("../shared absent: benchmarking the generic gait2392 without force plates");
        (sinew::gait2392().compile().unwrap(), None)
    };
    let states = fixture_states(&model);
    let mut options = FrameOptions::new(&model);
    options.thresholds = sinew::dynamics::ContactThresholds { max_height: 0.06, max_speed: 1.6, belt: [0.0; 3] };
    let mut g = c.benchmark_group("static_opt");
    // One frame: the QP alone, warm-started from the previous frame (alternating two frames).
    let mut so = FrameProblem::new(&model, options.clone());
    let full = vec![1.0; model.nmuscles()];
    let request = Request { gradient: false, balance: BalanceMode::Off };
    let input = |f: usize| FrameInput {
        q: &states.q[f],
        v: &states.v[f],
        a: &states.a[f],
        env: Environment { gravity: options.gravity, loads: &[], bands: &[] },
        strength: &full,
        contacts: Contacts::Detect,
    };
    for (name, k) in [("qp_warm_frame_stance", 40), ("qp_warm_frame_swing", 75)] {
        // Two consecutive frames' problems; the solver alternates between them, so each solve
        // is warm-started from the other frame's active set, as in a run.
        let problems: Vec<_> = [k, k + 1]
            .iter()
            .map(|&f| {
                so.assemble(&model, &input(f), request);
                so.snapshot()
            })
            .collect();
        let mut solver = sinew::solver::qp::ActiveSetSolver::new(problems[0].c.nrows(), problems[0].c.ncols());
        let qp = options.qp;
        let mut flip = 0;
        g.bench_function(name, |b| {
            b.iter(|| {
                flip ^= 1;
                black_box(solver.solve(&problems[flip].view(), &qp).unwrap().value)
            });
        });
    }
    g.bench_function("frame_id_capacity_qp", |b| {
        let mut f = 0;
        b.iter(|| {
            f = (f + 1) % states.time.len();
            so.solve(&model, black_box(&input(f)), request).unwrap();
        });
    });
    g.sample_size(30);
    g.bench_function("subject01_151_frames", |b| {
        b.iter(|| static_optimization(&model, black_box(&states), loads.as_ref(), options.clone(), None).unwrap());
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
