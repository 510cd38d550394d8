//! Disparity images people look at: a fixed, stated range mapped through the Turbo colour
//! map, invalid pixels black, with a legend bar under the image.

use opencv::core::{Mat, Point, Rect, Scalar, CV_8UC1, CV_8UC3};
use opencv::imgproc;
use opencv::prelude::*;

use crate::error::{CvContext, CvError};
use crate::io::FloatImage;

/// Height of the legend strip added under a coloured disparity image.
pub const LEGEND_HEIGHT: i32 = 36;

/// Colour a disparity image: `min_px..max_px` mapped linearly onto Turbo, invalid
/// (non-finite or non-positive) pixels black. With `legend`, a labelled colour bar is added
/// below the image.
pub fn colorize_disparity(
    disparity: &FloatImage,
    min_px: f32,
    max_px: f32,
    legend: bool,
) -> Result<Mat, CvError> {
    let (w, h) = (disparity.width as i32, disparity.height as i32);
    let span = (max_px - min_px).max(1e-6);
    let mut grey =
        Mat::new_rows_cols_with_default(h, w, CV_8UC1, Scalar::all(0.0)).cv_context(|| "alloc".into())?;
    let mut mask =
        Mat::new_rows_cols_with_default(h, w, CV_8UC1, Scalar::all(0.0)).cv_context(|| "alloc".into())?;
    {
        let g = grey.data_bytes_mut().cv_context(|| "grey".into())?;
        for (i, &d) in disparity.data.iter().enumerate() {
            if d.is_finite() && d > 0.0 {
                g[i] = (((d - min_px) / span).clamp(0.0, 1.0) * 255.0).round() as u8;
            }
        }
    }
    {
        let m = mask.data_bytes_mut().cv_context(|| "mask".into())?;
        for (i, &d) in disparity.data.iter().enumerate() {
            m[i] = if d.is_finite() && d > 0.0 { 255 } else { 0 };
        }
    }
    let mut colored = Mat::default();
    imgproc::apply_color_map(&grey, &mut colored, imgproc::COLORMAP_TURBO)
        .cv_context(|| "applyColorMap".into())?;
    let mut out =
        Mat::new_rows_cols_with_default(h, w, CV_8UC3, Scalar::all(0.0)).cv_context(|| "alloc".into())?;
    colored
        .copy_to_masked(&mut out, &mask)
        .cv_context(|| "masking invalid pixels".into())?;
    if !legend {
        return Ok(out);
    }
    add_legend(&out, min_px, max_px)
}

fn add_legend(image: &Mat, min_px: f32, max_px: f32) -> Result<Mat, CvError> {
    let (w, h) = (image.cols(), image.rows());
    let mut canvas = Mat::new_rows_cols_with_default(h + LEGEND_HEIGHT, w, CV_8UC3, Scalar::all(255.0))
        .cv_context(|| "alloc".into())?;
    {
        let mut top = Mat::roi_mut(&mut canvas, Rect::new(0, 0, w, h)).cv_context(|| "roi".into())?;
        image.copy_to(&mut top).cv_context(|| "copy".into())?;
    }
    let bar_x0 = 60.min(w / 4);
    let bar_x1 = (w - 60.min(w / 4)).max(bar_x0 + 1);
    let bar_w = bar_x1 - bar_x0;
    let mut ramp =
        Mat::new_rows_cols_with_default(1, bar_w, CV_8UC1, Scalar::all(0.0)).cv_context(|| "alloc".into())?;
    {
        let r = ramp.data_bytes_mut().cv_context(|| "ramp".into())?;
        for (i, px) in r.iter_mut().enumerate() {
            *px = ((i as f64 / (bar_w - 1).max(1) as f64) * 255.0).round() as u8;
        }
    }
    let mut ramp_c = Mat::default();
    imgproc::apply_color_map(&ramp, &mut ramp_c, imgproc::COLORMAP_TURBO)
        .cv_context(|| "applyColorMap".into())?;
    let mut ramp_big = Mat::default();
    imgproc::resize(
        &ramp_c,
        &mut ramp_big,
        opencv::core::Size::new(bar_w, 12),
        0.0,
        0.0,
        imgproc::INTER_NEAREST,
    )
    .cv_context(|| "resize".into())?;
    {
        let mut dst =
            Mat::roi_mut(&mut canvas, Rect::new(bar_x0, h + 4, bar_w, 12)).cv_context(|| "roi".into())?;
        ramp_big.copy_to(&mut dst).cv_context(|| "copy".into())?;
    }
    let black = Scalar::all(0.0);
    let label = |c: &mut Mat, text: &str, x: i32| -> Result<(), CvError> {
        imgproc::put_text(
            c,
            text,
            Point::new(x, h + 31),
            imgproc::FONT_HERSHEY_SIMPLEX,
            0.4,
            black,
            1,
            imgproc::LINE_AA,
            false,
        )
        .cv_context(|| "putText".into())
    };
    label(&mut canvas, &format!("{min_px:.0}"), bar_x0)?;
    let mid = format!("{:.0} px disparity (black: invalid)", 0.5 * (min_px + max_px));
    label(&mut canvas, &mid, bar_x0 + bar_w / 2 - 90)?;
    let max_text = format!("{max_px:.0}");
    label(&mut canvas, &max_text, bar_x1 - 8 * max_text.len() as i32)?;
    Ok(canvas)
}
