//! The application: persisted [`Settings`] and the runtime state ([`Runtime`]); the panels
//! read a [`ViewCtx`] and return [`Command`]s, applied in one place ([`App::apply`]).

use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context;
use nalgebra::Vector3;

use crate::command::{Command, ViewCtx};
use crate::data::{Input, Track, export, input_track, is_model, load_model_spec, open_input};
use crate::job::{Job, JobInput, JobMsg, Outcome};
use crate::panels;
use crate::render::SceneGpu;
use crate::scene::{SceneBuffers, SkeletonScene, add_grid, add_overlay};
use crate::settings::{ConditionsUi, GhostMode, SESSION_FORMAT, Session, Settings, ViewSettings};
use crate::state::{PendingOpen, Runtime};

/// Key of the persisted settings in eframe's storage.
pub const SETTINGS_KEY: &str = "sinew-viewer-settings";

/// The viewer.
pub struct App {
    /// Persisted settings.
    pub settings: Settings,
    /// Runtime state.
    pub state: Runtime,
    main_scene: Option<SkeletonScene>,
    ghost_scene: Option<SkeletonScene>,
    buffers: Arc<Mutex<SceneBuffers>>,
}

impl App {
    /// The app for eframe: settings from storage, the GPU resources registered once, the
    /// embedded gait2392 and CMU walk opened.
    #[must_use]
    pub fn new(cc: &eframe::CreationContext<'_>) -> Self {
        let settings: Settings = cc.storage.and_then(|s| eframe::get_value(s, SETTINGS_KEY)).unwrap_or_default();
        let mut app = Self::with_settings(settings, Some(cc.egui_ctx.clone()));
        if let Some(rs) = cc.wgpu_render_state.as_ref() {
            let gpu = SceneGpu::new(&rs.device, Some(rs.target_format));
            rs.renderer.write().callback_resources.insert(gpu);
            app.state.has_gpu = true;
        }
        app
    }

    /// The app without a window (no GPU): for tests of the logic and for `--screenshot`.
    #[must_use]
    pub fn with_settings(settings: Settings, ctx: Option<egui::Context>) -> Self {
        let state = Runtime::new(ctx);
        let mut app = Self {
            settings,
            state,
            main_scene: None,
            ghost_scene: None,
            buffers: Arc::new(Mutex::new(SceneBuffers::default())),
        };
        app.open_motion("walk", "gait2392");
        app
    }

    /// Opens a motion on a model (names or paths); errors go to the message list.
    pub fn open_motion(&mut self, motion: &str, model: &str) {
        match load_model_spec(model).and_then(|spec| open_input(motion, &spec, model)) {
            Ok(input) => self.show_input(input, motion),
            Err(e) => self.state.error(format!("{e:#}")),
        }
    }

    /// Maps the open motion onto another model (the motion's file is not read again); without
    /// an open motion, opens the walk on it.
    fn open_model(&mut self, model: &str) {
        let Some(input) = &self.state.input else {
            self.open_motion("walk", model);
            return;
        };
        match load_model_spec(model).and_then(|spec| input.remap(&spec, model)) {
            Ok(input) => {
                let motion = self.state.motion_name.clone();
                self.show_input(input, &motion);
            }
            Err(e) => self.state.error(format!("{e:#}")),
        }
    }

    /// Shows a newly opened input (named `motion`): its track and scenes; the previous result,
    /// job and progress go.
    fn show_input(&mut self, input: Input, motion: &str) {
        let track = Arc::new(input_track(&input));
        self.state.status = format!("opened {} ({:.2} s) on {}", input.name(), input.motion.duration, input.model_name);
        self.main_scene = Some(SkeletonScene::new(input.model.clone()));
        self.ghost_scene = Some(SkeletonScene::new(input.model.clone()));
        self.state.input = Some(input);
        self.state.input_track = Some(track);
        self.state.result = None;
        self.state.heatmap = None;
        self.state.j_live.clear();
        self.state.job = None;
        self.state.progress = None;
        self.state.time = 0.0;
        self.state.result_exported = false;
        self.state.motion_name = motion.to_owned();
        self.remember(motion);
        // Conditions carry over to the new motion: say so.
        if self.settings.conditions != ConditionsUi::default() {
            self.state.status.push_str("; the conditions set before are kept (Reset conditions clears them)");
        }
    }

