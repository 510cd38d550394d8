//! Geometric properties of the camera model, on seeded random inputs.

#![allow(clippy::unwrap_used)] // test helpers unwrap: a failure is the test failing

use camera_model::{
    depth_mm_from_disparity, disparity_from_depth_mm, CameraModel, Distortion, ImageSize, Intrinsics,
    StereoRig,
};
use nalgebra::{Point2, Point3, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const ROUND_TRIP_PX: f64 = 1e-9;

fn camera() -> CameraModel {
    CameraModel::new(
        ImageSize {
            width: 1280,
            height: 720,
        },
        Intrinsics::new(900.0, 905.0, 641.3, 359.2).unwrap(),
        Distortion::new(vec![-0.28, 0.09, 4e-4, -2e-4, -0.015]).unwrap(),
    )
}

#[test]
fn unproject_inverts_project_to_a_nanopixel() {
    let cam = camera();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..2000 {
        let px = Point2::new(rng.gen_range(0.0..1280.0), rng.gen_range(0.0..720.0));
        let z = rng.gen_range(10.0..1e4);
        let p = cam.unproject_at_depth(px, z).unwrap();
        assert!((p.z - z).abs() < 1e-9 * z);
        let back = cam.project(&p).unwrap();
        assert!((back - px).norm() < ROUND_TRIP_PX, "{px} -> {back}");
    }
}

#[test]
fn points_behind_the_camera_are_refused() {
    assert!(camera().project(&Point3::new(0.0, 0.0, -1.0)).is_err());
}

#[test]
fn rig_transforms_are_inverse_and_baseline_is_translation_length() {
    let rig = StereoRig {
        left: camera(),
        right: camera(),
        r_right_left: Rotation3::from_euler_angles(0.02, -0.01, 0.005).into_inner(),
        t_right_left_mm: Vector3::new(-4.8, 0.1, 0.05),
    };
    let p = Point3::new(3.0, -2.0, 80.0);
    let back = rig.right_to_left(&rig.left_to_right(&p));
    assert!((back - p).norm() < 1e-12);
    assert!((rig.baseline_mm() - (4.8f64 * 4.8 + 0.01 + 0.0025).sqrt()).abs() < 1e-12);
}

#[test]
fn known_disparity_gives_known_depth() {
    // KITTI grey pair: f = 718.856 px, B = 537.2 mm; 40 px of disparity -> 9.654 m.
    let z = depth_mm_from_disparity(718.856, 537.1657, 40.0, 0.0).unwrap();
    assert!((z - 718.856 * 537.1657 / 40.0).abs() < 1e-9);
    let d = disparity_from_depth_mm(718.856, 537.1657, z, 0.0).unwrap();
    assert!((d - 40.0).abs() < 1e-12);
    assert!(depth_mm_from_disparity(718.856, 537.1657, 0.0, 0.0).is_none());
    assert!(depth_mm_from_disparity(718.856, 537.1657, -3.0, 0.0).is_none());
    assert!(depth_mm_from_disparity(718.856, 537.1657, f64::NAN, 0.0).is_none());
}

#[test]
fn wrong_distortion_counts_are_refused() {
    for n in [1, 2, 3, 6, 7, 9, 13, 15] {
        assert!(
            Distortion::new(vec![0.0; n]).is_err(),
            "{n} coefficients accepted"
        );
    }
}
