//! Self-calibration of the stereo disparity offset (`Z = f B / (d + doffs)`,
//! docs/conventions.md) from the motion of the first frames, without ground truth.
//!
//! A wrong offset makes depth wrong by `(d + error) / d`, more for far points than for near
//! ones, so near and far points disagree about the length of the camera's translation
//! between two frames. For each pair of consecutive frames the points of the first are
//! matched to the key points of the second (mutual nearest Hamming) and split at the depth
//! limit of the tracker (`max_depth_baselines`): near and far. Each half gets its own PnP
//! RANSAC (within one half the depth error is nearly uniform, so the inliers do not depend
//! on the offset), then for each offset tried the pose is refined on that half's inliers
//! with the offset applied ([`crate::refine`], left and right reprojection errors). The
//! pair's offset is where `ln(|t_far| / |t_near|)` crosses zero; the estimate is the median
//! over pairs, its standard error from their spread. A still or purely rotating camera gives
//! no translation to compare, few crossings and a large spread: the estimate is not used.

use opencv::core::{Mat, Point2f, Point3f, Vector};
use rayon::prelude::*;
use serde::Serialize;

use crate::error::SlamError;
use crate::features::hamming;
use crate::geometry::StereoCamera;
use crate::params::SlamParams;
use crate::refine::{refine_pose, Observation};
use crate::tracker::{pnp_ransac, pose_of_mats, Measured};

/// Offsets tried on each side of the calibration's, in steps of `offset_search_px / STEPS`.
const STEPS: usize = 12;
/// A half (near or far points of a pair) needs this many RANSAC inliers.
const MIN_HALF_INLIERS: usize = 15;
/// The estimate needs this many pairs whose halves agree somewhere in the range tried.
const MIN_CROSSINGS: usize = 5;
/// Translations shorter than this many baselines (per pair) say nothing about depth.
const MIN_TRANSLATION_BASELINES: f64 = 0.05;

/// What [`estimate_disparity_offset`] found.
#[derive(Debug, Clone, Serialize)]
pub struct OffsetEstimate {
    /// The median offset over pairs, px (the calibration's doffs included).
    pub estimate_px: Option<f64>,
    /// Its standard error, px.
    pub sigma_px: Option<f64>,
    /// Whether the tracker uses it (standard error at most `offset_max_sigma_px`).
    pub used: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// Pairs of consecutive frames tried, and each one's offset (where near and far agree).
    pub pairs: usize,
    pub crossings_px: Vec<f64>,
}

/// Estimate the offset from `frames` (consecutive, in order); `cam.doffs_px` is the start.
pub fn estimate_disparity_offset(
    cam: &StereoCamera,
    frames: &[Measured],
    params: &SlamParams,
) -> Result<OffsetEstimate, SlamError> {
    let s = &params.stereo;
    let base = cam.doffs_px;
    let step = s.offset_search_px / STEPS as f64;
    let offsets: Vec<f64> = (0..=2 * STEPS)
        .map(|k| base - s.offset_search_px + k as f64 * step)
        .collect();
    // Disparities that stay positive with every offset tried; near from the depth limit.
    let min_disparity = s.offset_search_px - base + 0.5;
    let split = cam.fx_px / s.max_depth_baselines - base;
    let mut out = OffsetEstimate {
        estimate_px: None,
        sigma_px: None,
        used: false,
        reason: None,
        pairs: frames.len().saturating_sub(1),
        crossings_px: Vec::new(),
    };
    // Pairs in parallel; each gives its crossing, if any.
    let crossings: Vec<Option<f64>> = frames
        .par_windows(2)
        .map(|w| pair_crossing(cam, &w[0], &w[1], &offsets, min_disparity, split, params))
        .collect::<Result<_, _>>()?;
    out.crossings_px = crossings.into_iter().flatten().collect();
    let n = out.crossings_px.len();
    if n < MIN_CROSSINGS {
        out.reason = Some(format!(
            "{n} pairs of frames had near and far points agree within the range tried ({MIN_CROSSINGS} needed; too little translation or too few points)"
        ));
        return Ok(out);
    }
    let mut x = out.crossings_px.clone();
    x.sort_by(f64::total_cmp);
    let median = x[n / 2];
    let mut dev: Vec<f64> = x.iter().map(|v| (v - median).abs()).collect();
    dev.sort_by(f64::total_cmp);
    // Standard error of a median: 1.2533 sigma / sqrt(n), sigma = 1.4826 MAD.
    let sigma = 1.2533 * 1.4826 * dev[n / 2] / (n as f64).sqrt();
    out.estimate_px = Some(median);
    out.sigma_px = Some(sigma);
    if sigma <= s.offset_max_sigma_px {
        out.used = true;
    } else {
        out.reason = Some(format!(
            "standard error {sigma:.3} px is above offset_max_sigma_px {} px",
            s.offset_max_sigma_px
        ));
    }
    Ok(out)
}

