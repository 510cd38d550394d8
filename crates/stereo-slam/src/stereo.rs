//! Depth at the left key points: sparse matching along the rectified rows (ORB on both
//! images, Hamming distance, then SAD sub-pixel refinement with a parabola), or samples of a
//! dense SGBM disparity map from stereo-depth's matcher.

use stereo_cv::io::FloatImage;

use crate::features::{hamming, Features};
use crate::params::StereoParams;

/// A grey 8-bit image borrowed as rows of bytes.
#[derive(Debug, Clone, Copy)]
pub struct GreyView<'a> {
    pub data: &'a [u8],
    pub width: usize,
    pub height: usize,
}

impl GreyView<'_> {
    #[inline]
    fn at(&self, u: usize, v: usize) -> i32 {
        i32::from(self.data[v * self.width + u])
    }
}

/// What the sparse matcher found: the disparity of each left feature (px, sub-pixel, or
/// `None`: no depth), and for the calibration check ([`crate::check`]) each matched
/// feature's index and raw disparity at its best descriptor match over the whole search,
/// the range beyond zero included (px; there a right key point lies right of where a point
/// at infinity would be, so it makes no depth).
#[derive(Debug, Clone, Default)]
pub struct SparseStereo {
    pub disparities_px: Vec<Option<f64>>,
    pub check_px: Vec<(u32, f64)>,
}

/// Disparity (raw `u_l - u_r`, px, sub-pixel) of each left feature matched in the right
/// features with `d + doffs_px` in `(0, max_disparity_px]`, or `None`;
/// right key points are also searched `below_zero_search_px` beyond zero disparity
/// (`d + doffs_px` below zero, where no point in front of the cameras can be) for the check.
pub fn sparse_disparities(
    left: &Features,
    right: &Features,
    left_img: GreyView<'_>,
    right_img: GreyView<'_>,
    params: &StereoParams,
    doffs_px: f64,
) -> SparseStereo {
    let h = left_img.height;
    let mut rows: Vec<Vec<u32>> = vec![Vec::new(); h];
    for (j, p) in right.points.iter().enumerate() {
        let r = params.row_tolerance_px * p.scale;
        let lo = (p.v_px - r).floor().max(0.0) as usize;
        let hi = ((p.v_px + r).ceil().max(0.0) as usize).min(h.saturating_sub(1));
        for row in rows.iter_mut().take(hi + 1).skip(lo) {
            row.push(j as u32);
        }
    }
    // The search is in `d + doffs` (raw `d = u_l - u_r`): in front of the cameras
    // [0, max_disparity_px], so raw [-doffs, max - doffs]; below zero raw
    // [-doffs - search, -doffs), right of it.
    let below_hi = -doffs_px;
    let below_lo = -doffs_px - params.below_zero_search_px;
    let mut out: Vec<Option<f64>> = vec![None; left.len()];
    let mut sad_of: Vec<(usize, i32)> = Vec::new();
    let mut check: Vec<(u32, f64, i32)> = Vec::new();
    for (i, p) in left.points.iter().enumerate() {
        let row = p.v_px.round();
        if row < 0.0 || row as usize >= h {
            continue;
        }
        let (u_min, u_max) = (p.u_px + doffs_px - params.max_disparity_px, p.u_px + doffs_px);
        let mut best = (u32::MAX, usize::MAX);
        let mut best_below = (u32::MAX, usize::MAX);
        for &j in &rows[row as usize] {
            let q = &right.points[j as usize];
            if (q.octave - p.octave).abs() > 1 {
                continue;
            }
            let raw = p.u_px - q.u_px;
            let positive = q.u_px >= u_min && q.u_px <= u_max;
            let below_zero = raw >= below_lo && raw < below_hi;
            if !positive && !below_zero {
                continue;
            }
            let d = hamming(&left.descriptors[i], &right.descriptors[j as usize]);
            if positive && d < best.0 {
                best = (d, j as usize);
            }
            if below_zero && d < best_below.0 {
                best_below = (d, j as usize);
            }
        }
        if best.0 <= params.max_hamming {
            let q = &right.points[best.1];
            if let Some((disparity, cost)) = refine(left_img, right_img, p.u_px, p.v_px, q.u_px, params) {
                if disparity + doffs_px > 0.0 && disparity + doffs_px <= params.max_disparity_px {
                    out[i] = Some(disparity);
                    sad_of.push((i, cost));
                }
                // Refined, a match near zero may land below it: the check counts it there.
                if best.0 <= best_below.0 && disparity >= below_lo {
                    check.push((i as u32, disparity, cost));
                }
            }
        }
        // Beyond zero for the check only, when it is the feature's best match of all.
        if best_below.0 <= params.max_hamming && best_below.0 < best.0 {
            let q = &right.points[best_below.1];
            if let Some((disparity, cost)) = refine(left_img, right_img, p.u_px, p.v_px, q.u_px, params) {
                check.push((i as u32, disparity, cost));
            }
        }
    }
    // Drop matches whose SAD is far above the median (ORB-SLAM's rule: 1.5 * 1.4 * median).
    let mut limit = f64::INFINITY;
    if !sad_of.is_empty() {
        let mut costs: Vec<i32> = sad_of.iter().map(|(_, c)| *c).collect();
        costs.sort_unstable();
        let median = f64::from(costs[costs.len() / 2]);
        limit = 1.5 * 1.4 * median;
        for (i, c) in sad_of {
            if f64::from(c) > limit {
                out[i] = None;
            }
        }
    }
    SparseStereo {
        disparities_px: out,
        check_px: check
            .into_iter()
            .filter(|(_, _, c)| f64::from(*c) <= limit)
            .map(|(i, d, _)| (i, d))
            .collect(),
    }
}

