//! Boxes, exact mapping between the tracking resolution and full resolution, and the strip
//! of the image pair in which disparity is computed.
//!
//! A box is kept in *pixel-edge* coordinates: the integer OpenCV `Rect { x, y, w, h }`
//! covers columns `x..x + w`, i.e. the interval `[x, x + w)` of pixel edges, whose pixel
//! centres are `u = x .. x + w - 1` (pixel-centre convention of `docs/conventions.md`).
//! `imgproc::resize` maps edges linearly (`e_small = e_full * W_small / W_full`, per axis),
//! so boxes scale exactly with one factor per axis; the centre of a box in pixel-centre
//! coordinates is `x + w / 2 - 0.5`.

use camera_model::{ImageSize, PixelRect};
use opencv::core::Rect;

use crate::error::TrackError;

/// A box in pixel-edge coordinates (see the module docs), possibly fractional.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxPx {
    pub x: f64,
    pub y: f64,
    pub w: f64,
    pub h: f64,
}

impl BoxPx {
    pub fn new(x: f64, y: f64, w: f64, h: f64) -> Self {
        Self { x, y, w, h }
    }

    pub fn from_rect(r: Rect) -> Self {
        Self::new(
            f64::from(r.x),
            f64::from(r.y),
            f64::from(r.width),
            f64::from(r.height),
        )
    }

    pub fn from_pixel_rect(r: PixelRect) -> Self {
        Self::new(
            f64::from(r.x),
            f64::from(r.y),
            f64::from(r.width),
            f64::from(r.height),
        )
    }

    /// Centre in pixel-centre coordinates `(u, v)`.
    pub fn centre_uv(&self) -> (f64, f64) {
        (self.x + self.w / 2.0 - 0.5, self.y + self.h / 2.0 - 0.5)
    }

    /// The same box moved so that its centre is at `(u, v)` (pixel-centre coordinates).
    pub fn centred_at(&self, u: f64, v: f64) -> Self {
        Self::new(u + 0.5 - self.w / 2.0, v + 0.5 - self.h / 2.0, self.w, self.h)
    }

    /// Smallest integer rectangle that contains the box (rounded outwards).
    pub fn to_rect_outer(&self) -> Rect {
        let x0 = self.x.floor() as i32;
        let y0 = self.y.floor() as i32;
        let x1 = (self.x + self.w).ceil() as i32;
        let y1 = (self.y + self.h).ceil() as i32;
        Rect::new(x0, y0, x1 - x0, y1 - y0)
    }

    /// Nearest integer rectangle (edges rounded), at least 1x1.
    pub fn to_rect_round(&self) -> Rect {
        let x0 = self.x.round() as i32;
        let y0 = self.y.round() as i32;
        let x1 = ((self.x + self.w).round() as i32).max(x0 + 1);
        let y1 = ((self.y + self.h).round() as i32).max(y0 + 1);
        Rect::new(x0, y0, x1 - x0, y1 - y0)
    }

    /// True when the box lies wholly inside an image of `size` and is not empty.
    pub fn fits_in(&self, size: ImageSize) -> bool {
        self.w > 0.0
            && self.h > 0.0
            && self.x >= 0.0
            && self.y >= 0.0
            && self.x + self.w <= f64::from(size.width)
            && self.y + self.h <= f64::from(size.height)
    }

    /// The part of the box inside an image of `size` (may be empty: `w` or `h` zero).
    pub fn clipped(&self, size: ImageSize) -> Self {
        let x0 = self.x.clamp(0.0, f64::from(size.width));
        let y0 = self.y.clamp(0.0, f64::from(size.height));
        let x1 = (self.x + self.w).clamp(0.0, f64::from(size.width));
        let y1 = (self.y + self.h).clamp(0.0, f64::from(size.height));
        Self::new(x0, y0, x1 - x0, y1 - y0)
    }

    /// The box grown by `factor` around its centre (factor 3 = three times as wide and tall).
    pub fn grown(&self, factor: f64) -> Self {
        let (w, h) = (self.w * factor, self.h * factor);
        Self::new(self.x - (w - self.w) / 2.0, self.y - (h - self.h) / 2.0, w, h)
    }

    /// The same box grown about its centre so that each side is at least `side` (a side
    /// already that long is kept).
    pub fn at_least(&self, side: f64) -> Self {
        if self.w >= side && self.h >= side {
            return *self;
        }
        let (u, v) = self.centre_uv();
        Self::new(0.0, 0.0, self.w.max(side), self.h.max(side)).centred_at(u, v)
    }
}

/// Exact scale between the full-resolution view and the image the tracker sees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaleMap {
    pub full: ImageSize,
    pub small: ImageSize,
}

