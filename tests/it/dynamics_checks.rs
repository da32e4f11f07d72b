//! Identities of inverse dynamics, momentum, contact and balance on the embedded gait2392.

use nalgebra::{DMatrix, Vector3};
use sinew::dynamics::contact::{add_contact_force_derivative, point_jacobian, point_velocity};
use sinew::dynamics::{Band, Data, Environment, PointLoad, SupportPolygon, balance, momentum, rnea, zmp};
use sinew::model::{BodyId, Model};

struct Lcg(u64);
impl Lcg {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
    fn state(&mut self, model: &Model) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let q = model.coordinates().iter().map(|c| self.uniform(c.range[0].max(-1.2), c.range[1].min(1.2))).collect();
        let v = (0..model.nv()).map(|_| self.uniform(-2.0, 2.0)).collect();
        let a = (0..model.nv()).map(|_| self.uniform(-10.0, 10.0)).collect();
        (q, v, a)
    }
}

fn model() -> Model {
    sinew::gait2392().compile().unwrap()
}

const G: Vector3<f64> = Vector3::new(0.0, -9.80665, 0.0);

fn tilted() -> Vector3<f64> {
    let th = 30f64.to_radians();
    Vector3::new(9.80665 * th.sin(), -9.80665 * th.cos(), 0.0)
}

#[test]
fn rnea_is_linear_in_acceleration_and_the_mass_matrix_is_symmetric() {
    let model = model();
    let mut d = Data::new(&model);
    let mut rng = Lcg(3);
    let (q, v, a) = rng.state(&model);
    let env = Environment::gravity(G);
    let nle = rnea(&model, &mut d, &q, &v, &vec![0.0; model.nv()], &env).clone();
    let tau = rnea(&model, &mut d, &q, &v, &a, &env).clone();
    // M column by column from unit accelerations with v = 0 and no gravity.
    let n = model.nv();
    let mut m = DMatrix::zeros(n, n);
    let none = Environment::gravity(Vector3::zeros());
    for k in 0..n {
        let mut e = vec![0.0; n];
        e[k] = 1.0;
        m.set_column(k, &rnea(&model, &mut d, &q, &vec![0.0; n], &e, &none).clone());
    }
    let ma = &m * nalgebra::DVector::from_column_slice(&a);
    let (linear, symmetric) = ((&tau - &nle - ma).amax(), (&m - m.transpose()).amax());
    println!("rnea − nle − M a: {linear:.2e}; M − Mᵀ: {symmetric:.2e}");
    // Measured 2.3e-13 N·m and 7.1e-15; ~20× those.
    assert!(linear < 5e-12, "{linear:e}");
    assert!(symmetric < 2e-13, "{symmetric:e}");
    assert!(m.clone().cholesky().is_some(), "M is positive definite");
}

#[test]
fn power_balance_without_external_forces() {
    let model = model();
    let mut d = Data::new(&model);
    let mut rng = Lcg(11);
    for gravity in [G, tilted()] {
        let (q, v, a) = rng.state(&model);
        let env = Environment::gravity(gravity);
        let power = rnea(&model, &mut d, &q, &v, &a, &env).dot(&nalgebra::DVector::from_column_slice(&v));
        // Energy along q(t) = q + v t + a t²/2, v(t) = v + a t.
        let energy = |t: f64, d: &mut Data| {
            let qt: Vec<f64> = (0..q.len()).map(|i| q[i] + v[i] * t + 0.5 * a[i] * t * t).collect();
            let vt: Vec<f64> = (0..q.len()).map(|i| v[i] + a[i] * t).collect();
            rnea(&model, d, &qt, &vt, &a, &env);
            let mut e = 0.0;
            for b in 1..model.nbodies() {
                let i = &d.inertia[b];
                e += 0.5 * d.velocity[b].dot(&i.apply(&d.velocity[b])) - i.mass * gravity.dot(&i.com);
            }
            e
        };
        let h = 1e-5;
        let de = (energy(h, &mut d) - energy(-h, &mut d)) / (2.0 * h);
        println!("power τ·v {power:.6e} vs dE/dt {de:.6e}: relative {:.2e}", (power - de).abs() / (1.0 + de.abs()));
        // Measured 3.5e-10 relative (the central difference's truncation); ~30× that.
        assert!((power - de).abs() < 1e-8 * (1.0 + de.abs()), "power {power} vs dE/dt {de}");
    }
}

