//! ChArUco boards (OpenCV contrib's aruco module, OpenCV 4.6's API): the one description of a
//! board that the printed sheet (`stereo-calib board`), the renderer (`stereo-synth`) and the
//! detector (`stereo-calib --target charuco`) share.
//!
//! A board of `cols x rows` inner corners has `(cols + 1) x (rows + 1)` squares, like a
//! chessboard of the same `--board` (OpenCV's `CharucoBoard::create` counts squares:
//! `squaresX = cols + 1`, `squaresY = rows + 1`). Its white squares hold ArUco markers of side
//! `marker_mm` from one of OpenCV's predefined dictionaries, ids from 0 in OpenCV's order; the
//! corners carry OpenCV's ChArUco ids (`r * cols + c`).
//!
//! # Print frame
//! Positions on the board are millimetres in the print frame: origin at the top-left corner of
//! the checkered area as printed (seen from its printed side), `x` right, `y` down, `z` into
//! the sheet. OpenCV 4.6 states its board in a frame with `y` up (corner 0 of each marker is
//! the top-left one of the marker as `drawMarker` draws it, at the larger `y`); [`layout`]
//! maps OpenCV's own board into the print frame once and checks that every marker stands
//! upright there, so the sheet, the renders and the detections agree by construction.
//!
//! [`layout`]: CharucoSpec::layout

use std::fmt;
use std::str::FromStr;

use opencv::aruco;
use opencv::core::{no_array, Mat, Point2f, Point3f, Ptr, Vector};
use opencv::prelude::*;

use crate::{CvContext, CvError};

/// One of OpenCV's predefined ArUco dictionaries (`cv::aruco::PREDEFINED_DICTIONARY_NAME`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Dictionary(u8);

/// Name, bits per side, number of markers, in OpenCV's enum order (`DICT_4X4_50 = 0`, ...).
const DICTIONARIES: [(&str, u32, u32); 17] = [
    ("DICT_4X4_50", 4, 50),
    ("DICT_4X4_100", 4, 100),
    ("DICT_4X4_250", 4, 250),
    ("DICT_4X4_1000", 4, 1000),
    ("DICT_5X5_50", 5, 50),
    ("DICT_5X5_100", 5, 100),
    ("DICT_5X5_250", 5, 250),
    ("DICT_5X5_1000", 5, 1000),
    ("DICT_6X6_50", 6, 50),
    ("DICT_6X6_100", 6, 100),
    ("DICT_6X6_250", 6, 250),
    ("DICT_6X6_1000", 6, 1000),
    ("DICT_7X7_50", 7, 50),
    ("DICT_7X7_100", 7, 100),
    ("DICT_7X7_250", 7, 250),
    ("DICT_7X7_1000", 7, 1000),
    ("DICT_ARUCO_ORIGINAL", 5, 1024),
];

impl Dictionary {
    /// `DICT_5X5_100`: 5 x 5 bits are large enough to decode on small, distant boards, and
    /// 100 markers serve boards up to 200 squares (e.g. 14 x 14).
    pub const DEFAULT: Dictionary = Dictionary(5);

    /// OpenCV's name, e.g. `DICT_5X5_100`.
    pub fn name(self) -> &'static str {
        DICTIONARIES[usize::from(self.0)].0
    }

    /// Bits per marker side (the marker is that many cells plus a one-cell black border).
    pub fn marker_bits(self) -> u32 {
        DICTIONARIES[usize::from(self.0)].1
    }

    /// Number of markers in the dictionary.
    pub fn len(self) -> u32 {
        DICTIONARIES[usize::from(self.0)].2
    }

    /// Always false: every dictionary has markers.
    pub fn is_empty(self) -> bool {
        false
    }

    /// Every name [`FromStr`] accepts, for messages.
    pub fn names() -> Vec<&'static str> {
        DICTIONARIES.iter().map(|d| d.0).collect()
    }

    /// OpenCV's dictionary.
    pub fn opencv(self) -> Result<Ptr<aruco::Dictionary>, CvError> {
        aruco::get_predefined_dictionary_i32(i32::from(self.0))
            .cv_context(|| format!("getPredefinedDictionary({})", self.name()))
    }
}

