//! Motions (issue 5's targets: evaluating the spline and its derivatives for a frame of all
//! coordinates in under 1 µs; importing the CMU walk with the IK fit well under a second).
//!
//! `cargo bench --bench motion` (the import bench needs `../shared`).

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};

fn bench(c: &mut Criterion) {
    let file = sinew::input::motion_file::embedded("walk").unwrap();
    let model = file.scaled_model(&sinew::gait2392()).unwrap().compile().unwrap();
    let motion = file.motion_for(&model, Path::new("walk")).unwrap();
    let n = model.nq();
    let (mut q, mut v, mut a) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut g = c.benchmark_group("motion");
    g.bench_function("spline_eval_23_coordinates", |b| {
        let mut t = 0.0;
        b.iter(|| {
            t = (t + 0.0137) % motion.duration;
            motion.eval(black_box(t), &mut q, &mut v, &mut a);
        });
    });
    // Imports with no flags, as a user runs them: rig recognition, unit/axes/calibration
    // detection, scaling, the IK fit of every frame and the plausibility checks.
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/mocap");
    for (name, file) in [
        ("import_cmu_walk_343_frames", "walk_cmu_02_01.bvh"),
        ("import_cmu_jump_2751_frames", "jump_cmu_01_01.bvh"),
        ("import_bandai_walk_102_frames", "rigs/bandai_dataset-2_walk-turn-left_normal_001.bvh"),
    ] {
        let clip = shared.join(file);
        if !clip.exists() {
            eprintln!("{} absent: {name} not measured", clip.display());
            continue;
        }
        let bvh = sinew::io::bvh::read_bvh(&clip).unwrap();
        let base = sinew::gait2392();
        g.sample_size(10);
        g.bench_function(name, |b| {
            b.iter(|| {
                sinew::input::bvh::import_bvh(black_box(&bvh), &base, &sinew::input::bvh::BvhImportOptions::default())
                    .unwrap()
            });
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
