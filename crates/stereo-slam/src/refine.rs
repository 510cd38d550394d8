//! Motion-only refinement of a camera pose against map points: Gauss-Newton on the
//! reprojection error with a Huber loss, in rounds that set aside outliers (chi-square
//! tests at 95 %), as ORB-SLAM's pose optimisation. A point seen in both images adds the
//! right-image column `u_r = u - f B / z` as a third residual, which pins the depth
//! direction; one seen only on the left constrains through `(u, v)` alone.

use nalgebra::{Isometry3, Matrix6, Point3, Vector3, Vector6};

use crate::geometry::{left_update, StereoCamera};

/// One map point observed in the frame being refined.
#[derive(Debug, Clone, Copy)]
pub struct Observation {
    pub point_world_mm: Point3<f64>,
    pub u_px: f64,
    pub v_px: f64,
    /// The right-image column where the feature was matched, px.
    pub u_right_px: Option<f64>,
    /// `1 / scale^2` of the feature's pyramid level: errors are measured in level pixels.
    pub inv_sigma2: f64,
    /// A far point: its depth is too uncertain to constrain translation, so its residual
    /// moves only the rotation (the translation columns of its Jacobian are zero).
    pub rotation_only: bool,
}

/// Chi-square 95 % limits for 2 and 3 degrees of freedom.
const CHI2_MONO: f64 = 5.991;
const CHI2_STEREO: f64 = 7.815;

/// Refine `t_cam_world` against `obs`; returns the refined pose and the inlier flags.
pub fn refine_pose(
    cam: &StereoCamera,
    t_cam_world: &Isometry3<f64>,
    obs: &[Observation],
    rounds: usize,
) -> (Isometry3<f64>, Vec<bool>) {
    let mut pose = *t_cam_world;
    let mut inlier = vec![true; obs.len()];
    for round in 0..rounds {
        let robust = round + 1 < rounds;
        for _ in 0..10 {
            let mut h = Matrix6::<f64>::zeros();
            let mut g = Vector6::<f64>::zeros();
            let mut used = 0usize;
            for (o, &ok) in obs.iter().zip(&inlier) {
                if !ok {
                    continue;
                }
                let Some((r, j, n)) = residual(cam, &pose, o) else {
                    continue;
                };
                let chi2: f64 = (0..n).map(|k| r[k] * r[k]).sum();
                let delta = if n == 3 { CHI2_STEREO } else { CHI2_MONO }.sqrt();
                let e = chi2.sqrt();
                let w = if robust && e > delta { delta / e } else { 1.0 };
                for k in 0..n {
                    h += w * j[k] * j[k].transpose();
                    g += w * j[k] * r[k];
                }
                used += 1;
            }
            if used < 3 {
                break;
            }
            let Some(step) = (h + Matrix6::identity() * 1e-9)
                .cholesky()
                .map(|c| c.solve(&(-g)))
            else {
                break;
            };
            let omega = Vector3::new(step[0], step[1], step[2]);
            let rho = Vector3::new(step[3], step[4], step[5]);
            pose = left_update(&pose, &omega, &rho);
            if omega.norm() < 1e-8 && rho.norm() < 1e-5 {
                break;
            }
        }
        // Classify every observation (set-aside ones may come back).
        for (o, ok) in obs.iter().zip(inlier.iter_mut()) {
            *ok = match residual(cam, &pose, o) {
                Some((r, _, n)) => {
                    let chi2: f64 = (0..n).map(|k| r[k] * r[k]).sum();
                    chi2 <= if n == 3 { CHI2_STEREO } else { CHI2_MONO }
                }
                None => false,
            };
        }
    }
    (pose, inlier)
}

/// Whitened residuals and their Jacobians with respect to a left perturbation
/// `(omega, rho)` of `t_cam_world`; `n` is 2 (left only) or 3 (with the right column).
fn residual(
    cam: &StereoCamera,
    pose: &Isometry3<f64>,
    o: &Observation,
) -> Option<([f64; 3], [Vector6<f64>; 3], usize)> {
    let p = pose * o.point_world_mm;
    let (r, rows, mut n) = projection_residual(cam, &p, o.u_px, o.v_px, o.u_right_px, o.inv_sigma2)?;
    if o.rotation_only {
        n = 2;
    }
    let mut j = [Vector6::zeros(); 3];
    for k in 0..n {
        j[k] = pose_jacobian(&p, &rows[k]);
        if o.rotation_only {
            j[k][3] = 0.0;
            j[k][4] = 0.0;
            j[k][5] = 0.0;
        }
    }
    Some((r, j, n))
}

/// Whitened residuals, their derivatives with respect to the camera-frame point, and how
/// many there are (2 or 3).
pub type Residuals = ([f64; 3], [Vector3<f64>; 3], usize);

