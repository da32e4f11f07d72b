//! The viewer as a person uses it: kittest drives the real app (wgpu pinned to GL), plus the
//! offscreen renderer and the export/session paths.

mod gui;
mod offscreen;
mod session;
