//! Where the shared public stereo data lives (calibration sets, Middlebury, KITTI), for tests
//! and benchmarks. One place decides: the `STEREO_DATA` environment variable, or by default
//! `../shared/data` next to the workspace root.

use std::path::PathBuf;

/// Environment variable that points at the shared data folder.
pub const ENV_VAR: &str = "STEREO_DATA";

/// The shared data folder (it may not exist).
pub fn shared_data_dir() -> PathBuf {
    match std::env::var_os(ENV_VAR) {
        Some(p) => PathBuf::from(p),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    }
}

/// The shared data folder, or `sub` inside it, for a test that needs it.
///
/// When it is missing: under CI (`CI` set) this panics so the run fails loudly; on a
/// developer machine it prints why and returns `None` so the test can return early.
pub fn require(sub: &str) -> Option<PathBuf> {
    let dir = shared_data_dir().join(sub);
    if dir.exists() {
        return Some(dir);
    }
    let msg = format!(
        "shared stereo data not found at {} (set {ENV_VAR} to its folder)",
        dir.display()
    );
    if std::env::var_os("CI").is_some() {
        panic!("{msg}");
    }
    eprintln!("skipping: {msg}");
    None
}
