//! A list of textured objects, the nearest-hit query over it and Lambertian shading with a
//! fixed light (view independent, so both cameras see the same surface brightness).

use nalgebra::Vector3;

use crate::geom::{Hit, Ray, Shape};
use crate::noise::Noise3;

/// How a surface is coloured.
#[derive(Debug, Clone, PartialEq)]
pub enum Material {
    /// Multi-octave noise attached to the surface, blending two colours; `scale_mm` is the
    /// size of the coarsest octave.
    Noise {
        noise: Noise3,
        scale_mm: f64,
        octaves: u32,
        dark: [f32; 3],
        bright: [f32; 3],
    },
    /// Like `Noise`, with the noise's contrast multiplied by `gain` before clipping: blotches
    /// with sharp borders (corners for feature detectors).
    Blotches {
        noise: Noise3,
        scale_mm: f64,
        octaves: u32,
        gain: f64,
        dark: [f32; 3],
        bright: [f32; 3],
    },
    /// One colour (a flat, textureless region).
    Flat([f32; 3]),
}

impl Material {
    /// Albedo (linear RGB) at a point given in the shape's own frame.
    pub fn albedo(&self, p_local: &Vector3<f64>) -> [f32; 3] {
        match self {
            Material::Flat(c) => *c,
            Material::Noise {
                noise,
                scale_mm,
                octaves,
                dark,
                bright,
            } => {
                let t = (0.5 + 0.9 * noise.fbm(p_local, *scale_mm, *octaves)).clamp(0.0, 1.0) as f32;
                mix(dark, bright, t)
            }
            Material::Blotches {
                noise,
                scale_mm,
                octaves,
                gain,
                dark,
                bright,
            } => {
                let t = (0.5 + 0.9 * gain * noise.fbm(p_local, *scale_mm, *octaves)).clamp(0.0, 1.0) as f32;
                mix(dark, bright, t)
            }
        }
    }

    pub fn is_flat(&self) -> bool {
        matches!(self, Material::Flat(_))
    }
}

pub fn mix(a: &[f32; 3], b: &[f32; 3], t: f32) -> [f32; 3] {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

/// One object of a scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    pub shape: Shape,
    pub material: Material,
    /// Bounding sphere of the shape (centre, radius), for fast rejection.
    bounds: Option<(Vector3<f64>, f64)>,
}

impl Object {
    pub fn new(shape: Shape, material: Material) -> Self {
        let bounds = shape.bounds();
        Self {
            shape,
            material,
            bounds,
        }
    }
}

/// A static scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub objects: Vec<Object>,
    /// Unit vector towards the light (world frame).
    pub light_dir: Vector3<f64>,
    /// Ambient light fraction, 0..1.
    pub ambient: f32,
    /// Colour where a ray hits nothing.
    pub sky: [f32; 3],
}

impl Scene {
    /// Nearest object hit with `t < t_max`: (object index, hit).
    pub fn trace(&self, ray: &Ray, t_max: f64) -> Option<(usize, Hit)> {
        let mut best: Option<(usize, Hit)> = None;
        let mut limit = t_max;
        for (i, o) in self.objects.iter().enumerate() {
            if !crate::geom::may_hit(o.bounds, ray, limit) {
                continue;
            }
            if let Some(h) = o.shape.intersect(ray, limit) {
                limit = h.t;
                best = Some((i, h));
            }
        }
        best
    }

    /// Colour seen along a ray.
    pub fn shade(&self, ray: &Ray) -> [f32; 3] {
        match self.trace(ray, f64::INFINITY) {
            None => self.sky,
            Some((i, hit)) => self.shade_hit(i, ray, &hit),
        }
    }

    /// Colour of a known hit.
    pub fn shade_hit(&self, index: usize, ray: &Ray, hit: &Hit) -> [f32; 3] {
        let o = &self.objects[index];
        let p = ray.origin + ray.dir * hit.t;
        let albedo = o.material.albedo(&o.shape.local(&p));
        // Two-sided Lambert: a surface seen from its back is lit as its front.
        let n = if hit.normal.dot(&ray.dir) > 0.0 {
            -hit.normal
        } else {
            hit.normal
        };
        let lambert = n.dot(&self.light_dir).max(0.0) as f32;
        let k = self.ambient + (1.0 - self.ambient) * lambert;
        [albedo[0] * k, albedo[1] * k, albedo[2] * k]
    }

    /// True when something lies strictly between `from` and `to` (a shadow-ray test, used
    /// for occlusion: `to` is a surface point, `from` another camera's centre).
    pub fn blocked(&self, from: &Vector3<f64>, to: &Vector3<f64>) -> bool {
        let ray = Ray {
            origin: *from,
            dir: to - from,
        };
        self.trace(&ray, 1.0 - 1e-7).is_some()
    }
}
