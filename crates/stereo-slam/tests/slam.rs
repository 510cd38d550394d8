//! End-to-end runs of stereo-slam on rendered sequences with exact truth (accuracy, a still
//! camera, black frames, bad input) and on the shared KITTI clip.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use nalgebra::Isometry3;
use opencv::core::{Mat, Scalar, CV_8UC1};
use opencv::prelude::*;
use stereo_cv::source::StereoInput;
use stereo_slam::cli::{run_args, Args};
use stereo_slam::metrics::evaluate;
use stereo_slam::output::{read_trajectory, to_metres};
use stereo_slam::params::DepthMode;
use stereo_slam::pipeline::{run, RunOptions};
use stereo_slam::{FrameStatus, SlamParams};
use stereo_synth::rig::rectified_calibration_right_cx_moved;
use stereo_synth::sequence::{write_sequence, SequenceRenderer, SequenceScene};

/// The scene of [`sequence`] (480x360, 30 frames) and its seed.
fn scene() -> SequenceScene {
    SequenceScene {
        width: 480,
        height: 360,
        focal_px: 375.0,
        frames: 30,
        supersample: 1,
        ..SequenceScene::default()
    }
}
const SEED: u64 = 3;

/// A small rendered sequence, made once per test binary.
fn sequence() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().expect("temp dir");
        write_sequence(dir.path(), &scene(), SEED).expect("render");
        dir
    })
    .path()
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for e in std::fs::read_dir(from).expect("read_dir") {
        let e = e.expect("entry");
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).expect("copy");
        }
    }
}

fn options(dir: &Path) -> RunOptions {
    RunOptions {
        input: StereoInput::Images {
            left: dir.join("image_l/*.png").display().to_string(),
            right: dir.join("image_r/*.png").display().to_string(),
        },
        calib: vec![dir.join("calib.toml")],
        fps: Some(10.0),
        params: SlamParams::default(),
        max_frames: None,
        progress: false,
    }
}

/// The CLI's arguments for a sequence folder's `image_l` and `image_r`, one calibration and a
/// trajectory file (TUM), quiet, every other output off.
fn cli_args(dir: &Path, calib: PathBuf, output: PathBuf) -> Args {
    Args {
        left: Some(dir.join("image_l").display().to_string()),
        right: Some(dir.join("image_r").display().to_string()),
        sbs: None,
        layout: None,
        bag: None,
        left_topic: None,
        right_topic: None,
        calib: vec![calib],
        output,
        format: stereo_slam::output::TrajectoryFormat::Tum,
        map: None,
        topdown: None,
        gt: None,
        gt_plot: None,
        summary: None,
        fps: None,
        config: None,
        depth: None,
        features: None,
        max_frames: None,
        verbosity: stereo_cli::Verbosity {
            quiet: true,
            verbose: false,
        },
    }
}

fn truth(dir: &Path) -> Vec<Isometry3<f64>> {
    read_trajectory(&dir.join("poses.txt"))
        .expect("poses")
        .iter()
        .map(|p| p.t_world_cam_m)
        .collect()
}

#[test]
fn rendered_sequence_ate_is_below_half_a_percent_of_the_path() {
    let dir = sequence();
    let result = run(&options(dir)).expect("run");
    let est: Vec<_> = result.poses_mm().iter().map(to_metres).collect();
    assert_eq!(est.len(), 30, "one pose per frame");
    let e = evaluate(&est, &truth(dir));
    assert!(
        e.ate_pct_of_path <= 0.5,
        "ATE {:.3} m = {:.2} % of {:.2} m",
        e.ate_rmse_m,
        e.ate_pct_of_path,
        e.path_length_m
    );
    assert!(result.frames.iter().all(|f| f.report.status != FrameStatus::Lost));
    // A closed room has no far points: the calibration check says nothing, no noise is
    // measured, and the depth limit is max_depth_baselines.
    let l = result.depth_limit;
    assert!(
        l.noise_px.is_none() && !l.checked && l.max_baselines == 30.0,
        "{l:?}"
    );
    let c = result.offset_correction.as_ref().expect("checked");
    assert!(
        !c.applied
            && c.report
                .reason
                .as_deref()
                .is_some_and(|r| r.contains("no far points")),
        "{c:?}"
    );
}

