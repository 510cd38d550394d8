//! Middlebury 2014 `calib.txt` import.
//!
//! `key=value` lines: `cam0=[f 0 cx0; 0 f cy; 0 0 1]`, `cam1=[f 0 cx1; 0 f cy; 0 0 1]`,
//! `doffs=` (px, `cx1 - cx0`), `baseline=` (mm), `width=`, `height=`, `ndisp=`; the optional
//! `isint`, `vmin`, `vmax`, `dyavg`, `dymax` are accepted and ignored.
//!
//! The pair is rectified: zero distortion, `R = I`, `T = [-baseline, 0, 0]` mm,
//! `R1 = R2 = I`, `P1 = [cam0 | 0]`, `P2 = [cam1 | -f baseline 0 0]` (so `P2`'s `cx` is cam1's)
//! and OpenCV's `Q`, which then carries `doffs`: `Z = baseline * f / (d + doffs)`.

use std::path::Path;

use camera_model::{Calibration, ImageSize, Intrinsics};
use nalgebra::{Matrix3, Vector3};

use super::error::read_text;
use super::rectified::rectified_pair;
use super::FormatError;

const KEYS: [&str; 12] = [
    "cam0", "cam1", "doffs", "baseline", "width", "height", "ndisp", "isint", "vmin", "vmax", "dyavg",
    "dymax",
];
/// Tolerance between `doffs` and `cam1.cx - cam0.cx` (the file prints 3 decimals).
const DOFFS_TOLERANCE_PX: f64 = 0.01;

struct Entry {
    line: usize,
    value: String,
}

fn matrix(path: &Path, key: &str, e: &Entry) -> Result<Matrix3<f64>, FormatError> {
    let err = |what: String| FormatError::invalid(path, format!("line {}: '{key}': {what}", e.line));
    let inner = e
        .value
        .trim()
        .strip_prefix('[')
        .and_then(|s| s.strip_suffix(']'))
        .ok_or_else(|| err("expected a matrix [f 0 cx; 0 f cy; 0 0 1]".into()))?;
    let rows: Vec<&str> = inner.split(';').collect();
    if rows.len() != 3 {
        return Err(err(format!(
            "expected 3 rows separated by ';', found {}",
            rows.len()
        )));
    }
    let mut m = Matrix3::zeros();
    for (r, row) in rows.iter().enumerate() {
        let values: Vec<&str> = row.split_whitespace().collect();
        if values.len() != 3 {
            return Err(err(format!(
                "row {}: expected 3 numbers, found {}",
                r + 1,
                values.len()
            )));
        }
        for (c, v) in values.iter().enumerate() {
            m[(r, c)] = v
                .parse()
                .map_err(|_| err(format!("row {}: '{v}' is not a number", r + 1)))?;
        }
    }
    Ok(m)
}

fn number(path: &Path, key: &str, e: &Entry) -> Result<f64, FormatError> {
    e.value.trim().parse().map_err(|_| {
        FormatError::invalid(
            path,
            format!(
                "line {}: '{key}': expected a number, found '{}'",
                e.line,
                e.value.trim()
            ),
        )
    })
}

fn integer(path: &Path, key: &str, e: &Entry) -> Result<u32, FormatError> {
    e.value.trim().parse().map_err(|_| {
        FormatError::invalid(
            path,
            format!(
                "line {}: '{key}': expected a positive integer, found '{}'",
                e.line,
                e.value.trim()
            ),
        )
    })
}

/// Parse the text of a Middlebury 2014 `calib.txt`.
pub fn parse(path: &Path, text: &str) -> Result<Calibration, FormatError> {
    let mut entries: std::collections::HashMap<&'static str, Entry> = Default::default();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let l = raw.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        let (key, value) = l.split_once('=').ok_or_else(|| {
            FormatError::invalid(path, format!("line {line}: expected 'key=value', found '{l}'"))
        })?;
        let key = key.trim();
        let known = KEYS.iter().find(|k| **k == key).ok_or_else(|| {
            FormatError::invalid(
                path,
                format!(
                    "line {line}: unknown key '{key}' (expected one of {})",
                    KEYS.join(", ")
                ),
            )
        })?;
        if let Some(prev) = entries.insert(
            known,
            Entry {
                line,
                value: value.to_owned(),
            },
        ) {
            return Err(FormatError::invalid(
                path,
                format!("line {line}: '{key}' again (first on line {})", prev.line),
            ));
        }
    }
    let get = |key: &str, what: &str| {
        entries
            .get(key)
            .ok_or_else(|| FormatError::invalid(path, format!("missing key '{key}' ({what})")))
    };
    let cam0 = get("cam0", "left camera matrix [f 0 cx; 0 f cy; 0 0 1]")?;
    let cam1 = get("cam1", "right camera matrix [f 0 cx; 0 f cy; 0 0 1]")?;
    let (m0, m1) = (matrix(path, "cam0", cam0)?, matrix(path, "cam1", cam1)?);
    let k0 = Intrinsics::from_matrix(&m0)
        .map_err(|e| FormatError::invalid(path, format!("line {}: 'cam0': {e}", cam0.line)))?;
    let k1 = Intrinsics::from_matrix(&m1)
        .map_err(|e| FormatError::invalid(path, format!("line {}: 'cam1': {e}", cam1.line)))?;
    let baseline_e = get("baseline", "camera baseline in mm")?;
    let baseline_mm = number(path, "baseline", baseline_e)?;
    if !(baseline_mm > 0.0 && baseline_mm.is_finite()) {
        return Err(FormatError::invalid(
            path,
            format!(
                "line {}: 'baseline': expected a positive length in mm",
                baseline_e.line
            ),
        ));
    }
    let doffs_e = get("doffs", "x-difference of the principal points, px")?;
    let doffs = number(path, "doffs", doffs_e)?;
    if (doffs - (k1.cx - k0.cx)).abs() > DOFFS_TOLERANCE_PX {
        return Err(FormatError::invalid(
            path,
            format!(
                "line {}: 'doffs' is {doffs} but cam1's cx - cam0's cx is {}: expected them equal",
                doffs_e.line,
                k1.cx - k0.cx
            ),
        ));
    }
    let width_e = get("width", "image width, px")?;
    let height_e = get("height", "image height, px")?;
    let size = ImageSize::new(
        integer(path, "width", width_e)?,
        integer(path, "height", height_e)?,
    )
    .map_err(|e| FormatError::invalid(path, format!("line {}: {e}", width_e.line)))?;
    if let Some(e) = entries.get("ndisp") {
        integer(path, "ndisp", e)?;
    }
    Ok(rectified_pair(
        (size, k0),
        (size, k1),
        Vector3::new(-baseline_mm, 0.0, 0.0),
    ))
}

/// Read a Middlebury 2014 `calib.txt`.
pub fn read(path: &Path) -> Result<Calibration, FormatError> {
    parse(path, &read_text(path)?)
}

/// True when the text has Middlebury's `cam0=` line (for format detection).
pub(crate) fn looks_like(text: &str) -> bool {
    text.lines().any(|l| {
        let l = l.trim_start();
        l.starts_with("cam0=") || l.starts_with("cam0 =")
    })
}
