//! The pure-Rust camera model agrees with OpenCV's own functions on random seeded inputs:
//! `projectPoints`, `undistortPoints` (run to convergence) and `reprojectImageTo3D`.

#![allow(clippy::unwrap_used)] // test helpers unwrap: a failure is the test failing

use camera_model::{CameraModel, Distortion, ImageSize, Intrinsics, StereoRig};
use nalgebra::{Point2, Point3, Rotation3, Vector3};
use opencv::calib3d;
use opencv::core::{Mat, Point2d, Point3d, Scalar, TermCriteria, TermCriteria_Type, Vec3f, Vector, CV_32F};
use opencv::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stereo_cv::mat::{row_to_mat, to_mat};

/// Agreement required with OpenCV, in pixels.
const PIXEL_TOLERANCE: f64 = 1e-6;
/// Our own undistortion must invert our distortion to this, in pixels.
const ROUND_TRIP_TOLERANCE: f64 = 1e-9;
const MODEL_SIZES: [usize; 5] = [4, 5, 8, 12, 14];

fn random_camera(rng: &mut ChaCha8Rng, n_coeffs: usize) -> CameraModel {
    let size = ImageSize {
        width: 640,
        height: 480,
    };
    let f = rng.gen_range(400.0..900.0);
    let k = Intrinsics::new(
        f,
        f * rng.gen_range(0.98..1.02),
        rng.gen_range(300.0..340.0),
        rng.gen_range(220.0..260.0),
    )
    .unwrap();
    // Usual ranges of real lenses, per coefficient in OpenCV's order.
    let ranges: [(f64, f64); 14] = [
        (-0.3, 0.1),
        (-0.1, 0.1),
        (-1e-3, 1e-3),
        (-1e-3, 1e-3),
        (-0.05, 0.05),
        (-0.02, 0.02),
        (-0.01, 0.01),
        (-0.01, 0.01),
        (-1e-3, 1e-3),
        (-1e-4, 1e-4),
        (-1e-3, 1e-3),
        (-1e-4, 1e-4),
        (-0.01, 0.01),
        (-0.01, 0.01),
    ];
    let coeffs = ranges[..n_coeffs]
        .iter()
        .map(|&(lo, hi)| rng.gen_range(lo..hi))
        .collect();
    CameraModel::new(size, k, Distortion::new(coeffs).unwrap())
}

fn cv_k_d(cam: &CameraModel) -> (Mat, Mat) {
    (
        to_mat(&cam.intrinsics.matrix()).unwrap(),
        row_to_mat(cam.distortion.coeffs()).unwrap(),
    )
}

#[test]
fn project_points_matches_opencv() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for &n in &MODEL_SIZES {
        let cam = random_camera(&mut rng, n);
        let points: Vec<Point3<f64>> = (0..500)
            .map(|_| {
                let z = rng.gen_range(200.0..5000.0);
                Point3::new(rng.gen_range(-0.6..0.6) * z, rng.gen_range(-0.45..0.45) * z, z)
            })
            .collect();
        let cv_points: Vector<Point3d> = points.iter().map(|p| Point3d::new(p.x, p.y, p.z)).collect();
        let (k, d) = cv_k_d(&cam);
        let zero = Mat::zeros(3, 1, opencv::core::CV_64F).unwrap().to_mat().unwrap();
        let mut projected = Vector::<Point2d>::new();
        calib3d::project_points(
            &cv_points,
            &zero,
            &zero,
            &k,
            &d,
            &mut projected,
            &mut Mat::default(),
            0.0,
        )
        .unwrap();
        let worst = points
            .iter()
            .zip(projected.iter())
            .map(|(p, q)| {
                let ours = cam.project(p).unwrap();
                (ours - Point2::new(q.x, q.y)).norm()
            })
            .fold(0.0, f64::max);
        assert!(
            worst < PIXEL_TOLERANCE,
            "{n} coefficients: worst difference {worst:e} px"
        );
    }
}

