//! Reading images with clear errors, PFM files, and output files that are never left
//! half-written (write to a temporary file in the same folder, then rename).

use std::io::Write;
use std::path::{Path, PathBuf};

use opencv::core::{Mat, Vector, CV_32F};
use opencv::imgcodecs;
use opencv::prelude::*;

use crate::error::{CvContext, CvError};

/// Read an image with OpenCV (`imgcodecs::IMREAD_*` flags), refusing a missing, unreadable
/// or empty file with a message that names it. A path that is not valid UTF-8 (which OpenCV
/// cannot open by name) is read by Rust and decoded from memory.
pub fn read_image(path: &Path, flags: i32) -> Result<Mat, CvError> {
    if !path.is_file() {
        return Err(CvError::file(path, "no such file"));
    }
    check_image_file(path, flags)?;
    let mat = match path.to_str() {
        Some(name) => imgcodecs::imread(name, flags),
        // OpenCV opens files by UTF-8 name only: decode the bytes instead.
        None => {
            let bytes = std::fs::read(path).map_err(|source| CvError::Io {
                path: path.to_path_buf(),
                source,
            })?;
            imgcodecs::imdecode(&opencv::core::Vector::<u8>::from_slice(&bytes), flags)
        }
    }
    .cv_context(|| format!("reading {}", path.display()))?;
    if mat.empty() {
        return Err(CvError::file(
            path,
            "not a readable image (OpenCV could not decode it)",
        ));
    }
    Ok(mat)
}

/// Damage OpenCV's decoders pass over with at most a line on stderr, refused before decoding:
/// a JPEG cut short (no end-of-image marker in its last bytes: libjpeg fills the missing rows
/// with grey) and a float map (PFM: a disparity or depth map) read as an 8-bit camera image
/// (OpenCV would scale it to 0..255 without a word).
fn check_image_file(path: &Path, flags: i32) -> Result<(), CvError> {
    use std::io::{Read, Seek, SeekFrom};
    let io = |source| CvError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let len = file.metadata().map_err(io)?.len();
    let mut head = [0u8; 3];
    let n = file.read(&mut head).map_err(io)?;
    let head = &head[..n];
    let wants_8bit = flags != imgcodecs::IMREAD_UNCHANGED && flags & imgcodecs::IMREAD_ANYDEPTH == 0;
    if wants_8bit
        && head.len() == 3
        && (head.starts_with(b"Pf") || head.starts_with(b"PF"))
        && head[2].is_ascii_whitespace()
    {
        return Err(CvError::file(
            path,
            "is a PFM float map (a disparity or depth map?), not a camera image",
        ));
    }
    if head == JPEG_START {
        let start = len.saturating_sub(JPEG_TAIL as u64);
        file.seek(SeekFrom::Start(start)).map_err(io)?;
        let mut tail = Vec::with_capacity(JPEG_TAIL);
        file.read_to_end(&mut tail).map_err(io)?;
        if jpeg_cut_short(head, &tail) {
            return Err(CvError::file(
                path,
                format!("truncated JPEG: no end-of-image marker in its last {JPEG_TAIL} bytes ({len} bytes in all); the file was cut short"),
            ));
        }
    }
    Ok(())
}

/// The first bytes of every JPEG file.
const JPEG_START: [u8; 3] = [0xFF, 0xD8, 0xFF];
/// How far from its end a JPEG's end-of-image marker is looked for.
pub(crate) const JPEG_TAIL: usize = 4096;

