//! A rectification estimated from the views themselves, for a rig without calibration.
//!
//! Corners of the left view are followed into the right one (pyramidal Lucas-Kanade, checked
//! forward and backward);
//! the row error of the matches (median `|y_left - y_right|`) says whether the views are
//! already row-aligned. When they are not, `findFundamentalMat` (RANSAC) and
//! `stereoRectifyUncalibrated` give two homographies; both are then composed with one
//! row-preserving affine map (`x' = a x + b y + c`, `y' = e y + f`, which keeps rows rows)
//! chosen so that the left homography moves the left view as little as possible: a box drawn
//! on the raw left view still lands on the same object. The estimate is accepted only when
//! the row error of the inlier matches after it is within the tolerance and the disparities
//! keep their sign (left x above right x); otherwise it is refused with the figures.

use camera_model::nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use camera_model::ImageSize;
use opencv::calib3d;
use opencv::core::{
    Mat, Point2f, Size, TermCriteria, TermCriteria_COUNT, TermCriteria_EPS, Vector, CV_32FC1,
};
use opencv::imgproc;
use opencv::prelude::*;
use opencv::video;

use crate::error::{CvContext, CvError};
use crate::rectify::RectifyMaps;

/// Corners followed from the left view into the right one.
const CORNERS: i32 = 1500;
/// Pyramid levels of the flow: with a 21 px window, disparities up to about 150 px.
const FLOW_LEVELS: i32 = 4;
/// A match is kept when the flow back lands this close to where it started, px.
const FORWARD_BACKWARD_PX: f64 = 0.5;
/// Matches needed for a fundamental matrix.
const MIN_MATCHES: usize = 30;

/// What [`estimate`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// Cross-checked matches over all the pairs.
    pub matches: usize,
    /// Matches consistent with the fundamental matrix (all matches when already aligned).
    pub inliers: usize,
    /// Median `|y_left - y_right|` of the matches in the raw views, px.
    pub row_error_before_px: f64,
    /// The same over the inliers after the homographies (equal to before when none), px.
    pub row_error_after_px: f64,
    /// The homographies raw -> rectified (left, right); `None` when the views are aligned.
    pub homographies: Option<(Matrix3<f64>, Matrix3<f64>)>,
}

impl Estimate {
    /// Whether the left view is moved (the fundamental-matrix path); the similarity of the
    /// right view alone leaves it as it is.
    pub fn moves_left(&self) -> bool {
        self.homographies.is_some_and(|(h1, _)| h1 != Matrix3::identity())
    }

    /// Whether there were enough matches to measure the row error at all.
    pub fn checked(&self) -> bool {
        self.row_error_before_px.is_finite()
    }

    /// One line for a summary: what was used and the row errors.
    pub fn describe(&self) -> String {
        match self.homographies {
            None if !self.checked() => format!(
                "none: the views are taken as rectified (only {} feature matches between them, at least {MIN_MATCHES} are needed to check their alignment)",
                self.matches
            ),
            None => format!(
                "none: the views are row-aligned (median row error {:.2} px over {} feature matches)",
                self.row_error_before_px, self.matches
            ),
            Some((_, h2)) if !self.moves_left() => format!(
                "estimated from the video: the right view turned by {:.2} deg, scaled by {:.4} and moved by {:.1} px vertically to the left view's rows (fitted on {} of {} feature matches): median row error {:.2} px before, {:.2} px after",
                h2[(1, 0)].atan2(h2[(0, 0)]).to_degrees(),
                h2[(1, 0)].hypot(h2[(0, 0)]),
                h2[(1, 2)],
                self.inliers,
                self.matches,
                self.row_error_before_px,
                self.row_error_after_px
            ),
            Some(_) => format!(
                "estimated from the video (fundamental matrix from {} of {} feature matches, stereoRectifyUncalibrated): median row error {:.2} px before, {:.2} px after",
                self.inliers, self.matches, self.row_error_before_px, self.row_error_after_px
            ),
        }
    }

    /// The remap tables of the homographies, for views of `size`; `None` when aligned.
    pub fn maps(&self, size: ImageSize) -> Result<Option<RectifyMaps>, CvError> {
        let Some((h1, h2)) = &self.homographies else {
            return Ok(None);
        };
        let (left_x, left_y) = homography_map(h1, size)?;
        let (right_x, right_y) = homography_map(h2, size)?;
        Ok(Some(RectifyMaps {
            left_x,
            left_y,
            right_x,
            right_y,
            size,
        }))
    }
}

