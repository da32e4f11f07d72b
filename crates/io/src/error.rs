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
    /// An input path that is not a regular file (a directory, device, pipe or socket): reading
    /// it could block or never end (`/dev/zero`).
    #[error("not a regular file ({kind}): expected a data file ({path})")]
    NotAFile {
        /// The path.
        path: PathBuf,
        /// What it is instead: "a directory", "a character device", ….
        kind: &'static str,
    },
    /// An input file larger than the reader accepts.
    #[error("the file is {size} bytes, more than the limit of {limit} bytes ({path})")]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size \[bytes\] (at least this much, for a file that grew while being read).
        size: u64,
        /// The limit \[bytes\] (see [`crate::MAX_INPUT_BYTES`]).
        limit: u64,
    },
    /// Data in memory that cannot be stored or written: a NaN or infinite value (for example
    /// torques computed from absurd inputs), times that do not strictly increase, a label that
    /// is empty, repeated or holds a tab or line break, or shapes that disagree.
    #[error("{}{message} ({})", data_location(.column, .row, .value), .path.as_ref().map_or_else(|| "in memory".to_owned(), |p| p.display().to_string()))]
    InvalidData {
        /// The file being written, or `None` for data checked in memory
        /// ([`crate::Storage::try_new`]).
        path: Option<PathBuf>,
        /// The column label (a storage) or `joint channel` (a BVH clip), when the problem is
        /// in one column.
        column: Option<String>,
        /// The 0-based row (a storage's sample, a BVH frame), when the problem is in one row.
        row: Option<usize>,
        /// The offending number, if the problem is a number.
        value: Option<f64>,
        /// What is wrong.
        message: String,
    },
}

/// `row 3, column `knee`, value NaN: ` (the parts that are known) for [`ImportError::InvalidData`].
fn data_location(column: &Option<String>, row: &Option<usize>, value: &Option<f64>) -> String {
    let mut parts = Vec::new();
    if let Some(r) = row {
        parts.push(format!("row {r}"));
    }
    if let Some(c) = column {
        parts.push(format!("column `{c}`"));
    }
    if let Some(v) = value {
        parts.push(format!("value {v}"));
    }
    if parts.is_empty() { String::new() } else { parts.join(", ") + ": " }
}

/// `, column `name`` for messages about a column, nothing otherwise.
fn column_note(column: &Option<String>) -> String {
    column.as_ref().map(|c| format!(", column `{c}`")).unwrap_or_default()
}
