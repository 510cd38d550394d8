//! Chessboard corner detection that tries harder on difficult views.
//!
//! For each image the attempts of the chosen [`Detector`] run in order until one finds the
//! whole board:
//! 1. the image as is;
//! 2. the image after contrast-limited histogram equalisation (CLAHE: colour casts,
//!    dim or glaring laparoscope views);
//! 3. the image at a second scale (half size for images of 1200 px or more, double size
//!    otherwise: a small board at a slant), corners mapped back to full-size pixels (and
//!    refined at the larger of the two sizes).
//!
//! Images of 1200 px or more are searched at half size first (3, 1, 2): the cheap search
//! finds most boards, and the full-size searches, which a board running out of the view can
//! keep busy for minutes, only run when it fails. With a [`Pool`] every attempt has a time
//! budget ([`super::worker`]); an attempt that runs out of it is reported as such, and the
//! same detector is not run again on another copy of that image.
//!
//! `classic` is `findChessboardCorners` (adaptive threshold + normalisation), `sb` is
//! `findChessboardCornersSB` (normalisation, exhaustive search); the corners of both are
//! refined with `cornerSubPix`. (SB's own `CALIB_CB_ACCURACY` costs five times the time in
//! OpenCV 4.6 and gave a larger reprojection error on the real sets than `cornerSubPix`:
//! 0.273 against 0.206 px on opencv-9x6.) `auto` tries classic then SB at each step.

use std::fmt;

use opencv::calib3d;
use opencv::core::{Mat, Point2f, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use stereo_cv::CvContext;

use stereo_cv::charuco::{self, CharucoSpec, Dictionary};

use super::error::CalibError;
use super::worker::{Outcome, Pool};

/// What is printed on the board (`--target`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Target {
    /// A chessboard; `cols x rows` inner corners.
    #[default]
    Chessboard,
    /// A symmetric grid of `cols x rows` dark circles, centres `square_mm` apart.
    Circles,
    /// OpenCV's asymmetric circle grid: `rows` rows of `cols` circles, centre `(c, r)` at
    /// `((2c + r mod 2) s, r s)` with `s = square_mm`.
    Acircles,
    /// A ChArUco board (OpenCV contrib's aruco): a chessboard of `cols x rows` inner corners
    /// with ArUco markers in its white squares, found when partly hidden or cut by the image
    /// border; each view calibrates with the corners it shows.
    Charuco,
}

/// The calibration target: points per row and column, their spacing, and what is printed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Board {
    /// Inner corners (or circles) along a row.
    pub cols: u32,
    /// Inner corners (or rows of circles) along a column.
    pub rows: u32,
    /// Side of one square (the spacing `s` of a circle grid), millimetres (any unit works;
    /// translations come out in it).
    pub square_mm: f64,
    pub target: Target,
    /// ChArUco only: marker side as a fraction of the square side.
    pub marker_ratio: f64,
    /// ChArUco only: the ArUco dictionary of the markers.
    pub dictionary: Dictionary,
    /// Circle grids only: the printed circles' diameter, millimetres (the unit of
    /// `square_mm`); `None`: the diameter `stereo-calib board` prints and `stereo-synth`
    /// renders ([`stereo_cv::circle_grid`]). The centroid correction needs it.
    pub circle_diameter_mm: Option<f64>,
}

/// The smallest chessboard square findChessboardCorners can see, px: it drops quads under
/// 25 px² (`min_size` in OpenCV's calibinit.cpp).
pub const MIN_SQUARE_PX: u32 = 5;

impl Board {
    /// Refuse at once a board that cannot appear whole in an image of `size` (its
    /// `(cols + 1) x (rows + 1)` squares at [`MIN_SQUARE_PX`] each, in either orientation),
    /// instead of letting every detector search each view for it.
    pub fn check_fits(&self, size: camera_model::ImageSize) -> Result<(), CalibError> {
        let across = match self.target {
            // Seen in parts: any image size can show some of it.
            Target::Charuco => return Ok(()),
            Target::Chessboard | Target::Circles => self.cols + 1,
            Target::Acircles => 2 * self.cols + 1,
        };
        let (w, h) = (across * MIN_SQUARE_PX, (self.rows + 1) * MIN_SQUARE_PX);
        let fits = |a: u32, b: u32| a <= size.width && b <= size.height;
        if fits(w, h) || fits(h, w) {
            return Ok(());
        }
        if self.target != Target::Chessboard {
            return Err(CalibError::setting(
                "--board",
                format!(
                    "{}x{} circles need at least {w}x{h} px at {MIN_SQUARE_PX} px spacing: they cannot appear whole in the {size} images",
                    self.cols, self.rows
                ),
            ));
        }
        Err(CalibError::Setting {
            name: "--board".into(),
            message: format!(
                "{}x{} inner corners are {}x{} squares, at least {w}x{h} px at {MIN_SQUARE_PX} px per square (the smallest OpenCV detects): they cannot appear whole in the {size} images",
                self.cols,
                self.rows,
                self.cols + 1,
                self.rows + 1
            ),
        })
    }