/// Estimate from `pairs` of raw views (8-bit, grey or BGR, one size), with rows counted as
/// aligned up to `tolerance_px`.
pub fn estimate(pairs: &[(&Mat, &Mat)], tolerance_px: f64) -> Result<Estimate, CvError> {
    let Some((first, _)) = pairs.first() else {
        return Err(CvError::Invalid(
            "no frame to estimate a rectification from".into(),
        ));
    };
    let size = Size::new(first.cols(), first.rows());
    let (mut left, mut right) = (Vec::new(), Vec::new());
    for (l, r) in pairs {
        let (a, b) = flow_matches(&grey(l)?, &grey(r)?)?;
        left.extend(a);
        right.extend(b);
    }
    let matches = left.len();
    if matches < MIN_MATCHES {
        // Too little texture to tell: not an error, the views are used as they are.
        return Ok(Estimate {
            matches,
            inliers: 0,
            row_error_before_px: f64::NAN,
            row_error_after_px: f64::NAN,
            homographies: None,
        });
    }
    let row_error_before_px = median_row_error(&left, &right);
    if row_error_before_px <= tolerance_px {
        return Ok(Estimate {
            matches,
            inliers: matches,
            row_error_before_px,
            row_error_after_px: row_error_before_px,
            homographies: None,
        });
    }
    // First the right view alone, by a similarity (roll, zoom and height differences, the
    // usual residue of a stereo head): the left view, and a box drawn on it, stay as they
    // are, and a near-planar scene (tissue) does not make it ill-posed, as it makes F.
    let centre = (f64::from(size.width) / 2.0, f64::from(size.height) / 2.0);
    if let Some((s, kept)) = right_similarity(&left, &right, centre, tolerance_px) {
        return Ok(Estimate {
            matches,
            inliers: kept.0,
            row_error_before_px,
            row_error_after_px: kept.1,
            homographies: Some((Matrix3::identity(), s)),
        });
    }
    let (pl, pr) = (
        Vector::<Point2f>::from_iter(left.clone()),
        Vector::<Point2f>::from_iter(right.clone()),
    );
    let mut mask = Mat::default();
    let f = calib3d::find_fundamental_mat(&pl, &pr, calib3d::FM_RANSAC, 1.0, 0.999, 2000, &mut mask)
        .cv_context(|| "findFundamentalMat".into())?;
    let keep: Vec<bool> = (0..matches)
        .map(|i| mask.at::<u8>(i as i32).map(|v| *v != 0).unwrap_or(false))
        .collect();
    let (il, ir): (Vec<Point2f>, Vec<Point2f>) = left
        .iter()
        .zip(&right)
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|((a, b), _)| (*a, *b))
        .unzip();
    let inliers = il.len();
    let refuse = |why: String| {
        CvError::Invalid(format!(
            "the left and right views are not row-aligned (median row error {row_error_before_px:.2} px over {matches} feature matches) and no rectification could be estimated from them: {why}; give a calibration"
        ))
    };
    if f.rows() != 3 || inliers < MIN_MATCHES {
        return Err(refuse(format!(
            "{inliers} matches fit one fundamental matrix, at least {MIN_MATCHES} are needed"
        )));
    }
    let (vl, vr) = (
        Vector::<Point2f>::from_iter(il.clone()),
        Vector::<Point2f>::from_iter(ir.clone()),
    );
    let (mut h1m, mut h2m) = (Mat::default(), Mat::default());
    let ok = calib3d::stereo_rectify_uncalibrated(&vl, &vr, &f, size, &mut h1m, &mut h2m, 5.0)
        .cv_context(|| "stereoRectifyUncalibrated".into())?;
    if !ok {
        return Err(refuse("stereoRectifyUncalibrated failed".into()));
    }
    let (h1, h2) = (to_matrix(&h1m)?, to_matrix(&h2m)?);
    let t = closest_row_preserving(&h1, size)?;
    let (h1, h2) = (t * h1, t * h2);
    let (al, ar): (Vec<Point2f>, Vec<Point2f>) = il
        .iter()
        .zip(&ir)
        .map(|(a, b)| (apply(&h1, *a), apply(&h2, *b)))
        .unzip();
    let row_error_after_px = median_row_error(&al, &ar);
    let mut disparities: Vec<f64> = al.iter().zip(&ar).map(|(a, b)| f64::from(a.x - b.x)).collect();
    let median_disparity = median(&mut disparities);
    // NaN (no inliers) fails too.
    if row_error_after_px.is_nan() || row_error_after_px > tolerance_px {
        return Err(refuse(format!(
            "the estimate leaves a median row error of {row_error_after_px:.2} px (tolerance {tolerance_px} px)"
        )));
    }
    if median_disparity.is_nan() || median_disparity <= 0.0 {
        return Err(refuse(format!(
            "the estimate gives a median disparity of {median_disparity:.1} px (left x minus right x must be positive: are the views swapped?)"
        )));
    }
    Ok(Estimate {
        matches,
        inliers,
        row_error_before_px,
        row_error_after_px,
        homographies: Some((h1, h2)),
    })
}

