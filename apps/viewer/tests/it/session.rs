//! Exports and sessions through the app's commands (no window).

use sinew_viewer::App;
use sinew_viewer::command::Command;
use sinew_viewer::data::ExportKind;

fn temp_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("sinew-viewer-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn exports_the_shown_motion() {
    let dir = temp_dir("export");
    let mut app = App::with_settings(Default::default(), None);
    for kind in [ExportKind::Glb, ExportKind::Mot] {
        let path = dir.join(format!("walk.{}", kind.extension()));
        app.apply(Command::Export(kind, path.clone()));
        assert!(app.state.errors.is_empty(), "{:?}", app.state.errors);
        assert!(std::fs::metadata(&path).unwrap().len() > 1000);
    }
    // Reads back as a motion of the model.
    let storage = sinew::io::read_storage(&dir.join("walk.mot")).unwrap();
    assert!(storage.column("knee_angle_r").is_some());
    // Without a BVH source or a result these are readable errors, not crashes.
    app.apply(Command::Export(ExportKind::Bvh, dir.join("walk.bvh")));
    app.apply(Command::Export(ExportKind::ForcesCsv, dir.join("forces.csv")));
    assert_eq!(app.state.errors.len(), 2);
    assert!(app.state.errors[0].contains("BVH export needs"));
    assert!(app.state.errors[1].contains("Transform"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_saved_session_restores_the_conditions() {
    let dir = temp_dir("session");
    let path = dir.join("session.json");
    let mut app = App::with_settings(Default::default(), None);
    let mut c = app.settings.conditions.clone();
    c.strength[0].1 = 0.2;
    c.tilt_deg = 30.0;
    c.repetitions_on = true;
    c.repetitions = 20;
    c.fatigability = 10.0;
    c.band_on = true;
    c.band_stiffness = 200.0;
    c.height_factor = 1.1;
    c.effort_weight = 10.0;
    c.style_weight = 200.0;
    app.apply(Command::SetConditions(c.clone()));
    let mut job = app.settings.job.clone();
    job.contact_edge = 0.1;
    app.apply(Command::SetJob(job));
    app.apply(Command::Open("kick_front".into()));
    app.apply(Command::SaveSession(path.clone()));
    assert!(app.state.errors.is_empty(), "{:?}", app.state.errors);

    let mut other = App::with_settings(Default::default(), None);
    other.apply(Command::LoadSession(path.clone()));
    assert!(other.state.errors.is_empty(), "{:?}", other.state.errors);
    assert_eq!(other.settings.conditions, c);
    assert_eq!(other.state.motion_name, "kick_front");
    assert_eq!(other.settings.conditions.to_conditions(), c.to_conditions());
    // The changed body's preference and the stance edges reach the facade.
    let conditions = other.settings.conditions.to_conditions();
    assert_eq!((conditions.effort_weight, conditions.style_weight), (Some(10.0), Some(200.0)));
    assert_eq!(other.settings.job.options().contact_edge, 0.1);

    // A file that is not a session.
    std::fs::write(&path, "{ not json").unwrap();
    other.apply(Command::LoadSession(path));
    assert!(other.state.errors[0].contains("not a Sinew session"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_new_model_re_maps_the_open_motion_without_reading_it_again() {
    let mut app = App::with_settings(Default::default(), None);
    let source = app.state.input.as_ref().unwrap().source.clone();
    app.apply(Command::Open("gait2392".into()));
    assert!(app.state.errors.is_empty(), "{:?}", app.state.errors);
    let input = app.state.input.as_ref().unwrap();
    assert!(std::sync::Arc::ptr_eq(&source, &input.source), "the same source, mapped again");
    assert_eq!(app.state.motion_name, "walk");
    assert_eq!(input.model_name, "gait2392");
    assert!(app.state.status.starts_with("opened walk"), "{}", app.state.status);
}

#[test]
fn an_export_path_must_carry_the_kind_s_extension() {
    let dir = temp_dir("extension");
    let mut app = App::with_settings(Default::default(), None);
    app.apply(Command::Export(ExportKind::Glb, dir.join("walk.mot")));
    assert_eq!(app.state.errors.len(), 1, "{:?}", app.state.errors);
    assert!(app.state.errors[0].contains("ending in .glb"), "{}", app.state.errors[0]);
    assert!(!dir.join("walk.mot").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn opening_a_missing_or_unknown_file_is_an_error_message() {
    let mut app = App::with_settings(Default::default(), None);
    app.apply(Command::Open("/no/such/file.bvh".into()));
    app.apply(Command::Open("/etc/hostname".into()));
    assert_eq!(app.state.errors.len(), 2, "{:?}", app.state.errors);
    assert!(app.state.errors[0].contains("no such file"));
    assert!(app.state.errors[1].contains("unknown motion"));
    assert_eq!(app.state.motion_name, "walk");
}

/// Undo and redo of condition changes through the commands; a slider drag (several
/// `SetConditions` before the edit ends) is one step; a new change clears the redo stack.
#[test]
fn condition_changes_undo_and_redo() {
    let mut app = App::with_settings(Default::default(), None);
    let start = app.settings.conditions.clone();
    let mut c = start.clone();
    for f in [0.9, 0.7, 0.5] {
        c.strength[0].1 = f;
        app.apply(Command::SetConditions(c.clone()));
    }
    app.state.commit_edit(&app.settings.conditions);
    let mut d = c.clone();
    d.tilt_deg = 20.0;
    app.apply(Command::SetConditions(d.clone()));
    app.apply(Command::Undo);
    assert_eq!(app.settings.conditions, c);
    app.apply(Command::Undo);
    assert_eq!(app.settings.conditions, start, "the drag was one step");
    app.apply(Command::Undo);
    assert_eq!(app.settings.conditions, start);
    assert!(app.state.status.contains("nothing to undo"));
    app.apply(Command::Redo);
    assert_eq!(app.settings.conditions, c);
    app.apply(Command::SetConditions(start.clone()));
    app.apply(Command::Redo);
    assert_eq!(app.settings.conditions, start, "a new change clears the redo stack");
    assert!(app.state.status.contains("nothing to redo"));
}

/// Exports go beside the input file by default (`DIR/STEM_sinew`), or to the working folder
/// for an embedded motion.
#[test]
fn exports_default_to_the_input_s_folder() {
    assert_eq!(sinew_viewer::panels::export_base("walk"), "sinew_walk");
    let p = std::path::Path::new("/data/clips/run.bvh");
    assert_eq!(sinew_viewer::panels::export_base(&p.display().to_string()), "/data/clips/run_sinew");
}

/// The joint-angle plot's highlighted stretches: where the result leaves the original by more
/// than the threshold, in the result's times.
#[test]
fn changed_stretches_find_where_the_result_leaves_the_original() {
    let original: Vec<[f64; 2]> = (0..=100).map(|k| [f64::from(k) * 0.01, 0.0]).collect();
    // Off by 10 between 0.2 and 0.4 s and after 0.9 s, sampled at other times.
    let changed: Vec<[f64; 2]> = (0..=66)
        .map(|k| {
            let t = f64::from(k) * 0.015;
            [t, if (0.2..=0.4).contains(&t) || t > 0.9 { 10.0 } else { 1.0 }]
        })
        .collect();
    let s = sinew_viewer::panels::changed_stretches(&original, &changed, 5.0);
    assert_eq!(s.len(), 2, "{s:?}");
    assert!((s[0].0 - 0.21).abs() < 0.016 && (s[0].1 - 0.39).abs() < 0.016, "{s:?}");
    assert!(s[1].0 > 0.9 && (s[1].1 - 0.99).abs() < 1e-9, "{s:?}");
    assert!(sinew_viewer::panels::changed_stretches(&original, &changed, 20.0).is_empty());
    assert!(sinew_viewer::panels::changed_stretches(&[], &changed, 1.0).is_empty());
}

/// The difference colouring: a bone is tinted by its joint's largest rotation difference from
/// the original, full at the given angle; translations do not count.
#[test]
fn bones_are_tinted_by_their_joint_s_difference() {
    let model = std::sync::Arc::new(sinew::gait2392().compile().unwrap());
    let mut scene = sinew_viewer::scene::SkeletonScene::new(model.clone());
    let reference = model.default_q();
    let mut q = reference.clone();
    let knee = model.coordinate_id("knee_angle_r").unwrap().index();
    let tx = model.coordinate_id("pelvis_tx").unwrap().index();
    q[knee] += 10f64.to_radians();
    q[tx] += 0.5;
    scene.tint_by_difference(q.as_slice(), reference.as_slice(), 15f64.to_radians());
    let tibia = model.body_id("tibia_r").unwrap().index();
    for (b, t) in scene.tint().iter().enumerate() {
        let expect = if b == tibia { 10.0 / 15.0 } else { 0.0 };
        assert!((f64::from(*t) - expect).abs() < 1e-6, "body {b}: {t}");
    }
    q[knee] += 30f64.to_radians();
    scene.tint_by_difference(q.as_slice(), reference.as_slice(), 15f64.to_radians());
    assert_eq!(scene.tint()[tibia], 1.0);
}

/// Muscles are drawn as bands whose cross-section is the strength left: at a fifth of its
/// strength a muscle's radius is √0.2 of its full one; the bands are lit triangles (no
/// lines), a hidden muscle layer draws none, and the trunk carries a head.
#[test]
fn muscle_bands_thin_with_the_strength_left() {
    use nalgebra::Vector3;
    use sinew_viewer::scene::{SceneBuffers, SkeletonScene, muscle_radius};
    let model = std::sync::Arc::new(sinew::gait2392().compile().unwrap());
    let mut scene = SkeletonScene::new(model.clone());
    let soleus = model.muscles().iter().position(|m| m.name == "soleus_r").unwrap();
    let full = scene.muscle_radii()[soleus];
    // gait2392's soleus (F0 = 3549 N): half the radius of 3549 N / 0.25 MPa.
    assert!((full - 0.5 * (3549.0 / (std::f64::consts::PI * 250e3)).sqrt()).abs() < 1e-4, "{full}");
    let mut strength = vec![1.0; model.nmuscles()];
    strength[soleus] = 0.2;
    scene.set_strength(&strength);
    let weak = scene.muscle_radii()[soleus];
    assert!((weak / full - 0.2f64.sqrt()).abs() < 1e-12, "{weak} vs {full}");
    assert_eq!(weak, muscle_radius(model.muscles()[soleus].hill.max_isometric_force, 0.2));
    scene.set_strength(&[]);
    assert_eq!(scene.muscle_radii()[soleus], full);

    let q = model.default_q();
    let mut with = SceneBuffers::default();
    scene.add(&mut with, q.as_slice(), None, Vector3::zeros(), false);
    let mut without = SceneBuffers::default();
    scene.show_muscles(false);
    scene.add(&mut without, q.as_slice(), None, Vector3::zeros(), false);
    assert!(with.lines.is_empty() && without.lines.is_empty());
    // 12 triangles (a hexagonal prism) per drawn segment of every muscle path.
    let bands = with.opaque.len() - without.opaque.len();
    assert!(bands >= 36 * model.nmuscles() && bands % 36 == 0, "{bands} band vertices");
    // The head: bone vertices above the torso's shoulder height (0.58 of twice its centre of mass).
    let torso = model.body_id("torso").unwrap().index();
    let top = scene.data().world_from_body[torso]
        * nalgebra::Point3::from(model.bodies()[torso].mass_center * 2.0 * 0.58 * 1.62);
    assert!(without.opaque.iter().any(|v| (f64::from(v.pos[1]) - top.y).abs() < 0.02), "no head near y = {}", top.y);
    assert!(without.opaque.iter().map(|v| f64::from(v.pos[1])).fold(0.0, f64::max) > top.y + 0.08);
}

/// Runs the app's job to its end (no window: the channel polled here).
fn finish_job(app: &mut App) {
    let start = std::time::Instant::now();
    while app.state.busy() {
        app.poll_job(None, std::time::Duration::from_millis(50));
        std::thread::sleep(std::time::Duration::from_millis(20));
        assert!(start.elapsed().as_secs() < 900, "the job did not finish");
    }
}

/// A session saved with a result shows that result again when loaded, without optimizing:
/// the same control points, the same report, the duration and per-frame results to rounding
/// (the duration's variable is recovered through `atanh`); the loaded result counts as saved
/// (no discard prompt for it).
#[test]
fn a_session_keeps_its_result() {
    let dir = temp_dir("session-result");
    let path = dir.join("with_result.json");
    let mut app = App::with_settings(Default::default(), None);
    {
        let job = &mut app.settings.job;
        job.sample_rate = 30.0;
        job.first_pass_iterations = 5;
        job.iterations = 5;
        job.crop = Some(0.6);
    }
    let mut c = app.settings.conditions.clone();
    c.strength[0].1 = 0.4;
    app.apply(Command::SetConditions(c));
    app.apply(Command::Transform);
    finish_job(&mut app);
    assert!(app.state.errors.is_empty(), "{:?}", app.state.errors);
    let before = app.state.result.clone().expect("a result");
    assert!(!app.state.result_exported);
    app.apply(Command::SaveSession(path.clone()));
    assert!(app.state.result_exported, "saved with the session");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("\"result\"") && text.contains("\"first_pass\""));

    let mut other = App::with_settings(Default::default(), None);
    other.apply(Command::LoadSession(path.clone()));
    finish_job(&mut other);
    assert!(other.state.errors.is_empty(), "{:?}", other.state.errors);
    let after = other.state.result.clone().expect("the session's result is shown");
    assert!(other.state.status.starts_with("restored the session's result"), "{}", other.state.status);
    assert!(other.state.result_exported);
    assert_eq!(after.transformed.report, before.transformed.report);
    assert_eq!(after.transformed.motion.control, before.transformed.motion.control);
    let (d0, d1) = (before.transformed.motion.duration, after.transformed.motion.duration);
    assert!((d0 - d1).abs() <= 1e-14 * d0, "{d0} vs {d1}");
    let (a0, a1) = (&before.transformed.frames.activations, &after.transformed.frames.activations);
    assert_eq!(a0.len(), a1.len());
    let worst = a0.iter().flatten().zip(a1.iter().flatten()).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    println!("restored activations within {worst:.1e}");
    assert!(worst < 1e-9, "{worst}");
    assert_eq!(after.conditions, before.conditions);
    assert_eq!(after.window, before.window);
    // The first pass's tracking weight where it ended is kept too (a relaxed first pass ends
    // below the settings' weight, and keep optimizing goes on at it): the same session with
    // the weight edited to 500 restores a result that carries 500.
    assert_eq!(before.transformed.resume.first_tracking, Some(2000.0));
    assert!(text.contains("\"first_tracking\": 2000.0"), "the weight is stored");
    let relaxed = dir.join("relaxed.json");
    std::fs::write(&relaxed, text.replace("\"first_tracking\": 2000.0", "\"first_tracking\": 500.0")).unwrap();
    let mut third = App::with_settings(Default::default(), None);
    third.apply(Command::LoadSession(relaxed));
    finish_job(&mut third);
    assert!(third.state.errors.is_empty(), "{:?}", third.state.errors);
    let restored = third.state.result.clone().expect("the session's result is shown");
    assert_eq!(restored.transformed.resume.first_tracking, Some(500.0));
    assert_eq!(restored.transformed.motion.control, before.transformed.motion.control);
    std::fs::remove_dir_all(&dir).ok();
}
