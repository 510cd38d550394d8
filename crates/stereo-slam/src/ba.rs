//! A small windowed bundle adjustment: the last keyframes' poses and the map points they
//! share, refined together on their keyframe observations (left `u, v` and, for stereo
//! observations, the right column; Huber loss), with the oldest keyframe of the window held
//! fixed. Levenberg-Marquardt on the joint problem, the points eliminated by the Schur
//! complement, so that the system solved is the poses' alone (6 unknowns a free keyframe).

use std::collections::HashMap;

use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Matrix3x6, Point3, Vector3, Vector6};

use crate::geometry::{left_update, StereoCamera};
use crate::map::{KeyframeObservation, Map};
use crate::refine::{pose_jacobian, projection_residual, Residuals};

/// Huber threshold on a whitened observation's residual norm (chi-square 95 %, 3 degrees of
/// freedom).
const HUBER: f64 = 2.796;

/// What one adjustment did.
#[derive(Debug, Clone, Copy, Default)]
pub struct Adjusted {
    pub keyframes: usize,
    pub points: usize,
    pub observations: usize,
    /// Robust cost before and after.
    pub cost_before: f64,
    pub cost_after: f64,
}

/// One observation's robust cost, its IRLS weight, residuals and their derivatives with
/// respect to the camera-frame point.
fn robust(cam: &StereoCamera, p: &Point3<f64>, o: &KeyframeObservation) -> Option<(f64, f64, Residuals)> {
    let (r, rows, n) = projection_residual(cam, p, o.u_px, o.v_px, o.u_right_px, o.inv_sigma2)?;
    let e = (0..n).map(|k| r[k] * r[k]).sum::<f64>().sqrt();
    let (cost, w) = if e <= HUBER {
        (0.5 * e * e, 1.0)
    } else {
        (HUBER * (e - 0.5 * HUBER), HUBER / e)
    };
    Some((cost, w, (r, rows, n)))
}

