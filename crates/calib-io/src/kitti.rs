//! KITTI `calib.txt` (stereo 2012/2015, odometry): import, and export of a rectified pair
//! (`P0:` and `P1:` lines, as the odometry benchmark writes them).
//!
//! Lines `P0:` .. `P3:` (or the raw data's `P_rect_00:` .. `P_rect_03:`) hold row-major 3x4
//! projection matrices of the rectified cameras, lengths in metres; other labelled lines
//! (`R0_rect:`, `Tr_velo_to_cam:`, `Tr:`, `calib_time:` ...) are ignored. Files without labels
//! (as in the odometry clips) hold 12 numbers per line: the first line is `P0`, the next `P1`,
//! and so on. `P0`/`P1` are the grey pair, `P2`/`P3` the colour pair.
//!
//! The pair is already rectified: intrinsics come from the `P` matrices, distortion is zero,
//! `R = I` and `T = [-B, 0, 0]` mm with `B = (P_left[0,3] / P_left[0,0] - P_right[0,3] /
//! P_right[0,0])` m (for the grey pair `B = -P1[0,3] / P1[0,0]`). The colour cameras' small
//! `P[1,3]`, `P[2,3]` entries (offsets of a few millimetres from the grey reference camera)
//! are ignored, as the KITTI development kit does for disparity. The rectification has
//! `R1 = R2 = I`, `P1 = [K_left | 0]`, `P2 = [K_right | -f B 0 0]` (mm) and OpenCV's `Q`.
//!
//! The file holds no image size: it is taken from the caller, else from the first PNG in the
//! image folder of the pair next to the file (`image_0`/`image_l` for grey,
//! `image_2`/`colored_0` for colour).

use std::path::{Path, PathBuf};

use camera_model::{Calibration, ImageSize, Intrinsics};
use nalgebra::{Matrix3x4, Vector3};

use super::error::read_text;
use super::rectified::{rectified_pair, required_rectification};
use super::{write_atomic, FormatError};

/// Which camera pair of a KITTI file to import.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum KittiPair {
    /// Cameras 0 and 1 (`P0`, `P1`), the grey pair.
    #[default]
    Grey,
    /// Cameras 2 and 3 (`P2`, `P3`), the colour pair.
    Colour,
}

impl std::str::FromStr for KittiPair {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "grey" | "gray" => Ok(KittiPair::Grey),
            "colour" | "color" => Ok(KittiPair::Colour),
            other => Err(format!("unknown KITTI pair '{other}': expected grey or colour")),
        }
    }
}

impl KittiPair {
    fn indices(self) -> (usize, usize) {
        match self {
            KittiPair::Grey => (0, 1),
            KittiPair::Colour => (2, 3),
        }
    }

    fn image_dirs(self) -> &'static [&'static str] {
        match self {
            KittiPair::Grey => &["image_0", "image_l", "image_00/data"],
            KittiPair::Colour => &["image_2", "colored_0", "image_02/data"],
        }
    }
}

/// A projection matrix and the line it came from.
#[derive(Clone, Copy)]
struct Projection {
    line: usize,
    p: Matrix3x4<f64>,
}

/// A number as KITTI's files write it: 12 decimals and a signed two-digit exponent
/// (`7.188560000000e+02`).
pub fn kitti_number(v: f64) -> String {
    let s = format!("{v:.12e}");
    match s.split_once('e') {
        Some((mantissa, exp)) => {
            let e: i32 = exp.parse().unwrap_or(0);
            format!("{mantissa}e{}{:02}", if e < 0 { '-' } else { '+' }, e.abs())
        }
        None => s,
    }
}

/// A KITTI pose line (`poses.txt`): the row-major 3x4 `[R | t]`, `t` in metres, in KITTI's
/// number format.
pub fn pose_line(r: &nalgebra::Matrix3<f64>, t_m: &Vector3<f64>) -> String {
    let mut out = String::new();
    for row in 0..3 {
        for col in 0..4 {
            let v = if col < 3 { r[(row, col)] } else { t_m[row] };
            if !out.is_empty() {
                out.push(' ');
            }
            out.push_str(&kitti_number(v));
        }
    }
    out
}

/// The `calib.txt` text of a rectified calibration: `P0:` (left) and `P1:` (right), the
/// rectified projection matrices with their translation column in metres. Only the
/// rectified pair is stored: a raw rig's distortion and rotation are not.
pub fn to_string(calib: &Calibration) -> Result<String, FormatError> {
    let rect = required_rectification(calib, "KITTI")?;
    let mut out = String::new();
    for (name, p) in [("P0", rect.p_left), ("P1", rect.p_right)] {
        out.push_str(name);
        out.push(':');
        for row in 0..3 {
            for col in 0..4 {
                // KITTI gives the projection's translation column in metres.
                let v = if col == 3 {
                    p[(row, col)] / 1000.0
                } else {
                    p[(row, col)]
                };
                out.push(' ');
                out.push_str(&kitti_number(v));
            }
        }
        out.push('\n');
    }
    Ok(out)
}

