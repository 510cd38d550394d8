//! Malformed and unknown files: every error names the file, the line or key, and what was
//! expected. Also format names and detection.
#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use std::path::{Path, PathBuf};

use calib_io::{load_calibration, load_calibration_with, Format, FormatError, LoadOptions};

const P0: &str = "7.188560e+02 0 6.071928e+02 0 0 7.188560e+02 1.852157e+02 0 0 0 1 0";
const P1: &str = "7.188560e+02 0 6.071928e+02 -3.861448e+02 0 7.188560e+02 1.852157e+02 0 0 0 1 0";

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    if let Some(parent) = p.parent() {
        std::fs::create_dir_all(parent).unwrap();
    }
    std::fs::write(&p, text).unwrap();
    p
}

/// The error of loading `text` as `name` (format detected), as a string.
fn error_of(name: &str, text: &str, format: Option<Format>) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), name, text);
    let e = load_calibration_with(&[p], format, &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(name.rsplit('/').next().unwrap()),
        "error does not name the file: {e}"
    );
    e
}

fn assert_has(e: &str, parts: &[&str]) {
    for p in parts {
        assert!(e.contains(p), "'{p}' missing in: {e}");
    }
}

#[test]
fn kitti_wrong_count_non_number_missing_line_and_mixed_layouts() {
    let short = P1.rsplit_once(' ').unwrap().0;
    let e = error_of("calib.txt", &format!("P0: {P0}\nP1: {short}\n"), None);
    assert_has(
        &e,
        &["calib.txt", "line 2", "expected 12 numbers after 'P1:', found 11"],
    );
    let e = error_of(
        "calib.txt",
        &format!("P0: {P0}\nP1: {}\n", P1.replace("-3.861448e+02", "abc")),
        Some(Format::Kitti),
    );
    assert_has(&e, &["line 2", "'abc' after 'P1:' is not a number"]);
    let e = error_of(
        "calib.txt",
        &format!("P0: {P0}\nR0_rect: 1 0 0 0 1 0 0 0 1\n"),
        None,
    );
    assert_has(&e, &["no 'P1:' line", "right camera"]);
    let e = error_of("calib.txt", &format!("{P0}\n{P1} 5"), None);
    assert_has(
        &e,
        &["line 2", "expected 12 numbers on an unlabelled line, found 13"],
    );
    let e = error_of("calib.txt", &format!("P0: {P0}\n{P1}\n"), None);
    assert_has(&e, &["line 2", "mixes labelled lines"]);
    let e = error_of("calib.txt", &format!("P0: {P0}\nP1: {P0}\n"), None);
    assert_has(&e, &["line 2", "expected a negative P1[0,3]"]);
    let skewed = P1.replacen(" 0 ", " 3 ", 1);
    let e = error_of("calib.txt", &format!("P0: {P0}\nP1: {skewed}\n"), None);
    assert_has(&e, &["line 2", "P1 is not a rectified projection matrix"]);
}

#[test]
fn middlebury_missing_key_bad_matrix_unknown_key_and_inconsistent_doffs() {
    let good = "cam0=[4161.221 0 1445.577; 0 4161.221 984.686; 0 0 1]\n\
                cam1=[4161.221 0 1654.636; 0 4161.221 984.686; 0 0 1]\n\
                doffs=209.059\nbaseline=176.252\nwidth=2880\nheight=1988\nndisp=280\n";
    let e = error_of("calib.txt", &good.replace("baseline=176.252\n", ""), None);
    assert_has(&e, &["missing key 'baseline'", "mm"]);
    let e = error_of(
        "calib.txt",
        &good.replace("0 4161.221 984.686; 0 0 1]\ncam1", "0 4161.221; 0 0 1]\ncam1"),
        None,
    );
    assert_has(&e, &["line 1", "'cam0'", "row 2: expected 3 numbers, found 2"]);
    let e = error_of("calib.txt", &good.replace("ndisp=280", "nsdisp=280"), None);
    assert_has(&e, &["line 7", "unknown key 'nsdisp'"]);
    let e = error_of("calib.txt", &good.replace("doffs=209.059", "doffs=20.9"), None);
    assert_has(&e, &["line 3", "'doffs'", "209.05"]);
    let e = error_of("calib.txt", &good.replace("width=2880", "width=wide"), None);
    assert_has(
        &e,
        &["line 5", "'width': expected a positive integer, found 'wide'"],
    );
}

