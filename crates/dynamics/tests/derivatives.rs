//! `rnea_derivatives` on gait2392 (custom joints: the 6-coordinate pelvis, spline-driven knee
//! translations, oblique ankle, subtalar and toe axes) against central finite differences of
//! `rnea` with a separate `Data`, at seeded random states, with and without point loads and
//! elastic bands; `∂τ/∂a` against unit-acceleration RNEA calls and for symmetry.
//!
//! Tolerances, relative to each matrix's largest entry (at least 1): ~20–35× the measured errors
//! (∂τ/∂q 5.0e-9, limited by its 1e-6 step; ∂τ/∂v 3.9e-11; ∂τ/∂a 2.0e-11; M against unit
//! accelerations 4.1e-14). `SINEW_TOL_SCALE` multiplies them; `SINEW_TOL_SCALE=0` prints the
//! errors without failing.

use nalgebra::{DMatrix, Vector3};
use sinew_dynamics::{Band, Data, DerivativeData, Environment, PointLoad, rnea, rnea_derivatives};
use sinew_model::Model;

/// A tiny LCG (Knuth's MMIX constants): uniform numbers in `[lo, hi)`.
struct Lcg(u64);

impl Lcg {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        #[allow(clippy::cast_precision_loss)]
        let unit = (self.0 >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * unit
    }

    fn vec3(&mut self, lo: f64, hi: f64) -> Vector3<f64> {
        Vector3::new(self.uniform(lo, hi), self.uniform(lo, hi), self.uniform(lo, hi))
    }
}

/// Tolerances of (∂τ/∂q, ∂τ/∂v, ∂τ/∂a, M), scaled by `SINEW_TOL_SCALE`.
fn tolerance() -> [f64; 4] {
    let scale = std::env::var("SINEW_TOL_SCALE").ok().and_then(|s| s.parse::<f64>().ok()).unwrap_or(1.0);
    [1e-7, 1e-9, 5e-10, 1e-12].map(|t| t * scale)
}

/// Largest entry error relative to the reference's largest entry (at least 1).
fn relative_error(analytic: &DMatrix<f64>, reference: &DMatrix<f64>) -> f64 {
    (analytic - reference).amax() / reference.amax().max(1.0)
}

/// Errors of (∂τ/∂q, ∂τ/∂v, ∂τ/∂a) against central differences and of M against unit
/// accelerations; M must be exactly symmetric.
fn errors(model: &Model, deriv: &mut DerivativeData, q: &[f64], v: &[f64], a: &[f64], env: &Environment) -> [f64; 4] {
    let nv = model.nv();
    let (dq, dv, da) = rnea_derivatives(model, deriv, q, v, a, env);
    let (dq, dv, da) = (dq.clone(), dv.clone(), da.clone());
    assert_eq!(da, da.transpose(), "M is symmetric");
    let mut data = Data::new(model);
    // τ is quadratic in v and linear in a: central differences are exact there up to rounding,
    // so those steps are large; q needs a small one.
    let steps = [1e-6, 1e-3, 1e-3];
    let mut fd = [DMatrix::zeros(nv, nv), DMatrix::zeros(nv, nv), DMatrix::zeros(nv, nv)];
    let mut m_unit = DMatrix::zeros(nv, nv);
    let tau_a0 = rnea(model, &mut data, q, v, &vec![0.0; nv], env).clone();
    for j in 0..nv {
        for (which, fd_m) in fd.iter_mut().enumerate() {
            let mut plus = [q.to_vec(), v.to_vec(), a.to_vec()];
            let mut minus = plus.clone();
            plus[which][j] += steps[which];
            minus[which][j] -= steps[which];
            let tp = rnea(model, &mut data, &plus[0], &plus[1], &plus[2], env).clone();
            let tm = rnea(model, &mut data, &minus[0], &minus[1], &minus[2], env);
            fd_m.set_column(j, &((tp - tm) / (2.0 * steps[which])));
        }
        let mut unit = vec![0.0; nv];
        unit[j] = 1.0;
        let t = rnea(model, &mut data, q, v, &unit, env);
        m_unit.set_column(j, &(t - &tau_a0));
    }
    [
        relative_error(&dq, &fd[0]),
        relative_error(&dv, &fd[1]),
        relative_error(&da, &fd[2]),
        relative_error(&da, &m_unit),
    ]
}

