//! Atomic file replacement: a writer either leaves the complete new file at the target path
//! or leaves the target as it was (a crash, a full disk or a failed write never leaves a
//! truncated file where the old one was).

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::ImportError;

/// Distinguishes the temporary files of concurrent writes from one process.
static COUNTER: AtomicU64 = AtomicU64::new(0);

/// Writes `bytes` to `path` atomically: into a new temporary file in the same directory
/// (`.{file name}.sinew-tmp-{pid}-{counter}`, created exclusively), flushed and synced to disk,
/// then renamed onto `path` (replacing an existing file). On any error the temporary file is
/// removed and the target is untouched.
///
/// ```
/// let dir = std::env::temp_dir().join(format!("sinew_atomic_doc_{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let file = dir.join("out.txt");
/// sinew_io::write_atomic(&file, b"first").unwrap();
/// sinew_io::write_atomic(&file, b"second").unwrap();
/// assert_eq!(std::fs::read(&file).unwrap(), b"second");
/// std::fs::remove_dir_all(&dir).unwrap();
/// ```
///
/// # Errors
/// [`ImportError::Io`] naming the target `path` if the temporary file cannot be created,
/// written or synced, or the rename fails (for example a missing or read-only directory), or
/// if `path` has no file name.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ImportError> {
    let io = |source: std::io::Error| ImportError::Io { path: path.to_owned(), source };
    let Some(file_name) = path.file_name() else {
        return Err(io(std::io::Error::new(std::io::ErrorKind::InvalidInput, "the path has no file name")));
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_owned(),
        _ => PathBuf::from("."),
    };
    let mut temp_name = std::ffi::OsString::from(".");
    temp_name.push(file_name);
    temp_name.push(format!(".sinew-tmp-{}-{}", std::process::id(), COUNTER.fetch_add(1, Ordering::Relaxed)));
    let temp = dir.join(temp_name);
    let mut file = std::fs::OpenOptions::new().write(true).create_new(true).open(&temp).map_err(io)?;
    // Keep an existing target's permissions (best effort).
    if let Ok(meta) = std::fs::metadata(path) {
        let _ = file.set_permissions(meta.permissions());
    }
    let written = file.write_all(bytes).and_then(|()| file.flush()).and_then(|()| file.sync_all());
    drop(file);
    let result = written.and_then(|()| std::fs::rename(&temp, path));
    if let Err(source) = result {
        let _ = std::fs::remove_file(&temp);
        return Err(io(source));
    }
    // Make the rename itself durable where directories can be synced (best effort).
    #[cfg(unix)]
    if let Ok(d) = std::fs::File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(())
}
