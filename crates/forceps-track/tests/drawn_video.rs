//! End to end on a side-by-side video drawn in the test (see `common::draw_video`): the box
//! follows the tip, the tip depth is right, the outputs exist.

#![allow(clippy::unwrap_used)]

mod common;

use common::*;

/// Fraction of frames whose box centre must be near the tip.
const MIN_NEAR_FRACTION: f64 = 0.95;
/// "Near": 10 px at full size (scaled with the video).
const NEAR_PX_FULL: f64 = 10.0;
/// Median relative depth error.
const MAX_MEDIAN_DEPTH_ERR: f64 = 0.03;
/// Median relative error of the depth against the axis of a round rod as wide as the drawn
/// one (`tip.depth_on_axis`): the drawn rod's surface is 1.6 % nearer at half size.
const MAX_MEDIAN_AXIS_ERR: f64 = 0.006;

#[test]
fn box_follows_the_tip_and_depth_is_right() {
    let dir = tempfile::tempdir().unwrap();
    let v = draw_video(dir.path(), 40, 0.5);
    let csv = dir.path().join("track.csv");
    let annotated = dir.path().join("annotated.mp4");
    let (comments, rows) = track_drawn(&v, &csv, &["--annotated", annotated.to_str().unwrap()]);
    assert_eq!(rows.len(), v.truth.len());
    assert!(comments.iter().any(|c| c.contains("depth in mm")), "{comments:?}");
    let near_px = NEAR_PX_FULL * v.scale;
    let mut near = 0;
    let mut depth_err = Vec::new();
    let mut axis_err = Vec::new();
    let mut tip_err = Vec::new();
    for (r, t) in rows.iter().zip(&v.truth) {
        let (bx, by, bw, bh) = (
            r.f("box_x").unwrap(),
            r.f("box_y").unwrap(),
            r.f("box_w").unwrap(),
            r.f("box_h").unwrap(),
        );
        let (cu, cv) = (bx + bw / 2.0 - 0.5, by + bh / 2.0 - 0.5);
        if (cu - t.tip_u).hypot(cv - t.tip_v) <= near_px {
            near += 1;
        }
        if let Some(z) = r.f("depth_mm") {
            depth_err.push((z - t.depth_mm).abs() / t.depth_mm);
            let axis = t.axis_depth_mm(v.focal_px);
            axis_err.push((z - axis).abs() / axis);
        }
        if let (Some(u), Some(vv)) = (r.f("tip_x"), r.f("tip_y")) {
            tip_err.push((u - t.tip_u).hypot(vv - t.tip_v));
        }
    }
    let frac = f64::from(near) / rows.len() as f64;
    assert!(
        frac >= MIN_NEAR_FRACTION,
        "box centre near the tip in {frac:.3} of frames"
    );
    assert!(
        depth_err.len() >= rows.len() * 95 / 100,
        "depth in {} of {} frames",
        depth_err.len(),
        rows.len()
    );
    let med = median(depth_err);
    assert!(med <= MAX_MEDIAN_DEPTH_ERR, "median depth error {med:.4}");
    let axis_med = median(axis_err);
    assert!(
        axis_med <= MAX_MEDIAN_AXIS_ERR,
        "median error against the axis {axis_med:.4}"
    );
    let tip_med = median(tip_err);
    eprintln!(
        "near {frac:.3}, median depth error {med:.4} (against the axis {axis_med:.4}), median tip error {tip_med:.2} px"
    );
    assert!(tip_med <= near_px, "median tip error {tip_med:.2} px");
    assert!(annotated.is_file());
    assert!(dir.path().join("track.json").is_file());
    assert!(dir.path().join("track.depth.png").is_file());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("track.json")).unwrap()).unwrap();
    assert_eq!(summary["frames"], 40);
    assert_eq!(summary["depth_units"], "mm");
    keep_outputs(dir.path());
}

/// With `FORCEPS_TEST_OUT=DIR`, copy the outputs there to look at them.
fn keep_outputs(dir: &std::path::Path) {
    if let Some(out) = std::env::var_os("FORCEPS_TEST_OUT") {
        std::fs::create_dir_all(&out).unwrap();
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, std::path::Path::new(&out).join(p.file_name().unwrap())).unwrap();
        }
    }
}

