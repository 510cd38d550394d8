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

/// A box may reach past the view's edge (a tip at the edge): the tracker gets the part
/// inside the view, and the box's centre stays the user's point, so frame 0 reports it.
#[test]
fn box_past_the_edge_keeps_its_centre_as_the_point() {
    let dir = tempfile::tempdir().unwrap();
    let v = draw_video(dir.path(), 3, 0.5);
    let t = v.truth[0];
    let (tu, tv) = (t.tip_u.round() as i64, t.tip_v.round() as i64);
    // Odd sides: the centre (x + w/2 - 0.5) is the tip pixel; x is below 0.
    let (w, h) = (2 * tu + 21, 41);
    let bbox = format!("{},{},{w},{h}", tu - w / 2, tv - h / 2);
    assert!(tu - w / 2 < 0, "{bbox}");
    let csv = dir.path().join("t.csv");
    let (ok, err) = run_tool(&[
        "--video",
        s(&v.video),
        "--layout",
        s(&v.layout),
        "--bbox",
        &bbox,
        "-o",
        s(&csv),
        "-q",
    ]);
    assert!(ok, "{err}");
    let (_, rows) = read_csv(&csv);
    let r = &rows[0];
    // The tip is placed on the user's point exactly; the point follows the tracker's box,
    // which the tracking image's whole pixels move by a fraction of a pixel.
    for (key, want, tol) in [
        ("tip_x", tu, 0.01),
        ("tip_y", tv, 0.01),
        ("point_x", tu, 1.0),
        ("point_y", tv, 1.0),
    ] {
        let got = r.f(key).unwrap();
        assert!(
            (got - want as f64).abs() < tol,
            "{key}: {got} against {want} ({bbox})"
        );
    }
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

/// Files in `dir` whose names start with `.partial-` (temporary outputs).
fn partial_files(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(".partial-"))
        .collect()
}

/// Issue 10, item 2: `-o` or `--annotated` equal to `--video` replaced the video, `--summary`
/// equal to an input replaced it, with exit 0.
#[test]
fn issue_10_outputs_never_replace_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let v = draw_video(dir.path(), 2, 0.5);
    let video = std::fs::read(&v.video).unwrap();
    let layout = std::fs::read(&v.layout).unwrap();
    let csv = dir.path().join("t.csv");
    let base = [
        "--video",
        s(&v.video),
        "--layout",
        s(&v.layout),
        "--bbox",
        &v.bbox,
        "-q",
    ];
    for extra in [
        vec!["-o", s(&v.video)],
        vec!["-o", s(&csv), "--annotated", s(&v.video)],
        vec!["-o", s(&csv), "--summary", s(&v.layout)],
        vec!["-o", s(&csv), "--plot", s(&csv)],
    ] {
        let args: Vec<&str> = base.iter().copied().chain(extra.iter().copied()).collect();
        let (ok, err) = run_tool(&args);
        assert!(!ok, "{extra:?} should fail");
        assert!(
            err.contains("is the input") || err.contains("are the same path"),
            "{extra:?}: {err}"
        );
        assert_eq!(std::fs::read(&v.video).unwrap(), video);
        assert_eq!(std::fs::read(&v.layout).unwrap(), layout);
        assert!(!csv.exists());
    }
}

/// Issue 10, item 7: `-o` an existing folder printed an error without a reason, left a
/// `.partial-*` file in the parent and a JSON saying `"error": null`.
#[test]
fn issue_10_output_that_is_a_folder_says_why_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let v = draw_video(dir.path(), 2, 0.5);
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let (ok, err) = run_tool(&[
        "--video",
        s(&v.video),
        "--layout",
        s(&v.layout),
        "--bbox",
        &v.bbox,
        "-o",
        s(&out),
        "-q",
    ]);
    assert!(!ok);
    assert!(err.contains("is a folder; -o takes a file name"), "{err}");
    assert!(
        partial_files(dir.path()).is_empty(),
        "{:?}",
        partial_files(dir.path())
    );
    assert!(!dir.path().join("out.json").exists());
}

