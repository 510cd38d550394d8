//! ROS `camera_info` YAML (the files of `camera_calibration_parsers`), one per camera:
//! `image_width`, `image_height`, `camera_name`, `camera_matrix`, `distortion_model`
//! (`plumb_bob` for 5 coefficients, `rational_polynomial` for 8), `distortion_coefficients`,
//! `rectification_matrix` (`R1` / `R2`) and `projection_matrix` (`P1` / `P2`), each matrix as
//! `{rows, cols, data}` (row-major).
//!
//! ROS lengths are metres: `P2[0,3] = -fx' * B` with `B` in metres. This module converts to
//! and from the toolkit's millimetres.
//!
//! Reading a pair back: the rectified frames of both cameras are parallel, so with
//! `t_i = inverse(P_i[:, 0..3]) * P_i[:, 3]` (the camera's offset in the common rectified
//! frame) the translation between the rectified frames is `t = t_right - t_left`, and
//! `X_right = R2^T (R1 X_left + t)`: `R = R2^T R1`, `T = R2^T t`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use camera_model::{Calibration, CameraModel, Distortion, ImageSize, Intrinsics, Rectification, StereoRig};
use nalgebra::{Matrix3, Matrix3x4, Vector3};

use super::rectified::{full_rect, required_rectification};
use super::yaml::{self, row_major, write_matrix, YamlDoc};
use super::FormatError;

const NAME: &str = "ROS camera_info";
/// File names written by [`write_dir`].
pub const LEFT_FILE: &str = "left.yaml";
/// File names written by [`write_dir`].
pub const RIGHT_FILE: &str = "right.yaml";
const MM_PER_M: f64 = 1000.0;

/// Write `left.yaml` and `right.yaml` into `dir` (created when missing), each atomically.
/// The calibration must have a rectification ([`FormatError::NoRectification`]).
pub fn write_dir(dir: &Path, calib: &Calibration) -> Result<(), FormatError> {
    write_files(&dir.join(LEFT_FILE), &dir.join(RIGHT_FILE), calib)
}

/// Write the two `camera_info` files under the given names, each atomically.
pub fn write_files(left: &Path, right: &Path, calib: &Calibration) -> Result<(), FormatError> {
    let [l, r] = to_strings(calib)?;
    crate::write_atomic(left, l.as_bytes()).map_err(|e| FormatError::write(left, e))?;
    crate::write_atomic(right, r.as_bytes()).map_err(|e| FormatError::write(right, e))
}

/// The texts of `left.yaml` and `right.yaml`.
pub fn to_strings(calib: &Calibration) -> Result<[String; 2], FormatError> {
    let rect = required_rectification(calib, NAME)?;
    let left = camera_text("left", &calib.rig.left, &rect.r_rect_left, &rect.p_left)?;
    let right = camera_text("right", &calib.rig.right, &rect.r_rect_right, &rect.p_right)?;
    Ok([left, right])
}

fn camera_text(
    name: &str,
    cam: &CameraModel,
    r: &Matrix3<f64>,
    p_mm: &Matrix3x4<f64>,
) -> Result<String, FormatError> {
    let coeffs = cam.distortion.coeffs();
    let (model, coeffs) = match coeffs.len() {
        0 => ("plumb_bob", vec![0.0; 5]),
        4 => ("plumb_bob", [coeffs, &[0.0]].concat()),
        5 => ("plumb_bob", coeffs.to_vec()),
        8 => ("rational_polynomial", coeffs.to_vec()),
        n => {
            return Err(FormatError::Unsupported {
                format: NAME,
                message: format!(
                    "the {name} camera has {n} distortion coefficients; camera_info holds 5 (plumb_bob) or 8 (rational_polynomial)"
                ),
            })
        }
    };
    let mut p_m = *p_mm;
    for row in 0..3 {
        p_m[(row, 3)] /= MM_PER_M;
    }
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# ROS camera_info; lengths in metres (projection_matrix[0,3] = -fx * baseline_m)"
    );
    let _ = writeln!(out, "image_width: {}", cam.size.width);
    let _ = writeln!(out, "image_height: {}", cam.size.height);
    let _ = writeln!(out, "camera_name: {name}");
    write_matrix(
        &mut out,
        "camera_matrix",
        3,
        3,
        &row_major(&cam.intrinsics.matrix()),
    );
    let _ = writeln!(out, "distortion_model: {model}");
    write_matrix(&mut out, "distortion_coefficients", 1, coeffs.len(), &coeffs);
    write_matrix(&mut out, "rectification_matrix", 3, 3, &row_major(r));
    write_matrix(&mut out, "projection_matrix", 3, 4, &row_major(&p_m));
    Ok(out)
}

