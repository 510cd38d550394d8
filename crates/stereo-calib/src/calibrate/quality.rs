//! How good a calibration is: rectified row alignment, where the corners fell, pose
//! diversity, warnings and the verdict.
//!
//! # Coverage rule
//! Each image is cut into a 10 x 10 grid; a cell is covered when at least one corner of a
//! used view falls in it. Coverage is the covered fraction of cells. A warning is given
//! when coverage is below 60 % in either camera, naming the parts of the image (3 x 3
//! regions: top-left ... bottom-right) where fewer than a quarter of the cells are covered.
//!
//! # Pose diversity rule
//! The board normal of each view (from the left camera's board poses) is compared with
//! every other; when all normals lie within 15 degrees of each other, the views are too
//! similar to pin down focal length and distortion, and a warning says so. Fewer than 10
//! used pairs also give a warning.
//!
//! # Verdict rule
//! - **good**: stereo RMS < 0.5 px, rectified mean |dy| < 0.3 px, coverage >= 60 % in
//!   both cameras, >= 10 pairs used, and the poses are not too similar;
//! - **usable**: stereo RMS < 1 px, rectified mean |dy| < 0.6 px, coverage >= 35 %,
//!   >= 6 pairs used;
//! - **poor**: otherwise.
//!
//! The reason names every criterion that kept the result from the level above.

use camera_model::{ImageSize, Rectification, StereoRig};
use nalgebra::{Rotation3, Vector3};
use opencv::calib3d;
use opencv::core::{Point2f, Vector};
use serde::Serialize;
use stereo_cv::mat::{row_to_mat, to_mat};
use stereo_cv::CvContext;

use super::error::CalibError;
use super::solve::PairCorners;

/// Cells per side of the coverage grid.
pub const COVERAGE_GRID: usize = 10;
/// Coverage below this fraction gives a warning (and keeps the verdict from "good").
pub const COVERAGE_GOOD: f64 = 0.6;
/// Coverage below this fraction makes the verdict "poor".
pub const COVERAGE_USABLE: f64 = 0.35;
/// A 3 x 3 region with less than this fraction of covered cells is named as uncovered.
pub const REGION_UNCOVERED: f64 = 0.25;
/// Below this many used pairs: a warning (and no "good").
pub const PAIRS_GOOD: usize = 10;
/// Below this many used pairs: "poor".
pub const PAIRS_USABLE: usize = 6;
/// All board normals within this angle of each other: too similar.
pub const POSE_SPREAD_MIN_DEG: f64 = 15.0;
pub const RMS_GOOD_PX: f64 = 0.5;
pub const RMS_USABLE_PX: f64 = 1.0;
pub const DY_GOOD_PX: f64 = 0.3;
pub const DY_USABLE_PX: f64 = 0.6;

/// |y_left - y_right| of all corner pairs after rectification.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct RowAlignment {
    pub mean_px: f64,
    pub max_px: f64,
}

fn rectify_points(
    points: &Vector<Point2f>,
    cam: &camera_model::CameraModel,
    r: &nalgebra::Matrix3<f64>,
    p: &nalgebra::Matrix3x4<f64>,
) -> Result<Vector<Point2f>, CalibError> {
    let mut out = Vector::<Point2f>::new();
    let crit = super::solve::criteria(100, 1e-10)?;
    calib3d::undistort_points_iter(
        points,
        &mut out,
        &to_mat(&cam.intrinsics.matrix())?,
        &row_to_mat(cam.distortion.coeffs())?,
        &to_mat(r)?,
        &to_mat(p)?,
        crit,
    )
    .cv_context(|| "undistortPoints".into())?;
    Ok(out)
}

/// Rectify every corner of every used pair and measure the row misalignment.
pub fn row_alignment(
    pairs: &[PairCorners],
    rig: &StereoRig,
    rect: &Rectification,
) -> Result<RowAlignment, CalibError> {
    let (mut sum, mut max, mut n) = (0.0f64, 0.0f64, 0usize);
    for pair in pairs {
        let l = rectify_points(&pair.left, &rig.left, &rect.r_rect_left, &rect.p_left)?;
        let r = rectify_points(&pair.right, &rig.right, &rect.r_rect_right, &rect.p_right)?;
        for (a, b) in l.iter().zip(r.iter()) {
            let dy = f64::from((a.y - b.y).abs());
            sum += dy;
            max = max.max(dy);
            n += 1;
        }
    }
    if n == 0 {
        return Err(CalibError::Solve(
            "no corners to check the rectification with".into(),
        ));
    }
    Ok(RowAlignment {
        mean_px: sum / n as f64,
        max_px: max,
    })
}

