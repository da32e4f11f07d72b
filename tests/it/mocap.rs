//! The CMU clips mapped onto gait2392 by inverse kinematics.

use sinew::input::bvh::{BvhImportOptions, import_bvh};

use crate::common::shared;

fn import(file: &str) -> Option<sinew::input::bvh::BvhImport> {
    let path = shared(&format!("mocap/{file}"), "BVH import")?;
    let bvh = sinew::io::bvh::read_bvh(&path).unwrap();
    Some(import_bvh(&bvh, &sinew::gait2392(), &BvhImportOptions::cmu()).unwrap())
}

#[test]
fn the_cmu_walk_maps_onto_gait2392_within_2_cm() {
    let Some(imp) = import("walk_cmu_02_01.bvh") else { return };
    let r = &imp.report;
    println!(
        "walk: {} frames, RMS joint-centre error {:.4} m, max {:.4} m",
        r.frames, r.rms_joint_error, r.max_joint_error
    );
    println!("per joint: {:?}", r.per_joint_rms);
    println!("scale factors: {:?}", r.scale_factors);
    assert_eq!(r.frames, 343);
    assert!(r.rms_joint_error < 0.02, "{}", r.rms_joint_error);
    assert_eq!(r.decisions.planar, None, "gait2392 follows the clip in 3-D");
    // The walk goes forward (+X in Sinew's ground) about 3.4 m.
    let model = imp.model.compile().unwrap();
    let tx = model.coordinate_id("pelvis_tx").unwrap().index();
    let travel = imp.q[imp.q.len() - 1][tx] - imp.q[0][tx];
    println!("pelvis travel {travel:.3} m");
    assert!((3.0..3.7).contains(&travel), "{travel}");
}

#[test]
fn the_cmu_kicks_map_onto_gait2392() {
    for file in ["kick_front_cmu_135_04.bvh", "kick_side_cmu_135_11.bvh"] {
        let Some(imp) = import(file) else { return };
        let r = &imp.report;
        println!(
            "{file}: {} frames, RMS joint-centre error {:.4} m, max {:.4} m",
            r.frames, r.rms_joint_error, r.max_joint_error
        );
        assert!(r.rms_joint_error < 0.03, "{file}: {}", r.rms_joint_error);
    }
}