/// Adjust the last `window` keyframes (from `map.local_start` on) and the points seen by
/// at least two of them, in up to `iterations` Levenberg-Marquardt steps. Fewer than two
/// keyframes, or no shared point: nothing.
pub fn adjust_window(cam: &StereoCamera, map: &mut Map, window: usize, iterations: usize) -> Adjusted {
    let n = map.keyframes.len();
    let first = n.saturating_sub(window).max(map.local_start);
    if n < first + 2 || iterations == 0 {
        return Adjusted::default();
    }
    // Points of the window seen by two keyframes or more: (keyframe slot, observation).
    let mut seen: HashMap<usize, Vec<(usize, KeyframeObservation)>> = HashMap::new();
    for k in first..n {
        for o in &map.keyframes[k].observations {
            let p = &map.points[o.point];
            if !p.bad && !p.far {
                seen.entry(o.point).or_default().push((k - first, *o));
            }
        }
    }
    let mut shared: Vec<(usize, Vec<(usize, KeyframeObservation)>)> =
        seen.into_iter().filter(|(_, o)| o.len() >= 2).collect();
    if shared.is_empty() {
        return Adjusted::default();
    }
    shared.sort_unstable_by_key(|(id, _)| *id);
    let (ids, obs): (Vec<usize>, Vec<Vec<(usize, KeyframeObservation)>>) = shared.into_iter().unzip();
    let mut poses: Vec<Isometry3<f64>> = map.keyframes[first..]
        .iter()
        .map(|k| k.t_world_cam.inverse())
        .collect();
    let mut points: Vec<Point3<f64>> = ids.iter().map(|&id| map.points[id].position_world_mm).collect();
    let cost = |poses: &[Isometry3<f64>], points: &[Point3<f64>]| -> f64 {
        let mut c = 0.0;
        for (x, o) in points.iter().zip(&obs) {
            for (slot, ob) in o.iter() {
                c += robust(cam, &(poses[*slot] * x), ob).map_or(1e6, |r| r.0);
            }
        }
        c
    };
    let free = poses.len() - 1;
    let mut current = cost(&poses, &points);
    let mut out = Adjusted {
        keyframes: poses.len(),
        points: ids.len(),
        observations: obs.iter().map(|o| o.len()).sum(),
        cost_before: current,
        cost_after: current,
    };
    let mut lambda = 1e-3;
    for _ in 0..iterations {
        // Normal equations, the points eliminated.
        let mut s = DMatrix::<f64>::zeros(6 * free, 6 * free);
        let mut b = DVector::<f64>::zeros(6 * free);
        let mut per_point = Vec::with_capacity(points.len());
        for (x, o) in points.iter().zip(&obs) {
            let mut hpp = Matrix3::<f64>::zeros();
            let mut gp = Vector3::<f64>::zeros();
            let mut hpc: Vec<(usize, Matrix3x6<f64>)> = Vec::new();
            for (slot, ob) in o.iter() {
                let pc = poses[*slot] * x;
                let Some((_, w, (r, rows, m))) = robust(cam, &pc, ob) else {
                    continue;
                };
                let rot = poses[*slot].rotation.to_rotation_matrix();
                let mut block = Matrix3x6::<f64>::zeros();
                let mut gc = Vector6::<f64>::zeros();
                let mut hcc = nalgebra::Matrix6::<f64>::zeros();
                for k in 0..m {
                    let jp = rot.matrix().transpose() * rows[k];
                    hpp += w * jp * jp.transpose();
                    gp += w * jp * r[k];
                    if *slot > 0 {
                        let jc = pose_jacobian(&pc, &rows[k]);
                        block += w * jp * jc.transpose();
                        hcc += w * jc * jc.transpose();
                        gc += w * jc * r[k];
                    }
                }
                if *slot > 0 {
                    let c = 6 * (*slot - 1);
                    let mut sv = s.view_mut((c, c), (6, 6));
                    sv += hcc;
                    let mut bv = b.rows_mut(c, 6);
                    bv += gc;
                    hpc.push((*slot - 1, block));
                }
            }
            hpp += Matrix3::identity() * (lambda * hpp.diagonal().max().max(1e-9));
            let Some(inv) = hpp.try_inverse() else {
                per_point.push(None);
                continue;
            };
            for (ci, bi) in &hpc {
                let left = bi.transpose() * inv;
                let mut bv = b.rows_mut(6 * ci, 6);
                bv -= left * gp;
                for (cj, bj) in &hpc {
                    let mut sv = s.view_mut((6 * ci, 6 * cj), (6, 6));
                    sv -= left * bj;
                }
            }
            per_point.push(Some((inv, gp, hpc)));
        }
        for i in 0..6 * free {
            s[(i, i)] += lambda * s[(i, i)].max(1e-9);
        }
        let Some(dc) = s.cholesky().map(|c| c.solve(&(-&b))) else {
            lambda *= 10.0;
            continue;
        };
        let mut trial_poses = poses.clone();
        for c in 0..free {
            let d = dc.rows(6 * c, 6);
            trial_poses[c + 1] = left_update(
                &poses[c + 1],
                &Vector3::new(d[0], d[1], d[2]),
                &Vector3::new(d[3], d[4], d[5]),
            );
        }
        let trial_points: Vec<Point3<f64>> = points
            .iter()
            .zip(&per_point)
            .map(|(x, pp)| match pp {
                Some((inv, gp, hpc)) => {
                    let mut rhs = *gp;
                    for (ci, bi) in hpc {
                        rhs += bi * dc.fixed_rows::<6>(6 * ci);
                    }
                    x - inv * rhs
                }
                None => *x,
            })
            .collect();
        let trial = cost(&trial_poses, &trial_points);
        if trial < current {
            let gain = (current - trial) / current.max(1e-12);
            poses = trial_poses;
            points = trial_points;
            current = trial;
            lambda = (lambda / 10.0).max(1e-9);
            if gain < 1e-6 {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e6 {
                break;
            }
        }
    }
    out.cost_after = current;
    for (slot, pose) in poses.iter().enumerate().skip(1) {
        map.keyframes[first + slot].t_world_cam = pose.inverse();
    }
    for (&id, x) in ids.iter().zip(&points) {
        map.points[id].position_world_mm = *x;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{Keyframe, KeyframeObservation, MapPoint};
    use crate::refine::tests::cam;
    use nalgebra::{Translation3, UnitQuaternion};

    /// Three keyframes 100 mm apart seeing 200 points 2-10 m away, exact observations; the
    /// points and the last two poses start perturbed (points by up to 50 mm, poses by 27 mm
    /// and 0.3 degrees) and come back to the truth.
    #[test]
    fn perturbed_points_and_poses_come_back_to_the_truth() {
        let c = cam();
        let truth: Vec<Isometry3<f64>> = (0..3)
            .map(|k| {
                Isometry3::from_parts(
                    Translation3::new(10.0 * k as f64, 0.0, 100.0 * k as f64),
                    UnitQuaternion::from_euler_angles(0.0, 0.01 * k as f64, 0.0),
                )
            })
            .collect();
        let mut rng = 12345u64;
        let mut next = || {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((rng >> 11) as f64) / ((1u64 << 53) as f64)
        };
        let mut map = Map::default();
        let mut points_truth = Vec::new();
        for _ in 0..200 {
            let z = 2000.0 + 8000.0 * next();
            let p = Point3::new((next() - 0.5) * z * 0.8, (next() - 0.5) * z * 0.6, z);
            points_truth.push(p);
            map.points.push(MapPoint {
                position_world_mm: p + Vector3::new(next() - 0.5, next() - 0.5, next() - 0.5) * 100.0,
                descriptor: [0; 32],
                measurements: 1,
                visible: 0,
                found: 0,
                keyframe: 0,
                far: false,
                bad: false,
                stamp: 0,
            });
        }
        for (k, t) in truth.iter().enumerate() {
            let t_cw = t.inverse();
            let observations = points_truth
                .iter()
                .enumerate()
                .filter_map(|(i, p)| {
                    let pc = t_cw * p;
                    let uv = c.project(&pc)?;
                    Some(KeyframeObservation {
                        point: i,
                        u_px: uv.x,
                        v_px: uv.y,
                        u_right_px: c.project_right_u(&pc),
                        inv_sigma2: 1.0,
                    })
                })
                .collect();
            let start = if k == 0 {
                *t
            } else {
                Isometry3::from_parts(
                    Translation3::new(20.0, -10.0, 15.0),
                    UnitQuaternion::from_euler_angles(0.005, 0.0, 0.0),
                ) * t
            };
            map.keyframes.push(Keyframe {
                frame: k,
                t_world_cam: start,
                points: (0..200).collect(),
                observations,
            });
        }
        let a = adjust_window(&c, &mut map, 5, 20);
        assert!(a.cost_after < 1e-6 * a.cost_before, "{a:?}");
        assert_eq!((a.keyframes, a.points), (3, 200));
        for (kf, t) in map.keyframes.iter().zip(&truth) {
            let d = kf.t_world_cam.inverse() * t;
            assert!(
                d.translation.vector.norm() < 0.01 && d.rotation.angle() < 1e-6,
                "{d:?}"
            );
        }
        let worst = map
            .points
            .iter()
            .zip(&points_truth)
            .map(|(p, t)| (p.position_world_mm - t).norm())
            .fold(0.0, f64::max);
        assert!(worst < 0.01, "worst point error {worst} mm");
    }
}