/// The whitened residuals (projection minus measurement, times `sqrt(inv_sigma2)`) of a
/// camera-frame point `p` against a key point `(u, v)` and, when given, a right column, with
/// each residual's derivative with respect to `p`; `n` residuals (2 or 3). `None` behind
/// the camera.
pub fn projection_residual(
    cam: &StereoCamera,
    p: &Point3<f64>,
    u_px: f64,
    v_px: f64,
    u_right_px: Option<f64>,
    inv_sigma2: f64,
) -> Option<Residuals> {
    if p.z <= 1e-3 {
        return None;
    }
    let (x, y, z) = (p.x, p.y, p.z);
    let iz = 1.0 / z;
    let s = inv_sigma2.sqrt();
    let u = cam.fx_px * x * iz + cam.cx_px;
    let v = cam.fy_px * y * iz + cam.cy_px;
    let mut r = [(u - u_px) * s, (v - v_px) * s, 0.0];
    let mut rows = [
        Vector3::new(cam.fx_px * iz, 0.0, -cam.fx_px * x * iz * iz) * s,
        Vector3::new(0.0, cam.fy_px * iz, -cam.fy_px * y * iz * iz) * s,
        Vector3::zeros(),
    ];
    let mut n = 2;
    if let Some(ur) = u_right_px {
        let u_r = cam.fx_px * (x - cam.baseline_mm) * iz + cam.cx_px + cam.doffs_px;
        r[2] = (u_r - ur) * s;
        rows[2] = Vector3::new(cam.fx_px * iz, 0.0, -cam.fx_px * (x - cam.baseline_mm) * iz * iz) * s;
        n = 3;
    }
    Some((r, rows, n))
}

/// The derivative of a residual with respect to a left perturbation `(omega, rho)` of the
/// pose, from its derivative `d` with respect to the camera-frame point `p`:
/// `d p / d(omega, rho) = [ -[p]x | I ]`.
pub fn pose_jacobian(p: &Point3<f64>, d: &Vector3<f64>) -> Vector6<f64> {
    let (x, y, z) = (p.x, p.y, p.z);
    let (a, b, c) = (d.x, d.y, d.z);
    Vector6::new(-b * z + c * y, a * z - c * x, -a * y + b * x, a, b, c)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    /// A 640x480 rig, f = 500 px, B = 150 mm (also the adjustment's tests').
    pub(crate) fn cam() -> StereoCamera {
        StereoCamera {
            fx_px: 500.0,
            fy_px: 500.0,
            cx_px: 320.0,
            cy_px: 240.0,
            baseline_mm: 150.0,
            doffs_px: 0.0,
            width: 640,
            height: 480,
        }
    }

    /// The analytic Jacobian agrees with central finite differences of the residual.
    #[test]
    fn jacobian_matches_finite_differences() {
        let c = cam();
        let pose = Isometry3::from_parts(
            Translation3::new(30.0, -20.0, 50.0),
            UnitQuaternion::from_euler_angles(0.05, -0.1, 0.02),
        );
        let o = Observation {
            point_world_mm: Point3::new(400.0, -300.0, 3000.0),
            u_px: 300.0,
            v_px: 200.0,
            u_right_px: Some(280.0),
            inv_sigma2: 1.0 / 1.44,
            rotation_only: false,
        };
        let (_, j, n) = residual(&c, &pose, &o).unwrap();
        assert_eq!(n, 3);
        for k in 0..6 {
            let mut d = Vector6::zeros();
            let eps = if k < 3 { 1e-6 } else { 1e-4 };
            d[k] = eps;
            let at = |sign: f64| {
                let step = d * sign;
                let p = left_update(
                    &pose,
                    &Vector3::new(step[0], step[1], step[2]),
                    &Vector3::new(step[3], step[4], step[5]),
                );
                residual(&c, &p, &o).unwrap().0
            };
            let (plus, minus) = (at(1.0), at(-1.0));
            for row in 0..3 {
                let fd = (plus[row] - minus[row]) / (2.0 * eps);
                assert!(
                    (fd - j[row][k]).abs() < 1e-3 * (1.0 + fd.abs()),
                    "row {row} col {k}: {fd} vs {}",
                    j[row][k]
                );
            }
        }
    }

    /// From a perturbed start, exact observations bring the pose back, and a gross outlier
    /// is flagged.
    #[test]
    fn refinement_recovers_the_pose_and_flags_an_outlier() {
        let c = cam();
        let truth = Isometry3::from_parts(
            Translation3::new(100.0, 20.0, -300.0),
            UnitQuaternion::from_euler_angles(0.02, 0.3, -0.01),
        );
        let mut obs = Vec::new();
        for i in 0..60 {
            let fi = i as f64;
            let pc = Point3::new(
                (fi * 37.0) % 2000.0 - 1000.0,
                (fi * 53.0) % 1200.0 - 600.0,
                2000.0 + (fi * 71.0) % 6000.0,
            );
            let pw = truth.inverse() * pc;
            let uv = c.project(&pc).unwrap();
            obs.push(Observation {
                point_world_mm: pw,
                u_px: uv.x,
                v_px: uv.y,
                u_right_px: (i % 2 == 0).then(|| uv.x - c.fx_px * c.baseline_mm / pc.z),
                inv_sigma2: 1.0,
                rotation_only: false,
            });
        }
        obs[5].u_px += 40.0;
        let start = Isometry3::from_parts(
            Translation3::new(60.0, 0.0, -200.0),
            UnitQuaternion::from_euler_angles(0.0, 0.28, 0.0),
        );
        let (est, inl) = refine_pose(&c, &start, &obs, 4);
        let err = est * truth.inverse();
        assert!(
            err.translation.vector.norm() < 1e-3 && err.rotation.angle() < 1e-6,
            "{err:?}"
        );
        assert!(!inl[5]);
        assert_eq!(inl.iter().filter(|x| **x).count(), 59);
    }
}
