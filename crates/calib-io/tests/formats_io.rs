//! Round trips of the writable formats, and interoperability with OpenCV's own
//! `cv::FileStorage` in both directions.
#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use std::path::{Path, PathBuf};

use calib_io::{load_calibration, opencv_yaml, ros, save_calibration, Format, FormatError};
use camera_model::nalgebra::{DMatrix, Rotation3, Vector3};
use camera_model::{Calibration, CameraModel, Distortion, ImageSize, Intrinsics, StereoRig};
use opencv::core::{
    FileNodeTraitConst, FileNode_FLOW, FileNode_SEQ, FileStorage, FileStorageTrait, FileStorageTraitConst,
};
use stereo_cv::mat::{row_to_mat, to_dmatrix, to_mat};

/// Numbers must survive the text formats to this (the requirement).
const ROUND_TRIP: f64 = 1e-12;
/// Geometry recovered from ROS's R1/R2/P2 (products of rotations): rounding only.
const RECOVERED: f64 = 1e-9;

fn rig() -> StereoRig {
    let cam = |fx: f64, fy: f64, cx: f64, cy: f64, d: Vec<f64>| {
        CameraModel::new(
            ImageSize {
                width: 640,
                height: 480,
            },
            Intrinsics::new(fx, fy, cx, cy).unwrap(),
            Distortion::new(d).unwrap(),
        )
    };
    StereoRig {
        left: cam(
            536.0738,
            536.0162,
            342.3706,
            235.5368,
            vec![-0.2651, -0.0466, 0.0018, -0.00031, 0.2525],
        ),
        right: cam(
            535.1234,
            535.2345,
            320.1234,
            240.9876,
            vec![-0.2812, 0.0913, 0.00107, 0.00021, -0.0543],
        ),
        r_right_left: Rotation3::from_euler_angles(0.0041, -0.0063, 0.00317).into_inner(),
        t_right_left_mm: Vector3::new(-33.4512345, 0.4123456, -0.1312345),
    }
}

fn rectified() -> Calibration {
    let rig = rig();
    let r = stereo_cv::rectify::stereo_rectify(&rig, 0.0).unwrap();
    Calibration {
        rig,
        rectification: Some(r),
    }
}

fn max_diff(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    assert_eq!(a.shape(), b.shape());
    (a - b).abs().max()
}

fn d<const R: usize, const C: usize>(m: &camera_model::nalgebra::SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_fn(R, C, |r, c| m[(r, c)])
}

fn assert_same(a: &Calibration, b: &Calibration, tol: f64) {
    for (x, y) in [(&a.rig.left, &b.rig.left), (&a.rig.right, &b.rig.right)] {
        assert_eq!(x.size, y.size);
        assert!(max_diff(&d(&x.intrinsics.matrix()), &d(&y.intrinsics.matrix())) <= tol);
        let (px, py) = (x.distortion.padded(), y.distortion.padded());
        assert!(
            px.iter().zip(py.iter()).all(|(p, q)| (p - q).abs() <= tol),
            "{px:?} vs {py:?}"
        );
    }
    assert!(max_diff(&d(&a.rig.r_right_left), &d(&b.rig.r_right_left)) <= tol);
    assert!((a.rig.t_right_left_mm - b.rig.t_right_left_mm).abs().max() <= tol);
    let (ra, rb) = (
        a.rectification.as_ref().unwrap(),
        b.rectification.as_ref().unwrap(),
    );
    assert_eq!(ra.size, rb.size);
    assert!(max_diff(&d(&ra.r_rect_left), &d(&rb.r_rect_left)) <= tol);
    assert!(max_diff(&d(&ra.r_rect_right), &d(&rb.r_rect_right)) <= tol);
    assert!(max_diff(&d(&ra.p_left), &d(&rb.p_left)) <= tol * 1e3);
    assert!(
        max_diff(&d(&ra.p_right), &d(&rb.p_right)) <= tol * 1e6,
        "P2 holds f * B"
    );
    assert!(max_diff(&d(&ra.q), &d(&rb.q)) <= tol * 1e3);
    assert_eq!(ra.valid_left, rb.valid_left);
    assert_eq!(ra.valid_right, rb.valid_right);
}

fn paths(p: &[&Path]) -> Vec<PathBuf> {
    p.iter().map(|x| x.to_path_buf()).collect()
}

