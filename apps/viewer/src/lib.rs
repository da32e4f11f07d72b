//! # sinew-viewer
//!
//! The desktop face of Sinew: an eframe/egui application with a wgpu 3D view, running on the
//! facade library (`sinew`); the viewer holds no physics.
//!
//! - [`app`]: persisted [`settings::Settings`] apart from the runtime [`state::Runtime`];
//!   [`panels`] take a read-only [`command::ViewCtx`] and return [`command::Command`]s, applied
//!   in [`app::App::apply`] (dependencies run one way: `app` → `panels` → `command`);
//! - [`job`]: the transformation on a named worker thread, reporting over a bounded channel;
//! - [`scene`]: the frame's vertices on the CPU (FK, muscle polylines, overlays), shared by the
//!   window, `--screenshot` and the bench; [`render`]: the GPU side, created once;
//! - [`data`]: opening motions (the facade's `sinew::input`) and models, playback tracks,
//!   exports (the facade's `sinew::output`).
//!
//! ```
//! // Build one frame of the embedded walk without a window.
//! let app = sinew_viewer::app::App::with_settings(Default::default(), None);
//! let track = app.state.shown().unwrap();
//! assert_eq!(track.model.nmuscles(), 92);
//! ```

pub mod app;
pub mod camera;
pub mod command;
pub mod data;
pub mod file_dialog;
pub mod job;
pub mod panels;
pub mod render;
pub mod scene;
pub mod screenshot;
pub mod settings;
pub mod state;

pub use app::App;
