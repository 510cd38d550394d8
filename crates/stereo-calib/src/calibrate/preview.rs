//! Preview pictures: detected corners, rectified pairs with row lines, coverage heat maps.

use opencv::calib3d;
use opencv::core::{self, Mat, Point, Point2f, Rect, Scalar, Vector, CV_8UC1};
use opencv::imgproc;
use opencv::prelude::*;
use stereo_cv::rectify::RectifyMaps;
use stereo_cv::CvContext;

use super::detect::Board;
use super::error::CalibError;
use super::quality::{Coverage, COVERAGE_GRID};
use super::solve::PairCorners;

/// Spacing of the horizontal lines on rectified previews, pixels.
pub const LINE_SPACING_PX: i32 = 32;

fn to_bgr(image: &Mat) -> Result<Mat, CalibError> {
    if image.channels() == 3 {
        return Ok(image.try_clone().cv_context(|| "copying an image".into())?);
    }
    let mut out = Mat::default();
    imgproc::cvt_color(image, &mut out, imgproc::COLOR_GRAY2BGR, 0).cv_context(|| "grey to colour".into())?;
    Ok(out)
}

fn hconcat(a: &Mat, b: &Mat) -> Result<Mat, CalibError> {
    let mut v = Vector::<Mat>::new();
    v.push(a.clone());
    v.push(b.clone());
    let mut out = Mat::default();
    core::hconcat(&v, &mut out).cv_context(|| "joining two images side by side".into())?;
    Ok(out)
}

fn label(image: &mut Mat, text: &str, at: Point) -> Result<(), CalibError> {
    for (colour, thickness) in [
        (Scalar::new(0.0, 0.0, 0.0, 0.0), 4),
        (Scalar::new(255.0, 255.0, 255.0, 0.0), 1),
    ] {
        imgproc::put_text(
            image,
            text,
            at,
            imgproc::FONT_HERSHEY_SIMPLEX,
            0.6,
            colour,
            thickness,
            imgproc::LINE_AA,
            false,
        )
        .cv_context(|| "drawing text".into())?;
    }
    Ok(())
}

/// Left and right colour images with the detected corners drawn, side by side: the
/// whole-board pattern, or the ChArUco corners used (those seen in both images) with their
/// ids.
pub fn corners_pair(
    left: &Mat,
    right: &Mat,
    pair: &PairCorners,
    board: &Board,
    title: &str,
) -> Result<Mat, CalibError> {
    let mut l = to_bgr(left)?;
    let mut r = to_bgr(right)?;
    for (image, corners) in [(&mut l, &pair.left), (&mut r, &pair.right)] {
        match &pair.ids {
            Some(ids) => {
                let ids: Vector<i32> = ids.iter().copied().collect();
                opencv::aruco::draw_detected_corners_charuco(
                    image,
                    corners,
                    &ids,
                    Scalar::new(0.0, 0.0, 255.0, 0.0),
                )
                .cv_context(|| "drawDetectedCornersCharuco".into())?;
            }
            None => calib3d::draw_chessboard_corners(image, board.pattern(), corners, true)
                .cv_context(|| "drawChessboardCorners".into())?,
        }
    }
    let mut out = hconcat(&l, &r)?;
    label(&mut out, title, Point::new(8, 22))?;
    Ok(out)
}

/// The rectified pair side by side with a horizontal line every [`LINE_SPACING_PX`].
pub fn rectified_pair(left: &Mat, right: &Mat, maps: &RectifyMaps, title: &str) -> Result<Mat, CalibError> {
    let l = to_bgr(&maps.rectify_left(left)?)?;
    let r = to_bgr(&maps.rectify_right(right)?)?;
    let mut out = hconcat(&l, &r)?;
    let width = out.cols();
    let mut y = LINE_SPACING_PX;
    while y < out.rows() {
        imgproc::line(
            &mut out,
            Point::new(0, y),
            Point::new(width - 1, y),
            Scalar::new(0.0, 255.0, 0.0, 0.0),
            1,
            imgproc::LINE_8,
            0,
        )
        .cv_context(|| "drawing a row line".into())?;
        y += LINE_SPACING_PX;
    }
    label(&mut out, title, Point::new(8, 22))?;
    Ok(out)
}

