//! Slanted-plane fill: invalid disparities inside an image segment take the value of the
//! plane `d = a * u + b * v + c` fitted robustly to the segment's valid disparities.
//!
//! A segment of the left image (a region of one colour, from OpenCV's graph-based
//! segmentation, see `Matcher`) is assumed to be one planar surface, which holds for car
//! paint, walls and road, where block matching leaves holes (specular or textureless
//! patches) that the left-right check rejects. A plane in disparity space is a plane in 3D
//! (for a rectified pair, disparity is affine in `u`, `v` on a 3D plane), so the fill is
//! geometry, not smoothing: a slanted surface keeps its slant across the hole, where the row
//! fill of [`crate::post::fill_holes`] would interpolate it flat or take the background.
//!
//! The fit: RANSAC (3 valid pixels per hypothesis, [`PlaneFillOptions::iterations`]
//! hypotheses from a ChaCha8 generator seeded with the segment's label, so the result is
//! the same on every run, each scored on at most 512 of the segment's points spread evenly),
//! inliers within [`PlaneFillOptions::inlier_px`], then a least squares refit on all the
//! inliers. A segment is filled only when it has at least
//! [`PlaneFillOptions::min_support_px`] valid pixels and the plane explains at least
//! [`PlaneFillOptions::min_inlier_share`] of them; other segments keep their holes for the
//! row fill.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stereo_cv::io::FloatImage;

/// Most points a RANSAC hypothesis is scored on.
const SCORED_POINTS: usize = 512;

/// Settings of [`plane_fill`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneFillOptions {
    /// Largest |d - plane(u, v)| of an inlier, px.
    pub inlier_px: f32,
    /// Fewest valid pixels a segment needs to be fitted.
    pub min_support_px: usize,
    /// Smallest share of the valid pixels the plane must explain, 0..=1.
    pub min_inlier_share: f32,
    /// RANSAC hypotheses per segment.
    pub iterations: usize,
    /// Filled values are clamped to this range, px (the searched disparities).
    pub range_px: (f32, f32),
}

/// Fill the invalid (non-finite) pixels of `d` segment by segment (`labels`: one label
/// `>= 0` per pixel, row-major, the size of `d`) with each segment's plane; returns how
/// many pixels were filled. Valid pixels are never changed.
pub fn plane_fill(d: &mut FloatImage, labels: &[i32], opts: PlaneFillOptions) -> usize {
    let (w, n) = (d.width, d.data.len());
    if labels.len() != n || n == 0 {
        return 0;
    }
    // Pixels grouped by label (counting sort).
    let count = labels.iter().copied().max().unwrap_or(0).max(0) as usize + 1;
    let mut start = vec![0usize; count + 1];
    for &l in labels {
        start[l.max(0) as usize + 1] += 1;
    }
    for k in 0..count {
        start[k + 1] += start[k];
    }
    let mut next = start.clone();
    let mut order = vec![0usize; n];
    for (i, &l) in labels.iter().enumerate() {
        let s = &mut next[l.max(0) as usize];
        order[*s] = i;
        *s += 1;
    }
    let mut filled = 0;
    let mut valid: Vec<(f64, f64, f64)> = Vec::new();
    for label in 0..count {
        let pixels = &order[start[label]..start[label + 1]];
        if pixels.iter().all(|&i| d.data[i].is_finite()) {
            continue;
        }
        valid.clear();
        valid.extend(
            pixels
                .iter()
                .filter(|&&i| d.data[i].is_finite())
                .map(|&i| ((i % w) as f64, (i / w) as f64, f64::from(d.data[i]))),
        );
        if valid.len() < opts.min_support_px.max(3) {
            continue;
        }
        let Some(plane) = fit_plane(&valid, opts, label as u64) else {
            continue;
        };
        let (lo, hi) = opts.range_px;
        for &i in pixels {
            if !d.data[i].is_finite() {
                let (u, v) = ((i % w) as f64, (i / w) as f64);
                let value = (plane[0] * u + plane[1] * v + plane[2]) as f32;
                d.data[i] = value.clamp(lo, hi);
                filled += 1;
            }
        }
    }
    filled
}

