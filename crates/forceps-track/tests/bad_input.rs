//! Bad input gives a clear message (file name + what is wrong) and a non-zero exit; rows
//! already computed are kept.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;

use common::*;
use opencv::prelude::*;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn missing_video_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.mp4");
    let csv = dir.path().join("t.csv");
    let (ok, err) = run_tool(&[
        "--video",
        s(&missing),
        "--left-roi",
        "0,0,10,10",
        "--right-roi",
        "10,0,10,10",
        "--bbox",
        "1,1,4,4",
        "-o",
        s(&csv),
    ]);
    assert!(!ok);
    assert!(
        err.contains("nope.mp4") && err.contains("no such video file"),
        "{err}"
    );
    assert!(!csv.exists(), "no CSV for a run that computed nothing");
}

#[test]
fn layout_outside_the_frame_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let v = draw_video(dir.path(), 3, 0.5);
    let csv = dir.path().join("t.csv");
    // The frame is 1300 wide: a right view at x 800..1400 does not fit.
    let (ok, err) = run_tool(&[
        "--video",
        s(&v.video),
        "--left-roi",
        "30,80,600,375",
        "--right-roi",
        "800,80,600,375",
        "--bbox",
        &v.bbox,
        "-o",
        s(&csv),
        "-q",
    ]);
    assert!(!ok);
    assert!(
        err.contains("sbs.mp4") && err.contains("[right]") && err.contains("does not fit"),
        "{err}"
    );
}

#[test]
fn views_of_different_sizes_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let v = draw_video(dir.path(), 3, 0.5);
    let csv = dir.path().join("t.csv");
    let (ok, err) = run_tool(&[
        "--video",
        s(&v.video),
        "--layout",
        s(&v.layout),
        "--right-roi",
        "670,80,590,375",
        "--bbox",
        &v.bbox,
        "-o",
        s(&csv),
        "-q",
    ]);
    assert!(!ok);
    assert!(
        err.contains("600x375") && err.contains("590x375") && err.contains("same size"),
        "{err}"
    );
}

#[test]
fn box_outside_the_image_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let v = draw_video(dir.path(), 3, 0.5);
    let csv = dir.path().join("t.csv");
    let (ok, err) = run_tool(&[
        "--video",
        s(&v.video),
        "--layout",
        s(&v.layout),
        "--bbox",
        "580,10,50,50",
        "-o",
        s(&csv),
        "-q",
    ]);
    assert!(!ok);
    assert!(
        err.contains("--bbox") && err.contains("not inside the 600x375 left image"),
        "{err}"
    );
    assert!(!csv.exists());
}

#[test]
fn video_that_ends_early_keeps_the_rows() {
    let dir = tempfile::tempdir().unwrap();
    let v = draw_video(dir.path(), 6, 0.5);
    let csv = dir.path().join("t.csv");
    let (ok, err) = run_tool(&[
        "--video",
        s(&v.video),
        "--layout",
        s(&v.layout),
        "--bbox",
        &v.bbox,
        "--frames",
        "12",
        "-o",
        s(&csv),
        "-q",
    ]);
    assert!(!ok);
    assert!(
        err.contains("ended after 6 frames") && err.contains("6 rows") && err.contains("t.csv"),
        "{err}"
    );
    let (_, rows) = read_csv(&csv);
    assert_eq!(rows.len(), 6);
    let summary = std::fs::read_to_string(dir.path().join("t.json")).unwrap();
    assert!(summary.contains("ended after 6 frames"), "{summary}");
}

#[test]
fn no_box_and_no_display_asks_for_one() {
    let dir = tempfile::tempdir().unwrap();
    let v = draw_video(dir.path(), 2, 0.5);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_forceps-track"))
        .args([
            "--video",
            s(&v.video),
            "--layout",
            s(&v.layout),
            "-o",
            s(&dir.path().join("t.csv")),
            "-q",
        ])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("give --bbox X,Y,W,H"), "{err}");
}

/// Split the drawn video into left/right image folders (optionally dropping the last right).
fn to_folders(v: &DrawnVideo, dir: &Path, drop_last_right: bool) -> (std::path::PathBuf, std::path::PathBuf) {
    let (l, r) = (dir.join("left"), dir.join("right"));
    std::fs::create_dir_all(&l).unwrap();
    std::fs::create_dir_all(&r).unwrap();
    let mut cap = opencv::videoio::VideoCapture::from_file(s(&v.video), opencv::videoio::CAP_ANY).unwrap();
    let mut frame = opencv::core::Mat::default();
    let mut i = 0;
    while cap.read(&mut frame).unwrap() {
        let lv = opencv::core::Mat::roi(&frame, opencv::core::Rect::new(30, 80, 600, 375)).unwrap();
        let rv = opencv::core::Mat::roi(&frame, opencv::core::Rect::new(670, 80, 600, 375)).unwrap();
        stereo_cv::io::write_image(&l.join(format!("left_{i:03}.png")), &lv.try_clone().unwrap()).unwrap();
        if !(drop_last_right && i + 1 == v.truth.len()) {
            stereo_cv::io::write_image(&r.join(format!("right_{i:03}.png")), &rv.try_clone().unwrap())
                .unwrap();
        }
        i += 1;
    }
    (l, r)
}

#[test]
fn image_folders_are_paired_by_number() {
    let dir = tempfile::tempdir().unwrap();
    let v = draw_video(dir.path(), 4, 0.5);
    let (l, r) = to_folders(&v, dir.path(), false);
    let csv = dir.path().join("t.csv");
    let (ok, err) = run_tool(&[
        "--left",
        s(&l),
        "--right",
        s(&r),
        "--bbox",
        &v.bbox,
        "--fps",
        "20",
        "-o",
        s(&csv),
        "-q",
    ]);
    assert!(ok, "{err}");
    let (comments, rows) = read_csv(&csv);
    assert_eq!(rows.len(), 4);
    // Without calibration or focal/baseline, depth is relative and said so.
    assert!(comments.iter().any(|c| c.contains("RELATIVE")), "{comments:?}");
    assert!(rows
        .iter()
        .all(|r| r.f("depth_mm").is_none() && r.f("disparity_px").is_some()));
    assert_eq!(rows[2].f("time_s"), Some(0.1));
}

#[test]
fn unmatched_image_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let v = draw_video(dir.path(), 3, 0.5);
    let (l, r) = to_folders(&v, dir.path(), true);
    let (ok, err) = run_tool(&[
        "--left",
        s(&l),
        "--right",
        s(&r),
        "--bbox",
        &v.bbox,
        "-o",
        s(&dir.path().join("t.csv")),
        "-q",
    ]);
    assert!(!ok);
    assert!(
        err.contains("left_002.png") && err.contains("do not pair"),
        "{err}"
    );
}