/// The calibration check on an open scene (walls 400 m away, far points near infinity,
/// exact offset 0): the exact calibration is kept, one whose right principal point is 1 px
/// off (far points 1 px below zero) is corrected to within 0.2 px of the truth (issue 11).
#[test]
fn issue_11_the_check_keeps_an_exact_calibration_and_corrects_a_wrong_one() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let scene = SequenceScene {
        width: 480,
        height: 360,
        focal_px: 375.0,
        frames: 12,
        supersample: 1,
        far_walls_mm: 400_000.0,
        ..SequenceScene::default()
    };
    write_sequence(tmp.path(), &scene, 1).expect("render");
    let exact = run(&options(tmp.path())).expect("run");
    let c = exact.offset_correction.as_ref().expect("checked");
    assert!(!c.applied && exact.camera.doffs_px == 0.0, "{c:?}");
    // The far points found the offset right: the depth limit's floor is
    // checked_depth_baselines (60), not max_depth_baselines (30).
    let l = exact.depth_limit;
    assert!(l.checked && l.max_baselines >= 60.0, "{l:?}");
    // A floor set beyond the rule's 100 baselines is kept (it once was a clamp's panic).
    let mut far = options(tmp.path());
    far.params.stereo.max_depth_baselines = 150.0;
    far.params.stereo.far_baselines = 150.0;
    let l = run(&far).expect("run").depth_limit;
    assert!(l.max_baselines == 150.0, "{l:?}");
    let rig = SequenceRenderer::new(&scene, 1).expect("renderer").rig;
    let cal = rectified_calibration_right_cx_moved(&rig, -1.0);
    let wrong = tmp.path().join("wrong.toml");
    std::fs::write(&wrong, cal.to_toml_string()).expect("write");
    // Through the CLI: the summary and the picture.
    let o = tmp.path().join("out");
    let s = run_args(&cli_args(tmp.path(), wrong, o.join("traj.txt"))).expect("run");
    let c = s.below_zero_correction.as_ref().expect("checked");
    assert!(c.applied, "{c:?}");
    assert!(
        s.camera.doffs_px.abs() <= 0.2,
        "offset used {} ({c:?})",
        s.camera.doffs_px
    );
    assert!(c.report.warning(true).is_some());
    // The far points' noise is measured (the renders: about 0.065 px), and it sets the depth
    // limit: sigma_d / d = 1 % at about 58 baselines for f = 375 px.
    let limit = s.depth_limit;
    assert!(
        !limit.checked,
        "a calibration shown wrong is not trusted for far depth: {limit:?}"
    );
    let noise = limit.noise_px.expect("noise measured");
    assert!((0.03..0.12).contains(&noise), "{limit:?}");
    assert!(
        (limit.max_baselines - 375.0 * 0.01 / noise).abs() < 1e-9,
        "{limit:?}"
    );
    let png = s.disparity_check_png.as_ref().expect("a picture");
    assert!(png.ends_with("disparity_check.png"));
    let img =
        opencv::imgcodecs::imread(png.display().to_string(), opencv::imgcodecs::IMREAD_COLOR).expect("read");
    assert!(
        img.cols() == 900 && img.rows() == 500,
        "{}x{}",
        img.cols(),
        img.rows()
    );
    let json = std::fs::read_to_string(o.join("summary.json")).expect("summary");
    assert!(json.contains("\"below_zero_correction\"") && json.contains("\"disparity_check_png\""));
}

