//! Trajectory files (TUM, KITTI), ground-truth reading, the map as PLY.
//!
//! Both trajectory formats hold camera-to-world poses of the left camera in **metres**:
//! TUM `timestamp tx ty tz qx qy qz qw`, KITTI a row-major 3x4 `[R | t]` per line. The
//! toolkit's millimetres are converted here, at the file edge.

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::SlamError;
use crate::geometry::pose_from_rt;

/// Trajectory file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum TrajectoryFormat {
    Tum,
    Kitti,
}

/// One pose of a trajectory file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StampedPose {
    /// Seconds (TUM files; KITTI files have none).
    pub timestamp_s: Option<f64>,
    /// Camera-to-world, metres.
    pub t_world_cam_m: Isometry3<f64>,
}

/// Millimetre pose to metres.
pub fn to_metres(p: &Isometry3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(p.translation.vector / 1000.0), p.rotation)
}

/// The text of a trajectory file.
pub fn trajectory_text(poses: &[StampedPose], format: TrajectoryFormat) -> String {
    let mut s = String::new();
    match format {
        TrajectoryFormat::Tum => {
            s.push_str("# timestamp tx ty tz qx qy qz qw (camera-to-world of the left camera, metres)\n");
            for p in poses {
                let t = p.t_world_cam_m.translation.vector;
                let q = p.t_world_cam_m.rotation;
                let _ = writeln!(
                    s,
                    "{:.9} {:.9} {:.9} {:.9} {:.12} {:.12} {:.12} {:.12}",
                    p.timestamp_s.unwrap_or(0.0),
                    t.x,
                    t.y,
                    t.z,
                    q.i,
                    q.j,
                    q.k,
                    q.w
                );
            }
        }
        TrajectoryFormat::Kitti => {
            for p in poses {
                let r = p.t_world_cam_m.rotation.to_rotation_matrix().into_inner();
                let t = p.t_world_cam_m.translation.vector;
                s.push_str(&calib_io::kitti::pose_line(&r, &t));
                s.push('\n');
            }
        }
    }
    s
}

/// Write a trajectory file (atomically).
pub fn write_trajectory(
    path: &Path,
    poses: &[StampedPose],
    format: TrajectoryFormat,
) -> Result<(), SlamError> {
    Ok(stereo_cv::io::write_atomic(
        path,
        trajectory_text(poses, format).as_bytes(),
    )?)
}

/// How far a file's rotation may be from orthonormal (KITTI's `R`: largest entry of
/// `R^T R - I`) or its quaternion from unit norm (TUM): a few digits lost in printing, not a
/// different matrix.
pub const ROTATION_TOLERANCE: f64 = 1e-3;

/// Read a trajectory: KITTI (12 numbers a line) or TUM (8 numbers a line, `#` comments),
/// told apart by the first data line. Metres. A rotation that is not one (beyond
/// [`ROTATION_TOLERANCE`]) is an error naming the line.
pub fn read_trajectory(path: &Path) -> Result<Vec<StampedPose>, SlamError> {
    let text = std::fs::read_to_string(path).map_err(|e| SlamError::file(path, e.to_string()))?;
    let mut out = Vec::new();
    let mut width = None;
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let vals: Result<Vec<f64>, _> = line
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|t| !t.is_empty())
            .map(str::parse::<f64>)
            .collect();
        let vals = vals.map_err(|e| SlamError::file(path, format!("line {}: {e}", n + 1)))?;
        let w = *width.get_or_insert(vals.len());
        if vals.len() != w || !(w == 12 || w == 8) {
            return Err(SlamError::file(
                path,
                format!(
                    "line {}: {} numbers; expected 12 (KITTI [R|t]) or 8 (TUM timestamp tx ty tz qx qy qz qw) on every line",
                    n + 1,
                    vals.len()
                ),
            ));
        }
        if vals.iter().any(|v| !v.is_finite()) {
            return Err(SlamError::file(
                path,
                format!("line {}: a number is not finite", n + 1),
            ));
        }
        out.push(if w == 12 {
            let r = Matrix3::new(
                vals[0], vals[1], vals[2], vals[4], vals[5], vals[6], vals[8], vals[9], vals[10],
            );
            // A rotation, up to the digits a file keeps; anything else has no nearest
            // rotation worth taking (and entries like 1e308 would never converge).
            // Entries beyond +-1 first: their products could overflow to inf and NaN.
            let off = if r.iter().all(|v| v.abs() <= 1.0 + ROTATION_TOLERANCE) {
                (r.transpose() * r - Matrix3::identity()).abs().max()
            } else {
                f64::INFINITY
            };
            if off > ROTATION_TOLERANCE {
                return Err(SlamError::file(
                    path,
                    format!(
                        "line {}: the 3x3 part is not a rotation (|R^T R - I| = {off:.3e}, allowed {ROTATION_TOLERANCE:e})",
                        n + 1
                    ),
                ));
            }
            StampedPose {
                timestamp_s: None,
                t_world_cam_m: pose_from_rt(&r, &Vector3::new(vals[3], vals[7], vals[11])),
            }
        } else {
            let q = nalgebra::Quaternion::new(vals[7], vals[4], vals[5], vals[6]);
            let norm = q.norm();
            if !((1.0 - ROTATION_TOLERANCE..=1.0 + ROTATION_TOLERANCE).contains(&norm)) {
                return Err(SlamError::file(
                    path,
                    format!(
                        "line {}: the quaternion qx qy qz qw has norm {norm:.6e}; a rotation's is 1 (allowed {ROTATION_TOLERANCE:e} off)",
                        n + 1
                    ),
                ));
            }
            let q = UnitQuaternion::from_quaternion(q);
            StampedPose {
                timestamp_s: Some(vals[0]),
                t_world_cam_m: Isometry3::from_parts(Translation3::new(vals[1], vals[2], vals[3]), q),
            }
        });
    }
    if out.is_empty() {
        return Err(SlamError::file(path, "no poses in the file"));
    }
    Ok(out)
}

