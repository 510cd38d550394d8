//! A calibration check from the images alone, and the correction it gives.
//!
//! No point in front of two rectified cameras has a negative disparity (`d + doffs`,
//! docs/conventions.md): a point at infinity has zero. So when the key points of a scene
//! that reaches far away (a skyline, distant hills) pile up below zero, the calibration's
//! disparity offset is wrong (the right camera's principal point, or a rotation left in the
//! rectification), and every depth is biased, most for far points, and with it the
//! trajectory's scale.
//!
//! The sparse matcher also searches right key points `below_zero_search_px` beyond zero
//! ([`crate::stereo::sparse_disparities`]); each matched feature's disparity at its best
//! match is counted here, at `d + doffs`.
//!
//! - **The noise.** Far points matched between consecutive frames barely change their
//!   disparity; `1.4826 MAD / sqrt 2` of the changes is the matcher's disparity noise.
//! - **The gap.** Below zero, 2.5 noise deviations (0.25-1 px; 0.5 px when the noise cannot
//!   be measured) are left to noise.
//! - **The ratio.** `R(s)`: the matches in `[-1 - gap, -gap)` px over those in
//!   `[-gap, 1.5)` px, with every disparity raised by a correction `s`. With the right
//!   offset only mismatches lie below the gap, so `R` is at its floor; with an offset too
//!   small the far points' lower edge lies below the gap and `R` is above it. The floor is
//!   the least `R` over `s` in `0..=below_zero_search_px - 1 - gap` px (with at least
//!   `MIN_FAR_POINTS` matches in the window around zero).
//! - **The verdict.** The excess is the matches below the gap beyond the floor's share, over
//!   all matches in the two windows. The offset is taken as wrong when, at `s = 0`, the
//!   excess is above 2 % and three Poisson deviations above the floor's count. The
//!   correction is then the smallest `s` whose excess is at most 2 %.
//!
//! Because of the gap, and because the farthest points in view need not be at infinity, the
//! correction is a lower bound of the offset's error. A scene without far points says
//! nothing (rendered rooms, an endoscope), and an offset that is too large puts far points
//! above zero, where nothing is impossible: the check cannot see it.

use serde::Serialize;

use crate::features::{hamming, Descriptor, Features};

/// Histogram bin, px.
const BIN_PX: f64 = 0.05;
/// Upper end of the histogram, px.
const TOP_PX: f64 = 2.0;
/// The window around zero ends here, px; the one below is 1 px wide.
const AROUND_TOP_PX: f64 = 1.5;
/// The gap left to noise: this many standard deviations, within these bounds (px), and
/// its value when the noise cannot be measured.
const GAP_SIGMAS: f64 = 2.5;
const GAP_RANGE_PX: (f64, f64) = (0.25, 1.0);
const GAP_UNKNOWN_PX: f64 = 0.5;
/// Far points matched between consecutive frames: Hamming distance at most this, and this
/// many disparity changes needed for a noise figure (at most `MAX_CHANGES` kept).
const NOISE_MAX_HAMMING: u32 = 40;
const NOISE_MIN_CHANGES: usize = 50;
const MAX_CHANGES: usize = 50_000;
/// The share of the matches near zero that may lie below the gap beyond the floor.
const MIN_EFFECT: f64 = 0.02;
/// Matches needed in the window around zero for the check to speak.
const MIN_FAR_POINTS: u64 = 100;
/// Corrections tried, in steps of this, px.
const STEP_PX: f64 = 0.05;

/// Matched key points' disparities near and below zero, and the frame-to-frame changes of
/// far points' disparities (their noise).
#[derive(Debug, Clone)]
pub struct DisparityCheck {
    search_px: f64,
    counts: Vec<u64>,
    previous: Vec<(Descriptor, f64)>,
    changes: Vec<f64>,
}

/// The matcher's disparity noise at far points, from consecutive frames.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Noise {
    /// `1.4826 MAD / sqrt(2)` of the changes, px.
    pub sigma_px: f64,
    /// Far points matched between consecutive frames.
    pub changes: usize,
}

/// The ratio at one correction.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Ratio {
    pub correction_px: f64,
    /// Matches in the window below zero (`[-1.5, -0.5)` px after the correction), and in
    /// the window around it (`[-0.5, 1.5)` px).
    pub below: u64,
    pub above: u64,
    pub ratio: f64,
    /// Standard error of the ratio (Poisson counts).
    pub sigma: f64,
}

