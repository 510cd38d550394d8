//! Sub-pixel refinement of a disparity map against the images themselves: per pixel, a few
//! Gauss-Newton steps on the sum of squared differences between a left window and the right
//! window shifted by the (fractional) disparity, sampled bilinearly. It removes the
//! pull towards whole pixels of the matcher's parabolic fit ("pixel locking").

use stereo_cv::io::FloatImage;

/// Settings of [`refine_subpixel`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefineOptions {
    /// Window half-size, px (window side `2 * radius + 1`).
    pub radius: usize,
    /// Gauss-Newton iterations.
    pub iterations: usize,
    /// Largest total change allowed, px; a pixel whose refinement goes further keeps its
    /// input value.
    pub max_change_px: f32,
    /// Minimum mean squared x-gradient in the window (grey levels^2 / px^2): flat windows
    /// keep their input value.
    pub min_gradient_sq: f32,
}

/// Refine `disp` (left image, px, non-finite = invalid, left untouched) against the grey
/// images `left` and `right` (same size, any scale of grey levels).
pub fn refine_subpixel(
    disp: &FloatImage,
    left: &FloatImage,
    right: &FloatImage,
    o: RefineOptions,
) -> FloatImage {
    let (w, h) = (disp.width, disp.height);
    let r = o.radius as isize;
    let grad = x_gradient(right);
    let mut out = disp.clone();
    for v in r..(h as isize - r) {
        for u in r..(w as isize - r) {
            let d0 = disp.get(u as usize, v as usize);
            if !d0.is_finite() {
                continue;
            }
            let mut d = d0;
            let mut ok = true;
            for _ in 0..o.iterations {
                let (mut num, mut den) = (0.0f32, 0.0f32);
                for dv in -r..=r {
                    let y = (v + dv) as usize;
                    for du in -r..=r {
                        let x = (u + du) as f32 - d;
                        if x < 0.0 || x > (w - 1) as f32 {
                            ok = false;
                            break;
                        }
                        let il = left.get((u + du) as usize, y);
                        let ir = sample(right, x, y);
                        let g = sample(&grad, x, y);
                        // I_R(x - d - delta) ~ I_R(x - d) - g * delta
                        let res = il - ir;
                        num += res * g;
                        den += g * g;
                    }
                    if !ok {
                        break;
                    }
                }
                let n = ((2 * r + 1) * (2 * r + 1)) as f32;
                if !ok || den / n < o.min_gradient_sq {
                    ok = false;
                    break;
                }
                // Minimise sum (res + g * delta)^2 over delta, where d' = d + delta.
                let delta = -num / den;
                d += delta;
                if (d - d0).abs() > o.max_change_px {
                    ok = false;
                    break;
                }
                if delta.abs() < 1e-3 {
                    break;
                }
            }
            if ok && d.is_finite() {
                out.set(u as usize, v as usize, d);
            }
        }
    }
    out
}

/// Central-difference x-gradient (one-sided at the borders).
fn x_gradient(img: &FloatImage) -> FloatImage {
    let (w, h) = (img.width, img.height);
    let mut g = FloatImage::new(w, h, 0.0);
    if w < 2 {
        return g;
    }
    for v in 0..h {
        for u in 0..w {
            let a = img.get(u.saturating_sub(1), v);
            let b = img.get((u + 1).min(w - 1), v);
            let span = ((u + 1).min(w - 1) - u.saturating_sub(1)) as f32;
            g.set(u, v, (b - a) / span);
        }
    }
    g
}

/// Linear interpolation along the row `y` at column `x` (0 <= x <= w - 1).
fn sample(img: &FloatImage, x: f32, y: usize) -> f32 {
    let x0 = x.floor() as usize;
    let x1 = (x0 + 1).min(img.width - 1);
    let t = x - x0 as f32;
    img.get(x0, y) * (1.0 - t) + img.get(x1, y) * t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_fractional_shift_of_a_smooth_texture() {
        // Right image = left image shifted by 7.3 px; start from the integer 7.
        let (w, h) = (80, 9);
        let f = |x: f32| 100.0 + 60.0 * (0.35 * x).sin() + 30.0 * (0.11 * x + 1.0).cos();
        let mut left = FloatImage::new(w, h, 0.0);
        let mut right = FloatImage::new(w, h, 0.0);
        for v in 0..h {
            for u in 0..w {
                left.set(u, v, f(u as f32));
                right.set(u, v, f(u as f32 + 7.3));
            }
        }
        let disp = FloatImage::new(w, h, 7.0);
        let opts = RefineOptions {
            radius: 2,
            iterations: 5,
            max_change_px: 1.0,
            min_gradient_sq: 1.0,
        };
        let out = refine_subpixel(&disp, &left, &right, opts);
        let d = out.get(40, 4);
        // Linear interpolation of an 18 px period flattens it a little: ~0.02 px of bias.
        assert!((d - 7.3).abs() < 0.03, "refined {d}");
    }
}
