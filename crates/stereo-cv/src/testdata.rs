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

/// Environment variable that lets a machine without the shared data run the rest of the
/// suite: when it is set (to anything but empty or `0`), tests that need the data skip
/// instead of failing, and `scripts/test.sh` says so in its summary.
pub const SKIP_VAR: &str = "STEREO_SKIP_SHARED_DATA";

/// True when [`SKIP_VAR`] asks to skip tests that need the shared data.
pub fn skipping_allowed() -> bool {
    std::env::var_os(SKIP_VAR).is_some_and(|v| !v.is_empty() && v != "0")
}

/// The shared data folder, or `sub` inside it, for a test that needs it.
///
/// When it is missing the test fails (panics with the folder it looked for and how to point
/// at the data), so that a green run means every test ran; only with [`SKIP_VAR`] set does it
/// print why and return `None`, for the test to return early.
pub fn require(sub: &str) -> Option<PathBuf> {
    let dir = shared_data_dir().join(sub);
    if dir.exists() {
        return Some(dir);
    }
    let msg = format!(
        "shared stereo data not found at {} (set {ENV_VAR} to its folder, or {SKIP_VAR}=1 to skip the tests that need it)",
        dir.display()
    );
    if skipping_allowed() {
        eprintln!("skipping ({SKIP_VAR} is set): {msg}");
        return None;
    }
    panic!("{msg}");
}