/// What the check found (in `summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct CheckReport {
    /// How far below zero right key points were searched, px.
    pub below_zero_search_px: f64,
    /// The matcher's disparity noise, and the gap below zero left to it, px.
    pub noise: Option<Noise>,
    pub gap_px: f64,
    /// Counts of matched key points by `d + doffs` (the offset used), in bins of `bin_px`
    /// from `from_px`.
    pub histogram_from_px: f64,
    pub bin_px: f64,
    pub counts: Vec<u64>,
    /// The ratio with the offset used (correction 0), and the least over the corrections.
    pub at_calibration: Ratio,
    pub least: Ratio,
    /// The smallest correction whose excess below the gap is at most 2 %, px.
    pub correction_px: f64,
    /// Whether the offset is shown wrong: an excess of more than 2 % below the gap with the
    /// offset used, three standard deviations beyond the floor, and 100 matches around zero.
    pub offset_suspected: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

impl DisparityCheck {
    /// `search_px`: how far below zero the matcher searched.
    pub fn new(search_px: f64) -> Self {
        let bins = ((search_px + TOP_PX) / BIN_PX).round() as usize;
        Self {
            search_px,
            counts: vec![0; bins],
            previous: Vec::new(),
            changes: Vec::new(),
        }
    }

    /// Count one frame: its features and the matcher's `(feature, raw disparity)` for the
    /// check ([`crate::stereo::SparseStereo`]), with the offset `doffs_px`.
    pub fn add_frame(&mut self, features: &Features, check_px: &[(u32, f64)], doffs_px: f64) {
        let mut far = Vec::new();
        for &(i, d) in check_px {
            let d = d + doffs_px;
            self.add(d);
            if d >= -self.search_px && d < TOP_PX {
                if let Some(desc) = features.descriptors.get(i as usize) {
                    far.push((*desc, d));
                }
            }
        }
        // Mutual nearest descriptors with the previous frame's far points.
        if !self.previous.is_empty() && !far.is_empty() && self.changes.len() < MAX_CHANGES {
            let mut best_prev = vec![(u32::MAX, usize::MAX); self.previous.len()];
            let mut best_cur = Vec::with_capacity(far.len());
            for (c, (dc, _)) in far.iter().enumerate() {
                let mut best = (u32::MAX, usize::MAX);
                for (p, (dp, _)) in self.previous.iter().enumerate() {
                    let h = hamming(dc, dp);
                    if h < best.0 {
                        best = (h, p);
                    }
                    if h < best_prev[p].0 {
                        best_prev[p] = (h, c);
                    }
                }
                best_cur.push(best);
            }
            for (c, &(h, p)) in best_cur.iter().enumerate() {
                if h <= NOISE_MAX_HAMMING && best_prev[p].1 == c {
                    self.changes.push(far[c].1 - self.previous[p].1);
                }
            }
        }
        self.previous = far;
    }

    /// Count one matched key point's `d + doffs`, px (values outside the histogram are not).
    pub fn add(&mut self, d_px: f64) {
        if !d_px.is_finite() || d_px < -self.search_px || d_px >= TOP_PX {
            return;
        }
        let bin = ((d_px + self.search_px) / BIN_PX).floor() as usize;
        if let Some(c) = self.counts.get_mut(bin) {
            *c += 1;
        }
    }

    /// The disparity noise from the frame-to-frame changes, when there are enough.
    pub fn noise(&self) -> Option<Noise> {
        let n = self.changes.len();
        if n < NOISE_MIN_CHANGES {
            return None;
        }
        let mut x = self.changes.clone();
        x.sort_by(f64::total_cmp);
        let median = x[n / 2];
        let mut dev: Vec<f64> = x.iter().map(|v| (v - median).abs()).collect();
        dev.sort_by(f64::total_cmp);
        Some(Noise {
            sigma_px: 1.4826 * dev[n / 2] / std::f64::consts::SQRT_2,
            changes: n,
        })
    }

    fn count(&self, from_px: f64, to_px: f64) -> u64 {
        let bin = |d: f64| (((d + self.search_px) / BIN_PX).round().max(0.0) as usize).min(self.counts.len());
        self.counts[bin(from_px)..bin(to_px)].iter().sum()
    }

    /// The ratio with every disparity raised by `correction_px`, with `gap_px` left to noise.
    pub fn ratio(&self, correction_px: f64, gap_px: f64) -> Ratio {
        let s = correction_px;
        let below = self.count(-1.0 - gap_px - s, -gap_px - s);
        let above = self.count(-gap_px - s, AROUND_TOP_PX - s);
        let ratio = below as f64 / (above.max(1)) as f64;
        // Poisson counts; one match below stands in for none, so an empty window is not exact.
        let rel = (1.0 / (below.max(1)) as f64 + 1.0 / (above.max(1)) as f64).sqrt();
        Ratio {
            correction_px: s,
            below,
            above,
            ratio,
            sigma: ratio.max(1.0 / (above.max(1)) as f64) * rel,
        }
    }