impl Default for Dictionary {
    fn default() -> Self {
        Dictionary::DEFAULT
    }
}

impl fmt::Display for Dictionary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Dictionary {
    type Err = String;

    /// `DICT_5X5_100`, or without the prefix (`5x5_100`, `aruco_original`), any case.
    fn from_str(s: &str) -> Result<Self, String> {
        let want = s.trim().to_ascii_uppercase();
        let want = want.strip_prefix("DICT_").unwrap_or(&want);
        DICTIONARIES
            .iter()
            .position(|d| d.0.strip_prefix("DICT_") == Some(want))
            .map(|i| Dictionary(i as u8))
            .ok_or_else(|| {
                format!(
                    "unknown ArUco dictionary '{s}': expected one of {}",
                    Dictionary::names().join(", ")
                )
            })
    }
}

/// Marker side as a fraction of the square side when none is given. The corners are refined
/// in the white rim between the black squares and the markers (see [`refine_corners`]): at
/// 0.75 that rim is 1/8 of a square, too thin on small or tilted boards (rendered 640x480
/// views at 250-450 mm: 45 % of the corners dropped, mean error 0.15 px), at 0.6 it is 1/5
/// (3 % dropped, 0.12 px), and the 5 x 5 markers still decode.
pub const DEFAULT_MARKER_RATIO: f64 = 0.6;

/// A ChArUco board: inner corners, square and marker sides, dictionary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CharucoSpec {
    /// Inner corners along a row (`squaresX - 1`).
    pub cols: u32,
    /// Inner corners along a column (`squaresY - 1`).
    pub rows: u32,
    pub square_mm: f64,
    pub marker_mm: f64,
    pub dictionary: Dictionary,
}

impl CharucoSpec {
    /// A board whose markers are `marker_ratio` of the square side.
    pub fn new(cols: u32, rows: u32, square_mm: f64, marker_ratio: f64, dictionary: Dictionary) -> Self {
        CharucoSpec {
            cols,
            rows,
            square_mm,
            marker_mm: marker_ratio * square_mm,
            dictionary,
        }
    }

    /// Squares along a row and a column (OpenCV's `squaresX`, `squaresY`).
    pub fn squares(&self) -> (u32, u32) {
        (self.cols + 1, self.rows + 1)
    }

    /// Markers on the board: the white squares, half of them (rounded down).
    pub fn marker_count(&self) -> u32 {
        let (sx, sy) = self.squares();
        sx * sy / 2
    }

    pub fn corner_count(&self) -> usize {
        (self.cols * self.rows) as usize
    }

    /// Width and height of the checkered area, mm.
    pub fn size_mm(&self) -> (f64, f64) {
        let (sx, sy) = self.squares();
        (f64::from(sx) * self.square_mm, f64::from(sy) * self.square_mm)
    }

    /// The marker side as a fraction of the square side.
    pub fn marker_ratio(&self) -> f64 {
        self.marker_mm / self.square_mm
    }

    /// Refuse a board OpenCV cannot make or the dictionary cannot fill; the message names
    /// the value.
    pub fn check(&self) -> Result<(), String> {
        if self.cols < 2 || self.rows < 2 || self.cols > 100 || self.rows > 100 {
            return Err(format!(
                "a ChArUco board needs 2..=100 inner corners per side, got {}x{}",
                self.cols, self.rows
            ));
        }
        if !(self.square_mm.is_finite() && self.square_mm > 0.0) {
            return Err(format!("the square side must be > 0 mm, got {}", self.square_mm));
        }
        let ratio = self.marker_ratio();
        if !(ratio.is_finite() && (0.3..=0.95).contains(&ratio)) {
            return Err(format!(
                "the marker side must be 0.3 to 0.95 of the square side, got {ratio:.3} ({} mm markers in {} mm squares)",
                self.marker_mm, self.square_mm
            ));
        }
        if self.marker_count() > self.dictionary.len() {
            return Err(format!(
                "a board of {}x{} squares holds {} markers, more than the {} of {}: use a larger dictionary (e.g. {})",
                self.cols + 1,
                self.rows + 1,
                self.marker_count(),
                self.dictionary.len(),
                self.dictionary,
                if self.dictionary.marker_bits() <= 5 {
                    "DICT_5X5_1000"
                } else {
                    "DICT_6X6_1000"
                }
            ));
        }
        Ok(())
    }

