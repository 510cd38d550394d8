//! EuRoC MAV / Kalibr `sensor.yaml` pairs (`cam0/sensor.yaml`, `cam1/sensor.yaml`).
//!
//! Keys: `T_BS` (body-from-sensor 4x4, `{rows: 4, cols: 4, data: [...]}` row-major, metres),
//! `resolution: [w, h]`, `camera_model: pinhole`, `intrinsics: [fu, fv, cu, cv]`,
//! `distortion_model: radial-tangential`, `distortion_coefficients: [k1, k2, p1, p2]`
//! (`sensor_type`, `comment`, `rate_hz` are accepted and ignored).
//!
//! The rig is `T_right_left = inverse(T_BS_right) * T_BS_left`, translation converted from
//! metres to millimetres. `cam0` is the left camera: the folder name (`cam0`/`cam1`) or the
//! `comment` tells which file is which; otherwise the first file given is the left one.
//! The cameras are not rectified: the calibration has no rectification (tools compute it).

use std::path::Path;

use camera_model::{Calibration, CameraModel, Distortion, ImageSize, Intrinsics, StereoRig};
use nalgebra::{Matrix3, Matrix4, Vector3};

use super::yaml::{self, YamlDoc};
use super::FormatError;

const MM_PER_M: f64 = 1000.0;
/// How far `T_BS`'s rotation may be from orthonormal (the files print about 12 digits).
const ROTATION_TOLERANCE: f64 = 1e-6;

/// True when the parsed file looks like a EuRoC/Kalibr sensor file (for format detection).
pub(crate) fn looks_like(doc: &YamlDoc) -> bool {
    doc.has("T_BS") || (doc.has("camera_model") && doc.has("intrinsics"))
}

struct Sensor {
    camera: CameraModel,
    /// Body-from-sensor transform, metres.
    t_body_sensor: Matrix4<f64>,
    index: Option<u32>,
}

fn cam_index(path: &Path, doc: &YamlDoc) -> Option<u32> {
    let from = |s: &str| -> Option<u32> {
        let lower = s.to_ascii_lowercase();
        let at = lower.find("cam")?;
        let digits: String = lower[at + 3..].chars().take_while(char::is_ascii_digit).collect();
        digits.parse().ok()
    };
    path.parent()
        .and_then(|p| p.file_name())
        .and_then(|n| from(&n.to_string_lossy()))
        .or_else(|| path.file_stem().and_then(|n| from(&n.to_string_lossy())))
        .or_else(|| match doc.get("comment") {
            Some(serde_yaml_ng::Value::String(s)) => from(s),
            _ => None,
        })
}

fn read_sensor(path: &Path) -> Result<Sensor, FormatError> {
    let doc = yaml::load(path)?;
    if let Some(v) = doc.get("sensor_type") {
        if v.as_str() != Some("camera") {
            return Err(doc.err("sensor_type", format!("expected 'camera', found {v:?}")));
        }
    }
    let camera = pinhole_camera(&doc, "distortion_coefficients")?;
    let t: Matrix4<f64> = doc.matrix_shape("T_BS", 4, 4)?.to_smatrix();
    check_rigid(&doc, "T_BS", &t)?;
    Ok(Sensor {
        camera,
        t_body_sensor: t,
        index: cam_index(path, &doc),
    })
}

