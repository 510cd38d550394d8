//! The tip's disparity and position from the disparities (and colours) inside the tracked box.
//!
//! Every number of the rule is a key of [`TipParams`] (the `[tip]` table of the tool's
//! parameter set, [`crate::params`]).
//!
//! 1. Only valid (finite, positive) disparities count; invalid ones are never averaged in.
//! 2. The instrument is in front of the tissue, so it has the larger disparities: the valid
//!    values are split in two by Otsu's threshold on their histogram
//!    ([`TipParams::hist_bin_px`] bins). When
//!    the two classes are not clearly apart (means closer than [`TipParams::min_gap_px`]),
//!    the box is taken to show one surface and every valid pixel counts.
//! 3. The instrument's outline: semi-global matching spreads the instrument's disparity a
//!    few pixels onto the tissue around it and fills the gap between open jaws. When the
//!    box's colours split clearly into a grey (metal, low chroma `max(B,G,R) - min(B,G,R)`)
//!    and a coloured (tissue) class (Otsu on the chroma, class means at least
//!    [`TipParams::min_chroma_gap`] apart), only the grey pixels of the near class are kept
//!    (when there are at least [`TipParams::min_grey_px`] of them, and at least
//!    [`TipParams::min_grey_frac`] of the class).
//!    On the first frame the window is the user's box, drawn around one instrument: only the
//!    8-connected parts of those pixels that come within
//!    [`TipParams::first_frame_parts_radius_frac`] of the box's smaller side of its centre
//!    are kept, so that another instrument reaching into the box's edge does not pull the
//!    shaft's entry (and with it the axis and the first frame's tip offset).
//! 4. The shaft enters the box through its border: the *entry* is the mean of the mask
//!    pixels on the border, the *axis* runs from the entry to the mask's centroid (when the
//!    mask does not touch the border: the mask's principal axis, pointed away from the border
//!    nearest to the centroid). Along the axis, the distal half of the mask is split across
//!    the axis at the widest empty gap (at least [`TipParams::min_jaw_gap_px`]): two parts
//!    are two open jaws, and the **tip** is the midpoint of their ends, moved along the axis
//!    by the mean of the shifts that take each end onto its jaw's inner edge
//!    ([`TipParams::jaw_end_inner_quantile`]); otherwise the tip is
//!    the end of the mask moved across the axis onto the distal half's centre line (the
//!    middle of its across-axis extent, trimmed by [`TipParams::jaw_gap_trim_frac`] at each
//!    side), where two jaws' midpoint lies too. An *end* is the mean of the pixels farthest along the axis (the
//!    last [`TipParams::tip_quantile`] of the projections, at least
//!    [`TipParams::end_min_px`]).
//! 5. The tip disparity is the value at the tip of an affine fit `d = a + b u + c v` over the
//!    instrument's pixels (exact for a planar object, and the jaws open in a plane that holds
//!    the tip), refitted once without the pixels more than [`TipParams::plane_outlier_px`]
//!    off; when the fit is ill-posed it is the median of the instrument pixels within
//!    [`TipParams::tip_radius_frac`] of the box size around the tip.
//! 6. The counts that make each step trustworthy (fewest valid pixels, fewest pixels per
//!    jaw, per end, for the fit) are keys of [`TipParams`] too.

use camera_model::nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Tuning of the tip rule: the `[tip]` table of the parameter set (documented key by key in
/// `docs/forceps-track.md`; ranges checked by [`crate::params::TrackParams::validate`]).
/// `Default` is the shipped set (`configs/forceps-default.toml`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TipParams {
    /// Fewest valid disparities in the window for an estimate.
    pub min_valid_px: usize,
    /// Smallest share of the box that must have a valid disparity.
    pub min_valid_frac: f32,
    /// Bin width of the disparity histogram split by Otsu's threshold, px.
    pub hist_bin_px: f32,
    /// Two clusters must have means this far apart to be told apart, px.
    pub min_gap_px: f32,
    /// Grey and coloured classes must have mean chromas this far apart (0..255).
    pub min_chroma_gap: f64,
    /// Fewest grey pixels for the colour outline to be used.
    pub min_grey_px: usize,
    /// Smallest share of the near class that must be grey for the colour outline.
    pub min_grey_frac: f64,
    /// Smallest empty gap across the axis that separates two jaws, px.
    pub min_jaw_gap_px: f64,
    /// Share of the distal pixels' across-axis positions left out at each side before the
    /// gap between the jaws is looked for, and before the centre line of a tip without two
    /// jaws is taken.
    pub jaw_gap_trim_frac: f64,
    /// Fewest distal pixels for the jaw split.
    pub jaw_split_min_px: usize,
    /// Fewest pixels in each of the two jaws.
    pub jaw_min_px: usize,
    /// Smallest share of the distal pixels in each of the two jaws.
    pub jaw_min_frac: f64,
    /// Share of instrument pixels (farthest along the axis) averaged into the tip.
    pub tip_quantile: f32,
    /// Fewest pixels averaged into an end.
    pub end_min_px: usize,
    /// Two open jaws' ends are taken on their inner edges, where the jaws meet when they
    /// close: each end (the mean of the [`TipParams::tip_quantile`] of the jaw's pixels
    /// farthest along it) is shifted across its jaw to this quantile of those pixels'
    /// positions, counted from the other jaw's side, and the tip moves along the shaft by
    /// the mean of the two shifts' components along it. 0.5: no shift (the end faces'
    /// centres).
    pub jaw_end_inner_quantile: f64,
    /// Fewest instrument pixels for the affine disparity fit.
    pub plane_min_px: usize,
    /// The affine fit is redone without the pixels whose residual exceeds this, px.
    pub plane_outlier_px: f64,
    /// Radius around the tip for its disparity, as a share of the box's smaller side.
    pub tip_radius_frac: f32,
    /// Fewest pixels within that radius for their median (else the instrument's median).
    pub tip_radius_min_px: usize,
    /// First frame: only the instrument's 8-connected parts that come within this share of
    /// the window's smaller side of its centre (the window is the user's box grown by
    /// `measure.growth`) are kept (0: all).
    pub first_frame_parts_radius_frac: f64,
    /// Later frames: the instrument's pixels are those whose disparity lies within this share
    /// (at least [`TipParams::min_gap_px`]) of the last frame's affine fit, moved by the tip's
    /// last motion, instead of the near class of step 2, so that a nearer instrument crossing
    /// the window does not take the tracked one's place (0: the near class always). Used when
    /// the band holds at least half as many pixels as the last frame's instrument.
    pub band_frac: f64,
    /// The end point (`end_u`, `end_v`: a point of the instrument) is taken among the
    /// instrument pixels with no other measured surface (a valid disparity that is not the
    /// instrument's) in the square of side `2 r + 1` around them, so that the matcher's spread
    /// of the near disparity past the metal's edge does not put it on the tissue; among all
    /// instrument pixels when none is that far inside (0: always).
    pub end_inset_px: usize,
    /// The depth columns give the instrument's axis at the tip, the visible surface moved
    /// back along its ray by the instrument's half width there
    /// ([`TipEstimate::half_width_px`]), as deep as it is wide for a round cross-section;
    /// `false`: the visible surface. `disparity_px` is the measured one either way.
    pub depth_on_axis: bool,
}

