//! The app's runtime state ([`Runtime`]): what is open, the result, the job, playback and the
//! messages, apart from the persisted `Settings`. The panels read it through `ViewCtx`; only
//! `App` changes it.

use std::sync::Arc;

use crate::data::{Input, Track};
use crate::job::{Job, Outcome, ProgressMsg};
use crate::settings::ConditionsUi;

/// How many condition edits are kept for undo.
const MAX_UNDO: usize = 100;

/// An action that would discard the unexported result, held until the user answers the prompt.
#[derive(Debug, Clone, PartialEq)]
pub enum PendingOpen {
    /// Open a motion or model.
    Open(String),
    /// Load a session.
    LoadSession(std::path::PathBuf),
}

/// How many error messages are kept (the oldest goes first).
const MAX_ERRORS: usize = 8;

/// Runtime state: what is open, the result, the job, playback, messages.
pub struct Runtime {
    /// The opened motion on its model.
    pub input: Option<Input>,
    /// Its playback track.
    pub input_track: Option<Arc<Track>>,
    /// The latest transformation (stays until a new one arrives).
    pub result: Option<Arc<Outcome>>,
    /// The running job.
    pub job: Option<Job>,
    /// The job's latest iterate.
    pub progress: Option<ProgressMsg>,
    /// `J` of every iterate the job reported: `(iterate count, J)`.
    pub j_live: Vec<[f64; 2]>,
    /// Playback time \[s\].
    pub time: f64,
    /// Playing.
    pub playing: bool,
    /// Messages for the user (errors), newest last.
    pub errors: Vec<String>,
    /// A one-line status ("opened walk", "exported ...").
    pub status: String,
    /// Muscle activations over time as an image (rows muscles, columns frames).
    pub heatmap: Option<egui::TextureHandle>,
    /// Whether a wgpu render state exists (the 3D view is drawn).
    pub has_gpu: bool,
    /// Name or path of the opened motion.
    pub motion_name: String,
    /// Conditions before each edit, newest last (undo).
    pub undo: Vec<ConditionsUi>,
    /// Conditions undone, newest last (redo).
    pub redo: Vec<ConditionsUi>,
    /// The conditions when the current edit began (a slider drag is one edit).
    pub edit_base: Option<ConditionsUi>,
    /// An open or load waiting for the discard prompt's answer.
    pub pending_discard: Option<PendingOpen>,
    /// The shown result has been exported (nothing is lost if it goes).
    pub result_exported: bool,
    /// The file dialog, when open.
    pub file_dialog: Option<crate::file_dialog::FileDialog>,
    /// A session's stored report, waiting for the job that evaluates its result again.
    pub restoring: Option<sinew::transform::TransformReport>,
    repaint: Option<egui::Context>,
}

impl Runtime {
    /// Nothing open yet; `repaint` (when given) is woken by the job's messages.
    #[must_use]
    pub fn new(repaint: Option<egui::Context>) -> Self {
        Self {
            input: None,
            input_track: None,
            result: None,
            job: None,
            progress: None,
            j_live: Vec::new(),
            time: 0.0,
            playing: false,
            errors: Vec::new(),
            status: String::new(),
            heatmap: None,
            has_gpu: false,
            motion_name: String::new(),
            undo: Vec::new(),
            redo: Vec::new(),
            edit_base: None,
            pending_discard: None,
            result_exported: false,
            file_dialog: None,
            restoring: None,
            repaint,
        }
    }

    /// How far the shown result's gravity is tilted about ground's z axis \[rad\] (positive:
    /// backwards, an uphill slope), 0 for the input or the model's gravity: the 3D view turns
    /// the world by it so that gravity points down.
    #[must_use]
    pub fn gravity_tilt(&self) -> f32 {
        let Some(r) = &self.result else { return 0.0 };
        match &r.conditions.gravity {
            sinew::transform::Gravity::Tilt { degrees } => degrees.to_radians() as f32,
            sinew::transform::Gravity::Vector(g) if g[0] != 0.0 || g[1] != 0.0 => (-g[0]).atan2(-g[1]) as f32,
            _ => 0.0,
        }
    }

    /// The track shown: the result if any, else the input.
    #[must_use]
    pub fn shown(&self) -> Option<&Track> {
        self.result.as_ref().map(|r| &r.track).or(self.input_track.as_deref())
    }

    /// Ends the current condition edit: the conditions it started from go on the undo stack
    /// (when they differ from `now`).
    pub fn commit_edit(&mut self, now: &ConditionsUi) {
        if let Some(base) = self.edit_base.take().filter(|b| b != now) {
            self.undo.push(base);
            if self.undo.len() > MAX_UNDO {
                self.undo.remove(0);
            }
        }
    }

    /// Whether opening something else would lose a result that was not exported.
    #[must_use]
    pub fn would_discard(&self) -> bool {
        self.result.is_some() && !self.result_exported
    }

    /// Whether a job runs.
    #[must_use]
    pub fn busy(&self) -> bool {
        self.job.is_some()
    }

    /// Adds a message for the user (the last few are kept).
    pub fn error(&mut self, e: impl std::fmt::Display) {
        self.errors.push(e.to_string());
        if self.errors.len() > MAX_ERRORS {
            self.errors.remove(0);
        }
    }

    /// A callback that wakes the UI (for the job's worker thread; does nothing without a
    /// window).
    #[must_use]
    pub fn repaint_callback(&self) -> Arc<dyn Fn() + Send + Sync> {
        let ctx = self.repaint.clone();
        Arc::new(move || {
            if let Some(c) = &ctx {
                c.request_repaint();
            }
        })
    }
}
