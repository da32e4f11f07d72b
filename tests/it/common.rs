//! Helpers shared by the integration tests.

use std::path::{Path, PathBuf};

use sinew::io::table::{Table, read_csv};
use sinew::model::Model;

/// `tests/golden/<name>`.
pub fn golden(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden").join(name)
}

/// `../shared/data/<rel>` if the shared data is present, otherwise `None` after printing that
/// the test is skipped (a user's fresh clone) — or a panic when `CI` is set (CI must have it).
pub fn shared(rel: &str, test: &str) -> Option<PathBuf> {
    crate::shared_data::require_shared(Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data").join(rel), test)
}

pub fn table(name: &str) -> Table {
    read_csv(&golden(name)).unwrap_or_else(|e| panic!("{e}"))
}

/// The tolerance scale from `SINEW_TOL_SCALE` (default 1).
pub fn tol_scale() -> f64 {
    std::env::var("SINEW_TOL_SCALE").ok().and_then(|s| s.parse().ok()).unwrap_or(1.0)
}

/// Tracks the largest residual of one quantity and checks it against a tolerance.
pub struct Residual {
    name: String,
    tol: f64,
    max: f64,
    at: String,
    count: usize,
}

impl Residual {
    pub fn new(name: &str, tol: f64) -> Self {
        Self { name: name.to_owned(), tol, max: 0.0, at: String::new(), count: 0 }
    }

    pub fn add(&mut self, ours: f64, theirs: f64, at: impl FnOnce() -> String) {
        let r = (ours - theirs).abs();
        self.count += 1;
        if r > self.max || r.is_nan() {
            self.max = if r.is_nan() { f64::INFINITY } else { r };
            self.at = format!("{} (ours {ours:e}, OpenSim {theirs:e})", at());
        }
    }

    /// Prints the residual and asserts it (unless `SINEW_TOL_SCALE=0`).
    pub fn check(&self) {
        let scale = tol_scale();
        println!(
            "{}: max |residual| {:.3e} over {} values (tolerance {:.1e}) at {}",
            self.name,
            self.max,
            self.count,
            self.tol * scale,
            self.at
        );
        assert!(self.count > 0, "{}: nothing compared", self.name);
        if scale > 0.0 {
            assert!(
                self.max <= self.tol * scale,
                "{}: residual {:e} > {:e} at {}",
                self.name,
                self.max,
                self.tol * scale,
                self.at
            );
        }
    }
}

/// Poses `pose_id,<coordinates...>` from a golden file.
pub fn poses(model: &Model, name: &str) -> Vec<(String, Vec<f64>)> {
    sinew::output::tables::read_poses(model, &table(name)).unwrap_or_else(|e| panic!("{e}"))
}

/// The `sinew` command-line program of this build.
pub fn sinew() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_sinew"))
}