impl Default for TipParams {
    /// The shipped set's `[tip]` table.
    fn default() -> Self {
        crate::params::TrackParams::shipped_ref().tip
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
    /// The colour split was used (step 3).
    pub colour_outline: bool,
    /// Unit shaft axis `(du, dv)`, pointing from the shaft towards the tip.
    pub axis: (f64, f64),
    /// Affine disparity fit around the tip: `d(u, v) = a + b (u - tip_u) + c (v - tip_v)`
    /// (`None` when the fit was ill-posed).
    pub plane: Option<[f64; 3]>,
    /// How much the measurement supports the tip, 0..=1: the share of the window's pixels
    /// with a valid disparity times the share of the instrument's pixels that agree with the
    /// affine fit within [`TipParams::plane_outlier_px`] (0 without a fit).
    pub confidence: f64,
    /// The instrument's far end as a pixel of the instrument: of the instrument pixels at
    /// least [`TipParams::end_inset_px`] from any other measured surface, those farthest along
    /// the axis (the last [`TipParams::tip_quantile`], at least [`TipParams::end_min_px`]),
    /// the one nearest to `tip`. For open jaws `tip` (their ends'
    /// midpoint) lies between the jaws; this point lies on one of them.
    pub end_u: f64,
    pub end_v: f64,
    /// Separate stretches of the window's border that the instrument touches (gaps of up to
    /// [`BORDER_GAP_PX`] bridged): 1 where only the shaft enters, 2 or more when a jaw (or
    /// another object) also leaves the window.
    pub border_runs: usize,
    /// The two jaw ends when two jaws were found (box pixels, like the tip).
    pub jaw_ends: Option<JawEnds>,
    /// Share of the window's valid pixels nearer than the tip by more than
    /// `max(min_gap_px, band_frac x disparity_px)`: a surface in front of the instrument,
    /// which may hide its end.
    pub nearer_share: f64,
    /// Half the instrument's width at its end, px (see [`half_width`]): how far its axis lies
    /// behind the visible surface for a round cross-section (`None` when the distal half
    /// spans less than [`MIN_EXTENT_PX`] along the axis).
    pub half_width_px: Option<f64>,
}

/// The ends of two open jaws, `(u, v)` each.
pub type JawEnds = [(f64, f64); 2];

/// Gaps of up to this many border pixels between instrument pixels on the window's border
/// are bridged when counting [`TipEstimate::border_runs`] (holes in the disparity).
pub const BORDER_GAP_PX: usize = 4;

/// Separate stretches of the border of a `width x height` window that `pts` touch, walking
/// the border once around (see [`TipEstimate::border_runs`]).
fn border_runs(pts: &[(f64, f64, f32)], width: usize, height: usize) -> usize {
    if width < 2 || height < 2 {
        return 0;
    }
    // Border position: top row left to right, right column down, bottom row right to left,
    // left column up.
    let perimeter = 2 * (width + height) - 4;
    let mut touched = vec![false; perimeter];
    for q in pts {
        let (u, v) = (q.0 as usize, q.1 as usize);
        let at = if v == 0 {
            Some(u)
        } else if u == width - 1 {
            Some(width - 1 + v)
        } else if v == height - 1 {
            Some(width - 1 + height - 1 + (width - 1 - u))
        } else if u == 0 {
            Some(2 * (width - 1) + height - 1 + (height - 1 - v))
        } else {
            None
        };
        if let Some(i) = at {
            touched[i] = true;
        }
    }
    let Some(start) = touched.iter().position(|t| !t) else {
        return usize::from(!pts.is_empty());
    };
    // Walk once around from an untouched position: a run starts at a touched position after
    // more than BORDER_GAP_PX untouched ones.
    let (mut runs, mut gap) = (0, BORDER_GAP_PX + 1);
    for k in 1..=perimeter {
        if touched[(start + k) % perimeter] {
            if gap > BORDER_GAP_PX {
                runs += 1;
            }
            gap = 0;
        } else {
            gap += 1;
        }
    }
    // The walk's first run and its last may be one across the start.
    if runs > 1 {
        let lead = (1..=perimeter)
            .take_while(|k| !touched[(start + k) % perimeter])
            .count();
        let trail = (0..perimeter)
            .take_while(|k| !touched[(start + perimeter - k) % perimeter])
            .count();
        if lead + trail <= BORDER_GAP_PX {
            runs -= 1;
        }
    }
    runs
}

impl TipEstimate {
    /// Two jaws were found (step 4).
    pub fn two_jaws(&self) -> bool {
        self.jaw_ends.is_some()
    }

    /// Disparity at box pixel `(u, v)`: from the affine fit when there is one, else the tip's.
    pub fn disparity_at(&self, u: f64, v: f64) -> f64 {
        match self.plane {
            Some([a, b, c]) => a + b * (u - self.tip_u) + c * (v - self.tip_v),
            None => f64::from(self.disparity_px),
        }
    }
}

/// Estimate the tip from a `width x height` box of disparities, row-major
/// (`values[v * width + u]`), NaN/inf/non-positive = invalid, and optionally the chroma of
/// the same pixels (`max(B,G,R) - min(B,G,R)` of the left view). `first_frame`: the box is
/// the user's (step 3).
pub fn estimate_tip(
    values: &[f32],
    chroma: Option<&[u8]>,
    width: usize,
    height: usize,
    p: &TipParams,
    first_frame: bool,
) -> Option<TipEstimate> {
    estimate_tip_near(values, chroma, width, height, p, first_frame, None)
}

/// The instrument's disparity where it is expected: `d(u, v) = a + b (u - u0) + c (v - v0)`
/// in box pixels (the last frame's affine fit, moved by the tip's motion; see
/// [`TipParams::band_frac`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExpectedPlane {
    pub u0: f64,
    pub v0: f64,
    pub abc: [f64; 3],
    /// Fewest pixels in the band for it to be used (half the last frame's instrument pixels).
    pub min_px: usize,
}

impl ExpectedPlane {
    /// The expected disparity at box pixel `(u, v)`.
    pub fn at(&self, u: f64, v: f64) -> f64 {
        self.abc[0] + self.abc[1] * (u - self.u0) + self.abc[2] * (v - self.v0)
    }

    /// The same plane with its reference point moved by `(du, dv)` px.
    pub fn moved(self, du: f64, dv: f64) -> Self {
        Self {
            u0: self.u0 + du,
            v0: self.v0 + dv,
            ..self
        }
    }
}

