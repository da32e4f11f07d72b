//! kittest interaction tests on the real app.

use std::time::{Duration, Instant};

use egui::accesskit::Role;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use sinew_viewer::App;

/// The kittest wgpu setup with the backend pinned to GL (llvmpipe on a CPU-only machine), so
/// that installing Vulkan drivers does not change the snapshots.
fn gl_setup() -> egui_wgpu::WgpuSetup {
    let mut setup = egui_kittest::wgpu::default_wgpu_setup();
    if let egui_wgpu::WgpuSetup::CreateNew(create) = &mut setup {
        create.instance_descriptor.backends = egui_wgpu::wgpu::Backends::GL;
    }
    setup
}

fn harness(size: [f32; 2]) -> Harness<'static, App> {
    Harness::builder().with_size(size).wgpu_setup(gl_setup()).build_eframe(|cc| App::new(cc))
}

/// Steps the app until `done` holds or `timeout` passes (the job runs on its own thread).
fn wait_for(h: &mut Harness<'static, App>, timeout: Duration, done: impl Fn(&App) -> bool) {
    let start = Instant::now();
    while !done(h.state()) {
        assert!(start.elapsed() < timeout, "timed out; errors: {:?}", h.state().state.errors);
        h.step();
        std::thread::sleep(Duration::from_millis(20));
    }
    h.run_steps(2);
}

#[test]
fn starts_on_the_embedded_walk_and_draws_the_scene() {
    let mut h = harness([1100.0, 700.0]);
    h.run_steps(2);
    let app = h.state();
    assert!(app.state.has_gpu, "the wgpu render state reached the app");
    let input = app.state.input.as_ref().expect("walk opened");
    assert_eq!(input.model.nmuscles(), 92);
    assert!(app.state.errors.is_empty(), "{:?}", app.state.errors);
    h.get_by_label("Transform");
    h.get_by_label_contains("opened ");
    h.snapshot("startup");
}

