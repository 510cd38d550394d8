//! Building blocks for formats that describe an already rectified pair (KITTI, Middlebury,
//! ROS): OpenCV's `Q` from the two projection matrices, a whole calibration of a rectified
//! pair, and the check that a calibration to export has a rectification.

use camera_model::{
    Calibration, CameraModel, Distortion, ImageSize, Intrinsics, PixelRect, Rectification, StereoRig,
};
use nalgebra::{Matrix3, Vector3};

use super::FormatError;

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
    let rectification = Rectification::of_rectified_pair(left.0, &left.1, &right.1, &t_right_left_mm);
    Calibration {
        rig,
        rectification: Some(rectification),
    }
}

/// The calibration's rectification, which formats that store one need to write: this crate
/// does not compute one (that is OpenCV's `stereoRectify`, in `stereo-cv`).
pub fn required_rectification<'c>(
    calib: &'c Calibration,
    format: &'static str,
) -> Result<&'c Rectification, FormatError> {
    calib
        .rectification
        .as_ref()
        .ok_or(FormatError::NoRectification { format })
}
