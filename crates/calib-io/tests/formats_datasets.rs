//! Importing the public data sets' calibration files: KITTI (both layouts), Middlebury 2014
//! and EuRoC MAV, checked against their published focal lengths, baselines and depths.
#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use std::path::{Path, PathBuf};

use calib_io::{load_calibration, load_calibration_with, Format, KittiPair, LoadOptions};
use camera_model::nalgebra::Point2;
use camera_model::{depth_mm_from_disparity, ImageSize};
use stereo_cv::testdata;

/// Exact arithmetic on the file's numbers, up to rounding.
const EXACT: f64 = 1e-9;

fn fixture(sub: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/formats")
        .join(sub)
}

#[test]
fn kitti_odometry_clip_unlabelled_lines_import_to_published_focal_and_baseline() {
    let Some(dir) = testdata::require("sequences/kitti-clip-a") else {
        return;
    };
    let path = dir.join("calib.txt");
    assert_eq!(
        Format::detect(std::slice::from_ref(&path)).unwrap(),
        Format::Kitti
    );
    let c = load_calibration(&[path], None).unwrap();
    let rig = &c.rig;
    assert_eq!(rig.left.intrinsics.fx, 718.856);
    assert_eq!(rig.right.intrinsics.fx, 718.856);
    assert!((rig.left.intrinsics.cx - 607.19).abs() < 0.01);
    assert!((rig.left.intrinsics.cy - 185.22).abs() < 0.01);
    // 386.1448 / 718.856 m = 537.17 mm (the data README rounds it to 0.5372 m).
    assert!((rig.baseline_mm() - 386.1448 / 718.856 * 1000.0).abs() < EXACT);
    assert!((rig.baseline_mm() - 537.2).abs() < 0.05, "{}", rig.baseline_mm());
    assert!(rig.t_right_left_mm.x < 0.0);
    assert_eq!(
        rig.left.size,
        ImageSize {
            width: 1241,
            height: 376
        },
        "size from image_l/*.png"
    );
    assert!(rig.left.distortion.is_zero());
    let r = c.rectification.as_ref().unwrap();
    assert!((r.focal_px() - 718.856).abs() < EXACT);
    assert!((r.baseline_mm() - rig.baseline_mm()).abs() < EXACT);
}

#[test]
fn kitti_depth_through_q_is_f_times_baseline_over_disparity() {
    let Some(dir) = testdata::require("stereo/kitti2012-000070") else {
        return;
    };
    let c = load_calibration(&[dir.join("calib_000070.txt")], None).unwrap();
    let r = c.rectification.unwrap();
    let (f, b) = (718.856, 386.1448 / 718.856 * 1000.0);
    for d in [1.0, 10.0, 57.3, 128.0] {
        let p = r.reproject(Point2::new(100.0, 50.0), d).unwrap();
        let z = f * b / d;
        assert!((p.z - z).abs() < 1e-9 * z, "d={d}: {} vs {z}", p.z);
        // x follows the pinhole model of the rectified left camera.
        assert!((p.x - (100.0 - 607.1928) * z / f).abs() < 1e-6);
    }
}

#[test]
fn kitti_stereo_2012_labelled_file_grey_and_colour_pairs() {
    let Some(dir) = testdata::require("stereo/kitti2012-000070") else {
        return;
    };
    let path = dir.join("calib_000070.txt");
    let grey = load_calibration(std::slice::from_ref(&path), Some(Format::Kitti)).unwrap();
    assert!((grey.rig.baseline_mm() - 537.166).abs() < 1e-3);
    assert_eq!(
        grey.rig.left.size,
        ImageSize {
            width: 1241,
            height: 376
        }
    );
    let opts = LoadOptions {
        kitti_pair: KittiPair::Colour,
        ..Default::default()
    };
    let colour = load_calibration_with(std::slice::from_ref(&path), None, &opts).unwrap();
    // (P2[0,3] - P3[0,3]) / f, with the tiny P[2,3] terms: about 0.533 m.
    let expected_mm =
        ((45.38225 - 607.1928 * 3.779761e-3) - (-337.2877 - 607.1928 * 4.915215e-3)) / 718.856 * 1000.0;
    assert!(
        (colour.rig.baseline_mm() - expected_mm).abs() < 1e-6,
        "{}",
        colour.rig.baseline_mm()
    );
    assert!((colour.rig.baseline_mm() - 533.3).abs() < 0.5);
    // The size was taken from colored_0; an explicit size wins over the images.
    let opts = LoadOptions {
        image_size: Some(ImageSize {
            width: 1242,
            height: 375,
        }),
        kitti_pair: KittiPair::Grey,
    };
    let sized = load_calibration_with(&[path], None, &opts).unwrap();
    assert_eq!(
        sized.rig.right.size,
        ImageSize {
            width: 1242,
            height: 375
        }
    );
    assert_eq!(
        sized.rectification.unwrap().size,
        ImageSize {
            width: 1242,
            height: 375
        }
    );
}

