//! Circle grids: the bias of blob centroids, and its correction.
//!
//! `findCirclesGrid` returns the centroid of each blob. A circle on the board projects to an
//! ellipse, bent further by lens distortion, and the centroid of that shape is not the
//! projection of the circle's centre (perspective bias: Heikkilä, "Geometric camera
//! calibration using circular control points", IEEE PAMI 22(10), 2000). Calibrating on the
//! centroids as if they were the centres biases the focal lengths (docs/stereo-calib.md has
//! the figures). The correction predicts every blob's bias from the calibrated model and
//! calibrates again:
//! 1. the calibration on the centroids (the whole solve, outlier rule included);
//! 2. for each used view and camera: the board pose by `solvePnP` on the view's points (the
//!    centroids, corrected by the bias of the previous round), with that camera's current
//!    intrinsics and distortion; [`BOUNDARY_SAMPLES`] points on each circle's true boundary
//!    on the board ([`super::Board::circle_radius_mm`]) projected by `projectPoints` (the
//!    full model); the bias is the area centroid of that polygon (what a blob's moments
//!    give) minus the projected centre;
//! 3. every detected centroid minus its bias, and the calibration again (the same pairs: the
//!    outlier rule ran in step 1);
//! 4. steps 2-3 again until the bias changes by less than [`CONVERGED_PX`] at every blob, at
//!    most [`MAX_ROUNDS`] calibrations.

use std::f64::consts::TAU;

use camera_model::{CameraModel, ImageSize};
use nalgebra::{Matrix3, Rotation3, Vector3};
use opencv::calib3d;
use opencv::core::{Mat, Point2d, Point2f, Point3d, Point3f, Vector};
use serde::Serialize;
use stereo_cv::mat::{row_to_mat, to_mat};
use stereo_cv::CvContext;

use super::error::CalibError;
use super::solve::{calibrate_stereo, PairCorners, Solution, SolveOptions};

/// Points on each circle's boundary (the unit test holds the polygon's centroid to the
/// exact projected ellipse's centre within 1e-4 px at this count).
pub const BOUNDARY_SAMPLES: usize = 128;
/// Stop when no blob's bias moves by more than this between two rounds, pixels.
pub const CONVERGED_PX: f64 = 0.01;
/// At most this many calibrations on corrected centroids.
pub const MAX_ROUNDS: usize = 3;

/// What the correction did (the report's `centroid_correction`).
#[derive(Debug, Clone, Serialize)]
pub struct CentroidCorrection {
    /// The true circle diameter the bias was computed with, mm.
    pub circle_diameter_mm: f64,
    /// Calibrations on corrected centroids.
    pub rounds: usize,
    /// Median and largest length of the correction over every used centroid (both
    /// cameras), pixels.
    pub median_px: f64,
    pub max_px: f64,
    /// Largest change of a blob's bias between the correction applied last and the one
    /// the final calibration predicts, pixels.
    pub last_change_px: f64,
}

/// Bias (centroid minus projected centre, px) of every point of one pair: left, right.
type PairBias = (Vec<[f64; 2]>, Vec<[f64; 2]>);

/// The bias of every blob of one view in one camera, from the pose `solvePnP` finds for
/// `image` (the view's current points) with this camera.
fn view_bias(
    object: &Vector<Point3f>,
    image: &Vector<Point2f>,
    camera: &CameraModel,
    radius_mm: f64,
) -> Result<Vec<[f64; 2]>, CalibError> {
    let k = to_mat(&camera.intrinsics.matrix())?;
    let d = row_to_mat(camera.distortion.coeffs())?;
    let (mut rvec, mut tvec) = (Mat::default(), Mat::default());
    let ok = calib3d::solve_pnp(
        object,
        image,
        &k,
        &d,
        &mut rvec,
        &mut tvec,
        false,
        calib3d::SOLVEPNP_ITERATIVE,
    )
    .cv_context(|| "solvePnP (circle-grid pose)".into())?;
    if !ok {
        return Err(CalibError::Solve(
            "solvePnP found no board pose for the centroid correction".into(),
        ));
    }
    projected_bias(object, &rvec, &tvec, &k, &d, radius_mm)
}

