//! Ray-surface intersection for the primitive shapes the scenes are made of. All lengths in
//! millimetres, in whatever frame the caller uses consistently (the scene's world frame).

use nalgebra::{Matrix3, Vector3};

/// A ray `origin + t * dir` (`dir` need not be unit length; `t` is in units of `dir`).
#[derive(Debug, Clone, Copy)]
pub struct Ray {
    pub origin: Vector3<f64>,
    pub dir: Vector3<f64>,
}

/// Where a ray meets a surface: ray parameter and outward unit normal.
#[derive(Debug, Clone, Copy)]
pub struct Hit {
    pub t: f64,
    pub normal: Vector3<f64>,
}

/// A primitive surface.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// Infinite plane through `point` with unit `normal`.
    Plane {
        point: Vector3<f64>,
        normal: Vector3<f64>,
    },
    /// Rectangle centred at `centre`, spanned by unit axes `axis_u`, `axis_v` with half sizes.
    Rect {
        centre: Vector3<f64>,
        axis_u: Vector3<f64>,
        axis_v: Vector3<f64>,
        half_u_mm: f64,
        half_v_mm: f64,
    },
    Sphere {
        centre: Vector3<f64>,
        radius_mm: f64,
    },
    /// Capped cylinder from `base` along unit `axis` for `length_mm`.
    Cylinder {
        base: Vector3<f64>,
        axis: Vector3<f64>,
        length_mm: f64,
        radius_mm: f64,
    },
    /// Oriented box: `axes` columns are the box's unit axes, `half_mm` its half extents.
    Cuboid {
        centre: Vector3<f64>,
        axes: Matrix3<f64>,
        half_mm: Vector3<f64>,
    },
}

/// Smallest parameter accepted as a hit (avoids self-intersection at the origin surface).
pub const T_EPS: f64 = 1e-9;

impl Shape {
    /// Nearest hit with `T_EPS < t < t_max`.
    pub fn intersect(&self, ray: &Ray, t_max: f64) -> Option<Hit> {
        match self {
            Shape::Plane { point, normal } => {
                plane_hit(ray, point, normal, t_max).map(|t| Hit { t, normal: *normal })
            }
            Shape::Rect {
                centre,
                axis_u,
                axis_v,
                half_u_mm,
                half_v_mm,
            } => {
                let n = axis_u.cross(axis_v);
                let t = plane_hit(ray, centre, &n, t_max)?;
                let q = ray.origin + ray.dir * t - centre;
                (q.dot(axis_u).abs() <= *half_u_mm && q.dot(axis_v).abs() <= *half_v_mm)
                    .then_some(Hit { t, normal: n })
            }
            Shape::Sphere { centre, radius_mm } => sphere_hit(ray, centre, *radius_mm, t_max),
            Shape::Cylinder {
                base,
                axis,
                length_mm,
                radius_mm,
            } => cylinder_hit(ray, base, axis, *length_mm, *radius_mm, t_max),
            Shape::Cuboid {
                centre,
                axes,
                half_mm,
            } => cuboid_hit(ray, centre, axes, half_mm, t_max),
        }
    }

    /// Centre and radius of a sphere that contains the shape (`None` for unbounded shapes).
    pub fn bounds(&self) -> Option<(Vector3<f64>, f64)> {
        match self {
            Shape::Plane { .. } => None,
            Shape::Rect {
                centre,
                half_u_mm,
                half_v_mm,
                ..
            } => Some((*centre, half_u_mm.hypot(*half_v_mm))),
            Shape::Sphere { centre, radius_mm } => Some((*centre, *radius_mm)),
            Shape::Cylinder {
                base,
                axis,
                length_mm,
                radius_mm,
            } => Some((
                base + axis * (length_mm / 2.0),
                (length_mm / 2.0).hypot(*radius_mm),
            )),
            Shape::Cuboid { centre, half_mm, .. } => Some((*centre, half_mm.norm())),
        }
    }

