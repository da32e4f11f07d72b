//! The io crate's error type.

use std::path::PathBuf;

use thiserror::Error;

/// What can go wrong reading or writing a file. Every variant names the file; those about
/// content name the line and the element or field, and say what to check.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ImportError {
    /// The file could not be read or written.
    #[error("cannot access the file: {source} ({path})")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The XML is not well formed.
    #[error("malformed XML: {message} ({path})")]
    Xml {
        /// The file.
        path: PathBuf,
        /// The parser's message (it includes line and column).
        message: String,
    },
    /// An element Sinew does not support and that would change the physics if skipped.
    #[error("line {line}: unsupported element <{element}> `{name}`: {hint} ({path})")]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u32,
        /// The XML tag.
        element: String,
        /// Its `name` attribute (empty if none).
        name: String,
        /// What Sinew supports instead.
        hint: String,
    },
    /// A required child element or attribute is missing.
    #[error("line {line}: <{element}> `{name}` has no <{field}> ({path})")]
    Missing {
        /// The file.
        path: PathBuf,
        /// 1-based line of the element missing the field.
        line: u32,
        /// The element's tag.
        element: String,
        /// Its name attribute.
        name: String,
        /// The missing field.
        field: String,
    },
    /// A value that is not a number, a NaN/inf, or the wrong count of numbers.
    #[error("line {line}: <{field}> of <{element}> `{name}`: {problem} (found `{text}`) ({path})")]
    InvalidValue {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u32,
        /// The owning element's tag.
        element: String,
        /// Its name attribute.
        name: String,
        /// The field.
        field: String,
        /// The offending text.
        text: String,
        /// What was expected.
        problem: String,
    },
    /// A reference to a body, frame or coordinate that does not exist in the file.
    #[error("line {line}: <{element}> `{name}` refers to unknown {kind} `{target}` ({path})")]
    UnknownReference {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u32,
        /// The referring element's tag.
        element: String,
        /// Its name.
        name: String,
        /// "body", "frame", "coordinate".
        kind: &'static str,
        /// The name that was not found.
        target: String,
    },
    /// The content parsed but the model is invalid.
    #[error("invalid model: {source} ({path})")]
    Model {
        /// The file.
        path: PathBuf,
        /// The model error.
        source: sinew_model::ModelError,
    },
    /// The project's JSON format failed to parse.
    #[error("line {line}, column {column}: {message} ({path})")]
    Json {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// A CSV/table file is malformed.
    #[error("line {line}: {message} ({path})")]
    Table {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// An OpenSim motion or storage file (`.mot`, `.sto`) is malformed or disagrees with its
    /// header.
    #[error("line {line}{}: {message} ({path})", column_note(.column))]
    Motion {
        /// The file.
        path: PathBuf,
        /// 1-based line (the label line for problems with a whole column).
        line: usize,
        /// The column label the problem is about, if any.
        column: Option<String>,
        /// What is wrong and what to check.
        message: String,
    },
    /// A BVH motion-capture file is malformed (hierarchy or motion section).
    #[error("line {line}: {message} ({path})")]
    Bvh {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong and what to check.
        message: String,
    },
    /// A time outside the range that a data file covers (no extrapolation is done).
    #[error("time {time} s lies outside the data's time range [{first}, {last}] s ({path})")]
    OutOfRange {
        /// The data file.
        path: PathBuf,
        /// The requested time \[s\].
        time: f64,
        /// The first time of the data \[s\].
        first: f64,
        /// The last time of the data \[s\].
        last: f64,
    },
}

/// `, column `name`` for messages about a column, nothing otherwise.
fn column_note(column: &Option<String>) -> String {
    column.as_ref().map(|c| format!(", column `{c}`")).unwrap_or_default()
}