#[test]
fn toml_to_opencv_yaml_to_toml_round_trips_to_1e_12() {
    let dir = tempfile::tempdir().unwrap();
    let (toml, yml, back) = (
        dir.path().join("a.toml"),
        dir.path().join("a.yml"),
        dir.path().join("b.toml"),
    );
    let c = rectified();
    save_calibration(&paths(&[&toml]), Format::Native, &c).unwrap();
    let from_toml = load_calibration(&paths(&[&toml]), None).unwrap();
    save_calibration(&paths(&[&yml]), Format::OpencvYaml, &from_toml).unwrap();
    assert_eq!(Format::detect(&paths(&[&yml])).unwrap(), Format::OpencvYaml);
    let from_yml = load_calibration(&paths(&[&yml]), None).unwrap();
    save_calibration(&paths(&[&back]), Format::Native, &from_yml).unwrap();
    let again = load_calibration(&paths(&[&back]), None).unwrap();
    assert_same(&c, &again, ROUND_TRIP);
    // Shortest round-trip printing makes it exact, in fact.
    assert_eq!(again, c);
}

#[test]
fn written_yaml_loads_in_cv_file_storage_with_the_same_numbers() {
    written_file_loads_in_cv_file_storage("stereo.yml");
}

#[test]
fn written_xml_loads_in_cv_file_storage_with_the_same_numbers() {
    written_file_loads_in_cv_file_storage("stereo.xml");
}

fn written_file_loads_in_cv_file_storage(name: &str) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    let c = rectified();
    opencv_yaml::write(&path, &c).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    if name.ends_with(".xml") {
        assert!(
            text.starts_with("<?xml") && text.contains("type_id=\"opencv-matrix\""),
            "{text}"
        );
        assert_eq!(Format::detect(&paths(&[&path])).unwrap(), Format::OpencvXml);
    } else {
        assert!(text.starts_with("%YAML:1.0"), "{text}");
    }
    assert_eq!(opencv_yaml::read(&path, None).unwrap(), c);
    let fs = FileStorage::new(path.to_str().unwrap(), opencv::core::FileStorage_READ, "").unwrap();
    assert!(fs.is_opened().unwrap());
    let node_mat = |key: &str| to_dmatrix(&fs.get(key).unwrap().mat().unwrap()).unwrap();
    let r = c.rectification.as_ref().unwrap();
    let rig = &c.rig;
    let row = |v: &[f64]| DMatrix::from_row_slice(1, v.len(), v);
    let checks: Vec<(&str, DMatrix<f64>)> = vec![
        ("M1", d(&rig.left.intrinsics.matrix())),
        ("D1", row(rig.left.distortion.coeffs())),
        ("M2", d(&rig.right.intrinsics.matrix())),
        ("D2", row(rig.right.distortion.coeffs())),
        ("R", d(&rig.r_right_left)),
        ("T", d(&rig.t_right_left_mm)),
        ("R1", d(&r.r_rect_left)),
        ("R2", d(&r.r_rect_right)),
        ("P1", d(&r.p_left)),
        ("P2", d(&r.p_right)),
        ("Q", d(&r.q)),
    ];
    for (key, expected) in checks {
        let got = node_mat(key);
        assert!(
            max_diff(&got, &expected) <= ROUND_TRIP * expected.abs().max().max(1.0),
            "{key}: {got} vs {expected}"
        );
    }
    assert_eq!(fs.get("image_width").unwrap().to_i32().unwrap(), 640);
    assert_eq!(fs.get("image_height").unwrap().to_i32().unwrap(), 480);
    let roi = fs.get("validRoi1").unwrap();
    let got: Vec<i32> = (0..4).map(|i| roi.at(i).unwrap().to_i32().unwrap()).collect();
    let v = r.valid_left;
    assert_eq!(got, vec![v.x, v.y, v.width, v.height]);
}

/// Write a calibration with OpenCV's own FileStorage, as `stereo_calib.cpp` does.
fn write_with_opencv(path: &Path, c: &Calibration, keys: &[&str], size: bool) {
    let mut fs = FileStorage::new(path.to_str().unwrap(), opencv::core::FileStorage_WRITE, "").unwrap();
    let r = c.rectification.as_ref().unwrap();
    let rig = &c.rig;
    for &key in keys {
        let m = match key {
            "M1" => to_mat(&rig.left.intrinsics.matrix()).unwrap(),
            "D1" => row_to_mat(rig.left.distortion.coeffs()).unwrap(),
            "M2" => to_mat(&rig.right.intrinsics.matrix()).unwrap(),
            "D2" => row_to_mat(rig.right.distortion.coeffs()).unwrap(),
            "R" => to_mat(&rig.r_right_left).unwrap(),
            "T" => to_mat(&rig.t_right_left_mm).unwrap(),
            "R1" => to_mat(&r.r_rect_left).unwrap(),
            "R2" => to_mat(&r.r_rect_right).unwrap(),
            "P1" => to_mat(&r.p_left).unwrap(),
            "P2" => to_mat(&r.p_right).unwrap(),
            "Q" => to_mat(&r.q).unwrap(),
            other => panic!("{other}"),
        };
        fs.write_mat(key, &m).unwrap();
    }
    if size {
        fs.start_write_struct("imageSize", FileNode_SEQ | FileNode_FLOW, "")
            .unwrap();
        fs.write_i32("", rig.left.size.width as i32).unwrap();
        fs.write_i32("", rig.left.size.height as i32).unwrap();
        fs.end_write_struct().unwrap();
        for (key, v) in [("validRoi1", r.valid_left), ("validRoi2", r.valid_right)] {
            fs.start_write_struct(key, FileNode_SEQ | FileNode_FLOW, "")
                .unwrap();
            for x in [v.x, v.y, v.width, v.height] {
                fs.write_i32("", x).unwrap();
            }
            fs.end_write_struct().unwrap();
        }
    }
    fs.release().unwrap();
}

