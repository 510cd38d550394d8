//! Side-by-side input: frames split by a layout give the same calibration as the separate
//! left/right files they were made from; a side-by-side video and a pair of left/right
//! videos work end to end.

// Tests may unwrap, helpers included (the workspace lint is for library code).
#![allow(clippy::unwrap_used)]

use std::path::Path;

use opencv::core::{Mat, Rect, Scalar, Size, Vector, CV_8UC3};
use opencv::prelude::*;
use opencv::{imgcodecs, videoio};
use stereo_calib::calibrate::{calibrate, Board, Settings, Source};
use stereo_cv::testdata::require;

const PAIRS: std::ops::RangeInclusive<u32> = 1..=10;
/// Layout of the made-up side-by-side frame (views of 640x360 at a margin, as a
/// laparoscope's video output has).
const LAYOUT: &str = "[left]\nx = 16\ny = 24\nwidth = 640\nheight = 360\n\n[right]\nx = 680\ny = 24\nwidth = 640\nheight = 360\n";
const FRAME: (i32, i32) = (1336, 408);
/// Same pixels, but a JPEG read as grey is decoded from its luma while the PNG frame is
/// converted with cvtColor: grey levels differ by one here and there.
const SBS_REL_TOL: f64 = 1e-3;
/// Lossy video (MJPG) moves corners slightly: the baseline must stay within this.
const VIDEO_BASELINE_REL_TOL: f64 = 0.02;

fn settings(source: Source) -> Settings {
    Settings {
        preview_pairs: 1,
        ..Settings::new(source, Board::chessboard(9, 6, 24.23))
    }
}

fn sbs_frame(src: &Path, n: u32) -> Mat {
    let mut frame =
        Mat::new_rows_cols_with_default(FRAME.1, FRAME.0, CV_8UC3, Scalar::new(30.0, 0.0, 60.0, 0.0))
            .unwrap();
    for (side, x) in [("left", 16), ("right", 680)] {
        let img = imgcodecs::imread(
            src.join(format!("{side}{n}.jpg")).to_str().unwrap(),
            imgcodecs::IMREAD_COLOR,
        )
        .unwrap();
        let mut roi = Mat::roi_mut(&mut frame, Rect::new(x, 24, 640, 360)).unwrap();
        img.copy_to(&mut roi).unwrap();
    }
    frame
}

fn pairs_dir(src: &Path, dst: &Path) {
    for n in PAIRS {
        for side in ["left", "right"] {
            std::fs::copy(
                src.join(format!("{side}{n}.jpg")),
                dst.join(format!("{side}{n}.jpg")),
            )
            .unwrap();
        }
    }
}

#[test]
fn side_by_side_images_match_the_separate_files() {
    let Some(src) = require("calib/webcam-9x6-24mm") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (pairs, sbs) = (dir.path().join("pairs"), dir.path().join("sbs"));
    std::fs::create_dir_all(&pairs).unwrap();
    std::fs::create_dir_all(&sbs).unwrap();
    pairs_dir(&src, &pairs);
    for n in PAIRS {
        let path = sbs.join(format!("sbs{n:02}.png"));
        assert!(imgcodecs::imwrite(path.to_str().unwrap(), &sbs_frame(&src, n), &Vector::new()).unwrap());
    }
    let layout = dir.path().join("layout.toml");
    std::fs::write(&layout, LAYOUT).unwrap();

    let a = calibrate(&settings(Source::Pairs {
        left: pairs.join("left*.jpg").display().to_string(),
        right: pairs.join("right*.jpg").display().to_string(),
    }))
    .unwrap()
    .report;
    let b = calibrate(&settings(Source::SbsImages {
        pattern: sbs.join("*.png").display().to_string(),
        layout: layout.clone(),
    }))
    .unwrap();
    assert_eq!(b.report.pairs_used, a.pairs_used);
    assert_eq!(b.report.image_width, 640);
    let rel = (b.report.baseline_mm - a.baseline_mm).abs() / a.baseline_mm;
    assert!(rel < SBS_REL_TOL, "{} vs {}", b.report.baseline_mm, a.baseline_mm);
    assert!((b.report.rms_px - a.rms_px).abs() / a.rms_px < 10.0 * SBS_REL_TOL);
    assert!(b.previews.iter().any(|(n, _)| n == "rectified_sbs01.png"));

    // A layout that does not fit the frame is refused with both names.
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, LAYOUT.replace("x = 680", "x = 900")).unwrap();
    let e = calibrate(&settings(Source::SbsImages {
        pattern: sbs.join("*.png").display().to_string(),
        layout: bad,
    }))
    .unwrap_err()
    .to_string();
    assert!(e.contains("sbs01.png") && e.contains("does not fit"), "{e}");
}