/// Where one pair's far and near halves agree on the translation length, px.
fn pair_crossing(
    cam: &StereoCamera,
    first: &Measured,
    second: &Measured,
    offsets: &[f64],
    min_disparity: f64,
    split: f64,
    params: &SlamParams,
) -> Result<Option<f64>, SlamError> {
    let k = stereo_cv::mat::to_mat(&cam.k())?;
    let matches = mutual_matches(first, second, params.tracking.max_hamming);
    let mut lengths = Vec::new();
    for near in [true, false] {
        let half: Vec<(usize, usize)> = matches
            .iter()
            .copied()
            .filter(|&(a, _)| {
                first.disparities_px[a].is_some_and(|d| d >= min_disparity && (d >= split) == near)
            })
            .collect();
        let Some(l) = half_lengths(cam, &k, first, second, &half, offsets, params)? else {
            return Ok(None);
        };
        lengths.push(l);
    }
    let [near, far] = &lengths[..] else {
        return Ok(None);
    };
    if near
        .iter()
        .chain(far)
        .any(|&t| t < MIN_TRANSLATION_BASELINES * cam.baseline_mm)
    {
        return Ok(None);
    }
    let log_ratio: Vec<f64> = far.iter().zip(near).map(|(f, n)| (f / n).ln()).collect();
    Ok(zero_crossing(offsets, &log_ratio))
}

/// The translation length (mm) found from one half of a pair at each offset, or `None`
/// when the half has too few RANSAC inliers.
fn half_lengths(
    cam: &StereoCamera,
    k: &Mat,
    first: &Measured,
    second: &Measured,
    half: &[(usize, usize)],
    offsets: &[f64],
    params: &SlamParams,
) -> Result<Option<Vec<f64>>, SlamError> {
    if half.len() < MIN_HALF_INLIERS {
        return Ok(None);
    }
    let obs0 = observations(cam, first, second, half);
    if obs0.len() != half.len() {
        return Ok(None);
    }
    let object: Vector<Point3f> = obs0
        .iter()
        .map(|o| {
            let p = o.point_world_mm;
            Point3f::new(p.x as f32, p.y as f32, p.z as f32)
        })
        .collect();
    let image: Vector<Point2f> = obs0
        .iter()
        .map(|o| Point2f::new(o.u_px as f32, o.v_px as f32))
        .collect();
    let Some((rvec, tvec, inl)) = pnp_ransac(
        &object,
        &image,
        k,
        &params.tracking,
        params.tracking.ransac_iterations,
    )?
    else {
        return Ok(None);
    };
    if inl.len() < MIN_HALF_INLIERS {
        return Ok(None);
    }
    let Some(start) = pose_of_mats(&rvec, &tvec)? else {
        return Ok(None);
    };
    let inliers: Vec<(usize, usize)> = inl.iter().map(|i| half[i as usize]).collect();
    Ok(Some(
        offsets
            .iter()
            .map(|&doffs| {
                let mut c = *cam;
                c.doffs_px = doffs;
                let obs = observations(&c, first, second, &inliers);
                refine_pose(&c, &start, &obs, 4).0.translation.vector.norm()
            })
            .collect(),
    ))
}

/// The observations of matched points, triangulated with `cam` (and its offset).
fn observations(
    cam: &StereoCamera,
    first: &Measured,
    second: &Measured,
    matches: &[(usize, usize)],
) -> Vec<Observation> {
    matches
        .iter()
        .filter_map(|&(a, b)| {
            let fa = &first.features.points[a];
            let fb = &second.features.points[b];
            let x = cam.triangulate(fa.u_px, fa.v_px, first.disparities_px[a]?)?;
            Some(Observation {
                point_world_mm: x,
                u_px: fb.u_px,
                v_px: fb.v_px,
                // The measured right column; the refinement predicts it with the offset of
                // the camera it is given, the one used here.
                u_right_px: second.disparities_px[b].map(|d| fb.u_px - d),
                inv_sigma2: fb.inv_sigma2(),
                rotation_only: false,
            })
        })
        .collect()
}

/// Mutual nearest neighbours (Hamming, within `max_hamming`) from the first frame's features
/// with a disparity to all of the second's: `(index in first, index in second)`.
fn mutual_matches(first: &Measured, second: &Measured, max_hamming: u32) -> Vec<(usize, usize)> {
    let usable: Vec<usize> = (0..first.features.len())
        .filter(|&i| first.disparities_px[i].is_some())
        .collect();
    let mut best_of_second = vec![(u32::MAX, usize::MAX); second.features.len()];
    let mut best_of_first = Vec::with_capacity(usable.len());
    for (qi, &a) in usable.iter().enumerate() {
        let da = &first.features.descriptors[a];
        let mut best = (u32::MAX, usize::MAX);
        for (b, db) in second.features.descriptors.iter().enumerate() {
            let d = hamming(da, db);
            if d < best.0 {
                best = (d, b);
            }
            if d < best_of_second[b].0 {
                best_of_second[b] = (d, qi);
            }
        }
        best_of_first.push(best);
    }
    best_of_first
        .iter()
        .enumerate()
        .filter(|(qi, (d, b))| *d <= max_hamming && *b != usize::MAX && best_of_second[*b].1 == *qi)
        .map(|(qi, &(_, b))| (usable[qi], b))
        .collect()
}

