//! # sinew-io
//!
//! File formats for Sinew: OpenSim `.osim` import ([`read_osim`]), the project's own JSON
//! model format ([`read_model_json`], [`write_model_json`]), small CSV tables, and the embedded
//! default model ([`gait2392`]), converted from OpenSim's gait2392 by this crate's importer.
//!
//! ```
//! let spec = sinew_io::gait2392();
//! let model = spec.compile().unwrap();
//! assert_eq!(model.nq(), 23);
//! assert_eq!(model.nmuscles(), 92);
//! ```

// Errors are cold and carry file, line and element context; boxing them buys nothing.
#![allow(clippy::result_large_err)]

pub mod bvh;
mod error;
pub mod external_loads;
pub mod glb;
pub mod json;
pub mod osim;
pub mod storage;
pub mod table;
mod xml;

pub use bvh::{Bvh, BvhJoint, BvhPose, Channel, bvh_to_string, parse_bvh, read_bvh, write_bvh};
pub use error::ImportError;
pub use external_loads::{AppliedLoad, ExternalLoads, read_external_loads};
pub use json::{model_from_json, model_to_json, read_model_json, write_model_json};
pub use osim::{OsimImport, parse_osim, read_osim};
pub use storage::{Storage, read_storage, write_storage};

use std::path::Path;

use sinew_model::ModelSpec;

/// The embedded default model file (see `assets/models/CREDITS.md`).
pub const GAIT2392_JSON: &str = include_str!("../../../assets/models/gait2392.json");

/// OpenSim's gait2392 (Delp et al. 1990; Anderson & Pandy; Thelen; Seth), 23 coordinates and
/// 92 Thelen 2003 muscles, as converted into the project's format and embedded in the library.
///
/// Credit (CC BY 3.0): Delp S.L., Loan J.P., Hoy M.G., Zajac F.E., Topp E.L., Rosen J.M.,
/// Thelen D.G., Anderson F.C., Seth A.; see [`ModelSpec::credits`].
///
/// # Panics
/// Never in a released build: the embedded file is checked by the crate's tests.
#[must_use]
pub fn gait2392() -> ModelSpec {
    model_from_json(GAIT2392_JSON, Path::new("assets/models/gait2392.json"))
        .expect("the embedded gait2392 model is valid")
}

/// Loads a model from a path (`.osim` or the project's `.json`) or the word `gait2392`.
///
/// # Errors
/// [`ImportError`] for unreadable or invalid files, or an unknown extension.
pub fn load_model(name_or_path: &str) -> Result<ModelSpec, ImportError> {
    if name_or_path == "gait2392" {
        return Ok(gait2392());
    }
    let path = Path::new(name_or_path);
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("osim") => read_osim(path).map(|i| i.spec),
        Some("json") => read_model_json(path),
        _ => Err(ImportError::Table {
            path: path.to_owned(),
            line: 0,
            message: "unknown model format: expected `gait2392`, a .osim or a Sinew .json model file".to_owned(),
        }),
    }
}
