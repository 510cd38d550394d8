//! Kalibr `camchain.yaml` (the output of `kalibr_calibrate_cameras`), import and export.
//!
//! ```yaml
//! cam0:
//!   camera_model: pinhole
//!   intrinsics: [fu, fv, pu, pv]
//!   distortion_model: radtan
//!   distortion_coeffs: [k1, k2, r1, r2]
//!   resolution: [width, height]
//! cam1:
//!   T_cn_cnm1:            # cam0 -> cam1, metres: X_cam1 = T_cn_cnm1 * X_cam0
//!   - [r11, r12, r13, tx]
//!   - [r21, r22, r23, ty]
//!   - [r31, r32, r33, tz]
//!   - [0.0, 0.0, 0.0, 1.0]
//!   camera_model: pinhole
//!   ...
//! ```
//! `cam0` is the left camera and `cam1` the right one; further cameras are ignored.
//! `T_cn_cnm1` of `cam1` is OpenCV's `[R | T]` (`r_right_left`, `t_right_left`), converted
//! from metres to millimetres. Only `pinhole` + `radtan` (OpenCV's `k1 k2 p1 p2`) are
//! supported: Kalibr's `equidistant` (fisheye) and other models are refused by name, and an
//! export of a calibration with more than 4 non-zero coefficients is refused rather than
//! truncated. The file holds no rectification (tools compute it). Other keys (`cam_overlaps`,
//! `rostopic`, `timeshift_cam_imu`, `T_cam_imu`) are accepted and ignored on import;
//! `rostopic` is written so that Kalibr-based tools find the topics.

use std::fmt::Write as _;
use std::path::Path;

use camera_model::{Calibration, CameraModel, StereoRig};
use nalgebra::Matrix4;
use serde_yaml_ng::Value;

use crate::euroc::{check_rigid, pinhole_camera};
use crate::yaml::{self, flow_list, YamlDoc};
use crate::{write_atomic, FormatError};

const NAME: &str = "Kalibr camchain";
const MM_PER_M: f64 = 1000.0;

/// True when the parsed file looks like a camchain (for format detection): a `cam0` mapping
/// with `intrinsics`.
pub(crate) fn looks_like(doc: &YamlDoc) -> bool {
    matches!(doc.get("cam0"), Some(Value::Mapping(m)) if m.contains_key("intrinsics"))
}

fn camera_doc<'p>(doc: &YamlDoc<'p>, key: &str) -> Result<YamlDoc<'p>, FormatError> {
    match doc.get(key) {
        Some(Value::Mapping(m)) => Ok(YamlDoc {
            path: doc.path,
            map: m.clone(),
            xml: false,
        }),
        Some(_) => Err(doc.err(key, "expected a mapping of camera keys")),
        None => Err(FormatError::invalid(
            doc.path,
            format!("missing key '{key}' (a stereo camchain needs cam0 and cam1)"),
        )),
    }
}

/// Prefix a content error with the camera it is about (`cam1: key 'intrinsics': ...`).
fn in_camera(cam: &str, e: FormatError) -> FormatError {
    match e {
        FormatError::Invalid { path, message } => FormatError::Invalid {
            path,
            message: format!("{cam}: {message}"),
        },
        other => other,
    }
}

fn transform(doc: &YamlDoc, key: &str) -> Result<Matrix4<f64>, FormatError> {
    let bad = || doc.err(key, "expected 4 rows of 4 numbers (a 4x4 rigid transform)");
    let Some(Value::Sequence(rows)) = doc.get(key) else {
        return Err(match doc.get(key) {
            None => FormatError::invalid(doc.path, format!("missing key '{key}' (cam0 -> cam1 transform)")),
            Some(_) => bad(),
        });
    };
    if rows.len() != 4 {
        return Err(bad());
    }
    let mut t = Matrix4::zeros();
    for (r, row) in rows.iter().enumerate() {
        let Value::Sequence(items) = row else {
            return Err(bad());
        };
        if items.len() != 4 {
            return Err(bad());
        }
        for (c, item) in items.iter().enumerate() {
            t[(r, c)] = item.as_f64().ok_or_else(bad)?;
        }
    }
    check_rigid(doc, key, &t)?;
    Ok(t)
}

