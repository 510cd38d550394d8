//! Measuring the tip in one window: the disparity of the strip of the rectified pair around
//! the window ([`crate::matcher`]), then the tip rule ([`crate::tip`]). Runs on the frame's
//! thread or on the second thread while the tracker runs ([`crate::session`]).

use std::time::Instant;

use camera_model::ImageSize;
use opencv::core::Mat;
use opencv::prelude::*;

use crate::depth::Rectifier;
use crate::error::TrackError;
use crate::geometry::{BoxPx, Strip};
use crate::matcher::{chroma_in, float_values_in, strip_of, StripMatcher};
use crate::tip::{estimate_tip_near, ExpectedPlane, TipEstimate, TipParams};

/// The tip found in one window, view pixels: estimate, `u`, `v`.
pub(crate) type Measured = (TipEstimate, f64, f64);

/// A measurement, its stage times, ms (disparity total, its prefilter, match and post
/// parts, and the tip rule), and the resolution the strip was matched at (share of the
/// matcher set's own, [`StripMatcher::window_level`]).
pub(crate) struct Measurement {
    pub(crate) tip: Option<Measured>,
    pub(crate) times: [f64; 5],
    pub(crate) scale: f64,
}

/// Two windows agree when their centres are within `agree_frac` (`measure.agree_frac`) of
/// the window `b`'s smaller side.
pub(crate) fn window_agrees(a: &BoxPx, b: &BoxPx, agree_frac: f64) -> bool {
    let (au, av) = a.centre_uv();
    let (bu, bv) = b.centre_uv();
    (au - bu).hypot(av - bv) <= agree_frac * b.w.min(b.h)
}

/// Disparity of the strip around `window` (full-resolution view pixels) of the rectified left
/// view and the raw right one, then the tip rule (`first_frame`: the window is the user's
/// box; `expected`: the instrument's disparity expected from the last frame, view pixels).
pub(crate) fn measure_window(
    matcher: &mut StripMatcher,
    rectifier: &Rectifier,
    view: ImageSize,
    tip: &TipParams,
    (left, right_raw): (&Mat, &Mat),
    window: BoxPx,
    (first_frame, expected): (bool, Option<ExpectedPlane>),
) -> Result<Measurement, TrackError> {
    let t = Instant::now();
    let mut times = [0.0; 5];
    let scale = matcher.fit_scale_to(window.w, window.h)?;
    let (range, margin, factor) = (
        matcher.search_range_px(),
        matcher.margin_px(),
        matcher.downscale_factor(),
    );
    let Some(strip) = Strip::plan_aligned(window, view, range, margin, factor) else {
        return Ok(Measurement {
            tip: None,
            times,
            scale,
        });
    };
    let l = strip_of(left, strip.rect, strip.pad_left)?;
    let mut r = rectifier.right_part(right_raw, strip.rect)?;
    if strip.pad_left > 0 {
        r = stereo_depth::matcher::pad_left(&r, strip.pad_left)?;
    }
    let (disp, stages) = matcher.compute(&l, &r)?;
    times[0] = t.elapsed().as_secs_f64() * 1e3;
    times[1] = stages.prefilter_ms;
    times[2] = stages.match_ms;
    times[3] = stages.post_ms;
    let t = Instant::now();
    let bis = strip.box_in_strip;
    let values = float_values_in(&disp, bis)?;
    let chroma = if l.channels() == 3 {
        Some(chroma_in(&l, bis)?)
    } else {
        None
    };
    // The box's origin in view pixels.
    let (ox, oy) = (
        f64::from(strip.rect.x - strip.pad_left + bis.x),
        f64::from(strip.rect.y + bis.y),
    );
    // The expected plane is given in view pixels: move it into the box's.
    let expected = expected.map(|e| e.moved(-ox, -oy));
    let est = estimate_tip_near(
        &values,
        chroma.as_deref(),
        bis.width as usize,
        bis.height as usize,
        tip,
        first_frame,
        expected.as_ref(),
    );
    times[4] = t.elapsed().as_secs_f64() * 1e3;
    let tip = est.map(|mut e| {
        // The end point and the jaw ends in view pixels too (the estimate's tip stays in
        // window pixels).
        e.end_u += ox;
        e.end_v += oy;
        if let Some(j) = e.jaw_ends.as_mut() {
            for p in j {
                p.0 += ox;
                p.1 += oy;
            }
        }
        (e, e.tip_u + ox, e.tip_v + oy)
    });
    Ok(Measurement { tip, times, scale })
}
