//! Per-pixel ray casting through a [`CameraModel`], supersampled antialiasing, and the
//! image buffer / post-processing (blur, noise, 8-bit) shared by every scene kind.
//!
//! A sample of pixel `(u, v)` looks through the distorted pixel `(u + dx, v + dy)` with
//! `(dx, dy)` from [`sample_offsets`]; its ray is the camera model's undistorted ray, so a rendered point lands exactly where
//! `CameraModel::project` (= OpenCV's `projectPoints`) puts it.

use std::path::Path;

use camera_model::CameraModel;
use nalgebra::{Matrix3, Point2, Vector3};
use opencv::core::{Mat, Size, CV_32FC3, CV_8UC3};
use opencv::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

use crate::geom::Ray;
use crate::SynthError;

/// A camera placed in a scene's world frame.
#[derive(Debug, Clone)]
pub struct View {
    pub model: CameraModel,
    /// Rotation taking camera-frame vectors into the world frame.
    pub r_world_cam: Matrix3<f64>,
    /// Optical centre in the world frame, mm.
    pub centre_world_mm: Vector3<f64>,
}

/// Camera-frame rays (`z = 1`) of every sample of every pixel. For a camera without
/// distortion they are computed on the fly; with distortion they are undistorted once and
/// cached (they do not change between frames).
#[derive(Debug, Clone)]
pub struct RayTable {
    width: usize,
    height: usize,
    offsets: Vec<(f64, f64)>,
    cached: Option<Vec<[f32; 3]>>,
    model: CameraModel,
}

/// Sub-pixel sample offsets (from the pixel centre, px) of `n * n` samples: a rank-1 lattice
/// `((k + 1/2) / N, ((k g) mod N + 1/2) / N)` whose generator `g` maximises the smallest
/// distance between samples. Unlike a square grid, every sample has its own column and row,
/// so near-horizontal and near-vertical edges get `N` coverage levels, not `n`.
pub fn sample_offsets(n: usize) -> Vec<(f64, f64)> {
    let count = n * n;
    if count == 1 {
        return vec![(0.0, 0.0)];
    }
    let gcd = |mut a: usize, mut b: usize| {
        while b != 0 {
            (a, b) = (b, a % b);
        }
        a
    };
    let torus = |d: f64| d.abs().min(1.0 - d.abs());
    let mut best = (1usize, -1.0f64);
    for g in 1..count {
        if gcd(g, count) != 1 {
            continue;
        }
        let min_d = (1..count)
            .map(|k| {
                let dx = k as f64 / count as f64;
                let dy = ((k * g) % count) as f64 / count as f64;
                torus(dx).hypot(torus(dy))
            })
            .fold(f64::INFINITY, f64::min);
        if min_d > best.1 + 1e-12 {
            best = (g, min_d);
        }
    }
    (0..count)
        .map(|k| {
            let x = (k as f64 + 0.5) / count as f64 - 0.5;
            let y = (((k * best.0) % count) as f64 + 0.5) / count as f64 - 0.5;
            (x, y)
        })
        .collect()
}

impl RayTable {
    /// Rays for `n * n` samples per pixel.
    pub fn new(model: &CameraModel, n: usize) -> Result<Self, SynthError> {
        let (width, height) = (model.size.width as usize, model.size.height as usize);
        let offsets = sample_offsets(n);
        const MAX_TABLE_BYTES: usize = 1 << 30;
        let bytes = width * height * offsets.len() * std::mem::size_of::<[f32; 3]>();
        if !model.distortion.is_zero() && bytes > MAX_TABLE_BYTES {
            return Err(SynthError::param(
                "supersample",
                format!(
                    "{n}x{n} samples of a distorted {}x{} camera need a {} MB ray table (limit {} MB)",
                    width,
                    height,
                    bytes >> 20,
                    MAX_TABLE_BYTES >> 20
                ),
            ));
        }
        let cached = if model.distortion.is_zero() {
            None
        } else {
            let rows: Result<Vec<Vec<[f32; 3]>>, SynthError> = (0..height)
                .into_par_iter()
                .map(|v| {
                    let mut row = Vec::with_capacity(width * offsets.len());
                    for u in 0..width {
                        for (dx, dy) in &offsets {
                            let r = model.unproject(Point2::new(u as f64 + dx, v as f64 + dy))?;
                            row.push([r.x as f32, r.y as f32, 1.0]);
                        }
                    }
                    Ok(row)
                })
                .collect();
            Some(rows?.concat())
        };
        Ok(Self {
            width,
            height,
            offsets,
            cached,
            model: model.clone(),
        })
    }

    /// Samples per pixel.
    pub fn samples(&self) -> usize {
        self.offsets.len()
    }