    /// Point in the shape's own frame (for textures attached to the surface).
    pub fn local(&self, p: &Vector3<f64>) -> Vector3<f64> {
        match self {
            Shape::Plane { .. } | Shape::Sphere { .. } => *p,
            Shape::Rect { centre, .. } => p - centre,
            Shape::Cylinder { base, .. } => p - base,
            Shape::Cuboid { centre, axes, .. } => axes.transpose() * (p - centre),
        }
    }
}

/// Cheap conservative test: false only when the ray surely misses the shape before
/// `t_max` (bounding-sphere test).
pub fn may_hit(bounds: Option<(Vector3<f64>, f64)>, ray: &Ray, t_max: f64) -> bool {
    let Some((c, r)) = bounds else {
        return true;
    };
    let r = r * (1.0 + 1e-9) + 1e-9;
    let oc = c - ray.origin;
    let a = ray.dir.norm_squared();
    let tc = oc.dot(&ray.dir) / a;
    let closest = oc - ray.dir * tc;
    if closest.norm_squared() > r * r {
        return false;
    }
    // Entry point of the bounding sphere must come before t_max, exit after 0.
    let half = ((r * r - closest.norm_squared()) / a).sqrt();
    tc - half < t_max && tc + half > 0.0
}

fn plane_hit(ray: &Ray, point: &Vector3<f64>, normal: &Vector3<f64>, t_max: f64) -> Option<f64> {
    let denom = normal.dot(&ray.dir);
    if denom.abs() < 1e-15 {
        return None;
    }
    let t = normal.dot(&(point - ray.origin)) / denom;
    (t > T_EPS && t < t_max).then_some(t)
}

fn sphere_hit(ray: &Ray, centre: &Vector3<f64>, r: f64, t_max: f64) -> Option<Hit> {
    let oc = ray.origin - centre;
    let a = ray.dir.norm_squared();
    let b = oc.dot(&ray.dir);
    let c = oc.norm_squared() - r * r;
    let disc = b * b - a * c;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    // Numerically stable roots.
    let q = if b > 0.0 { -(b + s) } else { -b + s };
    let (mut t0, mut t1) = (q / a, c / q);
    if t0 > t1 {
        std::mem::swap(&mut t0, &mut t1);
    }
    let t = if t0 > T_EPS { t0 } else { t1 };
    if !(t > T_EPS && t < t_max) {
        return None;
    }
    let normal = (ray.origin + ray.dir * t - centre) / r;
    Some(Hit { t, normal })
}

fn cylinder_hit(
    ray: &Ray,
    base: &Vector3<f64>,
    axis: &Vector3<f64>,
    length: f64,
    r: f64,
    t_max: f64,
) -> Option<Hit> {
    let mut best: Option<Hit> = None;
    let mut take = |h: Hit| match best {
        Some(b) if b.t <= h.t => {}
        _ => best = Some(h),
    };
    let oc = ray.origin - base;
    let d_perp = ray.dir - axis * ray.dir.dot(axis);
    let o_perp = oc - axis * oc.dot(axis);
    let a = d_perp.norm_squared();
    if a > 1e-18 {
        let b = o_perp.dot(&d_perp);
        let c = o_perp.norm_squared() - r * r;
        let disc = b * b - a * c;
        if disc >= 0.0 {
            let s = disc.sqrt();
            for t in [(-b - s) / a, (-b + s) / a] {
                if t > T_EPS && t < t_max {
                    let p = oc + ray.dir * t;
                    let h = p.dot(axis);
                    if (0.0..=length).contains(&h) {
                        let n = (p - axis * h) / r;
                        take(Hit { t, normal: n });
                    }
                }
            }
        }
    }
    for (h_cap, n) in [(0.0, -axis), (length, *axis)] {
        let centre = base + axis * h_cap;
        if let Some(t) = plane_hit(ray, &centre, &n, t_max) {
            let p = ray.origin + ray.dir * t - centre;
            if p.norm_squared() <= r * r {
                take(Hit { t, normal: n });
            }
        }
    }
    best
}

