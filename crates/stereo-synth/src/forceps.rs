//! A laparoscopic instrument: a shaft (bright metal, black-coated, or metal with dark band
//! markings) that pivots about a trocar point outside the view, ending in the working end of
//! one of several kinds ([`InstrumentKind`]): two jaws that open and close (bipolar forceps,
//! grasper, needle driver), two blades (scissors), or a bent hook.
//!
//! Frames (left camera frame, mm): `hinge` is where the working end meets the shaft; the
//! shaft runs from the hinge back to (and past) the trocar point; the jaws point forward
//! along `forward = (hinge - trocar) / |hinge - trocar|`. The **tip** of a two-jawed kind is
//! the midpoint of the two jaw ends: `hinge + jaw_length_mm * cos(opening / 2) * forward`;
//! of the hook, the end of its bend.

use nalgebra::{Matrix3, Point2, Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::geom::{may_hit, Hit, Ray, Shape};

/// The instrument's working end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InstrumentKind {
    /// Two slim serrated jaws 9 mm long opening up to the scene's largest opening.
    #[default]
    BipolarForceps,
    /// Two wide jaws 12 mm long, opening twice as far.
    Grasper,
    /// Two thin blades 14 mm long, opening 0.8 times as far.
    Scissors,
    /// Two short thick jaws 7 mm long, opening half as far.
    NeedleDriver,
    /// A thin rod 8 mm long with a 3 mm bend at its end; does not open.
    Hook,
}

impl InstrumentKind {
    pub const ALL: [InstrumentKind; 5] = [
        InstrumentKind::BipolarForceps,
        InstrumentKind::Grasper,
        InstrumentKind::Scissors,
        InstrumentKind::NeedleDriver,
        InstrumentKind::Hook,
    ];

    /// The kebab-case name used in scene files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            InstrumentKind::BipolarForceps => "bipolar-forceps",
            InstrumentKind::Grasper => "grasper",
            InstrumentKind::Scissors => "scissors",
            InstrumentKind::NeedleDriver => "needle-driver",
            InstrumentKind::Hook => "hook",
        }
    }

    /// Parse a kebab-case name.
    pub fn parse(s: &str) -> Result<Self, String> {
        Self::ALL.into_iter().find(|k| k.name() == s).ok_or_else(|| {
            let names: Vec<_> = Self::ALL.iter().map(|k| k.name()).collect();
            format!("unknown instrument `{s}`: one of {}", names.join(", "))
        })
    }

    /// Jaw length, half width (along the hinge axis), half thickness, mm, and the share of
    /// the scene's largest opening this kind opens to.
    fn jaw_shape(self) -> (f64, f64, f64, f64) {
        match self {
            InstrumentKind::BipolarForceps => (JAW_LENGTH_MM, JAW_HALF_WIDTH_MM, JAW_HALF_THICKNESS_MM, 1.0),
            InstrumentKind::Grasper => (12.0, 2.2, 0.9, 2.0),
            InstrumentKind::Scissors => (14.0, 1.2, 0.45, 0.8),
            InstrumentKind::NeedleDriver => (7.0, 1.9, 1.1, 0.5),
            InstrumentKind::Hook => (8.0, 0.0, 0.0, 0.0),
        }
    }
}

/// The shaft's surface.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ShaftFinish {
    /// Brushed steel with dark bands (markings) and an insulation sleeve from 40 mm on.
    #[default]
    Marked,
    /// Plain brushed steel.
    BrightMetal,
    /// Black-coated shaft (most laparoscopic instruments); the working end stays metal.
    BlackCoated,
}

impl ShaftFinish {
    pub const ALL: [ShaftFinish; 3] = [
        ShaftFinish::Marked,
        ShaftFinish::BrightMetal,
        ShaftFinish::BlackCoated,
    ];

    pub fn name(self) -> &'static str {
        match self {
            ShaftFinish::Marked => "marked",
            ShaftFinish::BrightMetal => "bright-metal",
            ShaftFinish::BlackCoated => "black-coated",
        }
    }

    pub fn parse(s: &str) -> Result<Self, String> {
        Self::ALL.into_iter().find(|k| k.name() == s).ok_or_else(|| {
            let names: Vec<_> = Self::ALL.iter().map(|k| k.name()).collect();
            format!("unknown shaft finish `{s}`: one of {}", names.join(", "))
        })
    }
}

