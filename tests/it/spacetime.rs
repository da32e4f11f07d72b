//! The spacetime objective and optimizer: exact gradient (against central differences),
//! results independent of the thread count, the observer, bad input.

use std::path::Path;
use std::sync::Arc;

use nalgebra::{DVector, Vector3};
use sinew::dynamics::Band;
use sinew::input::crop;
use sinew::model::Model;
use sinew::solver::motion::Motion;
use sinew::spacetime::{Control, Iterate, Problem, SpacetimeError, SpacetimeOptions, Status, World, optimize};

fn walk(t1: f64) -> (Arc<Model>, Motion) {
    let mf = sinew::input::motion_file::embedded("walk").unwrap();
    let model = Arc::new(mf.scaled_model(&sinew::gait2392()).unwrap().compile().unwrap());
    let motion = mf.motion_for(&model, Path::new("walk")).unwrap();
    // Start off the default pose's spline knots (knee angle 0 is a knot of gait2392's
    // coupled splines, where central differences lose accuracy).
    let m = crop(&motion, 0.2, 0.2 + t1).unwrap();
    (model, m)
}

fn options(model: &Model, rate: f64) -> SpacetimeOptions {
    let mut o = SpacetimeOptions::new(model);
    o.sample_rate = rate;
    o.spacing = 0.06;
    o
}

/// Max over the checked entries of |analytic − central difference| / ‖analytic‖∞.
fn gradient_error(problem: &Problem, x: &DVector<f64>, stride: usize) -> f64 {
    let mut g = DVector::zeros(x.len());
    problem.evaluate(x, Some(&mut g)).unwrap();
    let scale = g.amax();
    assert!(scale > 0.0);
    let mut worst: f64 = 0.0;
    let mut idx: Vec<usize> = (0..x.len()).step_by(stride).collect();
    idx.push(x.len() - 1); // the duration
    for i in idx {
        let h = 1e-6 * (1.0 + x[i].abs());
        let mut xp = x.clone();
        xp[i] += h;
        let mut xm = x.clone();
        xm[i] -= h;
        let fd = (problem.evaluate(&xp, None).unwrap().total - problem.evaluate(&xm, None).unwrap().total) / (2.0 * h);
        worst = worst.max((fd - g[i]).abs() / scale);
    }
    worst
}

#[test]
fn spacetime_gradient_matches_finite_differences() {
    let (model, motion) = walk(0.5);
    let mut worst: f64 = 0.0;
    // The default world, then a changed one that exercises every chain: a band (its
    // stiffness in the inverse-dynamics derivatives), tilted gravity, weak muscles at their
    // bounds (the capacities' length and speed derivatives), passive forces in the bounds.
    let band = Band {
        body: model.body_id("calcn_r").unwrap(),
        attachment: Vector3::new(0.05, 0.0, 0.0),
        anchor: Vector3::new(0.3, 0.0, 0.2),
        stiffness: 300.0,
        rest_length: 0.1,
    };
    let g = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), -0.3) * model.gravity;
    let mut weak = World::default_for(&model);
    weak.gravity = g;
    weak.bands = vec![band];
    for s in weak.strength.iter_mut() {
        *s = 0.3;
    }
    use sinew::spacetime::BalanceTerm::{RootResidual, Zmp};
    for (name, world, passive, balance, belt, edge) in [
        ("default", World::default_for(&model), false, RootResidual, 0.0, 0.0),
        // Stance edges: near heel strike and toe-off the points push as much as they are low
        // (their bound moves with the pose).
        ("stance edges 0.1 s", World::default_for(&model), false, RootResidual, 0.0, 0.1),
        // A treadmill belt: the slide term is relative to it (issue 13).
        ("belt 0.3 m/s", World::default_for(&model), false, RootResidual, 0.3, 0.0),
        ("band, tilt, weak", weak.clone(), false, RootResidual, 0.0, 0.0),
        ("passive", weak.clone(), true, RootResidual, 0.0, 0.0),
        ("paper's ZMP balance term", World::default_for(&model), false, Zmp, 0.0, 0.0),
        ("ZMP, band, tilt, weak", weak, false, Zmp, 0.0, 0.0),
    ] {
        let mut o = options(&model, 40.0);
        o.contact_edge = edge;
        o.thresholds.belt = [belt, 0.0, 0.0];
        o.so.passive_forces = passive;
        o.balance = balance;
        let problem = Problem::new(model.clone(), world, &motion, o).unwrap();
        // At the start and at a point away from it (another active set, other contacts' forces).
        let x0 = problem.start().clone();
        let x1 = x0.map_with_location(|i, _, v| v + 0.01 * ((i as f64) * 0.37).sin());
        // The balance term is active (the ZMP leaves the polygon in some frames).
        let terms = problem.evaluate(&x0, None).unwrap();
        println!("  {name}: J joints {:.3e}, balance {:.3e}", terms.j_joints, terms.j_balance);
        assert!(terms.j_balance > 0.0 && terms.j_joints > 0.0 && terms.slide > 0.0);
        if edge > 0.0 {
            // Some points are partly available and push (their bound is active or near).
            let (_, frames) = problem.frame_results(&x1).unwrap();
            let partial = frames.availability.iter().flatten().filter(|a| **a > 0.0 && **a < 1.0).count();
            println!("  {name}: {partial} point-frames partly available");
            assert!(partial > 0, "no point was partly available");
        }
        for x in [&x0, &x1] {
            let e = gradient_error(&problem, x, 7);
            println!("spacetime gradient ({name}): max relative error {e:.2e}");
            worst = worst.max(e);
        }
    }
    // Measured 1.7e-10 at worst (the passive case; docs/validation.md: 2.0e-10); ~20× that.
    assert!(worst < 3e-9, "gradient error {worst:.3e}");
}

