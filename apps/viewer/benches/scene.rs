//! Scene building for one frame of gait2392 with all 92 muscles: FK + muscle kinematics,
//! muscle polylines, capsules, ghost, overlay and grid vertices (what the UI thread does per
//! frame before uploading).
//!
//! `cargo bench -p sinew-viewer --bench scene` (the `fullbody_*` benches: the same on the
//! embedded full-body model)

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use sinew_viewer::App;
use sinew_viewer::scene::{SceneBuffers, SkeletonScene};

fn scene(c: &mut Criterion) {
    let mut app = App::with_settings(Default::default(), None);
    let track = app.state.shown().unwrap().clone();
    let nm = track.model.nmuscles();
    let activations: Vec<f64> = (0..nm).map(|m| m as f64 / nm as f64).collect();
    let q = track.q[track.q.len() / 2].clone();
    let mut skeleton = SkeletonScene::new(track.model.clone());
    let mut out = SceneBuffers::default();
    c.bench_function("skeleton_92_muscles", |b| {
        b.iter(|| {
            out.clear();
            skeleton.add(&mut out, black_box(&q), Some(&activations), Vector3::zeros(), false);
            black_box(out.len())
        });
    });
    // The worst case the window draws: result with activations and the difference colouring,
    // ghost beside, overlay, eight footprints, grid.
    let mut ghost = SkeletonScene::new(track.model.clone());
    let overlay = track.overlay[track.overlay.len() / 2].clone();
    let q_original = track.q[track.q.len() / 4].clone();
    c.bench_function("full_frame_with_ghost", |b| {
        b.iter(|| {
            out.clear();
            skeleton.tint_by_difference(black_box(&q), &q_original, 15f64.to_radians());
            skeleton.add(&mut out, black_box(&q), Some(&activations), Vector3::zeros(), false);
            for k in 0..8 {
                let heel = Vector3::new(0.35 * f64::from(k), 0.0, 0.1);
                out.footprint(heel, heel + Vector3::new(0.2, 0.0, 0.0), 0.09, [0.9, 0.5, 0.1, 1.0]);
            }
            ghost.add(&mut out, black_box(&q), None, Vector3::new(0.0, 0.0, 1.0), true);
            sinew_viewer::scene::add_overlay(&mut out, &overlay, Vector3::zeros());
            sinew_viewer::scene::add_grid(&mut out, -2.0, 6.0);
            black_box(out.clone().len())
        });
    });
    let mut t = 0.0;
    c.bench_function("app_frame_scene", |b| {
        b.iter(|| {
            t = (t + 1.0 / 60.0) % track.duration();
            app.state.time = t;
            let target = app.build_scene();
            black_box((app.scene().lock().unwrap().len(), target))
        });
    });
}

/// The same frame on the full-body model (104 muscles, 14 wraps; issue 17's 4 ms target "with
/// the full-body model"): the embedded full-body walk, result with activations and difference
/// colouring, ghost beside, overlay, grid.
fn fullbody_scene(c: &mut Criterion) {
    let mut app = App::with_settings(Default::default(), None);
    app.open_motion("walk_fullbody", "fullbody");
    let track = app.state.shown().unwrap().clone();
    assert_eq!(track.model.nmuscles(), 104, "the full-body model is open");
    let nm = track.model.nmuscles();
    let activations: Vec<f64> = (0..nm).map(|m| m as f64 / nm as f64).collect();
    let q = track.q[track.q.len() / 2].clone();
    let q_original = track.q[track.q.len() / 4].clone();
    let overlay = track.overlay[track.overlay.len() / 2].clone();
    let mut skeleton = SkeletonScene::new(track.model.clone());
    let mut ghost = SkeletonScene::new(track.model.clone());
    let mut out = SceneBuffers::default();
    c.bench_function("fullbody_full_frame_with_ghost", |b| {
        b.iter(|| {
            out.clear();
            skeleton.tint_by_difference(black_box(&q), &q_original, 15f64.to_radians());
            skeleton.add(&mut out, black_box(&q), Some(&activations), Vector3::zeros(), false);
            ghost.add(&mut out, black_box(&q), None, Vector3::new(0.0, 0.0, 1.0), true);
            sinew_viewer::scene::add_overlay(&mut out, &overlay, Vector3::zeros());
            sinew_viewer::scene::add_grid(&mut out, -2.0, 6.0);
            black_box(out.clone().len())
        });
    });
    let mut t = 0.0;
    c.bench_function("fullbody_app_frame_scene", |b| {
        b.iter(|| {
            t = (t + 1.0 / 60.0) % track.duration();
            app.state.time = t;
            let target = app.build_scene();
            black_box((app.scene().lock().unwrap().len(), target))
        });
    });
}

/// A whole UI frame on the CPU: egui layout of every panel and plot, the scene built for the
/// viewport, tessellation (kittest without a renderer: the GPU's work is not counted).
fn ui_frame(c: &mut Criterion) {
    let mut h = egui_kittest::Harness::builder().with_size([1400.0, 860.0]).build_eframe(|cc| App::new(cc));
    h.run_steps(3);
    c.bench_function("ui_frame_cpu", |b| {
        b.iter(|| {
            // Advance the timeline so the scene changes every frame.
            let t = (h.state().state.time + 1.0 / 60.0) % 2.0;
            h.state_mut().state.time = t;
            h.step();
        });
    });
}

criterion_group!(benches, scene, fullbody_scene, ui_frame);
criterion_main!(benches);
