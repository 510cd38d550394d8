//! Rendered pairs checked against their own truth.
#![allow(clippy::unwrap_used)]

use opencv::calib3d::{StereoSGBM, StereoSGBM_MODE_SGBM_3WAY};
use opencv::core::{Mat, CV_32F};
use opencv::imgproc;
use opencv::prelude::*;
use stereo_synth::pair::{render_pair, write_pair, PairScene};

/// SGBM agrees with the truth within this many pixels...
const AGREE_PX: f32 = 1.0;
/// ... on more than this fraction of the textured, non-occluded pixels it can see.
const MIN_AGREEMENT: f64 = 0.95;

fn sgbm_disparity(left: &Mat, right: &Mat, num_disp: i32) -> Mat {
    let (mut gl, mut gr) = (Mat::default(), Mat::default());
    imgproc::cvt_color_def(left, &mut gl, imgproc::COLOR_BGR2GRAY).unwrap();
    imgproc::cvt_color_def(right, &mut gr, imgproc::COLOR_BGR2GRAY).unwrap();
    let block = 5;
    let mut sgbm = StereoSGBM::create(
        0,
        num_disp,
        block,
        8 * block * block,
        32 * block * block,
        1,
        0,
        10,
        100,
        2,
        StereoSGBM_MODE_SGBM_3WAY,
    )
    .unwrap();
    let mut raw = Mat::default();
    sgbm.compute(&gl, &gr, &mut raw).unwrap();
    let mut d = Mat::default();
    raw.convert_to(&mut d, CV_32F, 1.0 / 16.0, 0.0).unwrap();
    d
}

#[test]
fn sgbm_on_a_rendered_pair_agrees_with_the_truth() {
    let scene = PairScene::default();
    let pair = render_pair(&scene, 3).unwrap();
    let truth = pair.disparity.as_ref().unwrap();
    // Disparities of the whole scene lie in the requested range.
    let finite: Vec<f32> = truth.data.iter().copied().filter(|d| d.is_finite()).collect();
    let (lo, hi) = finite
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), &d| (a.min(d), b.max(d)));
    assert!(lo >= 5.0 && hi <= 100.0, "disparity range {lo}..{hi}");
    assert!(
        hi - lo > 40.0,
        "the scene should span many depths, got {lo}..{hi}"
    );
    let occluded = pair.occlusion.iter().filter(|&&o| o == 255).count();
    assert!(
        occluded > 1000,
        "a scene with occlusions, got {occluded} occluded pixels"
    );

    let num_disp = 112;
    let d = sgbm_disparity(&pair.left, &pair.right, num_disp);
    let (w, h) = (truth.width, truth.height);
    let (mut good, mut total) = (0usize, 0usize);
    for v in 2..h - 2 {
        // SGBM cannot match the leftmost num_disp columns.
        for u in num_disp as usize..w - 2 {
            if pair.occlusion[v * w + u] != 0 || pair.textured[v * w + u] == 0 {
                continue;
            }
            let gt = truth.get(u, v);
            let est = *d.at_2d::<f32>(v as i32, u as i32).unwrap();
            total += 1;
            if est >= 0.0 && (est - gt).abs() <= AGREE_PX {
                good += 1;
            }
        }
    }
    let frac = good as f64 / total as f64;
    eprintln!(
        "SGBM agreement within {AGREE_PX} px: {:.2} % of {total} pixels",
        100.0 * frac
    );
    assert!(frac > MIN_AGREEMENT, "agreement {frac}");
}

#[test]
fn truth_depth_matches_disparity_and_render_is_reproducible() {
    let scene = PairScene {
        width: 160,
        height: 120,
        focal_px: 125.0,
        objects: 4,
        ..PairScene::default()
    };
    let a = render_pair(&scene, 11).unwrap();
    let b = render_pair(&scene, 11).unwrap();
    let c = render_pair(&scene, 12).unwrap();
    assert_eq!(a.left.data_bytes().unwrap(), b.left.data_bytes().unwrap());
    assert_eq!(a.disparity, b.disparity);
    assert_ne!(a.left.data_bytes().unwrap(), c.left.data_bytes().unwrap());
    let rect = a.calibration.rectification.as_ref().unwrap();
    let (f, base) = (rect.focal_px(), rect.baseline_mm());
    let d = a.disparity.as_ref().unwrap();
    for (dd, z) in d.data.iter().zip(&a.depth_mm.data) {
        if dd.is_finite() {
            let z_from_d = f * base / f64::from(*dd);
            assert!(
                (z_from_d - f64::from(*z)).abs() < 1e-3 * f64::from(*z),
                "{z_from_d} vs {z}"
            );
        }
    }
    // Written files read back.
    let dir = tempfile::tempdir().unwrap();
    write_pair(dir.path(), &scene, &a).unwrap();
    let back = stereo_cv::io::read_pfm(&dir.path().join("disparity.pfm")).unwrap();
    assert_eq!(&back, d);
    let cal = camera_model::Calibration::load(&dir.path().join("calib.toml")).unwrap();
    assert_eq!(cal.rig, a.calibration.rig);
}

