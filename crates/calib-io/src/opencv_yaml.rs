//! OpenCV `FileStorage` YAML or XML with the key names of OpenCV's `stereo_calib` sample.
//! Both dialects are read alike (the content tells which); writers pick XML for `.xml`.
//!
//! - Intrinsics: `M1`, `D1` (left camera matrix, distortion), `M2`, `D2` (right).
//! - Extrinsics: `R`, `T` (`X_right = R X_left + T`, stereoCalibrate's), and the
//!   `stereoRectify` outputs `R1`, `R2`, `P1`, `P2`, `Q` (all five or none), optional
//!   `validRoi1`, `validRoi2` (`[x, y, width, height]`).
//! - Image size: `image_width` + `image_height`, or `imageSize: [w, h]`. OpenCV's sample does
//!   not write one, so the reader takes it from the caller when the file has none.
//!   `image_width_right` / `image_height_right` hold the right size when it differs.
//!
//! One file holds all keys, or the sample's two files (`intrinsics.yml`, `extrinsics.yml`)
//! split them. Lengths (`T`, `P2`, `Q`) carry no unit in the file: they are read and written
//! as millimetres. Numbers are written in Rust's shortest exact form, so a round trip through
//! this format is exact.

use std::path::Path;

use camera_model::{
    Calibration, CameraModel, Distortion, ImageSize, Intrinsics, PixelRect, Rectification, StereoRig,
};
use nalgebra::Vector3;

use crate::filestorage::{Dialect, StorageWriter};
use crate::rectified::{full_rect, required_rectification};
use crate::yaml::{self, row_major, YamlDoc};
use crate::{write_atomic, FormatError};

const NAME: &str = "OpenCV YAML";
/// Keys of the intrinsics file of OpenCV's sample.
pub const INTRINSICS_KEYS: [&str; 4] = ["M1", "D1", "M2", "D2"];
/// Keys of the extrinsics file of OpenCV's sample (`R`, `T` required, the rest together).
pub const EXTRINSICS_KEYS: [&str; 7] = ["R", "T", "R1", "R2", "P1", "P2", "Q"];
const RECT_KEYS: [&str; 5] = ["R1", "R2", "P1", "P2", "Q"];

/// Read one file holding both intrinsics and extrinsics. `image_size` is used when the file
/// has none (it must agree when the file has one).
pub fn read(path: &Path, image_size: Option<ImageSize>) -> Result<Calibration, FormatError> {
    let doc = yaml::load(path)?;
    from_docs(&[doc], image_size)
}

/// Read the sample's two files, in either order (the keys tell which is which).
pub fn read_pair(a: &Path, b: &Path, image_size: Option<ImageSize>) -> Result<Calibration, FormatError> {
    let docs = [yaml::load(a)?, yaml::load(b)?];
    for key in docs[1].map.keys().filter_map(|k| k.as_str()) {
        if let (Some(x), Some(y)) = (docs[0].get(key), docs[1].get(key)) {
            if x != y {
                return Err(FormatError::invalid(
                    b,
                    format!("key '{key}' is also in {} with another value", a.display()),
                ));
            }
        }
    }
    from_docs(&docs, image_size)
}

/// True when the parsed file looks like OpenCV's stereo keys (for format detection).
pub(crate) fn looks_like(doc: &YamlDoc) -> bool {
    INTRINSICS_KEYS
        .iter()
        .chain(EXTRINSICS_KEYS.iter())
        .any(|k| doc.has(k))
}