#[test]
fn spacetime_results_do_not_depend_on_the_thread_count() {
    let (model, motion) = walk(0.6);
    let mut results = Vec::new();
    for threads in [1, 2, 3] {
        let mut o = options(&model, 50.0);
        o.threads = threads;
        o.max_iterations = 5;
        let problem = Problem::new(model.clone(), World::default_for(&model), &motion, o).unwrap();
        let mut g = DVector::zeros(problem.start().len());
        let terms = problem.evaluate(problem.start(), Some(&mut g)).unwrap();
        let sol = optimize(&problem, problem.start(), &mut |_: &Iterate| Control::Continue).unwrap();
        results.push((terms.total, g, sol.after.total, sol.x));
    }
    for r in &results[1..] {
        assert_eq!(r.0.to_bits(), results[0].0.to_bits());
        assert!(r.1.iter().zip(results[0].1.iter()).all(|(a, b)| a.to_bits() == b.to_bits()));
        assert_eq!(r.2.to_bits(), results[0].2.to_bits());
        assert_eq!(r.3, results[0].3);
    }
}

#[test]
fn spacetime_makes_the_capture_feasible_and_the_observer_sees_every_iterate() {
    let (model, motion) = walk(0.8);
    let mut o = options(&model, 40.0);
    o.max_iterations = 60;
    let problem = Problem::new(model.clone(), World::default_for(&model), &motion, o).unwrap();
    let mut seen = Vec::new();
    let sol = optimize(&problem, problem.start(), &mut |it: &Iterate| {
        seen.push((it.iteration, it.terms.j, it.terms.total, it.gradient_norm));
        Control::Continue
    })
    .unwrap();
    println!(
        "first pass on 0.8 s of the walk: J {:.3e} -> {:.3e}, total {:.3e} -> {:.3e}, {} iterations, {:?}",
        sol.before.j, sol.after.j, sol.before.total, sol.after.total, sol.iterations, sol.status
    );
    // Measured J 1.9e3 -> 4.8e-3 (a factor 2.5e-6); 1e-4 leaves room for another platform's path.
    assert!(sol.after.j < 1e-4 * sol.before.j, "J {:e} -> {:e}", sol.before.j, sol.after.j);
    assert!(sol.after.total < sol.before.total);
    // The start and every iteration, in order, with the terms reported apart.
    println!("iterations seen: {:?}", seen.iter().map(|s| s.0).collect::<Vec<_>>());
    assert_eq!(seen[0].0, 0);
    assert_eq!(seen.len() as u64, sol.iterations + 1);
    assert!(seen.windows(2).all(|w| w[1].0 > w[0].0));
    assert_eq!(sol.history.len(), seen.len());
    assert!(seen.iter().all(|s| s.1 <= s.2 && s.3.is_finite()));
    // The best iterate is returned: its terms are the recomputed ones.
    let again = problem.evaluate(&sol.x, None).unwrap();
    let change = (again.total - sol.after.total).abs() / sol.after.total;
    println!("recomputed total of the best iterate: relative change {change:.2e}");
    // Measured 1.4e-16 (one rounding); ~20× that.
    assert!(change <= 3e-15, "{change:e}");
}

#[test]
fn spacetime_observer_can_stop_the_run() {
    let (model, motion) = walk(0.6);
    let problem = Problem::new(model.clone(), World::default_for(&model), &motion, options(&model, 40.0)).unwrap();
    let sol = optimize(&problem, problem.start(), &mut |it: &Iterate| {
        if it.iteration >= 3 { Control::Stop } else { Control::Continue }
    })
    .unwrap();
    println!("stop test: {:?} {} after {} iterations", sol.status, sol.reason, sol.iterations);
    assert_eq!(sol.status, Status::Cancelled);
    assert!(sol.iterations <= 4, "{} iterations", sol.iterations);
    assert!(sol.after.total <= sol.before.total);
}

#[test]
fn spacetime_rejects_bad_input() {
    let (model, motion) = walk(0.6);
    // A model without contact points.
    let mut spec = sinew::input::motion_file::embedded("walk").unwrap().scaled_model(&sinew::gait2392()).unwrap();
    spec.contact_points.clear();
    let bare = Arc::new(spec.compile().unwrap());
    let e = Problem::new(bare.clone(), World::default_for(&bare), &motion, options(&bare, 40.0)).unwrap_err();
    assert_eq!(e, SpacetimeError::NoContactPoints);
    assert!(e.to_string().contains("contact points"));
    // A motion too short for the spline and the frames.
    let short = crop(&motion, 0.0, 0.05).unwrap();
    let e = Problem::new(model.clone(), World::default_for(&model), &short, options(&model, 40.0)).unwrap_err();
    assert!(matches!(e, SpacetimeError::Motion(ref m) if m.contains("too short")), "{e}");
    // Options out of range name the field.
    let mut o = options(&model, 40.0);
    o.sample_rate = -1.0;
    let e = Problem::new(model.clone(), World::default_for(&model), &motion, o).unwrap_err();
    assert!(matches!(e, SpacetimeError::Options { field: "sample_rate", .. }), "{e}");
    // Strength of the wrong length or negative.
    let mut p = Problem::new(model.clone(), World::default_for(&model), &motion, options(&model, 40.0)).unwrap();
    assert!(p.set_strength(&[1.0]).is_err());
    let mut s = vec![1.0; model.nmuscles()];
    s[3] = -0.5;
    assert!(matches!(p.set_strength(&s), Err(SpacetimeError::Options { field: "strength", .. })));
    // A window outside the motion.
    assert!(crop(&motion, 0.5, 9.0).is_err());
}