#[test]
fn strength_slider_then_transform_shows_a_result() {
    let mut h = harness([1100.0, 700.0]);
    // A small fast job: 30 Hz, 5 + 5 iterations, the first 0.6 s.
    {
        let job = &mut h.state_mut().settings.job;
        job.sample_rate = 30.0;
        job.first_pass_iterations = 5;
        job.iterations = 5;
        job.crop = Some(0.6);
    }
    h.run();
    h.get_by_role_and_label(Role::Slider, "right_leg").set_value_accesskit(0.4);
    h.run();
    let strength = &h.state().settings.conditions.strength;
    assert_eq!(strength.iter().find(|(n, _)| n == "right_leg").map(|e| e.1), Some(0.4));

    h.get_by_label("Transform").click();
    h.run_steps(2);
    assert!(h.state().state.busy() || h.state().state.result.is_some(), "the job started");
    wait_for(&mut h, Duration::from_secs(600), |app| !app.state.busy());

    let app = h.state();
    assert!(app.state.errors.is_empty(), "{:?}", app.state.errors);
    let result = app.state.result.as_ref().expect("a result arrived");
    let report = &result.transformed.report;
    assert_eq!(report.conditions.strength, vec![("right_leg".to_owned(), 0.4)]);
    assert!(report.passes.iter().all(|p| !p.j_history.is_empty()), "J per iteration has data");
    assert!(!app.state.j_live.is_empty(), "progress was reported");
    let frames = &result.transformed.frames;
    assert!(!frames.time.is_empty() && frames.activations[0].len() == 92);
    assert!(app.state.heatmap.is_some(), "the activation heat map was built");
    // The shown track is the result now, with activations per frame.
    let shown = app.state.shown().unwrap();
    assert!(shown.activations.is_some());
    assert!((shown.duration() - 0.6).abs() < 0.05, "cropped motion, duration {}", shown.duration());
    // The status line reports it, and the verdict says what it is worth: 5 iterations per
    // pass neither converge nor reach a feasible residual.
    h.get_by_label_contains("transformed in");
    let (verdict, text) = report.verdict();
    assert_ne!(verdict, sinew::transform::Verdict::Feasible, "{text}");
    println!("verdict: {text}");
    // The gait diagram: stance on both feet in the original and in the result.
    println!("gait: {:?}", result.gait);
    assert!(result.gait.iter().all(|motion| motion.iter().all(|foot| !foot.is_empty())), "{:?}", result.gait);
    h.get_by_label_contains("gait diagram");
    h.get_by_label_contains(&format!("result: {}", text.chars().take(20).collect::<String>()));
    // Footprints: one per stance span, on the ground, toes ahead of the heel (the walk goes
    // along +x), the right foot on the right (+z).
    for k in 0..2 {
        let fps = &result.footprints[k];
        assert_eq!(fps.len(), result.gait[k][0].len() + result.gait[k][1].len(), "{fps:?}");
        assert!(fps.iter().all(|f| f.heel.y == 0.0 && f.toe.x > f.heel.x), "{fps:?}");
        let mean_z = |foot: usize| {
            let z: Vec<f64> = fps.iter().filter(|f| f.foot == foot).map(|f| f.heel.z).collect();
            z.iter().sum::<f64>() / z.len() as f64
        };
        assert!(mean_z(0) > mean_z(1), "{fps:?}");
    }
    // The heat map names the muscle and the value under the pointer: top left is the first
    // muscle at the first frame, bottom right the last at the last.
    let rect = egui::Rect::from_min_size(egui::pos2(10.0, 10.0), egui::vec2(300.0, 92.0));
    let first = sinew_viewer::panels::heatmap_value(&result.track, rect, egui::pos2(10.5, 10.5)).unwrap();
    let name0 = &result.track.model.muscles()[0].name;
    assert!(first.starts_with(&format!("{name0} at 0.00 s: activation ")), "{first}");
    let last = sinew_viewer::panels::heatmap_value(&result.track, rect, egui::pos2(309.9, 101.9)).unwrap();
    assert!(last.starts_with(&result.track.model.muscles()[91].name), "{last}");
    assert!(sinew_viewer::panels::heatmap_value(&result.track, rect, egui::pos2(400.0, 50.0)).is_none());

    // Keep optimizing: the result's second pass goes on from where it stopped (the first pass
    // is kept as it was), for another 5 iterations, and ends lower.
    let (first_before, stopped) = (report.passes[0].clone(), report.passes.last().unwrap().after.total);
    h.get_by_label("Keep optimizing").click();
    h.run_steps(2);
    wait_for(&mut h, Duration::from_secs(600), |app| !app.state.busy());
    let app = h.state();
    assert!(app.state.errors.is_empty(), "{:?}", app.state.errors);
    let passes = &app.state.result.as_ref().unwrap().transformed.report.passes;
    assert_eq!(passes.len(), 2);
    assert_eq!(passes[0].after.total, first_before.after.total, "the first pass is not run again");
    let second = &passes[1];
    let rel = (second.before.total - stopped).abs() / stopped;
    println!(
        "kept optimizing: {stopped:.5e} -> {:.5e} in {} more iterations ({:?})",
        second.after.total, second.iterations, second.status
    );
    assert!(rel < 1e-9, "continued from {} vs stopped at {stopped}", second.before.total);
    assert!(second.after.total < stopped);
    assert!(app.state.status.starts_with("optimized further in"), "{}", app.state.status);
    let result = app.state.result.as_ref().unwrap();
    assert!(result.strength.iter().any(|&s| (s - 0.4).abs() < 1e-12), "the bands know the weakened leg");

    // Opening another motion (typed, then Enter) would discard the unexported result: a prompt
    // asks first. Keeping it keeps the result and the motion.
    h.get_by_role_and_label(Role::TextInput, "Path").focus();
    h.run();
    h.get_by_role_and_label(Role::TextInput, "Path").type_text("kick_front");
    h.run();
    h.key_press(egui::Key::Enter);
    h.run();
    assert!(h.state().state.pending_discard.is_some(), "the prompt is up");
    h.get_by_label_contains("has not been exported");
    h.get_by_label("Keep the result").click();
    h.run();
    assert!(h.state().state.result.is_some() && h.state().state.motion_name == "walk");
    assert!(h.state().state.pending_discard.is_none());
    // Asked again and answered "discard": the kick opens (and the kept conditions are announced).
    h.get_by_label("Open").click();
    h.run();
    h.get_by_label("Discard and open").click();
    h.run();
    let app = h.state();
    assert_eq!(app.state.motion_name, "kick_front");
    assert!(app.state.result.is_none());
    assert!(app.state.status.contains("conditions set before are kept"), "{}", app.state.status);
    // Undo (the button) takes the strength back to 1, redo to 0.4.
    h.get_by_label("Undo").click();
    h.run();
    let strength = |h: &Harness<'static, App>| {
        h.state().settings.conditions.strength.iter().find(|(n, _)| n == "right_leg").map(|e| e.1)
    };
    assert_eq!(strength(&h), Some(1.0));
    h.get_by_label("Redo").click();
    h.run();
    assert_eq!(strength(&h), Some(0.4));
}

