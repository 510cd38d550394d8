//! `stereo-calib convert` end to end, through the built binary.
#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use calib_io::{load_calibration, Format};
use stereo_cv::testdata;

const BIN: &str = env!("CARGO_BIN_EXE_stereo-calib");
const ROUND_TRIP: f64 = 1e-12;

fn convert(args: &[&str]) -> Output {
    Command::new(BIN).arg("convert").args(args).output().unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn ok(out: &Output) -> String {
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "stdout: {stdout}\nstderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

fn load(p: &Path) -> camera_model::Calibration {
    load_calibration(&[p.to_path_buf()], None).unwrap()
}

#[test]
fn kitti_to_toml_to_opencv_yaml_to_toml() {
    let Some(dir) = testdata::require("sequences/kitti-clip-a") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let (toml, yml, back) = (
        tmp.path().join("kitti.toml"),
        tmp.path().join("kitti.yml"),
        tmp.path().join("back.toml"),
    );
    let out = ok(&convert(&["--from", s(&dir.join("calib.txt")), "--to", s(&toml)]));
    assert!(
        out.contains("KITTI") && out.contains("718.856") && out.contains("537.166 mm"),
        "{out}"
    );
    assert!(
        out.contains("kitti.toml"),
        "summary names the written file: {out}"
    );
    let out = ok(&convert(&["--from", s(&toml), "--to", s(&yml)]));
    assert!(out.contains("OpenCV YAML"), "{out}");
    ok(&convert(&[
        "--from",
        s(&yml),
        "--to",
        s(&back),
        "--format",
        "opencv",
    ]));
    let (a, b) = (load(&toml), load(&back));
    assert_eq!(a.rig.left.intrinsics, b.rig.left.intrinsics);
    assert_eq!(a.rig.right.intrinsics, b.rig.right.intrinsics);
    assert_eq!(a.rig.left.distortion.padded(), b.rig.left.distortion.padded());
    assert!((a.rig.t_right_left_mm - b.rig.t_right_left_mm).norm() < ROUND_TRIP);
    assert_eq!(a.rig.r_right_left, b.rig.r_right_left);
    assert_eq!(a.rectification, b.rectification);
    assert!((b.rig.baseline_mm() - 537.2).abs() < 0.05);
}

#[test]
fn malformed_input_fails_naming_the_file_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let bad = tmp.path().join("calib.txt");
    std::fs::write(&bad, "P0: 718.856 0 607.19 0 0 718.856 185.22 0 0 0 1 0\nP1: 718.856 0 607.19 -386.1448 0 718.856 185.22 0 0 0\n").unwrap();
    let target = tmp.path().join("out.toml");
    let out = convert(&["--from", s(&bad), "--to", s(&target), "--image-size", "1241x376"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("calib.txt") && err.contains("line 2") && err.contains("found 10"),
        "{err}"
    );
    assert!(!target.exists());
    let leftovers: Vec<PathBuf> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(leftovers, vec![bad.clone()], "no partial files");
    // Unknown format names and undetectable outputs are refused too.
    let out = convert(&["--from", s(&bad), "--to", s(&target), "--format", "matlab"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown calibration format 'matlab'"));
    let out = convert(&["--from", s(&bad), "--to", s(&tmp.path().join("x.json"))]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--to-format"));
}

#[test]
fn middlebury_to_ros_folder_and_back_keeps_depth_geometry() {
    let tmp = tempfile::tempdir().unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../calib-io/tests/data/formats/middlebury-adirondack/calib.txt");
    let ros = tmp.path().join("ros");
    let out = ok(&convert(&[
        "--from",
        s(&src),
        "--to",
        s(&ros),
        "--to-format",
        "ros",
    ]));
    assert!(
        out.contains("left.yaml") && out.contains("right.yaml") && out.contains("176.252 mm"),
        "{out}"
    );
    let back_toml = tmp.path().join("m.toml");
    ok(&convert(&["--from", s(&ros), "--to", s(&back_toml)]));
    let (a, b) = (load(&src), load(&back_toml));
    assert!((a.rig.baseline_mm() - b.rig.baseline_mm()).abs() < 1e-9);
    let (ra, rb) = (a.rectification.unwrap(), b.rectification.unwrap());
    assert!((ra.doffs_px() - rb.doffs_px()).abs() < 1e-9);
    assert!((ra.q - rb.q).abs().max() < 1e-9);
}

#[test]
fn opencv_sample_pair_needs_image_size_and_euroc_gets_a_computed_rectification() {
    let tmp = tempfile::tempdir().unwrap();
    let euroc = Path::new(env!("CARGO_MANIFEST_DIR")).join("../calib-io/tests/data/formats/euroc");
    let (intr, extr) = (
        tmp.path().join("intrinsics.yml"),
        tmp.path().join("extrinsics.yml"),
    );
    let out = convert(&[
        "--from",
        s(&euroc.join("cam1/sensor.yaml")),
        "--from",
        s(&euroc.join("cam0/sensor.yaml")),
        "--to",
        s(&intr),
        "--to",
        s(&extr),
    ]);
    let stdout = ok(&out);
    assert!(stdout.contains("EuRoC") && stdout.contains("110.0"), "{stdout}");
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("stereoRectify"),
        "says it computed the rectification"
    );
    // Strip the size, as OpenCV's sample writes it.
    let text = std::fs::read_to_string(&intr).unwrap();
    let stripped: String = text
        .lines()
        .filter(|l| !l.starts_with("image_"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&intr, stripped).unwrap();
    let toml = tmp.path().join("e.toml");
    let out = convert(&["--from", s(&extr), "--from", s(&intr), "--to", s(&toml)]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no image size") && err.contains("--image-size WxH"),
        "{err}"
    );
    assert!(!toml.exists());
    ok(&convert(&[
        "--from",
        s(&extr),
        "--from",
        s(&intr),
        "--to",
        s(&toml),
        "--image-size",
        "752x480",
    ]));
    assert_eq!(
        Format::detect(std::slice::from_ref(&toml)).unwrap(),
        Format::Native
    );
    let c = load(&toml);
    assert!((c.rig.baseline_mm() - 110.07).abs() < 0.02);
    assert!(c.rectification.is_some());
}

#[test]
fn image_sizes_parse() {
    use stereo_calib::convert::parse_size;
    assert_eq!(
        parse_size("640x480").unwrap(),
        camera_model::ImageSize {
            width: 640,
            height: 480
        }
    );
    assert_eq!(parse_size("1241X376").unwrap().width, 1241);
    for bad in ["640*480", "640x", "x480", "0x480", "-640x480"] {
        assert!(parse_size(bad).is_err(), "{bad}");
    }
}