impl ScaleMap {
    /// Tracking image `width_px` wide (never wider than the view), height keeping the aspect.
    pub fn for_width(full: ImageSize, width_px: u32) -> Result<Self, TrackError> {
        if full.width == 0 || full.height == 0 {
            return Err(TrackError::invalid("view size", format!("empty view {full}")));
        }
        let w = width_px.clamp(16, full.width);
        let h = ((f64::from(full.height) * f64::from(w) / f64::from(full.width)).round() as u32).max(1);
        Ok(Self {
            full,
            small: ImageSize { width: w, height: h },
        })
    }

    /// `small / full` along x and along y.
    pub fn factors(&self) -> (f64, f64) {
        (
            f64::from(self.small.width) / f64::from(self.full.width),
            f64::from(self.small.height) / f64::from(self.full.height),
        )
    }

    /// A box of the small image in full-resolution coordinates (exact).
    pub fn to_full(&self, b: BoxPx) -> BoxPx {
        let (sx, sy) = self.factors();
        BoxPx::new(b.x / sx, b.y / sy, b.w / sx, b.h / sy)
    }

    /// A full-resolution box in small-image coordinates (exact).
    pub fn to_small(&self, b: BoxPx) -> BoxPx {
        let (sx, sy) = self.factors();
        BoxPx::new(b.x * sx, b.y * sy, b.w * sx, b.h * sy)
    }

    /// A pixel-centre point `(u, v)` of the small image in full-resolution pixels.
    pub fn point_to_full(&self, u: f64, v: f64) -> (f64, f64) {
        let (sx, sy) = self.factors();
        ((u + 0.5) / sx - 0.5, (v + 0.5) / sy - 0.5)
    }
}

/// Where to compute disparity for one box: a strip of rows around the box, and columns from
/// `num_disparities + margin` left of the box to `margin` right of it, the same in both views
/// (so every pixel of the box has its whole disparity range inside the right strip). Near
/// the view's left edge the views have fewer columns than that: both strips are then padded
/// on the left with `pad_left` copies of their first column, so that the matcher (which leaves the first
/// `num_disparities` columns of its image without a value) still reaches the box. A box
/// pixel whose match lies in the padding has no match in the right view at all.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Strip {
    /// The strip, in view pixels.
    pub rect: Rect,
    /// The box's integer rectangle, in pixels of the padded strip.
    pub box_in_strip: Rect,
    /// Columns added left of both strips.
    pub pad_left: i32,
}

impl Strip {
    /// Plan the strip for `b` (full-resolution view pixels) in a view of `size`.
    /// `None` when the box does not overlap the view.
    pub fn plan(b: BoxPx, size: ImageSize, num_disparities: i32, margin: i32) -> Option<Self> {
        Self::plan_aligned(b, size, num_disparities, margin, 1)
    }