    /// The verdict and the correction.
    pub fn report(&self) -> CheckReport {
        let noise = self.noise();
        let gap = noise.map_or(GAP_UNKNOWN_PX, |n| {
            (GAP_SIGMAS * n.sigma_px).clamp(GAP_RANGE_PX.0, GAP_RANGE_PX.1)
        });
        let steps = ((self.search_px - 1.0 - gap) / STEP_PX).floor().max(0.0) as usize;
        let ratios: Vec<Ratio> = (0..=steps).map(|k| self.ratio(k as f64 * STEP_PX, gap)).collect();
        let at_calibration = ratios[0];
        let least = ratios
            .iter()
            .filter(|r| r.above >= MIN_FAR_POINTS)
            .min_by(|a, b| a.ratio.total_cmp(&b.ratio))
            .copied();
        let coarse: Vec<u64> = self.counts.chunks(5).map(|c| c.iter().sum()).collect();
        let mut out = CheckReport {
            below_zero_search_px: self.search_px,
            noise,
            gap_px: gap,
            histogram_from_px: -self.search_px,
            bin_px: 5.0 * BIN_PX,
            counts: coarse,
            at_calibration,
            least: least.unwrap_or(at_calibration),
            correction_px: 0.0,
            offset_suspected: false,
            reason: None,
        };
        let Some(least) = least else {
            out.reason = Some(format!(
                "fewer than {MIN_FAR_POINTS} matched key points with disparities of -{gap:.2} to {AROUND_TOP_PX} px: no far points to check"
            ));
            return out;
        };
        // Matches below the gap beyond the floor that the least ratio sets, as a share of
        // the matches near zero: the calibration is taken as right where that share is at
        // most MIN_EFFECT, and the correction is the smallest that makes it so.
        let excess = |r: &Ratio| r.below as f64 - least.ratio * r.above as f64;
        let share = |r: &Ratio| excess(r) / ((r.below + r.above).max(1)) as f64;
        out.correction_px = ratios
            .iter()
            .find(|r| r.above >= MIN_FAR_POINTS && share(r) <= MIN_EFFECT)
            .map_or(least.correction_px, |r| r.correction_px);
        let expected = least.ratio * at_calibration.above as f64;
        out.offset_suspected = share(&at_calibration) > MIN_EFFECT
            && excess(&at_calibration) > 3.0 * (expected + 1.0).sqrt()
            && out.correction_px > 0.0;
        if !out.offset_suspected {
            out.correction_px = 0.0;
        }
        out
    }
}

