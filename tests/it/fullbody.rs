//! Issue 16: Sinew's embedded full-body model (gait2392's legs and trunk, arm26's arms on both
//! sides, de Leva's arm segments; `sinew_model::fullbody`) against OpenSim 4.6: its arms
//! against arm26's fixtures, the rest of its body against gait2392's inverse dynamics.

use sinew::model::{Data, Model, muscle_kinematics};

use crate::common::{Residual, shared, table};
use crate::golden_id::{add_forces, add_gravity, check_tau, states};

fn fullbody() -> Model {
    sinew::io::fullbody().compile().unwrap()
}

/// arm26's coordinate names → the full-body model's, per side.
fn arm_coordinate(name: &str, side: &str) -> String {
    match name {
        "r_shoulder_elev" => format!("arm_flex_{side}"),
        "r_elbow_flex" => format!("elbow_flex_{side}"),
        other => panic!("unexpected arm26 coordinate {other}"),
    }
}

/// Both arms at arm26's OpenSim poses (the shoulder's adduction and rotation at 0, where the
/// full-body arm is arm26's by construction): musculotendon lengths, lengthening speeds and
/// moment arms equal OpenSim's for arm26, on the right arm and on its mirror image.
#[test]
fn fullbody_arms_match_arm26_in_opensim_on_both_sides() {
    let model = fullbody();
    let arm_poses = table("golden_poses_arm26.csv");
    let arm_speeds = table("golden_speeds_arm26.csv");
    let kin = table("golden_kinematics_arm26.csv");
    let [pid, mcol, qcol, ccol, vcol] =
        ["pose_id", "muscle", "quantity", "coordinate", "value"].map(|c| kin.require_column(c).unwrap());
    let mut data = Data::new(&model);
    for side in ["r", "l"] {
        let mut rl = Residual::new(&format!("full-body arm ({side}) vs arm26 mt_length [m]"), 1e-12);
        let mut rs = Residual::new(&format!("full-body arm ({side}) vs arm26 mt_speed [m/s]"), 1e-11);
        let mut rm = Residual::new(&format!("full-body arm ({side}) vs arm26 moment_arm [m]"), 1e-12);
        let mut current = String::new();
        for (r, row) in kin.rows.iter().enumerate() {
            if row[pid] != current {
                current = row[pid].clone();
                let mut q: Vec<f64> = model.default_q().iter().copied().collect();
                let mut v = vec![0.0; model.nv()];
                let k = arm_poses.rows.iter().position(|p| p[0] == current).expect("the pose");
                for (c, h) in arm_poses.header.iter().enumerate().skip(1) {
                    let id = model.coordinate_id(&arm_coordinate(h, side)).unwrap().index();
                    q[id] = arm_poses.number(k, c).unwrap();
                    v[id] = arm_speeds.number(k, c).unwrap();
                }
                muscle_kinematics(&model, &mut data, &q, &v);
            }
            let m = model.muscle_id(&format!("{}_{side}", row[mcol])).unwrap().index();
            let theirs = kin.number(r, vcol).unwrap();
            let at = || format!("pose {} {} {} {}", row[pid], row[mcol], row[qcol], row[ccol]);
            match row[qcol].as_str() {
                "mt_length" => rl.add(data.mt_length[m], theirs, at),
                "mt_speed" => rs.add(data.mt_speed[m], theirs, at),
                "moment_arm" => {
                    let c = model.coordinate_id(&arm_coordinate(&row[ccol], side)).unwrap().index();
                    rm.add(data.moment_arm[(c, m)], theirs, at);
                }
                other => panic!("unexpected quantity {other}"),
            }
        }
        rl.check();
        rs.check();
        rm.check();
    }
}

