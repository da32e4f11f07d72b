//! Muscle geometry and capacity of gait2392 for one pose (issue 2's speed target: all 92
//! lengths, the full moment-arm matrix and f_min/f_max in at most 10 µs on one core).
//!
//! `cargo bench --bench model` (the group `models`: the OpenSim models in `../shared`, skipped
//! where they are absent)

use std::hint::black_box;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use sinew::model::{Data, forward_kinematics, muscle_capacity, muscle_kinematics};

fn pose(model: &sinew::model::Model) -> Vec<f64> {
    // A mid-stance-like pose: bent knee, slight hip flexion, ankle dorsiflexion.
    let mut q: Vec<f64> = model.default_q().iter().copied().collect();
    for (name, value) in [
        ("hip_flexion_r", 0.3),
        ("knee_angle_r", -0.5),
        ("ankle_angle_r", 0.1),
        ("hip_flexion_l", -0.2),
        ("knee_angle_l", -0.1),
        ("lumbar_extension", -0.1),
    ] {
        q[model.coordinate_id(name).unwrap().index()] = value;
    }
    q
}

fn bench(c: &mut Criterion) {
    let model = sinew::gait2392().compile().unwrap();
    let mut data = Data::new(&model);
    let q = pose(&model);
    let v = vec![0.1; model.nv()];
    let mut g = c.benchmark_group("gait2392");
    g.bench_function("baseline_body_loop", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for body in model.bodies() {
                s += black_box(body.mass);
            }
            s
        });
    });
    g.bench_function("forward_kinematics", |b| b.iter(|| forward_kinematics(&model, &mut data, black_box(&q))));
    g.bench_function("muscle_kinematics", |b| {
        b.iter(|| muscle_kinematics(&model, &mut data, black_box(&q), black_box(&v)))
    });
    g.bench_function("muscle_capacity", |b| {
        b.iter(|| muscle_capacity(&model, &mut data, black_box(&q), black_box(&v), None));
    });
    g.bench_function("muscle_capacity_varied_pose", |b| {
        let mut k = 0.0_f64;
        b.iter_batched(
            || {
                k += 0.01;
                let mut qq = q.clone();
                qq[model.coordinate_id("knee_angle_r").unwrap().index()] = -1.0 + (k.sin());
                qq
            },
            |qq| muscle_capacity(&model, &mut data, &qq, &v, None),
            BatchSize::SmallInput,
        );
    });
    g.finish();
}

/// The models people use (issue 16), read from `../shared/data/opensim/models/` when present,
/// and the embedded full-body model:
/// muscle geometry (lengths, moment arms, speeds) and the muscles' length Hessian (the
/// spacetime problem's per-frame muscle derivative) at the default pose.
fn larger_models(c: &mut Criterion) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/opensim/models");
    let mut g = c.benchmark_group("models");
    // Sinew's embedded full-body model (gait2392 with arm26's arms; no ../shared needed).
    bench_model(&mut g, &sinew::io::fullbody().compile().unwrap(), "fullbody");
    for file in [
        "gait10dof18musc.osim",
        "leg6dof9musc.osim",
        "FullBodyModel_Hamner2010_v2_0.osim",
        "Rajagopal2016.osim",
        "RajagopalLaiUhlrich2023.osim",
    ] {
        let path = dir.join(file);
        let Ok(import) = sinew::io::read_osim(&path) else {
            eprintln!("SKIPPED models/{file}: not found under ../shared");
            continue;
        };
        let mut spec = import.spec;
        let name = file.trim_end_matches(".osim").to_owned();
        for tangents in [sinew::model::spec::WrapTangents::OpenSim, sinew::model::spec::WrapTangents::Geodesic] {
            if tangents == sinew::model::spec::WrapTangents::Geodesic && spec.wrap_objects.is_empty() {
                continue;
            }
            spec.wrap_tangents = tangents;
            let name = if tangents.is_opensim() { name.clone() } else { format!("{name}_geodesic") };
            bench_model(&mut g, &spec.compile().unwrap(), &name);
        }
    }
    g.finish();
}

fn bench_model(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    model: &sinew::model::Model,
    name: &str,
) {
    {
        let model = model.clone();
        let wraps: usize = model.muscles().iter().map(|m| m.wraps.len()).sum();
        eprintln!(
            "{name}: {} coordinates, {} muscles, {} path points, {wraps} path wraps",
            model.nq(),
            model.nmuscles(),
            model.path_points().len()
        );
        let mut data = Data::new(&model);
        let q: Vec<f64> = model.default_q().iter().copied().collect();
        let v = vec![0.1; model.nv()];
        g.bench_function(format!("{name}/muscle_kinematics"), |b| {
            b.iter(|| muscle_kinematics(&model, &mut data, black_box(&q), black_box(&v)))
        });
        let mut deriv = sinew::dynamics::MuscleDerivativeData::new(&model);
        let w = vec![100.0; model.nmuscles()];
        let mut out = vec![0.0; model.nv() * model.nv()];
        muscle_kinematics(&model, &mut data, &q, &v);
        g.bench_function(format!("{name}/muscle_length_hessian"), |b| {
            b.iter(|| {
                sinew::dynamics::add_muscle_length_hessian(&model, &data, &mut deriv, black_box(&q), &w, &mut out)
            })
        });
    }
}

criterion_group!(benches, bench, larger_models);
criterion_main!(benches);