/// A calibration whose rectified right principal point lies `doffs` px right of the left
/// one (as `stereoRectify` without `CALIB_ZERO_DISPARITY`, or Middlebury's `doffs`, gives):
/// the sequence's right images shifted right by 20 px and the calibration saying so track as
/// the unshifted ones do, and so do images shifted left. Far points then have a raw disparity
/// `u_l - u_r` below zero (with +20 px) or above 20 px (with -20 px), and the matcher must
/// search `d + doffs`, not `d`.
/// Both depth sources.
#[test]
fn a_rectified_calibration_with_a_disparity_offset_is_tracked_as_one_without() {
    let rig = SequenceRenderer::new(&scene(), SEED).expect("renderer").rig;
    let opts = |dir: &Path, mode: DepthMode| {
        let mut o = options(dir);
        o.params.stereo.mode = mode;
        o
    };
    // The unshifted run of each depth source, once.
    let base = |mode| {
        let r = run(&opts(sequence(), mode)).expect("run");
        evaluate(
            &r.poses_mm().iter().map(to_metres).collect::<Vec<_>>(),
            &truth(sequence()),
        )
    };
    let (sparse, sgbm) = (base(DepthMode::Sparse), base(DepthMode::Sgbm));
    for (mode, shift, base) in [
        (DepthMode::Sparse, 20i32, &sparse),
        (DepthMode::Sparse, -20, &sparse),
        (DepthMode::Sgbm, 20, &sgbm),
    ] {
        let tmp = tempfile::tempdir().expect("temp dir");
        copy_dir(sequence(), tmp.path());
        for e in std::fs::read_dir(tmp.path().join("image_r")).expect("read_dir") {
            let path = e.expect("entry").path().display().to_string();
            let img = opencv::imgcodecs::imread(&path, opencv::imgcodecs::IMREAD_UNCHANGED).expect("read");
            let m = Mat::from_slice_2d(&[[1.0f64, 0.0, f64::from(shift)], [0.0, 1.0, 0.0]]).expect("mat");
            let mut out = Mat::default();
            opencv::imgproc::warp_affine(
                &img,
                &mut out,
                &m,
                img.size().expect("size"),
                opencv::imgproc::INTER_NEAREST,
                opencv::core::BORDER_REPLICATE,
                Scalar::default(),
            )
            .expect("shift");
            opencv::imgcodecs::imwrite(&path, &out, &opencv::core::Vector::new()).expect("write");
        }
        let cal = rectified_calibration_right_cx_moved(&rig, f64::from(shift));
        std::fs::write(tmp.path().join("calib.toml"), cal.to_toml_string()).expect("write");
        let result = run(&opts(tmp.path(), mode)).expect("run");
        assert_eq!(result.camera.doffs_px, f64::from(shift));
        let lost = result
            .frames
            .iter()
            .filter(|f| f.report.status == FrameStatus::Lost)
            .count();
        assert!(lost == 0, "{mode:?}, shift {shift} px: {lost} frames lost");
        let est: Vec<_> = result.poses_mm().iter().map(to_metres).collect();
        let e = evaluate(&est, &truth(tmp.path()));
        assert!(
            e.ate_pct_of_path <= 0.5 && (e.ate_pct_of_path - base.ate_pct_of_path).abs() <= 0.15,
            "{mode:?}, shift {shift} px: ATE {:.3} % of the path, unshifted {:.3} %",
            e.ate_pct_of_path,
            base.ate_pct_of_path
        );
    }
}

/// With the disparity-offset estimate on, a rendered sequence (exact calibration, offset 0)
/// keeps an offset near 0 (or none is used) and its accuracy (issue 11).
#[test]
fn issue_11_offset_estimate_keeps_an_exact_calibration() {
    let dir = sequence();
    let mut opts = options(dir);
    opts.params.stereo.estimate_disparity_offset = true;
    let result = run(&opts).expect("run");
    let e = result.offset_estimate.as_ref().expect("an estimate was tried");
    assert!(
        result.camera.doffs_px.abs() <= 0.2,
        "doffs {} from {e:?}",
        result.camera.doffs_px
    );
    let est: Vec<_> = result.poses_mm().iter().map(to_metres).collect();
    let ate = evaluate(&est, &truth(dir));
    assert!(
        ate.ate_pct_of_path <= 0.5,
        "ATE {:.2} % with {e:?}",
        ate.ate_pct_of_path
    );
}