    /// Circle grids: the true radius of the printed circles, millimetres (`--circle-diameter-mm`
    /// or [`stereo_cv::circle_grid`]'s diameter for the grid); `None` for the other targets.
    pub fn circle_radius_mm(&self) -> Option<f64> {
        let asymmetric = match self.target {
            Target::Circles => false,
            Target::Acircles => true,
            Target::Chessboard | Target::Charuco => return None,
        };
        Some(
            0.5 * self
                .circle_diameter_mm
                .unwrap_or_else(|| stereo_cv::circle_grid::diameter(asymmetric, self.square_mm)),
        )
    }

    /// Parse `COLSxROWS` (inner corners).
    pub fn parse_size(text: &str) -> Result<(u32, u32), String> {
        let (c, r) = text
            .split_once(['x', 'X'])
            .ok_or_else(|| format!("expected COLSxROWS (inner corners, e.g. 9x6), got '{text}'"))?;
        let parse = |s: &str| -> Result<u32, String> {
            s.trim()
                .parse::<u32>()
                .map_err(|_| format!("expected COLSxROWS with positive integers, got '{text}'"))
        };
        let (c, r) = (parse(c)?, parse(r)?);
        if c < 2 || r < 2 {
            return Err(format!(
                "a chessboard needs at least 2x2 inner corners, got '{text}'"
            ));
        }
        Ok((c, r))
    }

    pub fn corner_count(&self) -> usize {
        (self.cols * self.rows) as usize
    }

    pub fn pattern(&self) -> Size {
        Size::new(self.cols as i32, self.rows as i32)
    }

    /// A chessboard of `cols x rows` inner corners.
    pub const fn chessboard(cols: u32, rows: u32, square_mm: f64) -> Self {
        Board {
            cols,
            rows,
            square_mm,
            target: Target::Chessboard,
            marker_ratio: charuco::DEFAULT_MARKER_RATIO,
            dictionary: Dictionary::DEFAULT,
            circle_diameter_mm: None,
        }
    }

    /// A ChArUco board of `cols x rows` inner corners (`(cols + 1) x (rows + 1)` squares).
    pub const fn charuco(
        cols: u32,
        rows: u32,
        square_mm: f64,
        marker_ratio: f64,
        dictionary: Dictionary,
    ) -> Self {
        Board {
            cols,
            rows,
            square_mm,
            target: Target::Charuco,
            marker_ratio,
            dictionary,
            circle_diameter_mm: None,
        }
    }

    /// The ChArUco description of this board (meaningful for [`Target::Charuco`]).
    pub fn charuco_spec(&self) -> CharucoSpec {
        CharucoSpec::new(
            self.cols,
            self.rows,
            self.square_mm,
            self.marker_ratio,
            self.dictionary,
        )
    }

    /// Board points (corners or circle centres) in the board frame (z = 0), row by row, in
    /// millimetres, as OpenCV's detectors order them. (A ChArUco view has its own subset:
    /// [`stereo_cv::charuco::CharucoLayout::object_points`].)
    pub fn object_points(&self) -> Vector<opencv::core::Point3f> {
        let mut v = Vector::new();
        for r in 0..self.rows {
            for c in 0..self.cols {
                let x = match self.target {
                    Target::Chessboard | Target::Circles | Target::Charuco => c,
                    Target::Acircles => 2 * c + r % 2,
                };
                v.push(opencv::core::Point3f::new(
                    (f64::from(x) * self.square_mm) as f32,
                    (f64::from(r) * self.square_mm) as f32,
                    0.0,
                ));
            }
        }
        v
    }
}