/// The left arm is the right arm's mirror image at every pose, not only arm26's: random
/// shoulder (all three rotations) and elbow angles and speeds give equal lengths, speeds and
/// moment arms on both sides.
#[test]
fn fullbody_left_arm_mirrors_the_right_at_any_pose() {
    let model = fullbody();
    let mut data = Data::new(&model);
    let mut rng = 0x2545_f491_4f6c_dd1d_u64;
    let mut uniform = |lo: f64, hi: f64| {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        lo + (hi - lo) * (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    let arm = ["arm_flex", "arm_add", "arm_rot", "elbow_flex"];
    let ranges = [[-0.5, 2.5], [-1.2, 0.6], [-1.2, 1.2], [0.0, 2.2]];
    let mut worst = [0.0_f64; 3];
    let mut wrapped = 0;
    for _ in 0..200 {
        let mut q: Vec<f64> = model.default_q().iter().copied().collect();
        let mut v = vec![0.0; model.nv()];
        for (c, range) in arm.iter().zip(ranges) {
            let (x, s) = (uniform(range[0], range[1]), uniform(-3.0, 3.0));
            for side in ["r", "l"] {
                let id = model.coordinate_id(&format!("{c}_{side}")).unwrap().index();
                q[id] = x;
                v[id] = s;
            }
        }
        muscle_kinematics(&model, &mut data, &q, &v);
        wrapped +=
            (0..model.nmuscles()).filter(|&m| data.wrapped_path[m].len() > model.muscles()[m].points.len()).count();
        for name in ["TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA"] {
            let [r, l] = ["r", "l"].map(|s| model.muscle_id(&format!("{name}_{s}")).unwrap().index());
            worst[0] = worst[0].max((data.mt_length[r] - data.mt_length[l]).abs());
            worst[1] = worst[1].max((data.mt_speed[r] - data.mt_speed[l]).abs());
            for c in arm {
                let [cr, cl] = ["r", "l"].map(|s| model.coordinate_id(&format!("{c}_{s}")).unwrap().index());
                worst[2] = worst[2].max((data.moment_arm[(cr, r)] - data.moment_arm[(cl, l)]).abs());
            }
        }
    }
    println!(
        "left vs right arm over 200 poses: lengths {:.1e} m, speeds {:.1e} m/s, moment arms {:.1e} m; {wrapped} wrapped paths",
        worst[0], worst[1], worst[2]
    );
    assert!(wrapped > 100, "the poses wrap: {wrapped}");
    assert!(worst[0] < 1e-12 && worst[1] < 1e-11 && worst[2] < 1e-12, "{worst:?}");
}

/// With the arms at their default pose and still relative to the torso, the full-body model's
/// inverse dynamics are gait2392's: OpenSim 4.6's generalized forces on gait2392's random
/// states (tilted gravity and foot loads included) are reproduced on every gait2392
/// coordinate, because the torso gave up exactly what the arms carry.
#[test]
fn fullbody_with_resting_arms_has_gait2392_inverse_dynamics() {
    let model = fullbody();
    let mut s = states(&model, "golden_id_states_generic.csv");
    add_gravity(&mut s, "golden_id_gravity_generic.csv");
    add_forces(&model, &mut s, "golden_id_forces_generic.csv");
    // gait2392 itself: 5.1e-13 N·m absolute, 8.5e-14 relative (golden_id.rs).
    check_tau(&model, &s, "golden_id_tau_generic.csv", 1e-11, 2e-12);
    let total: f64 = model.bodies().iter().map(|b| b.mass).sum();
    let gait2392: f64 = sinew::gait2392().bodies.iter().map(|b| b.mass).sum();
    assert!((total - gait2392).abs() < 1e-12, "{total} vs {gait2392} kg");
}

/// `assets/models/fullbody.json` is what `sinew model with-arms` builds from the shared
/// gait2392 and arm26 files (run where `../shared` is present).
#[test]
fn embedded_fullbody_is_the_builders_output() {
    let Some(arm) = shared("opensim/models/arm26.osim", "embedded full-body check") else { return };
    let arm = sinew::io::read_osim(&arm).unwrap().spec;
    let mut built = sinew::model::fullbody::with_arms(&sinew::gait2392(), &arm).unwrap();
    let embedded = sinew::io::fullbody();
    // The provenance text (it names the arm file's path) is the only intended difference.
    assert!(built.source.contains("arm26.osim"), "{}", built.source);
    built.source.clone_from(&embedded.source);
    if built != embedded {
        let dir = std::env::temp_dir().join("sinew_fullbody_check.json");
        let _ = sinew::io::write_model_json(&built, &dir);
        println!("rebuilt model written to {}", dir.display());
    }
    assert!(
        built == embedded,
        "assets/models/fullbody.json is stale: regenerate it with `sinew model with-arms` (see assets/models/CREDITS.md)"
    );
}

/// The strength panel's and `--strength`'s groups: both arms and their elbow and shoulder
/// flexors and extensors, the legs' groups without an arm muscle, and Sinew's standard groups
/// found the same way on the assembled model.
#[test]
fn fullbody_groups_offer_the_arms_and_keep_the_legs() {
    let spec = sinew::io::fullbody();
    let group = |name: &str| spec.groups.iter().find(|g| g.name == name).unwrap_or_else(|| panic!("group {name}"));
    for side in ["r", "l"] {
        let arm = group(if side == "r" { "right_arm" } else { "left_arm" });
        assert_eq!(arm.muscles.len(), 6, "{arm:?}");
        let flexors = &group(&format!("elbow_flexors_{side}")).muscles;
        let extensors = &group(&format!("elbow_extensors_{side}")).muscles;
        assert_eq!((flexors.len(), extensors.len()), (3, 3), "{flexors:?} {extensors:?}");
        assert!(flexors.iter().all(|m| m.starts_with("BIC") || m.starts_with("BRA")), "{flexors:?}");
        assert!(extensors.iter().all(|m| m.starts_with("TRI")), "{extensors:?}");
        let leg = group(if side == "r" { "right_leg" } else { "left_leg" });
        assert_eq!(leg.muscles.len(), 43, "the leg keeps gait2392's 43 muscles and no arm muscle");
    }
    // Recomputed from scratch, the standard groups agree with the builder's.
    let mut fresh = spec.clone();
    fresh.groups.clear();
    fresh.add_standard_groups();
    for name in ["right_leg", "left_leg", "trunk", "right_arm", "left_arm"] {
        let g = fresh.groups.iter().find(|g| g.name == name).unwrap();
        assert_eq!(g.muscles, group(name).muscles, "{name}");
    }
}

/// `wrapped_muscle_kinematics` (a few wrapped muscles at a pose, for the central differences of
/// wrapped paths) gives those muscles exactly what `muscle_kinematics` gives them.
#[test]
fn wrapped_muscle_kinematics_of_a_subset_is_bit_identical() {
    let model = fullbody();
    let wrapped: Vec<usize> = (0..model.nmuscles()).filter(|&m| !model.muscles()[m].wraps.is_empty()).collect();
    let names: Vec<&str> = wrapped.iter().map(|&m| model.muscles()[m].name.as_str()).collect();
    assert_eq!(wrapped.len(), 10, "five wrapped muscles per arm: {names:?}");
    let (mut all, mut some) = (Data::new(&model), Data::new(&model));
    for k in 0..50 {
        let x = f64::from(k) / 50.0;
        let mut q: Vec<f64> = model.default_q().iter().copied().collect();
        let v: Vec<f64> = (0..model.nv()).map(|c| (c as f64 * 0.37 + x).sin()).collect();
        for (c, name) in
            ["arm_flex_r", "arm_add_r", "arm_rot_r", "elbow_flex_r", "arm_flex_l", "elbow_flex_l"].iter().enumerate()
        {
            q[model.coordinate_id(name).unwrap().index()] = 1.8 * (x * (c as f64 + 1.3)).sin().abs();
        }
        muscle_kinematics(&model, &mut all, &q, &v);
        let subset = &wrapped[k as usize % 3..];
        sinew::model::kinematics::wrapped_muscle_kinematics(&model, &mut some, &q, &v, subset);
        for &m in subset {
            assert_eq!(all.mt_length[m].to_bits(), some.mt_length[m].to_bits(), "pose {k} muscle {m}");
            assert_eq!(all.mt_speed[m].to_bits(), some.mt_speed[m].to_bits(), "pose {k} muscle {m}");
            assert!(all.moment_arm.column(m) == some.moment_arm.column(m), "pose {k} muscle {m}");
        }
    }
}

/// The full-body model in the pipeline on a fresh clone: the embedded CMU walk on it
/// (`walk_fullbody`), a window with the right leg at half strength and the right arm's
/// muscles at half strength, transforms with both passes converged and feasible, the arms
/// swinging as in the capture.
#[test]
fn fullbody_walk_transforms_with_the_arms_swinging() {
    use sinew::spacetime::{Control, Status};
    use sinew::transform::{Conditions, TransformOptions, WINDOW_PADDING, transform_window};
    let base = sinew::io::fullbody();
    let walk = sinew::input::open_motion("walk_fullbody", &base, "fullbody", &Default::default()).unwrap();
    let conditions =
        Conditions { strength: vec![("right_leg".into(), 0.5), ("right_arm".into(), 0.5)], ..Conditions::default() };
    let options = TransformOptions { sample_rate: 40.0, ..Default::default() };
    let window = (0.2, 1.2);
    let r = transform_window(&walk.spec, &walk.motion, window, WINDOW_PADDING, &conditions, &options, &mut |_| {
        Control::Continue
    })
    .unwrap();
    for p in &r.report.passes {
        println!("{}: {:?} after {} iterations, residual RMS {:.3}", p.name, p.status, p.iterations, p.residual.rms);
        assert_eq!(p.status, Status::Converged, "{}: {}", p.name, p.reason);
        assert!(p.residual.rms <= 2.0, "{}: residual {}", p.name, p.residual.rms);
    }
    let input = sinew::input::crop(&walk.motion, window.0, window.1).unwrap();
    let model = &r.model;
    let range = |m: &sinew::solver::motion::Motion, name: &str| {
        let c = model.coordinate_id(name).unwrap().index();
        let (mut q, mut v, mut a) = (vec![0.0; model.nq()], vec![0.0; model.nq()], vec![0.0; model.nq()]);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for k in 0..=50 {
            m.eval(m.duration * f64::from(k) / 50.0, &mut q, &mut v, &mut a);
            lo = lo.min(q[c]);
            hi = hi.max(q[c]);
        }
        (hi - lo).to_degrees()
    };
    for name in ["arm_flex_r", "arm_flex_l", "elbow_flex_r", "elbow_flex_l"] {
        let (ours, theirs) = (range(&r.motion, name), range(&input, name));
        println!("{name}: range {ours:.1}° (capture {theirs:.1}°)");
        assert!(ours > 5.0 && (ours - theirs).abs() < 0.25 * theirs + 2.0, "{name}: {ours:.1}° vs {theirs:.1}°");
    }
}