/// The CLI writes every output: the trajectory (one line per frame), the map, the pictures
/// and a summary with the ground-truth figures.
#[test]
fn cli_writes_trajectory_map_pictures_and_summary() {
    let dir = sequence();
    let out = tempfile::tempdir().expect("temp dir");
    let o = out.path();
    let args = Args {
        format: stereo_slam::output::TrajectoryFormat::Kitti,
        map: Some(o.join("map.ply")),
        topdown: Some(o.join("map.png")),
        gt: Some(dir.join("poses.txt")),
        max_frames: Some(12),
        ..cli_args(dir, dir.join("calib.txt"), o.join("traj.txt"))
    };
    let s = run_args(&args).expect("run");
    assert_eq!(s.frames, 12);
    let traj = std::fs::read_to_string(o.join("traj.txt")).expect("trajectory");
    assert_eq!(traj.lines().count(), 12);
    assert!(
        traj.lines().all(|l| l.split_whitespace().count() == 12),
        "KITTI lines of 12 numbers"
    );
    let ply = std::fs::read_to_string(o.join("map.ply")).expect("ply");
    assert!(ply.contains(&format!("element vertex {}", s.map_points)) && s.map_points > 100);
    for png in ["map.png", "trajectory_vs_gt.png"] {
        let img =
            opencv::imgcodecs::imread(o.join(png).display().to_string(), opencv::imgcodecs::IMREAD_COLOR)
                .expect("read png");
        assert!(img.rows() > 100, "{png} is an image");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(o.join("summary.json")).expect("summary"))
            .expect("json");
    assert_eq!(json["tool"], "stereo-slam");
    assert_eq!(json["schema"], 1);
    assert_eq!(json["inliers_per_frame"].as_array().map(Vec::len), Some(12));
    assert!(json["ground_truth"]["ate_rmse_m"].as_f64().is_some());
    assert!(json["keyframes"].as_u64().unwrap_or(0) >= 1);
}

/// A camera that does not move: the same frame with fresh sensor noise each time.
#[test]
fn a_still_camera_stays_still() {
    let src = sequence();
    let dir = tempfile::tempdir().expect("temp dir");
    let d = dir.path();
    copy_dir(src, d);
    let (l0, r0) = (d.join("image_l/000000.png"), d.join("image_r/000000.png"));
    let left = opencv::imgcodecs::imread(l0.display().to_string(), 0).expect("read");
    let right = opencv::imgcodecs::imread(r0.display().to_string(), 0).expect("read");
    opencv::core::set_rng_seed(7).expect("seed");
    for i in 1..20 {
        for (img, side) in [(&left, "image_l"), (&right, "image_r")] {
            let mut noise = Mat::new_rows_cols_with_default(
                img.rows(),
                img.cols(),
                opencv::core::CV_16SC1,
                Scalar::all(0.0),
            )
            .expect("mat");
            opencv::core::randn(&mut noise, &Scalar::all(0.0), &Scalar::all(2.0)).expect("randn");
            let mut wide = Mat::default();
            img.convert_to(&mut wide, opencv::core::CV_16SC1, 1.0, 0.0)
                .expect("convert");
            let mut sum = Mat::default();
            opencv::core::add(&wide, &noise, &mut sum, &Mat::default(), -1).expect("add");
            let mut out = Mat::default();
            sum.convert_to(&mut out, CV_8UC1, 1.0, 0.0).expect("convert");
            opencv::imgcodecs::imwrite(
                d.join(side).join(format!("{i:06}.png")).display().to_string(),
                &out,
                &opencv::core::Vector::new(),
            )
            .expect("write");
        }
    }
    for i in 20..30 {
        std::fs::remove_file(d.join(format!("image_l/{i:06}.png"))).expect("rm");
        std::fs::remove_file(d.join(format!("image_r/{i:06}.png"))).expect("rm");
    }
    let result = run(&options(d)).expect("run");
    let poses = result.poses_mm();
    assert_eq!(poses.len(), 20);
    let drift_mm = poses
        .iter()
        .map(|p| p.translation.vector.norm())
        .fold(0.0, f64::max);
    let rot_deg = poses
        .iter()
        .map(|p| p.rotation.angle().to_degrees())
        .fold(0.0, f64::max);
    assert!(drift_mm < 10.0, "drift {drift_mm:.2} mm");
    assert!(rot_deg < 0.1, "rotation {rot_deg:.3} deg");
}