#[test]
fn spacetime_iteration_limit_returns_the_best_iterate() {
    let (model, motion) = walk(0.6);
    let mut o = options(&model, 40.0);
    o.max_iterations = 2;
    let problem = Problem::new(model.clone(), World::default_for(&model), &motion, o).unwrap();
    let sol = optimize(&problem, problem.start(), &mut |_: &Iterate| Control::Continue).unwrap();
    assert_eq!(sol.status, Status::MaxIterations, "{}", sol.reason);
    assert!(sol.after.total < sol.before.total);
    assert!(!sol.reason.is_empty());
}

/// `motion` turned by `angle` \[rad\] about the ground's vertical: the pelvis orientation
/// `R = Rz(tilt) Rx(list) Ry(rotation)` (gait2392's order) becomes `Ry(angle) R`, decomposed in
/// the same order, and the pelvis path turns with it; sampled at 120 Hz and refitted.
fn turned_about_vertical(model: &Model, motion: &Motion, angle: f64) -> Motion {
    use nalgebra::{Rotation3, Vector3};
    let id = |n: &str| model.coordinate_id(n).unwrap().index();
    let (tilt, list, rot, tx, tz) =
        (id("pelvis_tilt"), id("pelvis_list"), id("pelvis_rotation"), id("pelvis_tx"), id("pelvis_tz"));
    let nq = model.nq();
    let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    let turn = Rotation3::from_axis_angle(&Vector3::y_axis(), angle);
    let n = (motion.duration * 120.0).round() as usize;
    let (mut times, mut samples) = (Vec::new(), Vec::new());
    let mut last_rot: Option<f64> = None;
    for k in 0..=n {
        let t = motion.duration * k as f64 / n as f64;
        motion.eval(t, &mut q, &mut v, &mut a);
        let r = turn
            * Rotation3::from_axis_angle(&Vector3::z_axis(), q[tilt])
            * Rotation3::from_axis_angle(&Vector3::x_axis(), q[list])
            * Rotation3::from_axis_angle(&Vector3::y_axis(), q[rot]);
        let m = r.matrix();
        q[list] = m[(2, 1)].clamp(-1.0, 1.0).asin();
        q[tilt] = (-m[(0, 1)]).atan2(m[(1, 1)]);
        let mut c = (-m[(2, 0)]).atan2(m[(2, 2)]);
        if let Some(prev) = last_rot {
            c += (2.0 * std::f64::consts::PI) * ((prev - c) / (2.0 * std::f64::consts::PI)).round();
        }
        last_rot = Some(c);
        q[rot] = c;
        let (x, z) = (q[tx], q[tz]);
        q[tx] = angle.cos() * x + angle.sin() * z;
        q[tz] = -angle.sin() * x + angle.cos() * z;
        times.push(t);
        samples.push(q.clone());
    }
    let spacing = motion.duration / (motion.n_control() - 3) as f64;
    sinew::solver::motion::fit(&times, &samples, &sinew::solver::motion::FitOptions { spacing, smoothing: 1e-9 })
        .unwrap()
        .0
}

/// Issue 13: a heading is not a joint. The walk turned by 143° (beyond gait2392's ±90° range of
/// `pelvis_rotation`) keeps its heading through a base transform: it comes out as the unturned
/// walk's base transform turned by the same angle (up to the friction pyramids' orientation and
/// gait2392's order of pelvis rotations, tilt and list before the heading).
#[test]
fn issue_13_a_heading_beyond_the_pelvis_range_is_kept() {
    let base = sinew::gait2392();
    let walk = sinew::input::open_motion("walk", &base, "gait2392", &Default::default()).unwrap();
    let m = crop(&walk.motion, 0.2, 1.0).unwrap();
    let model = walk.spec.compile().unwrap();
    let yaw = model.coordinate_id("pelvis_rotation").unwrap().index();
    let turn = 2.5; // rad
    let turned = turned_about_vertical(&model, &m, turn);
    let options = sinew::transform::TransformOptions { sample_rate: 30.0, ..Default::default() };
    let run = |motion: &Motion| {
        sinew::transform::transform(&walk.spec, motion, &Default::default(), &options, &mut |_| Control::Continue)
            .unwrap()
    };
    let (a, b) = (run(&m), run(&turned));
    assert_eq!(b.report.last().unwrap().status, Status::Converged);
    let (mut q, mut v, mut acc) = (vec![0.0; 23], vec![0.0; 23], vec![0.0; 23]);
    let mut qr = vec![0.0; 23];
    let (mut worst, mut worst_ref): (f64, f64) = (0.0, 0.0);
    for k in 0..=20 {
        let s = f64::from(k) / 20.0;
        b.motion.eval(s * b.motion.duration, &mut q, &mut v, &mut acc);
        a.motion.eval(s * a.motion.duration, &mut qr, &mut v, &mut acc);
        worst = worst.max((q[yaw] - qr[yaw] - turn).abs());
        turned.eval(s * turned.duration, &mut qr, &mut v, &mut acc);
        worst_ref = worst_ref.max((q[yaw] - qr[yaw]).abs());
    }
    println!(
        "heading turned by {turn} rad: the result differs from the unturned result turned by {:.2}°, from the capture by {:.2}°",
        worst.to_degrees(),
        worst_ref.to_degrees()
    );
    assert!(worst.to_degrees() < 3.0, "{}", worst.to_degrees());
    assert!(worst_ref.to_degrees() < 15.0, "{}", worst_ref.to_degrees());
}