    /// Applies a command: the only place that changes the app.
    pub fn apply(&mut self, command: Command) {
        match command {
            Command::Open(name) if self.state.would_discard() => {
                self.state.file_dialog = None;
                self.state.pending_discard = Some(PendingOpen::Open(name));
            }
            Command::LoadSession(path) if self.state.would_discard() => {
                self.state.pending_discard = Some(PendingOpen::LoadSession(path));
            }
            Command::Discard(go_on) => match self.state.pending_discard.take() {
                Some(_) if !go_on => self.state.status = "kept the result (export it to keep it on disk)".into(),
                Some(PendingOpen::Open(name)) => self.open(name.trim()),
                Some(PendingOpen::LoadSession(path)) => self.load_session(&path),
                None => {}
            },
            Command::Open(name) => {
                self.state.file_dialog = None;
                self.open(name.trim());
            }
            Command::Browse(None) => self.state.file_dialog = None,
            Command::Browse(Some(dir)) => {
                self.state.file_dialog = Some(crate::file_dialog::FileDialog::at(&dir));
            }
            Command::BrowseSelect(path) => {
                if let Some(d) = &mut self.state.file_dialog {
                    d.selected = Some(path);
                }
            }
            Command::SetConditions(c) => {
                if self.state.edit_base.is_none() {
                    self.state.edit_base = Some(self.settings.conditions.clone());
                }
                self.settings.conditions = c;
                self.state.redo.clear();
            }
            Command::Undo => self.step_history(false),
            Command::Redo => self.step_history(true),
            Command::SetJob(j) => self.settings.job = j,
            Command::SetView(v) => self.settings.view = v,
            Command::SetPlayback(p) => self.settings.playback = p,
            Command::Transform => self.start_job(),
            Command::KeepOptimizing => self.keep_optimizing(),
            Command::Cancel => {
                if let Some(job) = &self.state.job {
                    job.cancel();
                    self.state.status = "cancelling: the best iterate so far will be shown".into();
                }
            }
            Command::TogglePlay => self.state.playing = !self.state.playing,
            Command::Seek(t) => {
                let d = self.state.shown().map_or(0.0, Track::duration);
                self.state.time = t.clamp(0.0, d);
            }
            Command::Step(k) => self.step(k),
            Command::ResetView => self.settings.view.camera = crate::camera::OrbitCamera::default(),
            Command::Export(kind, path) => {
                let Some(input) = &self.state.input else { return };
                let result = self.state.result.as_ref().map(|r| &r.transformed);
                match export(kind, &path, input, result) {
                    Ok(()) => {
                        self.state.result_exported |= result.is_some();
                        self.state.status = format!("exported {}", path.display());
                    }
                    Err(e) => self.state.error(format!("export failed: {e:#}")),
                }
            }
            Command::SaveSession(path) => self.save_session(&path),
            Command::LoadSession(path) => self.load_session(&path),
            Command::DismissErrors => self.state.errors.clear(),
        }
    }

    /// Adds a file (not an embedded name) to the recent files.
    fn remember(&mut self, name: &str) {
        let path = Path::new(name);
        if !path.exists() {
            return;
        }
        let full = std::fs::canonicalize(path).map_or_else(|_| name.to_owned(), |p| p.display().to_string());
        let recent = &mut self.settings.recent;
        recent.retain(|r| r != &full);
        recent.push(full);
        if recent.len() > crate::settings::MAX_RECENT {
            recent.remove(0);
        }
    }