const ALL_KEYS: [&str; 11] = ["M1", "D1", "M2", "D2", "R", "T", "R1", "R2", "P1", "P2", "Q"];

#[test]
fn file_written_by_opencv_loads_here() {
    file_written_by_opencv_loads_here_as("opencv.yml");
}

#[test]
fn xml_file_written_by_opencv_loads_here() {
    file_written_by_opencv_loads_here_as("opencv.xml");
}

fn file_written_by_opencv_loads_here_as(name: &str) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    let c = rectified();
    write_with_opencv(&path, &c, &ALL_KEYS, true);
    let text = std::fs::read_to_string(&path).unwrap();
    if name.ends_with(".xml") {
        assert!(
            text.starts_with("<?xml") && text.contains("<opencv_storage>") && text.contains("opencv-matrix"),
            "{text}"
        );
        assert_eq!(Format::detect(&paths(&[&path])).unwrap(), Format::OpencvXml);
    } else {
        assert!(
            text.starts_with("%YAML:1.0") && text.contains("!!opencv-matrix"),
            "{text}"
        );
    }
    let got = opencv_yaml::read(&path, None).unwrap();
    // OpenCV prints 17 significant digits (%.16e): exact.
    assert_same(&c, &got, ROUND_TRIP);
    assert_eq!(load_calibration(&paths(&[&path]), None).unwrap(), got);
}