/// Ten black frames in the middle: lost there, bridged by the motion model, tracking again
/// after them, and the summary says so.
#[test]
fn black_frames_are_reported_lost_and_tracking_recovers() {
    let src = sequence();
    let dir = tempfile::tempdir().expect("temp dir");
    let d = dir.path();
    copy_dir(src, d);
    let black = Mat::new_rows_cols_with_default(360, 480, CV_8UC1, Scalar::all(0.0)).expect("mat");
    for i in 10..20 {
        for side in ["image_l", "image_r"] {
            opencv::imgcodecs::imwrite(
                d.join(side).join(format!("{i:06}.png")).display().to_string(),
                &black,
                &opencv::core::Vector::new(),
            )
            .expect("write");
        }
    }
    let result = run(&options(d)).expect("run");
    let lost: Vec<usize> = result
        .frames
        .iter()
        .filter(|f| f.report.status == FrameStatus::Lost)
        .map(|f| f.report.index)
        .collect();
    assert_eq!(lost, (10..20).collect::<Vec<_>>());
    let events = &result.tracker.events;
    assert_eq!(events.len(), 1, "{events:?}");
    assert_eq!((events[0].first_lost_frame, events[0].last_lost_frame), (10, 19));
    assert_eq!(events[0].recovered_at, Some(20));
    assert!(result.frames[20..]
        .iter()
        .all(|f| f.report.status != FrameStatus::Lost));
    // After recovery the poses are right again.
    let est: Vec<_> = result.poses_mm().iter().map(to_metres).collect();
    let gt = truth(d);
    let e = evaluate(&est[20..], &gt[20..]);
    assert!(e.ate_rmse_m < 0.02, "after recovery ATE {:.3} m", e.ate_rmse_m);
    let s = stereo_slam::cli::summarise(&options(d), &result, None);
    let json = serde_json::to_value(&s).expect("json");
    assert_eq!(json["frames_lost"].as_array().map(Vec::len), Some(10));
    assert!(json["loss_events"][0]["how"].as_str().is_some());
}

fn error_of(dir: &Path) -> String {
    match run(&options(dir)) {
        Ok(_) => panic!("expected an error"),
        Err(e) => format!("{:#}", anyhow::Error::from(e)),
    }
}

fn small_copy(n: usize) -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("temp dir");
    let d = dir.path();
    copy_dir(sequence(), d);
    for i in n..30 {
        std::fs::remove_file(d.join(format!("image_l/{i:06}.png"))).expect("rm");
        std::fs::remove_file(d.join(format!("image_r/{i:06}.png"))).expect("rm");
    }
    dir
}

#[test]
fn left_and_right_counts_that_differ_name_the_frame() {
    let dir = small_copy(6);
    std::fs::remove_file(dir.path().join("image_r/000004.png")).expect("rm");
    let e = error_of(dir.path());
    assert!(e.contains("000004"), "{e}");
}

#[test]
fn a_missing_frame_is_named() {
    let dir = small_copy(6);
    for side in ["image_l", "image_r"] {
        std::fs::remove_file(dir.path().join(side).join("000003.png")).expect("rm");
    }
    let e = error_of(dir.path());
    assert!(
        e.contains("000002") && e.contains("000004") && e.contains("missing"),
        "{e}"
    );
}

