//! Stereo chessboard calibration sets: a board of any inner-corner count and square size at
//! varied poses, seen by two cameras with given intrinsics, distortion and extrinsics.
//!
//! Board frame: origin at the first inner corner, `x` along the `cols` direction, `y` along
//! the `rows` direction, `z = x cross y` pointing away from a camera that faces the board's
//! printed side. Inner corner `(c, r)` (index `r * cols + c`, OpenCV's object-point order)
//! is at `(c * square_mm, r * square_mm, 0)`. The checkered area spans one square beyond the
//! inner corners on every side and is surrounded by a white margin (`margin_squares`),
//! the quiet zone `findChessboardCorners` needs. Poses are `r_left_board`, `t_left_board_mm`:
//! board-frame points into the left camera frame.
//!
//! `pattern` draws circle grids instead of squares, with the point conventions of OpenCV's
//! `findCirclesGrid` (and of `stereo-calib board`): `circles`, centre `(c, r)` at
//! `(c s, r s)`, diameter 0.4 s; `acircles`, centre `(c, r)` at `((2c + r mod 2) s, r s)`,
//! diameter 0.8 s (`s = square_mm`; the ratios are `stereo_cv::circle_grid`'s, shared with
//! the printed sheet and the calibration). `corners.csv` then holds the true circle centres.
//!
//! `charuco` draws a ChArUco board of `(cols + 1) x (rows + 1)` squares with the markers of
//! `dictionary` (`marker_ratio` of the square side), laid out as OpenCV's
//! `CharucoBoard::create` and `stereo-calib board` do (`stereo_cv::charuco`). Its board frame
//! is the print frame of that module: origin at the top-left corner of the checkered area as
//! printed, `x` right, `y` down (`z` away from a camera facing the printed side, as above);
//! inner corner `(c, r)` is OpenCV's ChArUco corner `r * cols + c`, and `corners.csv` lists
//! the corners by that id. `cut_views_pct` makes that share of the views cut by an image
//! border (at least one inner corner outside the left or the right image), the others whole.

use std::path::Path;

use calib_io::filestorage::Dialect;
use camera_model::{Calibration, CameraModel, Distortion, ImageSize, Intrinsics, StereoRig};
use nalgebra::{Matrix3, Point2, Point3, Rotation3, Vector3};
use opencv::core::Mat;
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use stereo_cv::charuco::{CharucoLayout, CharucoSpec, Dictionary};

use crate::geom::{rotation, Ray, Shape};
use crate::render::{ensure_dir, progress, render, write_png, RayTable, Sensor};
use crate::rig::{check_size, rig_views};
use crate::SynthError;

/// Intrinsics and distortion of one camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraParams {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// OpenCV order `k1 k2 p1 p2 [k3 ...]` (0, 4, 5, 8, 12 or 14 coefficients).
    pub distortion: Vec<f64>,
}

impl CameraParams {
    fn model(&self, size: ImageSize, key: &str) -> Result<CameraModel, SynthError> {
        let k = Intrinsics::new(self.fx, self.fy, self.cx, self.cy)
            .map_err(|e| SynthError::param(key, e.to_string()))?;
        let d =
            Distortion::new(self.distortion.clone()).map_err(|e| SynthError::param(key, e.to_string()))?;
        Ok(CameraModel::new(size, k, d))
    }
}

/// What is printed on the board.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Pattern {
    /// Black and white squares; points are the inner corners.
    #[default]
    Chessboard,
    /// A symmetric grid of black circles; points are the centres.
    Circles,
    /// OpenCV's asymmetric circle grid; points are the centres.
    Acircles,
    /// A ChArUco board (a chessboard with ArUco markers in its white squares); points are
    /// the inner corners.
    Charuco,
}