impl fmt::Display for Board {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}", self.cols, self.rows)
    }
}

/// Which detector to use (`--detector`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Detector {
    /// Classic first, SB as the fallback, at every step.
    Auto,
    /// `findChessboardCorners` + `cornerSubPix` only.
    Classic,
    /// `findChessboardCornersSB` only.
    Sb,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Method {
    Classic,
    Sb,
    /// `findCirclesGrid`, symmetric.
    Circles,
    /// `findCirclesGrid`, asymmetric.
    Acircles,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Prep {
    Plain,
    Equalised,
    Scaled,
}

/// A board found in one image.
#[derive(Debug, Clone)]
pub struct Found {
    /// `rows * cols` corners, row by row, in pixels of the full image; for a ChArUco board
    /// the corners found, in the order of `ids`.
    pub corners: Vector<Point2f>,
    /// ChArUco only: the id of each corner (ascending); `None` for whole-board targets.
    pub ids: Option<Vec<i32>>,
    /// Which attempt found it, e.g. `classic`, `sb+equalised`, `classic+scale 2`.
    pub method: String,
}

/// The outcome for one image: found, or the attempts that failed.
pub type Detection = Result<Found, String>;

/// The attempts in order. Images with a long side of 1200 px or more are searched at half
/// size first: it is cheap, and a board whose squares are large enough to be found there
/// is refined at full size anyway; the full-size searches (the slow ones on a board that runs
/// out of the view) come after.
fn attempts(board: &Board, detector: Detector, scale: f64) -> Vec<(Method, Prep)> {
    let methods: &[Method] = match (board.target, detector) {
        (Target::Circles, _) => &[Method::Circles],
        (Target::Charuco, _) => &[],
        (Target::Acircles, _) => &[Method::Acircles],
        (Target::Chessboard, Detector::Auto) => &[Method::Classic, Method::Sb],
        (Target::Chessboard, Detector::Classic) => &[Method::Classic],
        (Target::Chessboard, Detector::Sb) => &[Method::Sb],
    };
    // Circle centres are not refined afterwards: they are searched at full size first.
    let preps: &[Prep] = if scale < 1.0 && board.target == Target::Chessboard {
        &[Prep::Scaled, Prep::Plain, Prep::Equalised]
    } else {
        &[Prep::Plain, Prep::Equalised, Prep::Scaled]
    };
    preps
        .iter()
        .flat_map(|&p| methods.iter().map(move |&m| (m, p)))
        .collect()
}

fn second_scale(size: Size) -> f64 {
    if size.width.max(size.height) >= 1200 {
        0.5
    } else {
        2.0
    }
}

fn label(method: Method, prep: Prep, scale: f64) -> String {
    let m = match method {
        Method::Classic => "classic",
        Method::Sb => "sb",
        Method::Circles => "circles",
        Method::Acircles => "acircles",
    };
    match prep {
        Prep::Plain => m.to_owned(),
        Prep::Equalised => format!("{m}+equalised"),
        Prep::Scaled => format!("{m}+scale {scale}"),
    }
}

/// Smallest distance between neighbouring corners along rows and columns, pixels.
pub fn min_corner_spacing(corners: &Vector<Point2f>, board: &Board) -> f32 {
    let (cols, rows) = (board.cols as usize, board.rows as usize);
    let p = |r: usize, c: usize| corners.get(r * cols + c).unwrap_or_default();
    let mut best = f32::INFINITY;
    for r in 0..rows {
        for c in 0..cols {
            let a = p(r, c);
            if c + 1 < cols {
                let b = p(r, c + 1);
                best = best.min(((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt());
            }
            if r + 1 < rows {
                let b = p(r + 1, c);
                best = best.min(((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt());
            }
        }
    }
    best
}

/// Half-size of the `cornerSubPix` window (`--subpix-window`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SubPixWindow {
    /// A quarter of the smallest corner spacing of the view, 2..=11 px: the window stays
    /// well inside the squares around the corner, away from the neighbouring corners.
    Auto,
    /// A fixed half-size in pixels (OpenCV's samples use 11, i.e. a 23 x 23 window).
    Fixed(u32),
}

/// Fraction of the smallest corner spacing used as the automatic window half-size.
pub const SUBPIX_AUTO_FRACTION: f32 = 0.25;

impl SubPixWindow {
    /// The half-size for a view whose neighbouring corners are `spacing_px` apart.
    pub fn half_size(&self, spacing_px: f32) -> i32 {
        match *self {
            SubPixWindow::Auto => ((spacing_px * SUBPIX_AUTO_FRACTION).round() as i32).clamp(2, 11),
            SubPixWindow::Fixed(h) => h.max(1) as i32,
        }
    }
}

/// Refine classic corners with `cornerSubPix` on the full-size grey image.
fn refine(
    grey: &Mat,
    corners: &mut Vector<Point2f>,
    board: &Board,
    window: SubPixWindow,
) -> Result<(), CalibError> {
    let spacing_px = min_corner_spacing(corners, board);
    if let SubPixWindow::Fixed(h) = window {
        // A window reaching the neighbouring corners pulls each corner towards them (and one
        // larger than the image is an OpenCV assertion): it must stay inside its squares.
        if h as f32 >= spacing_px {
            return Err(CalibError::Setting {
                name: "--subpix-window".into(),
                message: format!(
                    "{h} px reaches the neighbouring corners: they are {spacing_px:.1} px apart in a view, and the half-size must be smaller ({:.0} px at most here); use 0 for a quarter of the spacing",
                    spacing_px.ceil() - 1.0
                ),
            });
        }
    }
    let half = window.half_size(spacing_px);
    let criteria = super::solve::criteria(30, 0.001)?;
    imgproc::corner_sub_pix(grey, corners, Size::new(half, half), Size::new(-1, -1), criteria)
        .cv_context(|| "cornerSubPix".into())?;
    Ok(())
}

fn equalise(grey: &Mat) -> Result<Mat, CalibError> {
    let mut clahe = imgproc::create_clahe(3.0, Size::new(8, 8)).cv_context(|| "creating CLAHE".into())?;
    let mut out = Mat::default();
    clahe.apply(grey, &mut out).cv_context(|| "CLAHE".into())?;
    Ok(out)
}

fn rescale(grey: &Mat, scale: f64) -> Result<Mat, CalibError> {
    let mut out = Mat::default();
    let interp = if scale < 1.0 {
        imgproc::INTER_AREA
    } else {
        imgproc::INTER_LINEAR
    };
    imgproc::resize(grey, &mut out, Size::default(), scale, scale, interp)
        .cv_context(|| "resizing for the second scale".into())?;
    Ok(out)
}

/// One detector on one grey image, in this process: the whole board or `None`.
pub(super) fn find_board(
    image: &Mat,
    cols: u32,
    rows: u32,
    method: Method,
) -> opencv::Result<Option<Vector<Point2f>>> {
    let mut corners = Vector::<Point2f>::new();
    let pattern = Size::new(cols as i32, rows as i32);
    let found = match method {
        Method::Classic => calib3d::find_chessboard_corners(
            image,
            pattern,
            &mut corners,
            calib3d::CALIB_CB_ADAPTIVE_THRESH | calib3d::CALIB_CB_NORMALIZE_IMAGE,
        )?,
        Method::Sb => calib3d::find_chessboard_corners_sb(
            image,
            pattern,
            &mut corners,
            calib3d::CALIB_CB_NORMALIZE_IMAGE | calib3d::CALIB_CB_EXHAUSTIVE,
        )?,
        Method::Circles | Method::Acircles => {
            let flags = if method == Method::Circles {
                calib3d::CALIB_CB_SYMMETRIC_GRID
            } else {
                calib3d::CALIB_CB_ASYMMETRIC_GRID
            };
            let blobs = blob_detector(image, cols * rows)?;
            calib3d::find_circles_grid(image, pattern, &mut corners, flags, Some(&blobs))?
        }
    };
    Ok((found && corners.len() == (cols * rows) as usize).then_some(corners))
}

/// Blob centres found at two threshold levels closer than this are one circle (OpenCV's
/// `minDistBetweenBlobs`, default 10 px): see [`blob_detector`].
pub const BLOB_MIN_DIST_PX: f32 = 1.0;

/// OpenCV's blob detector for dark circles. Its default upper size limit (5000 px², a
/// circle of 80 px) misses close views of a printed grid, and no limit lets a dark patch of
/// the background stand in for a circle the detector missed (11-18 px off in rendered
/// views): each of the `count` circles covers less than `1 / count` of the image.
///
/// The detector thresholds the image at many levels and averages, per blob, the centres
/// it finds at each level; a centre joins a blob found at another level when it lies within
/// [`BLOB_MIN_DIST_PX`] of it or within either radius. OpenCV's default distance, 10 px,
/// joins neighbouring circles less than 10 px apart (a tilted or distant grid), so one
/// circle's centre is averaged with its neighbour's: 2-4 px off on rendered views, enough
/// to move the focal lengths by 0.1 %. The radii keep one circle's levels together.
fn blob_detector(
    image: &Mat,
    count: u32,
) -> opencv::Result<opencv::core::Ptr<opencv::features2d::Feature2D>> {
    let mut params = opencv::features2d::SimpleBlobDetector_Params::default()?;
    params.min_area = 10.0;
    params.min_dist_between_blobs = BLOB_MIN_DIST_PX;
    params.max_area = (f64::from(image.cols()) * f64::from(image.rows()) / f64::from(count.max(1))) as f32;
    Ok(opencv::features2d::SimpleBlobDetector::create(params)?.into())
}

/// One attempt, in a budgeted worker when there is a pool.
fn find(image: &Mat, board: &Board, method: Method, pool: Option<&Pool>) -> Result<Outcome, CalibError> {
    let Some(pool) = pool else {
        let found = find_board(image, board.cols, board.rows, method).cv_context(|| match method {
            Method::Classic => "findChessboardCorners".into(),
            Method::Sb => "findChessboardCornersSB".into(),
            Method::Circles | Method::Acircles => "findCirclesGrid".into(),
        })?;
        return Ok(found.map_or(Outcome::NotFound, Outcome::Found));
    };
    let outcome = pool.find(image, board.cols, board.rows, method)?;
    // Check the worker's answer as the in-process path does.
    Ok(match outcome {
        Outcome::Found(c) if c.len() != board.corner_count() => Outcome::Failed(format!(
            "the worker returned {} corners for {} expected",
            c.len(),
            board.corner_count()
        )),
        other => other,
    })
}

/// Find the board in one grey image, trying harder as described in the module docs.
/// `Err(String)` of the inner result says which attempts failed.
pub fn detect(
    grey: &Mat,
    board: &Board,
    detector: Detector,
    window: SubPixWindow,
    pool: Option<&Pool>,
) -> Result<Detection, CalibError> {
    if board.target == Target::Charuco {
        return detect_charuco(grey, board);
    }
    let scale = second_scale(grey.size().cv_context(|| "image size".into())?);
    let mut equalised: Option<Mat> = None;
    let mut scaled: Option<Mat> = None;
    let mut tried = Vec::new();
    // A detector that ran out of its budget on an image is not run again on another copy of
    // it: its search follows the board's squares, which every copy has.
    let mut out_of_budget: Vec<Method> = Vec::new();
    let circles = board.target != Target::Chessboard;
    for (method, prep) in attempts(board, detector, scale) {
        let name = label(method, prep, scale);
        if out_of_budget.contains(&method) {
            tried.push(format!("{name} skipped"));
            continue;
        }
        let image = match prep {
            Prep::Plain => grey,
            Prep::Equalised => {
                if equalised.is_none() {
                    equalised = Some(equalise(grey)?);
                }
                equalised.as_ref().unwrap_or(grey)
            }
            Prep::Scaled => {
                if scaled.is_none() {
                    scaled = Some(rescale(grey, scale)?);
                }
                scaled.as_ref().unwrap_or(grey)
            }
        };
        let mut corners = match find(image, board, method, pool)? {
            Outcome::Found(corners) => corners,
            Outcome::NotFound => {
                tried.push(name);
                continue;
            }
            Outcome::OutOfBudget => {
                out_of_budget.push(method);
                let s = pool.map_or(0.0, |p| p.per_attempt().as_secs_f64());
                tried.push(format!("{name} out of its {s} s time budget"));
                continue;
            }
            Outcome::Failed(why) => {
                tried.push(format!("{name} failed: {why}"));
                continue;
            }
        };
        // Refine where the squares are largest: in the image the corners were found in
        // (full size, or the enlarged copy); corners found at half size are refined at
        // full size. SB's corners on the enlarged copy are kept as found: refining them
        // on the interpolated image moved them away from the truth in our tests.
        // Circle centres (blob centroids) are sub-pixel already: no cornerSubPix.
        let downscaled = prep == Prep::Scaled && scale < 1.0;
        let sb_upscaled = method == Method::Sb && prep == Prep::Scaled && scale > 1.0;
        if !downscaled && !sb_upscaled && !circles {
            refine(image, &mut corners, board, window)?;
        }
        if prep == Prep::Scaled {
            // Pixel centres: x_full = (x_scaled + 0.5) / s - 0.5.
            let s = scale as f32;
            corners = corners
                .iter()
                .map(|p| Point2f::new((p.x + 0.5) / s - 0.5, (p.y + 0.5) / s - 0.5))
                .collect();
            if downscaled && !circles {
                refine(grey, &mut corners, board, window)?;
            }
        }
        return Ok(Ok(Found {
            corners,
            ids: None,
            method: name,
        }));
    }
    Ok(Err(format!(
        "no {board} board found (tried {})",
        tried.join(", ")
    )))
}

/// Fewest ChArUco corners a view must show (in one image, and in both images of a pair).
pub const MIN_CHARUCO_CORNERS: usize = 6;

/// ChArUco: markers, then the corners between them, on the image as is and, when that shows
/// fewer than [`MIN_CHARUCO_CORNERS`], after contrast equalisation (the attempt with more
/// corners is kept). Marker detection is bounded in time: it runs in this process.
fn detect_charuco(grey: &Mat, board: &Board) -> Result<Detection, CalibError> {
    let spec = board.charuco_spec();
    let mut tried = Vec::new();
    let mut best: Option<(charuco::CharucoDetection, &str)> = None;
    for name in ["charuco", "charuco+equalised"] {
        let found = if name == "charuco" {
            charuco::detect(grey, &spec)?
        } else {
            charuco::detect(&equalise(grey)?, &spec)?
        };
        tried.push(format!(
            "{name}: {} markers, {} corners",
            found.markers,
            found.ids.len()
        ));
        if best.as_ref().is_none_or(|(b, _)| found.ids.len() > b.ids.len()) {
            best = Some((found, name));
        }
        if best
            .as_ref()
            .is_some_and(|(b, _)| b.ids.len() >= MIN_CHARUCO_CORNERS)
        {
            break;
        }
    }
    Ok(match best {
        Some((d, name)) if d.ids.len() >= MIN_CHARUCO_CORNERS => Ok(Found {
            corners: d.corners,
            ids: Some(d.ids),
            method: name.to_owned(),
        }),
        _ => Err(format!(
            "fewer than {MIN_CHARUCO_CORNERS} ChArUco corners of the {board} board ({}) found ({})",
            spec.dictionary,
            tried.join(", ")
        )),
    })
}

/// Ids (ascending), left corners and right corners of the ChArUco corners seen in both images.
pub type CommonCorners = (Vec<i32>, Vector<Point2f>, Vector<Point2f>);

/// The ChArUco corners seen in both images of a pair: left and right corners of the common
/// ids, and those ids (ascending). `Err` says why the pair cannot be used: fewer than
/// [`MIN_CHARUCO_CORNERS`] common corners, or fewer than two of them off the grid line that
/// holds most of them (a row, column or diagonal: no homography, so no pose, from them).
pub fn common_charuco(left: &Found, right: &Found, board: &Board) -> Result<CommonCorners, String> {
    let (Some(li), Some(ri)) = (&left.ids, &right.ids) else {
        return Err("no ChArUco corner ids".into());
    };
    let right_of: std::collections::HashMap<i32, Point2f> =
        ri.iter().copied().zip(right.corners.iter()).collect();
    let (mut ids, mut l, mut r) = (Vec::new(), Vector::new(), Vector::new());
    for (&id, p) in li.iter().zip(left.corners.iter()) {
        if let Some(&q) = right_of.get(&id) {
            ids.push(id);
            l.push(p);
            r.push(q);
        }
    }
    if ids.len() < MIN_CHARUCO_CORNERS {
        return Err(format!(
            "{} ChArUco corners seen in both images ({} left, {} right), fewer than {MIN_CHARUCO_CORNERS}",
            ids.len(),
            li.len(),
            ri.len()
        ));
    }
    let grid: Vec<(i64, i64)> = ids
        .iter()
        .map(|&id| {
            (
                i64::from(id) % i64::from(board.cols),
                i64::from(id) / i64::from(board.cols),
            )
        })
        .collect();
    let on_line = most_on_one_line(&grid);
    if on_line + 2 > grid.len() {
        return Err(format!(
            "the {} ChArUco corners seen in both images lie on one line of the board ({on_line} of them): they fix no pose",
            grid.len()
        ));
    }
    Ok((ids, l, r))
}

/// The largest number of grid points on one straight line.
fn most_on_one_line(points: &[(i64, i64)]) -> usize {
    let mut best = points.len().min(2);
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            let (dx, dy) = (b.0 - a.0, b.1 - a.1);
            let n = points
                .iter()
                .filter(|p| (p.0 - a.0) * dy - (p.1 - a.1) * dx == 0)
                .count();
            best = best.max(n);
        }
    }
    best
}

/// Put the right corners in the same order as the left ones: a chessboard with one even and
/// one odd side count may be reported rotated by 180 degrees in one image, which reverses
/// the corner list. The left and right views of a rig see the board with a similar
/// in-plane direction, so the first-to-last corner vectors must point the same way.
pub fn match_order(left: &Vector<Point2f>, right: &Vector<Point2f>) -> Vector<Point2f> {
    let span = |v: &Vector<Point2f>| {
        let a = v.get(0).unwrap_or_default();
        let b = v.get(v.len().saturating_sub(1)).unwrap_or_default();
        (b.x - a.x, b.y - a.y)
    };
    let (l, r) = (span(left), span(right));
    if l.0 * r.0 + l.1 * r.1 < 0.0 {
        right.iter().rev().collect()
    } else {
        right.clone()
    }
}

/// Quick check of other board sizes on one image, for the "no board anywhere" message: the
/// usual mistake is to count squares instead of inner corners.
pub fn guess_board_size(grey: &Mat, board: &Board, pool: Option<&Pool>) -> Option<(u32, u32)> {
    if board.target == Target::Charuco {
        // Any part of a ChArUco board is found: another size is not the usual mistake.
        return None;
    }
    let candidates = [
        (board.cols.saturating_sub(1), board.rows.saturating_sub(1)),
        (board.rows, board.cols),
        (board.cols + 1, board.rows + 1),
    ];
    candidates
        .into_iter()
        .filter(|&(c, r)| c >= 2 && r >= 2)
        .find(|&(c, r)| {
            let b = Board {
                cols: c,
                rows: r,
                ..*board
            };
            // The robust detector of the target: SB for a chessboard.
            let method = attempts(board, Detector::Sb, 1.0)[0].0;
            matches!(find(grey, &b, method, pool), Ok(Outcome::Found(_)))
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn board_size_parses_inner_corners() {
        assert_eq!(Board::parse_size("9x6"), Ok((9, 6)));
        assert_eq!(Board::parse_size("11X8"), Ok((11, 8)));
        assert!(Board::parse_size("9").is_err());
        assert!(Board::parse_size("1x6").is_err());
        assert!(Board::parse_size("ax6").is_err());
    }

    #[test]
    fn charuco_corners_on_one_line_fix_no_pose() {
        let row: Vec<(i64, i64)> = (0..8).map(|c| (c, 2)).collect();
        assert_eq!(most_on_one_line(&row), 8);
        let mut diag: Vec<(i64, i64)> = (0..6).map(|i| (i, i)).collect();
        diag.push((0, 3));
        assert_eq!(most_on_one_line(&diag), 6);
        let block: Vec<(i64, i64)> = (0..3).flat_map(|r| (0..3).map(move |c| (c, r))).collect();
        assert_eq!(most_on_one_line(&block), 3);
    }

    #[test]
    fn reversed_right_corners_are_put_back_in_left_order() {
        let left: Vector<Point2f> = (0..6).map(|i| Point2f::new(i as f32 * 10.0, 5.0)).collect();
        let right_rev: Vector<Point2f> = (0..6)
            .rev()
            .map(|i| Point2f::new(i as f32 * 10.0 - 30.0, 5.0))
            .collect();
        let fixed = match_order(&left, &right_rev);
        assert!(fixed.get(0).unwrap().x < fixed.get(5).unwrap().x);
        let same = match_order(&left, &fixed);
        assert_eq!(same.to_vec(), fixed.to_vec());
    }
}