#[test]
fn bad_parameters_are_refused_with_their_name() {
    let e = render_pair(
        &PairScene {
            supersample: 0,
            ..PairScene::default()
        },
        1,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("supersample"), "{e}");
}

/// Bilinear grey value of a BGR image at a (pixel-centre convention) position.
fn grey_at(img: &Mat, u: f64, v: f64) -> f64 {
    let (u0, v0) = (u.floor() as i32, v.floor() as i32);
    let (fu, fv) = (u - f64::from(u0), v - f64::from(v0));
    let g = |x: i32, y: i32| {
        let p = *img.at_2d::<opencv::core::Vec3b>(y, x).unwrap();
        (f64::from(p[0]) + f64::from(p[1]) + f64::from(p[2])) / 3.0
    };
    g(u0, v0) * (1.0 - fu) * (1.0 - fv)
        + g(u0 + 1, v0) * fu * (1.0 - fv)
        + g(u0, v0 + 1) * (1.0 - fu) * fv
        + g(u0 + 1, v0 + 1) * fu * fv
}

#[test]
fn unrectified_pair_is_photo_consistent_with_its_depth_and_rig() {
    let scene = PairScene {
        unrectified: true,
        ..PairScene::default()
    };
    let pair = render_pair(&scene, 5).unwrap();
    assert!(pair.disparity.is_none() && pair.calibration.rectification.is_none());
    let rig = &pair.calibration.rig;
    assert!(!rig.left.distortion.is_zero() && !rig.right.distortion.is_zero());
    let angle = rig.rotation_angle_deg();
    assert!((1.0..=2.0).contains(&angle), "relative rotation {angle} deg");
    let (w, h) = (pair.depth_mm.width, pair.depth_mm.height);
    // Every visible left pixel, moved to its true 3D point and projected into the right
    // camera, lands on the same surface colour; a 3 px error would not.
    let (mut err_true, mut err_shifted, mut n) = (0.0, 0.0, 0usize);
    for v in (4..h - 4).step_by(3) {
        for u in (4..w - 4).step_by(3) {
            if pair.occlusion[v * w + u] != 0 {
                continue;
            }
            let z = f64::from(pair.depth_mm.get(u, v));
            let p = rig
                .left
                .unproject_at_depth(nalgebra::Point2::new(u as f64, v as f64), z)
                .unwrap();
            let q = rig.right.project(&rig.left_to_right(&p)).unwrap();
            if q.x < 4.0 || q.y < 4.0 || q.x > (w - 5) as f64 || q.y > (h - 5) as f64 {
                continue;
            }
            let left = grey_at(&pair.left, u as f64, v as f64);
            err_true += (grey_at(&pair.right, q.x, q.y) - left).abs();
            err_shifted += (grey_at(&pair.right, q.x + 3.0, q.y) - left).abs();
            n += 1;
        }
    }
    let (mean_true, mean_shifted) = (err_true / n as f64, err_shifted / n as f64);
    eprintln!("photo-consistency over {n} pixels: {mean_true:.2} grey levels (3 px off: {mean_shifted:.2})");
    assert!(n > 5000);
    assert!(mean_true < PHOTO_TOL_GREY, "mean difference {mean_true}");
    assert!(mean_shifted > 3.0 * mean_true);
}

/// Mean |left - right| grey difference at truly corresponding points (antialiasing and the
/// bilinear lookup keep it above zero).
const PHOTO_TOL_GREY: f64 = 6.0;

#[test]
fn pair_through_a_given_rig_keeps_that_rig() {
    // The demo renders a raw pair through the shipped calibration set's true rig, so that the
    // calibration estimated from the set can rectify it.
    let truth = camera_model::Calibration::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../calib-data/synthetic-9x6/truth.toml"
    )))
    .unwrap();
    let scene = PairScene {
        supersample: 1,
        ..PairScene::default()
    };
    let pair = stereo_synth::pair::render_pair_with_rig(&scene, 3, &truth.rig).unwrap();
    assert_eq!(pair.calibration.rig, truth.rig);
    assert!(pair.calibration.rectification.is_none());
    assert!(pair.disparity.is_none(), "a raw pair has no disparity truth");
    let finite = pair.depth_mm.data.iter().filter(|z| z.is_finite()).count();
    assert!(
        finite > pair.depth_mm.data.len() * 9 / 10,
        "depth truth covers {finite} pixels"
    );
}
