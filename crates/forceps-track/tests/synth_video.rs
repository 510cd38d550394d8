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
