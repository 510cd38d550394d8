//! A tissue-like curved surface for the laparoscope scene: a smooth height field `z = h(x, y)`
//! in the left camera frame (mm) with a vessel-like texture attached to it.

use nalgebra::Vector3;
use rand::Rng;

use crate::geom::Ray;
use crate::noise::Noise3;
use crate::scene::mix;

/// A height field of a bowl plus Gaussian bumps and a gentle wave.
#[derive(Debug, Clone, PartialEq)]
pub struct Tissue {
    pub base_z_mm: f64,
    /// Bowl curvature, 1/mm (`z += curvature * (x^2 + y^2)`).
    pub curvature: f64,
    /// Bumps: (x_mm, y_mm, amplitude_mm, sigma_mm).
    pub bumps: Vec<[f64; 4]>,
    pub wave_phase: [f64; 2],
    pub noise: Noise3,
}

impl Tissue {
    /// A random surface at about `base_z_mm` depth.
    pub fn random<R: Rng>(base_z_mm: f64, rng: &mut R) -> Self {
        let bumps = (0..6)
            .map(|_| {
                [
                    rng.gen_range(-50.0..50.0),
                    rng.gen_range(-30.0..30.0),
                    rng.gen_range(-7.0..7.0),
                    rng.gen_range(8.0..20.0),
                ]
            })
            .collect();
        Self {
            base_z_mm,
            curvature: 0.003,
            bumps,
            wave_phase: [rng.gen_range(0.0..6.3), rng.gen_range(0.0..6.3)],
            noise: Noise3::new(rng.gen()),
        }
    }

    /// Depth of the surface at `(x, y)`, mm.
    pub fn height(&self, x: f64, y: f64) -> f64 {
        let mut z = self.base_z_mm + self.curvature * (x * x + y * y);
        for b in &self.bumps {
            let (dx, dy) = (x - b[0], y - b[1]);
            z += b[2] * (-(dx * dx + dy * dy) / (2.0 * b[3] * b[3])).exp();
        }
        z + 1.5 * (x / 9.0 + self.wave_phase[0]).sin() * (y / 11.0 + self.wave_phase[1]).cos()
    }

    /// Ray parameter of the first hit (Newton on `o.z + t d.z - h(o + t d)`), if any.
    pub fn intersect(&self, ray: &Ray) -> Option<f64> {
        let f = |t: f64| {
            let p = ray.origin + ray.dir * t;
            p.z - self.height(p.x, p.y)
        };
        if ray.dir.z <= 0.0 {
            return None;
        }
        let mut t = (self.base_z_mm - ray.origin.z) / ray.dir.z;
        for _ in 0..40 {
            let ft = f(t);
            if ft.abs() < 1e-8 {
                return (t > 0.0).then_some(t);
            }
            let h = 1e-4;
            let df = (f(t + h) - f(t - h)) / (2.0 * h);
            if df.abs() < 1e-6 {
                return None;
            }
            t -= ft / df;
        }
        (f(t).abs() < 1e-5 && t > 0.0).then_some(t)
    }

    /// Unit normal at `(x, y)` pointing towards the camera (`-z` side).
    pub fn normal(&self, x: f64, y: f64) -> Vector3<f64> {
        let e = 1e-4;
        let hx = (self.height(x + e, y) - self.height(x - e, y)) / (2.0 * e);
        let hy = (self.height(x, y + e) - self.height(x, y - e)) / (2.0 * e);
        Vector3::new(hx, hy, -1.0).normalize()
    }

    /// Albedo at a surface point: pink mottled tissue with two scales of dark red vessels
    /// and a fine grain.
    pub fn albedo(&self, p: &Vector3<f64>) -> [f32; 3] {
        let n = &self.noise;
        let mottle = (0.5 + 0.8 * n.fbm(p, 4.0, 3)).clamp(0.0, 1.0) as f32;
        let grain = (0.5 + 0.8 * n.fbm(&(p + Vector3::new(31.0, 7.0, 3.0)), 0.7, 2)).clamp(0.0, 1.0) as f32;
        let mut c = mix(&[0.72, 0.30, 0.32], &[0.96, 0.62, 0.58], mottle);
        c = mix(&c, &[c[0] * 0.8, c[1] * 0.7, c[2] * 0.7], grain);
        let big = n.fbm(&(p + Vector3::new(100.0, 0.0, 0.0)), 16.0, 3).abs();
        let small = n.fbm(&(p + Vector3::new(0.0, 100.0, 0.0)), 5.0, 2).abs();
        let vessel_big = (1.0 - big / 0.045).clamp(0.0, 1.0) as f32;
        let vessel_small = (1.0 - small / 0.03).clamp(0.0, 1.0) as f32;
        c = mix(&c, &[0.45, 0.05, 0.08], vessel_big * vessel_big * 0.9);
        mix(&c, &[0.55, 0.12, 0.15], vessel_small * 0.6)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn ray_hits_the_height_field_on_its_surface() {
        let t = Tissue::random(95.0, &mut rand_chacha::ChaCha8Rng::seed_from_u64(1));
        for (x, y) in [(0.0, 0.0), (0.4, -0.2), (-0.5, 0.3)] {
            let ray = Ray {
                origin: Vector3::new(5.0, 0.0, 0.0),
                dir: Vector3::new(x, y, 1.0),
            };
            let s = t.intersect(&ray).unwrap();
            let p = ray.origin + ray.dir * s;
            assert!((p.z - t.height(p.x, p.y)).abs() < 1e-6);
            assert!((70.0..130.0).contains(&p.z), "{}", p.z);
        }
    }
}