struct RosCamera {
    path: PathBuf,
    camera: CameraModel,
    r_rect: Matrix3<f64>,
    /// Projection with the last column in mm.
    p_mm: Matrix3x4<f64>,
}

/// True when the parsed file looks like a ROS `camera_info` file (for format detection).
pub(crate) fn looks_like(doc: &YamlDoc) -> bool {
    doc.has("camera_matrix") && doc.has("projection_matrix")
}

fn read_camera(path: &Path) -> Result<RosCamera, FormatError> {
    let doc = yaml::load(path)?;
    let w = doc.uint("image_width", "a positive integer")?;
    let h = doc.uint("image_height", "a positive integer")?;
    let size = ImageSize::new(w, h).map_err(|e| doc.err("image_width", e))?;
    let k = Intrinsics::from_matrix(&doc.matrix_shape("camera_matrix", 3, 3)?.to_smatrix())
        .map_err(|e| doc.err("camera_matrix", e))?;
    let model = doc.str("distortion_model", "plumb_bob or rational_polynomial")?;
    let coeffs = doc.vector("distortion_coefficients")?;
    let expected = match model.as_str() {
        "plumb_bob" => 5,
        "rational_polynomial" => 8,
        other => {
            return Err(doc.err(
                "distortion_model",
                format!(
                "'{other}' is not supported: expected plumb_bob (5 coefficients) or rational_polynomial (8)"
            ),
            ))
        }
    };
    // Some writers leave the list empty for an ideal camera.
    let coeffs = if coeffs.is_empty() {
        vec![0.0; expected]
    } else {
        coeffs
    };
    if coeffs.len() != expected {
        return Err(doc.err(
            "distortion_coefficients",
            format!("{model} needs {expected} coefficients, found {}", coeffs.len()),
        ));
    }
    let distortion = Distortion::new(coeffs).map_err(|e| doc.err("distortion_coefficients", e))?;
    let r_rect = doc.matrix_shape("rectification_matrix", 3, 3)?.to_smatrix();
    let mut p_mm: Matrix3x4<f64> = doc.matrix_shape("projection_matrix", 3, 4)?.to_smatrix();
    for row in 0..3 {
        p_mm[(row, 3)] *= MM_PER_M;
    }
    Ok(RosCamera {
        path: path.to_path_buf(),
        camera: CameraModel::new(size, k, distortion),
        r_rect,
        p_mm,
    })
}

fn has_offset(c: &RosCamera) -> bool {
    c.p_mm[(0, 3)] != 0.0 || c.p_mm[(1, 3)] != 0.0
}

/// Read a `camera_info` pair in either order: the left camera is the one whose projection
/// matrix has no translation column (else the file names `left`/`right` decide).
pub fn read_pair(a: &Path, b: &Path) -> Result<Calibration, FormatError> {
    let (ca, cb) = (read_camera(a)?, read_camera(b)?);
    let (left, right) = match (has_offset(&ca), has_offset(&cb)) {
        (false, true) => (ca, cb),
        (true, false) => (cb, ca),
        _ if super::name_has(a, "left") || super::name_has(b, "right") => (ca, cb),
        _ if super::name_has(b, "left") || super::name_has(a, "right") => (cb, ca),
        _ => {
            return Err(FormatError::invalid(
                a,
                format!(
                    "cannot tell the left from the right camera with {}: expected one projection_matrix with a zero last column (the left) or file names with 'left'/'right'",
                    b.display()
                ),
            ))
        }
    };
    let offset = |c: &RosCamera| -> Result<Vector3<f64>, FormatError> {
        let k = c.p_mm.fixed_view::<3, 3>(0, 0).into_owned();
        let inv = k.try_inverse().ok_or_else(|| {
            FormatError::invalid(&c.path, "key 'projection_matrix': its left 3x3 block is singular")
        })?;
        Ok(inv * c.p_mm.column(3))
    };
    let t_rect_mm = offset(&right)? - offset(&left)?;
    if t_rect_mm.norm() == 0.0 {
        return Err(FormatError::invalid(
            &right.path,
            "key 'projection_matrix': the right camera has no baseline (last column is zero)",
        ));
    }
    let r_right_left = right.r_rect.transpose() * left.r_rect;
    let t_right_left_mm = right.r_rect.transpose() * t_rect_mm;
    let rectification = Rectification {
        size: left.camera.size,
        r_rect_left: left.r_rect,
        r_rect_right: right.r_rect,
        p_left: left.p_mm,
        p_right: right.p_mm,
        q: Rectification::q_from_projections(&left.p_mm, &right.p_mm),
        valid_left: full_rect(left.camera.size),
        valid_right: full_rect(right.camera.size),
    };
    Ok(Calibration {
        rig: StereoRig {
            left: left.camera,
            right: right.camera,
            r_right_left,
            t_right_left_mm,
        },
        rectification: Some(rectification),
    })
}