#[test]
fn side_by_side_video_every_second_frame() {
    let Some(src) = require("calib/webcam-9x6-24mm") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("scope.avi");
    let fourcc = videoio::VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap();
    let mut writer = videoio::VideoWriter::new(
        video.to_str().unwrap(),
        fourcc,
        10.0,
        Size::new(FRAME.0, FRAME.1),
        true,
    )
    .unwrap();
    if !writer.is_opened().unwrap() {
        eprintln!("skipping: this OpenCV build cannot write MJPG video");
        return;
    }
    // Each pair twice in a row, so --every 2 takes each pair once.
    for n in PAIRS {
        let f = sbs_frame(&src, n);
        writer.write(&f).unwrap();
        writer.write(&f).unwrap();
    }
    writer.release().unwrap();
    let layout = dir.path().join("layout.toml");
    std::fs::write(&layout, LAYOUT).unwrap();
    let r = calibrate(&settings(Source::SbsVideo {
        video: video.clone(),
        layout,
        every: 2,
    }))
    .unwrap()
    .report;
    assert_eq!(r.pairs_total, PAIRS.count());
    assert_eq!(r.per_view.first().map(|v| v.pair.as_str()), Some("frame000000"));
    assert_eq!(r.per_view.get(1).map(|v| v.pair.as_str()), Some("frame000002"));

    let pairs = dir.path().join("pairs");
    std::fs::create_dir_all(&pairs).unwrap();
    pairs_dir(&src, &pairs);
    let a = calibrate(&settings(Source::Pairs {
        left: pairs.join("left*.jpg").display().to_string(),
        right: pairs.join("right*.jpg").display().to_string(),
    }))
    .unwrap()
    .report;
    let rel = (r.baseline_mm - a.baseline_mm).abs() / a.baseline_mm;
    assert!(
        rel < VIDEO_BASELINE_REL_TOL,
        "video {} vs files {}",
        r.baseline_mm,
        a.baseline_mm
    );
}

/// Issue 14: a left and a right video (`--left L.avi --right R.avi`), read in step, give the
/// calibration of the image pairs they were made from (within the MJPG loss).
#[test]
fn a_pair_of_videos_matches_the_image_pairs() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../calib-data/synthetic-9x6");
    let dir = tempfile::tempdir().unwrap();
    let fourcc = videoio::VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap();
    let mut frames = 0;
    for side in ["left", "right"] {
        let path = dir.path().join(format!("{side}.avi"));
        let mut writer =
            videoio::VideoWriter::new(path.to_str().unwrap(), fourcc, 10.0, Size::new(640, 480), true)
                .unwrap();
        if !writer.is_opened().unwrap() {
            eprintln!("skipping: this OpenCV build cannot write MJPG video");
            return;
        }
        let mut files: Vec<_> = std::fs::read_dir(&src)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| {
                p.file_name()
                    .unwrap()
                    .to_string_lossy()
                    .starts_with(&format!("{side}_"))
            })
            .collect();
        files.sort();
        frames = files.len();
        for f in files {
            let grey = imgcodecs::imread(f.to_str().unwrap(), imgcodecs::IMREAD_GRAYSCALE).unwrap();
            let mut bgr = Mat::default();
            opencv::imgproc::cvt_color_def(&grey, &mut bgr, opencv::imgproc::COLOR_GRAY2BGR).unwrap();
            writer.write(&bgr).unwrap();
        }
        writer.release().unwrap();
    }
    let board = Board::chessboard(9, 6, 25.0);
    let videos = calibrate(&Settings::new(
        Source::Videos {
            left: dir.path().join("left.avi"),
            right: dir.path().join("right.avi"),
            every: 1,
        },
        board,
    ))
    .unwrap()
    .report;
    assert_eq!(videos.pairs_total, frames);
    let files = calibrate(&Settings::new(
        Source::Pairs {
            left: src.join("left_*.png").display().to_string(),
            right: src.join("right_*.png").display().to_string(),
        },
        board,
    ))
    .unwrap()
    .report;
    assert_eq!(videos.pairs_used, files.pairs_used, "{:?}", videos.rejected);
    let rel = (videos.baseline_mm - files.baseline_mm).abs() / files.baseline_mm;
    assert!(
        rel < VIDEO_BASELINE_REL_TOL,
        "videos {} vs files {}",
        videos.baseline_mm,
        files.baseline_mm
    );
}