/// Where the piecewise-linear `y(x)` first changes sign.
fn zero_crossing(x: &[f64], y: &[f64]) -> Option<f64> {
    (1..x.len()).find_map(|k| {
        let (y0, y1) = (y[k - 1], y[k]);
        (y0 == 0.0 || y0.signum() != y1.signum()).then(|| {
            if y1 == y0 {
                x[k - 1]
            } else {
                x[k - 1] + (x[k] - x[k - 1]) * y0 / (y0 - y1)
            }
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::{Feature, Features};
    use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn cam(doffs_px: f64) -> StereoCamera {
        StereoCamera {
            fx_px: 718.856,
            fy_px: 718.856,
            cx_px: 607.19,
            cy_px: 185.22,
            baseline_mm: 537.2,
            doffs_px,
            width: 1241,
            height: 376,
        }
    }

    /// Frames of a scene of points 4-100 m away seen by a rig whose true offset is
    /// `true_doffs_px`, moving `step_mm` forward a frame with a slight turn; disparities
    /// carry +-0.15 px of uniform noise. Descriptors are unique per point.
    fn frames(true_doffs_px: f64, step_mm: f64, n: usize) -> Vec<Measured> {
        let c = cam(true_doffs_px);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let points: Vec<(Point3<f64>, [u8; 32])> = (0..1500)
            .map(|_| {
                let z: f64 = 4000.0 + 96000.0 * rng.gen::<f64>().powi(2);
                let x = (rng.gen::<f64>() - 0.5) * 1.6 * z;
                let y = (rng.gen::<f64>() - 0.5) * 0.5 * z;
                let mut d = [0u8; 32];
                rng.fill(&mut d[..]);
                (Point3::new(x, y, z + 1000.0 * n as f64 * step_mm / 1000.0), d)
            })
            .collect();
        (0..n)
            .map(|i| {
                let t_cam_world = Isometry3::from_parts(
                    Translation3::new(0.0, 0.0, -step_mm * i as f64),
                    UnitQuaternion::from_euler_angles(0.0, 0.01 * i as f64, 0.0),
                );
                let (mut pts, mut desc, mut disp) = (Vec::new(), Vec::new(), Vec::new());
                for (pw, d) in &points {
                    let pc = t_cam_world * pw;
                    let (Some(uv), Some(ur)) = (c.project(&pc), c.project_right_u(&pc)) else {
                        continue;
                    };
                    if !c.inside(&uv, 20.0) {
                        continue;
                    }
                    pts.push(Feature {
                        u_px: uv.x,
                        v_px: uv.y,
                        octave: 0,
                        scale: 1.0,
                        response: 1.0,
                    });
                    desc.push(*d);
                    disp.push(Some(uv.x - ur + (rng.gen::<f64>() - 0.5) * 0.3));
                }
                Measured {
                    features: Features::new(pts, desc, c.width, c.height),
                    disparities_px: disp,
                    check_px: Vec::new(),
                }
            })
            .collect()
    }

    /// A rig whose calibration misses a 1 px offset: the estimate finds it.
    #[test]
    fn a_missing_offset_is_found_from_the_motion() {
        let f = frames(1.0, 1000.0, 8);
        let e = estimate_disparity_offset(&cam(0.0), &f, &SlamParams::default()).expect("runs");
        let est = e.estimate_px.expect("an estimate");
        assert!(e.used, "{e:?}");
        assert!((est - 1.0).abs() < 0.15, "{e:?}");
    }

    /// With the right calibration the estimate stays at it.
    #[test]
    fn a_right_calibration_is_kept() {
        let f = frames(0.0, 1000.0, 8);
        let e = estimate_disparity_offset(&cam(0.0), &f, &SlamParams::default()).expect("runs");
        assert!(e.estimate_px.expect("an estimate").abs() < 0.15, "{e:?}");
    }

    /// A still camera gives nothing to compare: no estimate is used.
    #[test]
    fn a_still_camera_gives_no_estimate() {
        let f = frames(1.0, 0.0, 8);
        let e = estimate_disparity_offset(&cam(0.0), &f, &SlamParams::default()).expect("runs");
        assert!(!e.used, "{e:?}");
    }
}
