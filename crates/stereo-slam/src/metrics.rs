//! Trajectory error metrics, with the formulas of the `evo` package:
//!
//! - **ATE** (evo `ape`, translation part, `--align`): the estimate is aligned to the truth by
//!   the rigid motion (Umeyama 1991, no scale) minimising the summed squared position error;
//!   `ate_rmse = sqrt(mean |R p_est_i + t - p_gt_i|^2)`.
//! - **RPE** (evo `rpe`, `--delta 1 --delta_unit f`): per frame pair `(i, i + 1)` the error
//!   `E_i = (Q_i^-1 Q_i+1)^-1 (P_i^-1 P_i+1)` (Q truth, P estimate); its translation norm and
//!   its rotation angle (`arccos((trace R - 1) / 2)`, degrees) are summarised by RMSE.
//! - **Drift per 100 m** (the KITTI odometry devkit's rule on shorter segment lengths): for
//!   every first frame and each segment length `L` (1/8, 2/8, 3/8 and 4/8 of the path
//!   length), the relative pose error to the first frame at which the true path has grown by
//!   `L`, translation divided by `L` (m per 100 m = percent) and rotation divided by `L`
//!   (degrees per 100 m), averaged over all segments.
//!
//! Poses are camera-to-world `T_world_cam`; positions in any one unit (the report uses metres).

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;

/// Errors of an estimated trajectory against the truth (metres and degrees).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TrajectoryErrors {
    pub frames: usize,
    /// Length of the true path, m.
    pub path_length_m: f64,
    /// ATE RMSE after SE(3) alignment, m.
    pub ate_rmse_m: f64,
    /// ATE RMSE as a percentage of the true path length.
    pub ate_pct_of_path: f64,
    /// Largest aligned position error, m.
    pub ate_max_m: f64,
    /// RPE between consecutive frames: translation RMSE (m) and rotation RMSE (deg).
    pub rpe_trans_rmse_m: f64,
    pub rpe_rot_rmse_deg: f64,
    /// Segment drift: translation in m per 100 m (percent) and rotation in deg per 100 m.
    pub drift_trans_pct: f64,
    pub drift_rot_deg_per_100m: f64,
    /// The segment lengths used for the drift, m.
    pub drift_segment_lengths_m: Vec<f64>,
    /// Final position error without alignment, m (both start at the same pose).
    pub end_error_m: f64,
}

/// The rigid motion `(R, t)` minimising `sum |R est_i + t - gt_i|^2` (Umeyama, no scale).
pub fn umeyama_se3(est: &[Point3<f64>], gt: &[Point3<f64>]) -> Isometry3<f64> {
    let n = est.len().min(gt.len());
    if n == 0 {
        return Isometry3::identity();
    }
    let mean = |p: &[Point3<f64>]| p[..n].iter().fold(Vector3::zeros(), |a, q| a + q.coords) / n as f64;
    let (mu_e, mu_g) = (mean(est), mean(gt));
    let mut cov = Matrix3::zeros();
    for i in 0..n {
        cov += (gt[i].coords - mu_g) * (est[i].coords - mu_e).transpose();
    }
    cov /= n as f64;
    // Bounded iterations: nalgebra's plain `svd` may not return on degenerate input (all
    // positions on one line).
    let svd = cov.try_svd(true, true, f64::EPSILON, 200);
    let (Some(u), Some(v_t)) = svd.map_or((None, None), |s| (s.u, s.v_t)) else {
        return Isometry3::from_parts(Translation3::from(mu_g - mu_e), UnitQuaternion::identity());
    };
    let mut s = Matrix3::identity();
    if u.determinant() * v_t.determinant() < 0.0 {
        s[(2, 2)] = -1.0;
    }
    let r = u * s * v_t;
    let rot = UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(r));
    let t = mu_g - rot * mu_e;
    Isometry3::from_parts(Translation3::from(t), rot)
}

/// Length of a path through the positions of poses.
pub fn path_length(poses: &[Isometry3<f64>]) -> f64 {
    poses
        .windows(2)
        .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
        .sum()
}

fn rmse(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    (values.iter().map(|v| v * v).sum::<f64>() / values.len() as f64).sqrt()
}