/// The similarity of the right view (`y' = a x + b y + c`, and `x' = b x - a y + t` with `t`
/// such that the view turns about its `centre`: rows do not tell `t`, which would shift every
/// disparity) that best aligns its rows with the left view's, fitted by least squares on the
/// matches and refitted twice on those within `max(2 * tolerance, 3 * median residual)`:
/// with the inlier count and their median row error, when at least half the matches fit
/// within `tolerance_px`.
fn right_similarity(
    left: &[Point2f],
    right: &[Point2f],
    centre: (f64, f64),
    tolerance_px: f64,
) -> Option<(Matrix3<f64>, (usize, f64))> {
    let mut keep: Vec<usize> = (0..left.len()).collect();
    let mut fit = None;
    for _ in 0..3 {
        let n = keep.len();
        if n < MIN_MATCHES {
            return None;
        }
        let (mut a, mut b) = (DMatrix::zeros(n, 3), DVector::zeros(n));
        for (k, &i) in keep.iter().enumerate() {
            let (r, l) = (right[i], left[i]);
            a.row_mut(k)
                .copy_from_slice(&[f64::from(r.x), f64::from(r.y), 1.0]);
            b[k] = f64::from(l.y);
        }
        let x = a.svd(true, true).solve(&b, 1e-12).ok()?;
        let residual = |i: usize| {
            (f64::from(right[i].x) * x[0] + f64::from(right[i].y) * x[1] + x[2] - f64::from(left[i].y)).abs()
        };
        let mut all: Vec<f64> = (0..left.len()).map(residual).collect();
        let bound = (2.0 * tolerance_px).max(3.0 * median(&mut all.clone()));
        keep = (0..left.len()).filter(|&i| residual(i) <= bound).collect();
        all.retain(|r| *r <= tolerance_px);
        fit = Some((x, all.len()));
    }
    let (x, within) = fit?;
    if !(x.iter().all(|v| v.is_finite()) && x[1] > 0.5 && x[1] < 2.0) || 2 * within < left.len() {
        return None;
    }
    let t = centre.0 - x[1] * centre.0 + x[0] * centre.1;
    let s = Matrix3::new(x[1], -x[0], t, x[0], x[1], x[2], 0.0, 0.0, 1.0);
    let moved: Vec<Point2f> = keep.iter().map(|&i| apply(&s, right[i])).collect();
    let kept_left: Vec<Point2f> = keep.iter().map(|&i| left[i]).collect();
    let after = median_row_error(&kept_left, &moved);
    (after <= tolerance_px).then_some((s, (keep.len(), after)))
}

fn grey(image: &Mat) -> Result<Mat, CvError> {
    if image.channels() == 1 {
        return Ok(image.clone());
    }
    let mut g = Mat::default();
    imgproc::cvt_color(image, &mut g, imgproc::COLOR_BGR2GRAY, 0).cv_context(|| "to grey".into())?;
    Ok(g)
}

