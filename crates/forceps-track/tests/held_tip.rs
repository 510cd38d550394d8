//! Issue 12: a tip that jumps is held (`forceps_track::hold`, `measure.max_tip_jump_frac`).
//!
//! A half-size video rendered by `stereo-synth` with a second instrument crossing the view
//! (a grasper with bright metal, an exposure swing and highlights: the nuisances that
//! `bench/sweep.py` draws for seed 1). Without the hold the tip rule takes the crossing
//! instrument for the tip and the next window follows it there. Tracked twice from the same
//! first box, with the shipped set and with the hold off (`max_tip_jump_frac = 0`): the
//! shipped run must hold frames and keep the tip near the truth in clearly more of them.
//! This is one video, a regression test of the mechanism; the distribution over seeds and
//! kinds is the sweep's (`docs/forceps-track.md`, the tip rule's step 7).

#![allow(clippy::unwrap_used)]

mod common;

use common::*;

const FRAMES: usize = 24;
const SCALE: f64 = 0.5;
/// 10 px at full size.
const NEAR_PX: f64 = 10.0 * SCALE;
/// The shipped run keeps the tip near the truth in at least this share of the frames more.
const MIN_GAIN: f64 = 0.2;

#[test]
fn a_tip_that_jumps_to_a_crossing_instrument_is_held() {
    let dir = tempfile::tempdir().unwrap();
    let scene = grasper_crossed_as_seed_1(FRAMES, SCALE);
    // The shipped set, from the jaw box centred on the first true tip (`track.csv`).
    let (truth, rows) = track_rendered_video(dir.path(), &scene, 1, |t| (t.tip_px.x, t.tip_px.y));
    let (with_hold, held) = (
        near_share(&rows, &truth, NEAR_PX),
        summary_count(dir.path(), "track", "held_tips"),
    );
    let rows_off = track_with_shipped_line(
        dir.path(),
        &truth,
        "\nmax_tip_jump_frac = 0.15 ",
        "\nmax_tip_jump_frac = 0 ",
        "no-hold",
    );
    let (without, held_off) = (
        near_share(&rows_off, &truth, NEAR_PX),
        summary_count(dir.path(), "no-hold", "held_tips"),
    );
    eprintln!(
        "tip within {NEAR_PX} px: {:.1} % with the hold ({held} frames held), {:.1} % without",
        100.0 * with_hold,
        100.0 * without
    );
    assert_eq!(held_off, 0, "max_tip_jump_frac = 0 holds nothing");
    assert!(held > 0, "no frame was held");
    assert!(
        with_hold >= without + MIN_GAIN,
        "the hold gains {:.1} points, at least {:.0} expected",
        100.0 * (with_hold - without),
        100.0 * MIN_GAIN
    );
}