#[test]
fn kitti_without_images_or_size_says_what_is_missing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("calib.txt");
    let p = "7.188560e+02 0 6.071928e+02 0 0 7.188560e+02 1.852157e+02 0 0 0 1 0";
    let q = "7.188560e+02 0 6.071928e+02 -3.861448e+02 0 7.188560e+02 1.852157e+02 0 0 0 1 0";
    std::fs::write(&path, format!("P0: {p}\nP1: {q}\nTr: 1 0 0 0 0 1 0 0 0 0 1 0\n")).unwrap();
    let e = load_calibration(std::slice::from_ref(&path), None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("calib.txt") && e.contains("image size") && e.contains("--image-size"),
        "{e}"
    );
    let opts = LoadOptions {
        image_size: Some(ImageSize {
            width: 1241,
            height: 376,
        }),
        ..Default::default()
    };
    let c = load_calibration_with(std::slice::from_ref(&path), None, &opts).unwrap();
    assert!((c.rig.baseline_mm() - 537.166).abs() < 1e-3);
    // The same file for images of another size: its principal point (607, 185) lies outside
    // 320x240 images, so it was made for other images.
    let small = LoadOptions {
        image_size: Some(ImageSize {
            width: 320,
            height: 240,
        }),
        ..Default::default()
    };
    let e = load_calibration_with(&[path], None, &small)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("calib.txt") && e.contains("principal point") && e.contains("320x240"),
        "{e}"
    );
}

#[test]
fn middlebury_adirondack_depth_is_baseline_f_over_disparity_plus_doffs() {
    let path = fixture("middlebury-adirondack/calib.txt");
    assert_eq!(
        Format::detect(std::slice::from_ref(&path)).unwrap(),
        Format::Middlebury
    );
    let c = load_calibration(&[path], None).unwrap();
    let (f, b, doffs) = (4161.221, 176.252, 209.059);
    assert_eq!(
        c.rig.left.size,
        ImageSize {
            width: 2880,
            height: 1988
        }
    );
    assert!((c.rig.baseline_mm() - b).abs() < EXACT);
    assert_eq!(c.rig.right.intrinsics.cx, 1654.636);
    let r = c.rectification.as_ref().unwrap();
    assert_eq!(r.p_right[(0, 2)], 1654.636, "P2 keeps cam1's cx");
    assert!((r.doffs_px() - doffs).abs() < 1e-9);
    for d in [0.0, 33.0, 100.5, 218.0] {
        let z = b * f / (d + doffs);
        let p = r.reproject(Point2::new(1000.0, 700.0), d).unwrap();
        assert!((p.z - z).abs() < 1e-9 * z, "d={d}: {} vs {z}", p.z);
        let z2 = depth_mm_from_disparity(r.focal_px(), r.baseline_mm(), d, r.doffs_px()).unwrap();
        assert!((z2 - z).abs() < 1e-9 * z);
    }
}

#[test]
fn euroc_pair_gives_the_published_110_mm_baseline_in_either_order() {
    let cam0 = fixture("euroc/cam0/sensor.yaml");
    let cam1 = fixture("euroc/cam1/sensor.yaml");
    assert_eq!(
        Format::detect(&[cam0.clone(), cam1.clone()]).unwrap(),
        Format::Euroc
    );
    let c = load_calibration(&[cam0.clone(), cam1.clone()], None).unwrap();
    let rig = &c.rig;
    assert!((rig.baseline_mm() - 110.07).abs() < 0.02, "{}", rig.baseline_mm());
    // The right camera is about 110 mm along the left camera's +x.
    assert!(rig.t_right_left_mm.x < -109.0);
    assert!(rig.rotation_angle_deg() < 1.0);
    assert!(c.rectification.is_none(), "distorted, unrectified cameras");
    assert_eq!(rig.left.intrinsics.fx, 458.654);
    assert_eq!(rig.right.intrinsics.cx, 379.999);
    assert_eq!(
        rig.left.distortion.coeffs(),
        &[-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]
    );
    assert_eq!(
        rig.left.size,
        ImageSize {
            width: 752,
            height: 480
        }
    );
    // Orthonormal relative rotation.
    let rtr = rig.r_right_left.transpose() * rig.r_right_left;
    assert!((rtr - camera_model::nalgebra::Matrix3::identity()).abs().max() < 1e-6);
    let swapped = load_calibration(&[cam1, cam0], None).unwrap();
    assert!((swapped.rig.t_right_left_mm - rig.t_right_left_mm).norm() < EXACT);
    let folder = load_calibration(&[fixture("euroc")], None).unwrap();
    assert_eq!(folder.rig, c.rig);
    // The left camera's origin, mapped into the right frame, is T.
    let p = rig.left_to_right(&camera_model::nalgebra::Point3::origin());
    assert!((p.coords - rig.t_right_left_mm).norm() < EXACT);
}

