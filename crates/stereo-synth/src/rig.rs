//! The camera rigs the scenes are seen through: ideal rectified pinhole pairs (with their
//! exact rectification) and realistic unrectified pairs (distortion, small rotation).

use camera_model::{Calibration, CameraModel, Distortion, ImageSize, Intrinsics, Rectification, StereoRig};
use nalgebra::{Matrix3, Vector3};
use rand::Rng;

use crate::geom::rotation;
use crate::render::View;
use crate::SynthError;

/// A rectified, distortion-free horizontal pair: both cameras `fx = fy = focal_px`,
/// principal point at the image centre, the right camera `baseline_mm` to the right.
pub fn rectified_rig(size: ImageSize, focal_px: f64, baseline_mm: f64) -> Result<StereoRig, SynthError> {
    let k = Intrinsics::new(
        focal_px,
        focal_px,
        (f64::from(size.width) - 1.0) / 2.0,
        (f64::from(size.height) - 1.0) / 2.0,
    )?;
    let cam = CameraModel::new(size, k, Distortion::none());
    Ok(StereoRig {
        left: cam.clone(),
        right: cam,
        r_right_left: Matrix3::identity(),
        t_right_left_mm: Vector3::new(-baseline_mm, 0.0, 0.0),
    })
}

/// The exact rectification of a [`rectified_rig`] (identity rotations), in OpenCV's form:
/// `P1 = [K | 0]`, `P2 = [K | (-f B, 0, 0)]`, `Q` with `Z = f B / d`.
pub fn identity_rectification(rig: &StereoRig) -> Rectification {
    Rectification::of_rectified_pair(
        rig.left.size,
        &rig.left.intrinsics,
        &rig.right.intrinsics,
        &rig.t_right_left_mm,
    )
}

/// A rectified rig with its rectification, as a native calibration.
pub fn rectified_calibration(rig: &StereoRig) -> Calibration {
    Calibration {
        rig: rig.clone(),
        rectification: Some(identity_rectification(rig)),
    }
}

/// The rectified calibration of `rig` with the right camera's principal point (and its
/// projection's) moved by `px`: a calibration that claims a disparity offset (`doffs`) the
/// images do not have, for testing what a wrong calibration does.
pub fn rectified_calibration_right_cx_moved(rig: &StereoRig, px: f64) -> Calibration {
    let mut cal = rectified_calibration(rig);
    cal.rig.right.intrinsics.cx += px;
    if let Some(r) = cal.rectification.as_mut() {
        r.p_right[(0, 2)] += px;
    }
    cal
}

/// A realistic raw pair drawn from `rng`: barrel distortion (k1 in -0.3..-0.1), slightly
/// different intrinsics, a relative rotation of 1..2 degrees and a small vertical and depth
/// offset of the right camera.
pub fn unrectified_rig<R: Rng>(
    size: ImageSize,
    focal_px: f64,
    baseline_mm: f64,
    rng: &mut R,
) -> Result<StereoRig, SynthError> {
    let (cx0, cy0) = (
        (f64::from(size.width) - 1.0) / 2.0,
        (f64::from(size.height) - 1.0) / 2.0,
    );
    let camera = |rng: &mut R| -> Result<CameraModel, SynthError> {
        let fx = focal_px * rng.gen_range(0.98..1.02);
        let fy = fx * rng.gen_range(0.995..1.005);
        let k = Intrinsics::new(
            fx,
            fy,
            cx0 + rng.gen_range(-8.0..8.0),
            cy0 + rng.gen_range(-6.0..6.0),
        )?;
        let d = Distortion::new(vec![
            rng.gen_range(-0.3..-0.1),
            rng.gen_range(0.0..0.08),
            rng.gen_range(-0.001..0.001),
            rng.gen_range(-0.001..0.001),
            0.0,
        ])?;
        Ok(CameraModel::new(size, k, d))
    };
    let left = camera(rng)?;
    let right = camera(rng)?;
    let axis = Vector3::new(
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.0..1.0),
    );
    let angle = rng.gen_range(1.0f64..2.0).to_radians();
    let r_right_left = rotation(&axis, angle);
    // The right centre in the left frame is c; T = -R c.
    let c_left = Vector3::new(baseline_mm, rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0));
    Ok(StereoRig {
        left,
        right,
        r_right_left,
        t_right_left_mm: -(r_right_left * c_left),
    })
}

/// The two views of a rig whose left camera frame is the world frame.
pub fn rig_views(rig: &StereoRig) -> (View, View) {
    let left = View {
        model: rig.left.clone(),
        r_world_cam: Matrix3::identity(),
        centre_world_mm: Vector3::zeros(),
    };
    let r_left_right = rig.r_right_left.transpose();
    let right = View {
        model: rig.right.clone(),
        r_world_cam: r_left_right,
        centre_world_mm: -(r_left_right * rig.t_right_left_mm),
    };
    (left, right)
}

/// Check an image size given by the user.
pub fn check_size(width: u32, height: u32) -> Result<ImageSize, SynthError> {
    if !(16..=8192).contains(&width) || !(16..=8192).contains(&height) {
        return Err(SynthError::param(
            "size",
            format!("width and height must be in 16..=8192 px, got {width}x{height}"),
        ));
    }
    Ok(ImageSize::new(width, height)?)
}