    /// OpenCV's dictionary and board (`CharucoBoard::create`, lengths in mm).
    pub fn opencv(&self) -> Result<(Ptr<aruco::Dictionary>, Ptr<aruco::CharucoBoard>), CvError> {
        self.check().map_err(CvError::Invalid)?;
        let dictionary = self.dictionary.opencv()?;
        let (sx, sy) = self.squares();
        let board = aruco::CharucoBoard::create(
            sx as i32,
            sy as i32,
            self.square_mm as f32,
            self.marker_mm as f32,
            &dictionary,
        )
        .cv_context(|| {
            format!(
                "CharucoBoard::create({sx}, {sy}, {}, {})",
                self.square_mm, self.marker_mm
            )
        })?;
        Ok((dictionary, board))
    }

    /// The board as printed: squares, markers with their bits, corners, in the print frame.
    pub fn layout(&self) -> Result<CharucoLayout, CvError> {
        let (dictionary, board) = self.opencv()?;
        let (sx, sy) = self.squares();
        let (_, height) = self.size_mm();
        let s = self.square_mm;
        let obj = board.obj_points();
        let ids = board.ids();
        if obj.len() != ids.len() || obj.is_empty() {
            return Err(CvError::Invalid(format!(
                "OpenCV's ChArUco board has {} markers and {} ids",
                obj.len(),
                ids.len()
            )));
        }
        // OpenCV 4.6 puts marker corner 3 below corner 0 at a smaller y (y up); later versions
        // use y down. Either way the print frame has y down.
        let first = obj.get(0).cv_context(|| "ChArUco marker corners".into())?;
        let flip = first.get(3).map(|p| p.y).unwrap_or(0.0) < first.get(0).map(|p| p.y).unwrap_or(0.0);
        let to_print = |p: Point3f| -> (f64, f64) {
            let y = f64::from(p.y);
            (f64::from(p.x), if flip { height - y } else { y })
        };
        let cells = self.dictionary.marker_bits() as usize + 2;
        let mut markers = Vec::with_capacity(obj.len());
        let mut marker_at = vec![None; (sx * sy) as usize];
        let tol = 1e-3 * s;
        for (i, (quad, id)) in obj.iter().zip(ids.iter()).enumerate() {
            let c: Vec<(f64, f64)> = quad.iter().map(to_print).collect();
            if c.len() != 4 {
                return Err(CvError::Invalid(format!(
                    "ChArUco marker {id} has {} corners",
                    c.len()
                )));
            }
            let m = self.marker_mm;
            let upright = (c[1].0 - c[0].0 - m).abs() < tol
                && (c[1].1 - c[0].1).abs() < tol
                && (c[3].0 - c[0].0).abs() < tol
                && (c[3].1 - c[0].1 - m).abs() < tol;
            if !upright {
                return Err(CvError::Invalid(format!(
                    "OpenCV's ChArUco marker {id} is not upright in the print frame (corners {c:?})"
                )));
            }
            let (ci, cj) = (((c[0].0 + m / 2.0) / s).floor(), ((c[0].1 + m / 2.0) / s).floor());
            if ci < 0.0 || cj < 0.0 || ci >= f64::from(sx) || cj >= f64::from(sy) {
                return Err(CvError::Invalid(format!(
                    "ChArUco marker {id} lies outside the board"
                )));
            }
            marker_at[cj as usize * sx as usize + ci as usize] = Some(i);
            let mut img = Mat::default();
            aruco::draw_marker(&dictionary, id, cells as i32, &mut img, 1)
                .cv_context(|| format!("drawMarker({id})"))?;
            let mut black = Vec::with_capacity(cells * cells);
            for row in 0..cells {
                for col in 0..cells {
                    let v = crate::mat::pixel::get::<u8>(&img, col as i32, row as i32)?;
                    black.push(v < 128);
                }
            }
            markers.push(PrintedMarker {
                id,
                x_mm: c[0].0,
                y_mm: c[0].1,
                side_mm: m,
                cells,
                black,
            });
        }
        let corners_mm = board
            .chessboard_corners()
            .iter()
            .map(to_print)
            .collect::<Vec<_>>();
        if corners_mm.len() != self.corner_count() {
            return Err(CvError::Invalid(format!(
                "OpenCV's ChArUco board has {} corners, {} expected",
                corners_mm.len(),
                self.corner_count()
            )));
        }
        Ok(CharucoLayout {
            spec: *self,
            markers,
            marker_at,
            corners_mm,
        })
    }
}

