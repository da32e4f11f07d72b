//! Motion capture from anyone's rig (issue 12): every convention imports with no flags and gives
//! the same fitted motion as the CMU original; foreign clips fit their own forward kinematics;
//! wrong units, axes and feet are caught by a check; an edit goes back onto a Bandai Namco clip
//! with its hips at the clip's height.
//!
//! The synthetic conventions are the CMU walk renamed, rescaled, turned to Z-up or without toes.

use sinew::input::bvh::{BvhImport, BvhImportOptions, import_bvh};
use sinew::io::bvh::{Bvh, BvhJoint, BvhPose};

use crate::common::shared;

fn cmu_walk() -> Option<Bvh> {
    let path = shared("mocap/walk_cmu_02_01.bvh", "rigs")?;
    Some(sinew::io::bvh::read_bvh(&path).unwrap())
}

fn import(bvh: &Bvh) -> BvhImport {
    import_bvh(bvh, &sinew::gait2392(), &BvhImportOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

/// The clip with every joint renamed by `f`.
fn renamed(bvh: &Bvh, f: impl Fn(&str) -> String) -> Bvh {
    let mut out = bvh.clone();
    for j in &mut out.joints {
        j.name = f(&j.name);
    }
    out
}

/// The clip in another length unit: every offset, end site and position channel times `k`.
fn rescaled(bvh: &Bvh, k: f64) -> Bvh {
    let mut out = bvh.clone();
    for j in &mut out.joints {
        j.offset = j.offset.map(|x| x * k);
        j.end_site = j.end_site.map(|e| e.map(|x| x * k));
    }
    for (ji, j) in bvh.joints.iter().enumerate() {
        for (c, ch) in j.channels.iter().enumerate() {
            if !ch.is_rotation() {
                let col = bvh.joints[ji].first_channel + c;
                for row in &mut out.frames {
                    row[col] *= k;
                }
            }
        }
    }
    out
}

/// `R = Rz(a) Ry(b) Rx(c)` (the CMU root's channel order `Zrotation Yrotation Xrotation`).
fn zyx(a: f64, b: f64, c: f64) -> nalgebra::Matrix3<f64> {
    let (x, y, z) = (nalgebra::Vector3::x_axis(), nalgebra::Vector3::y_axis(), nalgebra::Vector3::z_axis());
    (nalgebra::Rotation3::from_axis_angle(&z, a)
        * nalgebra::Rotation3::from_axis_angle(&y, b)
        * nalgebra::Rotation3::from_axis_angle(&x, c))
    .into_inner()
}

/// The clip turned to Z-up (the world rotated +90° about X): root offset, positions and
/// orientation; the CMU root's rotation channels are Z, Y, X.
fn z_up(bvh: &Bvh) -> Bvh {
    let r =
        nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::x_axis(), std::f64::consts::FRAC_PI_2).into_inner();
    let mut out = bvh.clone();
    let root = &bvh.joints[0];
    let names: Vec<&str> = root.channels.iter().map(|c| c.name()).collect();
    assert_eq!(names, ["Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation"]);
    out.joints[0].offset = (r * nalgebra::Vector3::from(root.offset)).into();
    let f0 = root.first_channel;
    for row in &mut out.frames {
        let p = r * nalgebra::Vector3::new(row[f0], row[f0 + 1], row[f0 + 2]);
        let q = r * zyx(row[f0 + 3].to_radians(), row[f0 + 4].to_radians(), row[f0 + 5].to_radians());
        // Q = Rz(a) Ry(b) Rx(c): b = −asin Q₂₀, a = atan2(Q₁₀, Q₀₀), c = atan2(Q₂₁, Q₂₂).
        let b = (-q[(2, 0)]).asin();
        let a = q[(1, 0)].atan2(q[(0, 0)]);
        let c = q[(2, 1)].atan2(q[(2, 2)]);
        row[f0..f0 + 6].copy_from_slice(&[p.x, p.y, p.z, a.to_degrees(), b.to_degrees(), c.to_degrees()]);
    }
    out
}

/// The clip without its toe joints: each ankle ends in an End Site at the toe tip.
fn without_toes(bvh: &Bvh, toes: &[&str]) -> Bvh {
    let mut out = bvh.clone();
    for name in toes {
        let t = out.joint_index(name).unwrap();
        assert!(out.joints.iter().all(|j| j.parent != Some(t)), "{name} has children");
        let toe: BvhJoint = out.joints[t].clone();
        let ankle = toe.parent.unwrap();
        let tip = toe.end_site.unwrap_or([0.0; 3]);
        out.joints[ankle].end_site = Some([toe.offset[0] + tip[0], toe.offset[1] + tip[1], toe.offset[2] + tip[2]]);
        let (first, n) = (toe.first_channel, toe.channels.len());
        for row in &mut out.frames {
            row.drain(first..first + n);
        }
        out.joints.remove(t);
        for j in &mut out.joints {
            if let Some(p) = j.parent.as_mut()
                && *p > t
            {
                *p -= 1;
            }
            if j.first_channel > first {
                j.first_channel -= n;
            }
        }
    }
    out
}

/// Largest difference between two fitted motions' coordinates (same frames) \[rad or m\].
fn largest_difference(a: &BvhImport, b: &BvhImport) -> f64 {
    assert_eq!(a.q.len(), b.q.len());
    a.q.iter().flatten().zip(b.q.iter().flatten()).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn every_convention_imports_with_no_flags_as_the_cmu_original() {
    let Some(walk) = cmu_walk() else { return };
    let original = import(&walk);
    // No flags: the CMU clip is recognized and read as CMU states it.
    let d = &original.report.decisions;
    assert_eq!(
        (d.unit.as_str(), d.up, d.forward, d.first_frame, d.t_pose),
        ("CMU", [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], 1, true)
    );
    let humanik = |n: &str| match n {
        "LowerBack" => "Spine".to_owned(),
        "Spine" => "Spine1".to_owned(),
        "Spine1" => "Spine2".to_owned(),
        "LHipJoint" => "HelperA".to_owned(),
        "RHipJoint" => "HelperB".to_owned(),
        other => other.to_owned(),
    };
    let variants: Vec<(&str, Bvh)> = vec![
        ("Mixamo prefix", renamed(&walk, |n| format!("mixamorig:{n}"))),
        ("MotionBuilder/HumanIK", renamed(&walk, humanik)),
        ("Character1_ prefix, lower case", renamed(&walk, |n| format!("Character1_{}", n.to_lowercase()))),
        ("LaFAN1 toes", renamed(&walk, |n| humanik(n).replace("ToeBase", "Toe"))),
    ];
    for (name, clip) in &variants {
        let diff = largest_difference(&original, &import(clip));
        println!("{name}: largest coordinate difference {diff:.2e}");
        assert!(diff == 0.0, "{name}: {diff}");
    }
    // Units: the same skeleton in cm, mm, inches and metres.
    let unit = sinew::input::detect::CMU_UNIT;
    for (name, metres) in [("cm", 0.01), ("mm", 0.001), ("in", 0.0254), ("m", 1.0)] {
        let imp = import(&rescaled(&walk, unit / metres));
        let diff = largest_difference(&original, &imp);
        println!(
            "{name}: detected {} ({}), largest coordinate difference {diff:.2e}",
            imp.report.decisions.unit, imp.report.decisions.unit_scale
        );
        assert_eq!(imp.report.decisions.unit, name);
        // The rescaled input rounds differently, which moves where each frame's IK stops (its
        // step tolerance): measured 1.2e-5 rad for cm.
        assert!(diff < 1e-4, "{name}: {diff}");
    }
    // Z up.
    let imp = import(&z_up(&walk));
    let diff = largest_difference(&original, &imp);
    println!(
        "Z-up: detected up {:?}, forward {:?}, largest coordinate difference {diff:.2e}",
        imp.report.decisions.up, imp.report.decisions.forward
    );
    assert_eq!(imp.report.decisions.up, [0.0, 0.0, 1.0]);
    assert!(diff < 1e-4, "Z-up: {diff}");
}

#[test]
fn toe_less_and_biovision_rigs_import_with_no_flags() {
    let Some(walk) = cmu_walk() else { return };
    let original = import(&walk);
    let toeless = without_toes(&walk, &["RightToeBase", "LeftToeBase"]);
    let t = import(&toeless);
    assert!(!t.rig.has_toes());
    // Biovision names on the toe-less skeleton: the same motion as the toe-less CMU.
    let biovision = renamed(&toeless, |n| {
        match n {
            "LeftUpLeg" => "LeftHip",
            "LeftLeg" => "LeftKnee",
            "LeftFoot" => "LeftAnkle",
            "RightUpLeg" => "RightHip",
            "RightLeg" => "RightKnee",
            "RightFoot" => "RightAnkle",
            "LHipJoint" => "HelperA",
            "RHipJoint" => "HelperB",
            "LowerBack" => "Lumbar0",
            "Spine" => "Lumbar1",
            "Spine1" => "Chest",
            "LeftShoulder" => "LeftCollar",
            "LeftArm" => "LeftShoulder",
            "LeftForeArm" => "LeftElbow",
            "LeftHand" => "LeftWrist",
            "RightShoulder" => "RightCollar",
            "RightArm" => "RightShoulder",
            "RightForeArm" => "RightElbow",
            "RightHand" => "RightWrist",
            other => other,
        }
        .to_owned()
    });
    let b = import(&biovision);
    assert_eq!(largest_difference(&t, &b), 0.0);
    // Without toes the legs and pelvis follow as before: within 1 cm and 3°.
    let model = t.model.compile().unwrap();
    let (mut lin, mut ang): (f64, f64) = (0.0, 0.0);
    for (qa, qb) in original.q.iter().zip(&t.q) {
        for (c, coord) in model.coordinates().iter().enumerate() {
            if coord.name.contains("mtp") || coord.name.contains("subtalar") || coord.name.contains("ankle") {
                continue;
            }
            let d = (qa[c] - qb[c]).abs();
            if coord.motion_type == sinew::model::spec::MotionType::Translational {
                lin = lin.max(d);
            } else {
                ang = ang.max(d);
            }
        }
    }
    println!(
        "toe-less against the original: pelvis within {lin:.4} m, hips, knees and trunk within {:.2}°, RMS {:.4} m\n  with toes: {}\n  toe-less: {}",
        ang.to_degrees(),
        t.report.rms_joint_error,
        original.report.decisions.summary(),
        t.report.decisions.summary()
    );
    assert!(lin < 0.01 && ang.to_degrees() < 3.0, "{lin} {ang}");
    // A toe-less rig's soles are not calibrated (its End Site does not set the foot's pitch).
    assert_eq!(t.report.decisions.sole_pitch, [0.0, 0.0]);
    assert!(t.failed_checks().next().is_none(), "{:?}", t.failed_checks().collect::<Vec<_>>());
}

/// Mid-hip joint centre of the clip per motion frame, in metres in Sinew's ground (from the
/// clip's own forward kinematics and the import's decisions: its unit and axes, its floor on
/// `y = 0`).
fn clip_mid_hips(bvh: &Bvh, imp: &BvhImport) -> Vec<nalgebra::Vector3<f64>> {
    let d = &imp.report.decisions;
    let f = nalgebra::Vector3::from(d.forward);
    let u = nalgebra::Vector3::from(d.up);
    let m = nalgebra::Matrix3::from_rows(&[f.transpose(), u.transpose(), f.cross(&u).transpose()]);
    let (r, l) = (imp.rig.right.hip.index, imp.rig.left.hip.index);
    let mut poses: Vec<BvhPose> = Vec::new();
    (d.first_frame..bvh.frames.len())
        .map(|k| {
            bvh.joint_transforms(k, &mut poses);
            let mid = (nalgebra::Vector3::from(poses[r].origin) + nalgebra::Vector3::from(poses[l].origin)) / 2.0;
            m * mid * d.unit_scale - nalgebra::Vector3::y() * d.floor
        })
        .collect()
}

/// Mid-hip joint centre of the fitted model per frame \[m\].
fn model_mid_hips(imp: &BvhImport) -> Vec<nalgebra::Vector3<f64>> {
    let model = imp.model.compile().unwrap();
    let mut kin = sinew::model::Data::new(&model);
    let (r, l) = (model.body_id("femur_r").unwrap(), model.body_id("femur_l").unwrap());
    imp.q
        .iter()
        .map(|q| {
            sinew::model::forward_kinematics(&model, &mut kin, q);
            (kin.world_from_body[r.index()].translation.vector + kin.world_from_body[l.index()].translation.vector)
                / 2.0
        })
        .collect()
}

fn path_length(p: &[nalgebra::Vector3<f64>]) -> f64 {
    p.windows(2).map(|w| ((w[1].x - w[0].x).powi(2) + (w[1].z - w[0].z).powi(2)).sqrt()).sum()
}

#[test]
fn foreign_clips_fit_their_own_forward_kinematics() {
    for (file, convention) in [
        ("mocap/rigs/bandai_dataset-2_walk-turn-left_normal_001.bvh", "Bandai Namco"),
        ("mocap/rigs/bandai_dataset-2_run_normal_002.bvh", "Bandai Namco"),
        ("mocap/rigs/bvhmatlab_milad.bvh", "MotionBuilder/HumanIK"),
        ("mocap/jump_cmu_01_01.bvh", "CMU"),
    ] {
        let Some(path) = shared(file, "foreign clips") else { return };
        let bvh = sinew::io::bvh::read_bvh(&path).unwrap();
        let start = std::time::Instant::now();
        let imp = import(&bvh);
        let seconds = start.elapsed().as_secs_f64();
        assert!(imp.report.rig.starts_with(convention), "{file}: {}", imp.report.rig);
        let clip = clip_mid_hips(&bvh, &imp);
        let fitted = model_mid_hips(&imp);
        let mean_y = |p: &[nalgebra::Vector3<f64>]| p.iter().map(|v| v.y).sum::<f64>() / p.len() as f64;
        let (h_clip, h_fit) = (mean_y(&clip), mean_y(&fitted));
        let (l_clip, l_fit) = (path_length(&clip), path_length(&fitted));
        let duration = (bvh.frames.len() - imp.report.decisions.first_frame - 1) as f64 * bvh.frame_time;
        let fit_duration = *imp.time.last().unwrap();
        println!(
            "{file}: {}; hip height {h_fit:.4} m (clip {h_clip:.4}), path {l_fit:.3} m (clip {l_clip:.3}), {fit_duration:.3} s (clip {duration:.3}), RMS {:.4} m, {:.0} ms",
            imp.report.decisions.summary(),
            imp.report.rms_joint_error,
            seconds * 1e3
        );
        assert!((h_fit / h_clip - 1.0).abs() < 0.03, "{file}: hip height {h_fit} vs {h_clip}");
        assert!((l_fit / l_clip - 1.0).abs() < 0.03, "{file}: path {l_fit} vs {l_clip}");
        assert!((fit_duration - duration).abs() < 1e-9, "{file}: {fit_duration} vs {duration}");
        let failed: Vec<String> = imp.failed_checks().map(|c| c.warning()).collect();
        assert!(failed.iter().all(|w| w.contains("no_jumps")), "{file}: {failed:?}");
    }
}

#[test]
fn wrong_units_axes_and_feet_are_caught_by_a_check() {
    let Some(path) = shared("mocap/rigs/bandai_dataset-2_walk-turn-left_normal_001.bvh", "wrong inputs") else {
        return;
    };
    let bandai = sinew::io::bvh::read_bvh(&path).unwrap();
    let given = |o: sinew::input::detect::Overrides| BvhImportOptions { overrides: o, rig: None, window: None };
    let failed = |bvh: &Bvh, o: sinew::input::detect::Overrides| -> Vec<(String, String)> {
        let imp = import_bvh(bvh, &sinew::gait2392(), &given(o)).unwrap();
        imp.failed_checks().map(|c| (c.name.clone(), c.warning())).collect()
    };
    // Centimetres read as metres.
    let f = failed(&bandai, sinew::input::detect::Overrides { unit_scale: Some(1.0), ..Default::default() });
    println!("cm as m: {f:?}");
    assert!(f.iter().any(|(n, w)| n == "standing_height" && w.contains("--unit-scale")), "{f:?}");
    let Some(walk) = cmu_walk() else { return };
    // A Y-up file read as Z-up.
    let f = failed(
        &walk,
        sinew::input::detect::Overrides {
            up: Some([0.0, 0.0, 1.0]),
            forward: Some([1.0, 0.0, 0.0]),
            ..Default::default()
        },
    );
    println!("Y-up as Z-up: {f:?}");
    assert!(f.iter().any(|(n, _)| n == "feet_reach_ground" || n == "pelvis_above_feet"), "{f:?}");
    // Facing reversed: the feet come out upside down.
    let f = failed(&walk, sinew::input::detect::Overrides { forward: Some([0.0, 0.0, -1.0]), ..Default::default() });
    println!("forward reversed: {f:?}");
    assert!(f.iter().any(|(n, _)| n == "soles_down_in_stance"), "{f:?}");
    // Right input: no check fails.
    assert!(import(&walk).failed_checks().next().is_none());
}

#[test]
fn an_edit_goes_back_onto_a_bandai_clip_at_its_hip_height() {
    let Some(path) = shared("mocap/rigs/bandai_dataset-2_walk-turn-left_normal_001.bvh", "Bandai round trip") else {
        return;
    };
    let bvh = sinew::io::bvh::read_bvh(&path).unwrap();
    let imp = import(&bvh);
    let model = imp.model.compile().unwrap();
    // Bend both knees 10° more: the hips must stay where the clip has them.
    let knees =
        [model.coordinate_id("knee_angle_r").unwrap().index(), model.coordinate_id("knee_angle_l").unwrap().index()];
    let edited: Vec<Vec<f64>> = imp
        .q
        .iter()
        .map(|q| {
            let mut e = q.clone();
            for &k in &knees {
                e[k] -= 10f64.to_radians();
            }
            e
        })
        .collect();
    let out = sinew::input::bvh::transfer_edit(&bvh, &imp, &model, &edited).unwrap();
    let hips = imp.rig.hips.index;
    let unit = imp.report.decisions.unit_scale;
    let (mut worst, mut a, mut b): (f64, Vec<BvhPose>, Vec<BvhPose>) = (0.0, Vec::new(), Vec::new());
    for f in 0..bvh.frames.len() {
        bvh.joint_transforms(f, &mut a);
        out.joint_transforms(f, &mut b);
        worst = worst.max((a[hips].origin[1] - b[hips].origin[1]).abs() * unit);
    }
    println!("Bandai clip with an edit written back: hips within {worst:.4} m of the clip's height");
    assert!(worst < 0.03, "{worst}");
    // Re-imported, the written clip carries the edit (knees within 2°).
    let back = import(&out);
    let dk = back.q.iter().zip(&edited).map(|(x, y)| (x[knees[0]] - y[knees[0]]).abs()).fold(0.0, f64::max);
    println!("re-imported: right knee within {:.2}° of the edit", dk.to_degrees());
    assert!(dk.to_degrees() < 2.0, "{dk}");
}

/// Issue 14: a window of a BVH clip fits only the window's frames, with the motion it has in
/// the whole clip's fit.
#[test]
fn issue_14_a_bvh_window_fits_only_its_frames() {
    let Some(path) = shared("mocap/jump_cmu_01_01.bvh", "BVH window") else { return };
    let base = sinew::gait2392();
    let whole = sinew::input::open_motion(path.to_str().unwrap(), &base, "gait2392", &Default::default()).unwrap();
    let options = sinew::input::OpenOptions { window: Some((2.0, 3.6)), ..Default::default() };
    let part = sinew::input::open_motion(path.to_str().unwrap(), &base, "gait2392", &options).unwrap();
    let imp = part.bvh.as_ref().unwrap();
    assert!((imp.time.len() as f64 - 1.6 * 120.0).abs() <= 2.0, "{} frames", imp.time.len());
    assert!((part.motion.duration - 1.6).abs() < 0.01, "{}", part.motion.duration);
    // The same motion as the whole clip's fit over the window (a window clear of the frames the
    // `no_jumps` check flags in this capture, where the fit depends on its history).
    let (mut q, mut v, mut a) = (vec![0.0; 23], vec![0.0; 23], vec![0.0; 23]);
    let (mut qw, mut vw, mut aw) = (vec![0.0; 23], vec![0.0; 23], vec![0.0; 23]);
    let mut worst: f64 = 0.0;
    for k in 10..150 {
        let t = k as f64 / 100.0;
        part.motion.eval(t, &mut q, &mut v, &mut a);
        whole.motion.eval(2.0 + t, &mut qw, &mut vw, &mut aw);
        for c in 0..23 {
            worst = worst.max((q[c] - qw[c]).abs());
        }
    }
    println!("BVH window 2–3.6 s against the whole clip's fit: largest coordinate difference {worst:.2e}");
    // Measured 1.1e-2 rad (0.65°, a poorly observed subtalar or lumbar angle whose IK depends
    // a little on the frames before the window).
    assert!(worst < 0.03, "{worst}");
}

/// Issue 14: one glitch frame in a BVH (the root thrown to the origin) is reported with its
/// file line and bridged; the frames after it are fitted as if it were not there.
#[test]
fn issue_14_a_glitch_frame_is_reported_and_does_not_corrupt_later_frames() {
    let Some(path) = shared("mocap/walk_cmu_02_01.bvh", "BVH glitch") else { return };
    let clean = sinew::io::bvh::read_bvh(&path).unwrap();
    let mut glitched = clean.clone();
    let root = glitched.joints[0].first_channel;
    glitched.frames[100][root..root + 3].copy_from_slice(&[0.0, 0.0, 0.0]);
    let a = import(&clean);
    let b = import(&glitched);
    println!("clean: {}\nglitched: {}", a.report.decisions.summary(), b.report.decisions.summary());
    let check = b.report.checks.iter().find(|c| c.name == "clip_glitches").unwrap();
    println!("{}", check.warning());
    assert!(!check.passed && check.frames == vec![100]);
    assert!(check.hint.contains(&format!("line {}", clean.frame_lines[100])), "{}", check.hint);
    assert!(a.report.checks.iter().any(|c| c.name == "clip_glitches" && c.passed));
    // Motion frame 99 is clip frame 100 (CMU's frame 0 is the T-pose): bridged from its
    // neighbours; the later frames unchanged.
    let mut later: f64 = 0.0;
    for k in 105..a.q.len() {
        for c in 0..a.q[k].len() {
            later = later.max((a.q[k][c] - b.q[k][c]).abs());
        }
    }
    let bridged = (0..a.q[99].len()).map(|c| (a.q[99][c] - b.q[99][c]).abs()).fold(0.0, f64::max);
    println!("glitch bridged within {bridged:.2e}; later frames within {later:.2e}");
    // Measured 1.7e-5: the warm starts after the bridged frame differ, and each frame's IK stops
    // at its step tolerance. The bridged frame itself: 1.1e-2 (interpolated, not fitted).
    assert!(later < 1e-4, "{later}");
    assert!(bridged < 0.05, "{bridged}");
}

/// The feet on the floor (issue 13): the joint centres fit the clip's skeleton, but the model's
/// soles need not sit on the clip's floor. The import lowers the motion onto the floor where
/// its feet rest (the 5th percentile of the lowest contact point per frame is at `y = 0`), says
/// so in its decisions, and `floor: Some(0.0)` keeps the clip's floor. CMU 01_01's feet rest
/// 3.7 cm above its floor (measured; 4.1 cm before the soles were calibrated), CMU 02_01's
/// within a centimetre.
#[test]
fn issue_13_the_import_puts_the_feet_on_the_floor() {
    let Some(path) = shared("mocap/jump_cmu_01_01.bvh", "the floor") else { return };
    let bvh = sinew::io::bvh::read_bvh(&path).unwrap();
    let window = Some((1.2, 2.8));
    let base = sinew::gait2392();
    let options = BvhImportOptions { window, ..BvhImportOptions::default() };
    let estimated = sinew::input::bvh::import_bvh(&bvh, &base, &options).unwrap();
    let mut keep = options.clone();
    keep.overrides.floor = Some(0.0);
    let kept = sinew::input::bvh::import_bvh(&bvh, &base, &keep).unwrap();
    let model = estimated.model.compile().unwrap();
    let floor = estimated.report.decisions.floor;
    let rest = |q: &[Vec<f64>]| sinew::input::bvh::estimate_floor(&model, q).unwrap();
    println!(
        "CMU 01_01, 1.2–2.8 s: {}; the feet rest at {:+.4} m after the import, {:+.4} m on the clip's floor",
        estimated.report.decisions.summary(),
        rest(&estimated.q),
        rest(&kept.q)
    );
    assert!((0.03..0.06).contains(&floor), "floor {floor}");
    assert!(rest(&estimated.q).abs() < 1e-12, "{}", rest(&estimated.q));
    assert!((rest(&kept.q) - floor).abs() < 1e-12);
    let summary = estimated.report.decisions.summary();
    assert!(summary.contains(&format!("floor {floor:+.3} m")), "{summary}");
    assert!(kept.report.decisions.given.iter().any(|g| g == "floor"));
    // Only the vertical root translation moves, by the floor.
    let ty = model.coordinate_id("pelvis_ty").unwrap().index();
    for (a, b) in estimated.q.iter().zip(&kept.q) {
        for c in 0..a.len() {
            let d = if c == ty { b[c] - floor } else { b[c] };
            assert!((a[c] - d).abs() < 1e-12, "coordinate {c}: {} vs {}", a[c], d);
        }
    }
    // A non-finite floor is an error naming it.
    keep.overrides.floor = Some(f64::NAN);
    let e = sinew::input::bvh::import_bvh(&bvh, &base, &keep).unwrap_err().to_string();
    assert!(e.contains("floor"), "{e}");
    // The CMU walk (the embedded one's source) already stands on its floor.
    if let Some(walk) = cmu_walk() {
        let w = import(&walk).report.decisions.floor;
        println!("CMU 02_01: floor {w:+.4} m");
        assert!(w.abs() < 0.01, "{w}");
    }
}

/// The median pitch of each calcaneus (toe up positive) over the frames in which that foot
/// stands: its frame origin slower than 0.5 m/s and its heel or first metatarsal head within
/// 4 cm of the floor \[deg\], and the number of those frames (the 30 fps run's flat feet rest
/// 3.0–3.2 cm up: its floor is where its toes push off).
fn stance_pitch(imp: &BvhImport, dt: f64) -> [(f64, usize); 2] {
    let model = imp.model.compile().unwrap();
    let mut kin = sinew::model::Data::new(&model);
    let cps = model.contact_points();
    ["r", "l"].map(|side| {
        let point = |n: &str| cps.iter().find(|c| c.name == format!("{n}_{side}")).unwrap();
        let (heel, met) = (point("heel"), point("met1"));
        let calcn = model.body_id(&format!("calcn_{side}")).unwrap().index();
        let mut previous: Option<nalgebra::Vector3<f64>> = None;
        let mut pitches = Vec::new();
        for q in &imp.q {
            sinew::model::forward_kinematics(&model, &mut kin, q);
            let height = |c: &sinew::model::model::ContactPoint| {
                sinew::model::kinematics::body_point_in_world(&kin, c.body, &c.location).y
            };
            let origin = kin.world_from_body[calcn].translation.vector;
            let slow = previous.is_some_and(|p| (origin - p).norm() / dt < 0.5);
            previous = Some(origin);
            if slow && height(heel).min(height(met)) < 0.04 {
                let x = kin.world_from_body[calcn].rotation * nalgebra::Vector3::x();
                pitches.push(x.y.atan2(x.x.hypot(x.z)).to_degrees());
            }
        }
        pitches.sort_by(f64::total_cmp);
        (pitches.get(pitches.len() / 2).copied().unwrap_or(f64::NAN), pitches.len())
    })
}

/// The feet flat in stance (issue 13): a rig's ankle and toe joints sit at other heights above
/// its sole than gait2392's, so aiming the model's ankle → MTP line along the clip's ankle → toe
/// line stood the Bandai rig's feet 20° toe-down in every stance, the heel 7–8 cm up. The
/// import finds each foot's flat stance in the clip (the ankle low and still, the foot's pitch
/// steady) and aims the points of the model's flat foot that sit where the clip's toe joint and
/// tip sit on its flat foot; it records the pitch difference per side, and
/// `sole_pitch: Some([0.0, 0.0])` keeps the clip's lines.
/// The Bandai run (30 fps: few still frames) is measured beside the walk; the CMU walk (its
/// rig within a few degrees already) must stay flat.
#[test]
fn issue_13_the_import_stands_the_feet_flat() {
    let clips = [
        ("mocap/rigs/bandai_dataset-2_walk-turn-left_normal_001.bvh", true),
        ("mocap/rigs/bandai_dataset-2_run_normal_002.bvh", true),
        ("mocap/walk_cmu_02_01.bvh", false),
    ];
    let base = sinew::gait2392();
    for (file, foreign) in clips {
        let Some(path) = shared(file, "the soles") else { return };
        let bvh = sinew::io::bvh::read_bvh(&path).unwrap();
        let options = if foreign { BvhImportOptions::default() } else { BvhImportOptions::cmu() };
        let calibrated = import_bvh(&bvh, &base, &options).unwrap();
        let mut keep = options.clone();
        keep.overrides.sole_pitch = Some([0.0, 0.0]);
        let kept = import_bvh(&bvh, &base, &keep).unwrap();
        let (after, before) = (stance_pitch(&calibrated, bvh.frame_time), stance_pitch(&kept, bvh.frame_time));
        let d = &calibrated.report.decisions;
        println!(
            "{file}: {}\n  stance pitch (frames) with the calibration R {:+.1}° ({}) L {:+.1}° ({}); without R {:+.1}° ({}) L {:+.1}° ({}); joint RMS {:.1} → {:.1} mm",
            d.summary(),
            after[0].0,
            after[0].1,
            after[1].0,
            after[1].1,
            before[0].0,
            before[0].1,
            before[1].0,
            before[1].1,
            1e3 * kept.report.rms_joint_error,
            1e3 * calibrated.report.rms_joint_error,
        );
        assert!(d.summary().contains("soles"), "{}", d.summary());
        assert_eq!(kept.report.decisions.sole_pitch, [0.0, 0.0]);
        assert!(kept.report.decisions.given.iter().any(|g| g == "sole_pitch"));
        for side in 0..2 {
            let (pitch, frames) = after[side];
            assert!(frames >= 3, "{file} side {side}: {frames} stance frames");
            assert!(pitch.abs() < 3.0, "{file} side {side}: stance pitch {pitch:+.1}°");
            if foreign {
                // Without it the foot stands toe-down.
                let (pitch, frames) = before[side];
                assert!(
                    frames >= 3 && pitch < -15.0,
                    "{file} side {side}: {pitch:+.1}° ({frames}) without the calibration"
                );
                assert!(d.sole_pitch[side].to_degrees() > 15.0, "{:?}", d.sole_pitch);
            }
        }
        // The fit does not get worse for it.
        assert!(calibrated.report.rms_joint_error < kept.report.rms_joint_error + 1e-3);
        assert!(calibrated.report.checks.iter().any(|c| c.name == "soles_calibrated" && c.passed));
        if !foreign {
            // Played ten times as fast, no foot stands still: nothing is calibrated, and the
            // check says so with the flag that gives the pitch.
            let mut fast = bvh.clone();
            fast.frame_time /= 10.0;
            let f = import_bvh(&fast, &base, &options).unwrap();
            let check = f.report.checks.iter().find(|c| c.name == "soles_calibrated").unwrap();
            println!("ten times as fast: {}", check.warning());
            assert!(!check.passed && check.figure == 0.0, "{check:?}");
            assert!(check.hint.contains("--sole-pitch") && check.hint.contains("right foot"), "{}", check.hint);
            assert_eq!(f.report.decisions.sole_pitch, [0.0, 0.0]);
            // A sole pitch that is not an angle is an error naming it.
            keep.overrides.sole_pitch = Some([f64::NAN, 0.0]);
            let e = import_bvh(&bvh, &base, &keep).unwrap_err().to_string();
            assert!(e.contains("sole pitch"), "{e}");
        }
    }
}
