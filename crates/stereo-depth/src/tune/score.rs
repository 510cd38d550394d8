//! How good a parameter set is on a set of frames: the error rate against ground truth, or,
//! without ground truth, a self-supervised score built from the images alone.
//!
//! # The self-supervised score
//! For a parameter set, each frame is matched twice with the **same** parameters: the left
//! disparity `dL`, and the right disparity `dR` (the pair mirrored and swapped, so that the
//! whole pipeline, post-processing included, runs for the right view). Every pixel `(u, v)`
//! of the left image then gets a *suspicion* in `0..=1`:
//! - 1 when `dL` is invalid (**density**), or when `u - dL` falls outside the right image;
//! - otherwise the larger of
//!   - **left-right consistency**: 1 when `|dR(round(u - dL), v) - dL| > 1 px` (or `dR` is
//!     invalid there), else 0;
//!   - **photometric error of the right image warped to the left**: the Hamming distance
//!     between the 5x5 census signatures (24 bits) of the left pixel and of the right pixel
//!     it is matched to, mapped linearly from 0 at [`SelfSupervised::census_ok_bits`] to 1 at
//!     [`SelfSupervised::census_bad_bits`].
//!
//! The score is the mean suspicion in percent (a stand-in for a bad-pixel rate, which
//! counts invalid pixels as errors as well) plus [`SelfSupervised::smoothness_weight`]
//! times the **edge-aware smoothness** term: the mean over neighbouring valid pixels of
//! `min(|d1 - d2|, 4 px) / 4 px * exp(-|I1 - I2| / 10)` (disparity jumps where the image
//! has no edge), in percent. Lower is better, like an error rate. The weights are stated in
//! [`SelfSupervised::default`]; the test `tune_score` measures how well the score ranks
//! random parameter sets like the true error on Middlebury cones and KITTI #70.

use std::cell::RefCell;

use opencv::core::{self, Mat};
use opencv::imgproc;
use opencv::prelude::*;
use stereo_cv::io::FloatImage;

use crate::error::{CvResultExt, DepthError};
use crate::eval::{evaluate, ErrorRule};
use crate::matcher::{Matcher, RawCache};
use crate::params::DepthParams;

/// Weights of the self-supervised score (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SelfSupervised {
    /// Census distance (bits of 24) up to which a match is photometrically fine.
    pub census_ok_bits: f32,
    /// Census distance from which a match is photometrically wrong.
    pub census_bad_bits: f32,
    /// Weight of the edge-aware smoothness term (percent per percent).
    pub smoothness_weight: f64,
}

impl Default for SelfSupervised {
    fn default() -> Self {
        Self {
            census_ok_bits: 4.0,
            census_bad_bits: 10.0,
            smoothness_weight: 0.5,
        }
    }
}

/// What is minimised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Objective {
    /// Error rate in percent over all pixels with ground truth (an invalid estimate is an
    /// error), with this rule (bad 1.0, KITTI D1).
    GroundTruth(ErrorRule),
    /// The self-supervised score (percent-like, lower is better).
    SelfSupervised(SelfSupervised),
}

/// One rectified frame prepared for scoring: the pair, its mirror image, census signatures
/// and, when known, the ground truth.
#[derive(Debug)]
pub struct ScoreFrame {
    /// Rectified left view, 8-bit grey or BGR.
    pub left: Mat,
    /// Rectified right view, same size and type.
    pub right: Mat,
    mirrored_left: Mat,
    mirrored_right: Mat,
    census_left: Vec<u32>,
    census_right: Vec<u32>,
    grey_left: Vec<f32>,
    width: usize,
    height: usize,
    /// Raw matches of the pair and of its mirror image, kept between parameter sets that
    /// differ only in their post-processing (the search scores many such in a row).
    cache: RefCell<RawCache>,
    mirrored_cache: RefCell<RawCache>,
    /// Ground-truth disparity of the left view (px; non-finite = unknown) and the rule its
    /// error is reported with.
    pub gt: Option<(FloatImage, ErrorRule)>,
}

