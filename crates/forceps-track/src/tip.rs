//! The tip's disparity and position from the disparities inside the tracked box.
//!
//! 1. Only valid (finite, positive) disparities count; invalid ones are never averaged in.
//! 2. The instrument is in front of the tissue, so it has the larger disparities: the valid
//!    values are split in two by Otsu's threshold on their histogram (0.25 px bins). When
//!    the two classes are not clearly apart (means closer than [`TipParams::min_gap_px`]),
//!    the box is taken to show one surface and every valid pixel counts.
//! 3. The instrument's pixels (near class) form a mask. The shaft enters the box through
//!    its border: the *entry* is the mean of the mask pixels on the border, the *axis* runs
//!    from the entry to the mask's centroid, and the **tip** is the mean of the mask pixels
//!    farthest along that axis (the last [`TipParams::tip_quantile`] of the projections).
//!    When the mask does not touch the border, the axis is the mask's principal axis,
//!    pointed away from the border nearest to the centroid.
//! 4. The tip disparity is the median of the instrument pixels within
//!    [`TipParams::tip_radius_frac`] of the box size around the tip (all instrument pixels
//!    when fewer than 8 are that close).

/// Tuning of the tip rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TipParams {
    /// Two clusters must have means this far apart to be told apart, px.
    pub min_gap_px: f32,
    /// Smallest share of the box that must have a valid disparity.
    pub min_valid_frac: f32,
    /// Share of instrument pixels (farthest along the axis) averaged into the tip.
    pub tip_quantile: f32,
    /// Radius around the tip for its disparity, as a share of the box's smaller side.
    pub tip_radius_frac: f32,
}

impl Default for TipParams {
    fn default() -> Self {
        Self {
            min_gap_px: 1.5,
            min_valid_frac: 0.05,
            tip_quantile: 0.03,
            tip_radius_frac: 0.2,
        }
    }
}

/// What the box's disparities say about the tip. Coordinates are box pixels
/// (column, row) in pixel-centre convention.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TipEstimate {
    pub disparity_px: f32,
    pub tip_u: f64,
    pub tip_v: f64,
    /// Median disparity of all instrument pixels in the box.
    pub instrument_disparity_px: f32,
    /// Otsu threshold between tissue and instrument (None: one surface).
    pub threshold_px: Option<f32>,
    pub instrument_px: usize,
    pub valid_px: usize,
}

/// Estimate the tip from a `width x height` box of disparities, row-major
/// (`values[v * width + u]`), NaN/inf/non-positive = invalid.
pub fn estimate_tip(values: &[f32], width: usize, height: usize, p: &TipParams) -> Option<TipEstimate> {
    if width == 0 || height == 0 || values.len() != width * height {
        return None;
    }
    let valid: Vec<f32> = values.iter().copied().filter(|d| is_valid(*d)).collect();
    if valid.len() < 16 || (valid.len() as f32) < p.min_valid_frac * values.len() as f32 {
        return None;
    }
    let threshold = split_near_far(&valid, p.min_gap_px);
    let lower = threshold.unwrap_or(f32::NEG_INFINITY);
    let mut pts: Vec<(f64, f64, f32)> = Vec::new();
    for v in 0..height {
        for u in 0..width {
            let d = values[v * width + u];
            if is_valid(d) && d >= lower {
                pts.push((u as f64, v as f64, d));
            }
        }
    }
    if pts.is_empty() {
        return None;
    }
    let mut all: Vec<f32> = pts.iter().map(|p| p.2).collect();
    let instrument_disparity_px = median(&mut all)?;
    let (tip_u, tip_v) = tip_point(&pts, width, height, p.tip_quantile);
    let r = f64::from(p.tip_radius_frac) * width.min(height) as f64;
    let mut near: Vec<f32> = pts
        .iter()
        .filter(|(u, v, _)| (u - tip_u).powi(2) + (v - tip_v).powi(2) <= r * r)
        .map(|p| p.2)
        .collect();
    let disparity_px = if near.len() >= 8 {
        median(&mut near)?
    } else {
        instrument_disparity_px
    };
    Some(TipEstimate {
        disparity_px,
        tip_u,
        tip_v,
        instrument_disparity_px,
        threshold_px: threshold,
        instrument_px: pts.len(),
        valid_px: valid.len(),
    })
}

/// A usable disparity: finite and positive.
pub fn is_valid(d: f32) -> bool {
    d.is_finite() && d > 0.0
}

/// Median (upper median for an even count); `None` for an empty slice.
pub fn median(values: &mut [f32]) -> Option<f32> {
    if values.is_empty() {
        return None;
    }
    let k = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(k, f32::total_cmp);
    Some(*m)
}

/// Otsu's threshold between far (tissue) and near (instrument) disparities: the lowest
/// disparity of the near class, or `None` when the classes are not `min_gap_px` apart.
pub fn split_near_far(valid: &[f32], min_gap_px: f32) -> Option<f32> {
    const BIN_PX: f32 = 0.25;
    let lo = valid.iter().copied().fold(f32::INFINITY, f32::min);
    let hi = valid.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    if hi - lo < min_gap_px || !(hi - lo).is_finite() {
        return None;
    }
    let bins = ((hi - lo) / BIN_PX) as usize + 1;
    let mut hist = vec![0u64; bins];
    for &d in valid {
        hist[(((d - lo) / BIN_PX) as usize).min(bins - 1)] += 1;
    }
    let total = valid.len() as f64;
    let centre = |i: usize| f64::from(lo) + (i as f64 + 0.5) * f64::from(BIN_PX);
    let sum_all: f64 = hist.iter().enumerate().map(|(i, &c)| c as f64 * centre(i)).sum();
    let (mut w0, mut s0) = (0.0, 0.0);
    let mut best = (f64::NEG_INFINITY, 0usize, 0.0, 0.0);
    for (i, &c) in hist.iter().enumerate().take(bins - 1) {
        w0 += c as f64;
        s0 += c as f64 * centre(i);
        let w1 = total - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let (m0, m1) = (s0 / w0, (sum_all - s0) / w1);
        let between = w0 * w1 * (m0 - m1).powi(2);
        if between > best.0 {
            best = (between, i, m0, m1);
        }
    }
    let (_, i, m0, m1) = best;
    (best.0.is_finite() && m1 - m0 >= f64::from(min_gap_px)).then(|| lo + (i + 1) as f32 * BIN_PX)
}