#[test]
fn an_image_of_the_wrong_size_is_named() {
    let dir = small_copy(6);
    let small = Mat::new_rows_cols_with_default(200, 300, CV_8UC1, Scalar::all(90.0)).expect("mat");
    opencv::imgcodecs::imwrite(
        dir.path().join("image_l/000003.png").display().to_string(),
        &small,
        &opencv::core::Vector::new(),
    )
    .expect("write");
    let e = error_of(dir.path());
    assert!(e.contains("000003") && e.contains("300x200"), "{e}");
}

#[test]
fn a_calibration_for_another_image_size_is_refused() {
    let dir = small_copy(4);
    let p = dir.path().join("calib.toml");
    let text = std::fs::read_to_string(&p)
        .expect("calib")
        .replace("width = 480, height = 360", "width = 640, height = 480");
    std::fs::write(&p, text).expect("write");
    let e = error_of(dir.path());
    assert!(
        e.contains("640x480") && e.contains("480x360") && e.contains("000000"),
        "{e}"
    );
}

/// A KITTI `calib.txt` states no image size, so it takes the images': one made for 1241x376
/// images (principal point at 607, 185) is refused on the 480x360 frames, naming the frame.
#[test]
fn a_kitti_calibration_for_larger_images_is_refused() {
    let dir = small_copy(4);
    let p = dir.path().join("calib.txt");
    let row = |tx: &str| format!("7.188560e+02 0 6.071928e+02 {tx} 0 7.188560e+02 1.852157e+02 0 0 0 1 0");
    std::fs::write(&p, format!("{}\n{}", row("0"), row("-3.861448e+02"))).expect("write");
    let mut opts = options(dir.path());
    opts.calib = vec![p];
    let e = match run(&opts) {
        Ok(_) => panic!("expected an error"),
        Err(e) => format!("{:#}", anyhow::Error::from(e)),
    };
    assert!(
        e.contains("calib.txt")
            && e.contains("principal point")
            && e.contains("480x360")
            && e.contains("000000"),
        "{e}"
    );
}

/// The shared KITTI clip (51 frames, about 52 m): a regression bound on the figure
/// docs/stereo-slam.md reports (0.76 %; the issue's target is 0.5 %, not met yet).
#[test]
fn kitti_clip_ate_regression_bound() {
    let Some(seq) = stereo_cv::testdata::require("sequences/kitti-clip-a") else {
        return;
    };
    let opts = RunOptions {
        input: StereoInput::Images {
            left: seq.join("image_l/*.png").display().to_string(),
            right: seq.join("image_r/*.png").display().to_string(),
        },
        calib: vec![seq.join("calib.txt")],
        ..options(&PathBuf::from("."))
    };
    let result = run(&opts).expect("run");
    let est: Vec<_> = result.poses_mm().iter().map(to_metres).collect();
    let gt: Vec<_> = read_trajectory(&seq.join("poses.txt"))
        .expect("gt")
        .iter()
        .map(|p| p.t_world_cam_m)
        .collect();
    let e = evaluate(&est, &gt);
    assert_eq!(est.len(), 51);
    // The calibration check finds far points below zero and raises the offset (a lower
    // bound of the ~1.25 px the ground truth asks for).
    let c = result.offset_correction.as_ref().expect("checked");
    assert!(c.applied, "{c:?}");
    assert!(
        (0.3..=1.5).contains(&result.camera.doffs_px),
        "offset {}",
        result.camera.doffs_px
    );
    assert!(
        e.ate_pct_of_path < 1.0,
        "ATE {:.3} m = {:.2} % of {:.1} m",
        e.ate_rmse_m,
        e.ate_pct_of_path,
        e.path_length_m
    );
    // The windowed adjustment of the last 3 keyframes (off by default) lowers it (0.76 ->
    // 0.60 % when it was added); one keyframe pose per window is moved, every frame tracked.
    let mut with_ba = opts.clone();
    with_ba.params.tracking.ba_keyframes = 3;
    let r = run(&with_ba).expect("run");
    assert!(r.frames.iter().all(|f| f.report.status != FrameStatus::Lost));
    let est: Vec<_> = r.poses_mm().iter().map(to_metres).collect();
    let b = evaluate(&est, &gt);
    assert!(
        b.ate_pct_of_path < e.ate_pct_of_path - 0.08,
        "with the adjustment {:.3} %, without {:.3} %",
        b.ate_pct_of_path,
        e.ate_pct_of_path
    );
}