/// Issue 13: the Gauss–Newton normal equations have the objective's curvature. At a converged
/// first pass, along random directions of the spline coefficients (and along the duration),
/// `δᵀ H δ` agrees with the central difference of the exact gradient, `δᵀ (g(x + εδ) −
/// g(x − εδ)) / 2ε`, to the terms Gauss–Newton leaves out (second derivatives of the inverse
/// dynamics times a small residual, the capacities' pose dependence): within 5 % (measured
/// 0.02 %). A wrong
/// index in the band or the border would be off by orders of magnitude.
#[test]
fn issue_13_gauss_newton_curvature_matches_the_gradient_s_change() {
    let (model, motion) = walk(0.6);
    let o = options(&model, 40.0);
    let problem = Problem::new(model.clone(), World::default_for(&model), &motion, o).unwrap();
    let sol = optimize(&problem, problem.start(), &mut |_: &Iterate| Control::Continue).unwrap();
    assert_eq!(sol.status, Status::Converged, "{}", sol.reason);
    let x = sol.x.clone();
    let n = x.len();
    let mut normal = problem.normal_equations();
    let mut g = DVector::zeros(n);
    problem.evaluate_normal(&x, &mut g, &mut normal).unwrap();
    let mut seed = 12345_u64;
    let mut rand = || {
        seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        #[allow(clippy::cast_precision_loss)]
        let u = (seed >> 11) as f64 / (1u64 << 53) as f64;
        u - 0.5
    };
    let mut directions: Vec<DVector<f64>> = (0..4).map(|_| DVector::from_fn(n, |_, _| rand())).collect();
    let mut duration = DVector::zeros(n);
    duration[n - 1] = 1.0;
    directions.push(duration);
    for (k, d) in directions.iter().enumerate() {
        // Scale the direction by the inverse curvature's diagonal so every variable moves.
        let diag = normal.diagonal();
        let d = DVector::from_fn(n, |i, _| d[i] / diag[i].max(1e-12).sqrt());
        let model_curvature = normal.quadratic_form(&d);
        let eps = 1e-5 / d.amax().max(1e-12);
        let (mut gp, mut gm) = (DVector::zeros(n), DVector::zeros(n));
        problem.evaluate(&(&x + &d * eps), Some(&mut gp)).unwrap();
        problem.evaluate(&(&x - &d * eps), Some(&mut gm)).unwrap();
        let fd = (gp - gm).dot(&d) / (2.0 * eps);
        let ratio = model_curvature / fd;
        println!("direction {k}: dᵀHd {model_curvature:.4e}, finite difference {fd:.4e}, ratio {ratio:.3}");
        assert!(fd > 0.0 && (ratio - 1.0).abs() < 0.05, "direction {k}: ratio {ratio}");
    }
}

/// Issue 13: a base transform ends `converged` by the stated criterion (the Gauss–Newton
/// decrement), feasible, in tens of iterations, and reports where its residual is.
#[test]
fn issue_13_a_base_transform_converges_and_says_it_is_feasible() {
    let base = sinew::gait2392();
    let walk = sinew::input::open_motion("walk", &base, "gait2392", &Default::default()).unwrap();
    let m = crop(&walk.motion, 0.0, 1.0).unwrap();
    let options = sinew::transform::TransformOptions { sample_rate: 40.0, ..Default::default() };
    let r =
        sinew::transform::transform(&walk.spec, &m, &Default::default(), &options, &mut |_| Control::Continue).unwrap();
    // A base transform is one pass: the default body only makes the capture feasible.
    assert_eq!(r.report.passes.len(), 1);
    let p = r.report.last().unwrap();
    println!(
        "base transform: {:?} after {} iterations ({}), {}",
        p.status,
        p.iterations,
        p.reason,
        p.residual.describe()
    );
    assert_eq!(p.status, Status::Converged, "{}", p.reason);
    assert!(p.reason.contains("decrement"), "{}", p.reason);
    assert!(p.iterations < 150, "{} iterations", p.iterations);
    assert!(p.residual.feasible && p.residual.rms <= sinew::transform::FEASIBLE_RESIDUAL_RMS, "{:?}", p.residual);
    assert!((p.residual.rms - (p.after.j / m.duration).sqrt()).abs() < 1e-9 * (1.0 + p.residual.rms));
}