#[test]
fn zmp_of_a_static_pose_is_the_centre_of_mass_projected_along_gravity() {
    let model = model();
    let mut d = Data::new(&model);
    let mut rng = Lcg(5);
    let zero = vec![0.0; model.nv()];
    for gravity in [G, tilted()] {
        let (q, _, _) = rng.state(&model);
        let env = Environment::gravity(gravity);
        rnea(&model, &mut d, &q, &zero, &zero, &env);
        let m = momentum(&model, &d, &gravity);
        let p = zmp(&d.root_wrench(&model)).expect("the ground pushes up");
        let s = -m.com.y / gravity.y;
        let expected = m.com + gravity * s;
        let weight = (d.root_wrench(&model).f + gravity * m.mass).norm();
        println!(
            "static ZMP vs projected CoM {:.2e} m; root force + weight {weight:.2e} N; momentum rates {:.2e}, {:.2e}",
            (p - expected).norm(),
            m.linear_rate.norm(),
            m.angular_rate.norm()
        );
        // Measured 5.0e-16 m and 3.4e-13 N; ~20–30× those.
        assert!((p - expected).norm() < 1e-14, "{p} vs {expected}");
        // Momentum balance: the root wrench carries the weight.
        assert!(weight < 1e-11, "{weight:e}");
        assert!(m.linear_rate.norm() < 1e-12 && m.angular_rate.norm() < 1e-12);
    }
}

#[test]
fn momentum_rate_equals_the_applied_wrench() {
    let model = model();
    let mut d = Data::new(&model);
    let mut rng = Lcg(9);
    let (q, v, a) = rng.state(&model);
    let load = PointLoad {
        body: model.body_id("calcn_r").unwrap(),
        point: Vector3::new(0.1, 0.0, 0.2),
        force: Vector3::new(30.0, 500.0, -20.0),
        torque: Vector3::new(0.0, 3.0, 0.0),
    };
    let env = Environment { gravity: G, loads: &[load], bands: &[] };
    rnea(&model, &mut d, &q, &v, &a, &env);
    let m = momentum(&model, &d, &G);
    let w = d.root_wrench(&model);
    let total_f = w.f + load.force + G * m.mass;
    let ef = (m.linear_rate - total_f).norm() / (1.0 + total_f.norm());
    let total_n = w.moment_about(&m.com) + (load.point - m.com).cross(&load.force) + load.torque;
    let en = (m.angular_rate - total_n).norm() / (1.0 + total_n.norm());
    println!("momentum rates vs applied wrench: force {ef:.2e}, moment {en:.2e} (relative)");
    // Measured 3.4e-16 and 2.3e-15; ~25× those.
    assert!(ef < 1e-14, "{ef:e}");
    assert!(en < 5e-14, "{en:e}");
}

#[test]
fn a_band_equals_a_point_load_of_its_force() {
    let model = model();
    let mut d = Data::new(&model);
    let mut rng = Lcg(13);
    let (q, v, a) = rng.state(&model);
    let body = model.body_id("calcn_r").unwrap();
    let band = Band {
        body,
        attachment: Vector3::new(0.1, 0.02, 0.0),
        anchor: Vector3::new(1.0, 0.0, 0.5),
        stiffness: 300.0,
        rest_length: 0.2,
    };
    let with_band = rnea(&model, &mut d, &q, &v, &a, &Environment { gravity: G, loads: &[], bands: &[band] }).clone();
    let p = sinew::model::kinematics::body_point_in_world(&d.kin, body, &band.attachment);
    let f = band.force_at(&p);
    assert!(f.norm() > 10.0);
    let load = PointLoad { body, point: p, force: f, torque: Vector3::zeros() };
    let with_load = rnea(&model, &mut d, &q, &v, &a, &Environment { gravity: G, loads: &[load], bands: &[] }).clone();
    let d = (&with_band - &with_load).amax();
    println!("band vs point load: {d:.2e}");
    // Measured bit for bit; ~10 roundings of the generalized forces (~1e3).
    assert!(d < 1e-12, "{d:e}");
}