/// Estimated and true poses, paired.
pub type PosePairs = (Vec<Isometry3<f64>>, Vec<Isometry3<f64>>);

/// Ground truth for each estimated pose: by frame index (KITTI, or TUM with one pose per
/// frame), else by nearest timestamp within `max_dt_s` (TUM). Frames without a partner are
/// left out of both.
pub fn associate(
    est: &[StampedPose],
    frame_indices: &[usize],
    gt: &[StampedPose],
    gt_path: &Path,
    max_dt_s: f64,
) -> Result<PosePairs, SlamError> {
    let by_time =
        gt[0].timestamp_s.is_some() && est.iter().all(|p| p.timestamp_s.is_some()) && gt.len() != est.len();
    if !by_time {
        let last = frame_indices.iter().copied().max().unwrap_or(0);
        if gt.len() <= last || frame_indices.len() != est.len() {
            return Err(SlamError::file(
                gt_path,
                format!(
                    "{} poses, but the run reaches frame {last} (KITTI poses pair by line: one per input frame)",
                    gt.len()
                ),
            ));
        }
        return Ok((
            est.iter().map(|p| p.t_world_cam_m).collect(),
            frame_indices.iter().map(|&i| gt[i].t_world_cam_m).collect(),
        ));
    }
    let (mut e, mut g) = (Vec::new(), Vec::new());
    for p in est {
        let ts = p.timestamp_s.unwrap_or(0.0);
        let best = gt.iter().min_by(|a, b| {
            let da = (a.timestamp_s.unwrap_or(f64::INFINITY) - ts).abs();
            let db = (b.timestamp_s.unwrap_or(f64::INFINITY) - ts).abs();
            da.total_cmp(&db)
        });
        if let Some(b) = best {
            if (b.timestamp_s.unwrap_or(f64::INFINITY) - ts).abs() <= max_dt_s {
                e.push(p.t_world_cam_m);
                g.push(b.t_world_cam_m);
            }
        }
    }
    if e.len() < 2 {
        return Err(SlamError::file(
            gt_path,
            "fewer than 2 poses match the run's timestamps (within 20 ms)",
        ));
    }
    Ok((e, g))
}

/// Write map points (mm) as an ASCII PLY.
pub fn write_ply(path: &Path, points_mm: &[Point3<f64>]) -> Result<(), SlamError> {
    let mut s = String::with_capacity(points_mm.len() * 24 + 200);
    s.push_str("ply\nformat ascii 1.0\ncomment stereo-slam map points, world frame = left camera at frame 0, millimetres\n");
    let _ = writeln!(s, "element vertex {}", points_mm.len());
    s.push_str("property float x\nproperty float y\nproperty float z\nend_header\n");
    for p in points_mm {
        let _ = writeln!(s, "{:.1} {:.1} {:.1}", p.x, p.y, p.z);
    }
    Ok(stereo_cv::io::write_atomic(path, s.as_bytes())?)
}