/// Actuators and locks (issues 13 and 16): a coordinate driven by a `CoordinateActuator`
/// takes its torque from it within the control bounds, a locked coordinate never leaves a
/// residual (its lock supplies the torque), and the gradient stays exact with both, the
/// actuator saturated in some frames.
#[test]
fn actuators_and_locks_take_their_torque_and_keep_the_gradient_exact() {
    let mf = sinew::input::motion_file::embedded("walk").unwrap();
    let mut spec = mf.scaled_model(&sinew::gait2392()).unwrap();
    for c in spec.joints.iter_mut().flat_map(|j| j.coordinates.iter_mut()) {
        if c.name == "mtp_angle_r" {
            c.locked = true;
        }
    }
    // A cheap actuator (300 N·m per unit control) bounded to ±6 N·m on the lumbar extension:
    // the walk's lumbar torque exceeds that in some frames.
    spec.actuators.push(sinew::model::spec::ActuatorSpec {
        name: "lumbar_motor".into(),
        coordinate: "lumbar_extension".into(),
        optimal_force: 300.0,
        min_control: -0.02,
        max_control: 0.02,
    });
    let model = Arc::new(spec.compile().unwrap());
    let plain = Arc::new(mf.scaled_model(&sinew::gait2392()).unwrap().compile().unwrap());
    let motion = crop(&mf.motion_for(&plain, Path::new("walk")).unwrap(), 0.2, 0.7).unwrap();
    let (mtp, lumbar) =
        (model.coordinate_id("mtp_angle_r").unwrap().0, model.coordinate_id("lumbar_extension").unwrap().0);
    let problem = Problem::new(model.clone(), World::default_for(&model), &motion, options(&model, 40.0)).unwrap();
    let x0 = problem.start().clone();
    let (_, frames) = problem.frame_results(&x0).unwrap();
    let mut saturated = 0;
    for ((q, r), u) in frames.q.iter().zip(&frames.residuals).zip(&frames.actuators) {
        assert!(r[mtp].abs() < 1e-9, "a locked coordinate left a residual {} at q = {}", r[mtp], q[mtp]);
        assert!(u[0].abs() <= 6.0 + 1e-9, "actuator beyond its bound: {} N·m", u[0]);
        if u[0].abs() > 6.0 - 1e-9 {
            saturated += 1;
            assert!(r[lumbar].abs() > 0.0, "saturated, yet no residual left on the lumbar");
        }
    }
    assert!(
        saturated > 0 && saturated < frames.q.len(),
        "the 6 N·m actuator saturates in {saturated} of {} frames",
        frames.q.len()
    );
    let x1 = x0.map_with_location(|i, _, v| v + 0.01 * ((i as f64) * 0.37).sin());
    let mut worst: f64 = 0.0;
    for x in [&x0, &x1] {
        worst = worst.max(gradient_error(&problem, x, 7));
    }
    println!(
        "actuator and lock: {saturated} of {} frames saturate the actuator; gradient error {worst:.2e}",
        frames.q.len()
    );
    assert!(worst < 3e-9, "gradient error {worst:.3e}");
}

/// Issue 16: a coupled coordinate (OpenSim's `CoordinateCouplerConstraint`, here the right
/// subtalar angle made to follow the ankle's, `q_s = 0.5 q_a + 0.02`) is no degree of freedom:
/// the result keeps the coupling exactly, the gradient still matches central differences, the
/// Gauss–Newton curvature still matches the gradient's change, and the per-frame problem's
/// constraint column leaves the residual orthogonal to it.
#[test]
fn issue_16_a_coupled_coordinate_follows_its_independent_one_with_exact_derivatives() {
    let mf = sinew::input::motion_file::embedded("walk").unwrap();
    let mut spec = mf.scaled_model(&sinew::gait2392()).unwrap();
    spec.couplers.push(sinew::model::spec::CouplerSpec {
        name: "subtalar_follows_ankle".into(),
        dependent: "subtalar_angle_r".into(),
        independent: "ankle_angle_r".into(),
        slope: 0.5,
        intercept: 0.02,
    });
    let model = Arc::new(spec.compile().unwrap());
    let plain = Arc::new(mf.scaled_model(&sinew::gait2392()).unwrap().compile().unwrap());
    // No actuator is added for the dependent coordinate (the constraint supplies its force).
    assert_eq!(model.actuators().len(), plain.actuators().len());
    let motion = crop(&mf.motion_for(&plain, Path::new("walk")).unwrap(), 0.2, 0.7).unwrap();
    let (d, i) = (
        model.coordinate_id("subtalar_angle_r").unwrap().index(),
        model.coordinate_id("ankle_angle_r").unwrap().index(),
    );
    let problem = Problem::new(model.clone(), World::default_for(&model), &motion, options(&model, 40.0)).unwrap();
    let x0 = problem.start().clone();
    let x1 = x0.map_with_location(|k, _, v| v + 0.01 * ((k as f64) * 0.37).sin());
    for x in [&x0, &x1] {
        let e = gradient_error(&problem, x, 5);
        println!("coupled spacetime gradient: max relative error {e:.2e}");
        assert!(e < 3e-9, "gradient error {e:.3e}");
    }
    let sol = optimize(&problem, problem.start(), &mut |_: &Iterate| Control::Continue).unwrap();
    println!("coupled walk: {:?} after {} iterations, J {:.3e}", sol.status, sol.iterations, sol.after.j);
    assert_eq!(sol.status, Status::Converged, "{}", sol.reason);
    let result = problem.motion(&sol.x).unwrap();
    let nq = model.nq();
    let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    for k in 0..=20 {
        result.eval(result.duration * f64::from(k) / 20.0, &mut q, &mut v, &mut a);
        assert!((q[d] - (0.5 * q[i] + 0.02)).abs() < 1e-12, "q: {} vs {}", q[d], q[i]);
        assert!((v[d] - 0.5 * v[i]).abs() < 1e-10 && (a[d] - 0.5 * a[i]).abs() < 1e-8);
    }
    let (_, frames) = problem.frame_results(&sol.x).unwrap();
    // The constraint column is free: the residual is orthogonal to it (`r_d = slope r_i` at
    // unit row weights), so `J` counts the reduced residual `r_i + slope r_d` once. Up to the
    // QP's regularization floor times the constraint force (measured 1.0e-6 N·m).
    let worst = frames.residuals.iter().map(|r| (r[d] - 0.5 * r[i]).abs()).fold(0.0, f64::max);
    let largest = frames.residuals.iter().map(|r| r[i].abs()).fold(0.0, f64::max);
    println!("coupled walk: largest ankle residual {largest:.3e} N·m, off the column's normal by {worst:.3e}");
    assert!(largest > 1e-4 && worst < 1e-5, "{worst:.3e}");
    // Curvature along random directions of the free variables.
    let n = sol.x.len();
    let mut normal = problem.normal_equations();
    let mut g = DVector::zeros(n);
    problem.evaluate_normal(&sol.x, &mut g, &mut normal).unwrap();
    let nc = (n - 1) / nq;
    assert!((d * nc..(d + 1) * nc).all(|k| g[k] == 0.0), "the dependent coordinate's variables are unused");
    let diag = normal.diagonal();
    for k in 0..3 {
        let dir = DVector::from_fn(n, |j, _| {
            if (d * nc..(d + 1) * nc).contains(&j) {
                0.0
            } else {
                ((j * 7 + k * 13) as f64 * 0.61).sin() / diag[j].max(1e-12).sqrt()
            }
        });
        let curvature = normal.quadratic_form(&dir);
        // A step of 1e-6 of the largest move: with the forefoot's roll in the plan (session 14)
        // a step of 1e-5 along direction 1 crosses a kink of the per-frame problems (its
        // difference is 1.2296e2 at 1e-5, 1.1585e2 at 1e-6, 1.3157e2 at 1e-4, against the
        // normal equations' 1.1565e2).
        let eps = 1e-6 / dir.amax();
        let (mut gp, mut gm) = (DVector::zeros(n), DVector::zeros(n));
        problem.evaluate(&(&sol.x + &dir * eps), Some(&mut gp)).unwrap();
        problem.evaluate(&(&sol.x - &dir * eps), Some(&mut gm)).unwrap();
        let fd = (gp - gm).dot(&dir) / (2.0 * eps);
        println!("coupled direction {k}: dᵀHd {curvature:.4e}, finite difference {fd:.4e}");
        assert!(fd > 0.0 && (curvature / fd - 1.0).abs() < 0.05, "direction {k}: ratio {}", curvature / fd);
    }
}

