//! Reading images with clear errors, PFM files, and output files that are never left
//! half-written (write to a temporary file in the same folder, then rename).

use std::io::Write;
use std::path::{Path, PathBuf};

use opencv::core::{Mat, Vector, CV_32F};
use opencv::imgcodecs;
use opencv::prelude::*;

use crate::error::{CvContext, CvError};

/// Read an image with OpenCV (`imgcodecs::IMREAD_*` flags), refusing a missing, unreadable
/// or empty file with a message that names it.
pub fn read_image(path: &Path, flags: i32) -> Result<Mat, CvError> {
    if !path.is_file() {
        return Err(CvError::file(path, "no such file"));
    }
    let name = path
        .to_str()
        .ok_or_else(|| CvError::file(path, "path is not valid UTF-8"))?;
    let mat = imgcodecs::imread(name, flags).cv_context(|| format!("reading {}", path.display()))?;
    if mat.empty() {
        return Err(CvError::file(
            path,
            "not a readable image (OpenCV could not decode it)",
        ));
    }
    Ok(mat)
}

/// Write `bytes` to `path` atomically: a temporary file in the same folder, flushed, then
/// renamed over `path`. On error the previous `path` (if any) is untouched.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CvError> {
    with_atomic_file(path, |file| {
        file.write_all(bytes).map_err(|source| CvError::Io {
            path: path.to_path_buf(),
            source,
        })
    })
}

/// Create `path` through a temporary file handed to `fill`; renamed into place only when
/// `fill` succeeds (`calib_io::atomic`, the one implementation).
pub fn with_atomic_file<F>(path: &Path, fill: F) -> Result<(), CvError>
where
    F: FnOnce(&mut std::fs::File) -> Result<(), CvError>,
{
    calib_io::atomic::with_atomic_file(path, fill, |path, source| CvError::Io { path, source })
}

/// Encode an image by the extension of `path` and write it atomically.
pub fn write_image(path: &Path, image: &Mat) -> Result<(), CvError> {
    write_image_with(path, image, &[])
}

/// As [`write_image`], with OpenCV's encoder parameters (`imgcodecs::IMWRITE_*` pairs,
/// e.g. `[IMWRITE_PNG_COMPRESSION, 9]`).
pub fn write_image_with(path: &Path, image: &Mat, params: &[i32]) -> Result<(), CvError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .ok_or_else(|| CvError::file(path, "output image needs an extension such as .png"))?;
    let mut buf = Vector::<u8>::new();
    let ok = imgcodecs::imencode(&format!(".{ext}"), image, &mut buf, &Vector::from_slice(params))
        .cv_context(|| format!("encoding {}", path.display()))?;
    if !ok {
        return Err(CvError::file(path, "OpenCV could not encode the image"));
    }
    write_atomic(path, buf.as_slice())
}

/// Path with a temporary suffix in the same folder, for tools (like OpenCV's VideoWriter)
/// that must write to a file name themselves; rename it with [`finish_temp_path`].
pub fn temp_path_for(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    parent_dir(path).join(format!(".partial-{}-{name}{ext}", std::process::id()))
}

