//! Building blocks for formats that describe an already rectified pair (KITTI, Middlebury,
//! ROS): OpenCV's `Q` from the two projection matrices, a whole calibration of a rectified
//! pair, and the rectification an export needs when a calibration has none.

use camera_model::{
    Calibration, CameraModel, Distortion, ImageSize, Intrinsics, PixelRect, Rectification, StereoRig,
};
use nalgebra::{Matrix3, Matrix3x4, Matrix4, Vector3};

use super::FormatError;

/// `Q` exactly as OpenCV's `stereoRectify` builds it from `P1`, `P2` (horizontal pair, or
/// vertical when `|P2[1,3]| > |P2[0,3]|`):
/// `[1 0 0 -cx1; 0 1 0 -cy1; 0 0 0 f; 0 0 -1/Tx (cx1 - cx2)/Tx]` with `Tx = P2[0,3] / P2[0,0]`
/// (mm, negative for a right camera to the right), so that
/// `Z = f * B / (d + cx2 - cx1)`.
pub fn q_from_projections(p_left: &Matrix3x4<f64>, p_right: &Matrix3x4<f64>) -> Matrix4<f64> {
    let f = p_left[(0, 0)];
    let (cx1, cy1) = (p_left[(0, 2)], p_left[(1, 2)]);
    let vertical = p_right[(1, 3)].abs() > p_right[(0, 3)].abs();
    let (t, offset) = if vertical {
        (p_right[(1, 3)] / p_right[(1, 1)], cy1 - p_right[(1, 2)])
    } else {
        (p_right[(0, 3)] / p_right[(0, 0)], cx1 - p_right[(0, 2)])
    };
    Matrix4::new(
        1.0,
        0.0,
        0.0,
        -cx1, //
        0.0,
        1.0,
        0.0,
        -cy1, //
        0.0,
        0.0,
        0.0,
        f, //
        0.0,
        0.0,
        -1.0 / t,
        offset / t,
    )
}

/// The whole image as a valid region (files of rectified pairs carry no valid region).
pub fn full_rect(size: ImageSize) -> PixelRect {
    PixelRect::new(0, 0, size.width as i32, size.height as i32)
}

/// A rectified pair: zero distortion, `R = I`, the right camera at `t_rect_mm` seen from the
/// left (`X_right = X_left + t_right_left_mm`), `R1 = R2 = I`, `P1 = [K_left | 0]`,
/// `P2 = [K_right | K_right * t]` and `Q` as OpenCV builds it.
pub fn rectified_pair(
    left: (ImageSize, Intrinsics),
    right: (ImageSize, Intrinsics),
    t_right_left_mm: Vector3<f64>,
) -> Calibration {
    let cam = |(size, k): (ImageSize, Intrinsics)| CameraModel::new(size, k, Distortion::none());
    let rig = StereoRig {
        left: cam(left),
        right: cam(right),
        r_right_left: Matrix3::identity(),
        t_right_left_mm,
    };
    let projection = |k: &Intrinsics, t: &Vector3<f64>| {
        let mut p = Matrix3x4::zeros();
        p.fixed_view_mut::<3, 3>(0, 0).copy_from(&k.matrix());
        p.set_column(3, &(k.matrix() * t));
        p
    };
    let p_left = projection(&left.1, &Vector3::zeros());
    let p_right = projection(&right.1, &t_right_left_mm);
    let rectification = Rectification {
        size: left.0,
        r_rect_left: Matrix3::identity(),
        r_rect_right: Matrix3::identity(),
        q: q_from_projections(&p_left, &p_right),
        p_left,
        p_right,
        valid_left: full_rect(left.0),
        valid_right: full_rect(right.0),
    };
    Calibration {
        rig,
        rectification: Some(rectification),
    }
}

/// The calibration's rectification, or OpenCV's `stereoRectify(rig, alpha = 0)` when it has
/// none (the CLI says so on stderr).
pub fn rectification_or_compute(
    calib: &Calibration,
    format: &'static str,
) -> Result<Rectification, FormatError> {
    match &calib.rectification {
        Some(r) => Ok(r.clone()),
        None => stereo_cv::rectify::stereo_rectify(&calib.rig, 0.0)
            .map_err(|source| FormatError::Rectify { format, source }),
    }
}