    /// Undo (`redo` false) or redo one change of the conditions: the current conditions go on
    /// the other stack.
    fn step_history(&mut self, redo: bool) {
        self.state.commit_edit(&self.settings.conditions);
        let (from, to) = if redo {
            (&mut self.state.redo, &mut self.state.undo)
        } else {
            (&mut self.state.undo, &mut self.state.redo)
        };
        match from.pop() {
            Some(c) => {
                to.push(std::mem::replace(&mut self.settings.conditions, c));
                self.state.status =
                    if redo { "redone" } else { "undone: the conditions before the last change" }.into();
            }
            None => self.state.status = format!("nothing to {}", if redo { "redo" } else { "undo" }),
        }
    }

    /// Loads a session: its motion, model, conditions (an undoable change) and settings.
    fn load_session(&mut self, path: &Path) {
        match read_session(path) {
            Ok(s) => {
                self.open_motion(&s.motion, &s.model);
                self.state.commit_edit(&self.settings.conditions);
                let loaded = ConditionsUi::from_conditions(&s.conditions);
                if loaded != self.settings.conditions {
                    self.state.undo.push(std::mem::replace(&mut self.settings.conditions, loaded));
                }
                self.settings.job = s.job;
                self.state.status = format!("loaded {}", path.display());
                if let Some(r) = s.result {
                    self.restore_result(r, path);
                }
            }
            Err(e) => self.state.error(format!("{e:#}")),
        }
    }

    /// Shows a session's stored result again: its iterates evaluated once more (no
    /// iteration), its report as stored.
    fn restore_result(&mut self, r: crate::settings::SessionResult, path: &Path) {
        let resume = match (r.first_pass.motion(), r.last.motion()) {
            (Ok(first_pass), Ok(last)) => {
                sinew::transform::Resume { first_pass, last, first_report: None, first_tracking: r.first_tracking }
            }
            (Err(e), _) | (_, Err(e)) => {
                self.state.error(format!("{}: the stored result: {e:#}", path.display()));
                return;
            }
        };
        self.state.restoring = Some(r.report);
        self.spawn_job(r.conditions, r.window, Some(resume), "restoring the session's result...");
    }

    /// Opens `name`: a model re-maps the open motion, anything else is opened as a motion on
    /// the current model.
    fn open(&mut self, name: &str) {
        if name.is_empty() {
            self.state.error("type a file path (or walk, kick_front, kick_side, gait2392, fullbody) first");
        } else if is_model(name) {
            self.open_model(name);
        } else if !Path::new(name).exists() && !sinew::input::motion_file::is_embedded(name) {
            self.state.error(format!("cannot open `{name}`: no such file"));
        } else {
            let model = self.state.input.as_ref().map_or("gait2392".to_owned(), |i| i.model_name.clone());
            self.open_motion(name, &model);
        }
    }

    /// Moves `k` frames along the shown track and pauses.
    fn step(&mut self, k: i64) {
        if let Some(track) = self.state.shown() {
            let n = track.time.len();
            let f = track.frame_at(self.state.time) as i64 + k;
            let f = f.clamp(0, n as i64 - 1) as usize;
            self.state.time = track.time[f];
            self.state.playing = false;
        }
    }

    /// Writes the session (motion, model, conditions, optimizer settings) to `path`.
    fn save_session(&mut self, path: &Path) {
        let session = Session {
            format: SESSION_FORMAT.into(),
            motion: self.state.motion_name.clone(),
            model: self.state.input.as_ref().map_or("gait2392".into(), |i| i.model_name.clone()),
            conditions: self.settings.conditions.to_conditions(),
            job: self.settings.job.clone(),
            result: self.state.result.as_ref().map(|r| crate::settings::SessionResult {
                conditions: r.conditions.clone(),
                window: r.window,
                first_pass: crate::settings::StoredMotion::of(&r.transformed.resume.first_pass),
                last: crate::settings::StoredMotion::of(&r.transformed.resume.last),
                report: r.transformed.report.clone(),
                first_tracking: r.transformed.resume.first_tracking,
            }),
        };
        let text = serde_json::to_string_pretty(&session).expect("a session serializes") + "\n";
        match std::fs::write(path, text) {
            Ok(()) => {
                self.state.status = format!("saved {}", path.display());
                // The result is kept in the file: nothing is lost if it goes.
                self.state.result_exported |= session.result.is_some();
            }
            Err(e) => self.state.error(format!("cannot save {}: {e}", path.display())),
        }
    }

