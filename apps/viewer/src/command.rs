//! What the panels see and what they ask for: the read-only [`ViewCtx`] they take and the
//! [`Command`]s they return, which `App::apply` carries out. The app and the panels both
//! import this module and the panels never import the app, so dependencies run one way:
//! `app` → `panels` → `command` → `state`, `settings`, `data`.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use crate::data::{ExportKind, Track};
use crate::scene::SceneBuffers;
use crate::settings::{ConditionsUi, JobSettings, Playback, Settings, ViewSettings};
use crate::state::Runtime;

/// Read-only view of the app for the panels.
pub struct ViewCtx<'a> {
    /// Settings.
    pub settings: &'a Settings,
    /// Runtime state.
    pub state: &'a Runtime,
    /// The frame's 3D scene (when the GPU is available), filled in place every frame and shared
    /// with the paint callback (no per-frame allocation once the buffers have grown).
    pub scene: Option<Arc<Mutex<SceneBuffers>>>,
    /// The frame's camera target \[m\].
    pub target: glam::Vec3,
}

impl ViewCtx<'_> {
    /// The track shown (the result if any, else the input).
    #[must_use]
    pub fn shown(&self) -> Option<&Track> {
        self.state.shown()
    }
}

/// What the panels ask for.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// Open a motion or model by name or path.
    Open(String),
    /// New conditions from the panel.
    SetConditions(ConditionsUi),
    /// New optimizer settings.
    SetJob(JobSettings),
    /// New view settings (camera, overlays, ghost, plotted joint).
    SetView(ViewSettings),
    /// Playback speed and loop.
    SetPlayback(Playback),
    /// Start the transformation.
    Transform,
    /// Go on optimizing the shown result from its last iterate (its conditions and window).
    KeepOptimizing,
    /// Cancel it.
    Cancel,
    /// Play or pause.
    TogglePlay,
    /// Go to a time \[s\].
    Seek(f64),
    /// Step by frames.
    Step(i64),
    /// Camera back to its default.
    ResetView,
    /// Export the shown motion.
    Export(ExportKind, PathBuf),
    /// Save the session (motion, model, conditions) as JSON.
    SaveSession(PathBuf),
    /// Load a session.
    LoadSession(PathBuf),
    /// Clear the error messages.
    DismissErrors,
    /// Undo the last change of the conditions.
    Undo,
    /// Redo the last undone change.
    Redo,
    /// The discard prompt's answer: go on (discard the result) or keep it.
    Discard(bool),
    /// Show the file dialog on a folder (`None`: close it).
    Browse(Option<PathBuf>),
    /// Select an entry of the file dialog.
    BrowseSelect(PathBuf),
}