/// Parameters of a chessboard calibration set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChessboardScene {
    /// Inner corners per row (along the board's x axis).
    pub cols: u32,
    /// Inner corners per column (along the board's y axis).
    pub rows: u32,
    pub square_mm: f64,
    /// Squares, circles or a ChArUco board.
    pub pattern: Pattern,
    /// ChArUco: marker side as a fraction of the square side.
    pub marker_ratio: f64,
    /// ChArUco: OpenCV's name of the ArUco dictionary (`DICT_5X5_100`).
    pub dictionary: String,
    /// Width of the white border around the checkered area, in squares.
    pub margin_squares: f64,
    pub views: usize,
    pub width: u32,
    pub height: u32,
    pub left: CameraParams,
    pub right: CameraParams,
    /// Rotation vector (Rodrigues, degrees) of `r_right_left` (OpenCV's `R`).
    pub rotation_deg: [f64; 3],
    /// `t_right_left_mm` (OpenCV's `T`): the left camera's origin in the right frame.
    pub translation_mm: [f64; 3],
    /// Board distance range (left camera, board centre depth), mm.
    pub min_distance_mm: f64,
    pub max_distance_mm: f64,
    /// Largest tilt of the board away from facing the camera, degrees.
    pub max_tilt_deg: f64,
    /// Keep views where part of the board lies outside an image (default: reject and draw
    /// another pose).
    pub keep_partial: bool,
    /// Share of the views (%) whose board is cut by an image border, spread evenly over the
    /// set; the others show the whole board. Implies `keep_partial`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cut_views_pct: Option<f64>,
    /// Samples per pixel side.
    pub supersample: usize,
    pub sensor: Sensor,
}

impl Default for ChessboardScene {
    fn default() -> Self {
        Self {
            cols: 9,
            rows: 6,
            square_mm: 25.0,
            pattern: Pattern::Chessboard,
            marker_ratio: stereo_cv::charuco::DEFAULT_MARKER_RATIO,
            dictionary: stereo_cv::charuco::Dictionary::DEFAULT.to_string(),
            margin_squares: 1.0,
            views: 15,
            width: 640,
            height: 480,
            left: CameraParams {
                fx: 520.0,
                fy: 518.5,
                cx: 322.3,
                cy: 242.1,
                distortion: vec![-0.22, 0.08, 0.0008, -0.0005, 0.0],
            },
            right: CameraParams {
                fx: 515.2,
                fy: 514.0,
                cx: 316.8,
                cy: 238.4,
                distortion: vec![-0.18, 0.05, -0.0006, 0.0004, 0.0],
            },
            rotation_deg: [0.4, -1.1, 0.3],
            translation_mm: [-60.0, 0.6, 0.9],
            min_distance_mm: 300.0,
            max_distance_mm: 700.0,
            max_tilt_deg: 45.0,
            keep_partial: false,
            cut_views_pct: None,
            supersample: 4,
            sensor: Sensor::default(),
        }
    }
}

impl ChessboardScene {
    pub fn check(&self) -> Result<(), SynthError> {
        check_size(self.width, self.height)?;
        if self.cols < 2 || self.rows < 2 || self.cols > 100 || self.rows > 100 {
            return Err(SynthError::param(
                "cols/rows",
                format!(
                    "inner corners must be in 2..=100, got {}x{}",
                    self.cols, self.rows
                ),
            ));
        }
        if !(self.square_mm.is_finite() && self.square_mm > 0.0) {
            return Err(SynthError::param(
                "square_mm",
                format!("must be > 0, got {}", self.square_mm),
            ));
        }
        if !(0.5..=10.0).contains(&self.margin_squares) {
            return Err(SynthError::param(
                "margin_squares",
                format!("must be in 0.5..=10, got {}", self.margin_squares),
            ));
        }
        if self.views == 0 || self.views > 999 {
            return Err(SynthError::param(
                "views",
                format!("must be in 1..=999, got {}", self.views),
            ));
        }
        if !(self.min_distance_mm > 0.0 && self.max_distance_mm > self.min_distance_mm) {
            return Err(SynthError::param(
                "min_distance_mm/max_distance_mm",
                format!(
                    "need 0 < min < max, got {}..{}",
                    self.min_distance_mm, self.max_distance_mm
                ),
            ));
        }
        if !(0.0..=70.0).contains(&self.max_tilt_deg) {
            return Err(SynthError::param(
                "max_tilt_deg",
                format!("must be in 0..=70, got {}", self.max_tilt_deg),
            ));
        }
        if self.pattern == Pattern::Charuco {
            self.charuco_spec()?
                .check()
                .map_err(|m| SynthError::param("cols/rows/square_mm/marker_ratio/dictionary", m))?;
        }
        if let Some(p) = self.cut_views_pct {
            if !(0.0..=100.0).contains(&p) {
                return Err(SynthError::param(
                    "cut_views_pct",
                    format!("must be in 0..=100, got {p}"),
                ));
            }
        }
        if !(1..=8).contains(&self.supersample) {
            return Err(SynthError::param(
                "supersample",
                format!("must be in 1..=8, got {}", self.supersample),
            ));
        }
        self.sensor.check()
    }

