//! Bad output folders for `stereo-synth` (issue 10, item 2): an existing set's ground truth
//! is never replaced without `--force`, and `--out` never replaces an input.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use std::path::Path;
use std::process::{Command, Output};

fn tool() -> Command {
    Command::new(env!("CARGO_BIN_EXE_stereo-synth"))
}

fn pair(out: &Path, extra: &[&str]) -> Output {
    tool()
        .args(["pair", "--size", "64x48", "--focal-px", "60", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn issue_10_pair_onto_an_existing_set_is_refused_unless_forced() {
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("set");
    let o = pair(&set, &["--seed", "3"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let scene = std::fs::read(set.join("scene.toml")).unwrap();
    let truth = std::fs::read(set.join("disparity.pfm")).unwrap();
    let o = pair(&set, &["--seed", "4"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("--out") && e.contains("ground truth") && e.contains("--force"),
        "{e}"
    );
    assert_eq!(std::fs::read(set.join("scene.toml")).unwrap(), scene);
    assert_eq!(std::fs::read(set.join("disparity.pfm")).unwrap(), truth);
    let o = pair(&set, &["--seed", "4", "--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_ne!(std::fs::read(set.join("disparity.pfm")).unwrap(), truth);
}

#[test]
fn issue_10_out_never_replaces_its_own_config() {
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("set");
    assert!(pair(&set, &[]).status.success());
    let scene = std::fs::read(set.join("scene.toml")).unwrap();
    let cfg = set.join("scene.toml");
    let o = pair(&set, &["--force", "--config", cfg.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("would replace the input --config"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read(set.join("scene.toml")).unwrap(), scene);
}

#[test]
fn another_tools_output_folder_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("disparity_color.png"), b"x").unwrap();
    let o = pair(dir.path(), &[]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("stereo-depth's outputs"), "{}", stderr(&o));
}

#[test]
fn an_output_that_is_a_file_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("not-a-dir");
    std::fs::write(&file, b"x").unwrap();
    let o = pair(&file, &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("is a file; --out takes a folder"),
        "{}",
        stderr(&o)
    );
}

/// Issue 10, item 8: a non-UTF-8 `--out` (a path only created and written) is taken as it is.
#[cfg(unix)]
#[test]
fn issue_10_a_non_utf8_out_folder_is_taken() {
    use std::ffi::OsStr;
    use std::os::unix::ffi::OsStrExt;
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join(OsStr::from_bytes(b"set-\xff"));
    let o = pair(&set, &["--seed", "3"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(set.join("scene.toml").is_file());
    assert!(set.join("disparity.pfm").is_file());
}