/// [`estimate_tip`], with the instrument's pixels taken near `expected` when it is given.
pub fn estimate_tip_near(
    values: &[f32],
    chroma: Option<&[u8]>,
    width: usize,
    height: usize,
    p: &TipParams,
    first_frame: bool,
    expected: Option<&ExpectedPlane>,
) -> Option<TipEstimate> {
    if width == 0 || height == 0 || values.len() != width * height {
        return None;
    }
    let valid: Vec<f32> = values.iter().copied().filter(|d| is_valid(*d)).collect();
    if valid.len() < p.min_valid_px || (valid.len() as f32) < p.min_valid_frac * values.len() as f32 {
        return None;
    }
    let threshold = split_near_far(&valid, p.min_gap_px, p.hist_bin_px);
    let lower = threshold.unwrap_or(f32::NEG_INFINITY);
    // The valid pixels `(u, v, d)` that `keep`, row by row.
    let pixels = |keep: &dyn Fn(f64, f64, f32) -> bool| -> Vec<(f64, f64, f32)> {
        (0..height)
            .flat_map(|v| (0..width).map(move |u| (u as f64, v as f64, values[v * width + u])))
            .filter(|&(u, v, d)| is_valid(d) && keep(u, v, d))
            .collect()
    };
    let banded = match (expected, p.band_frac > 0.0, first_frame) {
        (Some(e), true, false) => {
            let banded = pixels(&|u, v, d| {
                let want = e.at(u, v);
                (f64::from(d) - want).abs() <= (p.band_frac * want).max(f64::from(p.min_gap_px))
            });
            // Too few pixels where the instrument was expected (it moved in depth faster than
            // the band allows, or left the window): the near class stands.
            Some(banded).filter(|b| b.len() >= p.min_valid_px.max(e.min_px))
        }
        _ => None,
    };
    let mut pts = banded.unwrap_or_else(|| pixels(&|_, _, d| d >= lower));
    if pts.is_empty() {
        return None;
    }
    let mut colour_outline = false;
    if let Some(c) = chroma.filter(|c| c.len() == values.len()) {
        if let Some(t) = otsu_u8(c, p.min_chroma_gap) {
            let grey: Vec<_> = pts
                .iter()
                .copied()
                .filter(|q| c[q.1 as usize * width + q.0 as usize] < t)
                .collect();
            // (the share compared as a ratio: exact for any pixel count)
            if grey.len() >= p.min_grey_px && grey.len() as f64 / pts.len() as f64 >= p.min_grey_frac {
                pts = grey;
                colour_outline = true;
            }
        }
    }
    if first_frame && p.first_frame_parts_radius_frac > 0.0 {
        pts = parts_near_centre(pts, width, height, p.first_frame_parts_radius_frac);
    }
    let mut all: Vec<f32> = pts.iter().map(|p| p.2).collect();
    let instrument_disparity_px = median(&mut all)?;
    let (tip_u, tip_v, jaw_ends, axis) = tip_point(&pts, width, height, p);
    let inside = inset(&pts, values, width, height, p.end_inset_px);
    let (end_u, end_v) = end_on_instrument(&inside, axis, (tip_u, tip_v), p);
    let fit = affine_at(&pts, tip_u, tip_v, p).filter(|(f, _)| f.iter().all(|x| x.is_finite()) && f[0] > 0.0);
    let plane = fit.map(|(f, _)| f);
    let inlier_frac = fit.map_or(0.0, |(_, inliers)| inliers as f64 / pts.len() as f64);
    let confidence = (valid.len() as f64 / values.len() as f64 * inlier_frac).clamp(0.0, 1.0);
    let disparity_px = match plane {
        Some(f) => f[0] as f32,
        _ => {
            let r = f64::from(p.tip_radius_frac) * width.min(height) as f64;
            let mut near: Vec<f32> = pts
                .iter()
                .filter(|(u, v, _)| (u - tip_u).powi(2) + (v - tip_v).powi(2) <= r * r)
                .map(|p| p.2)
                .collect();
            if near.len() >= p.tip_radius_min_px {
                median(&mut near)?
            } else {
                instrument_disparity_px
            }
        }
    };
    Some(TipEstimate {
        nearer_share: nearer_share(&valid, f64::from(disparity_px), p),
        half_width_px: half_width(&pts, axis),
        disparity_px,
        tip_u,
        tip_v,
        instrument_disparity_px,
        threshold_px: threshold,
        instrument_px: pts.len(),
        valid_px: valid.len(),
        colour_outline,
        axis,
        plane,
        confidence,
        end_u,
        end_v,
        border_runs: border_runs(&pts, width, height),
        jaw_ends,
    })
}

/// Fewest px along the axis the distal half must span for [`half_width`]. Numerical, not
/// tuned: below it the count over the extent is noise.
pub const MIN_EXTENT_PX: f64 = 4.0;

/// Half the instrument's width at its end, px: of the distal half of `pts` (at or beyond the
/// median along `axis`, up to the farthest 1 %, so that a ragged end does not stretch it),
/// the pixels in each 1 px slice across the axis (the width there) and in each 1 px slice
/// along it (the length there), each taken at its median over the slices holding any; the
/// width is the smaller. Two open jaws count as the sum of their widths; a part that runs
/// across the axis (a hook's bend) is thin along it, which the second count sees.
fn half_width(pts: &[(f64, f64, f32)], axis: (f64, f64)) -> Option<f64> {
    let along: Vec<f64> = pts.iter().map(|q| q.0 * axis.0 + q.1 * axis.1).collect();
    if along.is_empty() {
        return None;
    }
    let n = along.len();
    // One scratch copy: a selection leaves it a valid input for the next one.
    let mut scratch = along.clone();
    let mid = nth_smallest(&mut scratch, n / 2);
    let far = nth_smallest(&mut scratch, ((n as f64 * 0.99) as usize).min(n - 1));
    if far - mid < MIN_EXTENT_PX {
        return None;
    }
    let distal: Vec<(f64, f64)> = pts
        .iter()
        .zip(&along)
        .filter(|&(_, &a)| a >= mid && a <= far)
        .map(|(q, &a)| (a, q.1 * axis.0 - q.0 * axis.1))
        .collect();
    let slice_median = |coord: &dyn Fn(&(f64, f64)) -> f64| -> Option<f64> {
        let (lo, hi) = distal
            .iter()
            .map(coord)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                (lo.min(x), hi.max(x))
            });
        let mut counts = vec![0u32; (hi - lo).floor() as usize + 1];
        for q in &distal {
            counts[(coord(q) - lo).floor() as usize] += 1;
        }
        counts.retain(|&c| c > 0);
        (!counts.is_empty()).then(|| median_count(&mut counts))
    };
    // Slices at one position along the axis hold the width there; at one position across it,
    // the length there.
    let width = slice_median(&|q| q.0)?;
    let length = slice_median(&|q| q.1)?;
    Some(0.5 * width.min(length))
}

/// Median (upper for an even count) of non-empty `counts`, reordering them.
fn median_count(counts: &mut [u32]) -> f64 {
    let k = counts.len() / 2;
    counts.select_nth_unstable(k);
    f64::from(counts[k])
}

/// Of the window's `valid` disparities, the share that exceeds the tip's `d` by more than
/// `max(min_gap_px, band_frac x d)`: a surface nearer than the instrument, which may hide part
/// of it (0 without valid pixels).
fn nearer_share(valid: &[f32], d: f64, p: &TipParams) -> f64 {
    if valid.is_empty() {
        return 0.0;
    }
    let above = d + (p.band_frac * d).max(f64::from(p.min_gap_px));
    let nearer = valid.iter().filter(|&&x| f64::from(x) > above).count();
    nearer as f64 / valid.len() as f64
}

