//! A small side-by-side stereo video drawn with OpenCV (tissue texture at one depth, a
//! textured instrument with a rounded tip at another, moving in the image and in depth),
//! with its exact truth.
#![allow(dead_code, clippy::unwrap_used, clippy::too_many_arguments)]

use std::path::{Path, PathBuf};

use opencv::core::{Mat, Point, Rect, Scalar, Size, Vector, CV_8UC1, CV_8UC3};
use opencv::prelude::*;
use opencv::{imgproc, videoio};
use rand::{Rng, SeedableRng};

/// Focal length of the full-size views, px, and baseline, mm (depth = f * B / d).
pub const FOCAL_PX: f64 = 1000.0;
pub const BASELINE_MM: f64 = 5.0;

#[derive(Debug, Clone, Copy)]
pub struct Truth {
    pub tip_u: f64,
    pub tip_v: f64,
    pub disparity_px: f64,
    pub depth_mm: f64,
    /// Radius of the drawn rod (half its width) in this frame, view pixels.
    pub rod_radius_px: f64,
}

impl Truth {
    /// The depth of the axis of a round rod as wide as the drawn one (which is flat): its
    /// radius behind the drawn surface.
    pub fn axis_depth_mm(&self, focal_px: f64) -> f64 {
        self.depth_mm * (1.0 + self.rod_radius_px / focal_px)
    }
}

#[derive(Debug)]
pub struct DrawnVideo {
    pub video: PathBuf,
    pub layout: PathBuf,
    pub truth: Vec<Truth>,
    pub scale: f64,
    pub focal_px: f64,
    /// Initial box X,Y,W,H around the tip (left-view pixels).
    pub bbox: String,
    pub frame_size: (i32, i32),
}

fn noise_texture(w: i32, h: i32, seed: u64, blur: f64) -> Mat {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let data: Vec<u8> = (0..w * h).map(|_| rng.gen::<u8>()).collect();
    let m = Mat::from_slice(&data)
        .unwrap()
        .reshape(1, h)
        .unwrap()
        .try_clone()
        .unwrap();
    let mut b = Mat::default();
    imgproc::gaussian_blur(
        &m,
        &mut b,
        Size::new(0, 0),
        blur,
        0.0,
        opencv::core::BORDER_REFLECT,
    )
    .unwrap();
    let mut n = Mat::default();
    opencv::core::normalize(
        &b,
        &mut n,
        0.0,
        255.0,
        opencv::core::NORM_MINMAX,
        -1,
        &opencv::core::no_array(),
    )
    .unwrap();
    n
}

fn tint(grey: &Mat, gains: [f64; 3], offsets: [f64; 3]) -> Mat {
    let mut chans = Vector::<Mat>::new();
    for c in 0..3 {
        let mut ch = Mat::default();
        grey.convert_to(&mut ch, opencv::core::CV_8U, gains[c], offsets[c])
            .unwrap();
        chans.push(ch);
    }
    let mut out = Mat::default();
    opencv::core::merge(&chans, &mut out).unwrap();
    out
}

/// Direction from the tip up the shaft (towards the lower right), unit.
const AXIS: (f64, f64) = (0.819_231_920_519_041_3, 0.573_462_344_363_328_9);

/// One view: tissue shifted by `d_bg`, the instrument (tip at `tip_u - d_fg`, `tip_v`),
/// its texture and radius `r` drawn at `size` times their size.
fn draw_view(
    bg_tex: &Mat,
    fg_tex: &Mat,
    w: i32,
    h: i32,
    ox: i32,
    tip: (f64, f64),
    d_fg: f64,
    d_bg: i32,
    r: f64,
    size: f64,
) -> Mat {
    let mut view = Mat::roi(bg_tex, Rect::new(ox + d_bg, 0, w, h))
        .unwrap()
        .try_clone()
        .unwrap();
    let (tu, tv) = (tip.0 - d_fg, tip.1);
    let c = f64::from(fg_tex.cols()) / 2.0;
    let m = Mat::from_slice_2d(&[[size, 0.0, tu - size * c], [0.0, size, tv - size * c]]).unwrap();
    let mut fg = Mat::default();
    imgproc::warp_affine(
        fg_tex,
        &mut fg,
        &m,
        Size::new(w, h),
        imgproc::INTER_LINEAR,
        opencv::core::BORDER_REFLECT,
        Scalar::default(),
    )
    .unwrap();
    let mut mask = Mat::new_rows_cols_with_default(h, w, CV_8UC1, Scalar::all(0.0)).unwrap();
    let r = r * size;
    let (cx, cy) = (tu + r * AXIS.0, tv + r * AXIS.1);
    let (px, py) = (-AXIS.1 * r, AXIS.0 * r);
    let far = 4000.0;
    let (ex, ey) = (cx + far * AXIS.0, cy + far * AXIS.1);
    let q = |x: f64, y: f64| Point::new((x * 16.0).round() as i32, (y * 16.0).round() as i32);
    let poly: Vector<Point> = vec![
        q(cx + px, cy + py),
        q(ex + px, ey + py),
        q(ex - px, ey - py),
        q(cx - px, cy - py),
    ]
    .into();
    let polys: Vector<Vector<Point>> = vec![poly].into();
    imgproc::fill_poly(
        &mut mask,
        &polys,
        Scalar::all(255.0),
        imgproc::LINE_AA,
        4,
        Point::default(),
    )
    .unwrap();
    imgproc::circle(
        &mut mask,
        q(cx, cy),
        (r * 16.0).round() as i32,
        Scalar::all(255.0),
        -1,
        imgproc::LINE_AA,
        4,
    )
    .unwrap();
    let mut hard = Mat::default();
    imgproc::threshold(&mask, &mut hard, 127.0, 255.0, imgproc::THRESH_BINARY).unwrap();
    fg.copy_to_masked(&mut view, &hard).unwrap();
    view
}