/// SAD refinement on the full-resolution images around a descriptor match (left key point
/// at `u_l, v_l`, right at `u_r`): the sub-pixel disparity of the rounded left pixel and the
/// best SAD, or `None` at the image border, at the end of the search or without a minimum.
fn refine(
    left_img: GreyView<'_>,
    right_img: GreyView<'_>,
    u_l: f64,
    v_l: f64,
    u_r: f64,
    params: &StereoParams,
) -> Option<(f64, i32)> {
    let (ul, vl) = (u_l.round() as i64, v_l.round() as i64);
    let ur0 = u_r.round() as i64;
    let wh = i64::from(params.sad_radius_px);
    let s = i64::from(params.sad_search_px);
    let (wi, hi) = (left_img.width as i64, left_img.height as i64);
    if ul - wh < 0 || ul + wh >= wi || vl - wh < 0 || vl + wh >= hi {
        return None;
    }
    if ur0 - s - wh - 1 < 0 || ur0 + s + wh + 1 >= wi {
        return None;
    }
    let centre_l = left_img.at(ul as usize, vl as usize);
    let mut costs = Vec::with_capacity((2 * s + 1) as usize);
    for k in -s..=s {
        let ur = ur0 + k;
        let centre_r = right_img.at(ur as usize, vl as usize);
        let mut sad = 0i32;
        for dy in -wh..=wh {
            let y = (vl + dy) as usize;
            for dx in -wh..=wh {
                let a = left_img.at((ul + dx) as usize, y) - centre_l;
                let b = right_img.at((ur + dx) as usize, y) - centre_r;
                sad += (a - b).abs();
            }
        }
        costs.push(sad);
    }
    let (kbest, &cbest) = costs.iter().enumerate().min_by_key(|(_, c)| **c)?;
    if kbest == 0 || kbest == costs.len() - 1 {
        return None;
    }
    let (c1, c2, c3) = (
        f64::from(costs[kbest - 1]),
        f64::from(cbest),
        f64::from(costs[kbest + 1]),
    );
    let denom = 2.0 * (c1 + c3 - 2.0 * c2);
    if denom <= 0.0 {
        return None;
    }
    let delta = (c1 - c3) / denom;
    if delta.abs() > 1.0 {
        return None;
    }
    let ur_best = (ur0 + kbest as i64 - s) as f64 + delta;
    // The window is centred on the rounded left position: the disparity is that pixel's.
    Some((ul as f64 - ur_best, cbest))
}

/// Raw disparity of each left feature sampled from a dense map (`+inf` invalid; below zero
/// where the calibration's offset puts far points): bilinear where the four neighbours are
/// valid and within 1 px of each other, else the nearest pixel. Whether it makes a depth
/// (`d + doffs > 0`) is [`crate::geometry::StereoCamera::triangulate`]'s to say.
pub fn sample_disparities(left: &Features, disparity: &FloatImage) -> Vec<Option<f64>> {
    left.points
        .iter()
        .map(|p| sample(disparity, p.u_px, p.v_px))
        .collect()
}

fn sample(d: &FloatImage, u: f64, v: f64) -> Option<f64> {
    let (w, h) = (d.width as i64, d.height as i64);
    let (u0, v0) = (u.floor() as i64, v.floor() as i64);
    if u0 < 0 || v0 < 0 || u0 + 1 >= w || v0 + 1 >= h {
        let (ur, vr) = (u.round() as i64, v.round() as i64);
        if ur < 0 || vr < 0 || ur >= w || vr >= h {
            return None;
        }
        let x = f64::from(d.get(ur as usize, vr as usize));
        return x.is_finite().then_some(x);
    }
    let q = [
        d.get(u0 as usize, v0 as usize),
        d.get(u0 as usize + 1, v0 as usize),
        d.get(u0 as usize, v0 as usize + 1),
        d.get(u0 as usize + 1, v0 as usize + 1),
    ];
    let valid = q.iter().all(|x| x.is_finite());
    if valid {
        let lo = q.iter().copied().fold(f32::INFINITY, f32::min);
        let hi = q.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        if hi - lo <= 1.0 {
            let (a, b) = (u - u0 as f64, v - v0 as f64);
            let top = f64::from(q[0]) * (1.0 - a) + f64::from(q[1]) * a;
            let bot = f64::from(q[2]) * (1.0 - a) + f64::from(q[3]) * a;
            return Some(top * (1.0 - b) + bot * b);
        }
    }
    let (ur, vr) = (u.round() as usize, v.round() as usize);
    let x = f64::from(d.get(ur.min(d.width - 1), vr.min(d.height - 1)));
    x.is_finite().then_some(x)
}