/// Rotation angle of a relative pose, degrees, as evo computes it.
fn rot_angle_deg(pose: &Isometry3<f64>) -> f64 {
    let r = pose.rotation.to_rotation_matrix();
    let c = ((r.matrix().trace() - 1.0) / 2.0).clamp(-1.0, 1.0);
    c.acos().to_degrees()
}

/// All metrics of `est` against `gt` (same length, frame by frame), positions in metres.
pub fn evaluate(est: &[Isometry3<f64>], gt: &[Isometry3<f64>]) -> TrajectoryErrors {
    let n = est.len().min(gt.len());
    let (est, gt) = (&est[..n], &gt[..n]);
    let p_est: Vec<Point3<f64>> = est.iter().map(|p| Point3::from(p.translation.vector)).collect();
    let p_gt: Vec<Point3<f64>> = gt.iter().map(|p| Point3::from(p.translation.vector)).collect();
    let align = umeyama_se3(&p_est, &p_gt);
    let errs: Vec<f64> = (0..n).map(|i| (align * p_est[i] - p_gt[i]).norm()).collect();
    let path_length_m = path_length(gt);
    let ate_rmse_m = rmse(&errs);
    let (mut rpe_t, mut rpe_r) = (Vec::new(), Vec::new());
    for i in 1..n {
        let e = relative_error(est, gt, i - 1, i);
        rpe_t.push(e.translation.vector.norm());
        rpe_r.push(rot_angle_deg(&e));
    }
    let (drift_trans_pct, drift_rot_deg_per_100m, lengths) = segment_drift(est, gt, path_length_m);
    TrajectoryErrors {
        frames: n,
        path_length_m,
        ate_rmse_m,
        ate_pct_of_path: if path_length_m > 0.0 {
            100.0 * ate_rmse_m / path_length_m
        } else {
            0.0
        },
        ate_max_m: errs.iter().copied().fold(0.0, f64::max),
        rpe_trans_rmse_m: rmse(&rpe_t),
        rpe_rot_rmse_deg: rmse(&rpe_r),
        drift_trans_pct,
        drift_rot_deg_per_100m,
        drift_segment_lengths_m: lengths,
        end_error_m: if n > 0 {
            let a = gt[0] * est[0].inverse();
            ((a * est[n - 1]).translation.vector - gt[n - 1].translation.vector).norm()
        } else {
            0.0
        },
    }
}

/// `E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)`.
fn relative_error(est: &[Isometry3<f64>], gt: &[Isometry3<f64>], i: usize, j: usize) -> Isometry3<f64> {
    let q = gt[i].inverse() * gt[j];
    let p = est[i].inverse() * est[j];
    q.inverse() * p
}