    /// [`Strip::plan`], with the padded strip's width and height made multiples of
    /// `multiple` (more context right and below, or left and above at the view's edge), so
    /// that a strip matched at `1 / multiple` of the resolution is downscaled by a whole
    /// factor: OpenCV's `INTER_AREA` takes its fast path then (0.1 ms for a 560x420 strip
    /// against 1.5 ms for 561x421, here).
    pub fn plan_aligned(
        b: BoxPx,
        size: ImageSize,
        num_disparities: i32,
        margin: i32,
        multiple: i32,
    ) -> Option<Self> {
        let inner = b.clipped(size).to_rect_outer();
        if inner.width <= 0 || inner.height <= 0 {
            return None;
        }
        let (w, h) = (size.width as i32, size.height as i32);
        let mut x0 = (inner.x - num_disparities - margin).max(0);
        let mut pad_left = x0 - (inner.x - num_disparities - margin);
        let mut x1 = (inner.x + inner.width + margin).min(w);
        let mut y0 = (inner.y - margin).max(0);
        let mut y1 = (inner.y + inner.height + margin).min(h);
        if multiple > 1 {
            let short = |len: i32| (multiple - len % multiple) % multiple;
            let extra = short(pad_left + x1 - x0);
            let right = extra.min(w - x1);
            let left = (extra - right).min(x0);
            (x1, x0, pad_left) = (x1 + right, x0 - left, pad_left + extra - right - left);
            let extra = short(y1 - y0);
            let below = extra.min(h - y1);
            (y1, y0) = (y1 + below, (y0 - (extra - below)).max(0));
        }
        let rect = Rect::new(x0, y0, x1 - x0, y1 - y0);
        let box_in_strip = Rect::new(inner.x - x0 + pad_left, inner.y - y0, inner.width, inner.height);
        Some(Self {
            rect,
            box_in_strip,
            pad_left,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXACT: f64 = 1e-9;

    fn size(w: u32, h: u32) -> ImageSize {
        ImageSize { width: w, height: h }
    }

    #[test]
    fn at_least_grows_only_the_short_sides_about_the_centre() {
        let b = BoxPx::new(100.0, 200.0, 60.0, 300.0);
        let f = b.at_least(225.0);
        assert_eq!((f.w, f.h), (225.0, 300.0));
        assert_eq!(f.centre_uv(), b.centre_uv());
        assert_eq!(b.at_least(50.0), b);
    }

    #[test]
    fn box_round_trips_between_scales_exactly() {
        let m = ScaleMap::for_width(size(1200, 750), 500).unwrap();
        assert_eq!(m.small, size(500, 313));
        let b = BoxPx::new(613.0, 402.0, 96.0, 80.0);
        let back = m.to_full(m.to_small(b));
        for (a, e) in [(back.x, b.x), (back.y, b.y), (back.w, b.w), (back.h, b.h)] {
            assert!((a - e).abs() < EXACT, "{a} vs {e}");
        }
    }

    #[test]
    fn small_box_maps_to_full_by_each_axis_factor() {
        // The paper's flaw: a box from a 500 px wide copy used as is on the 1200 px image.
        let m = ScaleMap::for_width(size(1200, 750), 500).unwrap();
        let full = m.to_full(BoxPx::new(250.0, 100.0, 50.0, 31.3));
        assert!((full.x - 600.0).abs() < EXACT);
        assert!((full.w - 120.0).abs() < EXACT);
        assert!((full.y - 100.0 * 750.0 / 313.0).abs() < EXACT);
        // The centre pixel of the small image maps to the centre pixel of the full one.
        let (u, v) = m.point_to_full(249.5, 156.0);
        assert!((u - 599.5).abs() < EXACT && (v - 374.5).abs() < EXACT, "{u} {v}");
    }

    #[test]
    fn box_centre_is_in_pixel_centre_coordinates() {
        // Rect x=10, w=3 covers pixel centres 10, 11, 12: the centre is 11.
        let b = BoxPx::new(10.0, 20.0, 3.0, 5.0);
        assert_eq!(b.centre_uv(), (11.0, 22.0));
        let c = b.centred_at(40.0, 50.0);
        assert_eq!(c.centre_uv(), (40.0, 50.0));
    }

    #[test]
    fn strip_gives_the_box_its_whole_disparity_range() {
        let s = Strip::plan(BoxPx::new(500.0, 300.0, 80.0, 60.0), size(1200, 750), 128, 8).unwrap();
        assert_eq!(s.rect, Rect::new(500 - 136, 292, 136 + 80 + 8, 76));
        assert_eq!(s.box_in_strip, Rect::new(136, 8, 80, 60));
        assert_eq!(s.pad_left, 0);
        // Near the left border the strip is clipped and padded: the box keeps its range.
        let s = Strip::plan(BoxPx::new(20.0, 0.0, 30.0, 30.0), size(1200, 750), 128, 8).unwrap();
        assert_eq!(s.rect.x, 0);
        assert_eq!(s.pad_left, 136 - 20);
        assert_eq!(s.box_in_strip, Rect::new(136, 0, 30, 30));
        assert!(Strip::plan(BoxPx::new(1300.0, 0.0, 30.0, 30.0), size(1200, 750), 128, 8).is_none());
    }

    #[test]
    fn an_aligned_strip_holds_the_plain_one_and_is_a_multiple_of_its_factor() {
        let view = size(1200, 750);
        for (b, k) in [
            (BoxPx::new(500.3, 300.7, 81.0, 61.0), 2),
            (BoxPx::new(500.0, 300.0, 80.0, 61.0), 3),
            // At the right and bottom edges the strip grows left and up instead.
            (BoxPx::new(1139.0, 689.0, 61.0, 61.0), 2),
            // At the left edge the padding grows.
            (BoxPx::new(20.0, 0.0, 31.0, 31.0), 2),
        ] {
            let plain = Strip::plan(b, view, 128, 8).unwrap();
            let s = Strip::plan_aligned(b, view, 128, 8, k).unwrap();
            assert_eq!((s.pad_left + s.rect.width) % k, 0, "{b:?}");
            assert_eq!(s.rect.height % k, 0, "{b:?}");
            // The box is the same view rectangle, with its context kept.
            let (sx, px) = (s.rect.x - s.pad_left, plain.rect.x - plain.pad_left);
            assert_eq!(sx + s.box_in_strip.x, px + plain.box_in_strip.x);
            assert_eq!(s.rect.y + s.box_in_strip.y, plain.rect.y + plain.box_in_strip.y);
            assert!(sx <= px && s.rect.y <= plain.rect.y);
            assert!(s.rect.x + s.rect.width >= plain.rect.x + plain.rect.width);
            assert!(s.rect.y + s.rect.height >= plain.rect.y + plain.rect.height);
            assert!(s.rect.x + s.rect.width <= 1200 && s.rect.y + s.rect.height <= 750);
        }
    }
}
