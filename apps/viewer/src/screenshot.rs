//! `sinew-viewer --screenshot`: one frame rendered offscreen with the viewer's scene code.

use std::path::Path;
use std::time::Duration;

use anyhow::{Context, Result, bail};

use crate::app::{App, build_frame};
use crate::command::Command;
use crate::render::uniforms;
use crate::scene::{SceneBuffers, SkeletonScene};
use crate::settings::Settings;

/// What to render.
#[derive(Debug, Clone, PartialEq)]
pub struct ScreenshotOptions {
    /// Motion name or path.
    pub motion: String,
    /// Model name or path.
    pub model: String,
    /// Time \[s\].
    pub time: f64,
    /// Image size in pixels.
    pub size: [u32; 2],
    /// Backends to use (`None`: `WGPU_BACKEND`, else any).
    pub backends: Option<egui_wgpu::wgpu::Backends>,
    /// Run a short transformation first (`Some(conditions JSON file)` or the panel's defaults
    /// with the right leg at 30 % when the string is empty); the result is drawn with its ghost.
    pub transform: Option<String>,
    /// The camera's yaw about the vertical \[deg\] (0: looking along −z at the body's right
    /// side; 90: from the front of a body walking along +x), or the viewer's default.
    pub yaw_deg: Option<f32>,
}

impl Default for ScreenshotOptions {
    fn default() -> Self {
        Self {
            motion: "walk".into(),
            model: "gait2392".into(),
            time: 0.5,
            size: [960, 640],
            backends: None,
            transform: None,
            yaw_deg: None,
        }
    }
}

/// Renders the frame to an image.
///
/// # Errors
/// Files that do not open, a failed transformation, no GPU adapter.
pub fn screenshot(options: &ScreenshotOptions) -> Result<image::RgbaImage> {
    let mut app = App::with_settings(Settings::default(), None);
    app.state.errors.clear();
    app.open_motion(&options.motion, &options.model);
    if let Some(e) = app.state.errors.first() {
        bail!("{e}");
    }
    if let Some(conditions) = &options.transform {
        let mut c = app.settings.conditions.clone();
        if conditions.is_empty() {
            for (name, f) in &mut c.strength {
                if name == "right_leg" {
                    *f = 0.3;
                }
            }
        } else {
            let text = sinew::io::read_text(std::path::Path::new(conditions), sinew::io::MAX_INPUT_BYTES)?;
            let parsed = sinew::transform::Conditions::from_json(&text, std::path::Path::new(conditions))?;
            c = crate::settings::ConditionsUi::from_conditions(&parsed);
        }
        app.apply(Command::SetConditions(c));
        app.apply(Command::Transform);
        while app.state.busy() {
            app.poll_job(None, Duration::from_millis(50));
            std::thread::sleep(Duration::from_millis(20));
        }
        if let Some(e) = app.state.errors.first() {
            bail!("{e}");
        }
    }
    let track = app.state.shown().context("nothing to draw")?;
    let mut main = SkeletonScene::new(track.model.clone());
    let mut ghost = app.state.input.as_ref().map(|i| SkeletonScene::new(i.model.clone()));
    let mut buffers = SceneBuffers::default();
    let target =
        build_frame(&mut buffers, &app.state, &app.settings.view, Some(&mut main), ghost.as_mut(), options.time);
    let aspect = options.size[0] as f32 / options.size[1].max(1) as f32;
    let mut camera = app.settings.view.camera;
    if let Some(yaw) = options.yaw_deg {
        camera.yaw = yaw.to_radians();
    }
    let u = uniforms(&camera, target, aspect, app.state.gravity_tilt());
    crate::render::render_offscreen_on(&buffers, &u, options.size, options.backends)
}

/// Renders and writes a PNG.
///
/// # Errors
/// As [`screenshot`], or a failed write.
pub fn write_screenshot(options: &ScreenshotOptions, out: &Path) -> Result<()> {
    let image = screenshot(options)?;
    image.save(out).with_context(|| format!("writing {}", out.display()))
}