/// The figures of one parameter set on one frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameScore {
    /// The objective's value.
    pub score: f64,
    /// Error rate against ground truth in percent, when there is ground truth.
    pub gt_error_pct: Option<f64>,
    /// Share of valid left disparities, percent.
    pub density_pct: f64,
    /// Matching time of the left disparity (the one a user gets), ms.
    pub time_ms: f64,
}

impl ScoreFrame {
    /// Prepare a rectified pair (8-bit, same size) and its optional ground truth.
    pub fn new(left: Mat, right: Mat, gt: Option<(FloatImage, ErrorRule)>) -> Result<Self, DepthError> {
        let (w, h) = (left.cols() as usize, left.rows() as usize);
        if let Some((g, _)) = &gt {
            if (g.width, g.height) != (w, h) {
                return Err(DepthError::input(
                    "ground truth",
                    format!(
                        "is {}x{} but the rectified left view is {w}x{h}",
                        g.width, g.height
                    ),
                ));
            }
        }
        let grey_l = grey(&left)?;
        let grey_r = grey(&right)?;
        let census_left = census5(&grey_l, w, h);
        let census_right = census5(&grey_r, w, h);
        Ok(Self {
            mirrored_left: flip(&right)?,
            mirrored_right: flip(&left)?,
            left,
            right,
            census_left,
            census_right,
            grey_left: grey_l.iter().map(|&x| f32::from(x)).collect(),
            width: w,
            height: h,
            gt,
            cache: RefCell::default(),
            mirrored_cache: RefCell::default(),
        })
    }

    /// Width of the views, px.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Score `params` on this frame.
    pub fn score(&self, params: &DepthParams, objective: Objective) -> Result<FrameScore, DepthError> {
        let mut matcher = Matcher::new(params)?;
        let (dl, times) = matcher.compute_cached(&self.left, &self.right, &mut self.cache.borrow_mut())?;
        let density_pct = 100.0 * crate::post::density(&dl);
        let gt_error_pct = match &self.gt {
            Some((gt, rule)) => Some(evaluate(&dl, gt, *rule)?.error_all_pct),
            None => None,
        };
        let score = match objective {
            Objective::GroundTruth(rule) => match &self.gt {
                Some((gt, _)) => evaluate(&dl, gt, rule)?.error_all_pct,
                None => {
                    return Err(DepthError::input(
                        "tune",
                        "scoring against ground truth needs ground truth",
                    ))
                }
            },
            Objective::SelfSupervised(w) => {
                let (dr_m, _) = matcher.compute_cached(
                    &self.mirrored_left,
                    &self.mirrored_right,
                    &mut self.mirrored_cache.borrow_mut(),
                )?;
                let dr = mirror(&dr_m);
                self.self_supervised(&dl, &dr, w)
            }
        };
        Ok(FrameScore {
            score,
            gt_error_pct,
            density_pct,
            time_ms: times.total_ms,
        })
    }

    /// The self-supervised score of a left disparity `dl` and right disparity `dr`
    /// (positive values, `u_left = u_right + d`), see the module doc.
    pub fn self_supervised(&self, dl: &FloatImage, dr: &FloatImage, w: SelfSupervised) -> f64 {
        let (width, height) = (self.width, self.height);
        let mut suspicion = 0.0f64;
        let span = (w.census_bad_bits - w.census_ok_bits).max(1e-3);
        for v in 0..height {
            for u in 0..width {
                let d = dl.get(u, v);
                if !d.is_finite() {
                    suspicion += 1.0;
                    continue;
                }
                let ur = (u as f32 - d).round();
                if ur < 0.0 || ur as usize >= width {
                    suspicion += 1.0;
                    continue;
                }
                let ur = ur as usize;
                let back = dr.get(ur, v);
                if !(back.is_finite() && (back - d).abs() <= 1.0) {
                    suspicion += 1.0;
                    continue;
                }
                let ham = (self.census_left[v * width + u] ^ self.census_right[v * width + ur]).count_ones();
                suspicion += f64::from(((ham as f32 - w.census_ok_bits) / span).clamp(0.0, 1.0));
            }
        }
        let n = (width * height).max(1) as f64;
        100.0 * suspicion / n + w.smoothness_weight * self.smoothness_pct(dl)
    }