    fn start_job(&mut self) {
        let Some(input) = &self.state.input else {
            self.state.error("nothing to transform: open a motion first");
            return;
        };
        let conditions = self.settings.conditions.to_conditions();
        if let Err(e) = conditions.validate() {
            self.state.error(e);
            return;
        }
        // A crop is a window of the whole motion, optimized with padding after its end (its
        // start is the motion's own) so that the end does not swing free.
        let window = self.settings.job.crop.filter(|&t| t < input.motion.duration).map(|t| (0.0, t));
        self.state.restoring = None;
        self.spawn_job(conditions, window, None, "transforming...");
    }

    /// Goes on from the shown result's last iterate, with its conditions and window and a
    /// fresh iteration budget (`TransformOptions::resume`).
    fn keep_optimizing(&mut self) {
        let Some(result) = &self.state.result else {
            self.state.error("nothing to keep optimizing: press Transform first");
            return;
        };
        let (conditions, window) = (result.conditions.clone(), result.window);
        let resume = result.transformed.resume.clone();
        self.state.restoring = None;
        self.spawn_job(conditions, window, Some(resume), "optimizing further...");
    }

    fn spawn_job(
        &mut self,
        conditions: sinew::transform::Conditions,
        window: Option<(f64, f64)>,
        resume: Option<sinew::transform::Resume>,
        status: &str,
    ) {
        let Some(input) = &self.state.input else {
            self.state.error("nothing to transform: open a motion first");
            return;
        };
        let mut options = self.settings.job.options();
        options.resume = resume;
        if self.state.restoring.is_some() {
            // A stored result is evaluated, not optimized further.
            options.iterations = 0;
            options.first_pass_iterations = 0;
        }
        let job_input = JobInput {
            base: input.base.clone(),
            motion: (*input.motion).clone(),
            window,
            conditions,
            options,
            contact: self.settings.job.contact,
        };
        let repaint = self.state.repaint_callback();
        // Starting a new job drops (and cancels) the old one; the old result stays on screen.
        self.state.job = None;
        match Job::spawn(job_input, repaint) {
            Ok(job) => {
                self.state.job = Some(job);
                self.state.progress = None;
                self.state.j_live.clear();
                self.state.status = status.into();
            }
            Err(e) => self.state.error(format!("cannot start the worker thread: {e}")),
        }
    }

    /// Drains the job's channel for at most `budget`; returns whether anything arrived.
    pub fn poll_job(&mut self, ctx: Option<&egui::Context>, budget: Duration) -> bool {
        let start = Instant::now();
        let mut any = false;
        while let Some(job) = &self.state.job {
            match job.try_recv() {
                Ok(Some(JobMsg::Progress(p))) => {
                    any = true;
                    let k = self.state.j_live.len() as f64;
                    self.state.j_live.push([k, p.terms.j]);
                    self.state.progress = Some(p);
                }
                Ok(Some(JobMsg::Done(outcome))) => {
                    any = true;
                    let cancelled = job.is_cancelling();
                    self.state.job = None;
                    self.on_result(ctx, *outcome, cancelled);
                }
                Ok(Some(JobMsg::Failed(e))) => {
                    any = true;
                    self.state.job = None;
                    self.state.restoring = None;
                    self.state.error(e);
                    self.state.status = "the transformation failed; the previous result stays".into();
                }
                Ok(None) => break,
                Err(()) => {
                    self.state.job = None;
                    self.state.restoring = None;
                    self.state.error("the transformation's worker stopped without a result");
                }
            }
            if start.elapsed() > budget {
                break;
            }
        }
        any
    }

