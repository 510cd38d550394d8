//! Issue 12: a small box drawn on the tip of a larger instrument (`measure.min_window_frac`,
//! `measure.small_box_ratio`). With the box's own window (1.25 times a box inside the
//! instrument's outline) the tip rule loses the tip as soon as the instrument moves; the tool
//! must see that the box lies inside the instrument and measure in a larger window.
//!
//! Measured with the release build, half size, 30 frames, a 30 px box (60 px at full size)
//! centred on the first true tip, tip within 5 px (10 px at full size): seeds 2, 3, 5 and 7
//! gave 56.7, 96.7, 76.7 and 100 % (13.3, 6.7, 20 and 13.3 % without the larger window).
#![allow(clippy::unwrap_used)]

mod common;

use common::*;

const SCALE: f64 = 0.5;
const SIDE_PX: f64 = 30.0;
const NEAR_PX: f64 = 10.0 * SCALE;

/// The share of frames with the tip within `NEAR_PX`, and `small_box` of the summary.
fn small_box_run(
    dir: &std::path::Path,
    truth: &[stereo_synth::video::FrameTruth],
    name: &str,
    extra: &[&str],
) -> (f64, bool) {
    let (u, v) = (truth[0].tip_px.x, truth[0].tip_px.y);
    let x = (u + 0.5 - SIDE_PX / 2.0).round();
    let y = (v + 0.5 - SIDE_PX / 2.0).round();
    let bbox = format!("{x},{y},{SIDE_PX},{SIDE_PX}");
    let rows = track_render(dir, &bbox, name, extra);
    let near = near_share(&rows, truth, NEAR_PX);
    let text = std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap();
    let summary: serde_json::Value = serde_json::from_str(&text).unwrap();
    (near, summary["small_box"].as_bool().unwrap())
}

#[test]
fn a_box_inside_the_instrument_is_measured_in_a_larger_window() {
    let mut report = Vec::new();
    for seed in [2, 3] {
        let dir = tempfile::tempdir().unwrap();
        let scene = stereo_synth::video::VideoScene {
            frames: 30,
            scale: SCALE,
            ..Default::default()
        };
        let truth = stereo_synth::video::write_video(dir.path(), &scene, seed).unwrap();
        let (near, small) = small_box_run(dir.path(), &truth, "track", &[]);
        // The same run without the larger window: the shipped set with `min_window_frac = 0`.
        let shipped = include_str!("../../../configs/forceps-default.toml");
        let off = shipped.replace("\nmin_window_frac = 0.3", "\nmin_window_frac = 0.0");
        assert_ne!(off, shipped);
        let params = dir.path().join("off.toml");
        std::fs::write(&params, off).unwrap();
        let (near_off, small_off) = small_box_run(
            dir.path(),
            &truth,
            "off",
            &["--track-params", params.to_str().unwrap()],
        );
        report.push(format!(
            "seed {seed}: tip within {NEAR_PX} px in {:.1} % of frames ({:.1} % without the larger window)",
            100.0 * near,
            100.0 * near_off
        ));
        assert!(
            small && !small_off,
            "seed {seed}: small_box {small} / {small_off}"
        );
        assert!(near >= 0.5 && near > near_off + 0.3, "{}", report.join("; "));
    }
    println!("{}", report.join("\n"));
}