#[test]
fn contact_jacobian_and_its_force_derivative_match_finite_differences() {
    let model = model();
    let mut d = sinew::model::Data::new(&model);
    let mut fd = sinew::model::Data::new(&model);
    let mut rng = Lcg(17);
    let (q, v, _) = rng.state(&model);
    let n = model.nv();
    let f = Vector3::new(40.0, 600.0, -25.0);
    let h = 1e-6;
    let (mut worst_v, mut worst_jc, mut worst_dj) = (0.0_f64, 0.0_f64, 0.0_f64);
    for cp in model.contact_points() {
        sinew::model::forward_kinematics(&model, &mut d, &q);
        let p = sinew::model::kinematics::body_point_in_world(&d, cp.body, &cp.location);
        let mut jac = DMatrix::zeros(3, n);
        point_jacobian(&model, &d, cp.body, &p, &mut jac, 0);
        let vel = point_velocity(&model, &d, cp.body, &p, &v);
        let ev = (&jac * nalgebra::DVector::from_column_slice(&v)
            - nalgebra::DVector::from_column_slice(vel.as_slice()))
        .amax();
        worst_v = worst_v.max(ev);
        // Measured bit for bit; ~20 roundings of a few m/s.
        assert!(ev < 1e-14, "{ev:e}");
        let mut djtf = DMatrix::zeros(n, n);
        add_contact_force_derivative(&model, &d, cp.body, &p, &f, &mut djtf);
        let position_and_jtf = |qq: &[f64], data: &mut sinew::model::Data| {
            sinew::model::forward_kinematics(&model, data, qq);
            let pp = sinew::model::kinematics::body_point_in_world(data, cp.body, &cp.location);
            let mut j = DMatrix::zeros(3, n);
            point_jacobian(&model, data, cp.body, &pp, &mut j, 0);
            (pp, j.transpose() * nalgebra::DVector::from_column_slice(f.as_slice()))
        };
        let mut worst_j: f64 = 0.0;
        let mut worst_d: f64 = 0.0;
        for k in 0..n {
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[k] += h;
            qm[k] -= h;
            let (pp, jp) = position_and_jtf(&qp, &mut fd);
            let (pm, jm) = position_and_jtf(&qm, &mut fd);
            let dp = (pp - pm) / (2.0 * h);
            for r in 0..3 {
                worst_j = worst_j.max((jac[(r, k)] - dp[r]).abs());
            }
            let col = (jp - jm) / (2.0 * h);
            for r in 0..n {
                worst_d = worst_d.max((djtf[(r, k)] - col[r]).abs() / (1.0 + col[r].abs()));
            }
        }
        worst_jc = worst_jc.max(worst_j);
        worst_dj = worst_dj.max(worst_d);
        assert!(worst_j < 1e-8, "{}: J_c error {worst_j}", cp.name);
        assert!(worst_d < 1e-6, "{}: d(J_c^T f)/dq error {worst_d}", cp.name);
    }
    println!(
        "J_c v vs point velocity {worst_v:.2e}; J_c vs FD {worst_jc:.2e}; d(J_cᵀ f)/dq vs FD {worst_dj:.2e} (relative)"
    );
}

