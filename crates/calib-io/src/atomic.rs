//! Output files written whole or not at all: a temporary file in the same folder, flushed,
//! given the usual `rw-r--r--` mode and renamed over the target. On error the previous
//! file (if any) is untouched and the temporary file is removed.

use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Write `bytes` to `path` atomically (the folder is created when missing).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), std::io::Error> {
    with_atomic_file(path, |file| file.write_all(bytes), |_, e| e)
}

/// Create `path` through a temporary file handed to `fill`; renamed into place only when
/// `fill` succeeds. `io_error` turns a failure of the file handling itself (with the path it
/// concerns) into the caller's error type, so that the caller can name the file.
pub fn with_atomic_file<E, F, M>(path: &Path, fill: F, io_error: M) -> Result<(), E>
where
    F: FnOnce(&mut std::fs::File) -> Result<(), E>,
    M: Fn(PathBuf, std::io::Error) -> E,
{
    let dir = parent_dir(path);
    std::fs::create_dir_all(&dir).map_err(|e| io_error(dir.clone(), e))?;
    let mut tmp = tempfile::Builder::new()
        .prefix(".partial-")
        .tempfile_in(&dir)
        .map_err(|e| io_error(dir.clone(), e))?;
    fill(tmp.as_file_mut())?;
    tmp.as_file_mut()
        .flush()
        .map_err(|e| io_error(path.to_path_buf(), e))?;
    // Temporary files are created owner-only; outputs get the usual rw-r--r--.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644))
            .map_err(|e| io_error(path.to_path_buf(), e))?;
    }
    tmp.persist(path)
        .map_err(|e| io_error(path.to_path_buf(), e.error))?;
    Ok(())
}

/// The folder `path` is in (`.` for a bare file name).
pub fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}
