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