#[test]
fn opencv_sample_pair_without_size_needs_an_explicit_size_and_loads_in_either_order() {
    let dir = tempfile::tempdir().unwrap();
    let intr = dir.path().join("intrinsics.yml");
    let extr = dir.path().join("extrinsics.yml");
    let c = rectified();
    write_with_opencv(&intr, &c, &["M1", "D1", "M2", "D2"], false);
    write_with_opencv(&extr, &c, &["R", "T", "R1", "R2", "P1", "P2", "Q"], false);
    let e = opencv_yaml::read_pair(&intr, &extr, None).unwrap_err();
    assert!(matches!(e, FormatError::MissingImageSize { .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("intrinsics.yml") && msg.contains("imageSize") && msg.contains("--image-size"),
        "{msg}"
    );
    let size = Some(ImageSize {
        width: 640,
        height: 480,
    });
    let a = opencv_yaml::read_pair(&intr, &extr, size).unwrap();
    let b = opencv_yaml::read_pair(&extr, &intr, size).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.rig, c.rig);
    // No valid regions in the sample's files: the whole image.
    assert_eq!(a.rectification.as_ref().unwrap().valid_left.area(), 640 * 480);
    // One of the two alone says what is missing.
    let e = opencv_yaml::read(&intr, size).unwrap_err().to_string();
    assert!(e.contains("missing key 'R'") && e.contains("extrinsics"), "{e}");
    // A size that contradicts the file is refused.
    let one = dir.path().join("one.yml");
    opencv_yaml::write(&one, &c).unwrap();
    let e = opencv_yaml::read(
        &one,
        Some(ImageSize {
            width: 320,
            height: 240,
        }),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("640x480") && e.contains("320x240"), "{e}");
}

#[test]
fn our_pair_files_round_trip_and_export_computes_a_missing_rectification() {
    let dir = tempfile::tempdir().unwrap();
    let intr = dir.path().join("intrinsics.yml");
    let extr = dir.path().join("extrinsics.yml");
    let raw = Calibration {
        rig: rig(),
        rectification: None,
    };
    // The files store a rectification: this crate does not compute one, it refuses.
    let e = save_calibration(&paths(&[&extr, &intr]), Format::OpencvYaml, &raw).unwrap_err();
    assert!(matches!(e, FormatError::NoRectification { .. }), "{e}");
    assert!(!intr.exists() && !extr.exists());
    let completed = stereo_cv::rectify::with_rectification(&raw).unwrap();
    // Given in the "wrong" order: the names decide.
    save_calibration(&paths(&[&extr, &intr]), Format::OpencvYaml, &completed).unwrap();
    let text = std::fs::read_to_string(&intr).unwrap();
    assert!(text.contains("M1:") && !text.contains("R1:"), "{text}");
    let back = load_calibration(&paths(&[&intr, &extr]), None).unwrap();
    assert_eq!(back.rig, raw.rig);
    assert_same(&back, &rectified(), ROUND_TRIP);
}

#[test]
fn ros_pair_round_trips_rig_and_rectification_through_metres() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ros");
    let c = rectified();
    ros::write_dir(&out, &c).unwrap();
    let right = std::fs::read_to_string(out.join("right.yaml")).unwrap();
    let doc: serde_yaml_ng::Value = serde_yaml_ng::from_str(&right).unwrap();
    assert_eq!(doc["distortion_model"].as_str(), Some("plumb_bob"));
    assert_eq!(doc["projection_matrix"]["cols"].as_u64(), Some(4));
    let p03 = doc["projection_matrix"]["data"][3].as_f64().unwrap();
    let r = c.rectification.as_ref().unwrap();
    assert!(
        (p03 - r.p_right[(0, 3)] / 1000.0).abs() < 1e-12,
        "P2[0,3] in metres: {p03}"
    );
    for order in [["left.yaml", "right.yaml"], ["right.yaml", "left.yaml"]] {
        let files = paths(&[&out.join(order[0]), &out.join(order[1])]);
        assert_eq!(Format::detect(&files).unwrap(), Format::Ros);
        let back = load_calibration(&files, None).unwrap();
        assert_eq!(back.rig.left, c.rig.left);
        assert_eq!(back.rig.right, c.rig.right);
        assert!(max_diff(&d(&back.rig.r_right_left), &d(&c.rig.r_right_left)) < RECOVERED);
        assert!((back.rig.t_right_left_mm - c.rig.t_right_left_mm).norm() < RECOVERED);
        let rb = back.rectification.as_ref().unwrap();
        assert!(max_diff(&d(&rb.p_right), &d(&r.p_right)) < RECOVERED * 1e3);
        assert!(max_diff(&d(&rb.q), &d(&r.q)) < RECOVERED);
    }
    let folder = load_calibration(&paths(&[&out]), None).unwrap();
    assert!((folder.rig.baseline_mm() - c.rig.baseline_mm()).abs() < RECOVERED);
}

#[test]
fn ros_distortion_models_by_coefficient_count() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = rectified();
    c.rig.left.distortion = Distortion::new(vec![0.1, -0.02, 0.001, 0.002, 0.003, 0.01, 0.02, 0.03]).unwrap();
    c.rig.right.distortion = Distortion::new(vec![0.1, -0.02, 0.001, 0.002]).unwrap();
    ros::write_dir(dir.path(), &c).unwrap();
    let left = std::fs::read_to_string(dir.path().join("left.yaml")).unwrap();
    let right = std::fs::read_to_string(dir.path().join("right.yaml")).unwrap();
    assert!(
        left.contains("distortion_model: rational_polynomial") && left.contains("cols: 8"),
        "{left}"
    );
    assert!(
        right.contains("distortion_model: plumb_bob") && right.contains("cols: 5"),
        "{right}"
    );
    let back = load_calibration(&paths(&[dir.path()]), None).unwrap();
    assert_eq!(back.rig.left.distortion, c.rig.left.distortion);
    assert_eq!(
        back.rig.right.distortion.padded(),
        c.rig.right.distortion.padded()
    );
    c.rig.left.distortion = Distortion::new(vec![0.01; 12]).unwrap();
    let e = ros::write_dir(&dir.path().join("x"), &c).unwrap_err().to_string();
    assert!(
        e.contains("12 distortion coefficients") && e.contains("rational_polynomial"),
        "{e}"
    );
    assert!(!dir.path().join("x").join("left.yaml").exists());
}

#[test]
fn different_right_image_size_survives_opencv_yaml() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.yml");
    let mut c = rectified();
    c.rig.right.size = ImageSize {
        width: 800,
        height: 600,
    };
    opencv_yaml::write(&path, &c).unwrap();
    let back = opencv_yaml::read(&path, None).unwrap();
    assert_eq!(back.rig.right.size, c.rig.right.size);
    assert_eq!(back.rig.left.size, c.rig.left.size);
}