    /// The stereo rig these parameters describe.
    pub fn rig(&self) -> Result<StereoRig, SynthError> {
        let size = check_size(self.width, self.height)?;
        let rv = Vector3::from(self.rotation_deg).map(f64::to_radians);
        Ok(StereoRig {
            left: self.left.model(size, "left")?,
            right: self.right.model(size, "right")?,
            r_right_left: Rotation3::from_scaled_axis(rv).into_inner(),
            t_right_left_mm: Vector3::from(self.translation_mm),
        })
    }

    /// The ChArUco board these parameters describe.
    pub fn charuco_spec(&self) -> Result<CharucoSpec, SynthError> {
        let dictionary: Dictionary = self
            .dictionary
            .parse()
            .map_err(|m| SynthError::param("dictionary", m))?;
        Ok(CharucoSpec::new(
            self.cols,
            self.rows,
            self.square_mm,
            self.marker_ratio,
            dictionary,
        ))
    }

    /// Board-frame positions of the inner corners (or circle centres), in OpenCV's order
    /// (row by row; ChArUco: by corner id).
    pub fn object_points(&self) -> Result<Vec<Point3<f64>>, SynthError> {
        if self.pattern == Pattern::Charuco {
            let layout = self.charuco_spec()?.layout()?;
            return Ok(layout
                .corners_mm
                .iter()
                .map(|&(x, y)| Point3::new(x, y, 0.0))
                .collect());
        }
        Ok((0..self.rows)
            .flat_map(|r| (0..self.cols).map(move |c| self.point(c, r)))
            .collect())
    }

    /// Board-frame position of point `(c, r)`.
    fn point(&self, c: u32, r: u32) -> Point3<f64> {
        let s = self.square_mm;
        let x = match self.pattern {
            Pattern::Chessboard | Pattern::Circles | Pattern::Charuco => f64::from(c) * s,
            Pattern::Acircles => f64::from(2 * c + r % 2) * s,
        };
        Point3::new(x, f64::from(r) * s, 0.0)
    }

    /// Whether board-frame `(x, y)` (inside the patterned area) is black.
    fn is_black(&self, x: f64, y: f64, checker: &[f64; 4], charuco: Option<&CharucoLayout>) -> bool {
        let s = self.square_mm;
        if let Some(layout) = charuco {
            return layout.is_black(x, y);
        }
        match self.pattern {
            Pattern::Chessboard => {
                let i = ((x - checker[0]) / s).floor() as i64;
                let j = ((y - checker[1]) / s).floor() as i64;
                (i + j) % 2 == 0
            }
            Pattern::Circles | Pattern::Acircles | Pattern::Charuco => {
                let radius = 0.5 * stereo_cv::circle_grid::diameter(self.pattern == Pattern::Acircles, s);
                let r0 = (y / s).round() as i64;
                (r0 - 1..=r0 + 1)
                    .filter(|&r| r >= 0 && r < i64::from(self.rows))
                    .any(|r| {
                        let shift = if self.pattern == Pattern::Acircles {
                            (r % 2) as f64
                        } else {
                            0.0
                        };
                        let step = if self.pattern == Pattern::Acircles {
                            2.0
                        } else {
                            1.0
                        };
                        let c0 = ((x / s - shift) / step).round() as i64;
                        (c0 - 1..=c0 + 1)
                            .filter(|&c| c >= 0 && c < i64::from(self.cols))
                            .any(|c| {
                                let p = self.point(c as u32, r as u32);
                                (p.x - x).powi(2) + (p.y - y).powi(2) <= radius * radius
                            })
                    })
            }
        }
    }

