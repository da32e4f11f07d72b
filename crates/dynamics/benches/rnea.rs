//! Inverse dynamics of gait2392 for one frame, and its derivatives (speed targets: `rnea`
//! ≤ 1.5 µs, `rnea_derivatives` ≤ 10 µs on one core).
//!
//! `taskset -c 1 cargo bench -p sinew-dynamics --bench rnea`

use std::hint::black_box;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use sinew_dynamics::{
    Band, Data, DerivativeData, Environment, MuscleDerivativeData, PointLoad, add_muscle_speed_gradient, rnea,
    rnea_derivatives,
};
use sinew_model::{BodyId, Model};

/// A walking-like state: bent right knee, some hip flexion, every coordinate moving.
fn state(model: &Model) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut q: Vec<f64> = model.default_q().iter().copied().collect();
    for (name, value) in [
        ("pelvis_ty", 0.95),
        ("hip_flexion_r", 0.3),
        ("knee_angle_r", -0.5),
        ("ankle_angle_r", 0.1),
        ("hip_flexion_l", -0.2),
        ("knee_angle_l", -0.1),
        ("lumbar_extension", -0.1),
    ] {
        q[model.coordinate_id(name).unwrap().index()] = value;
    }
    let nv = model.nv();
    let v = (0..nv).map(|i| 0.3 * ((i as f64) * 0.7).sin()).collect();
    let a = (0..nv).map(|i| 2.0 * ((i as f64) * 1.3).cos()).collect();
    (q, v, a)
}

fn bench(c: &mut Criterion) {
    let model = sinew_io::gait2392().compile().unwrap();
    let (q, v, a) = state(&model);
    let g = Vector3::new(0.0, -9.80665, 0.0);
    let body = |n: &str| model.body_id(n).unwrap();
    // Ground reactions under both feet and one band on the pelvis.
    let loads = [
        PointLoad {
            body: body("calcn_r"),
            point: Vector3::new(0.1, 0.0, 0.08),
            force: Vector3::new(30.0, 700.0, -10.0),
            torque: Vector3::new(0.0, 2.0, 0.0),
        },
        PointLoad {
            body: body("calcn_l"),
            point: Vector3::new(-0.2, 0.0, -0.08),
            force: Vector3::new(-20.0, 150.0, 5.0),
            torque: Vector3::zeros(),
        },
    ];
    let bands = [Band {
        body: body("pelvis"),
        attachment: Vector3::new(-0.1, 0.05, 0.0),
        anchor: Vector3::new(-1.0, 1.2, 0.3),
        stiffness: 200.0,
        rest_length: 0.2,
    }];
    let env = Environment { gravity: g, loads: &loads, bands: &bands };
    let mut data = Data::new(&model);
    let mut deriv = DerivativeData::new(&model);

    let mut group = c.benchmark_group("gait2392");
    group.bench_function("baseline_joint_loop", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for j in model.joints() {
                s += black_box(j.nq as f64);
            }
            s
        });
    });
    group.bench_function("forward_kinematics", |b| {
        b.iter(|| sinew_model::forward_kinematics(&model, &mut data.kin, black_box(&q)));
    });
    group.bench_function("rnea", |b| {
        b.iter(|| rnea(&model, &mut data, black_box(&q), black_box(&v), black_box(&a), black_box(&env)).sum());
    });
    group.bench_function("rnea_gravity_only", |b| {
        let env = Environment::gravity(g);
        b.iter(|| rnea(&model, &mut data, black_box(&q), black_box(&v), black_box(&a), black_box(&env)).sum());
    });
    group.bench_function("rnea_varied_state", |b| {
        let mut k = 0.0_f64;
        b.iter_batched(
            || {
                k += 0.01;
                let mut qq = q.clone();
                qq[model.coordinate_id("knee_angle_r").unwrap().index()] = -1.0 + k.sin();
                qq
            },
            |qq| rnea(&model, &mut data, &qq, &v, &a, &env).sum(),
            BatchSize::SmallInput,
        );
    });
    group.bench_function("rnea_derivatives", |b| {
        b.iter(|| {
            let (dq, dv, da) = rnea_derivatives(&model, &mut deriv, black_box(&q), black_box(&v), black_box(&a), &env);
            dq[(0, 0)] + dv[(0, 0)] + da[(0, 0)]
        });
    });
    group.bench_function("rnea_derivatives_gravity_only", |b| {
        let env = Environment::gravity(g);
        b.iter(|| {
            let (dq, dv, da) = rnea_derivatives(&model, &mut deriv, black_box(&q), black_box(&v), black_box(&a), &env);
            dq[(0, 0)] + dv[(0, 0)] + da[(0, 0)]
        });
    });
    group.finish();
    let _ = BodyId::GROUND;
}

/// `∇_q Σ_m w_m L̇_m(q, u)` for all 92 muscles at a mid-stance pose (right leg in stance,
/// left leg swinging), every coordinate moving, every weight non-zero.
fn bench_muscle_speed_gradient(c: &mut Criterion) {
    let model = sinew_io::gait2392().compile().unwrap();
    let mut q: Vec<f64> = model.default_q().iter().copied().collect();
    for (name, value) in [
        ("pelvis_ty", 0.93),
        ("hip_flexion_r", 0.05),
        ("knee_angle_r", -0.2),
        ("ankle_angle_r", 0.05),
        ("hip_flexion_l", 0.3),
        ("knee_angle_l", -0.9),
        ("ankle_angle_l", -0.1),
    ] {
        q[model.coordinate_id(name).unwrap().index()] = value;
    }
    let u: Vec<f64> = (0..model.nv()).map(|i| 0.8 * ((i as f64) * 0.7).sin()).collect();
    let w: Vec<f64> = (0..model.nmuscles()).map(|m| 1.0 + 0.5 * ((m as f64) * 0.3).cos()).collect();
    let mut kin = sinew_model::Data::new(&model);
    sinew_model::muscle_kinematics(&model, &mut kin, &q, &u);
    let mut scratch = MuscleDerivativeData::new(&model);
    let mut out = vec![0.0; model.nv()];
    let mut group = c.benchmark_group("muscle_speed_gradient");
    group.bench_function("gait2392", |b| {
        b.iter(|| {
            out.fill(0.0);
            add_muscle_speed_gradient(&model, &kin, &mut scratch, &q, black_box(&u), black_box(&w), &mut out);
            out[0]
        });
    });
    group.bench_function("muscle_kinematics", |b| {
        b.iter(|| sinew_model::muscle_kinematics(&model, &mut kin, black_box(&q), black_box(&u)));
    });
    group.finish();
}

criterion_group!(benches, bench, bench_muscle_speed_gradient);
criterion_main!(benches);
