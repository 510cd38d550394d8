//! A whole stereo calibration and its native TOML file format.
//!
//! The file is self-describing: it names the model, the units and, for every matrix, which
//! frame it maps from and to. Matrices are written row by row. Example (abridged):
//! ```toml
//! format = "stereo-toolkit-calibration"
//! version = 1
//! model = "pinhole-opencv-radtan"
//! units = "mm"
//!
//! [left]
//! image_size = { width = 640, height = 480 }
//! camera_matrix = [[536.07, 0.0, 342.37], [0.0, 536.02, 235.54], [0.0, 0.0, 1.0]]
//! distortion = [-0.265, -0.046, 0.0018, -0.00031, 0.25]
//!
//! [extrinsics]
//! rotation_right_from_left = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
//! translation_right_from_left_mm = [-3.34, 0.04, -0.0015]
//! ```

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{SMatrix, Vector3};
use serde::{Deserialize, Serialize};

use crate::{CameraModel, Distortion, ImageSize, Intrinsics, PixelRect, Rectification, StereoRig};

/// Value of the `format` key of a native calibration file.
pub const FORMAT_NAME: &str = "stereo-toolkit-calibration";
/// The version this crate reads and writes.
pub const FORMAT_VERSION: u32 = 1;
/// Value of the `model` key: pinhole intrinsics with OpenCV's distortion model.
pub const MODEL_NAME: &str = "pinhole-opencv-radtan";

/// A stereo rig and, when computed, its rectification.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    pub rig: StereoRig,
    pub rectification: Option<Rectification>,
}

/// Why a native calibration file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationFileError {
    #[error("{path}: cannot read")]
    Read { path: String, source: std::io::Error },
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
}