/// The bias of every blob of a board seen by `camera` at a known pose (`r_cam_board`,
/// `t_cam_board_mm`: board-frame points into the camera frame): the area centroid of each
/// projected circle of radius `radius_mm` minus its projected centre, pixels.
pub fn bias_at_pose(
    object: &Vector<Point3f>,
    r_cam_board: &Matrix3<f64>,
    t_cam_board_mm: &Vector3<f64>,
    camera: &CameraModel,
    radius_mm: f64,
) -> Result<Vec<[f64; 2]>, CalibError> {
    let rvec: Vector3<f64> = Rotation3::from_matrix_unchecked(*r_cam_board).scaled_axis();
    let k = to_mat(&camera.intrinsics.matrix())?;
    let d = row_to_mat(camera.distortion.coeffs())?;
    projected_bias(
        object,
        &to_mat(&rvec)?,
        &to_mat(t_cam_board_mm)?,
        &k,
        &d,
        radius_mm,
    )
}

fn projected_bias(
    object: &Vector<Point3f>,
    rvec: &Mat,
    tvec: &Mat,
    k: &Mat,
    d: &Mat,
    radius_mm: f64,
) -> Result<Vec<[f64; 2]>, CalibError> {
    let n = BOUNDARY_SAMPLES;
    let mut points = Vector::<Point3d>::with_capacity(object.len() * (n + 1));
    for c in object.iter() {
        let (x, y, z) = (f64::from(c.x), f64::from(c.y), f64::from(c.z));
        points.push(Point3d::new(x, y, z));
        for i in 0..n {
            let a = TAU * i as f64 / n as f64;
            points.push(Point3d::new(x + radius_mm * a.cos(), y + radius_mm * a.sin(), z));
        }
    }
    let mut projected = Vector::<Point2d>::new();
    calib3d::project_points(
        &points,
        rvec,
        tvec,
        k,
        d,
        &mut projected,
        &mut Mat::default(),
        0.0,
    )
    .cv_context(|| "projectPoints (circle boundaries)".into())?;
    let projected: Vec<Point2d> = projected.iter().collect();
    Ok(projected
        .chunks_exact(n + 1)
        .map(|chunk| {
            let centre = chunk[0];
            let rel: Vec<[f64; 2]> = chunk[1..]
                .iter()
                .map(|p| [p.x - centre.x, p.y - centre.y])
                .collect();
            area_centroid(&rel)
        })
        .collect())
}

/// Area centroid of a simple polygon (shoelace formula); the vertices' mean when the
/// polygon has no area.
fn area_centroid(poly: &[[f64; 2]]) -> [f64; 2] {
    let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for (i, p) in poly.iter().enumerate() {
        let q = poly[(i + 1) % poly.len()];
        let cross = p[0] * q[1] - q[0] * p[1];
        a += cross;
        cx += (p[0] + q[0]) * cross;
        cy += (p[1] + q[1]) * cross;
    }
    if a.abs() < 1e-12 {
        let n = poly.len().max(1) as f64;
        let (sx, sy) = poly.iter().fold((0.0, 0.0), |(sx, sy), p| (sx + p[0], sy + p[1]));
        return [sx / n, sy / n];
    }
    [cx / (3.0 * a), cy / (3.0 * a)]
}

fn biases(
    pairs: &[PairCorners],
    fit_left: &CameraModel,
    fit_right: &CameraModel,
    radius_mm: f64,
) -> Result<Vec<PairBias>, CalibError> {
    pairs
        .iter()
        .map(|p| {
            Ok((
                view_bias(&p.object, &p.left, fit_left, radius_mm)?,
                view_bias(&p.object, &p.right, fit_right, radius_mm)?,
            ))
        })
        .collect()
}

fn corrected(raw: &[PairCorners], bias: &[PairBias]) -> Vec<PairCorners> {
    let sub = |pts: &Vector<Point2f>, b: &[[f64; 2]]| -> Vector<Point2f> {
        pts.iter()
            .zip(b)
            .map(|(p, b)| Point2f::new((f64::from(p.x) - b[0]) as f32, (f64::from(p.y) - b[1]) as f32))
            .collect()
    };
    raw.iter()
        .zip(bias)
        .map(|(p, (bl, br))| PairCorners {
            left: sub(&p.left, bl),
            right: sub(&p.right, br),
            ..p.clone()
        })
        .collect()
}

fn all(bias: &[PairBias]) -> impl Iterator<Item = &[f64; 2]> {
    bias.iter().flat_map(|(l, r)| l.iter().chain(r.iter()))
}

fn largest_change(a: &[PairBias], b: &[PairBias]) -> f64 {
    all(a)
        .zip(all(b))
        .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
        .fold(0.0, f64::max)
}