/// Enter in the path field opens (no prompt without a result); an error goes to the
/// notification area, which does not move the panels; Ctrl+Z undoes a condition change when no
/// text field has focus.
#[test]
fn enter_opens_and_ctrl_z_undoes() {
    let mut h = harness([1100.0, 700.0]);
    h.run_steps(2);
    let transform_at = h.get_by_label("Transform").rect();
    h.get_by_role_and_label(Role::TextInput, "Path").focus();
    h.run();
    h.get_by_role_and_label(Role::TextInput, "Path").type_text("kick_side");
    h.run();
    h.key_press(egui::Key::Enter);
    h.run();
    assert_eq!(h.state().state.motion_name, "kick_side");
    h.get_by_role_and_label(Role::TextInput, "Path").focus();
    h.run();
    h.get_by_role_and_label(Role::TextInput, "Path").type_text("_missing");
    h.run();
    h.key_press(egui::Key::Enter);
    h.run();
    assert_eq!(h.state().state.errors.len(), 1, "{:?}", h.state().state.errors);
    h.get_by_label_contains("Error: cannot open");
    assert_eq!(h.get_by_label("Transform").rect(), transform_at, "the message moved the layout");
    // A condition change, then Ctrl+Z (no text field in focus).
    h.get_by_role_and_label(Role::Slider, "left_leg").set_value_accesskit(0.5);
    h.run();
    assert_eq!(h.state().settings.conditions.strength.iter().find(|(n, _)| n == "left_leg").map(|e| e.1), Some(0.5));
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    h.run();
    assert_eq!(h.state().settings.conditions.strength.iter().find(|(n, _)| n == "left_leg").map(|e| e.1), Some(1.0));
    h.key_press_modifiers(egui::Modifiers::COMMAND | egui::Modifiers::SHIFT, egui::Key::Z);
    h.run();
    assert_eq!(h.state().settings.conditions.strength.iter().find(|(n, _)| n == "left_leg").map(|e| e.1), Some(0.5));
}

