//! Pinhole intrinsics, OpenCV's radial-tangential (+ thin-prism, tilt) distortion, and the
//! camera model that combines them.

use nalgebra::{Matrix2, Matrix3, Point2, Point3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::{ImageSize, ModelError};

/// Pinhole intrinsics in pixels: `u = fx * x/z + cx`, `v = fy * y/z + cy` (no skew, as
/// OpenCV's calibration produces).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    pub fn new(fx: f64, fy: f64, cx: f64, cy: f64) -> Result<Self, ModelError> {
        if !(fx.is_finite() && fy.is_finite() && fx > 0.0 && fy > 0.0) {
            return Err(ModelError::Intrinsics {
                what: format!("focal lengths must be finite and positive, got fx={fx}, fy={fy}"),
            });
        }
        if !(cx.is_finite() && cy.is_finite()) {
            return Err(ModelError::Intrinsics {
                what: format!("principal point must be finite, got cx={cx}, cy={cy}"),
            });
        }
        Ok(Self { fx, fy, cx, cy })
    }

    /// From a 3x3 camera matrix `K = [fx 0 cx; 0 fy cy; 0 0 1]` (skew must be zero).
    pub fn from_matrix(k: &Matrix3<f64>) -> Result<Self, ModelError> {
        if k[(0, 1)].abs() > 1e-9 * k[(0, 0)].abs()
            || k[(1, 0)] != 0.0
            || k[(2, 0)] != 0.0
            || k[(2, 1)] != 0.0
            || (k[(2, 2)] - 1.0).abs() > 1e-12
        {
            return Err(ModelError::Intrinsics {
                what: format!(
                    "camera matrix must be [fx 0 cx; 0 fy cy; 0 0 1], got {}",
                    rows_text(k)
                ),
            });
        }
        Self::new(k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)])
    }

    /// The camera matrix `K`.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// Normalised image coordinates (`x/z`, `y/z`) to pixels.
    pub fn to_pixel(&self, normalized: Vector2<f64>) -> Point2<f64> {
        Point2::new(self.fx * normalized.x + self.cx, self.fy * normalized.y + self.cy)
    }

    /// Pixels to normalised image coordinates.
    pub fn to_normalized(&self, pixel: Point2<f64>) -> Vector2<f64> {
        Vector2::new((pixel.x - self.cx) / self.fx, (pixel.y - self.cy) / self.fy)
    }
}

/// A 3x3 matrix as its rows, the order files and OpenCV write it in: `[a b c; d e f; g h i]`
/// (nalgebra's `Debug` lists the columns, which reads as the transpose).
fn rows_text(k: &Matrix3<f64>) -> String {
    let rows: Vec<String> = k
        .row_iter()
        .map(|r| r.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(" "))
        .collect();
    format!("[{}]", rows.join("; "))
}

/// OpenCV's distortion coefficients, in OpenCV's order:
/// `k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [tau_x tau_y]]]]`.
///
/// 0 (none), 4, 5, 8 (rational), 12 (thin prism) or 14 (tilted sensor) coefficients.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(try_from = "Vec<f64>", into = "Vec<f64>")]
pub struct Distortion {
    coeffs: Vec<f64>,
}

impl TryFrom<Vec<f64>> for Distortion {
    type Error = ModelError;
    fn try_from(coeffs: Vec<f64>) -> Result<Self, ModelError> {
        Distortion::new(coeffs)
    }
}

impl From<Distortion> for Vec<f64> {
    fn from(d: Distortion) -> Self {
        d.coeffs
    }
}

impl Distortion {
    /// Coefficients as OpenCV orders them; the count must be one of OpenCV's models.
    pub fn new(coeffs: Vec<f64>) -> Result<Self, ModelError> {
        if ![0, 4, 5, 8, 12, 14].contains(&coeffs.len()) {
            return Err(ModelError::DistortionCount { count: coeffs.len() });
        }
        Ok(Self { coeffs })
    }

    /// No distortion.
    pub fn none() -> Self {
        Self { coeffs: Vec::new() }
    }

    /// The coefficients as given (their count is the model).
    pub fn coeffs(&self) -> &[f64] {
        &self.coeffs
    }

    /// All 14 coefficients, zero-padded.
    pub fn padded(&self) -> [f64; 14] {
        let mut k = [0.0; 14];
        k[..self.coeffs.len()].copy_from_slice(&self.coeffs);
        k
    }

    /// True when every coefficient is zero.
    pub fn is_zero(&self) -> bool {
        self.coeffs.iter().all(|&c| c == 0.0)
    }

    /// Distort an ideal normalised point (`x/z`, `y/z`) into the normalised coordinates
    /// the lens produces, exactly as OpenCV's `projectPoints` does (tilt included).
    pub fn distort(&self, p: Vector2<f64>) -> Vector2<f64> {
        let k = self.padded();
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let r4 = r2 * r2;
        let r6 = r4 * r2;
        let radial = (1.0 + k[0] * r2 + k[1] * r4 + k[4] * r6) / (1.0 + k[5] * r2 + k[6] * r4 + k[7] * r6);
        let xd = x * radial + 2.0 * k[2] * x * y + k[3] * (r2 + 2.0 * x * x) + k[8] * r2 + k[9] * r4;
        let yd = y * radial + k[2] * (r2 + 2.0 * y * y) + 2.0 * k[3] * x * y + k[10] * r2 + k[11] * r4;
        if k[12] == 0.0 && k[13] == 0.0 {
            return Vector2::new(xd, yd);
        }
        let t = tilt_matrix(k[12], k[13]);
        let v = t * Vector3::new(xd, yd, 1.0);
        Vector2::new(v.x / v.z, v.y / v.z)
    }