/// Correct the centroids of a circle-grid solution by their predicted bias and calibrate
/// again (the module's steps 2-4). `radius_mm`: the printed circles' true radius.
pub fn correct(
    sol: Solution,
    size: ImageSize,
    opts: &SolveOptions,
    radius_mm: f64,
) -> Result<(Solution, CentroidCorrection), CalibError> {
    let Solution {
        mut fit,
        used: raw,
        dropped,
    } = sol;
    let mut applied = biases(&raw, &fit.rig.left, &fit.rig.right, radius_mm)?;
    let mut used = corrected(&raw, &applied);
    fit = calibrate_stereo(&used, size, opts)?;
    let mut rounds = 1;
    let last_change_px = loop {
        let next = biases(&used, &fit.rig.left, &fit.rig.right, radius_mm)?;
        let change = largest_change(&next, &applied);
        if change < CONVERGED_PX || rounds >= MAX_ROUNDS {
            break change;
        }
        applied = next;
        used = corrected(&raw, &applied);
        fit = calibrate_stereo(&used, size, opts)?;
        rounds += 1;
    };
    let lengths: Vec<f64> = all(&applied).map(|b| b[0].hypot(b[1])).collect();
    let correction = CentroidCorrection {
        circle_diameter_mm: 2.0 * radius_mm,
        rounds,
        median_px: super::solve::median(&lengths),
        max_px: lengths.iter().copied().reduce(f64::max).unwrap_or(f64::NAN),
        last_change_px,
    };
    Ok((Solution { fit, used, dropped }, correction))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn area_centroid_of_a_shifted_square_and_an_uneven_polygon() {
        let sq = [[1.0, 1.0], [3.0, 1.0], [3.0, 3.0], [1.0, 3.0]];
        assert_eq!(area_centroid(&sq), [2.0, 2.0]);
        // A triangle's centroid is the mean of its corners, whatever its orientation.
        let tri = [[0.0, 0.0], [0.0, 3.0], [6.0, 0.0]];
        let c = area_centroid(&tri);
        assert!((c[0] - 2.0).abs() < 1e-12 && (c[1] - 1.0).abs() < 1e-12, "{c:?}");
    }

    /// Without distortion a circle projects to an exact ellipse: the conic `H^-T Q H^-1`
    /// of the board circle `Q` through the homography `H = K [r1 r2 t]`, whose centre
    /// (`A x = -b` for the conic `[A b; b^T c]`) is an independent reference for the
    /// sampled polygon's centroid.
    #[test]
    fn bias_is_the_projected_ellipse_centre_minus_the_projected_centre() {
        use camera_model::{Distortion, Intrinsics};
        use nalgebra::{Matrix2, Vector2};
        let size = ImageSize::new(640, 480).unwrap();
        let k = Intrinsics::new(520.0, 518.0, 322.0, 241.0).unwrap();
        let camera = CameraModel::new(size, k, Distortion::none());
        let r = Rotation3::from_euler_angles(0.6, -0.4, 0.2).into_inner();
        let t = Vector3::new(-40.0, 25.0, 350.0);
        let radius = 6.0;
        let object: Vector<Point3f> = [(0.0, 0.0), (45.0, 15.0), (90.0, 60.0)]
            .iter()
            .map(|&(x, y)| Point3f::new(x, y, 0.0))
            .collect();
        let bias = bias_at_pose(&object, &r, &t, &camera, radius).unwrap();
        let km = camera.intrinsics.matrix();
        let mut h = Matrix3::zeros();
        h.set_column(0, &r.column(0));
        h.set_column(1, &r.column(1));
        h.set_column(2, &t);
        let h = km * h;
        let h_inv = h.try_inverse().unwrap();
        let mut largest = 0.0_f64;
        for (p, b) in object.iter().zip(&bias) {
            let (cx, cy) = (f64::from(p.x), f64::from(p.y));
            let q = Matrix3::new(
                1.0,
                0.0,
                -cx,
                0.0,
                1.0,
                -cy,
                -cx,
                -cy,
                cx * cx + cy * cy - radius * radius,
            );
            let c = h_inv.transpose() * q * h_inv;
            let a = Matrix2::new(c[(0, 0)], c[(0, 1)], c[(1, 0)], c[(1, 1)]);
            let centre = a.try_inverse().unwrap() * -Vector2::new(c[(0, 2)], c[(1, 2)]);
            let pc = h * Vector3::new(cx, cy, 1.0);
            let expected = [centre.x - pc.x / pc.z, centre.y - pc.y / pc.z];
            let diff = (b[0] - expected[0]).hypot(b[1] - expected[1]);
            assert!(diff < 1e-4, "bias {b:?}, ellipse centre says {expected:?}");
            largest = largest.max(expected[0].hypot(expected[1]));
        }
        // The pose is tilted enough for the bias to be there at all.
        assert!(largest > 0.02, "largest bias {largest} px");
    }
}