fn from_docs(docs: &[YamlDoc], image_size: Option<ImageSize>) -> Result<Calibration, FormatError> {
    let first = &docs[0];
    let doc_for = |key: &str| docs.iter().find(|d| d.has(key)).unwrap_or(first);
    let names: Vec<String> = docs.iter().map(|d| d.path.display().to_string()).collect();
    for key in ["M1", "D1", "M2", "D2", "R", "T"] {
        if !docs.iter().any(|d| d.has(key)) {
            let what = match key {
                "M1" | "M2" => "camera matrix",
                "D1" | "D2" => "distortion coefficients",
                "R" => "rotation right-from-left",
                _ => "translation right-from-left",
            };
            let extra = if docs.len() > 1 {
                format!(" (nor in {})", names[1..].join(", "))
            } else if key == "R" || key == "T" {
                " (an intrinsics-only file: give the extrinsics file too)".to_owned()
            } else {
                " (an extrinsics-only file: give the intrinsics file too)".to_owned()
            };
            return Err(FormatError::invalid(
                first.path,
                format!("missing key '{key}' ({what}){extra}"),
            ));
        }
    }
    let size = read_size(docs, image_size, "image_width", "image_height", true)?;
    let size_right = match read_size(docs, None, "image_width_right", "image_height_right", false) {
        Ok(s) => s,
        Err(FormatError::MissingImageSize { .. }) => size,
        Err(e) => return Err(e),
    };
    let camera = |m: &str, d: &str, size: ImageSize| -> Result<CameraModel, FormatError> {
        let mdoc = doc_for(m);
        let k =
            Intrinsics::from_matrix(&mdoc.matrix_shape(m, 3, 3)?.to_smatrix()).map_err(|e| mdoc.err(m, e))?;
        let ddoc = doc_for(d);
        let dist = Distortion::new(ddoc.vector(d)?).map_err(|e| ddoc.err(d, e))?;
        Ok(CameraModel::new(size, k, dist))
    };
    let rdoc = doc_for("R");
    let tdoc = doc_for("T");
    let t = tdoc.vector("T")?;
    if t.len() != 3 {
        return Err(tdoc.err(
            "T",
            format!("expected 3 numbers (a 3x1 matrix), found {}", t.len()),
        ));
    }
    let rig = StereoRig {
        left: camera("M1", "D1", size)?,
        right: camera("M2", "D2", size_right)?,
        r_right_left: rdoc.matrix_shape("R", 3, 3)?.to_smatrix(),
        t_right_left_mm: Vector3::new(t[0], t[1], t[2]),
    };
    let present: Vec<&str> = RECT_KEYS
        .iter()
        .copied()
        .filter(|k| docs.iter().any(|d| d.has(k)))
        .collect();
    let rectification = if present.is_empty() {
        None
    } else if present.len() < RECT_KEYS.len() {
        let missing: Vec<&str> = RECT_KEYS
            .iter()
            .copied()
            .filter(|k| !present.contains(k))
            .collect();
        return Err(FormatError::invalid(
            doc_for(present[0]).path,
            format!(
                "has rectification key(s) {} but not {}: expected all of R1 R2 P1 P2 Q or none",
                present.join(" "),
                missing.join(" ")
            ),
        ));
    } else {
        let roi = |key: &str, size: ImageSize| -> Result<PixelRect, FormatError> {
            let d = doc_for(key);
            if !d.has(key) {
                return Ok(full_rect(size));
            }
            let v = d.numbers(key, Some(4), "4 numbers [x, y, width, height]")?;
            if v.iter()
                .any(|x| x.fract() != 0.0 || x.abs() > f64::from(i32::MAX))
            {
                return Err(d.err(key, "expected 4 integers [x, y, width, height]"));
            }
            Ok(PixelRect::new(v[0] as i32, v[1] as i32, v[2] as i32, v[3] as i32))
        };
        Some(Rectification {
            size,
            r_rect_left: doc_for("R1").matrix_shape("R1", 3, 3)?.to_smatrix(),
            r_rect_right: doc_for("R2").matrix_shape("R2", 3, 3)?.to_smatrix(),
            p_left: doc_for("P1").matrix_shape("P1", 3, 4)?.to_smatrix(),
            p_right: doc_for("P2").matrix_shape("P2", 3, 4)?.to_smatrix(),
            q: doc_for("Q").matrix_shape("Q", 4, 4)?.to_smatrix(),
            valid_left: roi("validRoi1", size)?,
            valid_right: roi("validRoi2", size_right)?,
        })
    };
    Ok(Calibration { rig, rectification })
}

/// Image size from `wkey`/`hkey` (or `imageSize` when `size_seq`), checked against the
/// caller's.
fn read_size(
    docs: &[YamlDoc],
    given: Option<ImageSize>,
    wkey: &str,
    hkey: &str,
    size_seq: bool,
) -> Result<ImageSize, FormatError> {
    let mut found: Option<(ImageSize, &Path)> = None;
    for d in docs {
        let s = if d.has(wkey) || d.has(hkey) {
            let (w, h) = (
                d.uint(wkey, "a positive integer")?,
                d.uint(hkey, "a positive integer")?,
            );
            Some(ImageSize::new(w, h).map_err(|e| d.err(wkey, e))?)
        } else if size_seq && d.has("imageSize") {
            let v = d.numbers("imageSize", Some(2), "2 integers [width, height]")?;
            if v.iter()
                .any(|x| x.fract() != 0.0 || *x < 1.0 || *x > f64::from(u32::MAX))
            {
                return Err(d.err("imageSize", "expected 2 positive integers [width, height]"));
            }
            Some(ImageSize::new(v[0] as u32, v[1] as u32).map_err(|e| d.err("imageSize", e))?)
        } else {
            None
        };
        if let Some(s) = s {
            if let Some((prev, p)) = found {
                if prev != s {
                    return Err(FormatError::invalid(
                        d.path,
                        format!("image size {s} differs from {prev} in {}", p.display()),
                    ));
                }
            }
            found = Some((s, d.path));
        }
    }
    match (found, given) {
        (Some((s, p)), Some(g)) if s != g => Err(FormatError::invalid(
            p,
            format!("the file says the image size is {s} but {g} was given"),
        )),
        (Some((s, _)), _) => Ok(s),
        (None, Some(g)) => Ok(g),
        (None, None) => Err(FormatError::MissingImageSize {
            path: docs[0].path.to_path_buf(),
            looked_for: if size_seq {
                format!("keys '{wkey}'/'{hkey}' or 'imageSize'")
            } else {
                format!("keys '{wkey}'/'{hkey}'")
            },
        }),
    }
}