/// Read a camchain file: `cam0` is the left camera, `cam1` the right one.
pub fn read(path: &Path) -> Result<Calibration, FormatError> {
    let doc = yaml::load(path)?;
    let cam0 = camera_doc(&doc, "cam0")?;
    let cam1 = camera_doc(&doc, "cam1")?;
    let left = pinhole_camera(&cam0, "distortion_coeffs").map_err(|e| in_camera("cam0", e))?;
    let right = pinhole_camera(&cam1, "distortion_coeffs").map_err(|e| in_camera("cam1", e))?;
    let t = transform(&cam1, "T_cn_cnm1").map_err(|e| in_camera("cam1", e))?;
    let t_right_left_mm = t.fixed_view::<3, 1>(0, 3).into_owned() * MM_PER_M;
    if t_right_left_mm.norm() == 0.0 {
        return Err(FormatError::invalid(
            path,
            "cam1: key 'T_cn_cnm1': the cameras are at the same place (zero baseline)",
        ));
    }
    Ok(Calibration {
        rig: StereoRig {
            left,
            right,
            r_right_left: t.fixed_view::<3, 3>(0, 0).into_owned(),
            t_right_left_mm,
        },
        rectification: None,
    })
}

fn radtan(name: &str, cam: &CameraModel) -> Result<Vec<f64>, FormatError> {
    let c = cam.distortion.coeffs();
    if c.len() > 4 && c[4..].iter().any(|&x| x != 0.0) {
        return Err(FormatError::Unsupported {
            format: NAME,
            message: format!(
                "the {name} camera has {} distortion coefficients with non-zero k3 or higher; Kalibr's radtan holds 4 (k1 k2 p1 p2): calibrate with --distortion radtan4 or write another format",
                c.len()
            ),
        });
    }
    let mut out = c.iter().copied().take(4).collect::<Vec<_>>();
    out.resize(4, 0.0);
    Ok(out)
}

fn camera_text(out: &mut String, cam: &CameraModel, coeffs: &[f64], topic: &str) {
    let k = &cam.intrinsics;
    let _ = writeln!(out, "  camera_model: pinhole");
    let _ = writeln!(out, "  intrinsics: {}", flow_list(&[k.fx, k.fy, k.cx, k.cy]));
    let _ = writeln!(out, "  distortion_model: radtan");
    let _ = writeln!(out, "  distortion_coeffs: {}", flow_list(coeffs));
    let _ = writeln!(out, "  resolution: [{}, {}]", cam.size.width, cam.size.height);
    let _ = writeln!(out, "  rostopic: {topic}");
}

/// The camchain text of a calibration (the rectification, if any, is not stored).
pub fn to_string(calib: &Calibration) -> Result<String, FormatError> {
    let rig = &calib.rig;
    let (dl, dr) = (radtan("left", &rig.left)?, radtan("right", &rig.right)?);
    let mut out = String::from("# Kalibr camchain; lengths in metres; cam0 = left, cam1 = right\n");
    out.push_str("cam0:\n");
    camera_text(&mut out, &rig.left, &dl, "/cam0/image_raw");
    let _ = writeln!(out, "  cam_overlaps: [1]");
    out.push_str("cam1:\n");
    out.push_str("  T_cn_cnm1:\n");
    for r in 0..3 {
        let row = [
            rig.r_right_left[(r, 0)],
            rig.r_right_left[(r, 1)],
            rig.r_right_left[(r, 2)],
            rig.t_right_left_mm[r] / MM_PER_M,
        ];
        let _ = writeln!(out, "  - {}", flow_list(&row));
    }
    let _ = writeln!(out, "  - {}", flow_list(&[0.0, 0.0, 0.0, 1.0]));
    camera_text(&mut out, &rig.right, &dr, "/cam1/image_raw");
    let _ = writeln!(out, "  cam_overlaps: [0]");
    Ok(out)
}

/// Write [`to_string`] to `path` (atomic).
pub fn write(path: &Path, calib: &Calibration) -> Result<(), FormatError> {
    let text = to_string(calib)?;
    write_atomic(path, text.as_bytes()).map_err(|e| FormatError::write(path, e))
}