#[test]
fn a_broken_file_shows_a_readable_error() {
    let dir = std::env::temp_dir().join(format!("sinew-viewer-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let broken = dir.join("broken.bvh");
    std::fs::write(&broken, "HIERARCHY\nROOT Hips\n{ OFFSET 0 zero 0\n").unwrap();
    let mut h = harness([1100.0, 700.0]);
    h.get_by_role_and_label(Role::TextInput, "Path").focus();
    h.run();
    h.get_by_role_and_label(Role::TextInput, "Path").type_text(&broken.display().to_string());
    h.run();
    h.get_by_label("Open").click();
    h.run();
    let app = h.state();
    assert_eq!(app.state.errors.len(), 1, "{:?}", app.state.errors);
    assert!(app.state.errors[0].contains("broken.bvh"), "{}", app.state.errors[0]);
    // The walk stays open.
    assert_eq!(app.state.motion_name, "walk");
    h.get_by_label_contains("Error: opening BVH");
    h.get_by_label("Dismiss").click();
    h.run();
    assert!(h.state().state.errors.is_empty());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn play_pause_and_keyboard_step() {
    let mut h = harness([1100.0, 700.0]);
    h.get_by_label("Play").click();
    h.run_steps(4);
    assert!(h.state().state.playing && h.state().state.time > 0.0);
    h.get_by_label("Pause").click();
    h.run_steps(1);
    let t = h.state().state.time;
    assert!(!h.state().state.playing);
    h.key_press(egui::Key::ArrowRight);
    h.run_steps(1);
    assert!(h.state().state.time > t);
}

/// The camera presets turn the view: front looks at the subject walking toward the camera, top
/// from above.
#[test]
fn camera_presets_turn_the_view() {
    let mut h = harness([1100.0, 700.0]);
    h.run_steps(2);
    h.get_by_label("front").click();
    h.run_steps(2);
    let cam = h.state().settings.view.camera;
    assert!((cam.yaw - std::f32::consts::FRAC_PI_2).abs() < 1e-6 && cam.pitch < 0.2, "{cam:?}");
    h.get_by_label("top").click();
    h.run_steps(2);
    assert!(h.state().settings.view.camera.pitch > 1.4);
}

/// Writes `docs/images/viewer.png`: the window after a transformation (right leg at 30 %),
/// the original as a ghost beside it. Run on demand:
/// `cargo test -p sinew-viewer --test it -- --ignored doc_screenshot`.
#[test]
#[ignore = "writes docs/images/viewer.png"]
fn doc_screenshot() {
    let mut h = harness([1400.0, 860.0]);
    {
        let app = h.state_mut();
        app.settings.job.first_pass_iterations = 20;
        app.settings.job.iterations = 30;
        app.settings.job.crop = Some(1.6);
        for (name, f) in &mut app.settings.conditions.strength {
            if name == "right_leg" {
                *f = 0.3;
            }
        }
    }
    h.run();
    h.get_by_label("Transform").click();
    h.run_steps(2);
    wait_for(&mut h, Duration::from_secs(1200), |app| app.state.result.is_some() || !app.state.errors.is_empty());
    assert!(h.state().state.result.is_some(), "{:?}", h.state().state.errors);
    h.state_mut().apply(sinew_viewer::command::Command::Seek(0.9));
    h.run_steps(3);
    let image = h.render().expect("renders");
    let out = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/images/viewer.png");
    std::fs::create_dir_all(out.parent().unwrap()).unwrap();
    image.save(&out).unwrap();
}

/// The file dialog: Browse…, into a folder, a file chosen and opened; it is a recent file
/// then; Up goes back; Close closes.
#[test]
fn open_through_the_file_dialog() {
    let dir = std::env::temp_dir().join(format!("sinew-viewer-dialog-{}", std::process::id()));
    let clips = dir.join("clips");
    std::fs::create_dir_all(&clips).unwrap();
    std::fs::write(dir.join("notes.txt"), "not listed").unwrap();
    let mut h = harness([1100.0, 700.0]);
    h.run_steps(2);
    let mot = clips.join("walk_copy.mot");
    h.state_mut().apply(sinew_viewer::command::Command::Export(sinew_viewer::data::ExportKind::Mot, mot.clone()));
    h.state_mut().apply(sinew_viewer::command::Command::Browse(Some(dir.clone())));
    h.run();
    assert!(h.query_by_label_contains("notes.txt").is_none(), "only folders and files the viewer opens");
    h.get_by_label("[clips]").click();
    h.run();
    assert_eq!(h.state().state.file_dialog.as_ref().unwrap().dir, clips);
    h.get_by_label_contains("walk_copy.mot   (").click();
    h.run();
    h.get_by_label("Open selected").click();
    h.run();
    let app = h.state();
    assert!(app.state.errors.is_empty(), "{:?}", app.state.errors);
    assert_eq!(app.state.motion_name, mot.display().to_string());
    assert!(app.state.file_dialog.is_none(), "the dialog closed");
    let canonical = std::fs::canonicalize(&mot).unwrap().display().to_string();
    assert_eq!(app.settings.recent.last(), Some(&canonical));
    // Again (it starts in the open file's folder): Up, the recent file listed, Close.
    h.get_by_label("Browse…").click();
    h.run();
    assert_eq!(h.state().state.file_dialog.as_ref().unwrap().dir, clips);
    h.get_by_label("Up").click();
    h.run();
    assert_eq!(h.state().state.file_dialog.as_ref().unwrap().dir, dir);
    h.get_by_label(&canonical);
    h.get_by_label("Close").click();
    h.run();
    assert!(h.state().state.file_dialog.is_none());
    std::fs::remove_dir_all(&dir).ok();
}