fn rig_keys(w: &mut StorageWriter, rig: &StereoRig) {
    w.int("image_width", i64::from(rig.left.size.width));
    w.int("image_height", i64::from(rig.left.size.height));
    if rig.right.size != rig.left.size {
        w.int("image_width_right", i64::from(rig.right.size.width));
        w.int("image_height_right", i64::from(rig.right.size.height));
    }
    for (m, d, cam) in [("M1", "D1", &rig.left), ("M2", "D2", &rig.right)] {
        w.matrix(m, 3, 3, &row_major(&cam.intrinsics.matrix()));
        // An empty matrix does not survive every FileStorage reader: no distortion is 5 zeros.
        let coeffs = match cam.distortion.coeffs() {
            [] => vec![0.0; 5],
            c => c.to_vec(),
        };
        w.matrix(d, 1, coeffs.len(), &coeffs);
    }
}

fn rig_extrinsics(w: &mut StorageWriter, rig: &StereoRig) {
    w.comment("X_right = R * X_left + T; lengths in millimetres");
    w.matrix("R", 3, 3, &row_major(&rig.r_right_left));
    w.matrix("T", 3, 1, rig.t_right_left_mm.as_slice());
}

fn rectification_keys(w: &mut StorageWriter, rect: &Rectification) {
    w.matrix("R1", 3, 3, &row_major(&rect.r_rect_left));
    w.matrix("R2", 3, 3, &row_major(&rect.r_rect_right));
    w.matrix("P1", 3, 4, &row_major(&rect.p_left));
    w.matrix("P2", 3, 4, &row_major(&rect.p_right));
    w.matrix("Q", 4, 4, &row_major(&rect.q));
    for (key, r) in [("validRoi1", rect.valid_left), ("validRoi2", rect.valid_right)] {
        w.int_list(key, &[r.x, r.y, r.width, r.height].map(i64::from));
    }
}

/// Start a file with the rig only (image size, `M1 D1 M2 D2 R T`), for a caller that adds
/// keys of its own (a ground-truth file with board poses) before [`StorageWriter::finish`].
pub fn rig_writer(rig: &StereoRig, dialect: Dialect) -> StorageWriter {
    let mut w = StorageWriter::new(dialect);
    rig_keys(&mut w, rig);
    rig_extrinsics(&mut w, rig);
    w
}

/// The single-file text (intrinsics and extrinsics) in either dialect. The calibration must
/// have a rectification ([`FormatError::NoRectification`]).
pub fn to_string_as(calib: &Calibration, dialect: Dialect) -> Result<String, FormatError> {
    let rect = required_rectification(calib, title(dialect))?;
    let mut w = rig_writer(&calib.rig, dialect);
    rectification_keys(&mut w, rect);
    Ok(w.finish())
}

/// The single-file YAML text ([`to_string_as`] with [`Dialect::Yaml`]).
pub fn to_string(calib: &Calibration) -> Result<String, FormatError> {
    to_string_as(calib, Dialect::Yaml)
}

fn title(dialect: Dialect) -> &'static str {
    match dialect {
        Dialect::Yaml => NAME,
        Dialect::Xml => "OpenCV XML",
    }
}

/// Write one file with every key (atomic), YAML or XML as OpenCV picks by the extension
/// (`.xml` is XML).
pub fn write(path: &Path, calib: &Calibration) -> Result<(), FormatError> {
    write_as(path, calib, Dialect::of_path(path))
}

/// [`write`] in the given dialect, whatever the extension.
pub fn write_as(path: &Path, calib: &Calibration, dialect: Dialect) -> Result<(), FormatError> {
    let text = to_string_as(calib, dialect)?;
    write_atomic(path, text.as_bytes()).map_err(|e| FormatError::write(path, e))
}

/// Write the sample's two files, `intrinsics` (size, M1 D1 M2 D2) and `extrinsics`
/// (R T R1 R2 P1 P2 Q validRoi1 validRoi2), each atomically, in the dialect of each name.
pub fn write_pair(intrinsics: &Path, extrinsics: &Path, calib: &Calibration) -> Result<(), FormatError> {
    write_pair_as(intrinsics, extrinsics, calib, None)
}

/// [`write_pair`] in the given dialect (`None`: by each file's extension).
pub fn write_pair_as(
    intrinsics: &Path,
    extrinsics: &Path,
    calib: &Calibration,
    dialect: Option<Dialect>,
) -> Result<(), FormatError> {
    let dialect_of = |p: &Path| dialect.unwrap_or_else(|| Dialect::of_path(p));
    let rect = required_rectification(calib, title(dialect_of(extrinsics)))?;
    let mut intr = StorageWriter::new(dialect_of(intrinsics));
    rig_keys(&mut intr, &calib.rig);
    let mut extr = StorageWriter::new(dialect_of(extrinsics));
    rig_extrinsics(&mut extr, &calib.rig);
    rectification_keys(&mut extr, rect);
    write_atomic(intrinsics, intr.finish().as_bytes()).map_err(|e| FormatError::write(intrinsics, e))?;
    write_atomic(extrinsics, extr.finish().as_bytes()).map_err(|e| FormatError::write(extrinsics, e))
}