/// Write [`to_string`] to `path` (atomic).
pub fn write(path: &Path, calib: &Calibration) -> Result<(), FormatError> {
    let text = to_string(calib)?;
    write_atomic(path, text.as_bytes()).map_err(|e| FormatError::write(path, e))
}

fn camera_index(label: &str) -> Option<usize> {
    match label {
        "P0" | "P_rect_00" => Some(0),
        "P1" | "P_rect_01" => Some(1),
        "P2" | "P_rect_02" => Some(2),
        "P3" | "P_rect_03" => Some(3),
        _ => None,
    }
}

fn parse_numbers(path: &Path, line: usize, label: &str, text: &str) -> Result<Matrix3x4<f64>, FormatError> {
    let after = if label.is_empty() {
        "on an unlabelled line".to_owned()
    } else {
        format!("after '{label}:'")
    };
    let mut values = Vec::with_capacity(12);
    for token in text.split_whitespace() {
        let x: f64 = token.parse().map_err(|_| {
            FormatError::invalid(path, format!("line {line}: '{token}' {after} is not a number"))
        })?;
        values.push(x);
    }
    if values.len() != 12 {
        return Err(FormatError::invalid(
            path,
            format!("line {line}: expected 12 numbers {after}, found {}", values.len()),
        ));
    }
    Ok(Matrix3x4::from_row_slice(&values))
}

/// The projection matrices `P0..P3` found in the text (by label, or by position).
fn projections(path: &Path, text: &str) -> Result<[Option<Projection>; 4], FormatError> {
    let mut found: [Option<Projection>; 4] = [None; 4];
    let (mut labelled, mut unlabelled) = (0usize, 0usize);
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let l = raw.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        if let Some((label, rest)) = l.split_once(':') {
            let label = label.trim();
            let Some(idx) = camera_index(label) else { continue };
            if let Some(prev) = found[idx] {
                return Err(FormatError::invalid(
                    path,
                    format!("line {line}: '{label}:' again (first on line {})", prev.line),
                ));
            }
            found[idx] = Some(Projection {
                line,
                p: parse_numbers(path, line, label, rest)?,
            });
            labelled += 1;
        } else {
            let first = l.split_whitespace().next().unwrap_or_default();
            if first.parse::<f64>().is_err() {
                return Err(FormatError::invalid(
                    path,
                    format!(
                        "line {line}: expected 'P0: <12 numbers>' or a line of 12 numbers, found '{first}'"
                    ),
                ));
            }
            if unlabelled >= 4 {
                return Err(FormatError::invalid(
                    path,
                    format!("line {line}: more than 4 unlabelled lines of numbers (expected P0..P3)"),
                ));
            }
            found[unlabelled] = Some(Projection {
                line,
                p: parse_numbers(path, line, "", l)?,
            });
            unlabelled += 1;
        }
        if labelled > 0 && unlabelled > 0 {
            return Err(FormatError::invalid(
                path,
                format!("line {line}: mixes labelled lines ('P0:') with unlabelled lines of numbers"),
            ));
        }
    }
    Ok(found)
}

fn intrinsics_of(path: &Path, name: &str, pr: &Projection) -> Result<Intrinsics, FormatError> {
    let p = &pr.p;
    let rectified =
        p[(0, 1)] == 0.0 && p[(1, 0)] == 0.0 && p[(2, 0)] == 0.0 && p[(2, 1)] == 0.0 && p[(2, 2)] == 1.0;
    if !rectified {
        return Err(FormatError::invalid(
            path,
            format!(
                "line {}: {name} is not a rectified projection matrix [fx 0 cx tx; 0 fy cy ty; 0 0 1 tz]",
                pr.line
            ),
        ));
    }
    Intrinsics::new(p[(0, 0)], p[(1, 1)], p[(0, 2)], p[(1, 2)])
        .map_err(|e| FormatError::invalid(path, format!("line {}: {name}: {e}", pr.line)))
}

/// The pair's intrinsics and the right camera's x offset from the left one, mm.
struct Pair {
    left: Intrinsics,
    right: Intrinsics,
    t_x_mm: f64,
}

