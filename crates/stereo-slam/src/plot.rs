//! Top-down pictures (the paper's 2D map): map points and paths seen from above, `x` to the
//! right and `z` (forward at frame 0) up, with a scale bar.

use std::path::Path;

use nalgebra::Point3;
use opencv::core::{Mat, Point, Scalar, CV_8UC3};
use opencv::imgproc;

use crate::error::{CvResultExt, SlamError};

/// A path to draw, positions in mm.
#[derive(Debug, Clone)]
pub struct PlotPath<'a> {
    pub points_mm: &'a [Point3<f64>],
    /// BGR.
    pub colour: (u8, u8, u8),
    pub label: &'a str,
}

/// Draw map points (grey) and paths (with a legend) seen from above, and write a PNG.
pub fn write_topdown(
    path: &Path,
    map_points_mm: &[Point3<f64>],
    paths: &[PlotPath<'_>],
    title: &str,
) -> Result<(), SlamError> {
    let size_px = 900i32;
    let margin = 50.0;
    // Bounds: every path point, and the map points between the 1st and 99th percentile.
    let mut xs: Vec<f64> = paths
        .iter()
        .flat_map(|p| p.points_mm.iter().map(|q| q.x))
        .collect();
    let mut zs: Vec<f64> = paths
        .iter()
        .flat_map(|p| p.points_mm.iter().map(|q| q.z))
        .collect();
    if !map_points_mm.is_empty() {
        let mut mx: Vec<f64> = map_points_mm.iter().map(|p| p.x).collect();
        let mut mz: Vec<f64> = map_points_mm.iter().map(|p| p.z).collect();
        mx.sort_by(f64::total_cmp);
        mz.sort_by(f64::total_cmp);
        let q = |v: &[f64], f: f64| v[((v.len() - 1) as f64 * f) as usize];
        xs.extend([q(&mx, 0.01), q(&mx, 0.99)]);
        zs.extend([q(&mz, 0.01), q(&mz, 0.99)]);
    }
    let lo_hi = |v: &[f64]| {
        v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        })
    };
    let (mut x0, mut x1) = lo_hi(&xs);
    let (mut z0, mut z1) = lo_hi(&zs);
    if !x0.is_finite() {
        (x0, x1, z0, z1) = (-1000.0, 1000.0, -1000.0, 1000.0);
    }
    let span = (x1 - x0).max(z1 - z0).max(1000.0);
    let (cx, cz) = ((x0 + x1) / 2.0, (z0 + z1) / 2.0);
    (x0, z0) = (cx - span / 2.0, cz - span / 2.0);
    let scale = (f64::from(size_px) - 2.0 * margin) / span;
    let to_px = |p: &Point3<f64>| -> Point {
        Point::new(
            (margin + (p.x - x0) * scale).round() as i32,
            (f64::from(size_px) - margin - (p.z - z0) * scale).round() as i32,
        )
    };
    let mut img =
        Mat::new_rows_cols_with_default(size_px, size_px, CV_8UC3, Scalar::all(255.0)).ctx("plot canvas")?;
    for p in map_points_mm {
        let q = to_px(p);
        if q.x < 0 || q.y < 0 || q.x >= size_px || q.y >= size_px {
            continue;
        }
        imgproc::circle(
            &mut img,
            q,
            1,
            Scalar::new(170.0, 170.0, 170.0, 0.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .ctx("plot points")?;
    }
    for (k, pth) in paths.iter().enumerate() {
        let c = Scalar::new(
            f64::from(pth.colour.0),
            f64::from(pth.colour.1),
            f64::from(pth.colour.2),
            0.0,
        );
        for w in pth.points_mm.windows(2) {
            imgproc::line(&mut img, to_px(&w[0]), to_px(&w[1]), c, 2, imgproc::LINE_AA, 0)
                .ctx("plot path")?;
        }
        if let Some(first) = pth.points_mm.first() {
            imgproc::circle(&mut img, to_px(first), 5, c, 2, imgproc::LINE_AA, 0).ctx("plot start")?;
        }
        let y = 50 + 24 * k as i32;
        imgproc::line(
            &mut img,
            Point::new(20, y - 5),
            Point::new(50, y - 5),
            c,
            3,
            imgproc::LINE_AA,
            0,
        )
        .ctx("legend")?;
        text(&mut img, pth.label, Point::new(58, y))?;
    }
    text(&mut img, title, Point::new(20, 24))?;
    // Scale bar: a round length near a fifth of the picture.
    let target_mm = span / 5.0;
    let step = 10f64.powf(target_mm.log10().floor());
    let bar_mm = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * step)
        .filter(|b| *b <= target_mm)
        .fold(step, f64::max);
    let bar_px = (bar_mm * scale).round() as i32;
    let (bx, by) = (20, size_px - 20);
    imgproc::line(
        &mut img,
        Point::new(bx, by),
        Point::new(bx + bar_px, by),
        Scalar::all(0.0),
        2,
        imgproc::LINE_8,
        0,
    )
    .ctx("scale bar")?;
    let label = if bar_mm >= 1000.0 {
        format!("{} m   (top view: x right, z up)", bar_mm / 1000.0)
    } else {
        format!("{bar_mm} mm   (top view: x right, z up)")
    };
    text(&mut img, &label, Point::new(bx, by - 8))?;
    Ok(stereo_cv::io::write_image(path, &img)?)
}

