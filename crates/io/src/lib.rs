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

mod atomic;
pub mod bvh;
mod error;
pub mod external_loads;
pub mod glb;
pub mod json;
pub mod osim;
pub mod storage;
pub mod table;
mod xml;

pub use atomic::write_atomic;
pub use bvh::{Bvh, BvhJoint, BvhPose, Channel, bvh_to_string, parse_bvh, read_bvh, write_bvh};
pub use error::ImportError;
pub use external_loads::{AppliedLoad, ExternalLoads, read_external_loads};
pub use json::{model_from_json, model_to_json, read_model_json, write_model_json};
pub use osim::{OsimImport, parse_osim, read_osim};
pub use storage::{Storage, StorageExtent, read_storage, read_storage_span, write_storage};

use std::io::Read as _;
use std::path::Path;

use sinew_model::ModelSpec;

/// The largest input file the readers accept \[bytes\]: 512 MiB. Motion, model and load files
/// are far smaller (a 30-minute, 120 Hz, 100-column `.mot` is about 300 MB); the limit keeps a
/// wrong path (a disk image, `/dev/zero`) from exhausting memory.
pub const MAX_INPUT_BYTES: u64 = 512 * 1024 * 1024;

/// Reads a UTF-8 text file of at most `limit` bytes (the readers use [`MAX_INPUT_BYTES`]).
/// Directories, devices (`/dev/zero`), pipes and sockets are refused before they are opened;
/// a file that grows past the limit while being read is refused too, having read at most
/// `limit + 1` bytes.
///
/// # Errors
/// [`ImportError::NotAFile`] for a path that is not a regular file (after following
/// symbolic links), [`ImportError::TooLarge`] for a file above `limit` bytes (naming its size
/// and the limit), [`ImportError::Io`] if it cannot be read or is not UTF-8.
pub fn read_text(path: &Path, limit: u64) -> Result<String, ImportError> {
    let io = |source: std::io::Error| ImportError::Io { path: path.to_owned(), source };
    let (file, len) = open_checked(path, limit)?;
    #[allow(clippy::cast_possible_truncation)]
    let mut bytes = Vec::with_capacity(len.min(limit) as usize);
    file.take(limit.saturating_add(1)).read_to_end(&mut bytes).map_err(io)?;
    let read = bytes.len() as u64;
    if read > limit {
        return Err(ImportError::TooLarge { path: path.to_owned(), size: read, limit });
    }
    String::from_utf8(bytes).map_err(|e| io(std::io::Error::new(std::io::ErrorKind::InvalidData, e)))
}

/// Opens `path` for reading after the checks of [`read_text`] (a regular file of at most
/// `limit` bytes, checked before and after opening); returns the file and its length.
///
/// # Errors
/// As [`read_text`], except the UTF-8 check (nothing is read yet).
pub(crate) fn open_checked(path: &Path, limit: u64) -> Result<(std::fs::File, u64), ImportError> {
    let io = |source: std::io::Error| ImportError::Io { path: path.to_owned(), source };
    let check = |meta: &std::fs::Metadata| -> Result<(), ImportError> {
        if !meta.is_file() {
            return Err(ImportError::NotAFile { path: path.to_owned(), kind: file_kind(&meta.file_type()) });
        }
        if meta.len() > limit {
            return Err(ImportError::TooLarge { path: path.to_owned(), size: meta.len(), limit });
        }
        Ok(())
    };
    // Check the path before opening it (opening a FIFO blocks), and the opened file again.
    check(&std::fs::metadata(path).map_err(io)?)?;
    let file = std::fs::File::open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    check(&meta)?;
    Ok((file, meta.len()))
}

/// What a non-regular file is, for [`ImportError::NotAFile`].
fn file_kind(t: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt as _;
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_fifo() {
            return "a named pipe";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() { "a directory" } else { "not a regular file" }
}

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

/// The embedded full-body model file (see `assets/models/CREDITS.md`).
pub const FULLBODY_JSON: &str = include_str!("../../../assets/models/fullbody.json");

/// Sinew's full-body model: gait2392's legs and trunk with two muscle-driven arms (arm26's
/// geometry, muscles and wrapping, mirrored for the left arm; de Leva's segment mass
/// properties), 31 coordinates and 104 muscles, as built by
/// [`sinew_model::fullbody::with_arms`] and embedded in the library.
///
/// Credit (CC BY 3.0): gait2392 as [`gait2392`]; arm26 by the OpenSim team (Reinbolt, Seth,
/// Habib, Hamner) after Holzbaur; de Leva (1996); see [`ModelSpec::credits`].
///
/// # Panics
/// Never in a released build: the embedded file is checked by the crate's tests.
#[must_use]
pub fn fullbody() -> ModelSpec {
    model_from_json(FULLBODY_JSON, Path::new("assets/models/fullbody.json"))
        .expect("the embedded full-body model is valid")
}

/// Loads a model from a path (`.osim` or the project's `.json`) or the word `gait2392` or
/// `fullbody` (the embedded models). The
/// file is read with [`read_text`] (regular files of at most [`MAX_INPUT_BYTES`]).
///
/// # Errors
/// [`ImportError`] for unreadable, non-regular, too large or invalid files, or an unknown
/// extension.
pub fn load_model(name_or_path: &str) -> Result<ModelSpec, ImportError> {
    match name_or_path {
        "gait2392" => return Ok(gait2392()),
        "fullbody" => return Ok(fullbody()),
        _ => {}
    }
    let path = Path::new(name_or_path);
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("osim") => parse_osim(&read_text(path, MAX_INPUT_BYTES)?, path).map(|i| i.spec),
        Some("json") => model_from_json(&read_text(path, MAX_INPUT_BYTES)?, path),
        _ => Err(ImportError::Table {
            path: path.to_owned(),
            line: 0,
            message: "unknown model format: expected `gait2392`, `fullbody`, a .osim or a Sinew .json model file"
                .to_owned(),
        }),
    }
}
