//! Poses and the pinhole model of the rectified left camera.
//!
//! A pose is an [`Isometry3`]; the name says which way it maps: `t_world_cam` maps points of
//! the camera frame into the world frame (camera-to-world, what the trajectory files hold),
//! `t_cam_world` the other way (what `solvePnP` returns as `rvec`, `tvec`). Millimetres.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3};

/// The rectified stereo pair seen by the tracker: left camera intrinsics and the baseline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoCamera {
    pub fx_px: f64,
    pub fy_px: f64,
    pub cx_px: f64,
    pub cy_px: f64,
    pub baseline_mm: f64,
    /// `cx_right - cx_left` of the rectified pair, px: a point at depth `Z` has disparity
    /// `d = f B / Z - doffs_px`, so `Z = f B / (d + doffs_px)` (docs/conventions.md; 0 after
    /// `stereoRectify` with `CALIB_ZERO_DISPARITY`).
    pub doffs_px: f64,
    pub width: u32,
    pub height: u32,
}

impl StereoCamera {
    /// Project a camera-frame point (mm) to left pixels; `None` behind the camera.
    pub fn project(&self, p_cam_mm: &Point3<f64>) -> Option<Vector2<f64>> {
        if p_cam_mm.z <= 1e-6 {
            return None;
        }
        Some(Vector2::new(
            self.fx_px * p_cam_mm.x / p_cam_mm.z + self.cx_px,
            self.fy_px * p_cam_mm.y / p_cam_mm.z + self.cy_px,
        ))
    }

    /// Back-project a left pixel with a measured disparity (px) into the camera frame (mm):
    /// depth `f B / (d + doffs)`.
    pub fn triangulate(&self, u_px: f64, v_px: f64, disparity_px: f64) -> Option<Point3<f64>> {
        let disparity_px = disparity_px + self.doffs_px;
        if disparity_px.is_nan() || disparity_px <= 0.0 {
            return None;
        }
        let z = self.fx_px * self.baseline_mm / disparity_px;
        Some(Point3::new(
            (u_px - self.cx_px) * z / self.fx_px,
            (v_px - self.cy_px) * z / self.fy_px,
            z,
        ))
    }

    /// The right-image column of a camera-frame point (mm), px: `f (x - B) / z + cx_right`.
    pub fn project_right_u(&self, p_cam_mm: &Point3<f64>) -> Option<f64> {
        (p_cam_mm.z > 1e-6)
            .then(|| self.fx_px * (p_cam_mm.x - self.baseline_mm) / p_cam_mm.z + self.cx_px + self.doffs_px)
    }

    /// True when the pixel lies inside the image (with a margin in px).
    pub fn inside(&self, uv: &Vector2<f64>, margin_px: f64) -> bool {
        uv.x >= margin_px
            && uv.y >= margin_px
            && uv.x <= f64::from(self.width) - 1.0 - margin_px
            && uv.y <= f64::from(self.height) - 1.0 - margin_px
    }

    /// The camera matrix `K`.
    pub fn k(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.fx_px, 0.0, self.cx_px, 0.0, self.fy_px, self.cy_px, 0.0, 0.0, 1.0,
        )
    }
}

/// Build a pose from OpenCV's Rodrigues vector and translation (`rvec`, `tvec`).
pub fn pose_from_rvec(rvec: &Vector3<f64>, tvec: &Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(*tvec), UnitQuaternion::from_scaled_axis(*rvec))
}

/// OpenCV's Rodrigues vector and translation of a pose.
pub fn rvec_of(pose: &Isometry3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    (pose.rotation.scaled_axis(), pose.translation.vector)
}

/// Rotation angle of a pose, degrees.
pub fn angle_deg(pose: &Isometry3<f64>) -> f64 {
    pose.rotation.angle().to_degrees()
}

/// A pose from a row-major rotation and a translation.
pub fn pose_from_rt(r: &Matrix3<f64>, t: &Vector3<f64>) -> Isometry3<f64> {
    // Nearest rotation, with bounded iterations (file values carry few digits).
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_eps(
        r,
        1e-12,
        100,
        Rotation3::identity(),
    ));
    Isometry3::from_parts(Translation3::from(*t), rot)
}

/// The small-motion exponential on SE(3) used by the refinement: `omega` (rad) and `rho` (mm)
/// applied on the left, `exp(delta) * pose`.
pub fn left_update(pose: &Isometry3<f64>, omega: &Vector3<f64>, rho: &Vector3<f64>) -> Isometry3<f64> {
    let d = Isometry3::from_parts(Translation3::from(*rho), UnitQuaternion::from_scaled_axis(*omega));
    d * pose
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A point projected into both rectified images (the right one with its own principal
    /// point) gives a disparity that triangulates back to the point.
    #[test]
    fn triangulation_inverts_projection_with_a_disparity_offset() {
        for doffs_px in [0.0, 1.25, -3.0] {
            let cam = StereoCamera {
                fx_px: 718.856,
                fy_px: 718.856,
                cx_px: 607.19,
                cy_px: 185.22,
                baseline_mm: 537.2,
                doffs_px,
                width: 1241,
                height: 376,
            };
            for p in [
                Point3::new(-2000.0, 300.0, 8000.0),
                Point3::new(5000.0, -700.0, 60000.0),
            ] {
                let uv = cam.project(&p).expect("in front");
                let u_right = cam.project_right_u(&p).expect("in front");
                let back = cam.triangulate(uv.x, uv.y, uv.x - u_right).expect("positive");
                assert!((back - p).norm() < 1e-6 * p.z, "doffs {doffs_px}: {back} vs {p}");
            }
        }
    }
}