/// Move a finished temporary file onto its final name.
pub fn finish_temp_path(tmp: &Path, path: &Path) -> Result<(), CvError> {
    std::fs::rename(tmp, path).map_err(|source| CvError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn parent_dir(path: &Path) -> PathBuf {
    calib_io::atomic::parent_dir(path)
}

/// A single-channel float image as stored in a PFM file: row-major, top row first
/// (the file stores the bottom row first; this type hides that).
#[derive(Debug, Clone, PartialEq)]
pub struct FloatImage {
    pub width: usize,
    pub height: usize,
    /// `data[v * width + u]`.
    pub data: Vec<f32>,
}

impl FloatImage {
    pub fn new(width: usize, height: usize, fill: f32) -> Self {
        Self {
            width,
            height,
            data: vec![fill; width * height],
        }
    }

    pub fn get(&self, u: usize, v: usize) -> f32 {
        self.data[v * self.width + u]
    }

    pub fn set(&mut self, u: usize, v: usize, value: f32) {
        self.data[v * self.width + u] = value;
    }

    /// As a `CV_32F` `Mat` (copied).
    pub fn to_mat(&self) -> Result<Mat, CvError> {
        let m = Mat::from_slice(&self.data).cv_context(|| "building float image".into())?;
        m.reshape(1, self.height as i32)
            .and_then(|r| r.try_clone())
            .cv_context(|| "reshaping float image".into())
    }

    /// From a single-channel `Mat` of any depth (converted to f32).
    pub fn from_mat(mat: &Mat) -> Result<Self, CvError> {
        if mat.channels() != 1 {
            return Err(CvError::Invalid(format!(
                "expected one channel, got {}",
                mat.channels()
            )));
        }
        let mut f = Mat::default();
        mat.convert_to(&mut f, CV_32F, 1.0, 0.0)
            .cv_context(|| "converting to f32".into())?;
        let f = if f.is_continuous() {
            f
        } else {
            f.try_clone().cv_context(|| "cloning".into())?
        };
        let data = f
            .data_typed::<f32>()
            .cv_context(|| "reading float data".into())?
            .to_vec();
        Ok(Self {
            width: mat.cols() as usize,
            height: mat.rows() as usize,
            data,
        })
    }
}

/// Read a single-channel PFM (`Pf`) file; both byte orders.
pub fn read_pfm(path: &Path) -> Result<FloatImage, CvError> {
    let bytes = std::fs::read(path).map_err(|source| CvError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_pfm(&bytes).map_err(|m| CvError::file(path, m))
}

fn parse_pfm(bytes: &[u8]) -> Result<FloatImage, String> {
    // Header: three whitespace-separated tokens after the magic, then one whitespace byte.
    let mut pos = 0;
    let mut tokens = Vec::new();
    while tokens.len() < 4 {
        while pos < bytes.len() && bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        let start = pos;
        while pos < bytes.len() && !bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        if start == pos {
            return Err("truncated PFM header".into());
        }
        tokens.push(String::from_utf8_lossy(&bytes[start..pos]).into_owned());
    }
    pos += 1; // the single whitespace byte after the scale
    match tokens[0].as_str() {
        "Pf" => {}
        "PF" => return Err("colour PFM (PF) found; a single-channel disparity PFM (Pf) was expected".into()),
        other => return Err(format!("not a PFM file (magic '{other}', expected 'Pf')")),
    }
    let width: usize = tokens[1]
        .parse()
        .map_err(|_| format!("bad PFM width '{}'", tokens[1]))?;
    let height: usize = tokens[2]
        .parse()
        .map_err(|_| format!("bad PFM height '{}'", tokens[2]))?;
    let scale: f64 = tokens[3]
        .parse()
        .map_err(|_| format!("bad PFM scale '{}'", tokens[3]))?;
    let little = scale < 0.0;
    let need = width * height * 4;
    let body = bytes.get(pos..).unwrap_or_default();
    if body.len() < need {
        return Err(format!(
            "PFM data truncated: {width}x{height} needs {need} bytes, found {}",
            body.len()
        ));
    }
    let mut img = FloatImage::new(width, height, 0.0);
    for row in 0..height {
        let v = height - 1 - row; // stored bottom row first
        for u in 0..width {
            let i = (row * width + u) * 4;
            let b = [body[i], body[i + 1], body[i + 2], body[i + 3]];
            img.set(
                u,
                v,
                if little {
                    f32::from_le_bytes(b)
                } else {
                    f32::from_be_bytes(b)
                },
            );
        }
    }
    Ok(img)
}

/// Write a single-channel little-endian PFM atomically (infinity is kept as is).
pub fn write_pfm(path: &Path, image: &FloatImage) -> Result<(), CvError> {
    let mut out = format!("Pf\n{} {}\n-1\n", image.width, image.height).into_bytes();
    out.reserve(image.data.len() * 4);
    for v in (0..image.height).rev() {
        for u in 0..image.width {
            out.extend_from_slice(&image.get(u, v).to_le_bytes());
        }
    }
    write_atomic(path, &out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pfm_round_trip_keeps_orientation_and_infinity() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("d.pfm");
        let mut img = FloatImage::new(3, 2, 1.5);
        img.set(0, 0, 7.0);
        img.set(2, 1, f32::INFINITY);
        write_pfm(&path, &img).unwrap();
        assert_eq!(read_pfm(&path).unwrap(), img);
    }

    #[test]
    fn truncated_pfm_is_refused_with_its_name() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.pfm");
        std::fs::write(&path, b"Pf\n4 4\n-1\n\0\0").unwrap();
        let e = read_pfm(&path).unwrap_err().to_string();
        assert!(e.contains("bad.pfm") && e.contains("truncated"), "{e}");
    }

    #[test]
    fn missing_image_names_the_file() {
        let e = read_image(Path::new("/nonexistent/left01.png"), imgcodecs::IMREAD_COLOR).unwrap_err();
        assert!(e.to_string().contains("left01.png"));
    }
}
