//! The 2D tracker (OpenCV CSRT, KCF or MIL) and the appearance tools of the health rules:
//! patch correlation and the template search that re-acquires a lost instrument.
//! Everything here works in the coordinates of the (downscaled) tracking image.

use std::borrow::Cow;

use opencv::core::{Mat, Point, Ptr, Rect, Size};
use opencv::imgproc;
use opencv::prelude::*;
use opencv::{tracking, video};

use camera_model::ImageSize;

use crate::error::{cv, TrackError};
use crate::geometry::BoxPx;
use crate::source::mat_size;

/// Which OpenCV tracker follows the box.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TrackerKind {
    Csrt,
    Kcf,
    Mil,
}

/// One running tracker.
#[derive(Debug)]
pub struct Tracker2d {
    kind: TrackerKind,
    inner: Ptr<video::Tracker>,
}

impl Tracker2d {
    /// Create a tracker and initialise it on `image` with `rect` (tracking-image pixels).
    /// `csrt_template_px`: the side CSRT scales its patch (the box padded 3x) down to when the
    /// patch is larger (`track.csrt_template_px`; OpenCV's default is 200).
    pub fn start(
        kind: TrackerKind,
        csrt_template_px: f32,
        image: &Mat,
        rect: Rect,
    ) -> Result<Self, TrackError> {
        let mut inner: Ptr<video::Tracker> = match kind {
            TrackerKind::Csrt => {
                let mut params = cv(tracking::TrackerCSRT_Params::default(), || {
                    "CSRT parameters".into()
                })?;
                params.set_template_size(csrt_template_px);
                cv(tracking::TrackerCSRT::create(&params), || {
                    "creating the CSRT tracker".into()
                })?
                .into()
            }
            TrackerKind::Kcf => {
                let params = cv(tracking::TrackerKCF_Params::default(), || "KCF parameters".into())?;
                cv(tracking::TrackerKCF::create(params), || {
                    "creating the KCF tracker".into()
                })?
                .into()
            }
            TrackerKind::Mil => {
                let params = cv(video::TrackerMIL_Params::default(), || "MIL parameters".into())?;
                cv(video::TrackerMIL::create(params), || {
                    "creating the MIL tracker".into()
                })?
                .into()
            }
        };
        // OpenCV's refusal is an assertion deep inside the tracker: say the rule instead.
        inner.init(image, rect).map_err(|_| {
            TrackError::invalid(
                "--bbox",
                format!(
                    "the {kind:?} tracker cannot start on the {}x{} px box at ({}, {}) of the tracking image: draw a larger box around a textured part of the instrument, or raise --track-width",
                    rect.width, rect.height, rect.x, rect.y
                ),
            )
        })?;
        Ok(Self { kind, inner })
    }

    /// Follow the box into `image`: the new box and the tracker's own success flag.
    pub fn update(&mut self, image: &Mat) -> Result<(bool, Rect), TrackError> {
        let mut rect = Rect::default();
        let ok = cv(self.inner.update(image, &mut rect), || {
            format!("{:?} tracker update", self.kind)
        })?;
        Ok((ok && rect.width > 0 && rect.height > 0, rect))
    }
}

/// The box's content as a `side_px` square grey patch, for [`appearance_ncc`] (`None` when
/// the box leaves the image). The run uses `health.patch_px` of the parameter set.
pub fn appearance_patch(grey: &Mat, b: BoxPx, side_px: i32) -> Result<Option<Mat>, TrackError> {
    let r = b.to_rect_round();
    if !BoxPx::from_rect(r).fits_in(mat_size(grey)) {
        return Ok(None);
    }
    let roi = cv(Mat::roi(grey, r), || "appearance patch".into())?;
    let mut out = Mat::default();
    cv(
        imgproc::resize(
            &roi,
            &mut out,
            Size::new(side_px, side_px),
            0.0,
            0.0,
            imgproc::INTER_AREA,
        ),
        || "resizing the appearance patch".into(),
    )?;
    Ok(Some(out))
}

/// Normalised cross-correlation (zero mean) of two patches of the same size, -1..1.
pub fn appearance_ncc(a: &Mat, b: &Mat) -> Result<f64, TrackError> {
    let mut res = Mat::default();
    cv(
        imgproc::match_template(
            a,
            b,
            &mut res,
            imgproc::TM_CCOEFF_NORMED,
            &opencv::core::no_array(),
        ),
        || "patch correlation".into(),
    )?;
    let v = *cv(res.at_2d::<f32>(0, 0), || "patch correlation".into())?;
    Ok(if v.is_finite() { f64::from(v) } else { 0.0 })
}