#[test]
fn standing_still_is_balanced_and_a_fall_is_not() {
    let model = model();
    let mut d = Data::new(&model);
    let zero = vec![0.0; model.nv()];
    // The default pose with the feet lowered onto the floor.
    let mut q: Vec<f64> = model.default_q().iter().copied().collect();
    let ty = model.coordinate_id("pelvis_ty").unwrap().index();
    q[ty] -= 0.006;
    rnea(&model, &mut d, &q, &zero, &zero, &Environment::gravity(G));
    let mut states = Vec::new();
    sinew::dynamics::contact::contact_states(&model, &d.kin, &zero, &Default::default(), &mut states);
    assert!(states.iter().all(|s| s.touching), "{states:?}");
    let mut poly = SupportPolygon::default();
    poly.hull_mut(states.iter().filter(|s| s.touching).map(|s| s.position));
    let b = balance(&d.root_wrench(&model), &poly);
    assert!(b.supported, "{b:?}");
    // The same pose 0.4 m ahead of the feet it stood on: the ZMP leaves the support polygon.
    q[model.coordinate_id("pelvis_tx").unwrap().index()] += 0.4;
    rnea(&model, &mut d, &q, &zero, &zero, &Environment::gravity(G));
    let b2 = balance(&d.root_wrench(&model), &poly);
    assert!(!b2.supported, "{b2:?}");
    let weight = model.total_mass() * 9.80665;
    println!(
        "fall: |τ₊| − W·distance = {:.2e} N·m (W = {weight:.1} N, distance {:.3} m)",
        (b2.tau_plus.norm() - weight * b2.distance).abs(),
        b2.distance
    );
    // Measured 8.5e-14 N·m (1.2e-16 W); ~25× that.
    assert!((b2.tau_plus.norm() - weight * b2.distance).abs() < 3e-15 * weight, "{b2:?}");
    assert!(b2.distance > 0.1, "{b2:?}");
    let _ = BodyId::GROUND;
}

/// Where gait2392's knee leaves its translation splines (−120°, the end of their knots),
/// OpenSim's linear extrapolation drops the splines' curvature, and inverse dynamics jumps by
/// the curvature times the knee speed squared: a step no optimizer crosses (a kick's or a run's
/// deep knee flexion stalled against it). The model the spacetime optimization evaluates
/// (`Model::with_smooth_spline_ends`) is continuous there, and equal to the compiled one
/// between the knots.
#[test]
fn inverse_dynamics_does_not_jump_where_the_knee_leaves_its_splines() {
    let exact = model();
    let smooth = exact.with_smooth_spline_ends();
    assert!(!exact.has_smooth_spline_ends() && smooth.has_smooth_spline_ends());
    let knee = exact.coordinate_id("knee_angle_r").unwrap().index();
    let mut q: Vec<f64> = exact.coordinates().iter().map(|c| c.default_value).collect();
    let mut v = vec![0.0; exact.nv()];
    v[knee] = 8.0;
    let a = vec![0.0; exact.nv()];
    let env = Environment::gravity(G);
    let (mut d1, mut d2) = (Data::new(&exact), Data::new(&smooth));
    let jump = |m: &Model, d: &mut Data, q: &mut Vec<f64>| {
        q[knee] = -2.0944 - 1e-9;
        let outside = rnea(m, d, q, &v, &a, &env).clone();
        q[knee] = -2.0944 + 1e-9;
        let inside = rnea(m, d, q, &v, &a, &env).clone();
        (outside - inside).amax()
    };
    let (step_exact, step_smooth) = (jump(&exact, &mut d1, &mut q), jump(&smooth, &mut d2, &mut q));
    println!(
        "inverse dynamics across the knee's −120° at 8 rad/s: OpenSim's extrapolation {step_exact:.3} N or N·m, smooth ends {step_smooth:.2e}"
    );
    assert!(step_exact > 1.0, "the compiled model was expected to jump: {step_exact}");
    assert!(step_smooth < 1e-5, "{step_smooth}");
    for k in [-1.5, -0.6, 0.0] {
        q[knee] = k;
        let t1 = rnea(&exact, &mut d1, &q, &v, &a, &env).clone();
        let t2 = rnea(&smooth, &mut d2, &q, &v, &a, &env).clone();
        assert_eq!(t1, t2, "between the knots the models differ at knee {k}");
    }
}