/// Issue 10, items 7 and 8: a tracker that cannot start (a 1x1 box, `--track-width 0`)
/// wrote a header-only CSV, a JSON and a plot, with OpenCV's assertion text.
#[test]
fn issue_10_a_tracker_that_cannot_start_writes_nothing_and_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let v = draw_video(dir.path(), 2, 0.5);
    let csv = dir.path().join("t.csv");
    for (extra, needle) in [
        (vec!["--bbox", "100,100,1,1"], "a tracker needs at least 8x8 px"),
        (
            vec!["--bbox", &v.bbox, "--track-width", "0"],
            "--track-width 0 is not allowed",
        ),
    ] {
        let args: Vec<&str> = [
            "--video",
            s(&v.video),
            "--layout",
            s(&v.layout),
            "-o",
            s(&csv),
            "-q",
        ]
        .into_iter()
        .chain(extra.iter().copied())
        .collect();
        let (ok, err) = run_tool(&args);
        assert!(!ok);
        assert!(err.contains(needle) && !err.contains("Assertion"), "{err}");
        assert!(!csv.exists() && !dir.path().join("t.json").exists());
        assert!(!dir.path().join("t.depth.png").exists());
        assert!(partial_files(dir.path()).is_empty());
    }
}

/// Issue 10, item 1: `min_disparity = -1000` in the matcher parameters aborted the process.
#[test]
fn issue_10_a_disparity_range_wider_than_the_view_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let v = draw_video(dir.path(), 2, 0.5);
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/laparoscope.toml");
    let text = std::fs::read_to_string(preset).unwrap();
    let bad: String = text
        .lines()
        .map(|l| {
            if l.starts_with("min_disparity") {
                "min_disparity = -1000"
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let params = dir.path().join("wide.toml");
    std::fs::write(&params, bad).unwrap();
    let csv = dir.path().join("t.csv");
    let (ok, err) = run_tool(&[
        "--video",
        s(&v.video),
        "--layout",
        s(&v.layout),
        "--bbox",
        &v.bbox,
        "--params",
        s(&params),
        "-o",
        s(&csv),
        "-q",
    ]);
    assert!(!ok);
    assert!(
        err.contains("matcher.min_disparity") && err.contains("-1000"),
        "{err}"
    );
    assert!(!csv.exists());
}

/// Issue 10, item 7: Ctrl-C left hidden `.partial-*` files and kept none of the rows.
#[cfg(unix)]
#[test]
fn issue_10_ctrl_c_keeps_the_rows_and_leaves_no_hidden_file() {
    let dir = tempfile::tempdir().unwrap();
    let v = draw_video(dir.path(), 40, 0.5);
    let csv = dir.path().join("t.csv");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_forceps-track"))
        .args([
            "--video",
            s(&v.video),
            "--layout",
            s(&v.layout),
            "--bbox",
            &v.bbox,
            "-q",
        ])
        .arg("--annotated")
        .arg(dir.path().join("a.mp4"))
        .arg("-o")
        .arg(&csv)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until a few rows are in the temporary CSV, then interrupt.
    let rows_so_far = || {
        partial_files(dir.path())
            .iter()
            .filter(|n| n.contains("-t.csv"))
            .map(|n| {
                std::fs::read_to_string(dir.path().join(n))
                    .unwrap_or_default()
                    .lines()
                    .count()
            })
            .max()
            .unwrap_or(0)
    };
    while rows_so_far() < 4 {
        if child.try_wait().unwrap().is_some() {
            let out = child.wait_with_output().unwrap();
            panic!(
                "the run ended before it was interrupted: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let pid = child.id().to_string();
    assert!(std::process::Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap()
        .success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("stopped by Ctrl-C") && err.contains("rows computed before it are kept"),
        "{err}"
    );
    let (_, rows) = read_csv(&csv);
    assert!(rows.len() >= 3 && rows.len() < 40, "{} rows", rows.len());
    assert!(
        partial_files(dir.path()).is_empty(),
        "{:?}",
        partial_files(dir.path())
    );
    let summary = std::fs::read_to_string(dir.path().join("t.json")).unwrap();
    assert!(summary.contains("stopped by Ctrl-C"), "{summary}");
    assert!(dir.path().join("a.mp4").is_file());
}

/// Issue 10, item 8: non-UTF-8 paths. `--layout` and `-o` (opened by Rust code) take them;
/// `--video`, `--left` and `--right` (OpenCV opens videos, and image folders are globbed, by
/// UTF-8 name only) refuse them naming the argument.
#[cfg(unix)]
#[test]
fn issue_10_non_utf8_paths_are_taken_or_refused_by_name() {
    use std::ffi::OsStr;
    use std::os::unix::ffi::OsStrExt;
    let dir = tempfile::tempdir().unwrap();
    let v = draw_video(dir.path(), 3, 0.5);
    let layout = dir.path().join(OsStr::from_bytes(b"\xfe.toml"));
    std::fs::copy(&v.layout, &layout).unwrap();
    let csv = dir.path().join(OsStr::from_bytes(b"t\xff.csv"));
    let tool = || std::process::Command::new(env!("CARGO_BIN_EXE_forceps-track"));
    let out = tool()
        .arg("--video")
        .arg(&v.video)
        .arg("--layout")
        .arg(&layout)
        .args(["--bbox", &v.bbox, "-q", "-o"])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (_, rows) = read_csv(&csv);
    assert_eq!(rows.len(), 3);

    let odd = dir.path().join(OsStr::from_bytes(b"\xff.mp4"));
    std::fs::copy(&v.video, &odd).unwrap();
    for (flag, mut c) in [("--video", tool()), ("--left", tool()), ("--right", tool())] {
        match flag {
            "--video" => c.arg("--video").arg(&odd).arg("--layout").arg(&v.layout),
            "--left" => c.arg("--left").arg(&odd).arg("--right").arg(&v.video),
            _ => c.arg("--left").arg(&v.video).arg("--right").arg(&odd),
        };
        let out = c
            .args(["--bbox", &v.bbox, "-q", "-o"])
            .arg(dir.path().join("u.csv"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(
            err.contains(&format!("'{flag} <")) && err.contains("not valid UTF-8"),
            "{err}"
        );
    }
}

/// Issue 10, item 10: a bit-flipped MP4 (every 7th byte of its middle 80 % flipped, from
/// stereo-synth) is not passed off as data: the frame the decoder cannot read ends the run
/// with an error naming the file, and the rows computed before it are kept.
#[test]
fn issue_10_a_bit_flipped_video_is_an_error_that_keeps_the_rows() {
    let dir = tempfile::tempdir().unwrap();
    let scene = stereo_synth::video::VideoScene {
        frames: 20,
        scale: 0.25,
        supersample: 1,
        ..Default::default()
    };
    stereo_synth::video::write_video(dir.path(), &scene, 1).unwrap();
    let mut bytes = std::fs::read(dir.path().join("video.mp4")).unwrap();
    let n = bytes.len();
    for i in (n / 10..n * 9 / 10).step_by(7) {
        bytes[i] ^= 0x5A;
    }
    let flipped = dir.path().join("flipped.mp4");
    std::fs::write(&flipped, bytes).unwrap();
    let bbox = std::fs::read_to_string(dir.path().join("init_bbox.txt")).unwrap();
    let csv = dir.path().join("t.csv");
    let (ok, err) = run_tool(&[
        "--video",
        s(&flipped),
        "--layout",
        s(&dir.path().join("layout.toml")),
        "--bbox",
        bbox.trim(),
        "-o",
        s(&csv),
        "-q",
    ]);
    assert!(!ok, "{err}");
    assert!(
        err.contains("flipped.mp4")
            && err.contains("video ended early")
            && err.contains("announces 20 frames"),
        "{err}"
    );
    let (_, rows) = read_csv(&csv);
    assert!(rows.len() < 20, "{} rows", rows.len());
}