    fn on_result(&mut self, ctx: Option<&egui::Context>, mut outcome: Outcome, cancelled: bool) {
        let restored = self.state.restoring.take().map(|stored| outcome.transformed.report = stored).is_some();
        let report = &outcome.transformed.report;
        // Converged or not, feasible or not: said plainly (the panel shows it in colour too).
        let (_, verdict) = report.verdict();
        self.state.status = format!(
            "{} in {:.1} s: {verdict}{}",
            if restored {
                "restored the session's result, computed"
            } else if cancelled {
                "cancelled; best iterate shown"
            } else if outcome.resumed {
                "optimized further"
            } else {
                "transformed"
            },
            report.seconds,
            match outcome.contact_warnings.len() {
                0 => String::new(),
                n => format!(" ({n} contact warning{})", if n == 1 { "" } else { "s" }),
            }
        );
        self.state.heatmap = ctx.map(|c| heatmap_texture(c, &outcome.track));
        self.ghost_scene = self.state.input.as_ref().map(|i| SkeletonScene::new(i.model.clone()));
        self.main_scene = Some(SkeletonScene::new(outcome.track.model.clone()));
        self.state.time = self.state.time.min(outcome.track.duration());
        self.state.result = Some(Arc::new(outcome));
        // A restored result is in its session file.
        self.state.result_exported = restored;
    }

    /// Advances playback by `dt` seconds of wall time.
    pub fn advance(&mut self, dt: f64) {
        if !self.state.playing {
            return;
        }
        let d = self.state.shown().map_or(0.0, Track::duration);
        let t = self.state.time + dt * self.settings.playback.speed;
        if t > d {
            if self.settings.playback.looping && d > 0.0 {
                self.state.time = t % d;
            } else {
                self.state.time = d;
                self.state.playing = false;
            }
        } else {
            self.state.time = t;
        }
    }

    /// Builds the frame's scene at the current time into the shared buffers (reused: nothing
    /// is allocated once they have grown) and returns the camera target.
    pub fn build_scene(&mut self) -> glam::Vec3 {
        let mut out = self.buffers.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        build_frame(
            &mut out,
            &self.state,
            &self.settings.view,
            self.main_scene.as_mut(),
            self.ghost_scene.as_mut(),
            self.state.time,
        )
    }

    /// The scene buffers the last [`App::build_scene`] filled.
    #[must_use]
    pub fn scene(&self) -> Arc<Mutex<SceneBuffers>> {
        self.buffers.clone()
    }