/// The embedded walk's model with a cylinder on the right femur that the right gastrocnemii wrap
/// over in part of the motion (their path crosses it as the knee flexes), tangents as asked.
fn walk_with_condyles(tangents: sinew::model::spec::WrapTangents) -> (Arc<Model>, Motion) {
    use sinew::model::spec::{PathWrapSpec, WrapObjectSpec, WrapShapeSpec};
    let mf = sinew::input::motion_file::embedded("walk").unwrap();
    let mut spec = mf.scaled_model(&sinew::gait2392()).unwrap();
    spec.wrap_objects.push(WrapObjectSpec {
        name: "condyles_r".into(),
        body: "femur_r".into(),
        translation: [-0.08, -0.47, 0.0],
        orientation: [0.0, 0.0, 0.0],
        shape: WrapShapeSpec::Cylinder { radius: 0.015, length: 0.12 },
        quadrant: "all".into(),
        active: true,
    });
    for m in spec.muscles.iter_mut().filter(|m| m.name.ends_with("gas_r")) {
        m.wraps.push(PathWrapSpec { object: "condyles_r".into(), range: None, method: "hybrid".into() });
    }
    spec.wrap_tangents = tangents;
    let plain = mf.scaled_model(&sinew::gait2392()).unwrap().compile().unwrap();
    let motion = crop(&mf.motion_for(&plain, Path::new("walk")).unwrap(), 0.2, 0.7).unwrap();
    (Arc::new(spec.compile().unwrap()), motion)
}

/// Issue 16: wrapped muscle paths in the spacetime problem. With the shortest-path tangents the
/// gradient matches central differences as on unwrapped paths (the wrapped muscles' length
/// Hessians come from central differences of their exact moment arms); with OpenSim's tangent
/// estimate the moment arms are not the length's derivative (as in OpenSim), which the figure
/// printed shows.
#[test]
fn issue_16_wrapped_paths_keep_the_spacetime_gradient_exact() {
    use sinew::model::spec::WrapTangents;
    for tangents in [WrapTangents::Geodesic, WrapTangents::OpenSim] {
        let (model, motion) = walk_with_condyles(tangents);
        // The gastrocnemii do wrap in some of the frames.
        let mut data = sinew::model::Data::new(&model);
        let nq = model.nq();
        let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
        let gas = model.muscle_id("med_gas_r").unwrap().index();
        let mut wrapped = 0;
        for k in 0..=30 {
            motion.eval(motion.duration * f64::from(k) / 30.0, &mut q, &mut v, &mut a);
            sinew::model::muscle_kinematics(&model, &mut data, &q, &v);
            wrapped += usize::from(data.wrapped_path[gas].iter().any(|n| n.wrap.is_some()));
        }
        println!("{tangents:?}: med_gas_r wraps in {wrapped} of 31 samples");
        assert!(wrapped > 3 && wrapped < 31, "{wrapped}");
        let problem = Problem::new(model.clone(), World::default_for(&model), &motion, options(&model, 40.0)).unwrap();
        let x0 = problem.start().clone();
        let e = gradient_error(&problem, &x0, 5);
        println!("{tangents:?}: spacetime gradient with wrapped gastrocnemii, max relative error {e:.2e}");
        assert!(e < 3e-9, "{tangents:?}: gradient error {e:.3e}");
    }
}