struct FileHeaderOnly {
    format: Option<String>,
    version: Option<i64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CalibrationFile {
    format: String,
    version: u32,
    model: String,
    units: String,
    #[serde(default)]
    comment: Option<String>,
    left: CameraSection,
    right: CameraSection,
    extrinsics: ExtrinsicsSection,
    rectification: Option<RectificationSection>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraSection {
    image_size: ImageSize,
    camera_matrix: [[f64; 3]; 3],
    distortion: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ExtrinsicsSection {
    rotation_right_from_left: [[f64; 3]; 3],
    translation_right_from_left_mm: [f64; 3],
    #[serde(default)]
    baseline_mm: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RectificationSection {
    image_size: ImageSize,
    rotation_rect_left_from_left: [[f64; 3]; 3],
    rotation_rect_right_from_right: [[f64; 3]; 3],
    projection_left: [[f64; 4]; 3],
    projection_right: [[f64; 4]; 3],
    disparity_to_depth: [[f64; 4]; 4],
    valid_left: PixelRect,
    valid_right: PixelRect,
}

fn mat<const R: usize, const C: usize>(rows: &[[f64; C]; R]) -> SMatrix<f64, R, C> {
    SMatrix::from_fn(|r, c| rows[r][c])
}

impl Calibration {
    /// Read a native TOML calibration file.
    pub fn load(path: &Path) -> Result<Self, CalibrationFileError> {
        let text = std::fs::read_to_string(path).map_err(|source| CalibrationFileError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text).map_err(|message| CalibrationFileError::Invalid {
            path: path.display().to_string(),
            message,
        })
    }

    /// Parse the native TOML format; the error says which key is wrong and what was expected.
    pub fn from_toml_str(text: &str) -> Result<Self, String> {
        // Check format and version first so that a file of another version gets that message,
        // not a complaint about a key it has.
        let value: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| format!("not valid TOML: {e}"))?;
        let header = FileHeaderOnly {
            format: value.get("format").and_then(|v| v.as_str()).map(str::to_owned),
            version: value.get("version").and_then(|v| v.as_integer()),
        };
        match header.format.as_deref() {
            Some(FORMAT_NAME) => {}
            Some(other) => return Err(format!("key 'format' is '{other}', expected '{FORMAT_NAME}'")),
            None => return Err(format!("missing key 'format' (expected format = \"{FORMAT_NAME}\"): is this a native calibration file?")),
        }
        match header.version {
            Some(v) if v == i64::from(FORMAT_VERSION) => {}
            Some(v) => {
                return Err(format!(
                "calibration format version {v} is not supported: this build reads version {FORMAT_VERSION}"
            ))
            }
            None => return Err("missing key 'version' (an integer)".into()),
        }
        let file: CalibrationFile = toml::from_str(text).map_err(|e| e.to_string())?;
        if file.model != MODEL_NAME {
            return Err(format!(
                "key 'model' is '{}', only '{MODEL_NAME}' is supported",
                file.model
            ));
        }
        if file.units != "mm" {
            return Err(format!("key 'units' is '{}', expected \"mm\"", file.units));
        }
        let _ = (
            &file.format,
            file.version,
            &file.comment,
            file.extrinsics.baseline_mm,
        );
        let camera = |s: &CameraSection, name: &str| -> Result<CameraModel, String> {
            let size = ImageSize::new(s.image_size.width, s.image_size.height)
                .map_err(|e| format!("[{name}] image_size: {e}"))?;
            let k = Intrinsics::from_matrix(&mat(&s.camera_matrix))
                .map_err(|e| format!("[{name}] camera_matrix: {e}"))?;
            let d = Distortion::new(s.distortion.clone()).map_err(|e| format!("[{name}] distortion: {e}"))?;
            Ok(CameraModel::new(size, k, d))
        };
        let rig = StereoRig {
            left: camera(&file.left, "left")?,
            right: camera(&file.right, "right")?,
            r_right_left: mat(&file.extrinsics.rotation_right_from_left),
            t_right_left_mm: Vector3::from(file.extrinsics.translation_right_from_left_mm),
        };
        let rectification = file.rectification.map(|r| Rectification {
            size: r.image_size,
            r_rect_left: mat(&r.rotation_rect_left_from_left),
            r_rect_right: mat(&r.rotation_rect_right_from_right),
            p_left: mat(&r.projection_left),
            p_right: mat(&r.projection_right),
            q: mat(&r.disparity_to_depth),
            valid_left: r.valid_left,
            valid_right: r.valid_right,
        });
        Ok(Calibration { rig, rectification })
    }

    /// The native TOML text, with comments saying what each matrix maps. Numbers are written
    /// in Rust's shortest round-trip form, so reading the file back is exact.
    pub fn to_toml_string(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "# Stereo calibration (native format of the stereo toolkit).");
        let _ = writeln!(
            s,
            "# Pixels: origin at the centre of the top-left pixel, u right, v down."
        );
        let _ = writeln!(
            s,
            "# Camera frames: x right, y down, z forward. Lengths in millimetres."
        );
        let _ = writeln!(s, "format = \"{FORMAT_NAME}\"");
        let _ = writeln!(s, "version = {FORMAT_VERSION}");
        let _ = writeln!(s, "model = \"{MODEL_NAME}\"");
        let _ = writeln!(s, "units = \"mm\"");
        for (name, cam) in [("left", &self.rig.left), ("right", &self.rig.right)] {
            let _ = writeln!(s, "\n[{name}]");
            let _ = writeln!(
                s,
                "image_size = {{ width = {}, height = {} }}",
                cam.size.width, cam.size.height
            );
            let _ = writeln!(
                s,
                "# K: normalised image coordinates (x/z, y/z, 1) -> pixels (u, v, 1)"
            );
            let _ = writeln!(s, "camera_matrix = {}", rows(&cam.intrinsics.matrix()));
            let _ = writeln!(
                s,
                "# OpenCV order: k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [tau_x tau_y]]]]"
            );
            let _ = writeln!(s, "distortion = {}", list(cam.distortion.coeffs()));
        }
        let _ = writeln!(s, "\n[extrinsics]");
        let _ = writeln!(
            s,
            "# X_right = rotation_right_from_left * X_left + translation_right_from_left_mm"
        );
        let _ = writeln!(s, "# (OpenCV stereoCalibrate's R and T)");
        let _ = writeln!(s, "rotation_right_from_left = {}", rows(&self.rig.r_right_left));
        let _ = writeln!(
            s,
            "translation_right_from_left_mm = {}",
            list(self.rig.t_right_left_mm.as_slice())
        );
        let _ = writeln!(s, "# informational: |translation| (ignored when read)");
        let _ = writeln!(s, "baseline_mm = {}", self.rig.baseline_mm());
        if let Some(r) = &self.rectification {
            let _ = writeln!(s, "\n[rectification]");
            let _ = writeln!(
                s,
                "# OpenCV stereoRectify outputs R1, R2, P1, P2, Q, validPixROI1/2"
            );
            let _ = writeln!(
                s,
                "image_size = {{ width = {}, height = {} }}",
                r.size.width, r.size.height
            );
            let _ = writeln!(s, "# R1: unrectified left camera frame -> rectified left frame");
            let _ = writeln!(s, "rotation_rect_left_from_left = {}", rows(&r.r_rect_left));
            let _ = writeln!(s, "# R2: unrectified right camera frame -> rectified right frame");
            let _ = writeln!(s, "rotation_rect_right_from_right = {}", rows(&r.r_rect_right));
            let _ = writeln!(s, "# P1: rectified left frame (mm) -> rectified left pixels");
            let _ = writeln!(s, "projection_left = {}", rows(&r.p_left));
            let _ = writeln!(s, "# P2: rectified left frame (mm) -> rectified right pixels");
            let _ = writeln!(s, "projection_right = {}", rows(&r.p_right));
            let _ = writeln!(
                s,
                "# Q: (u, v, disparity, 1) in the rectified left image -> homogeneous 3D point, mm"
            );
            let _ = writeln!(s, "disparity_to_depth = {}", rows(&r.q));
            let v = r.valid_left;
            let _ = writeln!(
                s,
                "valid_left = {{ x = {}, y = {}, width = {}, height = {} }}",
                v.x, v.y, v.width, v.height
            );
            let v = r.valid_right;
            let _ = writeln!(
                s,
                "valid_right = {{ x = {}, y = {}, width = {}, height = {} }}",
                v.x, v.y, v.width, v.height
            );
        }
        s
    }
}

fn num(x: f64) -> String {
    // TOML floats need a decimal point or exponent; `{:?}` gives the shortest exact form.
    if x.is_finite() {
        format!("{x:?}")
    } else if x.is_nan() {
        "nan".into()
    } else if x > 0.0 {
        "inf".into()
    } else {
        "-inf".into()
    }
}

fn list(values: &[f64]) -> String {
    format!(
        "[{}]",
        values.iter().map(|&v| num(v)).collect::<Vec<_>>().join(", ")
    )
}

fn rows<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> String {
    let r: Vec<String> = (0..R)
        .map(|r| list(&(0..C).map(|c| m[(r, c)]).collect::<Vec<_>>()))
        .collect();
    format!("[{}]", r.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Matrix3x4, Matrix4};

    fn sample() -> Calibration {
        let cam = |fx: f64| {
            CameraModel::new(
                ImageSize {
                    width: 640,
                    height: 480,
                },
                Intrinsics::new(fx, fx * 1.001, 320.1, 239.7).unwrap(),
                Distortion::new(vec![-0.2, 0.05, 1e-3, -2e-4, 0.01]).unwrap(),
            )
        };
        let rig = StereoRig {
            left: cam(500.123456789),
            right: cam(501.3),
            r_right_left: nalgebra::Rotation3::from_euler_angles(0.01, -0.02, 0.003).into_inner(),
            t_right_left_mm: Vector3::new(-60.1, 0.3, -0.1),
        };
        let rect = Rectification {
            size: rig.left.size,
            r_rect_left: Matrix3::identity(),
            r_rect_right: Matrix3::identity(),
            p_left: Matrix3x4::from_fn(|r, c| (r * 4 + c) as f64 / 3.0),
            p_right: Matrix3x4::from_fn(|r, c| (r * 4 + c) as f64 / 7.0),
            q: Matrix4::from_fn(|r, c| (r * 4 + c) as f64 * 0.1),
            valid_left: PixelRect::new(1, 2, 600, 400),
            valid_right: PixelRect::new(3, 4, 590, 410),
        };
        Calibration {
            rig,
            rectification: Some(rect),
        }
    }

    #[test]
    fn native_round_trip_is_exact() {
        let c = sample();
        let back = Calibration::from_toml_str(&c.to_toml_string()).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn other_version_is_refused_clearly() {
        let text = sample().to_toml_string().replace("version = 1", "version = 2");
        let e = Calibration::from_toml_str(&text).unwrap_err();
        assert!(e.contains("version 2") && e.contains("reads version 1"), "{e}");
    }

    #[test]
    fn unknown_key_is_named() {
        let text = sample()
            .to_toml_string()
            .replace("[extrinsics]", "[extrinsics]\nrotaton = 3");
        let e = Calibration::from_toml_str(&text).unwrap_err();
        assert!(e.contains("rotaton"), "{e}");
    }

    #[test]
    fn bad_distortion_count_is_named() {
        let text = sample().to_toml_string().replacen(
            "distortion = [-0.2, 0.05, 0.001, -0.0002, 0.01]",
            "distortion = [0.1, 0.2]",
            1,
        );
        let e = Calibration::from_toml_str(&text).unwrap_err();
        assert!(e.contains("[left] distortion"), "{e}");
    }
}