/// Whether JPEG bytes starting with `head` and ending with `tail` (their last [`JPEG_TAIL`]
/// bytes) were cut short. Entropy-coded JPEG data never holds FF D9 (a 0xFF byte is stuffed
/// as FF 00), so the end-of-image marker in the last bytes is found only in a whole file; a
/// few trailing bytes after it (padding, a vendor trailer) are allowed. Not a JPEG: `false`.
pub(crate) fn jpeg_cut_short(head: &[u8], tail: &[u8]) -> bool {
    head.starts_with(&JPEG_START) && !tail.windows(2).any(|w| w == [0xFF, 0xD9])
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
    if path.is_dir() {
        return Err(CvError::file(path, "is a folder; a PFM file was expected"));
    }
    if !path.exists() {
        return Err(CvError::file(path, "no such file"));
    }
    let bytes = std::fs::read(path).map_err(|source| CvError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_pfm(&bytes).map_err(|m| CvError::file(path, m))
}

/// The largest side a PFM may announce: more than any camera delivers, and small enough that
/// `width * height * 4` cannot overflow on any platform.
pub const PFM_MAX_SIDE_PX: usize = 1 << 16;

/// Parse the bytes of a single-channel PFM (`Pf`) file: magic, width, height and scale as
/// whitespace-separated ASCII tokens, one whitespace byte, then exactly `width * height`
/// 32-bit floats, bottom row first, little-endian when the scale is negative. Anything else
/// (a zero, NaN or infinite scale, a side of 0 or above [`PFM_MAX_SIDE_PX`], missing or
/// trailing bytes) is an error saying what was found; nothing is allocated before the data
/// is known to be there.
pub fn parse_pfm(bytes: &[u8]) -> Result<FloatImage, String> {
    // Header: three whitespace-separated tokens after the magic, then one whitespace byte.
    let mut pos = 0;
    let mut tokens: Vec<&[u8]> = Vec::with_capacity(4);
    while tokens.len() < 4 {
        while pos < bytes.len() && bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        let start = pos;
        // A header token is short; stop early on binary garbage.
        while pos < bytes.len() && !bytes[pos].is_ascii_whitespace() && pos - start < 64 {
            pos += 1;
        }
        if start == pos {
            return Err("truncated PFM header (expected 'Pf', width, height and scale)".into());
        }
        tokens.push(&bytes[start..pos]);
        if tokens.len() == 1 {
            match tokens[0] {
                b"Pf" => {}
                b"PF" => {
                    return Err(
                        "colour PFM (PF) found; a single-channel disparity PFM (Pf) was expected".into(),
                    )
                }
                other => {
                    return Err(format!(
                        "not a PFM file (magic '{}', expected 'Pf')",
                        String::from_utf8_lossy(other)
                    ))
                }
            }
        }
    }
    if pos >= bytes.len() || !bytes[pos].is_ascii_whitespace() {
        return Err("truncated PFM header (no whitespace byte after the scale)".into());
    }
    pos += 1; // the single whitespace byte after the scale
    let text = |t: &[u8]| String::from_utf8_lossy(t).into_owned();
    let side = |t: &[u8], name: &str| -> Result<usize, String> {
        let value: usize = std::str::from_utf8(t)
            .ok()
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| format!("bad PFM {name} '{}' (expected a whole number)", text(t)))?;
        if value == 0 || value > PFM_MAX_SIDE_PX {
            return Err(format!(
                "PFM {name} {value} is out of range (1..={PFM_MAX_SIDE_PX} px)"
            ));
        }
        Ok(value)
    };
    let width = side(tokens[1], "width")?;
    let height = side(tokens[2], "height")?;
    let scale: f64 = std::str::from_utf8(tokens[3])
        .ok()
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| format!("bad PFM scale '{}' (expected a number)", text(tokens[3])))?;
    if !scale.is_finite() || scale == 0.0 {
        return Err(format!(
            "PFM scale {scale} is not allowed (a finite, non-zero number whose sign gives the byte order)"
        ));
    }
    let little = scale < 0.0;
    let need = width
        .checked_mul(height)
        .and_then(|n| n.checked_mul(4))
        .ok_or_else(|| format!("PFM size {width}x{height} is too large"))?;
    let body = &bytes[pos..];
    if body.len() < need {
        return Err(format!(
            "PFM data truncated: {width}x{height} needs {need} bytes, found {}",
            body.len()
        ));
    }
    if body.len() > need {
        return Err(format!(
            "PFM has {} bytes after the {width}x{height} data (a damaged or concatenated file)",
            body.len() - need
        ));
    }
    let mut img = FloatImage::new(width, height, 0.0);
    for (row, chunk) in body.chunks_exact(width * 4).enumerate() {
        let v = height - 1 - row; // stored bottom row first
        for (u, b) in chunk.chunks_exact(4).enumerate() {
            let b = [b[0], b[1], b[2], b[3]];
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

    /// Issue 10, item 3: a header whose byte count wraps was a panic.
    #[test]
    fn huge_pfm_header_is_an_error_not_a_panic() {
        for header in [
            "Pf\n2147483648 2147483648\n-1\n",
            "Pf\n18446744073709551615 18446744073709551615\n-1\n",
            "Pf\n4611686018427387904 4\n-1\n",
        ] {
            let e = parse_pfm(header.as_bytes()).unwrap_err();
            assert!(
                e.contains("out of range") || e.contains("bad PFM"),
                "{header}: {e}"
            );
        }
    }

    /// Issue 10, item 10: scale 0 / NaN / inf and trailing or missing bytes were accepted.
    #[test]
    fn pfm_scale_and_size_must_be_exact() {
        let data = [0u8; 16];
        for (scale, what) in [
            ("0", "scale 0"),
            ("nan", "scale NaN"),
            ("inf", "scale inf"),
            ("-0.0", "scale -0"),
        ] {
            let mut bytes = format!("Pf\n2 2\n{scale}\n").into_bytes();
            bytes.extend_from_slice(&data);
            let e = parse_pfm(&bytes).unwrap_err();
            assert!(e.contains("scale"), "{what}: {e}");
        }
        let mut bytes = b"Pf\n2 2\n-1\n".to_vec();
        bytes.extend_from_slice(&data);
        assert!(parse_pfm(&bytes).is_ok());
        bytes.push(0);
        assert!(parse_pfm(&bytes).unwrap_err().contains("after the 2x2 data"));
        bytes.truncate(bytes.len() - 2);
        assert!(parse_pfm(&bytes).unwrap_err().contains("truncated"));
        assert!(parse_pfm(b"Pf\n0 2\n-1\n").unwrap_err().contains("width 0"));
        assert!(parse_pfm(b"Pf\n2 2\n-1").unwrap_err().contains("truncated"));
    }

    /// Issue 10, item 10: a JPEG cut to a third decoded (grey rows) with exit 0.
    #[test]
    fn truncated_jpeg_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut img =
            Mat::new_rows_cols_with_default(120, 160, opencv::core::CV_8UC3, opencv::core::Scalar::all(0.0))
                .unwrap();
        opencv::core::randu(
            &mut img,
            &opencv::core::Scalar::all(0.0),
            &opencv::core::Scalar::all(255.0),
        )
        .unwrap();
        let whole = dir.path().join("whole.jpg");
        write_image(&whole, &img).unwrap();
        assert!(read_image(&whole, imgcodecs::IMREAD_COLOR).is_ok());
        let bytes = std::fs::read(&whole).unwrap();
        let cut = dir.path().join("cut.jpg");
        std::fs::write(&cut, &bytes[..bytes.len() / 3]).unwrap();
        let e = read_image(&cut, imgcodecs::IMREAD_COLOR).unwrap_err().to_string();
        assert!(e.contains("cut.jpg") && e.contains("truncated JPEG"), "{e}");
    }

    /// Issue 10, item 10: disparity PFMs given as --left/--right ran with exit 0.
    #[test]
    fn pfm_is_not_a_camera_image() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("disparity.pfm");
        write_pfm(&path, &FloatImage::new(8, 4, 3.0)).unwrap();
        let e = read_image(&path, imgcodecs::IMREAD_COLOR)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("disparity.pfm") && e.contains("not a camera image"),
            "{e}"
        );
        let e = read_image(&path, imgcodecs::IMREAD_GRAYSCALE)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a camera image"), "{e}");
        // Read as data (ground truth), it is fine.
        assert!(read_image(&path, imgcodecs::IMREAD_UNCHANGED).is_ok());
    }

    #[test]
    fn missing_image_names_the_file() {
        let e = read_image(Path::new("/nonexistent/left01.png"), imgcodecs::IMREAD_COLOR).unwrap_err();
        assert!(e.to_string().contains("left01.png"));
    }
}