impl CheckReport {
    /// The warning a user reads when the offset is shown wrong; `applied` when the run used
    /// the correction.
    pub fn warning(&self, applied: bool) -> Option<String> {
        self.offset_suspected.then(|| {
            let a = &self.at_calibration;
            let what = if applied {
                format!(
                    "the first frames were used to raise it by {:.2} px ([stereo] below_zero_correction = false trusts the calibration)",
                    self.correction_px
                )
            } else {
                format!(
                    "about {:.2} px more would put the far points' lower edge at zero ([stereo] disparity_offset_px)",
                    self.correction_px
                )
            };
            format!(
                "the calibration puts far key points below zero disparity, where no point in front of the cameras \
                 can be: {} matches between {:.2} and {:.2} px against {} between {:.2} and {AROUND_TOP_PX} px (ratio \
                 {:.3}; {:.3} at best). Its disparity offset (the right camera's principal point) is likely too small, so depth and \
                 the trajectory's scale come out too large; {what}. See disparity_check in summary.json",
                a.below,
                -1.0 - self.gap_px,
                -self.gap_px,
                a.above,
                -self.gap_px,
                a.ratio,
                self.least.ratio
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};
    use rand_distr::{Distribution, Normal};

    /// Far points with true disparities uniform in `[nearest_px, nearest_px + 2)` and 0.15 px
    /// of noise, seen with an offset `offset_px` too small; mismatches over `[-4, 2)` px.
    fn check(offset_px: f64, nearest_px: f64, far: u64, mismatches: u64, seed: u64) -> CheckReport {
        let mut rng = StdRng::seed_from_u64(seed);
        let noise = Normal::new(0.0, 0.15).expect("normal");
        let mut c = DisparityCheck::new(4.0);
        for _ in 0..far {
            c.add(nearest_px + 2.0 * rng.gen::<f64>() + noise.sample(&mut rng) - offset_px);
        }
        for _ in 0..mismatches {
            c.add(-4.0 + 6.0 * rng.gen::<f64>());
        }
        c.report()
    }

    #[test]
    fn an_exact_calibration_is_kept() {
        for seed in 0..20 {
            let r = check(0.0, 0.0, 3000, 300, seed);
            assert!(!r.offset_suspected, "seed {seed}: {r:?}");
            assert_eq!(r.correction_px, 0.0);
            assert!(r.warning(false).is_none());
        }
    }

    #[test]
    fn a_missing_offset_is_found() {
        for offset in [0.5, 1.0, 1.25, 2.0, 2.75] {
            for seed in 0..10 {
                let r = check(offset, 0.0, 3000, 300, seed);
                assert!(r.offset_suspected, "{offset}, seed {seed}: {r:?}");
                // A lower bound: the 0.5 px left to noise costs a few tenths.
                assert!(
                    r.correction_px <= offset + 0.1 && r.correction_px >= offset - 0.5,
                    "{offset}, seed {seed}: {}",
                    r.correction_px
                );
                assert!(r.warning(true).expect("warns").contains("below_zero_correction"));
            }
        }
    }

    #[test]
    fn far_points_short_of_infinity_give_a_lower_bound() {
        // The farthest points at 0.5 px: a 1.5 px error shows as at most 1 px.
        for seed in 0..10 {
            let r = check(1.5, 0.5, 3000, 300, seed);
            assert!(r.offset_suspected, "seed {seed}: {r:?}");
            assert!(
                (0.5..=1.1).contains(&r.correction_px),
                "seed {seed}: {}",
                r.correction_px
            );
        }
    }

    /// Far walls at one distance: a narrow pile at 0.14 px (0.12 px of noise), 16000 points.
    fn pile(offset_px: f64, seed: u64) -> CheckReport {
        let mut rng = StdRng::seed_from_u64(seed);
        let noise = Normal::new(0.0, 0.12).expect("normal");
        let mut c = DisparityCheck::new(4.0);
        for _ in 0..16_000 {
            c.add(0.14 + noise.sample(&mut rng) - offset_px);
        }
        for _ in 0..100 {
            c.add(-4.0 + 6.0 * rng.gen::<f64>());
        }
        c.report()
    }

    #[test]
    fn a_narrow_pile_of_far_points() {
        for seed in 0..10 {
            let r = pile(0.0, seed);
            assert!(!r.offset_suspected, "seed {seed}: {r:?}");
            let r = pile(1.0, seed);
            assert!(r.offset_suspected, "seed {seed}: {r:?}");
            assert!(
                (0.5..=1.1).contains(&r.correction_px),
                "seed {seed}: {}",
                r.correction_px
            );
        }
    }

    /// Far points seen in consecutive frames with fresh noise: the noise is measured, and
    /// it sets the gap.
    #[test]
    fn the_noise_is_measured_from_consecutive_frames() {
        use crate::features::Feature;
        let mut rng = StdRng::seed_from_u64(11);
        let sigma = 0.2;
        let noise = Normal::new(0.0, sigma).expect("normal");
        let n = 400;
        let descriptors: Vec<Descriptor> = (0..n).map(|_| rng.gen()).collect();
        let truth: Vec<f64> = (0..n).map(|_| 0.1 + 1.5 * rng.gen::<f64>()).collect();
        let mut c = DisparityCheck::new(4.0);
        for _ in 0..5 {
            let points = (0..n)
                .map(|i| Feature {
                    u_px: i as f64,
                    v_px: 10.0,
                    octave: 0,
                    scale: 1.0,
                    response: 1.0,
                })
                .collect();
            let f = Features::new(points, descriptors.clone(), 640, 480);
            let check: Vec<(u32, f64)> = (0..n)
                .map(|i| (i as u32, truth[i] + noise.sample(&mut rng)))
                .collect();
            c.add_frame(&f, &check, 0.0);
        }
        let m = c.noise().expect("measured");
        assert!(m.changes >= 4 * n * 95 / 100, "{m:?}");
        assert!((m.sigma_px - sigma).abs() < 0.02, "{m:?}");
        let r = c.report();
        assert!((r.gap_px - 2.5 * sigma).abs() < 0.05, "{}", r.gap_px);
        assert!(!r.offset_suspected, "{r:?}");
    }

    #[test]
    fn a_scene_without_far_points_says_nothing() {
        let mut rng = StdRng::seed_from_u64(5);
        let mut c = DisparityCheck::new(4.0);
        for _ in 0..5000 {
            c.add(9.0 + 20.0 * rng.gen::<f64>());
        }
        for _ in 0..20 {
            c.add(-4.0 + 6.0 * rng.gen::<f64>());
        }
        let r = c.report();
        assert!(!r.offset_suspected, "{r:?}");
        assert!(r.reason.expect("a reason").contains("no far points"));
    }

    #[test]
    fn far_points_that_are_not_at_infinity_say_nothing() {
        // The farthest points at 1.5 px and an exact calibration.
        for seed in 0..10 {
            let r = check(0.0, 1.5, 3000, 300, seed);
            assert!(!r.offset_suspected, "seed {seed}: {r:?}");
        }
    }
}