/// Search `template` (grey, tracking-image pixels) in a window `factor` times the size of
/// `last` around it; returns up to `count` matches, best first, each with its normalised
/// correlation score. Each next match is the best one at least the template's size from every
/// match before it (the score map is blanked there), so that two candidates are two places.
pub fn search_around(
    grey: &Mat,
    template: &Mat,
    last: BoxPx,
    factor: f64,
    count: usize,
) -> Result<Vec<(BoxPx, f64)>, TrackError> {
    let size: ImageSize = mat_size(grey);
    let window = last.grown(factor).clipped(size).to_rect_outer();
    let (tw, th) = (template.cols(), template.rows());
    if window.width < tw || window.height < th || tw == 0 || th == 0 {
        return Ok(Vec::new());
    }
    let roi = cv(Mat::roi(grey, window), || "search window".into())?;
    let mut res = Mat::default();
    cv(
        imgproc::match_template(
            &roi,
            template,
            &mut res,
            imgproc::TM_CCOEFF_NORMED,
            &opencv::core::no_array(),
        ),
        || "template search".into(),
    )?;
    let mut found = Vec::new();
    while found.len() < count {
        let (mut best, mut at) = (0.0f64, Point::default());
        cv(
            opencv::core::min_max_loc(
                &res,
                None,
                Some(&mut best),
                None,
                Some(&mut at),
                &opencv::core::no_array(),
            ),
            || "template search maximum".into(),
        )?;
        if !best.is_finite() || best <= -1.0 {
            break;
        }
        found.push((
            BoxPx::new(
                f64::from(window.x + at.x),
                f64::from(window.y + at.y),
                f64::from(tw),
                f64::from(th),
            ),
            best,
        ));
        // Blank every position whose box would overlap this one.
        let blank = Rect::new(at.x - tw + 1, at.y - th + 1, 2 * tw - 1, 2 * th - 1)
            & Rect::new(0, 0, res.cols(), res.rows());
        let mut part = cv(Mat::roi_mut(&mut res, blank), || "template search".into())?;
        cv(
            part.set_to(&opencv::core::Scalar::all(-2.0), &opencv::core::no_array()),
            || "template search".into(),
        )?;
    }
    Ok(found)
}

/// `img` downscaled to `to` for the tracker: halved by `INTER_AREA` while it is at least
/// twice as large as `to` on both axes (OpenCV's fast whole-block path), then brought to
/// `to` by `INTER_LINEAR`, which is less than a 2x step. A single `INTER_AREA` resize by a
/// fractional factor, as for a large box's narrow tracking image (1200 -> 384 px), took
/// about 4 ms a frame here against 0.4 ms for the two steps.
pub fn downscale(img: &Mat, to: ImageSize) -> opencv::Result<Mat> {
    let (tw, th) = (to.width as i32, to.height as i32);
    let mut cur = Cow::Borrowed(img);
    while cur.cols() >= 2 * tw && cur.rows() >= 2 * th {
        let mut half = Mat::default();
        let size = Size::new(cur.cols() / 2, cur.rows() / 2);
        imgproc::resize(&*cur, &mut half, size, 0.0, 0.0, imgproc::INTER_AREA)?;
        cur = Cow::Owned(half);
    }
    if cur.cols() == tw && cur.rows() == th {
        return match cur {
            Cow::Owned(m) => Ok(m),
            Cow::Borrowed(m) => m.try_clone(),
        };
    }
    let mut out = Mat::default();
    imgproc::resize(
        &*cur,
        &mut out,
        Size::new(tw, th),
        0.0,
        0.0,
        imgproc::INTER_LINEAR,
    )?;
    Ok(out)
}