fn euroc_text(intrinsics: &str) -> String {
    format!(
        "sensor_type: camera\nT_BS:\n  cols: 4\n  rows: 4\n  data: [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]\n\
         resolution: [752, 480]\ncamera_model: pinhole\nintrinsics: {intrinsics}\n\
         distortion_model: radial-tangential\ndistortion_coefficients: [-0.28, 0.07, 0.0002, 1.7e-05]\n"
    )
}

#[test]
fn euroc_wrong_count_missing_key_and_bad_transform() {
    let dir = tempfile::tempdir().unwrap();
    let good = write(
        dir.path(),
        "cam1/sensor.yaml",
        &euroc_text("[457.5, 456.1, 380.0, 255.2]").replace(
            "0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0",
            "0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -0.11",
        ),
    );
    let cases = [
        (
            euroc_text("[458.6, 457.3, 367.2]"),
            vec![
                "sensor.yaml",
                "key 'intrinsics': expected 4 numbers [fu, fv, cu, cv], found 3",
            ],
        ),
        (
            euroc_text("[458.6, 457.3, 367.2, x]"),
            vec!["key 'intrinsics': item 4: expected a number, found 'x'"],
        ),
        (
            euroc_text("[458.6, 457.3, 367.2, 248.4]")
                .replace("distortion_coefficients", "distortion_coeffs"),
            vec!["missing key 'distortion_coefficients'"],
        ),
        (
            euroc_text("[458.6, 457.3, 367.2, 248.4]").replace("rows: 4", "rows: 3"),
            vec![
                "key 'T_BS'",
                "rows: 3, cols: 4 needs 12 numbers in 'data', found 16",
            ],
        ),
        (
            euroc_text("[458.6, 457.3, 367.2, 248.4]")
                .replace("[1.0, 0.0, 0.0, 0.0,", "[2.0, 0.0, 0.0, 0.0,"),
            vec!["key 'T_BS'", "not a rotation"],
        ),
        (
            euroc_text("[458.6, 457.3, 367.2, 248.4]").replace("radial-tangential", "equidistant"),
            vec!["key 'distortion_model'", "'equidistant' is not supported"],
        ),
    ];
    for (text, parts) in cases {
        let bad = write(dir.path(), "cam0/sensor.yaml", &text);
        let e = load_calibration(&[bad, good.clone()], None)
            .unwrap_err()
            .to_string();
        assert_has(&e, &parts);
        assert!(e.contains("cam0"), "{e}");
    }
}

fn opencv_matrix(key: &str, rows: usize, cols: usize, data: &str) -> String {
    format!("{key}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d\n   data: [ {data} ]\n")
}

fn opencv_text() -> String {
    let k = "500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0";
    let dist = "0.1, -0.2, 0.0, 0.0, 0.0";
    let id = "1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0";
    [
        "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n".to_owned(),
        opencv_matrix("M1", 3, 3, k),
        opencv_matrix("D1", 1, 5, dist),
        opencv_matrix("M2", 3, 3, k),
        opencv_matrix("D2", 1, 5, dist),
        opencv_matrix("R", 3, 3, id),
        opencv_matrix("T", 3, 1, "-60.0, 0.0, 0.0"),
    ]
    .concat()
}

