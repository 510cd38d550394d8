//! The files written for one pair: `disparity.pfm` (px, `inf` invalid), `disparity.png`
//! (uint16, `d * 256`, 0 invalid), `disparity_color.png` (Turbo over a fixed range, with a
//! legend), `depth.pfm` (mm), `depth.png` (uint16 mm, 0 invalid: the Open3D / RGB-D
//! convention), `cloud.ply` (binary, coloured, valid points only, or organised) and
//! `summary.json`; a batch also gets `summary.json` and `summary.csv` with one row per pair. Every file is written to a temporary name and renamed into place.

use std::path::Path;

use opencv::core::{Mat, Scalar, Vec3b, CV_16UC1};
use opencv::prelude::*;
use serde::Serialize;
use stereo_cv::color::colorize_disparity;
use stereo_cv::io::{write_atomic, write_image, write_pfm, FloatImage};

use crate::error::{CvResultExt, DepthError};
use crate::geometry::DepthGeometry;

/// KITTI's fixed-point scale of `disparity.png`.
pub const PNG_SCALE: f32 = 256.0;

/// `disparity.pfm`: float32 px, `+inf` where invalid (Middlebury).
pub fn write_disparity_pfm(path: &Path, disparity: &FloatImage) -> Result<(), DepthError> {
    let mut d = disparity.clone();
    for x in &mut d.data {
        if !x.is_finite() {
            *x = f32::INFINITY;
        }
    }
    Ok(write_pfm(path, &d)?)
}

/// The KITTI uint16 encoding: `round(d * 256)`, 0 = invalid. Disparities that do not fit
/// (negative, or above 255.99 px) are written as 0; a valid disparity below 1/512 px is
/// written as 1 so that it stays valid.
pub fn disparity_to_u16(d: f32) -> u16 {
    if !d.is_finite() || d < 0.0 {
        return 0;
    }
    let v = (d * PNG_SCALE).round();
    if v > 65535.0 {
        0
    } else {
        (v as u16).max(1)
    }
}

/// `disparity.png`: uint16, `d * 256`, 0 invalid (KITTI).
pub fn write_disparity_png(path: &Path, disparity: &FloatImage) -> Result<(), DepthError> {
    let (w, h) = (disparity.width as i32, disparity.height as i32);
    let mut m =
        Mat::new_rows_cols_with_default(h, w, CV_16UC1, Scalar::all(0.0)).ctx("allocating disparity PNG")?;
    {
        let data = m.data_typed_mut::<u16>().ctx("disparity PNG data")?;
        for (o, &d) in data.iter_mut().zip(&disparity.data) {
            *o = disparity_to_u16(d);
        }
    }
    Ok(write_image(path, &m)?)
}

/// `disparity_color.png`: `min_px..max_px` on Turbo, invalid black, legend underneath.
pub fn write_disparity_color(
    path: &Path,
    disparity: &FloatImage,
    min_px: f32,
    max_px: f32,
) -> Result<(), DepthError> {
    let c = colorize_disparity(disparity, min_px, max_px, true)?;
    Ok(write_image(path, &c)?)
}

/// `depth.pfm`: depth in mm, `+inf` where unknown.
pub fn write_depth_pfm(path: &Path, depth_mm: &FloatImage) -> Result<(), DepthError> {
    Ok(write_pfm(path, depth_mm)?)
}

/// `depth.png`: uint16 depth in mm (rounded), 0 where unknown or beyond 65535 mm (Open3D's
/// and the RGB-D data sets' convention, depth scale 1000 for metres).
pub fn write_depth_png(path: &Path, depth_mm: &FloatImage) -> Result<(), DepthError> {
    let (w, h) = (depth_mm.width as i32, depth_mm.height as i32);
    let mut m =
        Mat::new_rows_cols_with_default(h, w, CV_16UC1, Scalar::all(0.0)).ctx("allocating depth PNG")?;
    {
        let data = m.data_typed_mut::<u16>().ctx("depth PNG data")?;
        for (o, &z) in data.iter_mut().zip(&depth_mm.data) {
            let v = z.round();
            *o = if z.is_finite() && (1.0..=65535.0).contains(&v) {
                v as u16
            } else {
                0
            };
        }
    }
    Ok(write_image(path, &m)?)
}