impl fmt::Display for CharucoSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}x{} inner corners ({}x{} squares), squares {} mm, markers {} mm, {}",
            self.cols,
            self.rows,
            self.cols + 1,
            self.rows + 1,
            self.square_mm,
            self.marker_mm,
            self.dictionary
        )
    }
}

/// One marker as printed: its top-left corner (print frame, mm), its side, and its cells
/// (`cells x cells`, row by row, the black border included), true where black.
#[derive(Debug, Clone, PartialEq)]
pub struct PrintedMarker {
    pub id: i32,
    pub x_mm: f64,
    pub y_mm: f64,
    pub side_mm: f64,
    pub cells: usize,
    pub black: Vec<bool>,
}

impl PrintedMarker {
    /// Side of one cell, mm.
    pub fn cell_mm(&self) -> f64 {
        self.side_mm / self.cells as f64
    }
}

/// A board as printed (see the module docs for the frame).
#[derive(Debug, Clone, PartialEq)]
pub struct CharucoLayout {
    pub spec: CharucoSpec,
    pub markers: Vec<PrintedMarker>,
    /// Index into `markers` per square (row by row), `None` for the black squares.
    marker_at: Vec<Option<usize>>,
    /// Corner `id` at `corners_mm[id]`, print frame.
    pub corners_mm: Vec<(f64, f64)>,
}

impl CharucoLayout {
    /// Whether the square in column `i`, row `j` (print frame) is black.
    pub fn square_is_black(&self, i: u32, j: u32) -> bool {
        let (sx, _) = self.spec.squares();
        self.marker_at
            .get((j * sx + i) as usize)
            .is_some_and(Option::is_none)
    }

    /// Whether the board is black at `(x, y)` of the print frame; outside the checkered
    /// area it is white.
    pub fn is_black(&self, x_mm: f64, y_mm: f64) -> bool {
        let s = self.spec.square_mm;
        let (sx, sy) = self.spec.squares();
        let (i, j) = ((x_mm / s).floor(), (y_mm / s).floor());
        if i < 0.0 || j < 0.0 || i >= f64::from(sx) || j >= f64::from(sy) {
            return false;
        }
        let Some(slot) = self.marker_at.get(j as usize * sx as usize + i as usize) else {
            return false;
        };
        let Some(m) = slot.and_then(|k| self.markers.get(k)) else {
            return true;
        };
        let (a, b) = ((x_mm - m.x_mm) / m.side_mm, (y_mm - m.y_mm) / m.side_mm);
        if !(0.0..1.0).contains(&a) || !(0.0..1.0).contains(&b) {
            return false;
        }
        let n = m.cells as f64;
        let (col, row) = ((a * n) as usize, (b * n) as usize);
        m.black.get(row * m.cells + col).copied().unwrap_or(false)
    }

    /// Board points (z = 0, print frame, mm) of the corners `ids`, in that order; an id
    /// outside the board is an error.
    pub fn object_points(&self, ids: &[i32]) -> Result<Vector<Point3f>, CvError> {
        ids.iter()
            .map(|&id| {
                usize::try_from(id)
                    .ok()
                    .and_then(|i| self.corners_mm.get(i))
                    .map(|&(x, y)| Point3f::new(x as f32, y as f32, 0.0))
                    .ok_or_else(|| CvError::Invalid(format!("ChArUco corner id {id} is not on the board")))
            })
            .collect()
    }
}