/// A planar model (gait10dof18musc: its pelvis tilts and moves forward and up, no more) gets
/// the clip turned about up so that it travels along +X, and moved sideways onto the model's
/// plane: before, the walk's hips sat 0.57 m beside the plane and the fit was 0.567 m RMS off
/// (and `sinew transform` then failed on the missing `pelvis_list`).
#[test]
fn a_planar_model_walks_the_cmu_walk_in_its_plane() {
    use sinew::spacetime::{Control, Status};
    use sinew::transform::{Conditions, TransformOptions, transform};
    let Some(path) = shared("mocap/walk_cmu_02_01.bvh", "planar BVH import") else { return };
    let Some(osim) = shared("opensim/models/gait10dof18musc.osim", "planar BVH import") else { return };
    let bvh = sinew::io::bvh::read_bvh(&path).unwrap();
    let spec = sinew::io::read_osim(&osim).unwrap().spec;
    let imp = import_bvh(&bvh, &spec, &BvhImportOptions::cmu()).unwrap();
    let r = &imp.report;
    let [turn, offset] = r.decisions.planar.expect("a planar model's clip is turned into its plane");
    println!(
        "planar: turn {:.2} deg, sideways {offset:.3} m; RMS joint-centre error {:.4} m, max {:.4} m; {}",
        turn.to_degrees(),
        r.rms_joint_error,
        r.max_joint_error,
        r.decisions.summary()
    );
    // The clip walks along its +Z (Sinew's +X) already; its hips are 0.57 m to the side.
    assert!(turn.abs() < 0.05 && (0.4..0.8).contains(&offset.abs()), "turn {turn}, offset {offset}");
    assert!(r.decisions.summary().contains("planar model"), "the summary says so");
    let plane = |r: &sinew::input::bvh::ImportReport| r.checks.iter().find(|c| c.name == "stays_in_plane").cloned();
    let check = plane(r).expect("a planar import checks the plane");
    println!("{}: {:.3} m", check.name, check.figure);
    assert!(check.passed && check.figure < 0.05, "a straight walk sways a few centimetres: {}", check.figure);
    // What is left is what a sagittal model cannot follow: step width, pelvic list and rotation.
    assert!(r.rms_joint_error < 0.08, "{}", r.rms_joint_error);
    let model = imp.model.compile().unwrap();
    let col = |n: &str| model.coordinate_id(n).unwrap().index();
    let (tx, hip) = (col("pelvis_tx"), col("hip_flexion_r"));
    let travel = imp.q[imp.q.len() - 1][tx] - imp.q[0][tx];
    let hips: Vec<f64> = imp.q.iter().map(|q| q[hip].to_degrees()).collect();
    let hip_range =
        hips.iter().copied().fold(f64::NEG_INFINITY, f64::max) - hips.iter().copied().fold(f64::INFINITY, f64::min);
    println!("pelvis travel {travel:.3} m, right hip flexion range {hip_range:.1} deg");
    assert!((3.0..3.7).contains(&travel), "{travel}");
    assert!(hip_range > 30.0, "{hip_range}");
    // And it transforms (the signature's pelvic list is zero on a model without one).
    let opened =
        sinew::input::open_motion(path.to_str().unwrap(), &spec, "gait10dof18musc", &Default::default()).unwrap();
    let window = sinew::input::crop(&opened.motion, 0.2, 1.4).unwrap();
    let options = TransformOptions { sample_rate: 60.0, ..TransformOptions::default() };
    let t = transform(&opened.spec, &window, &Conditions::default(), &options, &mut |_| Control::Continue).unwrap();
    let pass = &t.report.passes[0];
    println!(
        "{}: {:?} in {} iterations, residual RMS {:.3}",
        pass.name, pass.status, pass.iterations, pass.residual.rms
    );
    assert_eq!(pass.status, Status::Converged, "{}", pass.reason);
    assert!(pass.residual.rms <= 2.0, "{}", pass.residual.rms);
    assert_eq!(pass.signature.pelvis_list_range, 0.0);
    // A turning walk cannot be walked in a plane: the import says so (a foreign rig, held out).
    let Some(turning) = shared("mocap/rigs/bandai_dataset-2_walk-turn-left_normal_001.bvh", "planar BVH import") else {
        return;
    };
    let bvh = sinew::io::bvh::read_bvh(&turning).unwrap();
    let imp = import_bvh(&bvh, &spec, &BvhImportOptions::default()).unwrap();
    let check = plane(&imp.report).expect("a planar import checks the plane");
    println!("turning walk: {}", check.warning());
    assert!(!check.passed && check.figure > 0.2, "{}", check.figure);
    assert!(imp.failed_checks().any(|c| c.name == "stays_in_plane"));
}

/// The embedded walk as model states at 120 Hz (from its spline).
fn embedded_walk() -> (sinew::model::Model, sinew::states::MotionStates) {
    let file = sinew::input::motion_file::embedded("walk").expect("embedded walk");
    let model = file.scaled_model(&sinew::gait2392()).unwrap().compile().unwrap();
    let motion = file.motion_for(&model, std::path::Path::new("walk")).unwrap();
    let nc = model.nq();
    let mut st = sinew::states::MotionStates { time: Vec::new(), q: Vec::new(), v: Vec::new(), a: Vec::new() };
    let n = (motion.duration * 120.0).round() as usize;
    for k in 0..=n {
        let t = motion.duration * k as f64 / n as f64;
        let (mut q, mut v, mut a) = (vec![0.0; nc], vec![0.0; nc], vec![0.0; nc]);
        motion.eval(t, &mut q, &mut v, &mut a);
        st.time.push(t);
        st.q.push(q);
        st.v.push(v);
        st.a.push(a);
    }
    (model, st)
}

