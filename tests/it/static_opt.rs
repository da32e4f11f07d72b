//! The per-frame muscle-force problem on the subject01 walk: with the force plates (against
//! OpenSim's Static Optimization) and without them (the ground reactions the problem chooses
//! against the measured ones — what every BVH clip relies on).

use sinew::frame::FrameOptions;
use sinew::states::{MotionStates, motion_states};
use sinew::static_opt::{SoRun, static_optimization};

use crate::common::shared;

/// Pearson correlation of two equally long series.
pub(crate) fn corr(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

/// RMS difference of two equally long series.
pub(crate) fn rms(a: &[f64], b: &[f64]) -> f64 {
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
}

/// The SO setup's inputs: the adjusted model and the RRA kinematics (degrees despite its
/// header: the setup's known fix), every 10th frame of 0.5 … 2.0 s.
fn subject01_so_inputs(test: &str) -> Option<(sinew::model::Model, MotionStates, sinew::io::ExternalLoads)> {
    let dir = shared("opensim/subject01_walk1", test)?;
    let model = sinew::io::read_osim(&dir.join("subject01_simbody_adjusted.osim")).unwrap().spec.compile().unwrap();
    let path = dir.join("subject01_walk1_RRA_Kinematics_q.sto");
    let mut motion = sinew::io::read_storage(&path).unwrap();
    motion.set_in_degrees(true);
    let states = motion_states(&model, &motion, &path, None, Some(0.5), Some(2.0)).unwrap().every(10);
    let loads = sinew::io::read_external_loads(&dir.join("subject01_walk1_grf.xml")).unwrap();
    Some((model, states, loads))
}

fn worst_joint_reserve(model: &sinew::model::Model, run: &SoRun) -> f64 {
    let joints: Vec<usize> =
        (0..model.nv()).filter(|&c| model.joints()[model.coordinates()[c].joint.index()].parent.index() != 0).collect();
    run.frames.iter().flat_map(|f| joints.iter().map(|&c| f.residuals[c].abs())).fold(0.0, f64::max)
}

#[test]
fn subject01_walk_with_force_plates_is_feasible_for_the_muscles() {
    let Some((model, states, loads)) = subject01_so_inputs("static optimization with force plates") else { return };
    let run = static_optimization(&model, &states, Some(&loads), FrameOptions::new(&model), None).unwrap();
    assert!(run.frames.iter().all(|f| f.optimal));
    let worst = worst_joint_reserve(&model, &run);
    println!("{} frames in {:.1} ms; worst joint reserve torque {worst:.4} N·m", run.frames.len(), run.seconds * 1e3);
    // The muscles make every joint torque (the effort term leaves a few tenths of N·m:
    // measured 0.21 N·m).
    assert!(worst < 0.5, "{worst}");
    // The root residual is the kinematics/force-plate inconsistency; OpenSim's SO with the
    // same inputs reports an RMS pelvis MZ of about 27 N·m (shared/data/opensim/SOURCES.md).
    let tilt = model.coordinate_id("pelvis_tilt").unwrap().index();
    let r: Vec<f64> = run.frames.iter().map(|f| f.residuals[tilt]).collect();
    let rms_tilt = rms(&r, &vec![0.0; r.len()]);
    println!("pelvis_tilt residual RMS {rms_tilt:.2} N·m");
    assert!((20.0..35.0).contains(&rms_tilt), "{rms_tilt}");
}

#[test]
fn subject01_walk_without_force_plates_chooses_ground_reactions_like_the_measured_ones() {
    let Some((model, states, loads)) = subject01_so_inputs("static optimization without force plates") else { return };
    let mut options = FrameOptions::new(&model);
    // Treadmill walking: a planted foot moves backwards with the belt at ~1.1 m/s, and the IK
    // puts the feet 2–4 cm above the plate surface.
    options.thresholds = sinew::dynamics::ContactThresholds { max_height: 0.06, max_speed: 1.6, belt: [0.0; 3] };
    let run = static_optimization(&model, &states, None, options, None).unwrap();
    let mut report = Vec::new();
    for (foot, body) in [(0, "calcn_r"), (1, "calcn_l")] {
        let measured: Vec<_> = states
            .time
            .iter()
            .map(|&t| loads.loads_at(t).unwrap().into_iter().find(|l| l.body == body).unwrap())
            .collect();
        let ours_fy: Vec<f64> = run.frames.iter().map(|f| f.feet[foot].force.y).collect();
        let meas_fy: Vec<f64> = measured.iter().map(|l| l.force[1]).collect();
        // Centre of pressure where the foot carries weight.
        let loaded: Vec<usize> = (0..meas_fy.len()).filter(|&k| meas_fy[k] > 100.0 && ours_fy[k] > 100.0).collect();
        let ours_cop: Vec<f64> = loaded.iter().map(|&k| run.frames[k].feet[foot].cop.x).collect();
        let meas_cop: Vec<f64> = loaded.iter().map(|&k| measured[k].point[0]).collect();
        let (c, r, rc) = (corr(&ours_fy, &meas_fy), rms(&ours_fy, &meas_fy), rms(&ours_cop, &meas_cop));
        println!(
            "{body}: vertical force correlation {c:.3}, RMS difference {r:.1} N; CoP x RMS difference {rc:.3} m over {} loaded frames",
            loaded.len()
        );
        report.push((c, r, rc));
    }
    for (c, r, rc) in report {
        assert!(c > 0.97, "{c}");
        assert!(r < 80.0, "{r}");
        assert!(rc < 0.08, "{rc}");
    }
    // Without plates the root residual is far smaller: the ground supplies what the motion needs
    // (measured: largest 12.0 against 62.9 with the plates, RMS 1.9 against 12.1).
    let plates = static_optimization(&model, &states, Some(&loads), FrameOptions::new(&model), None).unwrap();
    let root = |run: &SoRun| -> (f64, f64) {
        let all: Vec<f64> = run.frames.iter().flat_map(|f| f.residuals[..6].iter().copied()).collect();
        (all.iter().fold(0.0_f64, |m, r| m.max(r.abs())), rms(&all, &vec![0.0; all.len()]))
    };
    let ((worst_root, rms_root), (worst_plates, rms_plates)) = (root(&run), root(&plates));
    println!(
        "root residual [N or N·m]: without plates largest {worst_root:.2}, RMS {rms_root:.2}; with the plates largest {worst_plates:.2}, RMS {rms_plates:.2}"
    );
    assert!(worst_root < 0.25 * worst_plates, "largest root residual {worst_root} vs {worst_plates} with the plates");
    assert!(rms_root < 0.25 * rms_plates, "RMS root residual {rms_root} vs {rms_plates} with the plates");
}

/// OpenSim's SO kinematics (its exact q, q̇, q̈ per frame) from the committed fixture.
fn fixture_states(model: &sinew::model::Model) -> MotionStates {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/golden_so_kinematics.csv");
    let t = sinew::io::table::read_csv(&path).unwrap();
    sinew::states::states_from_long_table(model, &t, "frame", "time").unwrap()
}

#[test]
fn subject01_walk_activations_agree_with_opensim_static_optimization() {
    // Same model, kinematics and ground reactions as OpenSim 4.6's SO (fixture). The
    // formulations differ — OpenSim minimizes Σ aᵢ² with aᵢ = fᵢ / (F0ᵢ f_L f_V) and weak pelvis
    // residual actuators; Sinew minimizes reserve torques plus ε Σ (fᵢ/F0ᵢ)² — so we compare
    // patterns: per-muscle correlation over time, and which muscles are on in stance and swing.
    let Some(dir) = shared("opensim/subject01_walk1", "activations vs OpenSim SO") else { return };
    let model = sinew::io::read_osim(&dir.join("subject01_simbody_adjusted.osim")).unwrap().spec.compile().unwrap();
    let loads = sinew::io::read_external_loads(&dir.join("subject01_walk1_grf.xml")).unwrap();
    let states = fixture_states(&model);
    let run = static_optimization(&model, &states, Some(&loads), FrameOptions::new(&model), None).unwrap();
    let theirs = sinew::io::read_storage(&crate::common::golden("golden_so_activations.sto")).unwrap();
    assert_eq!(theirs.nrows(), run.frames.len());
    let mut correlations = Vec::new();
    let (mut pooled_a, mut pooled_b) = (Vec::new(), Vec::new());
    let (mut agree, mut total) = (0usize, 0usize);
    for (m, muscle) in model.muscles().iter().enumerate() {
        let b = theirs.column(&muscle.name).unwrap();
        let a: Vec<f64> = run.frames.iter().map(|f| f.activations[m]).collect();
        pooled_a.extend_from_slice(&a);
        pooled_b.extend_from_slice(b);
        // On/off agreement per frame (on: activation above 0.05).
        for (x, y) in a.iter().zip(b) {
            total += 1;
            if (*x > 0.05) == (*y > 0.05) {
                agree += 1;
            }
        }
        if b.iter().fold(0.0_f64, |s, v| s.max(*v)) > 0.1 {
            correlations.push((corr(&a, b), muscle.name.clone()));
        }
    }
    correlations.sort_by(|x, y| x.0.total_cmp(&y.0));
    let median = correlations[correlations.len() / 2].0;
    let above = correlations.iter().filter(|c| c.0 > 0.5).count();
    let pooled = corr(&pooled_a, &pooled_b);
    let agreement = agree as f64 / total as f64;
    println!(
        "activations vs OpenSim SO: {} muscles with peak > 0.1; per-muscle correlation median {median:.2}, {above} above 0.5; pooled correlation {pooled:.2}; on/off agreement {:.1} %",
        correlations.len(),
        100.0 * agreement
    );
    println!("lowest: {:?}", &correlations[..5]);
    println!("highest: {:?}", &correlations[correlations.len() - 5..]);
    assert!(median > 0.9, "{median}");
    assert!(pooled > 0.8, "{pooled}");
    assert!(agreement > 0.88, "{agreement}");
}

/// Tried as a user would: `sinew so` on the Hamner 2010 run with its own force plates and
/// OpenSim's 6 Hz filter. The filtered states sit on the resampled grid, whose first stamp lies
/// 2 µs before the force data's first time; that used to stop the run ("time −0.00000199 s lies
/// outside the data's time range"). A time less than one frame past the data takes the data's
/// end; one farther out is still an error naming the file.
#[test]
fn the_hamner_run_takes_its_force_plates_through_the_filter() {
    let Some(dir) = shared("opensim/hamner_subject02_run", "Hamner run static optimization") else { return };
    let model = sinew::io::read_osim(&dir.join("subject02_scaled.osim")).unwrap().spec.compile().unwrap();
    let path = dir.join("subject02_running_ik.mot");
    let motion = sinew::io::read_storage(&path).unwrap();
    let loads = sinew::io::read_external_loads(&dir.join("External_Loads.xml")).unwrap();
    let states = motion_states(&model, &motion, &path, Some(6.0), None, Some(0.3)).unwrap();
    let (first, _) = loads.time_range();
    println!(
        "first state at {:.3e} s, the force data from {first} s, frame step {:.4} s",
        states.time[0],
        states.step()
    );
    assert!(states.time[0] < first, "the case this test is for: a stamp before the data");
    let run = static_optimization(&model, &states, Some(&loads), FrameOptions::new(&model), None).unwrap();
    assert_eq!(run.frames.len(), states.time.len());
    let tau = sinew::states::inverse_dynamics(&model, &states, Some(&loads), &model.gravity).unwrap();
    assert_eq!(tau.len(), states.time.len());
    // A state two frames before the data is refused, naming the data file.
    let mut early = states.clone();
    early.time[0] = first - 2.0 * states.step();
    let e = static_optimization(&model, &early, Some(&loads), FrameOptions::new(&model), None).unwrap_err();
    assert!(e.to_string().contains("subject02_running_grf.mot"), "{e}");
}
