//! Seeded procedural noise evaluated in surface (3D) coordinates, so that both cameras see
//! the same texture on a surface.

use nalgebra::Vector3;

/// Multi-octave 3D value noise with a quintic fade; the same seed gives the same values on
/// every machine (integer hashing, no global state).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise3 {
    seed: u32,
}

fn hash3(x: i32, y: i32, z: i32, seed: u32) -> u32 {
    let mut h = seed.wrapping_mul(0x9E37_79B1)
        ^ (x as u32).wrapping_mul(0x85EB_CA6B)
        ^ (y as u32).wrapping_mul(0xC2B2_AE35)
        ^ (z as u32).wrapping_mul(0x27D4_EB2F);
    h ^= h >> 15;
    h = h.wrapping_mul(0x2C1B_3C6D);
    h ^= h >> 12;
    h = h.wrapping_mul(0x297A_2D39);
    h ^= h >> 15;
    h
}

fn lattice(x: i32, y: i32, z: i32, seed: u32) -> f64 {
    // Uniform in [-1, 1].
    f64::from(hash3(x, y, z, seed) >> 8) / f64::from(1u32 << 23) - 1.0
}

/// `floor` for the lattice (inputs far below `i32::MAX`); avoids a libm call.
fn fast_floor(x: f64) -> i32 {
    let i = x as i32;
    if f64::from(i) > x {
        i - 1
    } else {
        i
    }
}

fn fade(t: f64) -> f64 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

impl Noise3 {
    pub fn new(seed: u32) -> Self {
        Self { seed }
    }

    /// One octave of value noise at `p` (lattice spacing 1), in [-1, 1].
    pub fn value(&self, p: &Vector3<f64>, octave_seed: u32) -> f64 {
        let seed = self.seed.wrapping_add(octave_seed.wrapping_mul(0x6A09_E667));
        let (ix, iy, iz) = (fast_floor(p.x), fast_floor(p.y), fast_floor(p.z));
        let (fx, fy, fz) = (f64::from(ix), f64::from(iy), f64::from(iz));
        let (tx, ty, tz) = (fade(p.x - fx), fade(p.y - fy), fade(p.z - fz));
        let mut acc = [0.0f64; 4];
        for (k, slot) in acc.iter_mut().enumerate() {
            let dy = (k & 1) as i32;
            let dz = (k >> 1) as i32;
            let a = lattice(ix, iy + dy, iz + dz, seed);
            let b = lattice(ix + 1, iy + dy, iz + dz, seed);
            *slot = a + (b - a) * tx;
        }
        let y0 = acc[0] + (acc[1] - acc[0]) * ty;
        let y1 = acc[2] + (acc[3] - acc[2]) * ty;
        y0 + (y1 - y0) * tz
    }

    /// Fractal sum of `octaves` octaves (lacunarity 2, gain 0.5) at `p / scale`, normalised
    /// to about [-1, 1].
    pub fn fbm(&self, p: &Vector3<f64>, scale: f64, octaves: u32) -> f64 {
        let mut q = p / scale;
        let (mut amp, mut sum, mut norm) = (1.0, 0.0, 0.0);
        for o in 0..octaves {
            sum += amp * self.value(&q, o);
            norm += amp;
            amp *= 0.5;
            // Rotate-ish and scale so octaves do not share lattice planes.
            q = Vector3::new(q.y * 2.0 + 17.3, q.z * 2.0 - 5.1, q.x * 2.0 + 9.7);
        }
        sum / norm
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_is_deterministic_bounded_and_seed_dependent() {
        let a = Noise3::new(1);
        let b = Noise3::new(2);
        let mut differs = 0;
        for i in 0..500 {
            let p = Vector3::new(i as f64 * 0.37, i as f64 * -0.11, 3.3 + i as f64 * 0.05);
            let va = a.fbm(&p, 1.7, 4);
            assert_eq!(va, Noise3::new(1).fbm(&p, 1.7, 4));
            assert!((-1.0..=1.0).contains(&va));
            if (va - b.fbm(&p, 1.7, 4)).abs() > 1e-6 {
                differs += 1;
            }
        }
        assert!(differs > 450);
    }

    #[test]
    fn noise_is_continuous() {
        let n = Noise3::new(9);
        let p = Vector3::new(0.999_999, 2.0, 3.5);
        let q = Vector3::new(1.000_001, 2.0, 3.5);
        assert!((n.value(&p, 0) - n.value(&q, 0)).abs() < 1e-4);
    }
}