#[test]
fn the_embedded_walk_loads_without_shared_data_and_has_alternating_stance_phases() {
    let file = sinew::input::motion_file::embedded("walk").unwrap();
    assert!(file.credits.contains("mocap.cs.cmu.edu"));
    for name in ["kick_front", "kick_side"] {
        assert!(sinew::input::motion_file::embedded(name).is_some());
    }
    let (model, st) = embedded_walk();
    let phases = sinew::states::contact_phases(&model, &st, &Default::default());
    // A foot is in stance when any of its points touches.
    let foot = |side: &str| -> Vec<bool> {
        let idx: Vec<usize> =
            model.contact_points().iter().enumerate().filter(|(_, p)| p.name.ends_with(side)).map(|(k, _)| k).collect();
        phases.iter().map(|f| idx.iter().any(|&k| f[k])).collect()
    };
    let (right, left) = (foot("_r"), foot("_l"));
    let count_stances = |s: &[bool]| s.windows(2).filter(|w| !w[0] && w[1]).count() + usize::from(s[0]);
    let duty = |s: &[bool]| s.iter().filter(|x| **x).count() as f64 / s.len() as f64;
    println!(
        "stance phases: right {} (duty {:.2}), left {} (duty {:.2})",
        count_stances(&right),
        duty(&right),
        count_stances(&left),
        duty(&left)
    );
    // About 2.5 gait cycles: two or three stances per foot, each foot down 50–75 % of the time.
    for s in [&right, &left] {
        assert!((2..=4).contains(&count_stances(s)), "{}", count_stances(s));
        assert!((0.45..0.8).contains(&duty(s)), "{}", duty(s));
    }
    // Walking: at every frame at least one foot is down.
    let airborne = right.iter().zip(&left).filter(|(r, l)| !**r && !**l).count();
    assert!(airborne < right.len() / 20, "{airborne} frames with no foot down");
}