    /// Invert [`Distortion::distort`] by Newton's method, to `tolerance` in normalised units.
    /// Returns `None` when it does not converge (far outside the lens's valid range).
    pub fn undistort(&self, distorted: Vector2<f64>, tolerance: f64) -> Option<Vector2<f64>> {
        if self.is_zero() {
            return Some(distorted);
        }
        // Start from OpenCV's fixed-point guess, then Newton with a numerical Jacobian
        // (the Jacobian only steers; the accuracy comes from the exact residual).
        let mut p = distorted;
        for _ in 0..5 {
            let d = self.distort(p);
            p += distorted - d;
            if !p.x.is_finite() || !p.y.is_finite() {
                p = distorted;
                break;
            }
        }
        const H: f64 = 1e-7;
        for _ in 0..100 {
            let r = distorted - self.distort(p);
            if r.norm() <= tolerance {
                return Some(p);
            }
            let dx =
                (self.distort(p + Vector2::new(H, 0.0)) - self.distort(p - Vector2::new(H, 0.0))) / (2.0 * H);
            let dy =
                (self.distort(p + Vector2::new(0.0, H)) - self.distort(p - Vector2::new(0.0, H))) / (2.0 * H);
            let j = Matrix2::from_columns(&[dx, dy]);
            let step = j.try_inverse()? * r;
            p += step;
            if !p.x.is_finite() || !p.y.is_finite() {
                return None;
            }
        }
        let r = distorted - self.distort(p);
        (r.norm() <= tolerance * 10.0).then_some(p)
    }
}

/// OpenCV's `computeTiltProjectionMatrix(tauX, tauY)`.
fn tilt_matrix(tau_x: f64, tau_y: f64) -> Matrix3<f64> {
    let (sx, cx) = tau_x.sin_cos();
    let (sy, cy) = tau_y.sin_cos();
    let rot_x = Matrix3::new(1.0, 0.0, 0.0, 0.0, cx, sx, 0.0, -sx, cx);
    let rot_y = Matrix3::new(cy, 0.0, -sy, 0.0, 1.0, 0.0, sy, 0.0, cy);
    let rot_xy = rot_y * rot_x;
    let proj_z = Matrix3::new(
        rot_xy[(2, 2)],
        0.0,
        -rot_xy[(0, 2)],
        0.0,
        rot_xy[(2, 2)],
        -rot_xy[(1, 2)],
        0.0,
        0.0,
        1.0,
    );
    proj_z * rot_xy
}

/// One camera: image size, intrinsics and lens distortion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraModel {
    pub size: ImageSize,
    pub intrinsics: Intrinsics,
    pub distortion: Distortion,
}

impl CameraModel {
    pub fn new(size: ImageSize, intrinsics: Intrinsics, distortion: Distortion) -> Self {
        Self {
            size,
            intrinsics,
            distortion,
        }
    }

    /// Project a point in this camera's frame (mm) to a distorted pixel, as OpenCV's
    /// `projectPoints` with zero rvec/tvec does.
    pub fn project(&self, p_cam_mm: &Point3<f64>) -> Result<Point2<f64>, ModelError> {
        if p_cam_mm.z <= 0.0 {
            return Err(ModelError::BehindCamera { z_mm: p_cam_mm.z });
        }
        let n = Vector2::new(p_cam_mm.x / p_cam_mm.z, p_cam_mm.y / p_cam_mm.z);
        Ok(self.intrinsics.to_pixel(self.distortion.distort(n)))
    }

    /// Distort an ideal pixel (the pinhole projection) into the pixel the lens produces.
    pub fn distort_pixel(&self, ideal: Point2<f64>) -> Point2<f64> {
        let n = self.intrinsics.to_normalized(ideal);
        self.intrinsics.to_pixel(self.distortion.distort(n))
    }

    /// Normalised undistorted coordinates `(x/z, y/z)` of a distorted pixel, converged to
    /// 1e-9 px (OpenCV's `undistortPoints` with no R and P, run to convergence).
    pub fn undistort_normalized(&self, pixel: Point2<f64>) -> Result<Vector2<f64>, ModelError> {
        let n = self.intrinsics.to_normalized(pixel);
        // 1e-9 px expressed in normalised units.
        let tol = 1e-9 / self.intrinsics.fx.max(self.intrinsics.fy);
        self.distortion.undistort(n, tol).ok_or_else(|| {
            let residual_px = f64::NAN;
            ModelError::NoConvergence {
                u: pixel.x,
                v: pixel.y,
                residual_px,
            }
        })
    }

    /// The ideal (undistorted) pixel of a distorted pixel, with the same intrinsics.
    pub fn undistort_pixel(&self, pixel: Point2<f64>) -> Result<Point2<f64>, ModelError> {
        Ok(self.intrinsics.to_pixel(self.undistort_normalized(pixel)?))
    }

    /// Unit-z ray `(x, y, 1)` through a distorted pixel, in this camera's frame.
    pub fn unproject(&self, pixel: Point2<f64>) -> Result<Vector3<f64>, ModelError> {
        let n = self.undistort_normalized(pixel)?;
        Ok(Vector3::new(n.x, n.y, 1.0))
    }

    /// The 3D point at depth `z_mm` seen at a distorted pixel.
    pub fn unproject_at_depth(&self, pixel: Point2<f64>, z_mm: f64) -> Result<Point3<f64>, ModelError> {
        Ok(Point3::from(self.unproject(pixel)? * z_mm))
    }
}