/// Issue 16: the spacetime gradient is exact on the models people use, not only on gait2392:
/// Rajagopal 2016 and 2023 with the CMU walk (OpenSim's wrap tangents, Millard muscles, the
/// walker knee's couplers). Before session 17 the directional derivatives were off by up to
/// 4.2e-5 (2016) and 1.2e-5 (2023) of themselves: the knee of 2023 turns about axes that are
/// polynomials of its angle, whose third derivative the inverse dynamics' derivatives left out;
/// and under OpenSim's tangents a path's moment arms are not its length's derivative (the
/// gastrocnemii, with two wraps, by half), nor is its speed quite `−r·u`, while the gradient took
/// `∂L/∂q = −r`, `∂L̇/∂u = −r`, and differenced the speed for the columns' derivative.
#[test]
fn issue_16_rajagopal_spacetime_gradients_match_central_differences() {
    use sinew::input::{OpenOptions, open_motion};
    let Some(bvh) = crate::common::shared("mocap/walk_cmu_02_01.bvh", "Rajagopal gradients") else { return };
    for name in ["Rajagopal2016", "RajagopalLaiUhlrich2023"] {
        let Some(osim) = crate::common::shared(&format!("opensim/models/{name}.osim"), "Rajagopal gradients") else {
            return;
        };
        let spec = sinew::io::read_osim(&osim).unwrap().spec;
        let opened = open_motion(bvh.to_str().unwrap(), &spec, name, &OpenOptions::default()).unwrap();
        let motion = crop(&opened.motion, 0.3, 0.9).unwrap();
        let model = Arc::new(opened.spec.compile().unwrap());
        let mut o = SpacetimeOptions::new(&model);
        o.sample_rate = 60.0;
        let problem = Problem::new(model.clone(), World::default_for(&model), &motion, o).unwrap();
        // Off the capture's own spline (IK's clamps put coordinates on their limits).
        let mut x = problem.start().clone();
        let scaling = problem.scaling();
        for i in 0..x.len() {
            x[i] += 1e-3 * (f64::from(u32::try_from((i * 15_485_863) % 1000).unwrap()) / 1000.0 - 0.5) * scaling[i];
        }
        let mut g = DVector::zeros(x.len());
        problem.evaluate(&x, Some(&mut g)).unwrap();
        let mut worst: f64 = 0.0;
        for k in 0..3 {
            let d = DVector::from_fn(x.len(), |i, _| {
                (f64::from(u32::try_from((i * 7919 + k * 104_729) % 1000).unwrap()) / 1000.0 - 0.5) * scaling[i]
            });
            let h = 1e-5;
            let fp = problem.evaluate(&(&x + &d * h), None).unwrap().total;
            let fm = problem.evaluate(&(&x - &d * h), None).unwrap().total;
            let (fd, an) = ((fp - fm) / (2.0 * h), g.dot(&d));
            println!("{name}: direction {k}: analytic {an:.10e}, central difference {fd:.10e}");
            worst = worst.max((an - fd).abs() / an.abs());
        }
        println!("{name}: largest relative error of the directional derivatives {worst:.2e}");
        assert!(worst < 1e-6, "{name}: {worst:.3e}");
    }
}

/// Issue 16: where the gastrocnemius wraps, its moment arms are `−∂L/∂q` (central differences of
/// its length) with the shortest-path tangents, and the speed gradient the spacetime problem
/// uses (central differences of the exact moment arms for a wrapped path) matches central
/// differences of its lengthening speed. With OpenSim's tangent estimate the first identity
/// holds only approximately (OpenSim's own moment arms are not its length's derivative); the
/// figure is printed.
#[test]
fn issue_16_wrapped_moment_arms_and_their_derivatives_match_central_differences() {
    use sinew::model::spec::WrapTangents;
    for tangents in [WrapTangents::Geodesic, WrapTangents::OpenSim] {
        let (model, motion) = walk_with_condyles(tangents);
        let nq = model.nq();
        let gas = model.muscle_id("med_gas_r").unwrap().index();
        let mut data = sinew::model::Data::new(&model);
        let mut deriv = sinew::dynamics::MuscleDerivativeData::new(&model);
        let mut w = vec![0.0; model.nmuscles()];
        w[gas] = 1.0;
        let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
        let (mut worst_arm, mut worst_speed, mut worst_symmetry, mut checked) = (0.0_f64, 0.0_f64, 0.0_f64, 0);
        for k in 0..=30 {
            motion.eval(motion.duration * f64::from(k) / 30.0, &mut q, &mut v, &mut a);
            sinew::model::muscle_kinematics(&model, &mut data, &q, &v);
            if !data.wrapped_path[gas].iter().any(|n| n.wrap.is_some()) {
                continue;
            }
            checked += 1;
            let arms: Vec<f64> = data.moment_arm.column(gas).iter().copied().collect();
            let mut grad = vec![0.0; nq];
            sinew::dynamics::add_muscle_speed_gradient(&model, &data, &mut deriv, &q, &v, &w, &mut grad);
            let scale = grad.iter().fold(0.0_f64, |s, x| s.max(x.abs()));
            let mut probe = sinew::model::Data::new(&model);
            for c in model.crossed_coordinates(sinew::model::MuscleId(gas)) {
                let c = c.index();
                let h = 1e-5;
                let (mut qp, mut qm) = (q.clone(), q.clone());
                qp[c] += h;
                qm[c] -= h;
                sinew::model::muscle_kinematics(&model, &mut probe, &qp, &v);
                let (lp, sp) = (probe.mt_length[gas], probe.mt_speed[gas]);
                sinew::model::muscle_kinematics(&model, &mut probe, &qm, &v);
                let (lm, sm) = (probe.mt_length[gas], probe.mt_speed[gas]);
                worst_arm = worst_arm.max((arms[c] + (lp - lm) / (2.0 * h)).abs());
                worst_speed = worst_speed.max((grad[c] - (sp - sm) / (2.0 * h)).abs() / scale);
            }
            // The Hessian's columns (directional differences of the moment arms) times `v` give
            // the speed gradient where `∂r/∂q` is symmetric (a true gradient: shortest paths).
            let mut hess = vec![0.0; nq * nq];
            sinew::dynamics::add_muscle_length_hessian(&model, &data, &mut deriv, &q, &w, &mut hess);
            for i in 0..nq {
                let hv: f64 = (0..nq).map(|j| hess[j * nq + i] * v[j]).sum();
                worst_symmetry = worst_symmetry.max((hv - grad[i]).abs() / scale);
            }
        }
        println!(
            "{tangents:?}: {checked} wrapped frames, moment arm vs −∂L/∂q {worst_arm:.2e} m, speed gradient vs its central \
             difference (h = 1e-5) {worst_speed:.2e}, Hessian·v vs speed gradient {worst_symmetry:.2e} (relative)"
        );
        assert!(checked > 3, "{checked}");
        assert!(worst_speed < 1e-6, "{worst_speed:.3e}");
        if tangents == WrapTangents::Geodesic {
            assert!(worst_arm < 1e-8, "{worst_arm:.3e}");
            assert!(worst_symmetry < 1e-6, "{worst_symmetry:.3e}");
        }
    }
}