fn tip_point(pts: &[(f64, f64, f32)], width: usize, height: usize, quantile: f32) -> (f64, f64) {
    let n = pts.len() as f64;
    let cx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let cy = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let (wm, hm) = (width as f64 - 1.0, height as f64 - 1.0);
    let on_border: Vec<_> = pts
        .iter()
        .filter(|p| p.0 <= 0.0 || p.1 <= 0.0 || p.0 >= wm || p.1 >= hm)
        .collect();
    let mut dir = if on_border.is_empty() {
        (0.0, 0.0)
    } else {
        let m = on_border.len() as f64;
        let ex = on_border.iter().map(|p| p.0).sum::<f64>() / m;
        let ey = on_border.iter().map(|p| p.1).sum::<f64>() / m;
        (cx - ex, cy - ey)
    };
    if dir.0.hypot(dir.1) < 1.0 {
        // Principal axis of the mask, pointing away from the nearest border.
        let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
        for p in pts {
            let (dx, dy) = (p.0 - cx, p.1 - cy);
            sxx += dx * dx;
            syy += dy * dy;
            sxy += dx * dy;
        }
        let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        let mut axis = (angle.cos(), angle.sin());
        let away = [
            (cx, (1.0, 0.0)),
            (wm - cx, (-1.0, 0.0)),
            (cy, (0.0, 1.0)),
            (hm - cy, (0.0, -1.0)),
        ]
        .into_iter()
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map_or((1.0, 0.0), |a| a.1);
        if axis.0 * away.0 + axis.1 * away.1 < 0.0 {
            axis = (-axis.0, -axis.1);
        }
        dir = axis;
    }
    let norm = dir.0.hypot(dir.1);
    let dir = (dir.0 / norm, dir.1 / norm);
    let mut proj: Vec<(f64, usize)> = pts
        .iter()
        .enumerate()
        .map(|(i, p)| (p.0 * dir.0 + p.1 * dir.1, i))
        .collect();
    proj.sort_by(|a, b| b.0.total_cmp(&a.0));
    let k = ((quantile as f64 * n).ceil() as usize).clamp(3.min(pts.len()), pts.len());
    let (sx, sy) = proj[..k]
        .iter()
        .fold((0.0, 0.0), |acc, &(_, i)| (acc.0 + pts[i].0, acc.1 + pts[i].1));
    (sx / k as f64, sy / k as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 60x40 box: tissue at 20 px, a horizontal shaft 8 px thick entering from the left
    /// edge at 35 px, ending at column `end`; a few invalid and a few wild pixels.
    fn scene(end: usize) -> Vec<f32> {
        let (w, h) = (60, 40);
        let mut v = vec![20.0f32; w * h];
        for row in 16..24 {
            for col in 0..=end {
                v[row * w + col] = 35.0;
            }
        }
        for i in (0..v.len()).step_by(7) {
            v[i] = f32::NAN;
        }
        for i in (3..v.len()).step_by(41) {
            v[i] = if i % 2 == 0 { -1.0 } else { f32::INFINITY }; // invalid, never averaged in
        }
        v
    }

    #[test]
    fn instrument_disparity_ignores_tissue_and_invalid_pixels() {
        let est = estimate_tip(&scene(40), 60, 40, &TipParams::default()).unwrap();
        assert_eq!(est.disparity_px, 35.0);
        assert_eq!(est.instrument_disparity_px, 35.0);
        let t = est.threshold_px.unwrap();
        assert!(t > 20.0 && t <= 35.0, "{t}");
    }

    #[test]
    fn tip_is_the_far_end_of_the_shaft() {
        const TIP_TOL_PX: f64 = 1.0;
        let est = estimate_tip(&scene(40), 60, 40, &TipParams::default()).unwrap();
        assert!((est.tip_u - 40.0).abs() <= TIP_TOL_PX, "{est:?}");
        assert!((est.tip_v - 19.5).abs() <= 2.0, "{est:?}");
    }

    #[test]
    fn a_single_surface_uses_every_valid_pixel() {
        let mut v: Vec<f32> = (0..400).map(|i| 30.0 + (i % 5) as f32 * 0.1).collect();
        v[7] = f32::NAN;
        let est = estimate_tip(&v, 20, 20, &TipParams::default()).unwrap();
        assert!(est.threshold_px.is_none());
        assert!((est.instrument_disparity_px - 30.2).abs() < 1e-4);
    }

    #[test]
    fn too_few_valid_pixels_give_no_estimate() {
        let v = vec![f32::NAN; 400];
        assert!(estimate_tip(&v, 20, 20, &TipParams::default()).is_none());
    }

    #[test]
    fn otsu_separates_two_surfaces() {
        let mut v: Vec<f32> = vec![10.0; 300];
        v.extend(std::iter::repeat_n(18.0, 100));
        let t = split_near_far(&v, 1.5).unwrap();
        assert!(t > 10.0 && t <= 18.0);
        assert!(split_near_far(&[5.0, 5.5, 6.0], 1.5).is_none());
    }
}
