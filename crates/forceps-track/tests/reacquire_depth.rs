//! Issue 12: a re-acquisition at another depth is refused (`health.reacquire_depth_frames`).
//!
//! A half-size video rendered by `stereo-synth` with a second instrument crossing the view
//! in front of a hook (the nuisances that `bench/sweep.py` draws for hook seed 16: smoke, a
//! blood tint, highlights). The crossing instrument hides the hook's tip and the tracker is
//! lost; the template search then finds the crossing instrument's shaft, 40 % nearer in
//! disparity, as well as the hook. Tracked twice from the same first box, with the shipped set
//! and with the depth check off (`reacquire_depth_frames = 0`): the shipped run must come back
//! to the hook, and keep the tip near the truth in clearly more frames. This is one video, a
//! regression test of the mechanism; the distribution over seeds and kinds is the sweep's
//! (`docs/forceps-track.md`, "Tracking health").

#![allow(clippy::unwrap_used)]

mod common;

use common::*;
use stereo_synth::forceps::{InstrumentKind, ShaftFinish};
use stereo_synth::video::{Nuisances, VideoScene};

const FRAMES: usize = 40;
const SCALE: f64 = 0.5;
/// 10 px at full size.
const NEAR_PX: f64 = 10.0 * SCALE;
/// The shipped run keeps the tip near the truth in at least this share of the frames more.
const MIN_GAIN: f64 = 0.2;

#[test]
fn a_lost_instrument_is_not_reacquired_on_one_at_another_depth() {
    let dir = tempfile::tempdir().unwrap();
    let scene = VideoScene {
        frames: FRAMES,
        scale: SCALE,
        instrument: InstrumentKind::Hook,
        finish: ShaftFinish::BrightMetal,
        nuisances: Nuisances {
            smoke: 0.21,
            blood_tint: 0.66,
            specular_gain: 2.416,
            crossings: 1.0,
            ..Nuisances::default()
        },
        ..VideoScene::default()
    };
    let (truth, rows) = track_rendered_video(dir.path(), &scene, 16, |t| (t.tip_px.x, t.tip_px.y));
    let rows_off = track_with_shipped_line(
        dir.path(),
        &truth,
        "\nreacquire_depth_frames = 20 ",
        "\nreacquire_depth_frames = 0 ",
        "no-depth-check",
    );
    let (with_check, without) = (
        near_share(&rows, &truth, NEAR_PX),
        near_share(&rows_off, &truth, NEAR_PX),
    );
    eprintln!(
        "tip within {NEAR_PX} px: {:.1} % with the depth check ({}), {:.1} % without ({})",
        100.0 * with_check,
        statuses(&rows),
        100.0 * without,
        statuses(&rows_off)
    );
    assert!(
        summary_count(dir.path(), "track", "refused_reacquisitions") > 0,
        "the shipped run refused no candidate"
    );
    assert_eq!(
        summary_count(dir.path(), "no-depth-check", "refused_reacquisitions"),
        0,
        "0 refuses none"
    );
    assert!(
        rows_off.iter().any(|r| r.s("status") == "reacquired"),
        "the run without the check was never reacquired: the video no longer tests the check"
    );
    assert!(
        with_check >= without + MIN_GAIN,
        "the depth check gains {:.1} points, at least {:.0} expected",
        100.0 * (with_check - without),
        100.0 * MIN_GAIN
    );
}