/// What [`detect`] found in one image.
#[derive(Debug, Clone, Default)]
pub struct CharucoDetection {
    /// Markers decoded.
    pub markers: usize,
    /// Interpolated, sub-pixel corners and their ids, in OpenCV's order (ids ascending).
    pub corners: Vector<Point2f>,
    pub ids: Vec<i32>,
}

/// Each corner is kept only when both markers next to it were decoded (OpenCV's default
/// `minMarkers` of `interpolateCornersCharuco`).
pub const MIN_MARKERS_PER_CORNER: i32 = 2;

/// Find the markers (`detectMarkers`, then `refineDetectedMarkers` against the board),
/// interpolate the ChArUco corners between them (`interpolateCornersCharuco` with local
/// homographies), and refine each corner again with [`refine_corners`].
pub fn detect(grey: &Mat, spec: &CharucoSpec) -> Result<CharucoDetection, CvError> {
    let (dictionary, board) = spec.opencv()?;
    let params = aruco::DetectorParameters::create().cv_context(|| "DetectorParameters::create".into())?;
    let mut marker_corners = Vector::<Mat>::new();
    let mut marker_ids = Vector::<i32>::new();
    let mut rejected = Vector::<Mat>::new();
    aruco::detect_markers(
        grey,
        &dictionary,
        &mut marker_corners,
        &mut marker_ids,
        &params,
        &mut rejected,
    )
    .cv_context(|| "detectMarkers".into())?;
    if marker_ids.is_empty() {
        return Ok(CharucoDetection::default());
    }
    // `Ptr` is not `Clone`: a second board, as the generic `Board` the refinement takes.
    let generic: Ptr<aruco::Board> = spec.opencv()?.1.into();
    aruco::refine_detected_markers(
        grey,
        &generic,
        &mut marker_corners,
        &mut marker_ids,
        &mut rejected,
        &no_array(),
        &no_array(),
        10.0,
        3.0,
        true,
        &mut no_array(),
        &params,
    )
    .cv_context(|| "refineDetectedMarkers".into())?;
    let mut corners = Vector::<Point2f>::new();
    let mut ids = Vector::<i32>::new();
    aruco::interpolate_corners_charuco(
        &marker_corners,
        &marker_ids,
        grey,
        &board,
        &mut corners,
        &mut ids,
        &no_array(),
        &no_array(),
        MIN_MARKERS_PER_CORNER,
    )
    .cv_context(|| "interpolateCornersCharuco".into())?;
    let mut ids = ids.to_vec();
    refine_corners(grey, &mut corners, &mut ids, spec)?;
    Ok(CharucoDetection {
        markers: marker_ids.len(),
        corners,
        ids,
    })
}

/// `cornerSubPix` stop of [`refine_corners`]: OpenCV 4.6's interpolation refines with its
/// default detector parameters, which stop at a step of 0.1 px.
pub const REFINE_MAX_ITER: i32 = 40;
pub const REFINE_EPS_PX: f64 = 0.001;
/// Smallest `cornerSubPix` half-window, px: a corner with less room is dropped.
pub const MIN_HALF_WINDOW_PX: i32 = 2;

