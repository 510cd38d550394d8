use nalgebra::{Matrix3, Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::CameraModel;

/// Two calibrated cameras and the rigid transform between them.
///
/// `r_right_left` and `t_right_left_mm` map a point given in the **left** camera frame into
/// the **right** camera frame: `X_right = r_right_left * X_left + t_right_left_mm`. These are
/// exactly OpenCV's `stereoCalibrate` outputs `R` and `T` (with `T` in millimetres). For a
/// usual horizontal rig with the right camera to the right of the left one,
/// `t_right_left_mm.x` is negative (about `-baseline_mm`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StereoRig {
    pub left: CameraModel,
    pub right: CameraModel,
    /// Rotation taking left-frame vectors into the right frame (OpenCV's `R`).
    pub r_right_left: Matrix3<f64>,
    /// Position of the left camera's origin in the right frame, mm (OpenCV's `T`).
    pub t_right_left_mm: Vector3<f64>,
}

impl StereoRig {
    /// Distance between the two optical centres, in millimetres.
    pub fn baseline_mm(&self) -> f64 {
        self.t_right_left_mm.norm()
    }

    /// Map a point from the left camera frame into the right camera frame.
    pub fn left_to_right(&self, p_left_mm: &Point3<f64>) -> Point3<f64> {
        Point3::from(self.r_right_left * p_left_mm.coords + self.t_right_left_mm)
    }

    /// Map a point from the right camera frame into the left camera frame.
    pub fn right_to_left(&self, p_right_mm: &Point3<f64>) -> Point3<f64> {
        Point3::from(self.r_right_left.transpose() * (p_right_mm.coords - self.t_right_left_mm))
    }

    /// Angle of the rotation between the cameras, in degrees.
    pub fn rotation_angle_deg(&self) -> f64 {
        let c = ((self.r_right_left.trace() - 1.0) / 2.0).clamp(-1.0, 1.0);
        c.acos().to_degrees()
    }
}
