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