/// Corner counts per grid cell of one camera.
#[derive(Debug, Clone, Serialize)]
pub struct Coverage {
    /// `counts[row][col]`, `COVERAGE_GRID` x `COVERAGE_GRID`.
    pub counts: Vec<Vec<u32>>,
    /// Fraction of cells with at least one corner.
    pub fraction: f64,
    /// 3 x 3 regions with little coverage (`top-left`, `centre`, ...).
    pub uncovered_regions: Vec<String>,
}

const REGION_NAMES: [[&str; 3]; 3] = [
    ["top-left", "top", "top-right"],
    ["left", "centre", "right"],
    ["bottom-left", "bottom", "bottom-right"],
];

/// Where the corners of one camera fell.
pub fn coverage<'a>(corner_sets: impl Iterator<Item = &'a Vector<Point2f>>, size: ImageSize) -> Coverage {
    let g = COVERAGE_GRID;
    let mut counts = vec![vec![0u32; g]; g];
    let (w, h) = (f64::from(size.width), f64::from(size.height));
    for set in corner_sets {
        for p in set.iter() {
            // Pixel centres at integers: the image spans [-0.5, w - 0.5].
            let cx = (((f64::from(p.x) + 0.5) / w) * g as f64).floor();
            let cy = (((f64::from(p.y) + 0.5) / h) * g as f64).floor();
            if cx >= 0.0 && cy >= 0.0 && (cx as usize) < g && (cy as usize) < g {
                counts[cy as usize][cx as usize] += 1;
            }
        }
    }
    let covered = counts.iter().flatten().filter(|&&c| c > 0).count();
    let mut region = [[(0usize, 0usize); 3]; 3];
    for (r, row) in counts.iter().enumerate() {
        for (c, &n) in row.iter().enumerate() {
            let (rr, rc) = ((r * 3) / g, (c * 3) / g);
            region[rr][rc].1 += 1;
            if n > 0 {
                region[rr][rc].0 += 1;
            }
        }
    }
    let mut uncovered_regions = Vec::new();
    for (rr, row) in region.iter().enumerate() {
        for (rc, &(cov, total)) in row.iter().enumerate() {
            if total > 0 && (cov as f64) < REGION_UNCOVERED * total as f64 {
                uncovered_regions.push(REGION_NAMES[rr][rc].to_owned());
            }
        }
    }
    Coverage {
        counts,
        fraction: covered as f64 / (g * g) as f64,
        uncovered_regions,
    }
}

/// Largest angle between the board normals of any two views, degrees.
pub fn pose_spread_deg(board_rvecs: &[Vector3<f64>]) -> f64 {
    let normals: Vec<Vector3<f64>> = board_rvecs
        .iter()
        .map(|r| Rotation3::new(*r) * Vector3::z())
        .collect();
    let mut best = 0.0f64;
    for (i, a) in normals.iter().enumerate() {
        for b in &normals[i + 1..] {
            best = best.max(a.angle(b).to_degrees());
        }
    }
    best
}

/// The verdict levels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    Good,
    Usable,
    Poor,
}

impl std::fmt::Display for Level {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Level::Good => "good",
            Level::Usable => "usable",
            Level::Poor => "poor",
        })
    }
}

/// The verdict and why.
#[derive(Debug, Clone, Serialize)]
pub struct Verdict {
    pub level: Level,
    pub reason: String,
}

/// The numbers the verdict looks at.
#[derive(Debug, Clone, Copy)]
pub struct QualityInputs {
    pub rms_px: f64,
    pub dy_mean_px: f64,
    pub coverage_min: f64,
    pub pairs_used: usize,
    pub pose_spread_deg: f64,
}

