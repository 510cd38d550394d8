//! Pairing by the number in the file name, never by listing order.

// Tests may unwrap, helpers included (the workspace lint is for library code).
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use stereo_calib::calibrate::inputs::{expand, file_pairs, pair_by_number};

fn paths(names: &[&str]) -> Vec<PathBuf> {
    names.iter().map(PathBuf::from).collect()
}

#[test]
fn pairs_by_number_value_and_reports_the_unpaired() {
    // Listing order deliberately differs from number order; padding differs between sides.
    let left = paths(&["d/left7.jpg", "d/left_3.png", "d/left01.jpg", "d/left12.jpg"]);
    let right = paths(&["d/right1.jpg", "d/right7.jpg", "d/right_3.png", "d/right20.jpg"]);
    let p = pair_by_number(&left, &right).unwrap();
    let got: Vec<(String, String, String)> = p
        .pairs
        .iter()
        .map(|(n, l, r)| (n.clone(), l.display().to_string(), r.display().to_string()))
        .collect();
    assert_eq!(
        got,
        vec![
            ("01".into(), "d/left01.jpg".into(), "d/right1.jpg".into()),
            ("3".into(), "d/left_3.png".into(), "d/right_3.png".into()),
            ("7".into(), "d/left7.jpg".into(), "d/right7.jpg".into()),
        ]
    );
    let unpaired: Vec<String> = p.unpaired.iter().map(|u| u.file.display().to_string()).collect();
    assert_eq!(unpaired, vec!["d/left12.jpg", "d/right20.jpg"]);
    assert!(p.unpaired[0].reason.contains("no right image with number 12"));
    assert!(p.unpaired[1].reason.contains("no left image with number 20"));
}

#[test]
fn a_file_without_a_number_is_reported_and_a_duplicate_number_refused() {
    let p = pair_by_number(&paths(&["left.png", "left2.png"]), &paths(&["right2.png"])).unwrap();
    assert_eq!(p.pairs.len(), 1);
    assert_eq!(p.unpaired.len(), 1);
    assert!(
        p.unpaired[0].reason.contains("no number"),
        "{}",
        p.unpaired[0].reason
    );
    let e = pair_by_number(&paths(&["left2.png", "left02.png"]), &paths(&["right2.png"])).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("left02.png") && msg.contains("left2.png"), "{msg}");
}

#[test]
fn one_folder_for_both_sides_is_split_by_name() {
    let dir = tempfile::tempdir().unwrap();
    for n in [
        "left1.png",
        "left2.png",
        "right1.png",
        "right2.png",
        "right3.png",
        "notes.txt",
    ] {
        std::fs::write(dir.path().join(n), b"x").unwrap();
    }
    let d = dir.path().display().to_string();
    let (pairs, unpaired) = file_pairs(&d, &d).unwrap();
    assert_eq!(pairs.len(), 2);
    assert_eq!(unpaired.len(), 1);
    assert!(unpaired[0].file.ends_with("right3.png"));
    let e = expand(&dir.path().join("nothing*.png").display().to_string(), None).unwrap_err();
    assert!(e.to_string().contains("nothing*.png"), "{e}");
}

/// Issue 10, item 8: a non-UTF-8 path. `-o` (written by Rust code) takes it; `--left`,
/// `--right`, `--sbs` (glob patterns) and `--sbs-video` (OpenCV opens a video by a UTF-8 name)
/// refuse it naming the argument.
#[cfg(unix)]
#[test]
fn issue_10_non_utf8_paths_are_taken_or_refused_by_name() {
    use std::ffi::OsStr;
    use std::os::unix::ffi::OsStrExt;
    use std::path::Path;
    let set = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../calib-data/synthetic-9x6");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join(OsStr::from_bytes(b"rig-\xff.toml"));
    let tool = || std::process::Command::new(env!("CARGO_BIN_EXE_stereo-calib"));
    let board = ["--board", "9x6", "--square-mm", "25", "-q"];
    let o = tool()
        .arg("--left")
        .arg(set.join("left_*.png"))
        .arg("--right")
        .arg(set.join("right_*.png"))
        .args(board)
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(std::fs::read_to_string(&out).unwrap().contains("[left"));

    let odd = dir.path().join(OsStr::from_bytes(b"\xff*.png"));
    let layout = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/layout-laparoscope.toml");
    for flag in ["--left", "--right", "--sbs", "--sbs-video"] {
        let mut c = tool();
        match flag {
            "--left" => c
                .arg("--left")
                .arg(&odd)
                .arg("--right")
                .arg(set.join("right_*.png")),
            "--right" => c
                .arg("--left")
                .arg(set.join("left_*.png"))
                .arg("--right")
                .arg(&odd),
            _ => c.arg(flag).arg(&odd).arg("--layout").arg(&layout),
        };
        let o = c
            .args(board)
            .arg("-o")
            .arg(dir.path().join("x.toml"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(
            err.contains(&format!("'{flag} <")) && err.contains("not valid UTF-8"),
            "{err}"
        );
    }
}

/// Issue 10, item 10: a bit-flipped MP4 given as `--sbs-video` (every 7th byte of its middle
/// 80 % flipped, from stereo-synth) is an error naming the file, not a calibration from the
/// frames that happened to decode.
#[test]
fn issue_10_a_bit_flipped_sbs_video_is_an_error() {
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
    let out = dir.path().join("rig.toml");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_stereo-calib"))
        .arg("--sbs-video")
        .arg(&flipped)
        .arg("--layout")
        .arg(dir.path().join("layout.toml"))
        .args(["--board", "9x6", "--square-mm", "5", "-q", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("flipped.mp4")
            && err.contains("video ended early")
            && err.contains("announces 20 frames"),
        "{err}"
    );
    assert!(!out.exists());
}