    /// Edge-aware smoothness in percent (see the module doc).
    fn smoothness_pct(&self, d: &FloatImage) -> f64 {
        let (w, h) = (self.width, self.height);
        let (mut sum, mut count) = (0.0f64, 0usize);
        let mut pair = |a: usize, b: usize| {
            let (da, db) = (d.data[a], d.data[b]);
            if da.is_finite() && db.is_finite() {
                let jump = ((da - db).abs().min(4.0) / 4.0) as f64;
                let edge = f64::from((self.grey_left[a] - self.grey_left[b]).abs());
                sum += jump * (-edge / 10.0).exp();
                count += 1;
            }
        };
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                if u + 1 < w {
                    pair(i, i + 1);
                }
                if v + 1 < h {
                    pair(i, i + w);
                }
            }
        }
        if count == 0 {
            0.0
        } else {
            100.0 * sum / count as f64
        }
    }
}

/// Mean score of `params` over `frames` (each frame weighs the same).
pub fn score_frames(
    frames: &[ScoreFrame],
    params: &DepthParams,
    objective: Objective,
) -> Result<FrameScore, DepthError> {
    let mut total = FrameScore::default();
    let mut gt_sum = 0.0;
    let mut gt_n = 0usize;
    for f in frames {
        let s = f.score(params, objective)?;
        total.score += s.score;
        total.density_pct += s.density_pct;
        total.time_ms += s.time_ms;
        if let Some(e) = s.gt_error_pct {
            gt_sum += e;
            gt_n += 1;
        }
    }
    let n = frames.len().max(1) as f64;
    total.score /= n;
    total.density_pct /= n;
    total.time_ms /= n;
    total.gt_error_pct = (gt_n > 0).then(|| gt_sum / gt_n as f64);
    Ok(total)
}

/// How well the self-supervised score ranks parameter sets like the true error: both
/// figures of `n` random sets of `space` (seeded), and Spearman's rank correlation.
#[derive(Debug, Clone, PartialEq)]
pub struct RankStudy {
    /// Error against ground truth of each set, percent.
    pub gt_error_pct: Vec<f64>,
    /// Self-supervised score of each set.
    pub self_supervised: Vec<f64>,
    /// Spearman's rank correlation of the two.
    pub spearman: f64,
}

/// Score `n` random parameter sets of `space` (around `base`, seed `seed`) on `frames`
/// both ways: against their ground truth (with each frame's rule) and self-supervised.
pub fn rank_study(
    frames: &[ScoreFrame],
    space: &super::space::Space,
    base: &DepthParams,
    weights: SelfSupervised,
    n: usize,
    seed: u64,
) -> Result<RankStudy, DepthError> {
    let (mut gt_error_pct, mut self_supervised) = (Vec::new(), Vec::new());
    for pt in space.random_points(base, n, seed) {
        let p = space.apply(base, &pt);
        // One matching serves both: the self-supervised score reports the frames' error.
        let s = score_frames(frames, &p, Objective::SelfSupervised(weights))?;
        let error = s
            .gt_error_pct
            .ok_or_else(|| DepthError::input("rank study", "the frames need ground truth"))?;
        gt_error_pct.push(error);
        self_supervised.push(s.score);
    }
    let spearman = spearman(&gt_error_pct, &self_supervised);
    Ok(RankStudy {
        gt_error_pct,
        self_supervised,
        spearman,
    })
}

fn grey(m: &Mat) -> Result<Vec<u8>, DepthError> {
    let g = if m.channels() == 3 {
        let mut g = Mat::default();
        imgproc::cvt_color_def(m, &mut g, imgproc::COLOR_BGR2GRAY).ctx("cvtColor BGR2GRAY")?;
        g
    } else {
        m.try_clone().ctx("cloning a view")?
    };
    let g = if g.is_continuous() {
        g
    } else {
        g.try_clone().ctx("cloning a view")?
    };
    Ok(g.data_bytes().ctx("grey view bytes")?.to_vec())
}

