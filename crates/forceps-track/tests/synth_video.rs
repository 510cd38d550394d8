//! End to end on a video rendered by `stereo-synth` (a forceps moving over tissue, known
//! truth), at half size: the box centre stays on the tip and the tip depth is right.
//!
//! The first box is the one a user draws around the tip: the size of the renderer's
//! first-frame jaw box, centred on the first frame's true tip (only frame 0's truth is used
//! to start; every later frame is compared with the truth).
#![allow(clippy::unwrap_used)]

mod common;

use common::*;

/// Fraction of frames whose box centre must be near the tip.
const MIN_NEAR_FRACTION: f64 = 0.95;
/// "Near": 10 px at full size; the video is rendered at `SCALE`, so 10 * SCALE px.
const NEAR_PX_FULL: f64 = 10.0;
const SCALE: f64 = 0.5;
/// Median relative error of the tip depth.
const MAX_MEDIAN_DEPTH_ERR: f64 = 0.03;

#[test]
fn box_stays_on_the_tip_and_depth_is_right_on_a_rendered_video() {
    let dir = tempfile::tempdir().unwrap();
    let scene = stereo_synth::video::VideoScene {
        frames: 40,
        scale: SCALE,
        ..Default::default()
    };
    let (truth, rows) = track_rendered_video(dir.path(), &scene, 7, |t| (t.tip_px.x, t.tip_px.y));
    let near_px = NEAR_PX_FULL * SCALE;
    let (mut near, mut depth_err, mut tip_err) = (0usize, Vec::new(), Vec::new());
    for (r, t) in rows.iter().zip(&truth) {
        let (x, y, bw, bh) = (
            r.f("box_x").unwrap(),
            r.f("box_y").unwrap(),
            r.f("box_w").unwrap(),
            r.f("box_h").unwrap(),
        );
        let (cu, cv) = (x + bw / 2.0 - 0.5, y + bh / 2.0 - 0.5);
        if (cu - t.tip_px.x).hypot(cv - t.tip_px.y) <= near_px {
            near += 1;
        }
        if let Some(z) = r.f("z_mm") {
            depth_err.push((z - t.tip_mm.z).abs() / t.tip_mm.z);
        }
        if let (Some(u), Some(v)) = (r.f("tip_x"), r.f("tip_y")) {
            tip_err.push((u - t.tip_px.x).hypot(v - t.tip_px.y));
        }
    }
    let frac = near as f64 / rows.len() as f64;
    let med = median(depth_err.clone());
    eprintln!(
        "near {frac:.3}, median depth error {med:.4}, median tip error {:.2} px",
        median(tip_err)
    );
    assert!(
        frac >= MIN_NEAR_FRACTION,
        "box centre near the tip in {frac:.3} of frames"
    );
    assert!(depth_err.len() >= rows.len() * 95 / 100);
    assert!(med <= MAX_MEDIAN_DEPTH_ERR, "median depth error {med:.4}");
}

/// A loose first box (1.9 times the jaws' size, as large as fits centred on the tip of this
/// seed) gives a window longer than
/// `matcher.max_window_px`: its strip is matched at a lower resolution, and the tip found on
/// that disparity (at full resolution, with the view's colours) stays on the true tip.
#[test]
fn a_loose_box_is_matched_at_a_lower_resolution_and_the_tip_stays_right() {
    let dir = tempfile::tempdir().unwrap();
    let scene = stereo_synth::video::VideoScene {
        frames: 40,
        scale: SCALE,
        ..Default::default()
    };
    let (truth, rows) = track_rendered_video_boxed(dir.path(), &scene, 7, |t| (t.tip_px.x, t.tip_px.y), 1.9);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("track.json")).unwrap()).unwrap();
    let coarse = summary["coarse_measurements"].as_u64().unwrap();
    let lowest = summary["lowest_match_scale"].as_f64().unwrap();
    let near_px = NEAR_PX_FULL * SCALE;
    let mut tip_err = Vec::new();
    let mut depth_err = Vec::new();
    for (r, t) in rows.iter().zip(&truth) {
        let e = match (r.f("tip_x"), r.f("tip_y")) {
            (Some(u), Some(v)) => (u - t.tip_px.x).hypot(v - t.tip_px.y),
            _ => f64::INFINITY,
        };
        tip_err.push(e);
        if let Some(z) = r.f("z_mm") {
            depth_err.push((z - t.tip_mm.z).abs() / t.tip_mm.z);
        }
    }
    let near = tip_err.iter().filter(|e| **e <= near_px).count() as f64 / rows.len() as f64;
    let med = median(depth_err);
    eprintln!("coarse {coarse} measurements in {} frames, lowest scale {lowest}, tip near {near:.3}, median depth error {med:.4}", rows.len());
    assert!(
        coarse as usize >= rows.len() / 2,
        "only {coarse} windows matched at a lower resolution"
    );
    assert!((0.5..1.0).contains(&lowest), "lowest scale {lowest}");
    assert!(
        near >= MIN_NEAR_FRACTION,
        "tip near the true tip in {near:.3} of frames"
    );
    // (the same box at full resolution, `matcher.max_window_px = 0`: 2.96 %, the tip near
    // in every frame; here 3.03 % and 0.975: the loose box, not the resolution, costs depth)
    assert!(med <= 0.035, "median depth error {med:.4}");
}
