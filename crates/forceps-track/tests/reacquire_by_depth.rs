//! Issue 12: an instrument hidden, then seen again, is re-acquired by its depth
//! (`health.reacquire_by_depth`).
//!
//! A half-size video rendered by `stereo-synth` with a second instrument crossing the view
//! in front of a grasper (the nuisances that `bench/sweep.py` draws for seed 1: bright
//! metal, an exposure swing, highlights). The crossing instrument hides the grasper's jaws
//! and the tracker is lost; when they are seen again the jaws have closed, so the last good
//! patch (open jaws, half covered) no longer matches them and the template search finds
//! nothing. The search by depth finds the pixels at the last good disparity and the shaft
//! pointing as before. Tracked twice from the same first box, with the shipped set and with
//! `reacquire_by_depth = false`: the shipped run must be re-acquired by depth and keep the
//! tip near the truth in clearly more frames. This is one video, a regression test of the
//! mechanism; the distribution over seeds and kinds is the sweep's (`docs/forceps-track.md`,
//! "Loss detection and re-acquisition").

#![allow(clippy::unwrap_used)]

mod common;

use common::*;

const FRAMES: usize = 40;
const SCALE: f64 = 0.5;
/// 10 px at full size.
const NEAR_PX: f64 = 10.0 * SCALE;
/// The shipped run keeps the tip near the truth in at least this share of the frames more.
const MIN_GAIN: f64 = 0.2;

#[test]
fn a_hidden_instrument_seen_again_is_reacquired_by_its_depth() {
    let dir = tempfile::tempdir().unwrap();
    let scene = grasper_crossed_as_seed_1(FRAMES, SCALE);
    let (truth, rows) = track_rendered_video(dir.path(), &scene, 1, |t| (t.tip_px.x, t.tip_px.y));
    let rows_off = track_with_shipped_line(
        dir.path(),
        &truth,
        "\nreacquire_by_depth = true ",
        "\nreacquire_by_depth = false ",
        "no-depth-search",
    );
    let (with_search, without) = (
        near_share(&rows, &truth, NEAR_PX),
        near_share(&rows_off, &truth, NEAR_PX),
    );
    eprintln!(
        "tip within {NEAR_PX} px: {:.1} % with the search by depth ({}), {:.1} % without ({})",
        100.0 * with_search,
        statuses(&rows),
        100.0 * without,
        statuses(&rows_off)
    );
    assert!(
        summary_count(dir.path(), "track", "depth_reacquisitions") > 0,
        "the shipped run was never re-acquired by depth"
    );
    assert_eq!(
        summary_count(dir.path(), "no-depth-search", "depth_reacquisitions"),
        0,
        "false searches by depth"
    );
    assert!(
        rows_off.iter().filter(|r| r.s("status") == "lost").count() >= 10,
        "the run without the search was lost for fewer than 10 frames: the video no longer tests it"
    );
    assert!(
        with_search >= without + MIN_GAIN,
        "the search by depth gains {:.1} points, at least {:.0} expected",
        100.0 * (with_search - without),
        100.0 * MIN_GAIN
    );
}