/// The points of `pts` (box pixels) with no *other* valid pixel of `values` (row-major
/// `width x height`; valid but not in `pts`: tissue, or another instrument) in the square of side `2 r + 1`
/// around them: the instrument `r` pixels in from every edge it shares with a measured
/// surface. Invalid pixels and the box's border are not edges (no measurement says the
/// instrument ends there). `pts` itself when `r` is 0 or no point is that far inside.
fn inset(
    pts: &[(f64, f64, f32)],
    values: &[f32],
    width: usize,
    height: usize,
    r: usize,
) -> Vec<(f64, f64, f32)> {
    if r == 0 || values.len() != width * height {
        return pts.to_vec();
    }
    let mut other: Vec<bool> = values.iter().map(|d| is_valid(*d)).collect();
    for q in pts {
        other[q.1 as usize * width + q.0 as usize] = false;
    }
    // Dilate `other` by r along rows, then along columns (prefix counts per line).
    let dilate = |g: &[bool], lines: usize, len: usize, at: &dyn Fn(usize, usize) -> usize| {
        let mut out = vec![false; g.len()];
        let mut prefix = vec![0usize; len + 1];
        for line in 0..lines {
            for i in 0..len {
                prefix[i + 1] = prefix[i] + usize::from(g[at(line, i)]);
            }
            for i in 0..len {
                out[at(line, i)] = prefix[(i + r + 1).min(len)] > prefix[i.saturating_sub(r)];
            }
        }
        out
    };
    let rows = dilate(&other, height, width, &|v, u| v * width + u);
    let near_other = dilate(&rows, width, height, &|u, v| v * width + u);
    let kept: Vec<_> = pts
        .iter()
        .copied()
        .filter(|q| !near_other[q.1 as usize * width + q.0 as usize])
        .collect();
    if kept.is_empty() {
        pts.to_vec()
    } else {
        kept
    }
}

/// Of the points farthest along `axis` (the last `tip_quantile` of the projections, at least
/// `end_min_px`), the one nearest to `tip`: a pixel of the instrument at its far end.
fn end_on_instrument(
    pts: &[(f64, f64, f32)],
    axis: (f64, f64),
    tip: (f64, f64),
    p: &TipParams,
) -> (f64, f64) {
    let k = ((pts.len() as f64 * f64::from(p.tip_quantile)).ceil() as usize)
        .max(p.end_min_px)
        .min(pts.len());
    let d2 = |i: usize| (pts[i].0 - tip.0).powi(2) + (pts[i].1 - tip.1).powi(2);
    largest_k(pts.len(), k, |i| pts[i].0 * axis.0 + pts[i].1 * axis.1)
        .into_iter()
        .min_by(|&a, &b| d2(a).total_cmp(&d2(b)))
        .map_or(tip, |i| (pts[i].0, pts[i].1))
}