/// The grey image of a BGR one.
pub fn to_grey(bgr: &Mat) -> Result<Mat, TrackError> {
    let mut g = Mat::default();
    cv(
        imgproc::cvt_color(bgr, &mut g, imgproc::COLOR_BGR2GRAY, 0),
        || "BGR to grey".into(),
    )?;
    Ok(g)
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{Scalar, CV_8UC3};

    #[test]
    fn the_tracking_image_is_the_area_downscale_or_close_to_it() {
        let mut big = Mat::default();
        imgproc::resize(
            &scene(0),
            &mut big,
            Size::new(1200, 750),
            0.0,
            0.0,
            imgproc::INTER_LINEAR,
        )
        .unwrap();
        let area = |w: i32, h: i32| {
            let mut m = Mat::default();
            imgproc::resize(&big, &mut m, Size::new(w, h), 0.0, 0.0, imgproc::INTER_AREA).unwrap();
            m
        };
        let mean_abs = |a: &Mat, b: &Mat| {
            let mut d = Mat::default();
            opencv::core::absdiff(a, b, &mut d).unwrap();
            let m = opencv::core::mean(&d, &opencv::core::no_array()).unwrap();
            (m[0] + m[1] + m[2]) / 3.0
        };
        // A whole factor is the area resize itself.
        let half = downscale(
            &big,
            ImageSize {
                width: 600,
                height: 375,
            },
        )
        .unwrap();
        assert_eq!(mean_abs(&half, &area(600, 375)), 0.0);
        // A fractional one (a large box's tracking image) is close to it.
        let small = downscale(
            &big,
            ImageSize {
                width: 384,
                height: 240,
            },
        )
        .unwrap();
        assert_eq!((small.cols(), small.rows()), (384, 240));
        let err = mean_abs(&small, &area(384, 240));
        assert!(err < 2.0, "mean difference {err} grey levels");
    }

    fn scene(dx: i32) -> Mat {
        let mut m =
            Mat::new_rows_cols_with_default(240, 320, CV_8UC3, Scalar::new(60.0, 80.0, 120.0, 0.0)).unwrap();
        for i in 0..20 {
            let c = Scalar::new(
                f64::from(i * 11 % 255),
                f64::from(i * 37 % 255),
                f64::from(i * 71 % 255),
                0.0,
            );
            imgproc::circle(
                &mut m,
                Point::new(17 * i % 320, 29 * i % 240),
                9,
                c,
                -1,
                imgproc::LINE_8,
                0,
            )
            .unwrap();
        }
        imgproc::rectangle(
            &mut m,
            Rect::new(100 + dx, 100, 40, 12),
            Scalar::new(230.0, 230.0, 230.0, 0.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        imgproc::circle(
            &mut m,
            Point::new(140 + dx, 106),
            8,
            Scalar::new(20.0, 20.0, 240.0, 0.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        m
    }

    #[test]
    fn each_tracker_follows_a_moving_object() {
        const TOL_PX: f64 = 4.0;
        for kind in [TrackerKind::Csrt, TrackerKind::Kcf, TrackerKind::Mil] {
            let mut t = Tracker2d::start(kind, 200.0, &scene(0), Rect::new(110, 88, 44, 36)).unwrap();
            let mut last = (true, Rect::default());
            for dx in 1..=10 {
                last = t.update(&scene(2 * dx)).unwrap();
            }
            let (ok, r) = last;
            let (cx, _) = BoxPx::from_rect(r).centre_uv();
            assert!(ok, "{kind:?}");
            // MIL is the least precise of the three (about 6 px here).
            let tol = if kind == TrackerKind::Mil {
                2.0 * TOL_PX
            } else {
                TOL_PX
            };
            assert!((cx - (131.5 + 20.0)).abs() < tol, "{kind:?}: {r:?}");
        }
    }

    #[test]
    fn search_finds_the_template_where_it_moved() {
        let g0 = to_grey(&scene(0)).unwrap();
        let g1 = to_grey(&scene(15)).unwrap();
        let last = BoxPx::new(110.0, 88.0, 44.0, 36.0);
        let tpl = Mat::roi(&g0, last.to_rect_round()).unwrap().try_clone().unwrap();
        let found = search_around(&g1, &tpl, last, 3.0, 3).unwrap();
        let (best, score) = found[0];
        assert!(score > 0.9, "{score}");
        assert_eq!((best.x, best.y), (125.0, 88.0));
        // The next candidates are other places, each scoring no more than the one before.
        assert!(found.len() > 1);
        for w in found.windows(2) {
            assert!(w[1].1 <= w[0].1);
        }
        for (b, _) in &found[1..] {
            assert!(
                (b.x - best.x).abs() >= best.w || (b.y - best.y).abs() >= best.h,
                "{b:?}"
            );
        }
    }

    #[test]
    fn patch_correlation_drops_for_a_different_content() {
        let g = to_grey(&scene(0)).unwrap();
        let a = appearance_patch(&g, BoxPx::new(110.0, 88.0, 44.0, 36.0), 32)
            .unwrap()
            .unwrap();
        let mut other = Mat::default();
        opencv::core::bitwise_not(&a, &mut other, &opencv::core::no_array()).unwrap();
        assert!(appearance_ncc(&a, &a).unwrap() > 0.99);
        assert!(appearance_ncc(&a, &other).unwrap() < 0.3);
        assert!(appearance_patch(&g, BoxPx::new(300.0, 0.0, 44.0, 36.0), 32)
            .unwrap()
            .is_none());
    }
}