    /// One UI frame (what eframe calls).
    pub fn frame_ui(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        // Jobs first, under a few-millisecond budget.
        self.poll_job(Some(&ctx), Duration::from_millis(4));
        let dt = f64::from(ctx.input(|i| i.stable_dt)).min(0.1);
        self.advance(dt);
        if self.state.playing || self.state.busy() {
            ctx.request_repaint();
        }
        let mut commands = Vec::new();
        // Dropped files and keyboard shortcuts.
        ctx.input(|i| {
            for f in &i.raw.dropped_files {
                commands.push(Command::Open(f.path().display().to_string()));
            }
        });
        if !ctx.text_edit_focused() {
            // Undo and redo of the conditions, whatever has focus but a text field (which keeps
            // its own undo).
            let (undo, redo, browse) = ctx.input_mut(|i| {
                let redo = i.consume_shortcut(&egui::KeyboardShortcut::new(
                    egui::Modifiers::COMMAND | egui::Modifiers::SHIFT,
                    egui::Key::Z,
                )) || i
                    .consume_shortcut(&egui::KeyboardShortcut::new(egui::Modifiers::COMMAND, egui::Key::Y));
                let undo = i.consume_shortcut(&egui::KeyboardShortcut::new(egui::Modifiers::COMMAND, egui::Key::Z));
                let browse = i.consume_shortcut(&egui::KeyboardShortcut::new(egui::Modifiers::COMMAND, egui::Key::O));
                (undo, redo, browse)
            });
            if browse {
                commands.push(Command::Browse(Some(crate::file_dialog::start_dir(&self.state.motion_name))));
            }
            if undo {
                commands.push(Command::Undo);
            }
            if redo {
                commands.push(Command::Redo);
            }
        }
        if !ctx.egui_wants_keyboard_input() {
            ctx.input(|i| {
                if i.key_pressed(egui::Key::Space) {
                    commands.push(Command::TogglePlay);
                }
                if i.key_pressed(egui::Key::R) {
                    commands.push(Command::ResetView);
                }
                if i.key_pressed(egui::Key::ArrowLeft) {
                    commands.push(Command::Step(-1));
                }
                if i.key_pressed(egui::Key::ArrowRight) {
                    commands.push(Command::Step(1));
                }
            });
        }
        let (scene, target) = if self.state.has_gpu {
            let t = self.build_scene();
            (Some(self.buffers.clone()), t)
        } else {
            (None, glam::Vec3::new(0.0, 0.9, 0.0))
        };
        let view = ViewCtx { settings: &self.settings, state: &self.state, scene, target };
        commands.extend(panels::app_ui(ui, &view));
        for c in commands {
            self.apply(c);
        }
        // A condition edit ends when no button is held (a slider drag is one undo step).
        if !ctx.input(|i| i.pointer.any_down()) {
            self.state.commit_edit(&self.settings.conditions);
        }
    }
}

impl eframe::App for App {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.frame_ui(ui);
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        eframe::set_value(storage, SETTINGS_KEY, &self.settings);
    }
}

fn read_session(path: &Path) -> anyhow::Result<Session> {
    let text = sinew::io::read_text(path, sinew::io::MAX_INPUT_BYTES)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let s: Session =
        serde_json::from_str(&text).with_context(|| format!("{} is not a Sinew session", path.display()))?;
    anyhow::ensure!(
        s.format == SESSION_FORMAT,
        "{}: format is `{}`, expected `{SESSION_FORMAT}`",
        path.display(),
        s.format
    );
    Ok(s)
}

/// Muscle activations (rows: muscles, columns: frames) as an image.
fn heatmap_texture(ctx: &egui::Context, track: &Track) -> egui::TextureHandle {
    let image = heatmap_image(track);
    ctx.load_texture("sinew-activations", image, egui::TextureOptions::NEAREST)
}

/// The activation heat map of a track (grey when it has no activations).
#[must_use]
pub fn heatmap_image(track: &Track) -> egui::ColorImage {
    let nm = track.model.nmuscles().max(1);
    let nf = track.time.len().max(1);
    let mut pixels = vec![egui::Color32::DARK_GRAY; nm * nf];
    if let Some(acts) = &track.activations {
        for (f, row) in acts.iter().enumerate().take(nf) {
            for (m, a) in row.iter().enumerate().take(nm) {
                let c = crate::scene::activation_color(*a);
                let px = |x: f32| (x * 255.0).round() as u8;
                pixels[m * nf + f] = egui::Color32::from_rgb(px(c[0]), px(c[1]), px(c[2]));
            }
        }
    }
    egui::ColorImage::new([nf, nm], pixels)
}

/// A joint this far from the original \[deg\] is drawn fully in the difference colour.
pub const DIFFERENCE_FULL: f64 = 15.0;

