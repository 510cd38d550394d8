//! Post-processing on float disparity images (px, invalid = non-finite): left-right
//! consistency, hole filling along rows, and a median that ignores invalid pixels.
//!
//! Pure Rust on [`FloatImage`]s so that each step is tested on hand-made inputs.

use stereo_cv::io::FloatImage;

/// Invalidate left disparities that the right view does not confirm.
///
/// `right` holds the right image's disparities as positive values (`u_left = u_right + d`).
/// A left pixel `(u, v)` with disparity `d` is kept when the right pixel `round(u - d)`
/// exists, is valid, and differs from `d` by at most `max_diff_px`.
pub fn left_right_check(left: &mut FloatImage, right: &FloatImage, max_diff_px: f32) {
    let w = left.width;
    for v in 0..left.height {
        for u in 0..w {
            let d = left.get(u, v);
            if !d.is_finite() {
                continue;
            }
            let ur = (u as f32 - d).round();
            let ok = ur >= 0.0 && (ur as usize) < w && {
                let dr = right.get(ur as usize, v);
                dr.is_finite() && (dr - d).abs() <= max_diff_px
            };
            if !ok {
                left.set(u, v, f32::INFINITY);
            }
        }
    }
}

/// Fill every invalid pixel so that the output is dense.
///
/// Along each row, a run of invalid pixels between two valid neighbours `a` (left) and `b`
/// (right) is linearly interpolated when `|a - b| <= max_step_px` (a hole inside one
/// surface), and otherwise takes `min(a, b)`: an occlusion belongs to the farther surface,
/// the background. A run touching the left border (the band where the right image has no
/// match) takes its right neighbour, a run touching the right border its left neighbour.
/// Rows without any valid pixel are then copied from the nearest row that has one.
pub fn fill_holes(d: &mut FloatImage, max_step_px: f32) {
    let (w, h) = (d.width, d.height);
    let mut row_has_value = vec![false; h];
    for (v, has) in row_has_value.iter_mut().enumerate() {
        let row = &mut d.data[v * w..(v + 1) * w];
        *has = fill_row(row, max_step_px);
    }
    // Rows with nothing valid: copy the nearest filled row (above first on ties).
    let filled: Vec<usize> = (0..h).filter(|&v| row_has_value[v]).collect();
    if filled.is_empty() {
        return;
    }
    for (v, &has) in row_has_value.iter().enumerate() {
        if has {
            continue;
        }
        let src = *filled
            .iter()
            .min_by_key(|&&s| (s as isize - v as isize).unsigned_abs())
            .unwrap_or(&filled[0]);
        let (a, b) = (src * w, v * w);
        let copy: Vec<f32> = d.data[a..a + w].to_vec();
        d.data[b..b + w].copy_from_slice(&copy);
    }
}

/// Fill one row in place; false when it has no valid pixel at all.
fn fill_row(row: &mut [f32], max_step_px: f32) -> bool {
    let w = row.len();
    let mut u = 0;
    let mut any = false;
    while u < w {
        if row[u].is_finite() {
            any = true;
            u += 1;
            continue;
        }
        let start = u;
        while u < w && !row[u].is_finite() {
            u += 1;
        }
        let left = (start > 0).then(|| row[start - 1]);
        let right = (u < w).then(|| row[u]);
        match (left, right) {
            (Some(a), Some(b)) if (a - b).abs() <= max_step_px => {
                let span = (u - start + 1) as f32;
                for (k, x) in row[start..u].iter_mut().enumerate() {
                    let t = (k + 1) as f32 / span;
                    *x = a + (b - a) * t;
                }
            }
            (Some(a), Some(b)) => row[start..u].fill(a.min(b)),
            (None, Some(b)) => row[start..u].fill(b),
            (Some(a), None) => row[start..u].fill(a),
            (None, None) => {}
        }
    }
    any
}

/// Median over the valid pixels of each `size x size` window (`size` odd); invalid pixels
/// stay invalid and never enter a median.
pub fn masked_median(d: &FloatImage, size: usize) -> FloatImage {
    let r = (size / 2) as isize;
    let (w, h) = (d.width as isize, d.height as isize);
    let mut out = d.clone();
    let mut buf = Vec::with_capacity(size * size);
    for v in 0..h {
        for u in 0..w {
            if !d.get(u as usize, v as usize).is_finite() {
                continue;
            }
            buf.clear();
            for dv in -r..=r {
                let y = v + dv;
                if y < 0 || y >= h {
                    continue;
                }
                for du in -r..=r {
                    let x = u + du;
                    if x < 0 || x >= w {
                        continue;
                    }
                    let val = d.get(x as usize, y as usize);
                    if val.is_finite() {
                        buf.push(val);
                    }
                }
            }
            let mid = buf.len() / 2;
            buf.select_nth_unstable_by(mid, f32::total_cmp);
            out.set(u as usize, v as usize, buf[mid]);
        }
    }
    out
}

/// Share of finite pixels, 0..=1.
pub fn density(d: &FloatImage) -> f64 {
    if d.data.is_empty() {
        return 0.0;
    }
    d.data.iter().filter(|x| x.is_finite()).count() as f64 / d.data.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    const INF: f32 = f32::INFINITY;

    fn row(values: &[f32]) -> FloatImage {
        FloatImage {
            width: values.len(),
            height: 1,
            data: values.to_vec(),
        }
    }

    #[test]
    fn occlusion_takes_the_background_and_small_steps_interpolate() {
        let mut d = row(&[INF, INF, 5.0, INF, INF, 20.0, INF, 21.0, INF]);
        fill_holes(&mut d, 2.0);
        assert_eq!(d.data[..2], [5.0, 5.0], "left band extends its right neighbour");
        assert_eq!(
            d.data[3..5],
            [5.0, 5.0],
            "occlusion takes the lower (background) side"
        );
        assert_eq!(d.data[6], 20.5, "a hole inside one surface is interpolated");
        assert_eq!(d.data[8], 21.0, "right border extends its left neighbour");
    }

    #[test]
    fn empty_rows_copy_the_nearest_row() {
        let mut d = FloatImage {
            width: 2,
            height: 3,
            data: vec![INF, INF, 3.0, 4.0, INF, INF],
        };
        fill_holes(&mut d, 1.0);
        assert_eq!(d.data, vec![3.0, 4.0, 3.0, 4.0, 3.0, 4.0]);
    }

    #[test]
    fn left_right_check_drops_unconfirmed_pixels() {
        // Left pixel 3 has d = 2 -> right pixel 1 must say 2.
        let mut left = row(&[INF, INF, INF, 2.0, 2.0]);
        let right = row(&[INF, 2.0, 7.0, INF, INF]);
        left_right_check(&mut left, &right, 1.0);
        assert_eq!(left.data[3], 2.0);
        assert!(left.data[4].is_infinite(), "right pixel 2 disagrees (7 vs 2)");
    }

    #[test]
    fn masked_median_ignores_invalid_pixels() {
        let d = row(&[1.0, INF, 100.0, 2.0, 3.0]);
        let m = masked_median(&d, 3);
        assert!(m.data[1].is_infinite());
        assert_eq!(m.data[3], 3.0);
        assert_eq!(m.data[0], 1.0);
    }
}