/// Apply the verdict rule of the module docs.
pub fn verdict(q: &QualityInputs) -> Verdict {
    let mut not_good = Vec::new();
    if q.rms_px >= RMS_GOOD_PX {
        not_good.push(format!("stereo RMS {:.3} px >= {RMS_GOOD_PX} px", q.rms_px));
    }
    if q.dy_mean_px >= DY_GOOD_PX {
        not_good.push(format!(
            "rectified mean |dy| {:.3} px >= {DY_GOOD_PX} px",
            q.dy_mean_px
        ));
    }
    if q.coverage_min < COVERAGE_GOOD {
        not_good.push(format!(
            "coverage {:.0} % < {:.0} %",
            100.0 * q.coverage_min,
            100.0 * COVERAGE_GOOD
        ));
    }
    if q.pairs_used < PAIRS_GOOD {
        not_good.push(format!("{} pairs used < {PAIRS_GOOD}", q.pairs_used));
    }
    if q.pose_spread_deg < POSE_SPREAD_MIN_DEG {
        not_good.push(format!(
            "board poses within {:.1} deg of each other (< {POSE_SPREAD_MIN_DEG} deg)",
            q.pose_spread_deg
        ));
    }
    let mut not_usable = Vec::new();
    if q.rms_px.is_nan() || q.rms_px >= RMS_USABLE_PX {
        not_usable.push(format!("stereo RMS {:.3} px >= {RMS_USABLE_PX} px", q.rms_px));
    }
    if q.dy_mean_px.is_nan() || q.dy_mean_px >= DY_USABLE_PX {
        not_usable.push(format!(
            "rectified mean |dy| {:.3} px >= {DY_USABLE_PX} px",
            q.dy_mean_px
        ));
    }
    if q.coverage_min < COVERAGE_USABLE {
        not_usable.push(format!(
            "coverage {:.0} % < {:.0} %",
            100.0 * q.coverage_min,
            100.0 * COVERAGE_USABLE
        ));
    }
    if q.pairs_used < PAIRS_USABLE {
        not_usable.push(format!("{} pairs used < {PAIRS_USABLE}", q.pairs_used));
    }
    if !not_usable.is_empty() {
        Verdict {
            level: Level::Poor,
            reason: not_usable.join("; "),
        }
    } else if !not_good.is_empty() {
        Verdict {
            level: Level::Usable,
            reason: not_good.join("; "),
        }
    } else {
        Verdict {
            level: Level::Good,
            reason: format!(
                "stereo RMS {:.3} px, rectified mean |dy| {:.3} px, coverage {:.0} %, {} pairs, poses spread {:.0} deg",
                q.rms_px,
                q.dy_mean_px,
                100.0 * q.coverage_min,
                q.pairs_used,
                q.pose_spread_deg
            ),
        }
    }
}

/// Warnings about coverage, view count and pose diversity.
pub fn warnings(left: &Coverage, right: &Coverage, pairs_used: usize, spread_deg: f64) -> Vec<String> {
    let mut w = Vec::new();
    for (name, c) in [("left", left), ("right", right)] {
        if c.fraction < COVERAGE_GOOD {
            let where_ = if c.uncovered_regions.is_empty() {
                String::new()
            } else {
                format!(
                    "; little or nothing in the {} part(s)",
                    c.uncovered_regions.join(", ")
                )
            };
            w.push(format!(
                "the corners cover only {:.0} % of the {name} image ({g}x{g} grid cells with a corner){where_}: \
                 add views with the board there, or the distortion there is extrapolated",
                100.0 * c.fraction,
                g = COVERAGE_GRID
            ));
        }
    }
    if pairs_used < PAIRS_GOOD {
        w.push(format!(
            "only {pairs_used} pairs used: {PAIRS_GOOD} or more are recommended"
        ));
    }
    if spread_deg < POSE_SPREAD_MIN_DEG {
        w.push(format!(
            "the views are too similar: all board normals lie within {spread_deg:.1} deg of each other; \
             tilt the board by 20-40 deg in different directions"
        ));
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q() -> QualityInputs {
        QualityInputs {
            rms_px: 0.3,
            dy_mean_px: 0.1,
            coverage_min: 0.8,
            pairs_used: 15,
            pose_spread_deg: 40.0,
        }
    }

    #[test]
    fn verdict_names_the_failing_criterion() {
        assert_eq!(verdict(&q()).level, Level::Good);
        let v = verdict(&QualityInputs {
            coverage_min: 0.5,
            ..q()
        });
        assert_eq!(v.level, Level::Usable);
        assert!(v.reason.contains("coverage 50 %"), "{}", v.reason);
        let v = verdict(&QualityInputs { rms_px: 1.7, ..q() });
        assert_eq!(v.level, Level::Poor);
        assert!(v.reason.contains("stereo RMS 1.700"), "{}", v.reason);
        assert_eq!(
            verdict(&QualityInputs {
                rms_px: f64::NAN,
                ..q()
            })
            .level,
            Level::Poor
        );
    }

    #[test]
    fn coverage_counts_cells_and_names_empty_regions() {
        let size = ImageSize {
            width: 100,
            height: 100,
        };
        // Corners only in the top-left quarter.
        let pts: Vector<Point2f> = (0..50)
            .flat_map(|u| (0..50).map(move |v| Point2f::new(u as f32, v as f32)))
            .collect();
        let c = coverage(std::iter::once(&pts), size);
        assert!((c.fraction - 0.25).abs() < 1e-9, "{}", c.fraction);
        assert!(c.uncovered_regions.contains(&"bottom-right".to_owned()));
        assert!(!c.uncovered_regions.contains(&"top-left".to_owned()));
    }

    #[test]
    fn pose_spread_is_the_largest_normal_angle() {
        let r = [
            Vector3::zeros(),
            Vector3::new(20f64.to_radians(), 0.0, 0.0),
            Vector3::new(0.0, -10f64.to_radians(), 0.0),
        ];
        let s = pose_spread_deg(&r);
        let expect = (20f64.to_radians().cos() * 10f64.to_radians().cos())
            .acos()
            .to_degrees();
        assert!((s - expect).abs() < 1e-9, "{s} vs {expect}");
    }
}