/// The KITTI clip's second frame moves about 1 m, beyond the guided search of the
/// constant-velocity guess (still unknown there): it is found by relocalisation, whose
/// brute-force matches are 60 % outliers. With the tracking RANSAC's 200 iterations it found
/// too few inliers at some offsets (0.30, 0.45, 0.75 px, 4 of 32 offsets in 0-1.5 px): frames
/// 1-31 were lost and the map restarted (ATE 18.8 %). `reloc_ransac_iterations` (2000) is
/// what a relocalisation draws.
#[test]
fn issue_11_the_second_kitti_frame_is_relocalised_at_every_offset() {
    let Some(seq) = stereo_cv::testdata::require("sequences/kitti-clip-a") else {
        return;
    };
    for offset_px in [0.30, 0.45, 0.75] {
        let mut params = SlamParams::default();
        params.stereo.disparity_offset_px = offset_px;
        // The offset as given, not the check's correction of it.
        params.stereo.below_zero_correction = false;
        let opts = RunOptions {
            input: StereoInput::Images {
                left: seq.join("image_l/*.png").display().to_string(),
                right: seq.join("image_r/*.png").display().to_string(),
            },
            calib: vec![seq.join("calib.txt")],
            params,
            max_frames: Some(4),
            ..options(&PathBuf::from("."))
        };
        let result = run(&opts).expect("run");
        let status: Vec<FrameStatus> = result.frames.iter().map(|f| f.report.status).collect();
        assert!(
            !status.contains(&FrameStatus::Lost),
            "offset {offset_px} px: {status:?}"
        );
    }
}

/// Issue 10, item 8: a non-UTF-8 path. `--calib` and `-o` (only opened) take it; `--left`,
/// `--right` and `--sbs` (folders, globs or videos: glob patterns must be UTF-8) refuse it
/// naming the argument.
#[cfg(unix)]
#[test]
fn issue_10_non_utf8_paths_are_taken_or_refused_by_name() {
    use std::ffi::OsStr;
    use std::os::unix::ffi::OsStrExt;
    let dir = small_copy(4);
    let d = dir.path();
    let calib = d.join(OsStr::from_bytes(b"calib-\xff.txt"));
    std::fs::copy(d.join("calib.txt"), &calib).expect("copy");
    let traj = d.join(OsStr::from_bytes(b"traj-\xff.txt"));
    let tool = || std::process::Command::new(env!("CARGO_BIN_EXE_stereo-slam"));
    let o = tool()
        .arg("--left")
        .arg(d.join("image_l"))
        .arg("--right")
        .arg(d.join("image_r"))
        .arg("--calib")
        .arg(&calib)
        .arg("-o")
        .arg(&traj)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read_to_string(&traj)
            .expect("trajectory")
            .lines()
            .filter(|l| !l.starts_with('#'))
            .count(),
        4
    );

    let odd = d.join(OsStr::from_bytes(b"\xff"));
    for flag in ["--left", "--right", "--sbs"] {
        let mut c = tool();
        match flag {
            "--left" => c.arg("--left").arg(&odd).arg("--right").arg(d.join("image_r")),
            "--right" => c.arg("--left").arg(d.join("image_l")).arg("--right").arg(&odd),
            _ => c.arg("--sbs").arg(&odd).args(["--layout", "l.toml"]),
        };
        let o = c
            .arg("--calib")
            .arg(&calib)
            .arg("-o")
            .arg(d.join("t2.txt"))
            .output()
            .expect("run");
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(
            err.contains(&format!("'{flag} <"))
                && err.contains("not valid UTF-8; glob patterns and video names must be UTF-8"),
            "{err}"
        );
    }
}