fn segment_drift(est: &[Isometry3<f64>], gt: &[Isometry3<f64>], total_m: f64) -> (f64, f64, Vec<f64>) {
    let n = gt.len();
    if n < 3 || total_m <= 0.0 {
        return (0.0, 0.0, Vec::new());
    }
    let mut dist = vec![0.0; n];
    for i in 1..n {
        dist[i] = dist[i - 1] + (gt[i].translation.vector - gt[i - 1].translation.vector).norm();
    }
    let lengths: Vec<f64> = (1..=4).map(|k| total_m * k as f64 / 8.0).collect();
    let (mut t_sum, mut r_sum, mut count) = (0.0, 0.0, 0usize);
    for &len in &lengths {
        for first in 0..n {
            let Some(last) = (first..n).find(|&j| dist[j] >= dist[first] + len) else {
                break;
            };
            let e = relative_error(est, gt, first, last);
            t_sum += e.translation.vector.norm() / len;
            r_sum += rot_angle_deg(&e) / len;
            count += 1;
        }
    }
    if count == 0 {
        return (0.0, 0.0, lengths);
    }
    let c = count as f64;
    (100.0 * t_sum / c, 100.0 * r_sum / c, lengths)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(x: f64, y: f64, z: f64) -> Isometry3<f64> {
        Isometry3::translation(x, y, z)
    }

    /// A case worked by hand: truth along x at 0, 1, 2, 3 m; the estimate is off in y by
    /// +a, -a, -a, +a. The errors have zero mean and zero moment about the centroid, so the
    /// Umeyama alignment is the identity and ATE = a. Consecutive relative translations
    /// are off by (0, -2a), (0, 0), (0, 2a): RPE translation RMSE = 2a sqrt(2/3).
    #[test]
    fn hand_computed_case_matches_evo_formulas() {
        let a = 0.1;
        let gt: Vec<_> = (0..4).map(|i| at(i as f64, 0.0, 0.0)).collect();
        let ys = [a, -a, -a, a];
        let est: Vec<_> = (0..4).map(|i| at(i as f64, ys[i], 0.0)).collect();
        let e = evaluate(&est, &gt);
        assert!((e.ate_rmse_m - a).abs() < 1e-12, "{e:?}");
        assert!((e.rpe_trans_rmse_m - 2.0 * a * (2.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!(e.rpe_rot_rmse_deg.abs() < 1e-9);
        assert!((e.path_length_m - 3.0).abs() < 1e-12);
        assert!((e.ate_pct_of_path - 100.0 * a / 3.0).abs() < 1e-9);
    }

    /// Rotation part of the RPE: one estimated pose yawed by 2 degrees gives relative
    /// rotation errors of 2, 2 and 0 degrees over the three pairs (RMSE sqrt(8/3)), and the
    /// translation error of the pair after the rotated pose is |R(-2 deg) (1,0,0) - (1,0,0)|.
    #[test]
    fn rotation_error_is_the_angle_of_the_relative_error() {
        let gt: Vec<_> = (0..4).map(|i| at(i as f64, 0.0, 0.0)).collect();
        let mut est = gt.clone();
        let yaw = 2.0f64.to_radians();
        est[1].rotation = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), yaw);
        let e = evaluate(&est, &gt);
        assert!((e.rpe_rot_rmse_deg - (8.0f64 / 3.0).sqrt()).abs() < 1e-9, "{e:?}");
        let step = 2.0 * (yaw / 2.0).sin(); // chord of the rotated unit step
        assert!((e.rpe_trans_rmse_m - (step * step / 3.0).sqrt()).abs() < 1e-9);
        assert!(e.ate_rmse_m < 1e-12);
    }

    /// A rigidly moved copy of the truth aligns to zero error (Umeyama recovers the motion).
    #[test]
    fn rigid_motion_is_removed_by_alignment() {
        let gt: Vec<_> = (0..20)
            .map(|i| {
                let t = i as f64 * 0.3;
                Isometry3::from_parts(
                    Translation3::new(t.cos() * 5.0, 0.1 * t, t.sin() * 3.0),
                    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), t),
                )
            })
            .collect();
        let m = Isometry3::from_parts(
            Translation3::new(1.0, -2.0, 0.5),
            UnitQuaternion::from_euler_angles(0.1, -0.4, 0.7),
        );
        let est: Vec<_> = gt.iter().map(|p| m * p).collect();
        let e = evaluate(&est, &gt);
        assert!(e.ate_rmse_m < 1e-9, "{e:?}");
        assert!(e.rpe_trans_rmse_m < 1e-9 && e.rpe_rot_rmse_deg < 1e-6);
        assert!(e.drift_trans_pct < 1e-6);
        let p_est: Vec<_> = est.iter().map(|p| Point3::from(p.translation.vector)).collect();
        let p_gt: Vec<_> = gt.iter().map(|p| Point3::from(p.translation.vector)).collect();
        let a = umeyama_se3(&p_est, &p_gt) * m;
        assert!(a.translation.vector.norm() < 1e-9 && a.rotation.angle() < 1e-9);
    }

    /// A constant scale error of 1 % along a straight path: translation drift 1 per 100 m.
    #[test]
    fn drift_of_a_one_percent_scale_error_is_one_percent() {
        let gt: Vec<_> = (0..41).map(|i| at(0.0, 0.0, i as f64)).collect();
        let est: Vec<_> = (0..41).map(|i| at(0.0, 0.0, 1.01 * i as f64)).collect();
        let e = evaluate(&est, &gt);
        assert!((e.drift_trans_pct - 1.0).abs() < 1e-9, "{e:?}");
        assert!((e.end_error_m - 0.4).abs() < 1e-9);
    }
}