fn text(img: &mut Mat, s: &str, at: Point) -> Result<(), SlamError> {
    imgproc::put_text(
        img,
        s,
        at,
        imgproc::FONT_HERSHEY_SIMPLEX,
        0.55,
        Scalar::all(20.0),
        1,
        imgproc::LINE_AA,
        false,
    )
    .ctx("plot text")
}

/// The calibration check as a picture: matched key points by disparity near zero (bars),
/// zero, the gap left to noise (below it: impossible, red), and where zero lies after the
/// correction (blue).
pub fn write_check_plot(path: &Path, r: &crate::check::CheckReport, title: &str) -> Result<(), SlamError> {
    let (w, h) = (900i32, 500i32);
    let (left, right, top, bottom) = (60.0, 20.0, 130.0, 60.0);
    let from = r.histogram_from_px;
    let to = from + r.bin_px * r.counts.len() as f64;
    let x_of = |d: f64| (left + (d - from) / (to - from) * (f64::from(w) - left - right)).round() as i32;
    let peak = r.counts.iter().copied().max().unwrap_or(0).max(1) as f64;
    let y0 = f64::from(h) - bottom;
    let y_of = |c: f64| (y0 - c / peak * (y0 - top)).round() as i32;
    let mut img = Mat::new_rows_cols_with_default(h, w, CV_8UC3, Scalar::all(255.0)).ctx("plot canvas")?;
    // Below the gap: where no point can be.
    imgproc::rectangle(
        &mut img,
        opencv::core::Rect::from_points(
            Point::new(x_of(from), top as i32),
            Point::new(x_of(-r.gap_px), y0 as i32),
        ),
        Scalar::new(225.0, 225.0, 255.0, 0.0),
        -1,
        imgproc::LINE_8,
        0,
    )
    .ctx("plot region")?;
    for (k, &c) in r.counts.iter().enumerate() {
        let d = from + k as f64 * r.bin_px;
        let (xa, xb) = (x_of(d) + 1, x_of(d + r.bin_px) - 1);
        if c == 0 || xb <= xa {
            continue;
        }
        imgproc::rectangle(
            &mut img,
            opencv::core::Rect::from_points(Point::new(xa, y_of(c as f64)), Point::new(xb, y0 as i32)),
            Scalar::all(110.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .ctx("plot bars")?;
    }
    // Vertical lines, with their legend under the title.
    let vline = |img: &mut Mat, d: f64, colour: Scalar, label: &str, row: i32| -> Result<(), SlamError> {
        let x = x_of(d);
        imgproc::line(
            img,
            Point::new(x, top as i32),
            Point::new(x, y0 as i32),
            colour,
            2,
            imgproc::LINE_AA,
            0,
        )
        .ctx("plot line")?;
        let y = 72 + 18 * row;
        imgproc::line(
            img,
            Point::new(20, y - 5),
            Point::new(45, y - 5),
            colour,
            2,
            imgproc::LINE_AA,
            0,
        )
        .ctx("legend")?;
        imgproc::put_text(
            img,
            label,
            Point::new(52, y),
            imgproc::FONT_HERSHEY_SIMPLEX,
            0.45,
            colour,
            1,
            imgproc::LINE_AA,
            false,
        )
        .ctx("plot text")
    };
    vline(&mut img, 0.0, Scalar::all(0.0), "0 px: a point at infinity", 0)?;
    vline(
        &mut img,
        -r.gap_px,
        Scalar::new(40.0, 40.0, 200.0, 0.0),
        &format!(
            "-{:.2} px: the gap left to noise (2.5 x the measured noise, 0.25-1 px); below it (red) only mismatches",
            r.gap_px
        ),
        1,
    )?;
    if r.offset_suspected {
        vline(
            &mut img,
            -r.correction_px,
            Scalar::new(200.0, 90.0, 20.0, 0.0),
            &format!("zero after a {:.2} px correction", r.correction_px),
            2,
        )?;
    }
    // The axis, with a tick every pixel.
    imgproc::line(
        &mut img,
        Point::new(x_of(from), y0 as i32),
        Point::new(x_of(to), y0 as i32),
        Scalar::all(0.0),
        1,
        imgproc::LINE_8,
        0,
    )
    .ctx("plot axis")?;
    let mut d = from.ceil();
    while d <= to {
        let x = x_of(d);
        imgproc::line(
            &mut img,
            Point::new(x, y0 as i32),
            Point::new(x, y0 as i32 + 6),
            Scalar::all(0.0),
            1,
            imgproc::LINE_8,
            0,
        )
        .ctx("plot tick")?;
        text(&mut img, &format!("{d:+.0}"), Point::new(x - 10, y0 as i32 + 22))?;
        d += 1.0;
    }
    text(
        &mut img,
        "disparity d + doffs with the offset the run was given, px (bars: matched key points)",
        Point::new(left as i32, h - 12),
    )?;
    text(&mut img, title, Point::new(20, 24))?;
    text(
        &mut img,
        &format!("tallest bar: {peak:.0} points"),
        Point::new(20, 46),
    )?;
    Ok(stereo_cv::io::write_image(path, &img)?)
}