#[test]
fn undistort_points_matches_opencv_and_round_trips() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    for &n in &MODEL_SIZES {
        let cam = random_camera(&mut rng, n);
        let pixels: Vec<Point2<f64>> = (0..500)
            .map(|_| Point2::new(rng.gen_range(0.0..640.0), rng.gen_range(0.0..480.0)))
            .collect();
        let cv_pixels: Vector<Point2d> = pixels.iter().map(|p| Point2d::new(p.x, p.y)).collect();
        let (k, d) = cv_k_d(&cam);
        let mut out = Vector::<Point2d>::new();
        let criteria = TermCriteria::new(
            TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
            1000,
            1e-14,
        )
        .unwrap();
        // P = K: OpenCV returns ideal pixels, comparable in pixel units.
        calib3d::undistort_points_iter(&cv_pixels, &mut out, &k, &d, &Mat::default(), &k, criteria).unwrap();
        let mut worst_cv: f64 = 0.0;
        let mut worst_trip: f64 = 0.0;
        for (p, q) in pixels.iter().zip(out.iter()) {
            let ideal = cam.undistort_pixel(*p).unwrap();
            worst_cv = worst_cv.max((ideal - Point2::new(q.x, q.y)).norm());
            worst_trip = worst_trip.max((cam.distort_pixel(ideal) - p).norm());
        }
        assert!(
            worst_cv < PIXEL_TOLERANCE,
            "{n} coefficients: worst difference to OpenCV {worst_cv:e} px"
        );
        assert!(
            worst_trip < ROUND_TRIP_TOLERANCE,
            "{n} coefficients: round trip {worst_trip:e} px"
        );
    }
}

#[test]
fn reproject_image_to_3d_matches_opencv() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let rig = StereoRig {
        left: random_camera(&mut rng, 5),
        right: random_camera(&mut rng, 5),
        r_right_left: Rotation3::from_euler_angles(0.01, -0.015, 0.004).into_inner(),
        t_right_left_mm: Vector3::new(-60.0, 0.8, -0.5),
    };
    let rect = stereo_cv::rectify::stereo_rectify(&rig, 0.0).unwrap();
    let (w, h) = (64, 48);
    let mut disparity = Mat::new_rows_cols_with_default(h, w, CV_32F, Scalar::all(0.0)).unwrap();
    for v in 0..h {
        for u in 0..w {
            *disparity.at_2d_mut::<f32>(v, u).unwrap() = rng.gen_range(1.0f32..120.0);
        }
    }
    let q = to_mat(&rect.q).unwrap();
    let mut xyz = Mat::default();
    calib3d::reproject_image_to_3d(&disparity, &mut xyz, &q, false, -1).unwrap();
    let mut worst_rel: f64 = 0.0;
    for v in 0..h {
        for u in 0..w {
            let d = f64::from(*disparity.at_2d::<f32>(v, u).unwrap());
            let ours = rect
                .reproject(Point2::new(f64::from(u), f64::from(v)), d)
                .unwrap();
            let cv = xyz.at_2d::<Vec3f>(v, u).unwrap();
            let theirs = Vector3::new(f64::from(cv[0]), f64::from(cv[1]), f64::from(cv[2]));
            worst_rel = worst_rel.max((ours.coords - theirs).norm() / ours.coords.norm());
        }
    }
    // OpenCV stores the result as float32: agreement to float precision.
    assert!(worst_rel < 1e-6, "worst relative difference {worst_rel:e}");
    // And the depth through Q is f * B / d.
    let p = rect.reproject(Point2::new(10.0, 10.0), 20.0).unwrap();
    let z = camera_model::depth_mm_from_disparity(rect.focal_px(), rect.baseline_mm(), 20.0, 0.0).unwrap();
    assert!((p.z - z).abs() < 1e-9 * z, "Q depth {} vs f*B/d {}", p.z, z);
}
