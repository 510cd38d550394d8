//! The outlier rule on real data: a pair whose right image belongs to another pair is
//! dropped with its numbers, and the recalibration comes back to the clean result.

// Tests may unwrap, helpers included (the workspace lint is for library code).
#![allow(clippy::unwrap_used)]

use std::path::Path;

use stereo_calib::calibrate::{calibrate, Board, Settings, Source};
use stereo_cv::testdata::require;

const PAIRS: std::ops::RangeInclusive<u32> = 1..=12;
/// After dropping the bad pair the baseline is within this fraction of the clean set's
/// (11 of the 12 clean pairs do not give the very same numbers as all 12).
const BASELINE_REL_TOL: f64 = 0.01;

fn settings(dir: &Path) -> Settings {
    Settings::new(
        Source::Pairs {
            left: dir.join("left*.jpg").display().to_string(),
            right: dir.join("right*.jpg").display().to_string(),
        },
        Board::chessboard(9, 6, 24.23),
    )
}

#[test]
fn a_mismatched_pair_is_dropped_and_named() {
    let Some(src) = require("calib/webcam-9x6-24mm") else {
        return;
    };
    let (clean, bad) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    for n in PAIRS {
        for side in ["left", "right"] {
            let name = format!("{side}{n}.jpg");
            std::fs::copy(src.join(&name), clean.path().join(&name)).unwrap();
            // Pair 5 gets the right image of pair 9: a board pose the rig cannot explain.
            let from = if side == "right" && n == 5 {
                "right9.jpg".to_owned()
            } else {
                name.clone()
            };
            std::fs::copy(src.join(from), bad.path().join(&name)).unwrap();
        }
    }
    let a = calibrate(&settings(clean.path())).unwrap().report;
    assert!(a.rejected.is_empty(), "{:?}", a.rejected);
    let b = calibrate(&settings(bad.path())).unwrap().report;
    assert_eq!(b.pairs_total, 12);
    assert_eq!(b.pairs_used, 11);
    assert_eq!(b.rejected.len(), 1, "{:?}", b.rejected);
    assert_eq!(b.rejected[0].pair, "5");
    assert!(
        b.rejected[0].reason.contains("outlier"),
        "{}",
        b.rejected[0].reason
    );
    let rel = (b.baseline_mm - a.baseline_mm).abs() / a.baseline_mm;
    assert!(rel < BASELINE_REL_TOL, "{} vs {}", b.baseline_mm, a.baseline_mm);
    assert!(b.rms_px < 1.5 * a.rms_px, "{} vs {}", b.rms_px, a.rms_px);
}