/// Corners of the left view (Shi-Tomasi) followed into the right one by pyramidal
/// Lucas-Kanade, kept when the flow back from the right lands within
/// [`FORWARD_BACKWARD_PX`] of the start: sub-pixel matches (a row error of about 0.1 px on
/// rendered views, against about 1 px for ORB key points).
fn flow_matches(left: &Mat, right: &Mat) -> Result<(Vec<Point2f>, Vec<Point2f>), CvError> {
    let mut corners = Vector::<Point2f>::new();
    imgproc::good_features_to_track(
        left,
        &mut corners,
        CORNERS,
        0.01,
        8.0,
        &Mat::default(),
        7,
        false,
        0.04,
    )
    .cv_context(|| "goodFeaturesToTrack".into())?;
    if corners.is_empty() {
        return Ok((Vec::new(), Vec::new()));
    }
    let criteria = TermCriteria::new(TermCriteria_COUNT + TermCriteria_EPS, 30, 0.01)
        .cv_context(|| "TermCriteria".into())?;
    let flow =
        |from: &Mat, to: &Mat, pts: &Vector<Point2f>| -> Result<(Vector<Point2f>, Vector<u8>), CvError> {
            let (mut next, mut status, mut err) = (
                Vector::<Point2f>::new(),
                Vector::<u8>::new(),
                Vector::<f32>::new(),
            );
            video::calc_optical_flow_pyr_lk(
                from,
                to,
                pts,
                &mut next,
                &mut status,
                &mut err,
                Size::new(21, 21),
                FLOW_LEVELS,
                criteria,
                0,
                1e-4,
            )
            .cv_context(|| "calcOpticalFlowPyrLK".into())?;
            Ok((next, status))
        };
    let (there, ok_there) = flow(left, right, &corners)?;
    let (back, ok_back) = flow(right, left, &there)?;
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for i in 0..corners.len() {
        let (Ok(p), Ok(q), Ok(r)) = (corners.get(i), there.get(i), back.get(i)) else {
            continue;
        };
        let good = ok_there.get(i).is_ok_and(|s| s != 0) && ok_back.get(i).is_ok_and(|s| s != 0);
        if good && f64::from((p.x - r.x).hypot(p.y - r.y)) <= FORWARD_BACKWARD_PX {
            a.push(p);
            b.push(q);
        }
    }
    Ok((a, b))
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

fn median_row_error(left: &[Point2f], right: &[Point2f]) -> f64 {
    let mut dy: Vec<f64> = left
        .iter()
        .zip(right)
        .map(|(a, b)| f64::from((a.y - b.y).abs()))
        .collect();
    median(&mut dy)
}

fn apply(h: &Matrix3<f64>, p: Point2f) -> Point2f {
    let q = h * Vector3::new(f64::from(p.x), f64::from(p.y), 1.0);
    Point2f::new((q.x / q.z) as f32, (q.y / q.z) as f32)
}

fn to_matrix(m: &Mat) -> Result<Matrix3<f64>, CvError> {
    let out: Matrix3<f64> = crate::mat::to_smatrix(m)?;
    if !out.iter().all(|x| x.is_finite()) || out.determinant().abs() < 1e-12 {
        return Err(CvError::Invalid(
            "stereoRectifyUncalibrated gave a degenerate homography".into(),
        ));
    }
    Ok(out)
}

/// The row-preserving affine map `T` (`x' = a x + b y + c`, `y' = e y + f`) that brings
/// `h` applied to a grid of the view closest to the grid itself (least squares): `T h` moves
/// the view as little as a rectification allows.
fn closest_row_preserving(h: &Matrix3<f64>, size: Size) -> Result<Matrix3<f64>, CvError> {
    let (w, hgt) = (f64::from(size.width), f64::from(size.height));
    let grid: Vec<(f64, f64)> = (0..=8)
        .flat_map(|i| (0..=8).map(move |j| (w * f64::from(i) / 8.0, hgt * f64::from(j) / 8.0)))
        .collect();
    let n = grid.len();
    let (mut ax, mut bx) = (DMatrix::zeros(n, 3), DVector::zeros(n));
    let (mut ay, mut by) = (DMatrix::zeros(n, 2), DVector::zeros(n));
    for (k, (x, y)) in grid.iter().enumerate() {
        let q = h * Vector3::new(*x, *y, 1.0);
        let (qx, qy) = (q.x / q.z, q.y / q.z);
        ax.row_mut(k).copy_from_slice(&[qx, qy, 1.0]);
        bx[k] = *x;
        ay.row_mut(k).copy_from_slice(&[qy, 1.0]);
        by[k] = *y;
    }
    let fail = || CvError::Invalid("the estimated homography maps the view to a degenerate shape".into());
    let sx = ax.svd(true, true).solve(&bx, 1e-12).map_err(|_| fail())?;
    let sy = ay.svd(true, true).solve(&by, 1e-12).map_err(|_| fail())?;
    if !(sx.iter().chain(sy.iter()).all(|v| v.is_finite()) && sy[0] > 0.0) {
        return Err(fail());
    }
    Ok(Matrix3::new(
        sx[0], sx[1], sx[2], 0.0, sy[0], sy[1], 0.0, 0.0, 1.0,
    ))
}

/// The remap tables of homography `h` (raw -> rectified): `initUndistortRectifyMap` with
/// identity camera matrices, no distortion and `h` as the rectifying transform.
fn homography_map(h: &Matrix3<f64>, size: ImageSize) -> Result<(Mat, Mat), CvError> {
    let eye = crate::mat::to_mat(&Matrix3::<f64>::identity())?;
    let hm = crate::mat::to_mat(h)?;
    let (mut mx, mut my) = (Mat::default(), Mat::default());
    calib3d::init_undistort_rectify_map(
        &eye,
        &Mat::default(),
        &hm,
        &eye,
        Size::new(size.width as i32, size.height as i32),
        CV_32FC1,
        &mut mx,
        &mut my,
    )
    .cv_context(|| "initUndistortRectifyMap (homography)".into())?;
    Ok((mx, my))
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{Scalar, BORDER_REPLICATE};

    /// Blurred uniform noise: texture for features.
    fn textured(seed: u64) -> Mat {
        opencv::core::set_rng_seed(seed as i32).unwrap();
        let mut noise =
            Mat::new_rows_cols_with_default(320, 480, opencv::core::CV_8UC1, Scalar::all(0.0)).unwrap();
        opencv::core::randu(&mut noise, &Scalar::all(0.0), &Scalar::all(255.0)).unwrap();
        let mut out = Mat::default();
        imgproc::gaussian_blur(&noise, &mut out, Size::new(5, 5), 1.2, 0.0, BORDER_REPLICATE).unwrap();
        out
    }

    /// A textured grey view and a copy shifted `shift` px left (disparity `shift`).
    fn pair(shift: f64) -> (Mat, Mat) {
        let left = textured(7);
        let m = Matrix3::new(1.0, 0.0, -shift, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        (left.clone(), warp(&left, &m))
    }

    fn warp(image: &Mat, h: &Matrix3<f64>) -> Mat {
        let mut out = Mat::default();
        imgproc::warp_perspective(
            image,
            &mut out,
            &crate::mat::to_mat(h).unwrap(),
            Size::new(image.cols(), image.rows()),
            imgproc::INTER_LINEAR,
            BORDER_REPLICATE,
            Scalar::default(),
        )
        .unwrap();
        out
    }

    #[test]
    fn aligned_views_need_no_rectification() {
        let (l, r) = pair(12.0);
        let e = estimate(&[(&l, &r)], 1.0).unwrap();
        assert!(e.homographies.is_none(), "{e:?}");
        assert!(e.row_error_before_px < 0.5, "{e:?}");
        assert!(e
            .maps(ImageSize {
                width: 480,
                height: 320
            })
            .unwrap()
            .is_none());
    }

    #[test]
    fn a_rotated_and_raised_right_view_is_rectified() {
        let (l, r) = pair(12.0);
        // The right view rotated by 1.5 degrees about its centre and raised by 6 px.
        let (c, s) = (1.5f64.to_radians().cos(), 1.5f64.to_radians().sin());
        let (cx, cy) = (240.0, 160.0);
        let rot = Matrix3::new(
            c,
            -s,
            cx - c * cx + s * cy,
            s,
            c,
            cy - s * cx - c * cy - 6.0,
            0.0,
            0.0,
            1.0,
        );
        let r = warp(&r, &rot);
        let e = estimate(&[(&l, &r)], 1.0).unwrap();
        assert!(e.row_error_before_px > 2.0, "{e:?}");
        assert!(e.row_error_after_px < 0.5, "{e:?}");
        let (h1, _) = e.homographies.unwrap();
        // The left view moves little: its centre stays within a few px.
        let centre = apply(&h1, Point2f::new(240.0, 160.0));
        assert!(
            (centre.x - 240.0).abs() < 8.0 && (centre.y - 160.0).abs() < 8.0,
            "{centre:?}"
        );
        assert!(
            e.describe().starts_with("estimated from the video"),
            "{}",
            e.describe()
        );
        assert!(e
            .maps(ImageSize {
                width: 480,
                height: 320
            })
            .unwrap()
            .is_some());
    }

    #[test]
    fn views_without_matches_are_not_checked() {
        let blank =
            Mat::new_rows_cols_with_default(320, 480, opencv::core::CV_8UC1, Scalar::all(90.0)).unwrap();
        let textured = textured(3);
        let e = estimate(&[(&textured, &blank)], 1.0).unwrap();
        assert!(!e.checked() && e.homographies.is_none(), "{e:?}");
        assert!(e.describe().contains("taken as rectified"), "{}", e.describe());
    }
}