fn parse_pair(path: &Path, text: &str, pair: KittiPair) -> Result<Pair, FormatError> {
    let found = projections(path, text)?;
    let (il, ir) = pair.indices();
    let get = |i: usize| -> Result<Projection, FormatError> {
        found[i].ok_or_else(|| {
            let what = if i == il { "left" } else { "right" };
            let colour = if pair == KittiPair::Colour {
                " colour"
            } else {
                " grey"
            };
            FormatError::invalid(
                path,
                format!(
                    "no 'P{i}:' line (the{colour} {what} camera's projection matrix, or unlabelled line {})",
                    i + 1
                ),
            )
        })
    };
    let (pl, pr) = (get(il)?, get(ir)?);
    let left = intrinsics_of(path, &format!("P{il}"), &pl)?;
    let right = intrinsics_of(path, &format!("P{ir}"), &pr)?;
    // Offset of each camera along x in the rectified reference frame, metres.
    let x_m = |p: &Matrix3x4<f64>, k: &Intrinsics| (p[(0, 3)] - k.cx * p[(2, 3)]) / k.fx;
    let t_x_mm = (x_m(&pr.p, &right) - x_m(&pl.p, &left)) * 1000.0;
    if t_x_mm >= 0.0 || !t_x_mm.is_finite() {
        return Err(FormatError::invalid(
            path,
            format!(
                "line {}: P{ir}[0,3] gives the right camera at x = {:.4} m from the left one: expected a negative P{ir}[0,3] = -f * baseline_m",
                pr.line,
                -t_x_mm / 1000.0
            ),
        ));
    }
    Ok(Pair { left, right, t_x_mm })
}

/// Parse the text of a KITTI calibration for `pair`, with the images' size.
pub fn parse(path: &Path, text: &str, pair: KittiPair, size: ImageSize) -> Result<Calibration, FormatError> {
    let p = parse_pair(path, text, pair)?;
    Ok(rectified_pair(
        (size, p.left),
        (size, p.right),
        Vector3::new(p.t_x_mm, 0.0, 0.0),
    ))
}

/// Read a KITTI `calib.txt`. The image size is `image_size` when given, else that of the
/// first PNG of the pair's image folder next to the file.
pub fn read(path: &Path, pair: KittiPair, image_size: Option<ImageSize>) -> Result<Calibration, FormatError> {
    let text = read_text(path)?;
    // Check the text before looking for images, so a malformed file gets its own message.
    let p = parse_pair(path, &text, pair)?;
    let size = match image_size {
        Some(s) => s,
        None => size_from_images(path, pair)?,
    };
    Ok(rectified_pair(
        (size, p.left),
        (size, p.right),
        Vector3::new(p.t_x_mm, 0.0, 0.0),
    ))
}

fn size_from_images(calib: &Path, pair: KittiPair) -> Result<ImageSize, FormatError> {
    let dir = calib
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."));
    for sub in pair.image_dirs() {
        let folder = dir.join(sub);
        let Ok(entries) = std::fs::read_dir(&folder) else {
            continue;
        };
        let mut pngs: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")))
            .collect();
        pngs.sort();
        if let Some(first) = pngs.first() {
            return png_size(first);
        }
    }
    Err(FormatError::MissingImageSize {
        path: calib.to_path_buf(),
        looked_for: format!(
            "KITTI files have none, and no PNG was found in {} next to it",
            pair.image_dirs().join(", ")
        ),
    })
}

/// Width and height from a PNG's header (the `image` crate reads the header only).
fn png_size(path: &Path) -> Result<ImageSize, FormatError> {
    let reader = image::ImageReader::open(path)
        .and_then(|r| r.with_guessed_format())
        .map_err(|e| FormatError::read(path, e))?;
    let not_png = || FormatError::invalid(path, "not a PNG file (needed for the image size)");
    if reader.format() != Some(image::ImageFormat::Png) {
        return Err(not_png());
    }
    let (w, h) = reader.into_dimensions().map_err(|_| not_png())?;
    ImageSize::new(w, h).map_err(|e| FormatError::invalid(path, e.to_string()))
}

/// True when the text looks like a KITTI calibration (for format detection): a `P0:`-style
/// line, or a first line of 12 numbers.
pub(crate) fn looks_like(text: &str) -> bool {
    let mut lines = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'));
    let twelve = |s: &str| {
        s.split_whitespace().count() == 12 && s.split_whitespace().all(|t| t.parse::<f64>().is_ok())
    };
    let Some(first) = lines.next() else { return false };
    if twelve(first) {
        return true;
    }
    text.lines()
        .filter_map(|l| l.split_once(':'))
        .any(|(label, rest)| {
            camera_index(label.trim()).is_some()
                && rest
                    .split_whitespace()
                    .next()
                    .is_some_and(|t| t.parse::<f64>().is_ok())
        })
}

#[cfg(test)]
mod tests {
    use super::kitti_number;

    #[test]
    fn kitti_numbers_have_a_signed_two_digit_exponent() {
        assert_eq!(kitti_number(718.856), "7.188560000000e+02");
        assert_eq!(kitti_number(-0.0015), "-1.500000000000e-03");
        assert_eq!(kitti_number(0.0), "0.000000000000e+00");
        assert_eq!(kitti_number(1.0).parse::<f64>().ok(), Some(1.0));
    }
}