#[test]
fn opencv_yaml_shape_missing_key_partial_rectification_and_bad_yaml() {
    let good = opencv_text();
    let dir = tempfile::tempdir().unwrap();
    let ok = write(dir.path(), "ok.yml", &good);
    let c = load_calibration(&[ok], None).unwrap();
    assert!(c.rectification.is_none(), "only R, T: the tools rectify");
    let e = error_of(
        "s.yml",
        &good
            .replace(
                "M2: !!opencv-matrix\n   rows: 3",
                "M2: !!opencv-matrix\n   rows: 2",
            )
            .replace(
                "data: [ 500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0 ]\nD2",
                "data: [ 500.0, 0.0, 320.0, 0.0, 500.0, 240.0 ]\nD2",
            ),
        None,
    );
    assert_has(&e, &["key 'M2': expected a 3x3 matrix, found 2x3"]);
    let e = error_of(
        "s.yml",
        &good.replace(
            "cols: 1\n   dt: d\n   data: [ -60.0, 0.0, 0.0 ]",
            "cols: 1\n   dt: d\n   data: [ -60.0, 0.0 ]",
        ),
        None,
    );
    assert_has(&e, &["key 'T'", "needs 3 numbers in 'data', found 2"]);
    let e = error_of(
        "s.yml",
        &good.replace("-60.0, 0.0, 0.0", "-60.0, zero, 0.0"),
        None,
    );
    assert_has(&e, &["key 'T'", "item 2: expected a number, found 'zero'"]);
    let e = error_of("s.yml", &good.replace("D2:", "D3:"), None);
    assert_has(&e, &["missing key 'D2' (distortion coefficients)"]);
    let e = error_of(
        "s.yml",
        &format!("{good}{}", opencv_matrix("R1", 3, 3, "1, 0, 0, 0, 1, 0, 0, 0, 1")),
        None,
    );
    assert_has(&e, &["R1", "but not R2 P1 P2 Q"]);
    let e = error_of(
        "s.yml",
        &good
            .replace(
                "D1: !!opencv-matrix\n   rows: 1\n   cols: 5",
                "D1: !!opencv-matrix\n   rows: 1\n   cols: 3",
            )
            .replace("0.1, -0.2, 0.0, 0.0, 0.0 ]\nM2", "0.1, -0.2, 0.0 ]\nM2"),
        None,
    );
    assert_has(&e, &["key 'D1'", "0, 4, 5, 8, 12 or 14"]);
    let e = error_of("s.yml", &format!("{good}  bad: [\n"), Some(Format::OpencvYaml));
    assert_has(&e, &["not valid YAML", "line"]);
}

/// Issue 10, item 8: a camera matrix that is not `[fx 0 cx; 0 fy cy; 0 0 1]` is printed row by
/// row, as the file has it, not transposed (nalgebra's `Debug` lists columns).
#[test]
fn issue_10_camera_matrix_in_an_error_reads_row_by_row() {
    let bad = "500.0, 0.0, 320.0, 7.0, 500.0, 240.0, 0.0, 0.0, 1.0";
    let text = opencv_text().replacen("500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0", bad, 1);
    let e = error_of("k.yml", &text, None);
    assert_has(&e, &["M1", "got [500 0 320; 7 500 240; 0 0 1]"]);
}

#[test]
fn ros_unknown_distortion_model_and_missing_matrix() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = camera_model::Calibration {
        rig: camera_model::StereoRig {
            left: camera_model::CameraModel::new(
                camera_model::ImageSize {
                    width: 64,
                    height: 48,
                },
                camera_model::Intrinsics::new(50.0, 50.0, 32.0, 24.0).unwrap(),
                camera_model::Distortion::none(),
            ),
            right: camera_model::CameraModel::new(
                camera_model::ImageSize {
                    width: 64,
                    height: 48,
                },
                camera_model::Intrinsics::new(50.0, 50.0, 32.0, 24.0).unwrap(),
                camera_model::Distortion::none(),
            ),
            r_right_left: camera_model::nalgebra::Matrix3::identity(),
            t_right_left_mm: camera_model::nalgebra::Vector3::new(-60.0, 0.0, 0.0),
        },
        rectification: None,
    };
    c.rectification = Some(stereo_cv::rectify::stereo_rectify(&c.rig, 0.0).unwrap());
    calib_io::ros::write_dir(dir.path(), &c).unwrap();
    let right = dir.path().join("right.yaml");
    let left = dir.path().join("left.yaml");
    let text = std::fs::read_to_string(&right).unwrap();
    std::fs::write(&right, text.replace("plumb_bob", "equidistant")).unwrap();
    let e = load_calibration(&[dir.path().to_path_buf()], None)
        .unwrap_err()
        .to_string();
    assert_has(
        &e,
        &[
            "right.yaml",
            "key 'distortion_model'",
            "'equidistant' is not supported",
        ],
    );
    let cut: String = text
        .lines()
        .take_while(|l| !l.starts_with("projection_matrix"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&right, cut).unwrap();
    let e = load_calibration(&[left, right], Some(Format::Ros))
        .unwrap_err()
        .to_string();
    assert_has(&e, &["right.yaml", "missing key 'projection_matrix'"]);
}

