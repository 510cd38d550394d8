//! Issue 12: "a user who boxes the jaw pivot gets the pivot". The first box is centred on the
//! rendered forceps' hinge (the jaws' pivot) instead of the tip; `point_x, point_y`, the
//! user's point as the tracker follows it, must stay on the hinge in every frame.
//!
//! Measured with the release build on three seeds (30-40 frames at half size, px at that
//! size): seed 3, median 1.0 and worst 1.9; seed 7, 2.1 and 7.0; seed 11, 4.8 and 6.1. The tip
//! columns, moved by the first frame's tip offset, were 12-58 px off the hinge (median).
#![allow(clippy::unwrap_used)]

mod common;

use common::*;

const SCALE: f64 = 0.5;
/// Median distance from the true hinge: 12 px at full size.
const MAX_MEDIAN_PX: f64 = 12.0 * SCALE;
/// Worst frame: 20 px at full size.
const MAX_WORST_PX: f64 = 20.0 * SCALE;

fn point_follows_the_hinge(seed: u64) {
    let dir = tempfile::tempdir().unwrap();
    let scene = stereo_synth::video::VideoScene {
        frames: 30,
        scale: SCALE,
        ..Default::default()
    };
    let (truth, rows) = track_rendered_video(dir.path(), &scene, seed, |t| (t.hinge_px.x, t.hinge_px.y));
    let errors: Vec<f64> = rows
        .iter()
        .zip(&truth)
        .map(|(r, t)| match (r.f("point_x"), r.f("point_y")) {
            (Some(u), Some(v)) => (u - t.hinge_px.x).hypot(v - t.hinge_px.y),
            _ => f64::INFINITY,
        })
        .collect();
    let worst = errors.iter().copied().fold(0.0, f64::max);
    let med = median(errors);
    assert!(
        med <= MAX_MEDIAN_PX && worst <= MAX_WORST_PX,
        "seed {seed}: point off the hinge by {med:.1} px (median), {worst:.1} px (worst)"
    );
}

#[test]
fn the_point_the_user_boxed_is_followed_seed_7() {
    point_follows_the_hinge(7);
}

#[test]
fn the_point_the_user_boxed_is_followed_seed_11() {
    point_follows_the_hinge(11);
}
