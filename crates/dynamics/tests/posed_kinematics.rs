//! The muscle functions that reuse the poses of the forward kinematics `rnea` already ran
//! (`muscle_kinematics_posed`, `muscle_capacity_posed`) give bit for bit what the full ones
//! give, on gait2392 at seeded random states, and refuse a data posed at another `q`.

use nalgebra::Vector3;
use sinew_dynamics::{Data, DerivativeData, Environment, rnea, rnea_derivatives};
use sinew_model::{Model, muscle_capacity, muscle_capacity_posed, muscle_kinematics, muscle_kinematics_posed};

/// A tiny LCG (Knuth's MMIX constants): uniform numbers in `[lo, hi)`.
struct Lcg(u64);

impl Lcg {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        #[allow(clippy::cast_precision_loss)]
        let unit = (self.0 >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * unit
    }
}

/// A random state inside the coordinate ranges, with speeds and accelerations.
fn state(model: &Model, rng: &mut Lcg) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let q = model.coordinates().iter().map(|c| rng.uniform(c.range[0], c.range[1])).collect();
    let v = (0..model.nv()).map(|_| rng.uniform(-2.0, 2.0)).collect();
    let a = (0..model.nv()).map(|_| rng.uniform(-5.0, 5.0)).collect();
    (q, v, a)
}

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

/// Every muscle result of two kinematics data, bit for bit.
fn assert_same_muscle_results(a: &sinew_model::Data, b: &sinew_model::Data) {
    assert_eq!(bits(a.mt_length.as_slice()), bits(b.mt_length.as_slice()));
    assert_eq!(bits(a.mt_speed.as_slice()), bits(b.mt_speed.as_slice()));
    assert_eq!(bits(a.moment_arm.as_slice()), bits(b.moment_arm.as_slice()));
    assert_eq!(bits(a.f_min.as_slice()), bits(b.f_min.as_slice()));
    assert_eq!(bits(a.f_max.as_slice()), bits(b.f_max.as_slice()));
    assert_eq!(a.point_active, b.point_active);
    for (ca, cb) in a.capacity.iter().zip(&b.capacity) {
        assert_eq!(
            bits(&[
                ca.df_min_dlength,
                ca.df_max_dlength,
                ca.df_max_dspeed,
                ca.norm_fiber_length,
                ca.norm_fiber_velocity
            ]),
            bits(&[
                cb.df_min_dlength,
                cb.df_max_dlength,
                cb.df_max_dspeed,
                cb.norm_fiber_length,
                cb.norm_fiber_velocity
            ])
        );
    }
}

#[test]
fn posed_muscle_functions_after_rnea_equal_the_full_ones_bitwise() {
    let model = sinew_io::gait2392().compile().unwrap();
    let env = Environment::gravity(Vector3::new(0.0, -9.80665, 0.0));
    let strength: Vec<f64> = (0..model.nmuscles()).map(|m| 0.6 + 0.01 * (m % 40) as f64).collect();
    let mut rng = Lcg(2392);
    let mut dynamics = Data::new(&model);
    let mut deriv = DerivativeData::new(&model);
    let mut full = sinew_model::Data::new(&model);
    for _ in 0..20 {
        let (q, v, a) = state(&model, &mut rng);
        // After rnea (the facade's static optimization and frame paths).
        rnea(&model, &mut dynamics, &q, &v, &a, &env);
        muscle_capacity_posed(&model, &mut dynamics.kin, &q, &v, Some(&strength));
        muscle_capacity(&model, &mut full, &q, &v, Some(&strength));
        assert_same_muscle_results(&dynamics.kin, &full);
        muscle_kinematics_posed(&model, &mut dynamics.kin, &q, &v);
        muscle_kinematics(&model, &mut full, &q, &v);
        assert_same_muscle_results(&dynamics.kin, &full);
        // After rnea_derivatives (which runs rnea on its own `dynamics`).
        rnea_derivatives(&model, &mut deriv, &q, &v, &a, &env);
        muscle_capacity_posed(&model, &mut deriv.dynamics.kin, &q, &v, None);
        muscle_capacity(&model, &mut full, &q, &v, None);
        assert_same_muscle_results(&deriv.dynamics.kin, &full);
    }
}

#[test]
#[should_panic(expected = "needs the poses of a forward_kinematics at the same q")]
fn posed_muscle_capacity_refuses_the_poses_of_another_q() {
    let model = sinew_io::gait2392().compile().unwrap();
    let env = Environment::gravity(Vector3::new(0.0, -9.80665, 0.0));
    let mut rng = Lcg(7);
    let (q, v, a) = state(&model, &mut rng);
    let mut dynamics = Data::new(&model);
    rnea(&model, &mut dynamics, &q, &v, &a, &env);
    let mut next = q.clone();
    next[3] += 1e-3;
    muscle_capacity_posed(&model, &mut dynamics.kin, &next, &v, None);
}