/// Footprint colours: original (blue, as the ghost) and result (orange), right foot a shade
/// darker than the left.
const FOOTPRINT: [[[f32; 4]; 2]; 2] =
    [[[0.35, 0.5, 0.8, 1.0], [0.5, 0.65, 0.95, 1.0]], [[0.85, 0.45, 0.1, 1.0], [0.98, 0.62, 0.25, 1.0]]];

/// Fills `out` with the frame at `time`: grid, the shown body with its muscles, the ghost of
/// the original motion, the balance overlay. Returns the camera target \[m\].
pub fn build_frame(
    out: &mut SceneBuffers,
    state: &Runtime,
    view: &ViewSettings,
    main: Option<&mut SkeletonScene>,
    ghost: Option<&mut SkeletonScene>,
    time: f64,
) -> glam::Vec3 {
    out.clear();
    let mut target = glam::Vec3::new(0.0, 0.9, 0.0);
    let Some(track) = state.shown() else {
        add_grid(out, -2.0, 4.0);
        return target;
    };
    let mut q = vec![0.0; track.model.nq()];
    let (mut v, mut a) = (q.clone(), q.clone());
    track.motion.eval(time.clamp(0.0, track.duration()), &mut q, &mut v, &mut a);
    let f = track.frame_at(time);
    let mut root = Vector3::zeros();
    // The original at the same phase (for the ghost and the difference colouring).
    let original = state.result.as_ref().zip(state.input_track.as_ref()).map(|(result, input)| {
        // The same phase of the transformed part of the input (the result's duration may differ).
        let (w0, w1) = result.window.unwrap_or((0.0, input.duration()));
        let tg = w0 + time * (w1 - w0) / track.duration().max(1e-9);
        let mut qg = vec![0.0; input.model.nq()];
        let (mut vg, mut ag) = (qg.clone(), qg.clone());
        input.motion.eval(tg.clamp(0.0, input.duration()), &mut qg, &mut vg, &mut ag);
        qg
    });
    if let Some(scene) = main
        && Arc::ptr_eq(scene.model(), &track.model)
    {
        match &original {
            Some(qg) if view.difference && qg.len() == q.len() => {
                scene.tint_by_difference(&q, qg, DIFFERENCE_FULL.to_radians());
            }
            _ => scene.set_tint(&[]),
        }
        let acts = track.activations.as_ref().and_then(|a| a.get(f)).map(Vec::as_slice);
        // The result's muscles are drawn as thick as the strength its conditions left them.
        scene.set_strength(state.result.as_ref().map_or(&[][..], |r| r.strength.as_slice()));
        scene.show_muscles(view.muscles);
        scene.add(out, &q, acts, Vector3::zeros(), false);
        root = scene.root_position();
    }
    // The original motion as a ghost (only when a result is shown).
    if let (Some(result), Some(qg), Some(scene)) = (&state.result, &original, ghost)
        && view.ghost != GhostMode::Off
    {
        let offset = if view.ghost == GhostMode::Beside { Vector3::new(0.0, 0.0, -1.0) } else { Vector3::zeros() };
        scene.add(out, qg, None, offset, true);
        if view.footprints {
            // The original's footprints under the ghost, the result's under the body.
            for (k, shift) in [(0, offset), (1, Vector3::zeros())] {
                for fp in &result.footprints[k] {
                    out.footprint(fp.heel + shift, fp.toe + shift, 0.09, FOOTPRINT[k][fp.foot]);
                }
            }
        }
    }
    if (view.balance || view.forces)
        && let Some(o) = track.overlay.get(f)
    {
        let mut o = o.clone();
        if !view.balance {
            o.support.clear();
            o.zmp = None;
            o.com = None;
        }
        if !view.forces {
            o.grf = None;
            o.bands.clear();
        }
        add_overlay(out, &o, Vector3::zeros());
    }
    add_grid(out, (root.x - 4.0).min(-2.0), root.x + 4.0);
    if view.follow {
        target = glam::Vec3::new(root.x as f32, 0.9, root.z as f32);
    }
    target
}