/// `cloud.ply`: binary little-endian PLY, `x y z` float (mm, rectified left frame) and
/// `red green blue` uchar from `color` (8-bit BGR or grey, same size as the disparity).
/// Only valid points are written, or with `organised` one vertex per pixel in row order
/// (`obj_info num_cols` / `num_rows` in the header, as PCL writes them), NaN where there is
/// no point. Returns the number of valid points.
pub fn write_ply(
    path: &Path,
    disparity: &FloatImage,
    geometry: &DepthGeometry,
    color: &Mat,
    organised: bool,
) -> Result<usize, DepthError> {
    if color.cols() as usize != disparity.width || color.rows() as usize != disparity.height {
        return Err(DepthError::input(
            path.display().to_string(),
            "colour image and disparity differ in size",
        ));
    }
    let valid = geometry.points(disparity);
    let count = valid.len();
    let (w, h) = (disparity.width, disparity.height);
    let points: Vec<([f32; 3], (usize, usize))> = if organised {
        let mut grid = vec![[f32::NAN; 3]; w * h];
        for (p, (u, v)) in &valid {
            grid[v * w + u] = *p;
        }
        grid.into_iter()
            .enumerate()
            .map(|(i, p)| (p, (i % w, i / w)))
            .collect()
    } else {
        valid
    };
    let organised_info = if organised {
        format!("obj_info is_dense 0\nobj_info num_cols {w}\nobj_info num_rows {h}\n")
    } else {
        String::new()
    };
    let mut body = Vec::with_capacity(points.len() * 15 + 256);
    body.extend_from_slice(
        format!(
            "ply\nformat binary_little_endian 1.0\ncomment stereo-depth: mm, rectified left camera frame (x right, y down, z forward)\n{organised_info}element vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
            points.len()
        )
        .as_bytes(),
    );
    let grey = color.channels() == 1;
    for (p, (u, v)) in &points {
        for c in p {
            body.extend_from_slice(&c.to_le_bytes());
        }
        let rgb = if grey {
            let g = *color.at_2d::<u8>(*v as i32, *u as i32).ctx("reading colour")?;
            [g, g, g]
        } else {
            let b: Vec3b = *color.at_2d::<Vec3b>(*v as i32, *u as i32).ctx("reading colour")?;
            [b[2], b[1], b[0]]
        };
        body.extend_from_slice(&rgb);
    }
    write_atomic(path, &body)?;
    Ok(count)
}

/// Version of the layout of the `summary.json` files: 2 nests `times_ms.match` (was dotted
/// keys) and adds `tool`, `version`, `schema`.
pub const SUMMARY_SCHEMA: u32 = 2;

/// `summary.json` of one pair.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Always `stereo-depth`.
    pub tool: &'static str,
    pub version: &'static str,
    /// [`SUMMARY_SCHEMA`].
    pub schema: u32,
    pub left: String,
    pub right: String,
    pub width: usize,
    pub height: usize,
    pub params: String,
    /// Share of pixels with a valid disparity, %.
    pub density_pct: f64,
    /// Smallest and largest valid disparity, px (`null` when none).
    pub disparity_min_px: Option<f32>,
    pub disparity_max_px: Option<f32>,
    /// Depth of the nearest and farthest valid pixel, mm (when depth is known).
    pub depth_min_mm: Option<f64>,
    pub depth_max_mm: Option<f64>,
    pub focal_px: Option<f64>,
    pub baseline_mm: Option<f64>,
    pub ply_points: Option<usize>,
    /// Pixels dropped by `--max-depth-mm`.
    pub beyond_max_depth_px: Option<usize>,
    /// When the frame was taken, ns: a bag message's header stamp, a video frame's
    /// `index / frame rate`, a EuRoC-style nanosecond file name; `null` otherwise.
    pub timestamp_ns: Option<u64>,
    /// Milliseconds per stage (`match` holds the matcher's own stages).
    pub times_ms: serde_json::Map<String, serde_json::Value>,
}

/// Smallest and largest finite value.
pub fn finite_range(d: &FloatImage) -> Option<(f32, f32)> {
    d.data
        .iter()
        .filter(|x| x.is_finite())
        .fold(None, |acc, &x| match acc {
            None => Some((x, x)),
            Some((a, b)) => Some((a.min(x), b.max(x))),
        })
}

/// Write `summary.json`.
pub fn write_summary(path: &Path, summary: &Summary) -> Result<(), DepthError> {
    let text = serde_json::to_string_pretty(summary)
        .map_err(|e| DepthError::input(path.display().to_string(), e.to_string()))?;
    Ok(write_atomic(path, format!("{text}\n").as_bytes())?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_encoding_follows_kitti() {
        assert_eq!(disparity_to_u16(f32::INFINITY), 0);
        assert_eq!(disparity_to_u16(f32::NAN), 0);
        assert_eq!(disparity_to_u16(1.5), 384);
        assert_eq!(disparity_to_u16(0.0), 1, "a valid zero stays valid");
        assert_eq!(disparity_to_u16(-2.0), 0);
    }
}