    /// Camera-frame ray of sample `k` of pixel `(u, v)`.
    pub fn ray(&self, u: usize, v: usize, k: usize) -> Vector3<f64> {
        let n = self.offsets.len();
        match &self.cached {
            Some(c) => {
                let r = c[(v * self.width + u) * n + k];
                Vector3::new(f64::from(r[0]), f64::from(r[1]), 1.0)
            }
            None => {
                let i = &self.model.intrinsics;
                let (dx, dy) = self.offsets[k];
                Vector3::new((u as f64 + dx - i.cx) / i.fx, (v as f64 + dy - i.cy) / i.fy, 1.0)
            }
        }
    }
}

impl View {
    /// World-frame ray through a camera-frame direction.
    pub fn world_ray(&self, dir_cam: &Vector3<f64>) -> Ray {
        Ray {
            origin: self.centre_world_mm,
            dir: self.r_world_cam * dir_cam,
        }
    }

    /// World-frame ray through the centre of pixel `(u, v)` (exact undistortion).
    pub fn pixel_ray(&self, u: f64, v: f64) -> Result<Ray, SynthError> {
        Ok(self.world_ray(&self.model.unproject(Point2::new(u, v))?))
    }

    /// World point to camera frame.
    pub fn to_cam(&self, p_world: &Vector3<f64>) -> Vector3<f64> {
        self.r_world_cam.transpose() * (p_world - self.centre_world_mm)
    }
}

/// A linear RGB float image, values nominally in [0, 1], row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbImage {
    pub width: usize,
    pub height: usize,
    pub data: Vec<[f32; 3]>,
}

/// Render every pixel of `view` as the mean of its samples; `shade(ray, sample)` returns
/// the colour seen along a world ray (`sample = (v * width + u) * samples + k`, for callers
/// that cache per-sample results). Rows run in parallel.
pub fn render<F>(view: &View, rays: &RayTable, shade: F) -> RgbImage
where
    F: Fn(&Ray, usize) -> [f32; 3] + Sync,
{
    let (w, h, n) = (rays.width, rays.height, rays.samples());
    let inv = 1.0 / n as f32;
    let data: Vec<[f32; 3]> = (0..h)
        .into_par_iter()
        .flat_map_iter(|v| {
            let shade = &shade;
            (0..w).map(move |u| {
                let mut acc = [0.0f32; 3];
                for k in 0..n {
                    let ray = view.world_ray(&rays.ray(u, v, k));
                    let c = shade(&ray, (v * w + u) * n + k);
                    acc[0] += c[0];
                    acc[1] += c[1];
                    acc[2] += c[2];
                }
                [acc[0] * inv, acc[1] * inv, acc[2] * inv]
            })
        })
        .collect();
    RgbImage {
        width: w,
        height: h,
        data,
    }
}

/// Sensor effects applied after rendering.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensor {
    /// Gaussian blur sigma in pixels (0 = none).
    #[serde(default)]
    pub blur_px: f64,
    /// Standard deviation of additive Gaussian noise, in 8-bit grey levels (0 = none).
    #[serde(default)]
    pub noise_sigma: f64,
}

impl Sensor {
    pub fn check(&self) -> Result<(), SynthError> {
        if !(self.blur_px.is_finite() && (0.0..=20.0).contains(&self.blur_px)) {
            return Err(SynthError::param(
                "blur_px",
                format!("must be in 0..=20, got {}", self.blur_px),
            ));
        }
        if !(self.noise_sigma.is_finite() && (0.0..=100.0).contains(&self.noise_sigma)) {
            return Err(SynthError::param(
                "noise_sigma",
                format!("must be in 0..=100 grey levels, got {}", self.noise_sigma),
            ));
        }
        Ok(())
    }
}