/// Refine each corner with `cornerSubPix` in a window that stays inside the two black
/// squares meeting there: the markers of the two white squares start `(1 - ratio) / 2` of the
/// square side from the corner along both axes, so the half-window is that distance (the
/// square side measured to the nearest detected neighbouring corner) less one pixel, 11 px
/// at most. A corner with less than [`MIN_HALF_WINDOW_PX`] of room, or without a detected
/// neighbour to measure it, is dropped (OpenCV's own positions were about 0.7 px off on
/// rendered boards with exact truth); so is a corner whose window does not fit in the image
/// (cut by the border: its refinement would see replicated border pixels).
pub fn refine_corners(
    grey: &Mat,
    corners: &mut Vector<Point2f>,
    ids: &mut Vec<i32>,
    spec: &CharucoSpec,
) -> Result<(), CvError> {
    let (width, height) = (grey.cols() as f32, grey.rows() as f32);
    let mut keep = vec![true; ids.len()];
    let cols = spec.cols as i32;
    let at: std::collections::HashMap<i32, Point2f> = ids.iter().copied().zip(corners.iter()).collect();
    let criteria = opencv::core::TermCriteria::new(
        opencv::core::TermCriteria_COUNT + opencv::core::TermCriteria_EPS,
        REFINE_MAX_ITER,
        REFINE_EPS_PX,
    )
    .cv_context(|| "termination criteria".into())?;
    let rim = (1.0 - spec.marker_ratio()) / 2.0;
    for (k, &id) in ids.iter().enumerate() {
        let (c, r) = (id % cols, id / cols);
        let Some(p) = at.get(&id).copied() else { continue };
        let side = [(c - 1, r), (c + 1, r), (c, r - 1), (c, r + 1)]
            .into_iter()
            .filter(|&(cc, rr)| cc >= 0 && cc < cols && rr >= 0 && rr < spec.rows as i32)
            .filter_map(|(cc, rr)| at.get(&(rr * cols + cc)))
            .map(|q| f64::from((q.x - p.x).hypot(q.y - p.y)))
            .fold(f64::INFINITY, f64::min);
        if !side.is_finite() {
            keep[k] = false;
            continue;
        }
        let half = (rim * side - 1.0).floor() as i32;
        if half < MIN_HALF_WINDOW_PX {
            // The white rim between the black squares and the markers is too thin here (a
            // small or steeply tilted board): any window reaches the markers, whose edges
            // would pull the corner off.
            keep[k] = false;
            continue;
        }
        let half = half.min(11);
        let reach = half as f32 + 1.0;
        if p.x < reach || p.y < reach || p.x > width - 1.0 - reach || p.y > height - 1.0 - reach {
            keep[k] = false;
            continue;
        }
        let mut one = Vector::<Point2f>::from_iter([p]);
        opencv::imgproc::corner_sub_pix(
            grey,
            &mut one,
            opencv::core::Size::new(half, half),
            opencv::core::Size::new(-1, -1),
            criteria,
        )
        .cv_context(|| "cornerSubPix (ChArUco)".into())?;
        let q = one.get(0).cv_context(|| "cornerSubPix result".into())?;
        // A corner pulled far away found another feature: keep OpenCV's.
        if f64::from((q.x - p.x).hypot(q.y - p.y)) < f64::from(half) {
            corners.set(k, q).cv_context(|| "ChArUco corner".into())?;
        }
    }
    if keep.iter().any(|&k| !k) {
        let kept: Vec<(i32, Point2f)> = ids
            .iter()
            .copied()
            .zip(corners.iter())
            .zip(&keep)
            .filter_map(|(pair, &k)| k.then_some(pair))
            .collect();
        *ids = kept.iter().map(|&(id, _)| id).collect();
        *corners = kept.iter().map(|&(_, p)| p).collect();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dictionary_names_parse_with_or_without_prefix() {
        assert_eq!("DICT_5X5_100".parse::<Dictionary>(), Ok(Dictionary::DEFAULT));
        assert_eq!("5x5_100".parse::<Dictionary>(), Ok(Dictionary::DEFAULT));
        let d: Dictionary = "dict_6x6_250".parse().unwrap_or_default();
        assert_eq!((d.name(), d.marker_bits(), d.len()), ("DICT_6X6_250", 6, 250));
        let e = "6x6".parse::<Dictionary>().unwrap_err();
        assert!(e.contains("DICT_4X4_50"), "{e}");
    }

    #[test]
    fn a_board_too_large_for_its_dictionary_is_refused() {
        let spec = CharucoSpec::new(14, 14, 10.0, 0.75, "4x4_50".parse().unwrap_or_default());
        let e = spec.check().unwrap_err();
        assert!(e.contains("112 markers") && e.contains("DICT_4X4_50"), "{e}");
        assert!(CharucoSpec::new(9, 6, 20.0, 0.2, Dictionary::DEFAULT)
            .check()
            .is_err());
    }
}
