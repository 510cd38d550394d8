//! A laparoscopic forceps: a metal shaft with dark band markings that pivots about a trocar
//! point outside the view, ending in two jaws that open and close at the tip.
//!
//! Frames (left camera frame, mm): `hinge` is where the jaws meet the shaft; the shaft runs
//! from the hinge back to (and past) the trocar point; the jaws point forward along
//! `forward = (hinge - trocar) / |hinge - trocar|`. The **tip** is the midpoint of the two
//! jaw ends: `hinge + jaw_length_mm * cos(opening / 2) * forward`.

use nalgebra::{Matrix3, Point2, Point3, Vector3};

use crate::geom::{may_hit, Hit, Ray, Shape};

/// Shaft radius, mm (a 5 mm instrument).
pub const SHAFT_RADIUS_MM: f64 = 2.5;
/// Jaw length from the hinge, mm.
pub const JAW_LENGTH_MM: f64 = 9.0;
const JAW_HALF_WIDTH_MM: f64 = 1.6;
const JAW_HALF_THICKNESS_MM: f64 = 0.8;

/// The forceps in one frame.
#[derive(Debug, Clone)]
pub struct Forceps {
    pub hinge: Vector3<f64>,
    pub forward: Vector3<f64>,
    /// Full opening angle between the jaws, radians.
    pub opening_rad: f64,
    /// Unit vector in the opening plane, perpendicular to `forward`.
    pub side: Vector3<f64>,
    shaft: Shape,
    jaws: [Shape; 2],
    bounds: [Option<(Vector3<f64>, f64)>; 3],
}

/// What a ray hit on the forceps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    Shaft,
    Jaw,
}

impl Forceps {
    /// Place the forceps: jaws hinged at `hinge`, the shaft through `trocar`.
    pub fn new(hinge: Vector3<f64>, trocar: Vector3<f64>, opening_rad: f64) -> Self {
        let back = (trocar - hinge).normalize();
        let forward = -back;
        // Opening plane spanned by `forward` and `side`, facing the camera (at the origin) so
        // that the opening shows in the image.
        let side = forward
            .cross(&hinge)
            .try_normalize(1e-12)
            .unwrap_or_else(|| forward.cross(&Vector3::x()).normalize());
        let hinge_axis = forward.cross(&side);
        let length_mm = (trocar - hinge).norm() * 1.5;
        let shaft = Shape::Cylinder {
            base: hinge,
            axis: back,
            length_mm,
            radius_mm: SHAFT_RADIUS_MM,
        };
        let half = opening_rad / 2.0;
        let jaw = |s: f64| {
            let dir = forward * half.cos() + side * (s * half.sin());
            let normal = -forward * (s * half.sin()) + side * half.cos();
            Shape::Cuboid {
                centre: hinge + dir * (JAW_LENGTH_MM / 2.0) + normal * (s * JAW_HALF_THICKNESS_MM),
                axes: Matrix3::from_columns(&[dir, normal, hinge_axis]),
                half_mm: Vector3::new(JAW_LENGTH_MM / 2.0, JAW_HALF_THICKNESS_MM, JAW_HALF_WIDTH_MM),
            }
        };
        let jaws = [jaw(1.0), jaw(-1.0)];
        let bounds = [shaft.bounds(), jaws[0].bounds(), jaws[1].bounds()];
        Self {
            hinge,
            forward,
            opening_rad,
            side,
            shaft,
            jaws,
            bounds,
        }
    }

    /// The tip: midpoint of the two jaw ends.
    pub fn tip(&self) -> Vector3<f64> {
        self.hinge + self.forward * (JAW_LENGTH_MM * (self.opening_rad / 2.0).cos())
    }

    /// The ends of the two jaws (centre of each jaw's end face's inner edge), mm.
    pub fn jaw_ends(&self) -> [Vector3<f64>; 2] {
        let half = self.opening_rad / 2.0;
        let side = self.side;
        [1.0, -1.0]
            .map(|s| self.hinge + (self.forward * half.cos() + side * (s * half.sin())) * JAW_LENGTH_MM)
    }

    /// Nearest hit before `t_max`.
    pub fn trace(&self, ray: &Ray, t_max: f64) -> Option<(Part, Hit)> {
        let mut best: Option<(Part, Hit)> = None;
        let mut limit = t_max;
        let parts = [
            (Part::Shaft, &self.shaft),
            (Part::Jaw, &self.jaws[0]),
            (Part::Jaw, &self.jaws[1]),
        ];
        for ((part, shape), bounds) in parts.into_iter().zip(self.bounds) {
            if !may_hit(bounds, ray, limit) {
                continue;
            }
            if let Some(h) = shape.intersect(ray, limit) {
                limit = h.t;
                best = Some((part, h));
            }
        }
        best
    }

    /// Colour of a hit: brushed steel with dark bands on the shaft, darker serrated jaws;
    /// diffuse + specular lighting from a light at `light` (the laparoscope's), seen from `eye`.
    pub fn shade(&self, part: Part, ray: &Ray, hit: &Hit, light: &Vector3<f64>) -> [f32; 3] {
        let p = ray.origin + ray.dir * hit.t;
        let albedo: f32 = match part {
            Part::Shaft => {
                let s = (p - self.hinge).dot(&-self.forward);
                // Bands 1.5 mm wide every 6 mm starting 4 mm behind the hinge, and an
                // insulation sleeve from 40 mm on.
                let band = s > 4.0 && s < 34.0 && (s - 4.0).rem_euclid(6.0) < 1.5;
                if band || s > 40.0 {
                    0.08
                } else {
                    0.62
                }
            }
            Part::Jaw => {
                let s = (p - self.hinge).dot(&self.forward);
                if (s * 2.0).rem_euclid(1.0) < 0.5 {
                    0.30
                } else {
                    0.42
                }
            }
        };
        let n = if hit.normal.dot(&ray.dir) > 0.0 {
            -hit.normal
        } else {
            hit.normal
        };
        let l = (light - p).normalize();
        let v = (ray.origin - p).normalize();
        let h = (l + v).normalize();
        let diffuse = n.dot(&l).max(0.0) as f32;
        let spec = (n.dot(&h).max(0.0) as f32).powi(40) * if albedo > 0.2 { 0.7 } else { 0.25 };
        let k = 0.2 + 0.8 * diffuse;
        [albedo * k + spec, albedo * k + spec, albedo * 1.03 * k + spec]
    }