/// RANSAC then a least-squares refit on the inliers; `None` when no plane explains
/// enough of the points.
fn fit_plane(points: &[(f64, f64, f64)], opts: PlaneFillOptions, seed: u64) -> Option<[f64; 3]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let tol = f64::from(opts.inlier_px);
    // Hypotheses are scored on at most SCORED_POINTS points spread evenly over the segment
    // (large segments: road, walls); the refit uses every point.
    let stride = points.len().div_ceil(SCORED_POINTS).max(1);
    let inliers_of = |p: &[f64; 3]| {
        points
            .iter()
            .step_by(stride)
            .filter(|(u, v, d)| (p[0] * u + p[1] * v + p[2] - d).abs() <= tol)
            .count()
    };
    let mut best: Option<([f64; 3], usize)> = None;
    for _ in 0..opts.iterations {
        let a = points[rng.gen_range(0..points.len())];
        let b = points[rng.gen_range(0..points.len())];
        let c = points[rng.gen_range(0..points.len())];
        let Some(p) = solve3(
            [[a.0, a.1, 1.0], [b.0, b.1, 1.0], [c.0, c.1, 1.0]],
            [a.2, b.2, c.2],
        ) else {
            continue;
        };
        let k = inliers_of(&p);
        if best.is_none_or(|(_, bk)| k > bk) {
            best = Some((p, k));
        }
    }
    let (p, k) = best?;
    if (k as f32) < opts.min_inlier_share * points.len().div_ceil(stride) as f32 {
        return None;
    }
    // Normal equations of the inliers, centred for conditioning.
    let inl: Vec<_> = points
        .iter()
        .filter(|(u, v, d)| (p[0] * u + p[1] * v + p[2] - d).abs() <= tol)
        .collect();
    let m = inl.len() as f64;
    let (cu, cv) = (
        inl.iter().map(|q| q.0).sum::<f64>() / m,
        inl.iter().map(|q| q.1).sum::<f64>() / m,
    );
    let (mut a, mut r) = ([[0.0f64; 3]; 3], [0.0f64; 3]);
    for q in &inl {
        let x = [q.0 - cu, q.1 - cv, 1.0];
        for i in 0..3 {
            for j in 0..3 {
                a[i][j] += x[i] * x[j];
            }
            r[i] += x[i] * q.2;
        }
    }
    match solve3(a, r) {
        Some(s) => Some([s[0], s[1], s[2] - s[0] * cu - s[1] * cv]),
        // Too few distinct inliers to refit (all on a line): keep the hypothesis.
        None => Some(p),
    }
}

/// Solve the 3x3 system `a x = r` by Cramer's rule; `None` when it is (nearly) singular.
fn solve3(a: [[f64; 3]; 3], r: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&a);
    let scale = a.iter().flatten().map(|x| x.abs()).fold(0.0, f64::max).max(1e-12);
    if d.abs() <= 1e-9 * scale.powi(3) {
        return None;
    }
    let mut x = [0.0; 3];
    for (k, xk) in x.iter_mut().enumerate() {
        let mut m = a;
        for i in 0..3 {
            m[i][k] = r[i];
        }
        *xk = det(&m) / d;
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    const OPTS: PlaneFillOptions = PlaneFillOptions {
        inlier_px: 1.0,
        min_support_px: 10,
        min_inlier_share: 0.5,
        iterations: 50,
        range_px: (0.0, 64.0),
    };

    /// A slanted plane with a hole and a few wrong matches: the hole gets the plane, not
    /// the flat value a row fill would give, and the wrong matches do not tilt it.
    #[test]
    fn a_hole_in_a_slanted_plane_takes_the_plane() {
        let (w, h) = (40usize, 20usize);
        let truth = |u: usize, v: usize| 10.0 + 0.25 * u as f32 + 0.1 * v as f32;
        let mut d = FloatImage::new(w, h, 0.0);
        for v in 0..h {
            for u in 0..w {
                let hole = (10..30).contains(&u) && (5..15).contains(&v);
                let wrong = (u * 7 + v * 3) % 23 == 0;
                d.set(
                    u,
                    v,
                    if hole {
                        f32::INFINITY
                    } else if wrong {
                        50.0
                    } else {
                        truth(u, v)
                    },
                );
            }
        }
        let labels = vec![0; w * h];
        let filled = plane_fill(&mut d, &labels, OPTS);
        assert_eq!(filled, 200);
        for v in 5..15 {
            for u in 10..30 {
                assert!(
                    (d.get(u, v) - truth(u, v)).abs() < 1e-3,
                    "({u}, {v}) = {}",
                    d.get(u, v)
                );
            }
        }
    }

    /// Each segment gets its own plane; a segment without enough support keeps its hole;
    /// the values are clamped to the searched range.
    #[test]
    fn segments_are_fitted_apart_and_weak_ones_are_left() {
        let (w, h) = (30usize, 10usize);
        let mut d = FloatImage::new(w, h, f32::INFINITY);
        let mut labels = vec![0; w * h];
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                labels[i] = (u / 10) as i32;
                let value = match u / 10 {
                    0 => 5.0,
                    1 => 20.0 + 3.0 * u as f32,
                    _ => 7.0,
                };
                // Segment 2 has only 5 valid pixels (< min_support_px).
                let keep = if u / 10 == 2 {
                    v == 0 && u < 25
                } else {
                    u % 10 != 5
                };
                if keep {
                    d.data[i] = value;
                }
            }
        }
        plane_fill(&mut d, &labels, OPTS);
        assert_eq!(d.get(5, 3), 5.0);
        // 20 + 3 * 15 = 65 is beyond the range 0..=64.
        assert_eq!(d.get(15, 3), 64.0);
        assert!(d.get(22, 5).is_infinite(), "a weak segment keeps its hole");
    }
}