/// A camchain as Kalibr writes it (block lists, keys in alphabetical order), made from the
/// EuRoC fixture's rig: both imports must describe the same rig.
#[test]
fn kalibr_camchain_matches_the_euroc_import_of_the_same_rig_and_round_trips() {
    use calib_io::{kalibr, save_calibration};
    let euroc = fixture("euroc");
    let from_euroc = load_calibration(&[euroc], None).unwrap();
    let rig = &from_euroc.rig;
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.17e}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let cam = |c: &camera_model::CameraModel, overlap: u32, topic: &str| {
        let k = &c.intrinsics;
        format!(
            "  cam_overlaps: [{overlap}]\n  camera_model: pinhole\n  distortion_coeffs: [{}]\n  distortion_model: radtan\n  intrinsics: [{}]\n  resolution: [{}, {}]\n  rostopic: {topic}\n",
            list(c.distortion.coeffs()),
            list(&[k.fx, k.fy, k.cx, k.cy]),
            c.size.width,
            c.size.height
        )
    };
    let mut text = format!(
        "cam0:\n{}cam1:\n  T_cn_cnm1:\n",
        cam(&rig.left, 1, "/cam0/image_raw")
    );
    for r in 0..3 {
        let row = [
            rig.r_right_left[(r, 0)],
            rig.r_right_left[(r, 1)],
            rig.r_right_left[(r, 2)],
            rig.t_right_left_mm[r] / 1000.0,
        ];
        text.push_str(&format!("  - [{}]\n", list(&row)));
    }
    text.push_str("  - [0.0, 0.0, 0.0, 1.0]\n");
    text.push_str(&cam(&rig.right, 0, "/cam1/image_raw"));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("camchain.yaml");
    std::fs::write(&path, &text).unwrap();
    assert_eq!(
        Format::detect(std::slice::from_ref(&path)).unwrap(),
        Format::Kalibr
    );
    let got = load_calibration(std::slice::from_ref(&path), None).unwrap();
    assert!(got.rectification.is_none());
    assert_eq!(got.rig.left, rig.left);
    assert_eq!(got.rig.right, rig.right);
    assert!((got.rig.r_right_left - rig.r_right_left).abs().max() < 1e-15);
    assert!((got.rig.t_right_left_mm - rig.t_right_left_mm).abs().max() < 1e-12);

    // Our own writer: exact round trip, and it names its topics.
    let ours = dir.path().join("ours-camchain.yaml");
    save_calibration(std::slice::from_ref(&ours), Format::Kalibr, &got).unwrap();
    let back = kalibr::read(&ours).unwrap();
    assert_eq!(back, got);
    assert!(std::fs::read_to_string(&ours)
        .unwrap()
        .contains("rostopic: /cam1/image_raw"));

    // What Kalibr cannot hold or we cannot read is refused by name.
    let fisheye = dir.path().join("fisheye.yaml");
    std::fs::write(
        &fisheye,
        text.replacen("distortion_model: radtan", "distortion_model: equidistant", 1),
    )
    .unwrap();
    let e = load_calibration(&[fisheye], None).unwrap_err().to_string();
    assert!(e.contains("cam0") && e.contains("equidistant"), "{e}");
    let no_t = dir.path().join("no-t.yaml");
    std::fs::write(&no_t, text.replace("T_cn_cnm1", "T_other")).unwrap();
    let e = load_calibration(&[no_t], Some(Format::Kalibr))
        .unwrap_err()
        .to_string();
    assert!(e.contains("cam1") && e.contains("T_cn_cnm1"), "{e}");
    let mut k3 = got.clone();
    k3.rig.left.distortion = camera_model::Distortion::new(vec![0.1, 0.01, 0.0, 0.0, 0.02]).unwrap();
    let e = kalibr::to_string(&k3).unwrap_err().to_string();
    assert!(e.contains("radtan") && e.contains("left"), "{e}");
}