#[test]
fn gait2392_derivatives_match_finite_differences() {
    let model = sinew_io::gait2392().compile().unwrap();
    let nv = model.nv();
    let body = |n: &str| model.body_id(n).unwrap();
    let mut deriv = DerivativeData::new(&model);
    let mut rng = Lcg(0x5eed_2392);
    let tol = tolerance();
    let names = ["gravity only", "gravity + point loads", "gravity + point loads + bands"];
    let mut worst = [[0.0_f64; 4]; 3];
    for trial in 0..8 {
        // A state inside the coordinate ranges (pelvis height near standing), brisk motion.
        let q: Vec<f64> = model
            .coordinates()
            .iter()
            .map(|c| {
                let (lo, hi) = (c.range[0], c.range[1]);
                let margin = 0.05 * (hi - lo);
                rng.uniform(lo + margin, hi - margin)
            })
            .collect();
        let v: Vec<f64> = (0..nv).map(|_| rng.uniform(-3.0, 3.0)).collect();
        let a: Vec<f64> = (0..nv).map(|_| rng.uniform(-10.0, 10.0)).collect();
        // Gravity tilted up to ~25°.
        let gravity = Vector3::new(rng.uniform(-4.0, 4.0), -9.0, rng.uniform(-4.0, 4.0));
        let loads = [
            PointLoad {
                body: body("calcn_r"),
                point: rng.vec3(-0.5, 0.5),
                force: Vector3::new(rng.uniform(-100.0, 100.0), rng.uniform(200.0, 900.0), rng.uniform(-100.0, 100.0)),
                torque: rng.vec3(-5.0, 5.0),
            },
            PointLoad {
                body: body("toes_l"),
                point: rng.vec3(-0.5, 0.5),
                force: rng.vec3(-300.0, 300.0),
                torque: Vector3::zeros(),
            },
            PointLoad {
                body: body("torso"),
                point: rng.vec3(-1.0, 1.0),
                force: rng.vec3(-50.0, 50.0),
                torque: rng.vec3(-2.0, 2.0),
            },
        ];
        // Bands far from slack (their stiffness jumps at the rest length).
        let bands = [
            Band {
                body: body("torso"),
                attachment: Vector3::new(0.0, 0.3, 0.0),
                anchor: Vector3::new(-3.0, 4.0, 1.0),
                stiffness: 500.0,
                rest_length: 0.5,
            },
            Band {
                body: body("tibia_r"),
                attachment: Vector3::new(0.02, -0.2, 0.0),
                anchor: rng.vec3(-2.0, 2.0) + Vector3::new(0.0, 0.0, 3.0),
                stiffness: 200.0,
                rest_length: 0.0,
            },
            Band {
                body: body("pelvis"),
                attachment: Vector3::new(-0.1, 0.0, 0.05),
                anchor: Vector3::new(4.0, 1.0, -4.0),
                stiffness: 150.0,
                rest_length: 1.0,
            },
        ];
        let envs = [
            Environment::gravity(gravity),
            Environment { gravity, loads: &loads, bands: &[] },
            Environment { gravity, loads: &loads, bands: &bands },
        ];
        for (i, env) in envs.iter().enumerate() {
            let e = errors(&model, &mut deriv, &q, &v, &a, env);
            for (w, x) in worst[i].iter_mut().zip(e) {
                *w = w.max(x);
            }
            if tol[0] > 0.0 {
                assert!(
                    e.iter().zip(&tol).all(|(x, t)| x <= t),
                    "trial {trial}, {}: errors (dq, dv, da, M) = {e:?} > {tol:?}",
                    names[i]
                );
            }
        }
    }
    for (name, w) in names.iter().zip(worst) {
        eprintln!(
            "gait2392 {name}: max relative errors dq {:.2e}, dv {:.2e}, da {:.2e}, M {:.2e}",
            w[0], w[1], w[2], w[3]
        );
    }
}

#[test]
fn gait2392_mass_matrix_is_positive_definite_and_the_derivatives_repeat() {
    let model = sinew_io::gait2392().compile().unwrap();
    let mut deriv = DerivativeData::new(&model);
    let q: Vec<f64> = model.default_q().iter().copied().collect();
    let v = vec![0.4; model.nv()];
    let a = vec![-1.0; model.nv()];
    let env = Environment::gravity(Vector3::new(0.0, -9.80665, 0.0));
    let first: Vec<DMatrix<f64>> = {
        let (dq, dv, da) = rnea_derivatives(&model, &mut deriv, &q, &v, &a, &env);
        vec![dq.clone(), dv.clone(), da.clone()]
    };
    assert!(first[2].clone().cholesky().is_some(), "M(q) is positive definite");
    // Reusing the Data after another state gives the same numbers (no stale scratch).
    let loads = [PointLoad {
        body: model.body_id("calcn_r").unwrap(),
        point: Vector3::new(0.1, 0.0, 0.1),
        force: Vector3::new(0.0, 700.0, 0.0),
        torque: Vector3::zeros(),
    }];
    let bands = [Band {
        body: model.body_id("torso").unwrap(),
        attachment: Vector3::zeros(),
        anchor: Vector3::new(1.0, 3.0, 0.0),
        stiffness: 100.0,
        rest_length: 0.0,
    }];
    let other = Environment { gravity: env.gravity, loads: &loads, bands: &bands };
    let _ = rnea_derivatives(&model, &mut deriv, &v, &a, &q, &other);
    let (dq, dv, da) = rnea_derivatives(&model, &mut deriv, &q, &v, &a, &env);
    assert_eq!((dq, dv, da), (&first[0], &first[1], &first[2]));
}
