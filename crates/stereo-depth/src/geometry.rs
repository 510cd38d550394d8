//! From disparity to depth and 3D: `Z = f * B / (d + doffs)` and `Q * [u, v, d, 1]`.

use camera_model::nalgebra::{Matrix3x4, Matrix4, Point2};
use camera_model::{depth_mm_from_disparity, reproject_with_q, Calibration, Rectification};
use stereo_cv::io::FloatImage;

/// What turns disparity into depth for a rectified pair.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthGeometry {
    /// Focal length of the rectified cameras, px.
    pub focal_px: f64,
    /// Baseline, mm (positive).
    pub baseline_mm: f64,
    /// `cx_right - cx_left`, px (0 for OpenCV's `CALIB_ZERO_DISPARITY`).
    pub doffs_px: f64,
    /// OpenCV's `Q`: `[u, v, d, 1]` (rectified left pixel, disparity) to homogeneous 3D in
    /// the rectified left camera frame, mm.
    pub q: Matrix4<f64>,
}

impl DepthGeometry {
    /// From a rectification (`P1`, `P2`, `Q`).
    pub fn from_rectification(rect: &Rectification) -> Self {
        Self {
            focal_px: rect.focal_px(),
            baseline_mm: rect.baseline_mm(),
            doffs_px: rect.doffs_px(),
            q: rect.q,
        }
    }

    /// From a focal length, baseline and principal point of an already rectified pair
    /// (`doffs` = `cx_right - cx_left`).
    pub fn from_pinhole(focal_px: f64, baseline_mm: f64, cx_px: f64, cy_px: f64, doffs_px: f64) -> Self {
        // OpenCV's Q of P1 = [f 0 cx 0; ...], P2 = [f 0 cx+doffs -f*B; ...]:
        // W = (d + doffs) / B, Z = f / W.
        let k = |cx: f64| {
            Matrix3x4::new(
                focal_px, 0.0, cx, 0.0, 0.0, focal_px, cy_px, 0.0, 0.0, 0.0, 1.0, 0.0,
            )
        };
        let p_left = k(cx_px);
        let mut p_right = k(cx_px + doffs_px);
        p_right[(0, 3)] = -focal_px * baseline_mm;
        let q = Rectification::q_from_projections(&p_left, &p_right);
        Self {
            focal_px,
            baseline_mm,
            doffs_px,
            q,
        }
    }

    /// For a calibration of a pair that is already rectified: its rectification when it
    /// has one, else the left camera's focal length and principal point and the rig's
    /// baseline.
    pub fn from_rectified_calibration(calib: &Calibration) -> Self {
        if let Some(rect) = &calib.rectification {
            return Self::from_rectification(rect);
        }
        let l = &calib.rig.left.intrinsics;
        let r = &calib.rig.right.intrinsics;
        Self::from_pinhole(l.fx, calib.rig.baseline_mm(), l.cx, l.cy, r.cx - l.cx)
    }

    /// Depth in mm of one disparity (`None` when invalid or not in front of the rig).
    pub fn depth_mm(&self, disparity_px: f32) -> Option<f64> {
        depth_mm_from_disparity(
            self.focal_px,
            self.baseline_mm,
            f64::from(disparity_px),
            self.doffs_px,
        )
    }

    /// Depth map in mm, `+inf` where the disparity is invalid or gives no depth.
    pub fn depth_map(&self, disparity: &FloatImage) -> FloatImage {
        FloatImage {
            width: disparity.width,
            height: disparity.height,
            data: disparity
                .data
                .iter()
                .map(|&d| self.depth_mm(d).map_or(f32::INFINITY, |z| z as f32))
                .collect(),
        }
    }

    /// 3D points (mm, rectified left frame) of every valid pixel in front of the rig, with
    /// the pixel they come from.
    pub fn points(&self, disparity: &FloatImage) -> Vec<([f32; 3], (usize, usize))> {
        let mut out = Vec::new();
        for v in 0..disparity.height {
            for u in 0..disparity.width {
                let d = disparity.get(u, v);
                if !d.is_finite() || self.depth_mm(d).is_none() {
                    continue;
                }
                if let Some(p) = reproject_with_q(&self.q, Point2::new(u as f64, v as f64), f64::from(d)) {
                    if p.coords.iter().all(|c| c.is_finite()) && p.z > 0.0 {
                        out.push(([p.x as f32, p.y as f32, p.z as f32], (u, v)));
                    }
                }
            }
        }
        out
    }
}
