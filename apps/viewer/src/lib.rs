//! # sinew-viewer
//!
//! The desktop face of Sinew: an eframe/egui application with a wgpu 3D view, running on the
//! facade library (`sinew`); the viewer holds no physics.
//!
//! - [`app`]: persisted [`settings::Settings`] apart from runtime state, panels that take a
//!   read-only [`app::ViewCtx`] and return [`app::Command`]s applied in [`app::App::apply`];
//! - [`job`]: the transformation on a named worker thread, reporting over a bounded channel;
//! - [`scene`]: the frame's vertices on the CPU (FK, muscle polylines, overlays), shared by the
//!   window, `--screenshot` and the bench; [`render`]: the GPU side, created once;
//! - [`data`]: opening motions and models, playback tracks, exports.
//!
//! ```
//! // Build one frame of the embedded walk without a window.
//! let app = sinew_viewer::app::App::with_settings(Default::default(), None);
//! let track = app.state.shown().unwrap();
//! assert_eq!(track.model.nmuscles(), 92);
//! ```

pub mod app;
pub mod camera;
pub mod data;
pub mod job;
pub mod panels;
pub mod render;
pub mod scene;
pub mod screenshot;
pub mod settings;

pub use app::App;
