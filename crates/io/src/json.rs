//! The project's own model format: the [`ModelSpec`] as JSON inside a small envelope.
//!
//! ```json
//! { "format": "sinew-model", "version": 1, "model": { ...ModelSpec... } }
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};
use sinew_model::ModelSpec;

use crate::ImportError;

/// The `format` tag of Sinew model files.
pub const MODEL_FORMAT: &str = "sinew-model";
/// The current version of the format.
pub const MODEL_FORMAT_VERSION: u32 = 1;

#[derive(Serialize, Deserialize)]
struct Envelope<T> {
    format: String,
    version: u32,
    model: T,
}

/// Serializes a model to the project's JSON format (pretty-printed).
#[must_use]
pub fn model_to_json(spec: &ModelSpec) -> String {
    let env = Envelope { format: MODEL_FORMAT.to_owned(), version: MODEL_FORMAT_VERSION, model: spec };
    serde_json::to_string_pretty(&env).expect("a ModelSpec always serializes")
}

/// Parses the project's JSON format and validates the model (`path` for messages).
///
/// # Errors
/// [`ImportError::Json`] with line and column, or [`ImportError::Model`] for an invalid model.
pub fn model_from_json(text: &str, path: &Path) -> Result<ModelSpec, ImportError> {
    let json_err = |e: serde_json::Error| ImportError::Json {
        path: path.to_owned(),
        line: e.line(),
        column: e.column(),
        message: e.to_string(),
    };
    let env: Envelope<ModelSpec> = serde_json::from_str(text).map_err(json_err)?;
    if env.format != MODEL_FORMAT {
        return Err(ImportError::Json {
            path: path.to_owned(),
            line: 1,
            column: 1,
            message: format!("format is `{}`, expected `{MODEL_FORMAT}`", env.format),
        });
    }
    if env.version > MODEL_FORMAT_VERSION {
        return Err(ImportError::Json {
            path: path.to_owned(),
            line: 1,
            column: 1,
            message: format!("format version {} is newer than this Sinew ({MODEL_FORMAT_VERSION})", env.version),
        });
    }
    env.model.compile().map_err(|source| ImportError::Model { path: path.to_owned(), source })?;
    Ok(env.model)
}

/// Reads a model file in the project's format.
///
/// # Errors
/// As [`model_from_json`], or [`ImportError::Io`].
pub fn read_model_json(path: &Path) -> Result<ModelSpec, ImportError> {
    // Bounded: a device, a pipe or an oversized file is refused, not read forever.
    let text = crate::read_text(path, crate::MAX_INPUT_BYTES)?;
    model_from_json(&text, path)
}

/// Writes a model file in the project's format.
///
/// # Errors
/// [`ImportError::Io`].
pub fn write_model_json(spec: &ModelSpec, path: &Path) -> Result<(), ImportError> {
    crate::write_atomic(path, (model_to_json(spec) + "\n").as_bytes())
}