    /// Corners of the checkered area and of the white margin (board frame), x0, y0, x1, y1.
    fn extents(&self) -> ([f64; 4], [f64; 4]) {
        let s = self.square_mm;
        let width = match self.pattern {
            Pattern::Chessboard | Pattern::Circles => f64::from(self.cols) * s,
            Pattern::Acircles => f64::from(2 * self.cols) * s,
            // The print frame starts at the checkered area's corner.
            Pattern::Charuco => f64::from(self.cols + 1) * s,
        };
        let checker = if self.pattern == Pattern::Charuco {
            [0.0, 0.0, width, f64::from(self.rows + 1) * s]
        } else {
            [-s, -s, width, f64::from(self.rows) * s]
        };
        let m = self.margin_squares * s;
        (
            checker,
            [checker[0] - m, checker[1] - m, checker[2] + m, checker[3] + m],
        )
    }
}

/// One rendered view of the set.
#[derive(Debug)]
pub struct BoardView {
    /// Board frame into left camera frame.
    pub r_left_board: Matrix3<f64>,
    pub t_left_board_mm: Vector3<f64>,
    /// Grey 8-bit images.
    pub left: Mat,
    pub right: Mat,
    /// True (distorted) pixel of every inner corner, OpenCV order; `None` when outside.
    pub corners_left: Vec<Option<Point2<f64>>>,
    pub corners_right: Vec<Option<Point2<f64>>>,
    /// True when part of the board (margin included) leaves an image.
    pub partial: bool,
    /// True when an inner corner lies outside the left or the right image.
    pub cut: bool,
}

/// A rendered calibration set and its truth.
#[derive(Debug)]
pub struct ChessboardSet {
    pub scene: ChessboardScene,
    pub rig: StereoRig,
    pub views: Vec<BoardView>,
}

/// Projections of board points into a camera; `None` when behind or outside the image
/// (`margin_px` from the border).
fn project_all(cam: &CameraModel, pts_cam: &[Point3<f64>], margin_px: f64) -> Vec<Option<Point2<f64>>> {
    pts_cam
        .iter()
        .map(|p| {
            cam.project(p).ok().filter(|q| {
                q.x >= margin_px - 0.5
                    && q.y >= margin_px - 0.5
                    && q.x <= f64::from(cam.size.width) - 0.5 - margin_px
                    && q.y <= f64::from(cam.size.height) - 0.5 - margin_px
            })
        })
        .collect()
}

fn outline(ext: &[f64; 4], per_side: usize) -> Vec<Point3<f64>> {
    let mut pts = Vec::new();
    for i in 0..per_side {
        let t = i as f64 / per_side as f64;
        let x = ext[0] + (ext[2] - ext[0]) * t;
        let y = ext[1] + (ext[3] - ext[1]) * t;
        pts.extend([
            Point3::new(x, ext[1], 0.0),
            Point3::new(ext[2] - (x - ext[0]), ext[3], 0.0),
            Point3::new(ext[0], ext[3] - (y - ext[1]), 0.0),
            Point3::new(ext[2], y, 0.0),
        ]);
    }
    pts
}

/// What a drawn pose must show.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Want {
    /// The whole board and its margin in both images.
    Whole,
    /// Anything with a corner in each image (`keep_partial`).
    Any,
    /// An inner corner outside an image, and at least a third of the corners inside both.
    Cut,
}

/// Share of the inner corners a cut view keeps inside both images.
const CUT_MIN_INSIDE: f64 = 1.0 / 3.0;