impl RgbImage {
    /// An 8-bit BGR `Mat` after blur and noise (noise seeded by `seed`, row by row, so the
    /// result does not depend on the thread count).
    pub fn to_bgr8(&self, sensor: &Sensor, seed: u64) -> Result<Mat, SynthError> {
        let mut flat: Vec<f32> = Vec::with_capacity(self.data.len() * 3);
        for c in &self.data {
            flat.extend_from_slice(&[c[2] * 255.0, c[1] * 255.0, c[0] * 255.0]);
        }
        let mut img = Mat::from_slice(&flat)?
            .reshape(3, self.height as i32)?
            .try_clone()?;
        debug_assert_eq!(img.typ(), CV_32FC3);
        if sensor.blur_px > 0.0 {
            let mut out = Mat::default();
            opencv::imgproc::gaussian_blur(
                &img,
                &mut out,
                Size::new(0, 0),
                sensor.blur_px,
                sensor.blur_px,
                opencv::core::BORDER_REFLECT_101,
            )?;
            img = out;
        }
        let mut out = Mat::default();
        if sensor.noise_sigma > 0.0 {
            let normal = Normal::new(0.0f32, sensor.noise_sigma as f32)
                .map_err(|e| SynthError::param("noise_sigma", e.to_string()))?;
            let width = self.width;
            let data = img.data_typed_mut::<opencv::core::Vec3f>()?;
            data.par_chunks_mut(width).enumerate().for_each(|(v, row)| {
                let mut rng =
                    ChaCha8Rng::seed_from_u64(seed ^ (v as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
                for px in row.iter_mut() {
                    for c in px.0.iter_mut() {
                        *c += normal.sample(&mut rng);
                    }
                }
            });
        }
        img.convert_to(&mut out, CV_8UC3, 1.0, 0.0)?;
        Ok(out)
    }
}

/// Write a `Mat` as PNG with maximum compression, atomically.
pub fn write_png(path: &Path, image: &Mat) -> Result<(), SynthError> {
    let params = [opencv::imgcodecs::IMWRITE_PNG_COMPRESSION, 9];
    Ok(stereo_cv::io::write_image_with(path, image, &params)?)
}

/// A single-channel 8-bit `Mat` from row-major bytes.
pub fn mask_mat(width: usize, height: usize, bytes: &[u8]) -> Result<Mat, SynthError> {
    if bytes.len() != width * height {
        return Err(SynthError::param(
            "mask",
            format!("{} bytes for a {width}x{height} mask", bytes.len()),
        ));
    }
    Ok(Mat::from_slice(bytes)?.reshape(1, height as i32)?.try_clone()?)
}

/// Create the output folder (and parents), with an error that names it.
pub fn ensure_dir(dir: &Path) -> Result<(), SynthError> {
    std::fs::create_dir_all(dir).map_err(|e| SynthError::io(dir, e))?;
    // Probe writability now, so a read-only folder fails before a long render.
    let probe = tempfile::Builder::new()
        .prefix(".probe-")
        .tempfile_in(dir)
        .map_err(|e| SynthError::io(dir, e))?;
    drop(probe);
    Ok(())
}

/// Progress bar on stderr (hidden when stderr is not a terminal, and under `-q` or `-v`).
pub fn progress(len: u64, what: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{msg:12} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(what.to_string());
    if !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    stereo_cli::progress(bar)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensor_noise_is_seeded_and_blur_smooths() {
        let img = RgbImage {
            width: 64,
            height: 48,
            data: (0..64 * 48)
                .map(|i| {
                    if (i / 64 + i % 64) % 2 == 0 {
                        [0.2; 3]
                    } else {
                        [0.8; 3]
                    }
                })
                .collect(),
        };
        let noisy = Sensor {
            blur_px: 0.0,
            noise_sigma: 4.0,
        };
        let a = img.to_bgr8(&noisy, 1).unwrap();
        let b = img.to_bgr8(&noisy, 1).unwrap();
        let c = img.to_bgr8(&noisy, 2).unwrap();
        let clean = img.to_bgr8(&Sensor::default(), 1).unwrap();
        assert_eq!(a.data_bytes().unwrap(), b.data_bytes().unwrap());
        assert_ne!(a.data_bytes().unwrap(), c.data_bytes().unwrap());
        assert_ne!(a.data_bytes().unwrap(), clean.data_bytes().unwrap());
        let blurred = img
            .to_bgr8(
                &Sensor {
                    blur_px: 1.5,
                    noise_sigma: 0.0,
                },
                1,
            )
            .unwrap();
        let spread = |m: &Mat| {
            let d = m.data_bytes().unwrap();
            let (lo, hi) = d.iter().fold((255u8, 0u8), |(l, h), &x| (l.min(x), h.max(x)));
            i32::from(hi) - i32::from(lo)
        };
        assert!(spread(&blurred) < spread(&clean) / 2);
    }

    #[test]
    fn sample_offsets_have_distinct_rows_and_columns_inside_the_pixel() {
        for n in 1..=6 {
            let o = sample_offsets(n);
            assert_eq!(o.len(), n * n);
            let mut xs: Vec<i64> = o.iter().map(|p| (p.0 * 1e9) as i64).collect();
            let mut ys: Vec<i64> = o.iter().map(|p| (p.1 * 1e9) as i64).collect();
            xs.sort_unstable();
            xs.dedup();
            ys.sort_unstable();
            ys.dedup();
            assert_eq!((xs.len(), ys.len()), (n * n, n * n));
            assert!(o.iter().all(|p| p.0.abs() < 0.5 && p.1.abs() < 0.5));
            let mean = o.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
            assert!(
                mean.0.abs() < 1e-9 && mean.1.abs() < 1e-9,
                "samples centred on the pixel"
            );
        }
    }
}