/// Shaft radius, mm (a 5 mm instrument).
pub const SHAFT_RADIUS_MM: f64 = 2.5;
/// Jaw length from the hinge, mm.
pub const JAW_LENGTH_MM: f64 = 9.0;
const JAW_HALF_WIDTH_MM: f64 = 1.6;
const JAW_HALF_THICKNESS_MM: f64 = 0.8;

/// The instrument in one frame.
#[derive(Debug, Clone)]
pub struct Forceps {
    pub kind: InstrumentKind,
    pub finish: ShaftFinish,
    pub hinge: Vector3<f64>,
    pub forward: Vector3<f64>,
    /// Full opening angle between the jaws, radians (0 for the hook).
    pub opening_rad: f64,
    /// Unit vector in the opening plane, perpendicular to `forward`.
    pub side: Vector3<f64>,
    /// Multiplies the specular highlights (1: the shipped metal).
    pub specular_gain: f32,
    jaw_length_mm: f64,
    tip: Vector3<f64>,
    shaft: Shape,
    /// The working end's parts (jaws, blades, or the hook's rod and bend).
    jaws: Vec<Shape>,
    /// Bounds of the shaft, then of each part of `jaws`.
    bounds: Vec<Option<(Vector3<f64>, f64)>>,
}

/// Radius of the hook's rod, mm.
const HOOK_RADIUS_MM: f64 = 0.7;
/// Length of the hook's bend, mm.
const HOOK_BEND_MM: f64 = 3.0;

/// What a ray hit on the forceps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    Shaft,
    Jaw,
}

impl Forceps {
    /// Place the bipolar forceps with a marked shaft: jaws hinged at `hinge`, the shaft
    /// through `trocar`.
    pub fn new(hinge: Vector3<f64>, trocar: Vector3<f64>, opening_rad: f64) -> Self {
        Self::of_kind(
            InstrumentKind::BipolarForceps,
            ShaftFinish::Marked,
            hinge,
            trocar,
            opening_rad,
        )
    }