fn cuboid_hit(
    ray: &Ray,
    centre: &Vector3<f64>,
    axes: &Matrix3<f64>,
    half: &Vector3<f64>,
    t_max: f64,
) -> Option<Hit> {
    let o = axes.transpose() * (ray.origin - centre);
    let d = axes.transpose() * ray.dir;
    let (mut t_near, mut t_far) = (f64::NEG_INFINITY, f64::INFINITY);
    let (mut axis_near, mut axis_far) = (0usize, 0usize);
    for k in 0..3 {
        if d[k].abs() < 1e-15 {
            if o[k].abs() > half[k] {
                return None;
            }
            continue;
        }
        let mut t0 = (-half[k] - o[k]) / d[k];
        let mut t1 = (half[k] - o[k]) / d[k];
        if t0 > t1 {
            std::mem::swap(&mut t0, &mut t1);
        }
        if t0 > t_near {
            t_near = t0;
            axis_near = k;
        }
        if t1 < t_far {
            t_far = t1;
            axis_far = k;
        }
        if t_near > t_far {
            return None;
        }
    }
    let (t, k) = if t_near > T_EPS {
        (t_near, axis_near)
    } else {
        (t_far, axis_far)
    };
    if !(t > T_EPS && t < t_max) {
        return None;
    }
    let p = o + d * t;
    let mut n_local = Vector3::zeros();
    n_local[k] = p[k].signum();
    Some(Hit {
        t,
        normal: axes * n_local,
    })
}

/// Rotation about a unit axis by `angle` radians (Rodrigues).
pub fn rotation(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(*axis), angle).into_inner()
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOL: f64 = 1e-9;

    fn ray_z(x: f64, y: f64) -> Ray {
        Ray {
            origin: Vector3::new(x, y, 0.0),
            dir: Vector3::new(0.0, 0.0, 1.0),
        }
    }

    #[test]
    fn sphere_front_hit_is_at_centre_minus_radius() {
        let s = Shape::Sphere {
            centre: Vector3::new(0.0, 0.0, 100.0),
            radius_mm: 10.0,
        };
        let h = s.intersect(&ray_z(0.0, 0.0), f64::INFINITY).unwrap();
        assert!((h.t - 90.0).abs() < TOL);
        assert!((h.normal.z + 1.0).abs() < TOL);
        assert!(s.intersect(&ray_z(11.0, 0.0), f64::INFINITY).is_none());
    }

    #[test]
    fn cuboid_and_cylinder_hits_match_their_faces() {
        let b = Shape::Cuboid {
            centre: Vector3::new(0.0, 0.0, 50.0),
            axes: Matrix3::identity(),
            half_mm: Vector3::new(5.0, 5.0, 5.0),
        };
        let h = b.intersect(&ray_z(1.0, 2.0), f64::INFINITY).unwrap();
        assert!((h.t - 45.0).abs() < TOL && (h.normal.z + 1.0).abs() < TOL);
        let c = Shape::Cylinder {
            base: Vector3::new(0.0, -20.0, 60.0),
            axis: Vector3::new(0.0, 1.0, 0.0),
            length_mm: 40.0,
            radius_mm: 4.0,
        };
        let h = c.intersect(&ray_z(0.0, 0.0), f64::INFINITY).unwrap();
        assert!((h.t - 56.0).abs() < TOL);
        assert!(c.intersect(&ray_z(0.0, 25.0), f64::INFINITY).is_none());
        // Looking down the axis hits the cap.
        let down = Ray {
            origin: Vector3::new(0.0, -100.0, 60.0),
            dir: Vector3::new(0.0, 1.0, 0.0),
        };
        let h = c.intersect(&down, f64::INFINITY).unwrap();
        assert!((h.t - 80.0).abs() < TOL && (h.normal.y + 1.0).abs() < TOL);
    }
}
