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
