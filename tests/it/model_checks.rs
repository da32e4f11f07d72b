//! Self-consistency checks on the embedded gait2392: analytic moment arms against central
//! finite differences of the path length, strength groups, capacity bounds, scaling identities.

use sinew::model::{Data, MuscleId, ScaleSet, Strength, muscle_capacity, muscle_kinematics};

/// A small deterministic generator (tests must not depend on a random crate).
struct Lcg(u64);
impl Lcg {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

#[test]
fn moment_arms_are_minus_the_length_gradient() {
    let model = sinew::gait2392().compile().unwrap();
    let mut data = Data::new(&model);
    let mut fd = Data::new(&model);
    let mut rng = Lcg(42);
    let v = vec![0.0; model.nv()];
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    let mut skipped = 0;
    for _ in 0..20 {
        let q: Vec<f64> =
            model.coordinates().iter().map(|c| rng.uniform(c.range[0].max(-1.5), c.range[1].min(1.5))).collect();
        muscle_kinematics(&model, &mut data, &q, &v);
        for c in 0..model.nq() {
            let mut qp = q.clone();
            let mut qm = q.clone();
            qp[c] += h;
            qm[c] -= h;
            muscle_kinematics(&model, &mut fd, &qp, &v);
            let lp = fd.mt_length.clone();
            let active_p = fd.point_active.clone();
            muscle_kinematics(&model, &mut fd, &qm, &v);
            let lm = &fd.mt_length;
            for (m, muscle) in model.muscles().iter().enumerate() {
                // A conditional point switching inside the stencil makes the length jump:
                // no derivative to compare there.
                if muscle
                    .points
                    .clone()
                    .any(|i| active_p[i] != fd.point_active[i] || active_p[i] != data.point_active[i])
                {
                    skipped += 1;
                    continue;
                }
                let fd_r = -(lp[m] - lm[m]) / (2.0 * h);
                worst = worst.max((data.moment_arm[(c, m)] - fd_r).abs());
            }
        }
    }
    println!(
        "moment arm vs central FD: max |error| {worst:.2e} m ({skipped} stencils skipped at a conditional-point switch)"
    );
    assert!(skipped < 10);
    assert!(worst < 1e-8, "{worst}");
}

#[test]
fn speed_is_moment_arms_times_velocity() {
    let model = sinew::gait2392().compile().unwrap();
    let mut data = Data::new(&model);
    let mut rng = Lcg(7);
    let q: Vec<f64> =
        model.coordinates().iter().map(|c| rng.uniform(c.range[0].max(-1.0), c.range[1].min(1.0))).collect();
    let v: Vec<f64> = (0..model.nv()).map(|_| rng.uniform(-2.0, 2.0)).collect();
    // Lengthening speed by finite differences along the velocity.
    let h = 1e-6;
    let qp: Vec<f64> = q.iter().zip(&v).map(|(a, b)| a + h * b).collect();
    let qm: Vec<f64> = q.iter().zip(&v).map(|(a, b)| a - h * b).collect();
    muscle_kinematics(&model, &mut data, &qp, &v);
    let lp = data.mt_length.clone();
    muscle_kinematics(&model, &mut data, &qm, &v);
    let lm = data.mt_length.clone();
    muscle_kinematics(&model, &mut data, &q, &v);
    let worst =
        (0..model.nmuscles()).map(|m| (data.mt_speed[m] - (lp[m] - lm[m]) / (2.0 * h)).abs()).fold(0.0, f64::max);
    println!("lengthening speed vs FD along v: {worst:.2e} m/s");
    for m in 0..model.nmuscles() {
        let fd = (lp[m] - lm[m]) / (2.0 * h);
        // Measured 2.1e-10 m/s (the central difference's); ~25× that.
        assert!((data.mt_speed[m] - fd).abs() < 5e-9, "{}: {} vs {fd}", model.muscles()[m].name, data.mt_speed[m]);
    }
}

#[test]
fn standard_groups_and_strength() {
    let model = sinew::gait2392().compile().unwrap();
    let right = model.group("right_leg").unwrap();
    assert_eq!(right.muscles.len(), 43);
    assert_eq!(model.group("left_leg").unwrap().muscles.len(), 43);
    assert_eq!(model.group("trunk").unwrap().muscles.len(), 6);
    assert_eq!(model.group("knee_extensors_r").unwrap().muscles.len(), 4);
    for g in ["hip_flexors_r", "hip_extensors_r", "plantarflexors_r", "hip_flexors_l", "plantarflexors_l"] {
        assert!(model.group(g).is_some(), "{g}");
    }
    let mut s = Strength::full(&model);
    s.scale_named(&model, "right_leg", 0.2).unwrap();
    assert!(s.scale_named(&model, "no_such_group", 0.5).is_err());
    assert!(s.scale_named(&model, "left_leg", -1.0).is_err());
    let soleus_r = model.muscle_id("soleus_r").unwrap();
    let soleus_l = model.muscle_id("soleus_l").unwrap();
    assert_eq!(s.factors()[soleus_r.index()], 0.2);
    assert_eq!(s.factors()[soleus_l.index()], 1.0);

    // Weakening scales the active part only.
    let mut full = Data::new(&model);
    let mut weak = Data::new(&model);
    let q = model.default_q();
    let v = vec![0.0; model.nv()];
    muscle_capacity(&model, &mut full, q.as_slice(), &v, None);
    muscle_capacity(&model, &mut weak, q.as_slice(), &v, Some(s.factors()));
    let worst = (0..model.nmuscles())
        .map(|m| (weak.f_max[m] - (full.f_min[m] + s.factors()[m] * (full.f_max[m] - full.f_min[m]))).abs())
        .fold(0.0, f64::max);
    println!("weakened capacity vs f_min + s (f_max − f_min): {worst:.2e} N");
    for m in 0..model.nmuscles() {
        assert!(full.f_max[m] >= full.f_min[m] && full.f_min[m] >= 0.0);
        assert_eq!(weak.f_min[m], full.f_min[m]);
        let expect = full.f_min[m] + s.factors()[m] * (full.f_max[m] - full.f_min[m]);
        // Measured bit for bit; ~20 roundings of a few thousand N.
        assert!((weak.f_max[m] - expect).abs() < 1e-11);
    }
    let m = soleus_r.index();
    assert!(full.f_max[m] > 1000.0, "soleus capacity {}", full.f_max[m]);
}

#[test]
fn uniform_scaling_scales_lengths_and_keeps_moment_arm_ratios() {
    let spec = sinew::gait2392();
    let big = spec.scaled(&ScaleSet::uniform(1.2, None)).unwrap();
    println!("uniform 1.2 scaling: total mass change {:.2e} kg", (big.total_mass() - spec.total_mass()).abs());
    // Measured bit for bit; ~10 roundings of 75 kg.
    assert!((big.total_mass() - spec.total_mass()).abs() < 1e-13);
    let (a, b) = (spec.compile().unwrap(), big.compile().unwrap());
    let (mut da, mut db) = (Data::new(&a), Data::new(&b));
    let mut q = a.default_q();
    q[a.coordinate_id("pelvis_ty").unwrap().index()] = 0.0;
    q[a.coordinate_id("knee_angle_r").unwrap().index()] = -0.6;
    let v = vec![0.0; a.nv()];
    muscle_kinematics(&a, &mut da, q.as_slice(), &v);
    muscle_kinematics(&b, &mut db, q.as_slice(), &v);
    let (mut wl, mut wr, mut wf) = (0.0_f64, 0.0_f64, 0.0_f64);
    for m in 0..a.nmuscles() {
        wl = wl.max((db.mt_length[m] - 1.2 * da.mt_length[m]).abs());
        for c in a.crossed_coordinates(MuscleId(m)) {
            wr = wr.max((db.moment_arm[(c.index(), m)] - 1.2 * da.moment_arm[(c.index(), m)]).abs());
        }
        wf = wf.max((b.muscles()[m].hill.optimal_fiber_length - 1.2 * a.muscles()[m].hill.optimal_fiber_length).abs());
    }
    println!("uniform 1.2 scaling: lengths {wl:.2e} m, moment arms {wr:.2e} m, optimal fiber lengths {wf:.2e} m");
    for m in 0..a.nmuscles() {
        // Measured 3.3e-16 m; ~30× that.
        assert!((db.mt_length[m] - 1.2 * da.mt_length[m]).abs() < 1e-14, "{}", a.muscles()[m].name);
        for c in a.crossed_coordinates(MuscleId(m)) {
            let ra = da.moment_arm[(c.index(), m)];
            assert!((db.moment_arm[(c.index(), m)] - 1.2 * ra).abs() < 1e-12);
        }
        let hill_a = &a.muscles()[m].hill;
        let hill_b = &b.muscles()[m].hill;
        assert!((hill_b.optimal_fiber_length - 1.2 * hill_a.optimal_fiber_length).abs() < 1e-14);
    }
    assert!(spec.scaled(&ScaleSet::uniform(-1.0, None)).is_err());
    assert!(
        spec.scaled(&ScaleSet { body_factors: vec![("nobody".into(), [1.0; 3])], ..ScaleSet::uniform(1.0, None) })
            .is_err()
    );
}