/// Issue 13 (uphill): the posture weight charges each coordinate's mean deviation at `w_m`
/// instead of `w_t`. Moving every control point of a coordinate by `δ` moves the coordinate
/// by `δ` at every frame (the B-splines sum to one), so tracking grows by `w_m/w_t` times what
/// the plain term charges — except for the heading, which keeps `w_t`. The gradient stays
/// exact, and the normal equations keep the term's curvature exactly (their Woodbury
/// correction): along a constant offset `δᵀHδ` is the tracking's own `2 w_m H`.
#[test]
fn issue_13_posture_weight_charges_the_mean_less_with_exact_derivatives() {
    let (model, motion) = walk(0.5);
    let tilt = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), -0.3) * model.gravity;
    let world = World { gravity: tilt, ..World::default_for(&model) };
    let plain = Problem::new(model.clone(), world.clone(), &motion, options(&model, 40.0)).unwrap();
    let mut o = options(&model, 40.0);
    let w_t = o.weights.tracking;
    let w_m = 2.0;
    o.weights.posture = Some(w_m);
    let posture = Problem::new(model.clone(), world.clone(), &motion, o.clone()).unwrap();
    let x0 = plain.start().clone();
    let n_control = (x0.len() - 1) / model.nq();
    let shifted = |c: usize, delta: f64| {
        let mut x = x0.clone();
        for k in 0..n_control {
            x[c * n_control + k] += delta;
        }
        x
    };
    let tracking = |p: &Problem, x: &DVector<f64>| p.evaluate(x, None).unwrap().tracking;
    for (name, expected) in [("pelvis_tilt", w_m / w_t), ("hip_flexion_r", w_m / w_t), ("pelvis_rotation", 1.0)] {
        let c = model.coordinate_id(name).unwrap().index();
        let x = shifted(c, 0.1);
        let (dp, dm) = (tracking(&plain, &x) - tracking(&plain, &x0), tracking(&posture, &x) - tracking(&posture, &x0));
        println!("{name}: tracking +{dp:.4e} plain, +{dm:.4e} with the posture weight (ratio {:.6})", dm / dp);
        assert!(dp > 0.0 && (dm / dp - expected).abs() < 1e-9 * expected.max(1.0), "{name}: {}", dm / dp);
    }
    // Exact gradient, with the discount (w_m < w_t) and with a surcharge (w_m > w_t).
    for m in [w_m, 5.0 * w_t] {
        let mut o = o.clone();
        o.weights.posture = Some(m);
        let p = Problem::new(model.clone(), world.clone(), &motion, o).unwrap();
        let x1 = x0.map_with_location(|i, _, v| v + 0.01 * ((i as f64) * 0.37).sin());
        for x in [&x0, &x1] {
            let e = gradient_error(&p, x, 7);
            println!("posture weight {m}: gradient max relative error {e:.2e}");
            assert!(e < 3e-9, "gradient error {e:.3e}");
        }
    }
    // The curvature along a constant offset of the pelvis tilt: the tracking part of δᵀHδ is
    // 2 w_m H δ² (the other terms are the same in both problems).
    let c = model.coordinate_id("pelvis_tilt").unwrap().index();
    let d = shifted(c, 1.0) - &x0;
    let (mut np, mut nm) = (plain.normal_equations(), posture.normal_equations());
    let mut g = DVector::zeros(x0.len());
    plain.evaluate_normal(&x0, &mut g, &mut np).unwrap();
    posture.evaluate_normal(&x0, &mut g, &mut nm).unwrap();
    let drop = np.quadratic_form(&d) - nm.quadratic_form(&d);
    let expected = 2.0 * (w_t - w_m) * motion.duration;
    println!("curvature along a constant pelvis tilt: plain − posture {drop:.6e}, 2 (w_t − w_m) T {expected:.6e}");
    assert!((drop / expected - 1.0).abs() < 1e-9, "{drop} vs {expected}");
    // The damped step solves the corrected system: (H + μD) δ = −g, checked through δᵀ.
    let diag = nm.diagonal();
    let step = nm.solve(&g, 1e-3, &diag).unwrap();
    let h_step = |v: &DVector<f64>| nm.quadratic_form(&(v + &step)) - nm.quadratic_form(v) - nm.quadratic_form(&step);
    // For any v: vᵀ(H + μD)δ = −vᵀg; vᵀHδ = (q(v + δ) − q(v) − q(δ)) / 2.
    for k in [0, 11, 77] {
        let mut v = DVector::zeros(x0.len());
        v[k * 3 % x0.len()] = 1.0;
        let v = v + &d;
        let lhs = 0.5 * h_step(&v)
            + 1e-3 * v.iter().zip(diag.iter()).zip(step.iter()).map(|((a, b), c)| a * b * c).sum::<f64>();
        let rhs = -v.dot(&g);
        println!("direction {k}: vᵀ(H + μD)δ {lhs:.6e}, −vᵀg {rhs:.6e}");
        assert!((lhs - rhs).abs() <= 1e-7 * rhs.abs().max(g.amax()), "{lhs} vs {rhs}");
    }
}