fn flip(m: &Mat) -> Result<Mat, DepthError> {
    let mut out = Mat::default();
    core::flip(m, &mut out, 1).ctx("flip")?;
    Ok(out)
}

/// A disparity of the mirrored pair back in the right view's own columns.
fn mirror(d: &FloatImage) -> FloatImage {
    let mut out = d.clone();
    for v in 0..d.height {
        let row = &mut out.data[v * d.width..(v + 1) * d.width];
        row.reverse();
    }
    out
}

/// 5x5 census transform (24 bits: neighbour darker than the centre), borders replicated.
fn census5(g: &[u8], w: usize, h: usize) -> Vec<u32> {
    let mut out = vec![0u32; w * h];
    let at = |u: isize, v: isize| -> u8 {
        let u = u.clamp(0, w as isize - 1) as usize;
        let v = v.clamp(0, h as isize - 1) as usize;
        g[v * w + u]
    };
    for v in 0..h as isize {
        for u in 0..w as isize {
            let c = at(u, v);
            let mut bits = 0u32;
            for dv in -2..=2isize {
                for du in -2..=2isize {
                    if du == 0 && dv == 0 {
                        continue;
                    }
                    bits = (bits << 1) | u32::from(at(u + du, v + dv) < c);
                }
            }
            out[v as usize * w + u as usize] = bits;
        }
    }
    out
}

/// Spearman's rank correlation of two equally long samples (ties get their mean rank).
pub fn spearman(a: &[f64], b: &[f64]) -> f64 {
    fn ranks(x: &[f64]) -> Vec<f64> {
        let mut idx: Vec<usize> = (0..x.len()).collect();
        idx.sort_by(|&i, &j| x[i].total_cmp(&x[j]));
        let mut r = vec![0.0; x.len()];
        let mut i = 0;
        while i < idx.len() {
            let mut j = i;
            while j + 1 < idx.len() && x[idx[j + 1]] == x[idx[i]] {
                j += 1;
            }
            let mean = (i + j) as f64 / 2.0 + 1.0;
            for &k in &idx[i..=j] {
                r[k] = mean;
            }
            i = j + 1;
        }
        r
    }
    let (ra, rb) = (ranks(a), ranks(b));
    let n = a.len() as f64;
    let (ma, mb) = (ra.iter().sum::<f64>() / n, rb.iter().sum::<f64>() / n);
    let (mut num, mut da, mut db) = (0.0, 0.0, 0.0);
    for (x, y) in ra.iter().zip(&rb) {
        num += (x - ma) * (y - mb);
        da += (x - ma).powi(2);
        db += (y - mb).powi(2);
    }
    if da == 0.0 || db == 0.0 {
        0.0
    } else {
        num / (da * db).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spearman_of_monotone_and_reversed_samples() {
        let a = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert!((spearman(&a, &[10.0, 20.0, 25.0, 70.0, 71.0]) - 1.0).abs() < 1e-12);
        assert!((spearman(&a, &[5.0, 4.0, 3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
        let r = spearman(&a, &[1.0, 3.0, 2.0, 4.0, 5.0]);
        assert!((r - 0.9).abs() < 1e-12, "{r}");
    }

    #[test]
    fn census_is_zero_on_flat_images_and_sees_an_edge() {
        let flat = vec![7u8; 36];
        assert!(census5(&flat, 6, 6).iter().all(|&c| c == 0));
        let mut edge = vec![0u8; 36];
        for v in 0..6 {
            for u in 3..6 {
                edge[v * 6 + u] = 200;
            }
        }
        let c = census5(&edge, 6, 6);
        assert_eq!(
            c[2 * 6 + 3].count_ones(),
            10,
            "bright pixel with 2 darker columns of 5"
        );
        assert_eq!(c[2 * 6 + 2], 0);
    }
}
