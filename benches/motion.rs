//! Motions (issue 5's targets: evaluating the spline and its derivatives for a frame of all
//! coordinates in under 1 µs; importing the CMU walk with the IK fit well under a second).
//!
//! `cargo bench --bench motion` (the import bench needs `../shared`).

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};

#[path = "../tests/support/long_clip.rs"]
mod long_clip;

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
    // A 1.6 s window of a 30-minute `.mot` (the embedded walk's cycle repeated at 60 Hz), as
    // `sinew transform --window` opens it: only the window's rows (with the padding and the
    // filter's margin) parsed, then cut, filtered and fitted (issue 14: the cost follows the
    // window, not the clip; the rest of the file is only scanned).
    let long = std::env::temp_dir().join(format!("sinew-bench-walk-30min-{}.mot", std::process::id()));
    long_clip::write_long_walk(&long, 30.0);
    let base = sinew::gait2392();
    let mut job = sinew::job::TransformJob::new(long.to_str().unwrap());
    job.window = Some([1000.0, 1001.6]);
    let options = sinew::input::OpenOptions { window: Some((1000.0, 1001.6)), ..Default::default() };
    g.bench_function("open_window_of_30_min_mot", |b| {
        b.iter(|| {
            let source = sinew::job::read_source(black_box(&job)).unwrap();
            sinew::input::map_source(&source, &base, "gait2392", &options).unwrap()
        });
    });
    let _ = std::fs::remove_file(&long);
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
