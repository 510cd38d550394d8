use nalgebra::{Matrix3, Matrix3x4, Matrix4, Point2, Point3, Vector3, Vector4};
use serde::{Deserialize, Serialize};

use crate::{ImageSize, Intrinsics, PixelRect};

/// The result of OpenCV's `stereoRectify`, with its names spelled out.
///
/// - `r_rect_left` (OpenCV `R1`) rotates points of the unrectified left camera frame into
///   the rectified left frame; `r_rect_right` (`R2`) the same for the right camera.
/// - `p_left` (`P1`) and `p_right` (`P2`) project points of the rectified left frame (mm)
///   into rectified left and right pixels. For a horizontal rig
///   `p_right[(0, 3)] = f * Tx` with `Tx = -baseline_mm`.
/// - `q` (`Q`) maps `[u, v, d, 1]` (rectified left pixel and disparity `d = u_l - u_r`) to
///   homogeneous 3D in the rectified left frame, mm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rectification {
    /// Size of the rectified images.
    pub size: ImageSize,
    pub r_rect_left: Matrix3<f64>,
    pub r_rect_right: Matrix3<f64>,
    pub p_left: Matrix3x4<f64>,
    pub p_right: Matrix3x4<f64>,
    pub q: Matrix4<f64>,
    /// Region of the rectified left image where every pixel is valid (`validPixROI1`).
    pub valid_left: PixelRect,
    /// Same for the right image (`validPixROI2`).
    pub valid_right: PixelRect,
}

impl Rectification {
    /// The rectification of a pair that is already rectified (no distortion, `R = I`):
    /// `R1 = R2 = I`, `P1 = [K_left | 0]`, `P2 = [K_right | K_right * t_right_left_mm]`, `Q`
    /// from those ([`Rectification::q_from_projections`]), the whole image valid.
    pub fn of_rectified_pair(
        size: ImageSize,
        k_left: &Intrinsics,
        k_right: &Intrinsics,
        t_right_left_mm: &Vector3<f64>,
    ) -> Self {
        let projection = |k: &Intrinsics, t: &Vector3<f64>| {
            let mut p = Matrix3x4::zeros();
            p.fixed_view_mut::<3, 3>(0, 0).copy_from(&k.matrix());
            p.set_column(3, &(k.matrix() * t));
            p
        };
        let p_left = projection(k_left, &Vector3::zeros());
        let p_right = projection(k_right, t_right_left_mm);
        let full = PixelRect::new(0, 0, size.width as i32, size.height as i32);
        Rectification {
            size,
            r_rect_left: Matrix3::identity(),
            r_rect_right: Matrix3::identity(),
            q: Self::q_from_projections(&p_left, &p_right),
            p_left,
            p_right,
            valid_left: full,
            valid_right: full,
        }
    }

    /// `Q` exactly as OpenCV's `stereoRectify` builds it from `P1`, `P2` (horizontal pair,
    /// or vertical when `|P2[1,3]| > |P2[0,3]|`):
    /// `[1 0 0 -cx1; 0 1 0 -cy1; 0 0 0 f; 0 0 -1/Tx (cx1 - cx2)/Tx]` with
    /// `Tx = P2[0,3] / P2[0,0]` (mm, negative for a right camera to the right), so that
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
        #[rustfmt::skip]
        let q = Matrix4::new(
            1.0, 0.0, 0.0, -cx1,
            0.0, 1.0, 0.0, -cy1,
            0.0, 0.0, 0.0, f,
            0.0, 0.0, -1.0 / t, offset / t + 0.0, // + 0.0: no -0.0 in files
        );
        q
    }

    /// Focal length of the rectified cameras, px.
    pub fn focal_px(&self) -> f64 {
        self.p_left[(0, 0)]
    }

    /// Baseline of the rectified pair, mm (positive).
    pub fn baseline_mm(&self) -> f64 {
        let f = self.p_right[(0, 0)];
        let tx = self.p_right[(0, 3)] / f;
        let ty = self.p_right[(1, 3)] / f;
        (tx * tx + ty * ty).sqrt()
    }

    /// True when the rectified pair is vertical (cameras above each other) rather than
    /// horizontal.
    pub fn is_vertical(&self) -> bool {
        self.p_right[(1, 3)].abs() > self.p_right[(0, 3)].abs()
    }

    /// Disparity offset `cx_right - cx_left` of the rectified pair, px (0 unless
    /// `stereoRectify` was run without `CALIB_ZERO_DISPARITY`).
    pub fn doffs_px(&self) -> f64 {
        self.p_right[(0, 2)] - self.p_left[(0, 2)]
    }

    /// 3D point (rectified left frame, mm) of a rectified left pixel with disparity `d`,
    /// through `Q` exactly as OpenCV's `reprojectImageTo3D`. `None` when `W` is zero.
    pub fn reproject(&self, pixel: Point2<f64>, disparity_px: f64) -> Option<Point3<f64>> {
        reproject_with_q(&self.q, pixel, disparity_px)
    }
}

/// `Q * [u, v, d, 1]`, dehomogenised; `None` when the homogeneous coordinate is zero.
pub fn reproject_with_q(q: &Matrix4<f64>, pixel: Point2<f64>, disparity_px: f64) -> Option<Point3<f64>> {
    let h = q * Vector4::new(pixel.x, pixel.y, disparity_px, 1.0);
    if h.w == 0.0 || !h.w.is_finite() {
        return None;
    }
    Some(Point3::new(h.x / h.w, h.y / h.w, h.z / h.w))
}

/// Depth from disparity in a rectified pair: `Z = f * B / (d + doffs)`; `None` for a
/// non-positive or non-finite denominator (no valid depth).
pub fn depth_mm_from_disparity(
    focal_px: f64,
    baseline_mm: f64,
    disparity_px: f64,
    doffs_px: f64,
) -> Option<f64> {
    let d = disparity_px + doffs_px;
    (d > 0.0 && d.is_finite()).then(|| focal_px * baseline_mm / d)
}

/// Disparity of a point at depth `z_mm`: `d = f * B / Z - doffs`.
pub fn disparity_from_depth_mm(focal_px: f64, baseline_mm: f64, z_mm: f64, doffs_px: f64) -> Option<f64> {
    (z_mm > 0.0 && z_mm.is_finite()).then(|| focal_px * baseline_mm / z_mm - doffs_px)
}