/// The points of the 8-connected parts of `pts` (box pixels) that come within
/// `radius_frac` of the box's smaller side of its centre; all of them when no part does.
fn parts_near_centre(
    pts: Vec<(f64, f64, f32)>,
    width: usize,
    height: usize,
    radius_frac: f64,
) -> Vec<(f64, f64, f32)> {
    let mut index = vec![usize::MAX; width * height];
    for (i, q) in pts.iter().enumerate() {
        index[q.1 as usize * width + q.0 as usize] = i;
    }
    let (cu, cv) = ((width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0);
    let r2 = (radius_frac * width.min(height) as f64).powi(2);
    let mut keep = vec![false; pts.len()];
    let mut seen = vec![false; pts.len()];
    let mut stack = Vec::new();
    for start in 0..pts.len() {
        if seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let mut part = Vec::new();
        let mut near = false;
        while let Some(i) = stack.pop() {
            part.push(i);
            near |= (pts[i].0 - cu).powi(2) + (pts[i].1 - cv).powi(2) <= r2;
            let (u, v) = (pts[i].0 as i64, pts[i].1 as i64);
            for (du, dv) in [
                (-1, -1),
                (0, -1),
                (1, -1),
                (-1, 0),
                (1, 0),
                (-1, 1),
                (0, 1),
                (1, 1),
            ] {
                let (x, y) = (u + du, v + dv);
                if x < 0 || y < 0 || x >= width as i64 || y >= height as i64 {
                    continue;
                }
                let j = index[y as usize * width + x as usize];
                if j != usize::MAX && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        if near {
            for i in part {
                keep[i] = true;
            }
        }
    }
    if !keep.contains(&true) {
        return pts;
    }
    pts.into_iter()
        .zip(keep)
        .filter(|(_, k)| *k)
        .map(|(q, _)| q)
        .collect()
}

/// Otsu threshold of 8-bit values: the first value of the upper class, or `None` when the
/// class means are less than `min_gap` apart.
pub fn otsu_u8(values: &[u8], min_gap: f64) -> Option<u8> {
    let mut hist = [0u64; 256];
    for &v in values {
        hist[v as usize] += 1;
    }
    let total = values.len() as f64;
    let sum_all: f64 = hist.iter().enumerate().map(|(i, &c)| i as f64 * c as f64).sum();
    let (mut w0, mut s0) = (0.0, 0.0);
    let mut best = (f64::NEG_INFINITY, 0usize, 0.0);
    for (i, &c) in hist.iter().enumerate().take(255) {
        w0 += c as f64;
        s0 += i as f64 * c as f64;
        let w1 = total - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let (m0, m1) = (s0 / w0, (sum_all - s0) / w1);
        let between = w0 * w1 * (m1 - m0).powi(2);
        if between > best.0 {
            best = (between, i, m1 - m0);
        }
    }
    (best.0.is_finite() && best.2 >= min_gap).then(|| (best.1 + 1) as u8)
}

/// `[a, b, c]` of the least-squares affine fit `d = a + b (u - u0) + c (v - v0)`, refitted
/// once without residuals above [`TipParams::plane_outlier_px`], and the number of points
/// within that residual of the final fit; `None` when ill-posed (fewer than
/// [`TipParams::plane_min_px`] points, or a singular normal matrix).
fn affine_at(pts: &[(f64, f64, f32)], u0: f64, v0: f64, p: &TipParams) -> Option<([f64; 3], usize)> {
    // Numerical, not tuned: the normal matrix counts as singular when its determinant is
    // this small relative to n^3 (the points lie on a line).
    const SINGULAR_REL: f64 = 1e-6;
    let fit = |keep: &dyn Fn(&(f64, f64, f32)) -> bool| -> Option<Vector3<f64>> {
        let (mut a, mut b) = (Matrix3::zeros(), Vector3::zeros());
        let mut n = 0usize;
        for q in pts.iter().filter(|q| keep(q)) {
            let x = Vector3::new(1.0, q.0 - u0, q.1 - v0);
            a += x * x.transpose();
            b += x * f64::from(q.2);
            n += 1;
        }
        if n < p.plane_min_px || a.determinant().abs() < SINGULAR_REL * (n as f64).powi(3) {
            return None;
        }
        a.lu().solve(&b)
    };
    let first = fit(&|_| true)?;
    let resid = |q: &(f64, f64, f32)| {
        (f64::from(q.2) - (first[0] + first[1] * (q.0 - u0) + first[2] * (q.1 - v0))).abs()
    };
    let second = fit(&|q| resid(q) <= p.plane_outlier_px).unwrap_or(first);
    let inliers = pts
        .iter()
        .filter(|q| {
            (f64::from(q.2) - (second[0] + second[1] * (q.0 - u0) + second[2] * (q.1 - v0))).abs()
                <= p.plane_outlier_px
        })
        .count();
    Some(([second[0], second[1], second[2]], inliers))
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

/// The indices `0..n` of the `k` largest `key`s, in the order a stable sort by descending
/// key gives them (ties: lower index first): that sort's first `k`, found by selection (the
/// tip rule runs on every frame's window, up to a few hundred thousand pixels).
fn largest_k(n: usize, k: usize, key: impl Fn(usize) -> f64) -> Vec<usize> {
    let keys: Vec<f64> = (0..n).map(key).collect();
    let order = |a: &usize, b: &usize| keys[*b].total_cmp(&keys[*a]).then(a.cmp(b));
    let mut idx: Vec<usize> = (0..n).collect();
    let k = k.min(n);
    if k > 0 && k < n {
        idx.select_nth_unstable_by(k - 1, order);
    }
    idx.truncate(k);
    idx.sort_unstable_by(order);
    idx
}

/// The value at sorted position `k` of `values` (ascending, `total_cmp`), by selection.
fn nth_smallest(values: &mut [f64], k: usize) -> f64 {
    *values.select_nth_unstable_by(k, f64::total_cmp).1
}

/// Otsu's threshold between far (tissue) and near (instrument) disparities on a histogram
/// of `bin_px` bins: the lowest disparity of the near class, or `None` when the classes are
/// not `min_gap_px` apart.
pub fn split_near_far(valid: &[f32], min_gap_px: f32, bin_px: f32) -> Option<f32> {
    let lo = valid.iter().copied().fold(f32::INFINITY, f32::min);
    let hi = valid.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    if hi - lo < min_gap_px || !(hi - lo).is_finite() {
        return None;
    }
    let bins = ((hi - lo) / bin_px) as usize + 1;
    let mut hist = vec![0u64; bins];
    for &d in valid {
        hist[(((d - lo) / bin_px) as usize).min(bins - 1)] += 1;
    }
    let total = valid.len() as f64;
    let centre = |i: usize| f64::from(lo) + (i as f64 + 0.5) * f64::from(bin_px);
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
    (best.0.is_finite() && m1 - m0 >= f64::from(min_gap_px)).then(|| lo + (i + 1) as f32 * bin_px)
}

/// Step 4: the tip `(u, v)`, the two jaw ends when the distal half splits into two jaws, and
/// the unit shaft axis pointing towards the tip.
fn tip_point(
    pts: &[(f64, f64, f32)],
    width: usize,
    height: usize,
    p: &TipParams,
) -> (f64, f64, Option<JawEnds>, (f64, f64)) {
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
    let perp = (-dir.1, dir.0);
    let along: Vec<f64> = pts.iter().map(|q| q.0 * dir.0 + q.1 * dir.1).collect();
    let across: Vec<f64> = pts.iter().map(|q| q.0 * perp.0 + q.1 * perp.1).collect();
    let end = |idx: &[usize]| -> (f64, f64) {
        let k = ((f64::from(p.tip_quantile) * idx.len() as f64).ceil() as usize)
            .clamp(p.end_min_px.min(idx.len()), idx.len());
        let (sx, sy) = largest_k(idx.len(), k, |j| along[idx[j]])
            .into_iter()
            .fold((0.0, 0.0), |acc, j| {
                (acc.0 + pts[idx[j]].0, acc.1 + pts[idx[j]].1)
            });
        (sx / k as f64, sy / k as f64)
    };
    let all: Vec<usize> = (0..pts.len()).collect();
    // Distal half along the axis, split across it at the widest empty gap.
    let mid = nth_smallest(&mut along.clone(), along.len() / 2);
    let distal: Vec<usize> = all.iter().copied().filter(|&i| along[i] >= mid).collect();
    let distal_across: Vec<f64> = distal.iter().map(|&i| across[i]).collect();
    let trimmed = trimmed_range(&distal_across, p.jaw_gap_trim_frac);
    if let Some(split) = widest_gap(&distal_across, trimmed, p) {
        let (a, b): (Vec<usize>, Vec<usize>) = distal.iter().partition(|&&i| across[i] < split);
        let min_part = ((p.jaw_min_frac * distal.len() as f64).floor() as usize).max(p.jaw_min_px);
        if a.len() >= min_part && b.len() >= min_part {
            // `a` lies on the lower side across the axis: its inner side is `+perp`.
            let ((ea, fa), (eb, fb)) = (
                jaw_end(pts, &a, dir, perp, p),
                jaw_end(pts, &b, dir, (-perp.0, -perp.1), p),
            );
            // Only the inner edges' shift along the shaft moves the tip: across it the two
            // shifts cancel for a symmetric pair, and what is left of them is noise.
            let forward = (fa + fb) / 2.0;
            let tip = (
                (ea.0 + eb.0) / 2.0 + forward * dir.0,
                (ea.1 + eb.1) / 2.0 + forward * dir.1,
            );
            return (tip.0, tip.1, Some([ea, eb]), dir);
        }
    }
    // No two jaws: the tip is at the end's position along the axis, on the centre line of the
    // distal half (the middle of its trimmed across-axis extent), where the midpoint of two
    // jaws lies too; the end pixel itself lies at a corner of a wide or bent end.
    let e = end(&all);
    let along_end = e.0 * dir.0 + e.1 * dir.1;
    let centre = trimmed.map_or(e.0 * perp.0 + e.1 * perp.1, |(lo, hi)| 0.5 * (lo + hi));
    (
        along_end * dir.0 + centre * perp.0,
        along_end * dir.1 + centre * perp.1,
        None,
        dir,
    )
}

/// The `trim` and `1 - trim` quantiles of `values` (`None` when empty).
fn trimmed_range(values: &[f64], trim: f64) -> Option<(f64, f64)> {
    let mut v = values.to_vec();
    let n = v.len();
    if n == 0 {
        return None;
    }
    let at = |q: f64| ((q * n as f64).floor() as usize).min(n - 1);
    let lo = nth_smallest(&mut v, at(trim));
    let hi = nth_smallest(&mut v, at(1.0 - trim));
    Some((lo, hi))
}

/// End of one jaw: the mean of its pixels farthest along the jaw's own principal axis
/// (oriented like the shaft axis `dir`), i.e. the centre of the jaw's end face, and the
/// component along `dir` of the shift from there across the jaw to its inner edge (towards
/// `inner`, the other jaw's side): the [`TipParams::jaw_end_inner_quantile`] of those pixels'
/// positions across the jaw, counted from that side (zero at 0.5). The jaws' inner edges
/// meet when they close, so the midpoint of the inner edges' ends is the closed tip's point
/// at every opening, whereas the end faces' centres lie half a jaw's width outwards, that is
/// behind it along the shaft once the jaws open.
fn jaw_end(
    pts: &[(f64, f64, f32)],
    idx: &[usize],
    dir: (f64, f64),
    inner: (f64, f64),
    p: &TipParams,
) -> ((f64, f64), f64) {
    let n = idx.len() as f64;
    let cx = idx.iter().map(|&i| pts[i].0).sum::<f64>() / n;
    let cy = idx.iter().map(|&i| pts[i].1).sum::<f64>() / n;
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for &i in idx {
        let (dx, dy) = (pts[i].0 - cx, pts[i].1 - cy);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let mut axis = (angle.cos(), angle.sin());
    if axis.0 * dir.0 + axis.1 * dir.1 < 0.0 {
        axis = (-axis.0, -axis.1);
    }
    let k = ((f64::from(p.tip_quantile) * n).ceil() as usize).clamp(p.end_min_px.min(idx.len()), idx.len());
    let band: Vec<(f64, f64)> = largest_k(idx.len(), k, |j| pts[idx[j]].0 * axis.0 + pts[idx[j]].1 * axis.1)
        .into_iter()
        .map(|j| (pts[idx[j]].0, pts[idx[j]].1))
        .collect();
    let (mx, my) = band.iter().fold((0.0, 0.0), |acc, q| (acc.0 + q.0, acc.1 + q.1));
    let (mx, my) = (mx / k as f64, my / k as f64);
    if p.jaw_end_inner_quantile >= 0.5 {
        return ((mx, my), 0.0);
    }
    // Across the jaw, towards the other jaw.
    let mut normal = (-axis.1, axis.0);
    if normal.0 * inner.0 + normal.1 * inner.1 < 0.0 {
        normal = (-normal.0, -normal.1);
    }
    let mut across: Vec<f64> = band
        .iter()
        .map(|q| (q.0 - mx) * normal.0 + (q.1 - my) * normal.1)
        .collect();
    // The quantile from the inner side is the (1 - q) quantile of the positions.
    let at = (((1.0 - p.jaw_end_inner_quantile) * k as f64).floor() as usize).min(k - 1);
    let shift = nth_smallest(&mut across, at);
    ((mx, my), shift * (normal.0 * dir.0 + normal.1 * dir.1))
}

/// Centre of the widest run of empty 1 px bins (the pixel grid's; at least
/// [`TipParams::min_jaw_gap_px`] wide) between the [`TipParams::jaw_gap_trim_frac`] and
/// `1 - jaw_gap_trim_frac` quantiles of `values` (`trimmed`, [`trimmed_range`] of them).
fn widest_gap(values: &[f64], trimmed: Option<(f64, f64)>, p: &TipParams) -> Option<f64> {
    let min_gap = p.min_jaw_gap_px;
    if values.len() < p.jaw_split_min_px.max(1) {
        return None;
    }
    let (lo, hi) = trimmed?;
    let bins = (hi - lo).ceil() as usize + 1;
    if bins < 3 {
        return None;
    }
    let mut hist = vec![0usize; bins];
    for &x in values.iter().filter(|x| **x >= lo && **x <= hi) {
        hist[((x - lo) as usize).min(bins - 1)] += 1;
    }
    let (mut best, mut start) = (None::<(usize, usize)>, None::<usize>);
    for (i, &c) in hist.iter().enumerate() {
        match (c == 0, start) {
            (true, None) => start = Some(i),
            (false, Some(s0)) => {
                if best.is_none_or(|(a, b)| i - s0 > b - a) {
                    best = Some((s0, i));
                }
                start = None;
            }
            _ => {}
        }
    }
    let (a, b) = best?;
    ((b - a) as f64 >= min_gap).then(|| lo + (a + b) as f64 / 2.0)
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
    fn a_nearer_instrument_crossing_the_window_is_left_out_by_the_expected_disparity() {
        // `scene(40)`: the shaft at 35 px ends at column 40. A nearer instrument (46 px, 30 %
        // nearer) fills the window's right part, columns 44.. (a third of the window).
        let (w, h) = (60usize, 40usize);
        let mut v = scene(40);
        for row in 0..h {
            for col in 44..w {
                v[row * w + col] = 46.0;
            }
        }
        let p = TipParams::default();
        let plain = estimate_tip(&v, None, w, h, &p, false).unwrap();
        // The shaft's own disparity, expected where it was (a flat fit at its tip).
        let expected = ExpectedPlane {
            u0: 40.0,
            v0: 19.5,
            abc: [35.0, 0.0, 0.0],
            min_px: 100,
        };
        let near = estimate_tip_near(&v, None, w, h, &p, false, Some(&expected)).unwrap();
        assert!(
            (near.tip_u - 40.0).abs() <= 1.5 && (near.tip_v - 19.5).abs() <= 1.5,
            "{near:?}"
        );
        assert_eq!(near.disparity_px, 35.0);
        // Without it the nearer instrument is in the instrument's class and moves the tip.
        assert!((plain.tip_u - 40.0).hypot(plain.tip_v - 19.5) > 5.0, "{plain:?}");
        // Too few pixels in the band (the shaft left it): the near class stands.
        let moved = ExpectedPlane {
            min_px: 10_000,
            ..expected
        };
        let fallback = estimate_tip_near(&v, None, w, h, &p, false, Some(&moved)).unwrap();
        assert_eq!(fallback, plain);
        // And on the first frame the band is never used.
        let first = estimate_tip_near(&v, None, w, h, &p, true, Some(&expected)).unwrap();
        assert_eq!(first, estimate_tip(&v, None, w, h, &p, true).unwrap());
    }

    #[test]
    fn the_end_point_is_taken_inside_the_instrument_by_the_inset() {
        // The shaft of `scene(40)` (rows 16..24, columns 0..=40) spread by the matcher one
        // column and one row onto the tissue: the end point without an inset lies on that
        // spread; with an inset of 2 px it lies at least one pixel inside the true shaft.
        let (w, h) = (60usize, 40usize);
        let mut v = scene(41);
        for col in 0..=41 {
            v[15 * w + col] = 35.0;
            v[24 * w + col] = 35.0;
        }
        let mut p = TipParams {
            end_inset_px: 0,
            ..TipParams::default()
        };
        let plain = estimate_tip(&v, None, w, h, &p, false).unwrap();
        assert!(plain.end_u >= 40.5, "{plain:?}");
        p.end_inset_px = 2;
        let inset = estimate_tip(&v, None, w, h, &p, false).unwrap();
        assert!(
            inset.end_u <= 39.0 && (16.0..24.0).contains(&inset.end_v),
            "{inset:?}"
        );
        // The tip itself does not move.
        assert_eq!((plain.tip_u, plain.tip_v), (inset.tip_u, inset.tip_v));
    }

    #[test]
    fn border_runs_count_the_stretches_of_border_the_instrument_crosses() {
        let (w, h) = (60usize, 40usize);
        let px = |cells: &[(usize, usize)]| -> Vec<(f64, f64, f32)> {
            cells.iter().map(|&(u, v)| (u as f64, v as f64, 30.0)).collect()
        };
        // The shaft alone, entering from the left edge: one stretch.
        let shaft: Vec<(usize, usize)> = (16..24).flat_map(|v| (0..40).map(move |u| (u, v))).collect();
        assert_eq!(border_runs(&px(&shaft), w, h), 1);
        // A jaw leaving through the top as well: two.
        let mut jaw = shaft.clone();
        jaw.extend((0..16).flat_map(|v| (30..34).map(move |u| (u, v))));
        assert_eq!(border_runs(&px(&jaw), w, h), 2);
        // A stretch broken by a few invalid pixels is one; one around the corner where the
        // walk starts and ends is one too.
        let mut holed = shaft.clone();
        holed.retain(|&(u, v)| !(u == 0 && (19..21).contains(&v)));
        assert_eq!(border_runs(&px(&holed), w, h), 1);
        let corner: Vec<(usize, usize)> = (0..6).flat_map(|v| (0..6).map(move |u| (u, v))).collect();
        assert_eq!(border_runs(&px(&corner), w, h), 1);
        assert_eq!(border_runs(&[], w, h), 0);
    }

    #[test]
    fn instrument_disparity_ignores_tissue_and_invalid_pixels() {
        let est = estimate_tip(&scene(40), None, 60, 40, &TipParams::default(), false).unwrap();
        assert_eq!(est.disparity_px, 35.0);
        assert_eq!(est.instrument_disparity_px, 35.0);
        let t = est.threshold_px.unwrap();
        assert!(t > 20.0 && t <= 35.0, "{t}");
    }

    #[test]
    fn tip_is_the_far_end_of_the_shaft() {
        const TIP_TOL_PX: f64 = 1.0;
        let est = estimate_tip(&scene(40), None, 60, 40, &TipParams::default(), false).unwrap();
        assert!((est.tip_u - 40.0).abs() <= TIP_TOL_PX, "{est:?}");
        assert!((est.tip_v - 19.5).abs() <= 2.0, "{est:?}");
    }

    #[test]
    fn on_the_first_frame_a_part_away_from_the_centre_is_not_the_instrument() {
        // The shaft of `scene(40)` through the box's middle, and a second object at the same
        // depth in the top right corner (another instrument reaching into the box's edge).
        let (w, h) = (60usize, 40usize);
        let mut v = scene(40);
        for row in 0..8 {
            for col in 50..60 {
                v[row * w + col] = 35.0;
            }
        }
        let p = TipParams::default();
        let first = estimate_tip(&v, None, w, h, &p, true).unwrap();
        assert!(
            (first.tip_u - 40.0).abs() <= 1.0 && (first.tip_v - 19.5).abs() <= 2.0,
            "{first:?}"
        );
        assert!(first.axis.1.abs() < 0.05, "{first:?}");
        // Later frames keep every part: the corner pulls the shaft's entry and its axis.
        let later = estimate_tip(&v, None, w, h, &p, false).unwrap();
        assert!(later.axis.1.abs() > 0.05, "{later:?}");
    }

    /// Distance from `(u, v)` to the segment `a`-`b`.
    fn seg_dist(u: f64, v: f64, a: (f64, f64), b: (f64, f64)) -> f64 {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let t = (((u - a.0) * dx + (v - a.1) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
        (u - a.0 - t * dx).hypot(v - a.1 - t * dy)
    }

    #[test]
    fn open_jaws_give_the_midpoint_of_their_ends_even_when_matching_fills_the_gap() {
        const TIP_TOL_PX: f64 = 1.5;
        // 80x60 box: two jaws 6 px thick from the left border, ends at (60, 12) and (60, 48).
        let (w, h) = (80usize, 60usize);
        let (ja, jb) = (((0.0, 27.0), (60.0, 12.0)), ((0.0, 33.0), (60.0, 48.0)));
        let mut disp = vec![20.0f32; w * h];
        let mut chroma = vec![120u8; w * h];
        for v in 0..h {
            for u in 0..w {
                let (uf, vf) = (u as f64, v as f64);
                let on_jaw = seg_dist(uf, vf, ja.0, ja.1) <= 3.0 || seg_dist(uf, vf, jb.0, jb.1) <= 3.0;
                // Matching spreads the jaws' disparity into the gap between them and 3 px
                // around them; only the colours tell the metal from the tissue.
                let slack = (60.0 - uf.min(60.0)) * 0.25;
                let fattened = (uf <= 63.0 && (9.0 + slack..=51.0 - slack).contains(&vf)) || on_jaw;
                if fattened {
                    disp[v * w + u] = 35.0;
                }
                if on_jaw {
                    chroma[v * w + u] = 10;
                }
            }
        }
        let without = estimate_tip(&disp, None, w, h, &TipParams::default(), false).unwrap();
        let with = estimate_tip(&disp, Some(&chroma), w, h, &TipParams::default(), false).unwrap();
        assert!(with.colour_outline && with.two_jaws(), "{with:?}");
        // The visible end of each jaw is 3 px (its rounded cap) past the segment's end.
        let end_u = 60.0 + 3.0 * 60.0 / 60.0f64.hypot(15.0);
        assert!(
            (with.tip_u - end_u).abs() <= TIP_TOL_PX && (with.tip_v - 30.0).abs() <= TIP_TOL_PX,
            "{with:?}"
        );
        assert!((with.disparity_px - 35.0).abs() < 0.01);
        // Without the colours the filled gap hides the jaws, so no pair is found; the tip on
        // the centre line of the filled wedge is still the midpoint's.
        assert!(!without.two_jaws(), "{without:?}");
        assert!(
            (without.tip_u - end_u).abs() <= TIP_TOL_PX && (without.tip_v - 30.0).abs() <= TIP_TOL_PX,
            "{without:?}"
        );
    }

    /// A shaft from the left border to a hinge at (20, 70) and two plate jaws, `t` px thick
    /// and 80 px long, opened by `half_deg` each side of the axis. Each jaw's inner edge runs
    /// from the hinge; the plate lies outside it (as the renderer's jaws do), so the inner
    /// edges meet on the axis when the jaws close, where the tip then is.
    fn plate_jaws(half_deg: f64, t: f64) -> (Vec<f32>, usize, usize) {
        let (w, h) = (140usize, 140usize);
        let (hu, hv, len) = (20.0, 70.0, 80.0);
        let (s, c) = half_deg.to_radians().sin_cos();
        let mut disp = vec![20.0f32; w * h];
        for v in 0..h {
            for u in 0..w {
                let (x, y) = (u as f64 - hu, v as f64 - hv);
                let shaft = x <= 0.0 && y.abs() <= t;
                let jaw = |side: f64| {
                    let along = x * c + y * side * s;
                    let out = -x * side * s + y * c;
                    (0.0..=len).contains(&along) && (0.0..=t).contains(&(side * out))
                };
                if shaft || jaw(1.0) || jaw(-1.0) {
                    disp[v * w + u] = 35.0;
                }
            }
        }
        (disp, w, h)
    }

    #[test]
    fn open_jaws_give_the_tip_where_their_inner_edges_meet_when_closed() {
        const TOL_PX: f64 = 1.0;
        let p = TipParams::default();
        let (closed, w, h) = plate_jaws(0.0, 12.0);
        let closed = estimate_tip(&closed, None, w, h, &p, false).unwrap();
        assert!(!closed.two_jaws(), "{closed:?}");
        for half in [20.0, 30.0, 40.0] {
            let (disp, w, h) = plate_jaws(half, 12.0);
            let open = estimate_tip(&disp, None, w, h, &p, false).unwrap();
            assert!(open.two_jaws(), "{half}: {open:?}");
            // The inner edges' ends are at the hinge + 80 px along each jaw.
            let expect_u = 20.0 + 80.0 * f64::to_radians(half).cos();
            // Both rules put the end a fraction of a pixel inside the last pixels; the
            // closed bar's end is its own reference for that.
            let bias = closed.tip_u - 100.0;
            assert!(
                (open.tip_u - (expect_u + bias)).abs() <= TOL_PX && (open.tip_v - 70.0).abs() <= TOL_PX,
                "{half}: {open:?}, closed {closed:?}"
            );
            // The end faces' centres lie half a jaw's thickness (6 px) outward, that is
            // 6 sin(half) px behind along the shaft: the old rule's error.
            let mut centres = p;
            centres.jaw_end_inner_quantile = 0.5;
            let old = estimate_tip(&disp, None, w, h, &centres, false).unwrap();
            let behind = 6.0 * f64::to_radians(half).sin();
            assert!(
                (expect_u + bias - old.tip_u - behind).abs() <= TOL_PX,
                "{half}: {old:?}"
            );
        }
    }

    #[test]
    fn without_two_jaws_the_tip_is_on_the_centre_line_not_at_a_corner() {
        // 80x60 box: a bar 20 px wide (rows 20..40) from the left border whose end face is
        // slanted: it ends at column 60 on row 20 and at column 50 on row 39. The farthest
        // pixels are at the top corner; the tip is near their column (the mean of the last
        // 3 % along the axis), midway across the bar.
        let (w, h) = (80usize, 60usize);
        let mut disp = vec![20.0f32; w * h];
        for v in 20..40 {
            let last = 60 - (v - 20) * 10 / 19;
            for u in 0..=last {
                disp[v * w + u] = 35.0;
            }
        }
        let est = estimate_tip(&disp, None, w, h, &TipParams::default(), false).unwrap();
        assert!(!est.two_jaws(), "{est:?}");
        assert!(est.tip_u >= 56.0 && (est.tip_v - 29.5).abs() <= 1.0, "{est:?}");
        // The end point stays a pixel of the bar.
        assert!(
            disp[est.end_v as usize * w + est.end_u as usize] == 35.0,
            "{est:?}"
        );
    }

    #[test]
    fn the_end_point_is_a_pixel_of_an_open_jaw_near_its_end() {
        // Two jaws from the left border, 3 px thick, ends at (60, 12) and (60, 48); the gap
        // between them is tissue. The midpoint of the ends (60, 30) lies in the gap; the end
        // point must lie on a jaw, at its far end.
        let (w, h) = (80usize, 60usize);
        let (ja, jb) = (((0.0, 27.0), (60.0, 12.0)), ((0.0, 33.0), (60.0, 48.0)));
        let mut disp = vec![20.0f32; w * h];
        let mut on = vec![false; w * h];
        for v in 0..h {
            for u in 0..w {
                let (uf, vf) = (u as f64, v as f64);
                if seg_dist(uf, vf, ja.0, ja.1) <= 3.0 || seg_dist(uf, vf, jb.0, jb.1) <= 3.0 {
                    disp[v * w + u] = 35.0;
                    on[v * w + u] = true;
                }
            }
        }
        let est = estimate_tip(&disp, None, w, h, &TipParams::default(), false).unwrap();
        let (u, v) = (est.end_u.round() as usize, est.end_v.round() as usize);
        assert!(
            on[v * w + u],
            "end ({}, {}) is not on a jaw: {est:?}",
            est.end_u,
            est.end_v
        );
        assert!(
            est.end_u >= 57.0,
            "end ({}, {}) is not at the far end",
            est.end_u,
            est.end_v
        );
        assert!(
            !on[30 * w + 60],
            "the midpoint of the ends is tissue in this scene"
        );
    }

    #[test]
    fn tip_disparity_follows_an_inclined_instrument() {
        // A shaft from the left border to column 50 whose disparity falls 0.2 px per column
        // (it points away from the camera): the tip's disparity is the value at its end,
        // not the shaft's median.
        let (w, h) = (64usize, 40usize);
        let mut v = vec![15.0f32; w * h];
        for row in 16..24 {
            for col in 0..=50 {
                v[row * w + col] = 40.0 - 0.2 * col as f32;
            }
        }
        let est = estimate_tip(&v, None, w, h, &TipParams::default(), false).unwrap();
        let expected = 40.0 - 0.2 * est.tip_u as f32;
        assert!((est.disparity_px - expected).abs() < 0.1, "{est:?}");
        assert!((est.instrument_disparity_px - 35.0).abs() < 0.3);
    }

    #[test]
    fn a_single_surface_uses_every_valid_pixel() {
        let mut v: Vec<f32> = (0..400).map(|i| 30.0 + (i % 5) as f32 * 0.1).collect();
        v[7] = f32::NAN;
        let est = estimate_tip(&v, None, 20, 20, &TipParams::default(), false).unwrap();
        assert!(est.threshold_px.is_none());
        assert!((est.instrument_disparity_px - 30.2).abs() < 1e-4);
    }

    #[test]
    fn too_few_valid_pixels_give_no_estimate() {
        let v = vec![f32::NAN; 400];
        assert!(estimate_tip(&v, None, 20, 20, &TipParams::default(), false).is_none());
    }

    #[test]
    fn otsu_separates_two_surfaces() {
        let mut v: Vec<f32> = vec![10.0; 300];
        v.extend(std::iter::repeat_n(18.0, 100));
        let t = split_near_far(&v, 1.5, 0.25).unwrap();
        assert!(t > 10.0 && t <= 18.0);
        assert!(split_near_far(&[5.0, 5.5, 6.0], 1.5, 0.25).is_none());
    }

    #[test]
    fn a_surface_in_front_of_the_instrument_is_counted() {
        let p = TipParams::default();
        let (w, h) = (60, 40);
        let alone = scene(40);
        let est = estimate_tip(&alone, None, w, h, &p, false).unwrap();
        assert_eq!(est.nearer_share, 0.0, "tissue behind only");
        // A crossing shaft at 50 px over the right third of the window (columns 40..60).
        let mut covered = alone.clone();
        for row in 0..h {
            for col in 40..w {
                if is_valid(covered[row * w + col]) {
                    covered[row * w + col] = 50.0;
                }
            }
        }
        let valid_px: Vec<f32> = covered.iter().copied().filter(|d| is_valid(*d)).collect();
        let share = nearer_share(&valid_px, 35.0, &p);
        let valid = valid_px.len() as f64;
        let nearer = covered.iter().filter(|d| is_valid(**d) && **d > 36.75).count() as f64;
        assert!(
            (share - nearer / valid).abs() < 1e-12 && (share - 1.0 / 3.0).abs() < 0.02,
            "{share}"
        );
        // Within max(min_gap_px, band_frac x d) of the tip: the instrument itself, not in front.
        assert_eq!(nearer_share(&valid_px, 49.0, &p), 0.0);
    }

    /// Pixels `(u, v, d)` of the filled rectangle `u0..u1 x v0..v1`.
    fn rect(u0: usize, u1: usize, v0: usize, v1: usize) -> Vec<(f64, f64, f32)> {
        (v0..v1)
            .flat_map(|v| (u0..u1).map(move |u| (u as f64, v as f64, 30.0)))
            .collect()
    }

    #[test]
    fn half_width_is_the_end_s_own_whatever_its_shape() {
        let axis = (1.0, 0.0);
        // A shaft 12 px wide entering from the left: 6 px.
        let shaft = rect(0, 60, 10, 22);
        assert_eq!(half_width(&shaft, axis), Some(6.0));
        // Two open jaws 5 px wide each, apart across the axis: half the sum of their widths.
        let mut jaws = rect(0, 60, 0, 5);
        jaws.extend(rect(0, 60, 20, 25));
        assert_eq!(half_width(&jaws, axis), Some(5.0));
        // A rod 6 px wide bent across the axis at its end (a hook): the rod's, not the
        // bend's length.
        let mut hook = rect(0, 60, 10, 16);
        hook.extend(rect(54, 60, 16, 40));
        assert_eq!(half_width(&hook, axis), Some(3.0));
        // Too short along the axis for a width.
        assert_eq!(half_width(&rect(0, 4, 0, 40), axis), None);
    }
}
