//! `--track-params FILE`: the shipped set given as a file gives the same track as the
//! default, another set is really used, and a bad key or value is refused before any frame
//! is read, naming the file and the key.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::{Path, PathBuf};

use common::*;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn shipped_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/forceps-default.toml")
}

/// Track the drawn video with extra arguments; the CSV text.
fn track(v: &DrawnVideo, csv: &Path, extra: &[&str]) -> String {
    let mut args = vec![
        "--video",
        s(&v.video),
        "--layout",
        s(&v.layout),
        "--bbox",
        &v.bbox,
        "--no-plot",
        "-q",
        "-o",
        s(csv),
    ];
    args.extend_from_slice(extra);
    let (ok, err) = run_tool(&args);
    assert!(ok, "{err}");
    format!(
        "{}{}",
        std::fs::read_to_string(csv).unwrap(),
        read_notes(csv).join("\n")
    )
}

#[test]
fn the_shipped_file_gives_the_default_track_and_another_set_is_used() {
    let dir = tempfile::tempdir().unwrap();
    let v = draw_video(dir.path(), 4, 0.5);
    let default = track(&v, &dir.path().join("default.csv"), &[]);
    let shipped = shipped_file();
    let given = track(
        &v,
        &dir.path().join("given.csv"),
        &["--track-params", s(&shipped)],
    );
    assert_eq!(default, given);
    assert!(default.contains("on a 600x375 tracking image"), "{default}");
    // A set with another tracking width: the run says it tracked on that width.
    let text = std::fs::read_to_string(&shipped)
        .unwrap()
        .replace("width_px = 600", "width_px = 300");
    let narrow = dir.path().join("narrow.toml");
    std::fs::write(&narrow, text).unwrap();
    let csv = track(
        &v,
        &dir.path().join("narrow.csv"),
        &["--track-params", s(&narrow)],
    );
    assert!(csv.contains("on a 300x188 tracking image"), "{csv}");
    // --track-width still overrides the set.
    let csv = track(
        &v,
        &dir.path().join("override.csv"),
        &["--track-params", s(&narrow), "--track-width", "400"],
    );
    assert!(csv.contains("on a 400x250 tracking image"), "{csv}");
}

#[test]
fn a_bad_value_or_key_is_refused_with_the_file_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let v = draw_video(dir.path(), 3, 0.5);
    let shipped = std::fs::read_to_string(shipped_file()).unwrap();
    let cases = [
        (
            shipped.replace("reacquire_min_score = 0.5", "reacquire_min_score = 2.0"),
            vec!["`health.reacquire_min_score` = 2", "-1..=1"],
        ),
        (
            shipped.replace("min_jaw_gap_px = 2.0", "min_jaw_gap_px = 2.0\nmin_jaw_gap = 3.0"),
            vec!["unknown field `min_jaw_gap`"],
        ),
    ];
    for (i, (text, expected)) in cases.iter().enumerate() {
        let file = dir.path().join(format!("bad{i}.toml"));
        std::fs::write(&file, text).unwrap();
        let csv = dir.path().join(format!("bad{i}.csv"));
        let (ok, err) = run_tool(&[
            "--video",
            s(&v.video),
            "--layout",
            s(&v.layout),
            "--bbox",
            &v.bbox,
            "--track-params",
            s(&file),
            "-q",
            "-o",
            s(&csv),
        ]);
        assert!(!ok, "{err}");
        assert!(err.contains(&format!("bad{i}.toml")), "{err}");
        for e in expected {
            assert!(err.contains(e), "expected {e:?} in: {err}");
        }
        assert!(!csv.exists(), "no CSV for a refused parameter set");
    }
}