/// The command line takes two video files as --left/--right.
#[test]
fn two_videos_on_the_command_line_are_read_as_videos() {
    let dir = tempfile::tempdir().unwrap();
    for side in ["left", "right"] {
        std::fs::write(dir.path().join(format!("{side}.mp4")), b"not a video").unwrap();
    }
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_stereo-calib"))
        .arg("--left")
        .arg(dir.path().join("left.mp4"))
        .arg("--right")
        .arg(dir.path().join("right.mp4"))
        .args(["--board", "9x6", "--square-mm", "25", "-q", "-o"])
        .arg(dir.path().join("out.toml"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("left.mp4") && err.contains("not a readable video"),
        "{err}"
    );
    // An output onto one of the videos is refused before anything is read.
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_stereo-calib"))
        .arg("--left")
        .arg(dir.path().join("left.mp4"))
        .arg("--right")
        .arg(dir.path().join("right.mp4"))
        .args(["--board", "9x6", "--square-mm", "25", "-q", "--report"])
        .arg(dir.path().join("right.mp4"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("--report") && err.contains("--right"), "{err}");
    assert_eq!(
        std::fs::read(dir.path().join("right.mp4")).unwrap(),
        b"not a video"
    );
}

#[path = "../../stereo-cv/tests/support/ros_writer.rs"]
mod ros_writer;

/// Issue 14: the calibration pairs recorded as two compressed image topics of a ROS 1 bag
/// (the JPEG files' own bytes, the right camera 3 ms after the left) calibrate as the files
/// do; `--bag` with an unknown topic lists the bag's topics.
#[test]
fn a_ros_bag_calibrates_as_its_images_do() {
    use ros_writer::{compressed_msg, write_ros1_bag, BagMsg, Ser};
    let Some(src) = require("calib/webcam-9x6-24mm") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let pairs = dir.path().join("pairs");
    std::fs::create_dir_all(&pairs).unwrap();
    pairs_dir(&src, &pairs);
    let mut msgs = Vec::new();
    for (i, n) in PAIRS.enumerate() {
        let t = 1_700_000_000_000_000_000 + i as u64 * 100_000_000;
        for (side, delay) in [("left", 0), ("right", 3_000_000)] {
            let jpeg = std::fs::read(src.join(format!("{side}{n}.jpg"))).unwrap();
            msgs.push(BagMsg {
                topic: format!("/cam/{side}/image_raw/compressed"),
                type_name: "sensor_msgs/CompressedImage".into(),
                log_time_ns: t + delay,
                data: compressed_msg(Ser::Ros1, t + delay, "jpeg", &jpeg),
            });
        }
    }
    let bag = dir.path().join("calib.bag");
    write_ros1_bag(&bag, &msgs, 1 << 20);

    let a = calibrate(&settings(Source::Pairs {
        left: pairs.join("left*.jpg").display().to_string(),
        right: pairs.join("right*.jpg").display().to_string(),
    }))
    .unwrap()
    .report;
    let b = calibrate(&settings(Source::Bag {
        input: stereo_cv::source::StereoInput::Bag {
            path: bag.clone(),
            left_topic: "/cam/left/image_raw/compressed".into(),
            right_topic: "/cam/right/image_raw/compressed".into(),
        },
        every: 1,
    }))
    .unwrap()
    .report;
    assert_eq!(b.pairs_used, a.pairs_used);
    let rel = (b.baseline_mm - a.baseline_mm).abs() / a.baseline_mm;
    assert!(rel < SBS_REL_TOL, "{} vs {}", b.baseline_mm, a.baseline_mm);

    let out = std::process::Command::new(env!("CARGO_BIN_EXE_stereo-calib"))
        .arg("--bag")
        .arg(&bag)
        .args([
            "--left-topic",
            "/cam/left",
            "--right-topic",
            "/cam/right/image_raw/compressed",
        ])
        .args(["--board", "9x6", "--square-mm", "24.23", "-o"])
        .arg(dir.path().join("calib.toml"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("/cam/left/image_raw/compressed") && err.contains("calib.bag"),
        "{err}"
    );
}