/// Draw `frames` side-by-side frames at `scale` of the 2600x1000 laparoscope layout (left view
/// at x 60..1260, right at 1340..2540, y 160..910) into `dir/sbs.mp4`, with `dir/layout.toml`.
pub fn draw_video(dir: &Path, frames: usize, scale: f64) -> DrawnVideo {
    draw_video_hiding(dir, frames, scale, 0..0)
}

/// As [`draw_video`], with the instrument left out of the frames in `hidden` (it leaves the
/// view and comes back).
pub fn draw_video_hiding(
    dir: &Path,
    frames: usize,
    scale: f64,
    hidden: std::ops::Range<usize>,
) -> DrawnVideo {
    draw(dir, frames, scale, hidden, None)
}

/// As [`draw_video`], with the instrument receding: its disparity falls evenly from 48 px
/// (full size) to `end_share` of that on the last frame, and its image (texture and width)
/// shrinks with it, as a rigid body's does at the depth `f B / d`. The tissue lies at 12 px.
pub fn draw_receding_video(dir: &Path, frames: usize, scale: f64, end_share: f64) -> DrawnVideo {
    draw(dir, frames, scale, 0..0, Some(end_share))
}

/// [`draw_video_hiding`] and [`draw_receding_video`].
fn draw(
    dir: &Path,
    frames: usize,
    scale: f64,
    hidden: std::ops::Range<usize>,
    recede_to: Option<f64>,
) -> DrawnVideo {
    let s = |v: f64| (v * scale).round() as i32;
    let (w, h) = (s(1200.0), s(750.0));
    let (fw, fh) = (s(2600.0), s(1000.0));
    let (lx, rx, y0) = (s(60.0), s(1340.0), s(160.0));
    let focal_px = FOCAL_PX * scale;
    let margin = s(300.0);
    let bg_tex = tint(
        &noise_texture(w + 2 * margin, h, 1, 2.5 * scale.max(0.5)),
        [0.35, 0.35, 0.55],
        [50.0, 40.0, 100.0],
    );
    let fg_tex = tint(
        &noise_texture(s(1600.0), s(1600.0), 2, 1.5 * scale.max(0.5)),
        [0.55, 0.55, 0.5],
        [80.0, 75.0, 70.0],
    );
    let d_bg = if recede_to.is_some() { 12.0 } else { 25.0 } * scale;
    let r = 16.0 * scale;
    let video = dir.join("sbs.mp4");
    let fourcc = videoio::VideoWriter::fourcc('m', 'p', '4', 'v').unwrap();
    let mut wr = videoio::VideoWriter::new(&video, fourcc, 20.0, Size::new(fw, fh), true).unwrap();
    assert!(wr.is_opened().unwrap());
    let mut truth = Vec::new();
    for i in 0..frames {
        let t = i as f64 / frames.max(1) as f64 * 2.0 * std::f64::consts::PI;
        let tip = (
            f64::from(w) * (0.45 + 0.10 * t.sin()),
            f64::from(h) * (0.45 + 0.08 * (1.3 * t).cos()),
        );
        let (d_fg, size) = match recede_to {
            Some(end) => {
                let share = 1.0 - (1.0 - end) * i as f64 / (frames.max(2) - 1) as f64;
                (48.0 * share * scale, share)
            }
            None => ((40.0 + 6.0 * (0.8 * t).sin()) * scale, 1.0),
        };
        // A hidden instrument is drawn far outside the view.
        let drawn_tip = if hidden.contains(&i) {
            (-10_000.0, -10_000.0)
        } else {
            tip
        };
        let left = draw_view(&bg_tex, &fg_tex, w, h, margin, drawn_tip, 0.0, 0, r, size);
        let right = draw_view(
            &bg_tex,
            &fg_tex,
            w,
            h,
            margin,
            drawn_tip,
            d_fg,
            d_bg.round() as i32,
            r,
            size,
        );
        let mut frame = Mat::new_rows_cols_with_default(fh, fw, CV_8UC3, Scalar::all(0.0)).unwrap();
        left.copy_to(&mut Mat::roi_mut(&mut frame, Rect::new(lx, y0, w, h)).unwrap())
            .unwrap();
        right
            .copy_to(&mut Mat::roi_mut(&mut frame, Rect::new(rx, y0, w, h)).unwrap())
            .unwrap();
        wr.write(&frame).unwrap();
        truth.push(Truth {
            tip_u: tip.0,
            tip_v: tip.1,
            disparity_px: d_fg,
            depth_mm: focal_px * BASELINE_MM / d_fg,
            rod_radius_px: r * size,
        });
    }
    wr.release().unwrap();
    let layout = dir.join("layout.toml");
    std::fs::write(
        &layout,
        format!("[left]\nx = {lx}\ny = {y0}\nwidth = {w}\nheight = {h}\n\n[right]\nx = {rx}\ny = {y0}\nwidth = {w}\nheight = {h}\n"),
    )
    .unwrap();
    let half = s(48.0);
    let (u0, v0) = (truth[0].tip_u, truth[0].tip_v);
    let bbox = format!(
        "{},{},{},{}",
        (u0 + 0.5).round() as i32 - half,
        (v0 + 0.5).round() as i32 - half,
        2 * half,
        2 * half
    );
    DrawnVideo {
        video,
        layout,
        truth,
        scale,
        focal_px,
        bbox,
        frame_size: (fw, fh),
    }
}