    /// Place an instrument of `kind`: working end at `hinge`, the shaft through `trocar`,
    /// opened to `max_opening_rad` times the kind's share (see [`InstrumentKind`]).
    pub fn of_kind(
        kind: InstrumentKind,
        finish: ShaftFinish,
        hinge: Vector3<f64>,
        trocar: Vector3<f64>,
        max_opening_rad: f64,
    ) -> Self {
        let (jaw_length_mm, half_width_mm, half_thickness_mm, open_share) = kind.jaw_shape();
        let opening_rad = max_opening_rad * open_share;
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
                centre: hinge + dir * (jaw_length_mm / 2.0) + normal * (s * half_thickness_mm),
                axes: Matrix3::from_columns(&[dir, normal, hinge_axis]),
                half_mm: Vector3::new(jaw_length_mm / 2.0, half_thickness_mm, half_width_mm),
            }
        };
        let (jaws, tip) = if kind == InstrumentKind::Hook {
            // The rod narrows from the shaft (a cone would be truer; a short thick collar and
            // the thin rod show the same outline), then bends sideways at its end.
            let rod_end = hinge + forward * jaw_length_mm;
            let collar = Shape::Cylinder {
                base: hinge,
                axis: forward,
                length_mm: 2.0,
                radius_mm: SHAFT_RADIUS_MM * 0.6,
            };
            let rod = Shape::Cylinder {
                base: hinge,
                axis: forward,
                length_mm: jaw_length_mm,
                radius_mm: HOOK_RADIUS_MM,
            };
            let bend = Shape::Cylinder {
                base: rod_end,
                axis: side,
                length_mm: HOOK_BEND_MM,
                radius_mm: HOOK_RADIUS_MM,
            };
            (vec![collar, rod, bend], rod_end + side * HOOK_BEND_MM)
        } else {
            (
                vec![jaw(1.0), jaw(-1.0)],
                hinge + forward * (jaw_length_mm * half.cos()),
            )
        };
        let bounds = std::iter::once(&shaft).chain(&jaws).map(Shape::bounds).collect();
        Self {
            kind,
            finish,
            hinge,
            forward,
            opening_rad,
            side,
            specular_gain: 1.0,
            jaw_length_mm,
            tip,
            shaft,
            jaws,
            bounds,
        }
    }

    /// The tip: midpoint of the two jaw ends (the end of the bend for the hook).
    pub fn tip(&self) -> Vector3<f64> {
        self.tip
    }

    /// The ends of the two jaws (centre of each jaw's end face's inner edge), mm.
    pub fn jaw_ends(&self) -> [Vector3<f64>; 2] {
        let half = self.opening_rad / 2.0;
        let side = self.side;
        if self.kind == InstrumentKind::Hook {
            return [self.tip, self.tip];
        }
        [1.0, -1.0]
            .map(|s| self.hinge + (self.forward * half.cos() + side * (s * half.sin())) * self.jaw_length_mm)
    }

    /// Nearest hit before `t_max`.
    pub fn trace(&self, ray: &Ray, t_max: f64) -> Option<(Part, Hit)> {
        let mut best: Option<(Part, Hit)> = None;
        let mut limit = t_max;
        let parts =
            std::iter::once((Part::Shaft, &self.shaft)).chain(self.jaws.iter().map(|j| (Part::Jaw, j)));
        for ((part, shape), bounds) in parts.zip(self.bounds.iter().copied()) {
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
                match self.finish {
                    // Bands 1.5 mm wide every 6 mm starting 4 mm behind the hinge, and an
                    // insulation sleeve from 40 mm on.
                    ShaftFinish::Marked => {
                        let band = s > 4.0 && s < 34.0 && (s - 4.0).rem_euclid(6.0) < 1.5;
                        if band || s > 40.0 {
                            0.08
                        } else {
                            0.62
                        }
                    }
                    ShaftFinish::BrightMetal => 0.62,
                    // A metal collar of 3 mm behind the working end, black coating after it.
                    ShaftFinish::BlackCoated if s < 3.0 => 0.55,
                    ShaftFinish::BlackCoated => 0.05,
                }
            }
            Part::Jaw if self.kind == InstrumentKind::Hook => 0.55,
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
        let spec =
            (n.dot(&h).max(0.0) as f32).powi(40) * if albedo > 0.2 { 0.7 } else { 0.25 } * self.specular_gain;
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
        for corner in self.jaws.iter().flat_map(corners) {
            let p = view.to_cam(&corner);
            if let Ok(q) = cam.project(&Point3::from(p)) {
                lo = Point2::new(lo.x.min(q.x), lo.y.min(q.y));
                hi = Point2::new(hi.x.max(q.x), hi.y.max(q.y));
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
        for corner in self.jaws.iter().flat_map(corners) {
            let q = project(&Point3::from(corner))?;
            lo = Point2::new(lo.x.min(q.x), lo.y.min(q.y));
            hi = Point2::new(hi.x.max(q.x), hi.y.max(q.y));
        }
        let x0 = (lo.x + 0.5).floor().max(0.0) as i32;
        let y0 = (lo.y + 0.5).floor().max(0.0) as i32;
        let x1 = ((hi.x + 0.5).ceil() as i32).min(width as i32);
        let y1 = ((hi.y + 0.5).ceil() as i32).min(height as i32);
        (x1 > x0 && y1 > y0).then_some([x0, y0, x1 - x0, y1 - y0])
    }
}

/// The 8 corners of a box holding a part of the working end (a cuboid's own corners; a
/// cylinder's box along its axis).
fn corners(shape: &Shape) -> Vec<Vector3<f64>> {
    match shape {
        Shape::Cuboid {
            centre,
            axes,
            half_mm,
        } => (0..8)
            .map(|k| centre + axes * half_mm.component_mul(&corner_sign(k)))
            .collect(),
        Shape::Cylinder {
            base,
            axis,
            length_mm,
            radius_mm,
        } => {
            let a = axis
                .cross(&Vector3::x())
                .try_normalize(1e-9)
                .unwrap_or_else(|| axis.cross(&Vector3::y()).normalize());
            let b = axis.cross(&a);
            let centre = base + axis * (length_mm / 2.0);
            let axes = Matrix3::from_columns(&[*axis, a, b]);
            let half = Vector3::new(length_mm / 2.0, *radius_mm, *radius_mm);
            (0..8)
                .map(|k| centre + axes * half.component_mul(&corner_sign(k)))
                .collect()
        }
        _ => Vec::new(),
    }
}

/// Signs of corner `k` (0..8) of a box.
fn corner_sign(k: usize) -> Vector3<f64> {
    let s = |bit: usize| if k & bit == 0 { -1.0 } else { 1.0 };
    Vector3::new(s(1), s(2), s(4))
}