/// Draw a board pose; returns it with whether it is partial and whether it is cut, or
/// `None` when it must be rejected.
fn draw_pose(
    s: &ChessboardScene,
    rig: &StereoRig,
    points: &[Point3<f64>],
    want: Want,
    rng: &mut ChaCha8Rng,
) -> Option<(Matrix3<f64>, Vector3<f64>, bool, bool)> {
    let (checker, margin) = s.extents();
    let tilt = s.max_tilt_deg.to_radians();
    let dir = rng.gen_range(0.0..std::f64::consts::TAU);
    let amount = tilt * rng.gen_range(0.0f64..1.0).sqrt();
    let r = rotation(&Vector3::new(dir.cos(), dir.sin(), 0.0), amount)
        * rotation(&Vector3::z(), rng.gen_range(-20.0f64..20.0).to_radians());
    let z = rng.gen_range(s.min_distance_mm..s.max_distance_mm);
    let k = &rig.left.intrinsics;
    let spread = if want == Want::Whole { 0.4 } else { 0.65 };
    let u = k.cx + rng.gen_range(-spread..spread) * f64::from(s.width);
    let v = k.cy + rng.gen_range(-spread..spread) * f64::from(s.height);
    let centre_cam = Vector3::new((u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z);
    let centre_board = Vector3::new(
        (checker[0] + checker[2]) / 2.0,
        (checker[1] + checker[3]) / 2.0,
        0.0,
    );
    let t = centre_cam - r * centre_board;
    let mut boundary = outline(&margin, 24);
    boundary.extend(outline(&checker, 24));
    let to_left = |pts: &[Point3<f64>]| -> Vec<Point3<f64>> {
        pts.iter().map(|p| Point3::from(r * p.coords + t)).collect()
    };
    let boundary_left = to_left(&boundary);
    let corners_left = to_left(points);
    let mut partial = false;
    let mut any_corner = true;
    let mut inside_both = vec![true; points.len()];
    for right in [false, true] {
        let cam = if right { &rig.right } else { &rig.left };
        let to_cam = |p: &Point3<f64>| if right { rig.left_to_right(p) } else { *p };
        let cam_pts: Vec<Point3<f64>> = boundary_left.iter().map(to_cam).collect();
        if cam_pts.iter().any(|p| p.z <= 1.0) {
            return None;
        }
        partial |= project_all(cam, &cam_pts, 2.0).iter().any(Option::is_none);
        let corners: Vec<Point3<f64>> = corners_left.iter().map(to_cam).collect();
        let seen = project_all(cam, &corners, 2.0);
        any_corner &= seen.iter().any(Option::is_some);
        for (inside, p) in inside_both.iter_mut().zip(&seen) {
            *inside &= p.is_some();
        }
    }
    let inside = inside_both.iter().filter(|&&b| b).count();
    let cut = inside < points.len();
    let keep = match want {
        Want::Whole => !partial,
        Want::Any => true,
        Want::Cut => cut && inside as f64 >= CUT_MIN_INSIDE * points.len() as f64,
    };
    (keep && any_corner).then_some((r, t, partial, cut))
}

const WHITE: f32 = 0.92;
const BLACK: f32 = 0.06;

/// Render a calibration set from `seed` (bit-for-bit reproducible).
pub fn render_chessboard(s: &ChessboardScene, seed: u64) -> Result<ChessboardSet, SynthError> {
    s.check()?;
    let rig = s.rig()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (left_view, right_view) = rig_views(&rig);
    let bar = progress(s.views as u64 + 2, "rays");
    let left_rays = RayTable::new(&rig.left, s.supersample)?;
    bar.inc(1);
    let right_rays = RayTable::new(&rig.right, s.supersample)?;
    bar.inc(1);
    bar.set_message("views");
    let (checker, margin) = s.extents();
    let charuco = match s.pattern {
        Pattern::Charuco => Some(s.charuco_spec()?.layout()?),
        _ => None,
    };
    let obj = s.object_points()?;
    let phase: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
    let wall = Shape::Plane {
        point: Vector3::new(0.0, 0.0, 3.0 * s.max_distance_mm),
        normal: Vector3::new(0.0, 0.0, -1.0),
    };
    let light = Vector3::new(-0.2, -0.3, -1.0).normalize();
    let mut views = Vec::with_capacity(s.views);
    const ATTEMPTS: usize = 5000;
    for index in 0..s.views {
        let want = match s.cut_views_pct {
            // Views 0, 1, ... are cut where the running count of cut views steps up.
            Some(pct) => {
                let cut_before = (index as f64 * pct / 100.0).floor();
                let cut_after = ((index + 1) as f64 * pct / 100.0).floor();
                if cut_after > cut_before {
                    Want::Cut
                } else {
                    Want::Whole
                }
            }
            None if s.keep_partial => Want::Any,
            None => Want::Whole,
        };
        let mut pose = None;
        for _ in 0..ATTEMPTS {
            pose = draw_pose(s, &rig, &obj, want, &mut rng);
            if pose.is_some() {
                break;
            }
        }
        let (r, t, partial, cut) = pose.ok_or_else(|| SynthError::Placement {
            what: format!("board view {}", index + 1),
            attempts: ATTEMPTS,
            hint: "the board does not fit in both images at these distances; raise min_distance_mm or use keep_partial"
                .into(),
        })?;
        let board_normal = r * Vector3::z();
        let board = Shape::Plane {
            point: t,
            normal: board_normal,
        };
        let shade = |ray: &Ray, _: usize| -> [f32; 3] {
            if let Some(h) = board.intersect(ray, f64::INFINITY) {
                let p = r.transpose() * (ray.origin + ray.dir * h.t - t);
                if p.x >= margin[0] && p.x <= margin[2] && p.y >= margin[1] && p.y <= margin[3] {
                    let in_checker =
                        p.x >= checker[0] && p.x < checker[2] && p.y >= checker[1] && p.y < checker[3];
                    let albedo = if in_checker {
                        if s.is_black(p.x, p.y, &checker, charuco.as_ref()) {
                            BLACK
                        } else {
                            WHITE
                        }
                    } else {
                        WHITE
                    };
                    let k = 0.75 + 0.25 * (board_normal.dot(&light)).abs() as f32;
                    let g = albedo * k;
                    return [g, g, g];
                }
            }
            match wall.intersect(ray, f64::INFINITY) {
                Some(h) => {
                    let p = ray.origin + ray.dir * h.t;
                    // A smooth, low-contrast wall (no texture that could look like corners).
                    let g = 0.42 + (0.06 * (p.x / 310.0 + phase).sin() * (p.y / 270.0).cos()) as f32;
                    [g, g * 0.97, g * 0.93]
                }
                None => [0.4, 0.4, 0.4],
            }
        };
        let grey = |img: Mat| -> Result<Mat, SynthError> {
            let mut g = Mat::default();
            opencv::imgproc::cvt_color_def(&img, &mut g, opencv::imgproc::COLOR_BGR2GRAY)?;
            Ok(g)
        };
        let view_seed = seed.wrapping_mul(1000).wrapping_add(index as u64);
        let left = grey(render(&left_view, &left_rays, shade).to_bgr8(&s.sensor, view_seed ^ 0x1EF7)?)?;
        let right = grey(render(&right_view, &right_rays, shade).to_bgr8(&s.sensor, view_seed ^ 0x6A17)?)?;
        let in_left: Vec<Point3<f64>> = obj.iter().map(|p| Point3::from(r * p.coords + t)).collect();
        let in_right: Vec<Point3<f64>> = in_left.iter().map(|p| rig.left_to_right(p)).collect();
        views.push(BoardView {
            r_left_board: r,
            t_left_board_mm: t,
            left,
            right,
            corners_left: project_all(&rig.left, &in_left, 0.0),
            corners_right: project_all(&rig.right, &in_right, 0.0),
            partial,
            cut,
        });
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(ChessboardSet {
        scene: s.clone(),
        rig,
        views,
    })
}

/// Rotation vector (OpenCV's Rodrigues form) of a rotation matrix.
pub fn rvec(r: &Matrix3<f64>) -> Vector3<f64> {
    Rotation3::from_matrix_unchecked(*r).scaled_axis()
}

/// Write a set: `left_NN.png`, `right_NN.png` (NN from 01), `truth.toml` (native
/// calibration with OpenCV's rectification, alpha 0), `truth.yml` (OpenCV FileStorage: M1
/// D1 M2 D2 R T, board_cols, board_rows, square_mm, image_width, image_height, and
/// board_poses: one row `rx ry rz tx ty tz` per view, board frame -> left camera frame, mm),
/// `board_poses.csv`, `corners.csv` (true pixel of every inner corner) and `scene.toml`.
pub fn write_chessboard(dir: &Path, set: &ChessboardSet) -> Result<(), SynthError> {
    ensure_dir(dir)?;
    let digits = if set.views.len() >= 100 { 3 } else { 2 };
    for (i, v) in set.views.iter().enumerate() {
        write_png(&dir.join(format!("left_{:0digits$}.png", i + 1)), &v.left)?;
        write_png(&dir.join(format!("right_{:0digits$}.png", i + 1)), &v.right)?;
    }
    let rectification = stereo_cv::rectify::stereo_rectify(&set.rig, 0.0)?;
    let cal = Calibration {
        rig: set.rig.clone(),
        rectification: Some(rectification),
    };
    stereo_cv::io::write_atomic(&dir.join("truth.toml"), cal.to_toml_string().as_bytes())?;
    write_truth_yml(&dir.join("truth.yml"), set)?;
    let mut csv = String::from("view,file_left,file_right,rx,ry,rz,tx_mm,ty_mm,tz_mm,partial,cut\n");
    let mut corners = String::from("view,corner,col,row,u_left,v_left,u_right,v_right\n");
    let fmt = |p: &Option<Point2<f64>>| {
        p.map_or((String::new(), String::new()), |q| {
            (format!("{:.6}", q.x), format!("{:.6}", q.y))
        })
    };
    for (i, v) in set.views.iter().enumerate() {
        let rv = rvec(&v.r_left_board);
        let t = v.t_left_board_mm;
        csv.push_str(&format!(
            "{n},left_{n:0digits$}.png,right_{n:0digits$}.png,{:.12},{:.12},{:.12},{:.9},{:.9},{:.9},{},{}\n",
            rv.x,
            rv.y,
            rv.z,
            t.x,
            t.y,
            t.z,
            u8::from(v.partial),
            u8::from(v.cut),
            n = i + 1
        ));
        for (k, (l, r)) in v.corners_left.iter().zip(&v.corners_right).enumerate() {
            let (lu, lv) = fmt(l);
            let (ru, rv) = fmt(r);
            let cols = set.scene.cols as usize;
            corners.push_str(&format!(
                "{},{k},{},{},{lu},{lv},{ru},{rv}\n",
                i + 1,
                k % cols,
                k / cols
            ));
        }
    }
    stereo_cv::io::write_atomic(&dir.join("board_poses.csv"), csv.as_bytes())?;
    stereo_cv::io::write_atomic(&dir.join("corners.csv"), corners.as_bytes())?;
    let params = toml::to_string(&set.scene).map_err(|e| SynthError::param("scene", e.to_string()))?;
    stereo_cv::io::write_atomic(&dir.join("scene.toml"), params.as_bytes())?;
    Ok(())
}

fn write_truth_yml(path: &Path, set: &ChessboardSet) -> Result<(), SynthError> {
    let mut w = calib_io::opencv_yaml::rig_writer(&set.rig, Dialect::Yaml);
    w.int("board_cols", i64::from(set.scene.cols));
    w.int("board_rows", i64::from(set.scene.rows));
    w.real("square_mm", set.scene.square_mm);
    let poses: Vec<f64> = set
        .views
        .iter()
        .flat_map(|v| {
            let r = rvec(&v.r_left_board);
            let t = v.t_left_board_mm;
            [r.x, r.y, r.z, t.x, t.y, t.z]
        })
        .collect();
    w.matrix("board_poses", set.views.len(), 6, &poses);
    calib_io::write_atomic(path, w.finish().as_bytes()).map_err(|source| SynthError::Io {
        path: path.to_path_buf(),
        source,
    })
}