/// Coverage heat map: grid cells coloured by corner count (Turbo) over a dimmed view,
/// empty cells left dark, every corner as a dot.
pub fn coverage_map<'a>(
    base: &Mat,
    coverage: &Coverage,
    corner_sets: impl Iterator<Item = &'a Vector<Point2f>>,
    title: &str,
) -> Result<Mat, CalibError> {
    let base = to_bgr(base)?;
    let (w, h) = (base.cols(), base.rows());
    let g = COVERAGE_GRID as i32;
    let max = coverage
        .counts
        .iter()
        .flatten()
        .copied()
        .max()
        .unwrap_or(0)
        .max(1);
    // One byte per cell: 0 = empty, else 1..255 by count.
    let mut cells = Mat::new_rows_cols_with_default(g, g, CV_8UC1, Scalar::all(0.0))
        .cv_context(|| "coverage cells".into())?;
    for (r, row) in coverage.counts.iter().enumerate() {
        for (c, &n) in row.iter().enumerate() {
            let v = if n == 0 {
                0u8
            } else {
                (40.0 + 215.0 * f64::from(n) / f64::from(max)).round() as u8
            };
            stereo_cv::mat::pixel::set(&mut cells, c as i32, r as i32, v)?;
        }
    }
    let mut coloured = Mat::default();
    imgproc::apply_color_map(&cells, &mut coloured, imgproc::COLORMAP_TURBO)
        .cv_context(|| "colour map".into())?;
    let mut dimmed = Mat::default();
    base.convert_to(&mut dimmed, -1, 0.5, 0.0)
        .cv_context(|| "dimming".into())?;
    let mut out = dimmed.try_clone().cv_context(|| "copy".into())?;
    for r in 0..g {
        for c in 0..g {
            let (x0, y0) = (c * w / g, r * h / g);
            let (x1, y1) = ((c + 1) * w / g, (r + 1) * h / g);
            let rect = Rect::new(x0, y0, x1 - x0, y1 - y0);
            let empty = coverage.counts[r as usize][c as usize] == 0;
            let colour = coloured
                .at_2d::<core::Vec3b>(r, c)
                .copied()
                .cv_context(|| "cell colour".into())?;
            if !empty {
                let cell = Mat::roi(&dimmed, rect).cv_context(|| "cell".into())?;
                let tint = Mat::new_rows_cols_with_default(
                    rect.height,
                    rect.width,
                    dimmed.typ(),
                    Scalar::new(
                        f64::from(colour[0]),
                        f64::from(colour[1]),
                        f64::from(colour[2]),
                        0.0,
                    ),
                )
                .cv_context(|| "tint".into())?;
                let mut blended = Mat::default();
                core::add_weighted(&cell, 0.4, &tint, 0.6, 0.0, &mut blended, -1)
                    .cv_context(|| "blending".into())?;
                let mut target = Mat::roi_mut(&mut out, rect).cv_context(|| "cell".into())?;
                blended.copy_to(&mut target).cv_context(|| "cell copy".into())?;
            }
            imgproc::rectangle(
                &mut out,
                rect,
                Scalar::new(90.0, 90.0, 90.0, 0.0),
                1,
                imgproc::LINE_8,
                0,
            )
            .cv_context(|| "grid".into())?;
        }
    }
    for set in corner_sets {
        for p in set.iter() {
            imgproc::circle(
                &mut out,
                Point::new(p.x.round() as i32, p.y.round() as i32),
                1,
                Scalar::new(255.0, 255.0, 255.0, 0.0),
                -1,
                imgproc::LINE_8,
                0,
            )
            .cv_context(|| "corner dot".into())?;
        }
    }
    let text = format!(
        "{title}: {:.0} % of cells covered{}",
        100.0 * coverage.fraction,
        if coverage.uncovered_regions.is_empty() {
            String::new()
        } else {
            format!(" (empty: {})", coverage.uncovered_regions.join(", "))
        }
    );
    label(&mut out, &text, Point::new(8, 22))?;
    Ok(out)
}