/// A pinhole camera with radial-tangential distortion as EuRoC and Kalibr describe it:
/// `camera_model: pinhole`, `intrinsics: [fu, fv, cu, cv]`, `distortion_model:
/// radial-tangential` (or `radtan`), 4 coefficients under `coeffs_key`, `resolution: [w, h]`.
pub(crate) fn pinhole_camera(doc: &YamlDoc, coeffs_key: &str) -> Result<CameraModel, FormatError> {
    let model = doc.str("camera_model", "pinhole")?;
    if model != "pinhole" {
        return Err(doc.err(
            "camera_model",
            format!("'{model}' is not supported: expected pinhole"),
        ));
    }
    let k = doc.numbers("intrinsics", Some(4), "4 numbers [fu, fv, cu, cv]")?;
    let intrinsics = Intrinsics::new(k[0], k[1], k[2], k[3]).map_err(|e| doc.err("intrinsics", e))?;
    let dmodel = doc.str("distortion_model", "radial-tangential")?;
    if dmodel != "radial-tangential" && dmodel != "radtan" {
        return Err(doc.err(
            "distortion_model",
            format!("'{dmodel}' is not supported: expected radial-tangential"),
        ));
    }
    let coeffs = doc.numbers(coeffs_key, Some(4), "4 numbers [k1, k2, p1, p2]")?;
    let distortion = Distortion::new(coeffs).map_err(|e| doc.err(coeffs_key, e))?;
    let res = doc.numbers("resolution", Some(2), "2 integers [width, height]")?;
    if res
        .iter()
        .any(|x| x.fract() != 0.0 || *x < 1.0 || *x > f64::from(u32::MAX))
    {
        return Err(doc.err("resolution", "expected 2 positive integers [width, height]"));
    }
    let size = ImageSize::new(res[0] as u32, res[1] as u32).map_err(|e| doc.err("resolution", e))?;
    Ok(CameraModel::new(size, intrinsics, distortion))
}

/// Check that `t` (metres) is a rigid transform: last row `[0, 0, 0, 1]`, a rotation block.
pub(crate) fn check_rigid(doc: &YamlDoc, key: &str, t: &Matrix4<f64>) -> Result<(), FormatError> {
    let last = t.row(3);
    if last[0] != 0.0 || last[1] != 0.0 || last[2] != 0.0 || last[3] != 1.0 {
        return Err(doc.err(key, "expected a rigid transform whose last row is [0, 0, 0, 1]"));
    }
    let r: Matrix3<f64> = t.fixed_view::<3, 3>(0, 0).into_owned();
    let off = (r.transpose() * r - Matrix3::identity()).abs().max();
    if off > ROTATION_TOLERANCE || r.determinant() < 0.0 {
        return Err(doc.err(
            key,
            format!(
                "its 3x3 block is not a rotation (|R^T R - I| = {off:.2e}, det = {:.6})",
                r.determinant()
            ),
        ));
    }
    Ok(())
}

/// Read a `sensor.yaml` pair, in either order when the folder names or comments say which
/// camera is `cam0` (the left one).
pub fn read_pair(a: &Path, b: &Path) -> Result<Calibration, FormatError> {
    let (sa, sb) = (read_sensor(a)?, read_sensor(b)?);
    let (left, right) = match (sa.index, sb.index) {
        (Some(x), Some(y)) if x > y => (sb, sa),
        (Some(x), Some(y)) if x == y => {
            return Err(FormatError::invalid(
                b,
                format!("is camera {y} like {}: expected cam0 and cam1", a.display()),
            ))
        }
        _ => (sa, sb),
    };
    // X_right = inv(T_BS_right) * T_BS_left * X_left.
    let r_l = left.t_body_sensor.fixed_view::<3, 3>(0, 0).into_owned();
    let t_l: Vector3<f64> = left.t_body_sensor.fixed_view::<3, 1>(0, 3).into_owned();
    let r_r = right.t_body_sensor.fixed_view::<3, 3>(0, 0).into_owned();
    let t_r: Vector3<f64> = right.t_body_sensor.fixed_view::<3, 1>(0, 3).into_owned();
    let r_right_left = r_r.transpose() * r_l;
    let t_right_left_mm = r_r.transpose() * (t_l - t_r) * MM_PER_M;
    Ok(Calibration {
        rig: StereoRig {
            left: left.camera,
            right: right.camera,
            r_right_left,
            t_right_left_mm,
        },
        rectification: None,
    })
}