#[test]
fn format_names_unknown_format_and_detection() {
    for (name, f) in [
        ("native", Format::Native),
        ("toml", Format::Native),
        ("opencv", Format::OpencvYaml),
        ("opencv-yaml", Format::OpencvYaml),
        ("opencv-xml", Format::OpencvXml),
        ("xml", Format::OpencvXml),
        ("ros", Format::Ros),
        ("kitti", Format::Kitti),
        ("middlebury", Format::Middlebury),
        ("euroc", Format::Euroc),
    ] {
        assert_eq!(name.parse::<Format>().unwrap(), f);
        assert_eq!(f.name().parse::<Format>().unwrap(), f);
    }
    let e = "matlab".parse::<Format>().unwrap_err();
    assert!(matches!(e, FormatError::UnknownFormat { .. }));
    assert_has(&e.to_string(), &["'matlab'", "native|toml", "euroc"]);

    let dir = tempfile::tempdir().unwrap();
    let unknown = write(dir.path(), "notes.txt", "just some words\n");
    let e = load_calibration(&[unknown], None).unwrap_err().to_string();
    assert_has(
        &e,
        &["notes.txt", "cannot tell the calibration format", "--format"],
    );
    let yaml = write(dir.path(), "other.yaml", "foo: 1\nbar: [1, 2]\n");
    let e = Format::detect(&[yaml]).unwrap_err().to_string();
    assert_has(&e, &["other.yaml", "YAML without the keys"]);
    let kitti = write(dir.path(), "calib.txt", &format!("P0: {P0}\nP1: {P1}\n"));
    let yml = write(dir.path(), "s.yml", &opencv_text());
    assert_eq!(
        Format::detect(std::slice::from_ref(&yml)).unwrap(),
        Format::OpencvYaml
    );
    let e = Format::detect(&[kitti.clone(), yml]).unwrap_err().to_string();
    assert_has(&e, &["s.yml", "is OpenCV YAML but", "calib.txt is KITTI"]);
    let e = load_calibration(&[kitti.clone(), kitti], Some(Format::Kitti))
        .unwrap_err()
        .to_string();
    assert_has(&e, &["KITTI", "expected 1 file(s), got 2"]);
    let missing = dir.path().join("absent.toml");
    let e = load_calibration(&[missing], None).unwrap_err().to_string();
    assert_has(&e, &["absent.toml"]);
}

#[test]
fn native_file_of_another_version_is_refused_by_name() {
    let c = load_calibration(
        &[Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/formats/middlebury-adirondack/calib.txt")],
        None,
    )
    .unwrap();
    let text = c.to_toml_string().replace("version = 1", "version = 7");
    let e = error_of("future.toml", &text, None);
    assert_has(&e, &["future.toml", "version 7", "reads version 1"]);
}

#[test]
fn two_file_formats_say_which_files_they_need() {
    let dir = tempfile::tempdir().unwrap();
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/formats/euroc/cam0/sensor.yaml");
    let e = load_calibration(&[fixture], None).unwrap_err().to_string();
    assert_has(&e, &["EuRoC", "expected 2 file(s)", "cam1/sensor.yaml", "got 1"]);
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let e = load_calibration(&[empty], None).unwrap_err().to_string();
    assert_has(&e, &["empty", "a folder without left.yaml/right.yaml"]);
}