    /// Conservative mask of the pixels of `view` the forceps may cover (row-major, `true` =
    /// trace the forceps there): discs along the shaft a little wider than its projection,
    /// and the jaws' projected box, with a 2 px margin. Pixels outside cannot see it.
    pub fn coverage_mask(&self, view: &crate::render::View) -> Vec<bool> {
        let cam = &view.model;
        let (w, h) = (cam.size.width as i64, cam.size.height as i64);
        let mut mask = vec![false; (w * h) as usize];
        let focal = cam.intrinsics.fx.max(cam.intrinsics.fy);
        let mut fill = |u: f64, v: f64, r: f64| {
            let (u0, u1) = (
                ((u - r).floor() as i64).max(0),
                ((u + r).ceil() as i64).min(w - 1),
            );
            let (v0, v1) = (
                ((v - r).floor() as i64).max(0),
                ((v + r).ceil() as i64).min(h - 1),
            );
            for y in v0..=v1 {
                for x in u0..=u1 {
                    let (dx, dy) = (x as f64 - u, y as f64 - v);
                    if dx * dx + dy * dy <= r * r {
                        mask[(y * w + x) as usize] = true;
                    }
                }
            }
        };
        if let Shape::Cylinder {
            base,
            axis,
            length_mm,
            radius_mm,
        } = &self.shaft
        {
            // Steps of half a radius: consecutive discs overlap at any depth.
            let step = radius_mm / 2.0;
            let count = (length_mm / step).ceil() as usize;
            for i in 0..=count {
                let p = view.to_cam(&(base + axis * (i as f64 * step).min(*length_mm)));
                if p.z < 1.0 {
                    continue;
                }
                if let Ok(q) = cam.project(&Point3::from(p)) {
                    fill(q.x, q.y, radius_mm * 1.5 * focal / p.z + 2.0);
                }
            }
        }
        let (mut lo, mut hi) = (Point2::new(f64::MAX, f64::MAX), Point2::new(f64::MIN, f64::MIN));
        for jaw in &self.jaws {
            if let Shape::Cuboid {
                centre,
                axes,
                half_mm,
            } = jaw
            {
                for k in 0..8 {
                    let corner = centre + axes * half_mm.component_mul(&corner_sign(k));
                    let p = view.to_cam(&corner);
                    if let Ok(q) = cam.project(&Point3::from(p)) {
                        lo = Point2::new(lo.x.min(q.x), lo.y.min(q.y));
                        hi = Point2::new(hi.x.max(q.x), hi.y.max(q.y));
                    }
                }
            }
        }
        let (x0, x1) = (
            ((lo.x - 2.0).floor() as i64).max(0),
            ((hi.x + 2.0).ceil() as i64).min(w - 1),
        );
        let (y0, y1) = (
            ((lo.y - 2.0).floor() as i64).max(0),
            ((hi.y + 2.0).ceil() as i64).min(h - 1),
        );
        for y in y0..=y1 {
            for x in x0..=x1 {
                mask[(y * w + x) as usize] = true;
            }
        }
        mask
    }

    /// Pixel box `(x, y, w, h)` around both jaws in a pinhole camera (`project` maps a point
    /// in that camera's frame to a pixel), clipped to `width x height`; `None` when empty.
    pub fn jaw_box(
        &self,
        project: impl Fn(&Point3<f64>) -> Option<Point2<f64>>,
        width: u32,
        height: u32,
    ) -> Option<[i32; 4]> {
        let (mut lo, mut hi) = (Point2::new(f64::MAX, f64::MAX), Point2::new(f64::MIN, f64::MIN));
        for jaw in &self.jaws {
            if let Shape::Cuboid {
                centre,
                axes,
                half_mm,
            } = jaw
            {
                for k in 0..8 {
                    let corner = centre + axes * half_mm.component_mul(&corner_sign(k));
                    let q = project(&Point3::from(corner))?;
                    lo = Point2::new(lo.x.min(q.x), lo.y.min(q.y));
                    hi = Point2::new(hi.x.max(q.x), hi.y.max(q.y));
                }
            }
        }
        let x0 = (lo.x + 0.5).floor().max(0.0) as i32;
        let y0 = (lo.y + 0.5).floor().max(0.0) as i32;
        let x1 = ((hi.x + 0.5).ceil() as i32).min(width as i32);
        let y1 = ((hi.y + 0.5).ceil() as i32).min(height as i32);
        (x1 > x0 && y1 > y0).then_some([x0, y0, x1 - x0, y1 - y0])
    }
}

/// Signs of corner `k` (0..8) of a box.
fn corner_sign(k: usize) -> Vector3<f64> {
    let s = |bit: usize| if k & bit == 0 { -1.0 } else { 1.0 };
    Vector3::new(s(1), s(2), s(4))
}
