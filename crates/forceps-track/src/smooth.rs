//! Optional temporal smoothing of the tip disparity (`--smooth`): an alpha-beta filter
//! (constant-velocity g-h filter, one step per frame).
//!
//! ```text
//! predicted = d + v            (v: disparity change per frame)
//! r         = measured - predicted
//! d         = predicted + alpha * r
//! v         = v + beta * r
//! ```
//! `alpha` is the `[smooth]` table's key of the parameter set ([`crate::params`]). With the
//! shipped `alpha = 0.5`, `beta = alpha^2 / (2 - alpha) = 1/6` (Benedict-Bordner, the least
//! noise for a given tracking of manoeuvres) the filter follows a tip moving at constant
//! speed with **no steady-state lag** (the velocity term predicts the motion) while halving
//! the noise of a still tip. It runs on disparity so that X, Y and Z stay consistent; it is
//! reset when the track is lost or re-acquired, and a suspect frame is not fed to it (its
//! output is the prediction). The first measurement starts the filter, the second sets the
//! velocity (their difference), so a tip already moving is followed from the start.

/// Alpha-beta filter state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlphaBeta {
    pub alpha: f64,
    pub beta: f64,
    state: Option<(f64, f64)>,
    updates: usize,
}

impl Default for AlphaBeta {
    /// The filter with the shipped set's `smooth.alpha`.
    fn default() -> Self {
        Self::new(crate::params::TrackParams::shipped_ref().smooth.alpha)
    }
}

impl AlphaBeta {
    /// Benedict-Bordner filter with the given `alpha` (0 < alpha <= 1).
    pub fn new(alpha: f64) -> Self {
        // beta = alpha^2 / (2 - alpha) is the definition of the Benedict-Bordner filter.
        Self {
            alpha,
            beta: alpha * alpha / (2.0 - alpha),
            state: None,
            updates: 0,
        }
    }

    /// Feed one measurement; returns the filtered value.
    pub fn update(&mut self, measured: f64) -> f64 {
        self.updates += 1;
        match self.state {
            None => {
                self.state = Some((measured, 0.0));
                measured
            }
            // Second measurement: start with the observed velocity instead of zero, so that
            // a tip already moving is not lagged while the velocity builds up.
            Some((d, _)) if self.updates == 2 => {
                self.state = Some((measured, measured - d));
                measured
            }
            Some((d, v)) => {
                let predicted = d + v;
                let r = measured - predicted;
                let d = predicted + self.alpha * r;
                let v = v + self.beta * r;
                self.state = Some((d, v));
                d
            }
        }
    }

    /// The gains as text: `alpha 0.5, beta 1/6` (beta as a unit fraction when it is one).
    pub fn describe(&self) -> String {
        let inverse = (1.0 / self.beta).round();
        let beta = if inverse >= 1.0 && (1.0 / inverse - self.beta).abs() <= 1e-12 {
            format!("1/{inverse}")
        } else {
            format!("{:.4}", self.beta)
        };
        format!("alpha {}, beta {beta}", self.alpha)
    }

    /// Advance one frame without a measurement; returns the prediction.
    pub fn predict(&mut self) -> Option<f64> {
        let (d, v) = self.state?;
        self.state = Some((d + v, v));
        Some(d + v)
    }

    pub fn reset(&mut self) {
        self.state = None;
        self.updates = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    const NOISE_PX: f64 = 0.3;

    #[test]
    fn follows_a_moving_tip_with_less_than_a_frame_of_lag() {
        const MAX_LAG_FRAMES: f64 = 1.0;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let noise = Normal::new(0.0, NOISE_PX).unwrap();
        // Tip approaching and receding: 0.4 px per frame, sinusoid of period 80 frames.
        let truth = |t: f64| 30.0 + 10.0 * (2.0 * std::f64::consts::PI * t / 80.0).sin();
        let mut f = AlphaBeta::default();
        let out: Vec<(f64, f64)> = (0..400)
            .map(|t| {
                let t = t as f64;
                (truth(t), f.update(truth(t) + noise.sample(&mut rng)))
            })
            .collect();
        // Lag: the shift (in tenths of a frame) that best aligns the output with the truth.
        let err_at = |shift: f64| -> f64 {
            out[40..]
                .iter()
                .enumerate()
                .map(|(i, (_, y))| (y - truth((i + 40) as f64 - shift)).powi(2))
                .sum()
        };
        let best = (0..=30)
            .map(|k| f64::from(k) / 10.0)
            .min_by(|a, b| err_at(*a).total_cmp(&err_at(*b)))
            .unwrap();
        assert!(best < MAX_LAG_FRAMES, "lag {best} frames");
    }

    #[test]
    fn reduces_the_noise_of_a_still_tip() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let noise = Normal::new(0.0, NOISE_PX).unwrap();
        let mut f = AlphaBeta::default();
        let errs: Vec<f64> = (0..500)
            .map(|_| f.update(25.0 + noise.sample(&mut rng)) - 25.0)
            .collect();
        let rms = (errs[20..].iter().map(|e| e * e).sum::<f64>() / (errs.len() - 20) as f64).sqrt();
        assert!(rms < 0.8 * NOISE_PX, "rms {rms}");
    }

    #[test]
    fn gains_are_described_as_written_in_the_docs() {
        assert_eq!(AlphaBeta::new(0.5).describe(), "alpha 0.5, beta 1/6");
        assert_eq!(AlphaBeta::new(0.4).describe(), "alpha 0.4, beta 1/10");
        assert_eq!(AlphaBeta::new(0.3).describe(), "alpha 0.3, beta 0.0529");
    }

    #[test]
    fn constant_speed_has_no_steady_state_error() {
        let mut f = AlphaBeta::default();
        let mut last = 0.0;
        for t in 0..200 {
            last = f.update(10.0 + 0.5 * f64::from(t)) - (10.0 + 0.5 * f64::from(t));
        }
        assert!(last.abs() < 1e-6, "{last}");
    }
}