#[test]
fn calibration_file_gives_metric_3d() {
    use camera_model::nalgebra::{Matrix3, Vector3};
    use camera_model::{Calibration, CameraModel, Distortion, ImageSize, Intrinsics, StereoRig};
    let dir = tempfile::tempdir().unwrap();
    let v = draw_video(dir.path(), 12, 0.5);
    let size = ImageSize {
        width: 600,
        height: 375,
    };
    let k = Intrinsics::new(v.focal_px, v.focal_px, 299.5, 187.0).unwrap();
    let cam = CameraModel::new(size, k, Distortion::none());
    let rig = StereoRig {
        left: cam.clone(),
        right: cam,
        r_right_left: Matrix3::identity(),
        t_right_left_mm: Vector3::new(-BASELINE_MM, 0.0, 0.0),
    };
    let calib = dir.path().join("calib.toml");
    std::fs::write(
        &calib,
        Calibration {
            rig,
            rectification: None,
        }
        .to_toml_string(),
    )
    .unwrap();
    let csv = dir.path().join("c.csv");
    let (ok, err) = run_tool(&[
        "--video",
        v.video.to_str().unwrap(),
        "--layout",
        v.layout.to_str().unwrap(),
        "--bbox",
        &v.bbox,
        "--calib",
        calib.to_str().unwrap(),
        "--smooth",
        "-o",
        csv.to_str().unwrap(),
        "-q",
    ]);
    assert!(ok, "{err}");
    let (comments, rows) = read_csv(&csv);
    assert!(
        comments.iter().any(|c| c.contains("from the calibration")),
        "{comments:?}"
    );
    assert!(comments.iter().any(|c| c.contains("alpha-beta")), "{comments:?}");
    let errs: Vec<f64> = rows
        .iter()
        .zip(&v.truth)
        .filter_map(|(r, t)| r.f("z_mm").map(|z| (z - t.depth_mm).abs() / t.depth_mm))
        .collect();
    assert!(errs.len() >= 11);
    let med = median(errs);
    assert!(
        med <= MAX_MEDIAN_DEPTH_ERR,
        "median depth error {med:.4}; {comments:?}"
    );
    // X from Q: (u - cx) * Z / f at the tip.
    for r in &rows {
        let (u, x, z) = (r.f("tip_x").unwrap(), r.f("x_mm").unwrap(), r.f("z_mm").unwrap());
        assert!((x - (u - 299.5) * z / v.focal_px).abs() < 0.05, "{x} vs {u}, {z}");
    }
}

#[test]
fn instrument_leaving_the_view_is_lost_then_reacquired() {
    let dir = tempfile::tempdir().unwrap();
    let hidden = 14..18;
    let v = draw_video_hiding(dir.path(), 30, 0.5, hidden.clone());
    let (_, rows) = track_drawn(&v, &dir.path().join("h.csv"), &[]);
    let status: Vec<String> = rows.iter().map(|r| r.s("status")).collect();
    eprintln!("statuses: {status:?}");
    // While the instrument is away no frame is "tracked" (the first is suspect, then lost)...
    for i in hidden.clone() {
        assert!(
            status[i] == "suspect" || status[i] == "lost",
            "frame {i}: {status:?}"
        );
        if status[i] == "lost" {
            assert!(rows[i].f("depth_mm").is_none() && rows[i].f("box_x").is_none());
        }
    }
    assert!(hidden.clone().any(|i| status[i] == "lost"), "{status:?}");
    // ...and once it is back it is found again and followed to the end.
    let back = status.iter().skip(hidden.end).position(|s| s == "reacquired");
    assert!(back.is_some_and(|k| k <= 3), "{status:?}");
    let near_px = NEAR_PX_FULL * v.scale;
    for (i, (r, t)) in rows.iter().zip(&v.truth).enumerate().skip(hidden.end + 4) {
        let (cu, cv) = (
            r.f("box_x").unwrap() + r.f("box_w").unwrap() / 2.0 - 0.5,
            r.f("box_y").unwrap() + r.f("box_h").unwrap() / 2.0 - 0.5,
        );
        assert!(
            (cu - t.tip_u).hypot(cv - t.tip_v) <= near_px,
            "frame {i} after the return: {status:?}"
        );
    }
}

/// An instrument that recedes to half its disparity (twice its depth) while its image
/// shrinks with it: the tip and its depth follow. (The drawn video above changes its
/// disparity by 15 % and keeps the rod's image the same size.)
#[test]
fn tip_and_depth_follow_a_receding_instrument() {
    let dir = tempfile::tempdir().unwrap();
    let frames = 30;
    let v = draw_receding_video(dir.path(), frames, 0.5, 0.5);
    let (_, rows) = track_drawn(&v, &dir.path().join("r.csv"), &[]);
    assert_eq!(rows.len(), frames);
    let near_px = NEAR_PX_FULL * v.scale;
    let (mut near, mut tip_err, mut axis_err) = (0, Vec::new(), Vec::new());
    for (r, t) in rows.iter().zip(&v.truth) {
        if let (Some(u), Some(vv)) = (r.f("tip_x"), r.f("tip_y")) {
            let e = (u - t.tip_u).hypot(vv - t.tip_v);
            near += usize::from(e <= near_px);
            tip_err.push(e);
        }
        if let Some(z) = r.f("depth_mm") {
            // A round rod as wide as the drawn one, whose radius shrinks with the image.
            let axis = t.axis_depth_mm(v.focal_px);
            axis_err.push((z - axis).abs() / axis);
        }
    }
    let frac = near as f64 / frames as f64;
    let (tip_med, axis_med) = (median(tip_err), median(axis_err.clone()));
    eprintln!("receding: tip within {near_px} px in {frac:.3} of frames, median {tip_med:.2} px; depth against the axis {axis_med:.4}");
    assert!(frac >= MIN_NEAR_FRACTION, "tip near in {frac:.3} of frames");
    assert!(
        axis_err.len() >= frames * 95 / 100,
        "depth in {} frames",
        axis_err.len()
    );
    // 1 px of disparity is 8 % of the depth on the last frame (12 px at half size).
    assert!(axis_med <= 0.015, "median depth error {axis_med:.4}");
}
