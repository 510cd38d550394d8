//! A small depth-over-time plot (PNG) drawn with OpenCV: axes with ticks and labels, the
//! tip depth (or disparity when depth is relative) as a line, lost frames as red marks.

use std::path::Path;

use opencv::core::{Mat, Point, Scalar, CV_8UC3};
use opencv::imgproc;

use crate::error::{cv, TrackError};

const W: i32 = 760;
const H: i32 = 320;
const LEFT: i32 = 70;
const RIGHT: i32 = 20;
const TOP: i32 = 36;
const BOTTOM: i32 = 46;

/// One point of the plot: x (seconds or frame), y (`None` = no value), lost flag.
pub type PlotPoint = (f64, Option<f64>, bool);

/// "Nice" tick spacing for a range.
fn tick_step(range: f64, target: usize) -> f64 {
    let raw = range / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let n = raw / mag;
    mag * if n < 1.5 {
        1.0
    } else if n < 3.5 {
        2.0
    } else if n < 7.5 {
        5.0
    } else {
        10.0
    }
}

fn text(img: &mut Mat, s: &str, x: i32, y: i32, scale: f64) -> Result<(), TrackError> {
    cv(
        imgproc::put_text(
            img,
            s,
            Point::new(x, y),
            imgproc::FONT_HERSHEY_SIMPLEX,
            scale,
            Scalar::all(30.0),
            1,
            imgproc::LINE_AA,
            false,
        ),
        || "plot text".into(),
    )
}

/// Draw the plot and write it atomically to `path`.
pub fn write_plot(
    path: &Path,
    points: &[PlotPoint],
    title: &str,
    x_label: &str,
    y_label: &str,
) -> Result<(), TrackError> {
    let mut img = cv(
        Mat::new_rows_cols_with_default(H, W, CV_8UC3, Scalar::all(255.0)),
        || "plot canvas".into(),
    )?;
    let xs: Vec<f64> = points.iter().map(|p| p.0).collect();
    let ys: Vec<f64> = points.iter().filter_map(|p| p.1).collect();
    let (x0, x1) = (
        xs.iter().copied().fold(f64::INFINITY, f64::min),
        xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    let (mut y0, mut y1) = (
        ys.iter().copied().fold(f64::INFINITY, f64::min),
        ys.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    let (x0, x1) = if x0.is_finite() && x1 > x0 {
        (x0, x1)
    } else {
        (0.0, 1.0)
    };
    if !(y0.is_finite() && y1.is_finite()) {
        (y0, y1) = (0.0, 1.0);
    }
    let pad = ((y1 - y0) * 0.08).max(0.5);
    let (y0, y1) = (y0 - pad, y1 + pad);
    let (pw, ph) = (f64::from(W - LEFT - RIGHT), f64::from(H - TOP - BOTTOM));
    let px = |x: f64| LEFT + ((x - x0) / (x1 - x0) * pw).round() as i32;
    let py = |y: f64| TOP + ((y1 - y) / (y1 - y0) * ph).round() as i32;
    let axis = Scalar::all(0.0);
    let grid = Scalar::all(225.0);
    let line = |img: &mut Mat, a: Point, b: Point, c: Scalar, t: i32| {
        cv(imgproc::line(img, a, b, c, t, imgproc::LINE_AA, 0), || {
            "plot line".into()
        })
    };
    // Ticks and grid.
    let sx = tick_step(x1 - x0, 8);
    let mut t = (x0 / sx).ceil() * sx;
    while t <= x1 + 1e-9 {
        let x = px(t);
        line(&mut img, Point::new(x, TOP), Point::new(x, H - BOTTOM), grid, 1)?;
        line(
            &mut img,
            Point::new(x, H - BOTTOM),
            Point::new(x, H - BOTTOM + 5),
            axis,
            1,
        )?;
        text(
            &mut img,
            &format!("{t:.*}", if sx < 1.0 { 1 } else { 0 }),
            x - 10,
            H - BOTTOM + 20,
            0.4,
        )?;
        t += sx;
    }
    let sy = tick_step(y1 - y0, 5);
    let mut t = (y0 / sy).ceil() * sy;
    while t <= y1 + 1e-9 {
        let y = py(t);
        line(&mut img, Point::new(LEFT, y), Point::new(W - RIGHT, y), grid, 1)?;
        line(&mut img, Point::new(LEFT - 5, y), Point::new(LEFT, y), axis, 1)?;
        text(
            &mut img,
            &format!("{t:.*}", if sy < 1.0 { 1 } else { 0 }),
            8,
            y + 4,
            0.4,
        )?;
        t += sy;
    }
    line(
        &mut img,
        Point::new(LEFT, TOP),
        Point::new(LEFT, H - BOTTOM),
        axis,
        1,
    )?;
    line(
        &mut img,
        Point::new(LEFT, H - BOTTOM),
        Point::new(W - RIGHT, H - BOTTOM),
        axis,
        1,
    )?;
    let mut base = 0;
    let tw = cv(
        imgproc::get_text_size(title, imgproc::FONT_HERSHEY_SIMPLEX, 0.55, 1, &mut base),
        || "plot title".into(),
    )?
    .width;
    text(&mut img, title, (W - tw) / 2, 22, 0.55)?;
    text(&mut img, x_label, W / 2 - 30, H - 10, 0.45)?;
    text(&mut img, y_label, 8, TOP - 8, 0.4)?;
    // Data: a line through consecutive known values, red ticks for lost frames.
    let blue = Scalar::new(180.0, 90.0, 20.0, 0.0);
    let red = Scalar::new(30.0, 30.0, 220.0, 0.0);
    let mut prev: Option<Point> = None;
    for &(x, y, lost) in points {
        if lost {
            line(
                &mut img,
                Point::new(px(x), H - BOTTOM - 8),
                Point::new(px(x), H - BOTTOM),
                red,
                2,
            )?;
        }
        match y {
            Some(y) => {
                let p = Point::new(px(x), py(y));
                if let Some(q) = prev {
                    line(&mut img, q, p, blue, 2)?;
                } else {
                    cv(
                        imgproc::circle(&mut img, p, 2, blue, -1, imgproc::LINE_AA, 0),
                        || "plot point".into(),
                    )?;
                }
                prev = Some(p);
            }
            None => prev = None,
        }
    }
    stereo_cv::io::write_image(path, &img)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_steps_are_round_numbers() {
        assert_eq!(tick_step(10.0, 5), 2.0);
        assert_eq!(tick_step(1.7, 8), 0.2);
        assert_eq!(tick_step(240.0, 5), 50.0);
    }

    #[test]
    fn plot_is_written_as_png() {
        use opencv::prelude::*;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.png");
        let pts: Vec<PlotPoint> = (0..50)
            .map(|i| {
                (
                    f64::from(i) * 0.05,
                    (i != 20).then_some(100.0 + f64::from(i)),
                    i == 20,
                )
            })
            .collect();
        write_plot(&path, &pts, "tip depth", "time (s)", "mm").unwrap();
        let img = stereo_cv::io::read_image(&path, opencv::imgcodecs::IMREAD_COLOR).unwrap();
        assert_eq!((img.cols(), img.rows()), (W, H));
    }
}