#[test]
fn export_writes_an_opensim_motion_in_degrees() {
    let dir = std::env::temp_dir().join(format!("sinew-export-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (model, st) = embedded_walk();
    let storage = sinew::input::motion_file::mot_storage(&model, "walk", &st.time, &st.q);
    let path = dir.join("walk.mot");
    sinew::io::write_storage(&storage, &path).unwrap();
    let back = sinew::io::read_storage(&path).unwrap();
    assert!(back.in_degrees());
    let knee = back.column("knee_angle_r").unwrap();
    let k = model.coordinate_id("knee_angle_r").unwrap().index();
    let worst = knee.iter().zip(&st.q).map(|(d, q)| (d - q[k].to_degrees()).abs()).fold(0.0, f64::max);
    println!("written knee angle vs the states: {worst:.2e}° over {} frames", knee.len());
    // Measured bit for bit (the .mot keeps every digit); ~10 roundings of 70°.
    assert!(worst < 1e-13, "{worst:e}");
    // Knee flexion during the walk reaches 50–75° (negative in gait2392's convention).
    let min = knee.iter().fold(f64::INFINITY, |a, &b| a.min(b));
    println!("right knee flexion peak {min:.1}°");
    assert!((-80.0..-45.0).contains(&min), "{min}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn an_edit_carries_back_to_the_bvh_rig() {
    let Some(path) = shared("mocap/walk_cmu_02_01.bvh", "BVH edit transfer") else { return };
    let bvh = sinew::io::bvh::read_bvh(&path).unwrap();
    let options = BvhImportOptions::cmu();
    let imp = import_bvh(&bvh, &sinew::gait2392(), &options).unwrap();
    let model = imp.model.compile().unwrap();
    // No edit: the clip comes back unchanged.
    let same = sinew::input::bvh::transfer_edit(&bvh, &imp, &model, &imp.q).unwrap();
    let worst =
        bvh.frames.iter().flatten().zip(same.frames.iter().flatten()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    println!("identity edit: largest channel change {worst:.2e}");
    // Measured 5.3e-14 (two roundings of the largest channels, ~100); ~20× that.
    assert!(worst < 1e-12, "{worst}");
    // Bend the right knee 15° more and lift the pelvis 5 cm.
    let knee = model.coordinate_id("knee_angle_r").unwrap().index();
    let ty = model.coordinate_id("pelvis_ty").unwrap().index();
    let edited: Vec<Vec<f64>> = imp
        .q
        .iter()
        .map(|q| {
            let mut e = q.clone();
            e[knee] -= 15f64.to_radians();
            e[ty] += 0.05;
            e
        })
        .collect();
    let out = sinew::input::bvh::transfer_edit(&bvh, &imp, &model, &edited).unwrap();
    // The re-imported edited clip reproduces the edit (read with the original's floor: a floor
    // estimated anew would put the lifted feet back on it).
    let mut same_floor = options.clone();
    same_floor.overrides.floor = Some(imp.report.decisions.floor);
    let back = import_bvh(&out, &sinew::gait2392(), &same_floor).unwrap();
    let mut dk: f64 = 0.0;
    let mut dy: f64 = 0.0;
    for (a, b) in back.q.iter().zip(&edited) {
        dk = dk.max((a[knee] - b[knee]).abs());
        dy = dy.max((a[ty] - b[ty]).abs());
    }
    println!("edited clip re-imported: knee within {:.2}°, pelvis height within {:.4} m", dk.to_degrees(), dy);
    assert!(dk.to_degrees() < 1.0 && dy < 0.005, "{dk} {dy}");
}

#[test]
fn the_glb_export_reproduces_forward_kinematics() {
    let (model, st) = embedded_walk();
    let bytes = sinew::io::glb::glb_bytes(&model, "walk", &st.time, &st.q);
    let g = gltf::Gltf::from_slice(&bytes).expect("a valid glTF");
    let blob = g.blob.as_deref().expect("a BIN chunk");
    let doc = &g.document;
    assert_eq!(doc.nodes().count(), model.nbodies() - 1);
    assert_eq!(doc.meshes().count(), model.nbodies() - 1);
    let anim = doc.animations().next().expect("an animation");
    // Keyframe k of every node: local translation and rotation.
    let k = 150;
    let n_nodes = doc.nodes().count();
    let mut local_t = vec![[0.0f32; 3]; n_nodes];
    let mut local_r = vec![[0.0f32, 0.0, 0.0, 1.0]; n_nodes];
    for ch in anim.channels() {
        let reader = ch.reader(|_| Some(blob));
        let times: Vec<f32> = reader.read_inputs().unwrap().collect();
        assert_eq!(times.len(), st.time.len());
        let node = ch.target().node().index();
        match reader.read_outputs().unwrap() {
            gltf::animation::util::ReadOutputs::Translations(mut it) => local_t[node] = it.nth(k).unwrap(),
            gltf::animation::util::ReadOutputs::Rotations(r) => local_r[node] = r.into_f32().nth(k).unwrap(),
            _ => panic!("unexpected channel"),
        }
    }
    // Compose the hierarchy and compare with Sinew's forward kinematics at that frame.
    let mut parent = vec![None; n_nodes];
    for n in doc.nodes() {
        for c in n.children() {
            parent[c.index()] = Some(n.index());
        }
    }
    let iso = |i: usize| {
        let [x, y, z, w] = local_r[i].map(f64::from);
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(f64::from(local_t[i][0]), f64::from(local_t[i][1]), f64::from(local_t[i][2])),
            nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z)),
        )
    };
    let mut kin = sinew::model::Data::new(&model);
    sinew::model::forward_kinematics(&model, &mut kin, &st.q[k]);
    let mut worst: f64 = 0.0;
    for n in doc.nodes() {
        let mut world = iso(n.index());
        let mut p = parent[n.index()];
        while let Some(i) = p {
            world = iso(i) * world;
            p = parent[i];
        }
        let b = model.body_id(n.name().unwrap()).unwrap();
        let fk = &kin.world_from_body[b.index()];
        worst = worst.max((world.translation.vector - fk.translation.vector).norm());
    }
    println!("glb: {} bytes; node origins vs forward kinematics: {worst:.2e} m", bytes.len());
    // Measured 2.3e-8 m (the glTF's f32 values: half a rounding at 1 m is 6e-8 m); ~20× that.
    assert!(worst < 5e-7, "{worst}");
}

#[test]
fn a_skeleton_without_legs_is_a_clear_error() {
    // A BVH with a spine and arms only.
    let text = "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n JOINT Spine1\n {\n  OFFSET 0 5 0\n  CHANNELS 3 Zrotation Yrotation Xrotation\n  End Site\n  {\n   OFFSET 0 3 0\n  }\n }\n}\nMOTION\nFrames: 3\nFrame Time: 0.0083333\n0 17 0 0 0 0 0 0 0\n0 17 0 0 0 0 0 0 0\n0 17 1 0 0 0 0 0 0\n";
    let bvh = sinew::io::bvh::parse_bvh(text, std::path::Path::new("torso_only.bvh")).unwrap();
    match import_bvh(&bvh, &sinew::gait2392(), &BvhImportOptions::cmu()) {
        Err(e @ sinew::input::bvh::MocapError::Rig(_)) => {
            // The message lists the clip's joints and names the missing roles.
            let msg = e.to_string();
            assert!(msg.contains("Spine1") && msg.contains("right_hip"), "{msg}");
        }
        other => panic!("{:?}", other.map(|i| i.report)),
    }
}

/// Issue 16: a model with arms (Hamner 2010) gets the clip's arms. The elbows and wrists are
/// fitted in a second stage with the rest of the body held, so the legs and trunk are those of
/// the arm-less fit (same RMS joint-centre error), and the arms swing against the legs as in
/// any walk: the right arm forward with the left leg.
#[test]
fn issue_16_the_cmu_walk_moves_hamner_s_arms_against_the_legs() {
    let Some(path) = shared("mocap/walk_cmu_02_01.bvh", "BVH arms") else { return };
    let Some(osim) = shared("opensim/models/FullBodyModel_Hamner2010_v2_0.osim", "BVH arms") else { return };
    let bvh = sinew::io::bvh::read_bvh(&path).unwrap();
    let hamner = sinew::io::read_osim(&osim).unwrap().spec;
    let imp = import_bvh(&bvh, &hamner, &BvhImportOptions::cmu()).unwrap();
    let model = imp.model.compile().unwrap();
    let col = |n: &str| {
        let c = model.coordinate_id(n).unwrap().index();
        imp.q.iter().map(|q| q[c].to_degrees()).collect::<Vec<f64>>()
    };
    let range = |v: &[f64]| {
        v.iter().copied().fold(f64::NEG_INFINITY, f64::max) - v.iter().copied().fold(f64::INFINITY, f64::min)
    };
    let corr = |a: &[f64], b: &[f64]| {
        let n = a.len() as f64;
        let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
        let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
        cov / (a.iter().map(|x| (x - ma).powi(2)).sum::<f64>() * b.iter().map(|y| (y - mb).powi(2)).sum::<f64>()).sqrt()
    };
    let (arm_r, arm_l, hip_r, elbow_r) =
        (col("arm_flex_r"), col("arm_flex_l"), col("hip_flexion_r"), col("elbow_flex_r"));
    let (c_same, c_arms) = (corr(&arm_r, &hip_r), corr(&arm_r, &arm_l));
    println!(
        "arm flexion range R {:.1} L {:.1} deg, elbow R {:.1} deg; corr(arm_r, hip_r) {c_same:.2}, corr(arm_r, arm_l) {c_arms:.2}; RMS {:.4} m",
        range(&arm_r),
        range(&arm_l),
        range(&elbow_r),
        imp.report.rms_joint_error
    );
    assert!(range(&arm_r) > 10.0 && range(&arm_l) > 10.0, "the arms do not swing");
    assert!(range(&elbow_r) > 10.0, "the elbow does not move");
    assert!(c_same < -0.5 && c_arms < -0.5, "the arms do not swing against the legs");
    // The legs' fit is the arm-less one's (gait2392 on this clip: 0.0035 m).
    assert!(imp.report.rms_joint_error < 0.005, "{}", imp.report.rms_joint_error);
}

/// Issue 16: two points per arm leave the humerus's twist and the forearm's rotation
/// undetermined when the elbow is nearly straight; the arms' fit keeps them continuous (the
/// CMU front kick on Hamner flipped them at up to 10,700°/s before), under the 60 rad/s the
/// import's jump check allows.
#[test]
fn issue_16_hamner_s_arm_twists_do_not_flip_in_the_kick() {
    let Some(path) = shared("mocap/kick_front_cmu_135_04.bvh", "BVH arms") else { return };
    let Some(osim) = shared("opensim/models/FullBodyModel_Hamner2010_v2_0.osim", "BVH arms") else { return };
    let bvh = sinew::io::bvh::read_bvh(&path).unwrap();
    let imp = import_bvh(&bvh, &sinew::io::read_osim(&osim).unwrap().spec, &BvhImportOptions::cmu()).unwrap();
    let model = imp.model.compile().unwrap();
    let dt = imp.time[1] - imp.time[0];
    let mut worst = (0.0_f64, String::new());
    for name in ["arm_flex", "arm_add", "arm_rot", "elbow_flex", "pro_sup"]
        .iter()
        .flat_map(|a| [format!("{a}_r"), format!("{a}_l")])
    {
        let c = model.coordinate_id(&name).unwrap().index();
        let fastest = imp.q.windows(2).map(|w| (w[1][c] - w[0][c]).abs() / dt).fold(0.0, f64::max);
        if fastest > worst.0 {
            worst = (fastest, name);
        }
    }
    println!("fastest arm coordinate: {} at {:.1} rad/s", worst.1, worst.0);
    assert!(worst.0 < 60.0, "{} jumps at {:.0} rad/s", worst.1, worst.0);
}

/// The gait diagram's stance (`sinew::transform::stance_spans`) on the embedded walk: stances
/// alternate with double support between them, as the contact phases above, and their time
/// adds up to the signature's stance fraction.
#[test]
fn stance_spans_of_the_embedded_walk_alternate_and_match_the_signature() {
    let base = sinew::gait2392();
    let opened = sinew::input::open_motion("walk", &base, "gait2392", &Default::default()).unwrap();
    let model = opened.spec.compile().unwrap();
    let options = sinew::spacetime::SpacetimeOptions::new(&model);
    let spans = sinew::transform::stance_spans(&model, &opened.motion, &options.thresholds, options.sample_rate);
    let sig = sinew::transform::signature(&model, &opened.motion, &options).unwrap();
    println!("stance spans: {spans:?}");
    for f in 0..2 {
        assert!((2..=4).contains(&spans[f].len()), "foot {f}: {:?}", spans[f]);
        // Ordered, and apart by more than a flicker at the height threshold.
        assert!(spans[f].windows(2).all(|w| w[1].0 - w[0].1 >= 2.5 / options.sample_rate), "{:?}", spans[f]);
        let down: f64 = spans[f].iter().map(|(a, b)| b - a).sum::<f64>() / opened.motion.duration;
        // Spans measure between samples; the signature counts samples (one per 1/60 s more).
        let slack = 2.0 * spans[f].len() as f64 / (options.sample_rate * opened.motion.duration);
        assert!((down - sig.stance_fraction[f]).abs() <= slack, "foot {f}: {down} against {}", sig.stance_fraction[f]);
    }
    // Each right stance overlaps a left one (double support) and vice versa.
    let overlaps = |a: &(f64, f64), b: &(f64, f64)| a.0 < b.1 && b.0 < a.1;
    assert!(spans[0].iter().all(|r| spans[1].iter().any(|l| overlaps(r, l))));
}
