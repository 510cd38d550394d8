//! Per-pixel ray casting through a [`CameraModel`], supersampled antialiasing, and the
//! image buffer / post-processing (blur, noise, 8-bit) shared by every scene kind.
//!
//! A sample at pixel `(u, v)` with sub-position `(i, j)` of an `n x n` grid looks through
//! the distorted pixel `(u + (i + 0.5) / n - 0.5, v + (j + 0.5) / n - 0.5)`; its ray is
//! the camera model's undistorted ray, so a rendered point lands exactly where
//! `CameraModel::project` (= OpenCV's `projectPoints`) puts it.

use std::path::Path;

use camera_model::CameraModel;
use nalgebra::{Matrix3, Point2, Vector3};
use opencv::core::{Mat, Size, Vector, CV_32FC3, CV_8UC3};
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

/// Camera-frame rays (`z = 1`) of every sample of an `n x n` supersampling grid. For a
/// camera without distortion they are computed on the fly; with distortion they are
/// undistorted once and cached (they do not change between frames).
#[derive(Debug, Clone)]
pub struct RayTable {
    width: usize,
    height: usize,
    n: usize,
    cached: Option<Vec<[f32; 3]>>,
    model: CameraModel,
}

/// Offset of sub-sample `i` of `n` from the pixel centre, px.
pub fn sub_offset(i: usize, n: usize) -> f64 {
    (i as f64 + 0.5) / n as f64 - 0.5
}

impl RayTable {
    pub fn new(model: &CameraModel, n: usize) -> Result<Self, SynthError> {
        let (width, height) = (model.size.width as usize, model.size.height as usize);
        let cached = if model.distortion.is_zero() {
            None
        } else {
            let rows: Result<Vec<Vec<[f32; 3]>>, SynthError> = (0..height * n)
                .into_par_iter()
                .map(|sv| {
                    let v = (sv / n) as f64 + sub_offset(sv % n, n);
                    (0..width * n)
                        .map(|su| {
                            let u = (su / n) as f64 + sub_offset(su % n, n);
                            let r = model.unproject(Point2::new(u, v))?;
                            Ok([r.x as f32, r.y as f32, 1.0])
                        })
                        .collect()
                })
                .collect();
            Some(rows?.into_iter().flatten().collect())
        };
        Ok(Self {
            width,
            height,
            n,
            cached,
            model: model.clone(),
        })
    }

    pub fn samples_per_side(&self) -> usize {
        self.n
    }

    /// Camera-frame ray of sample `(su, sv)` (sample-grid coordinates).
    pub fn ray(&self, su: usize, sv: usize) -> Vector3<f64> {
        match &self.cached {
            Some(c) => {
                let r = c[sv * self.width * self.n + su];
                Vector3::new(f64::from(r[0]), f64::from(r[1]), 1.0)
            }
            None => {
                let k = &self.model.intrinsics;
                let u = (su / self.n) as f64 + sub_offset(su % self.n, self.n);
                let v = (sv / self.n) as f64 + sub_offset(sv % self.n, self.n);
                Vector3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0)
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

/// Render every pixel of `view` as the mean of its `n x n` samples; `shade` returns the
/// colour seen along a world ray. Rows run in parallel.
pub fn render<F>(view: &View, rays: &RayTable, shade: F) -> RgbImage
where
    F: Fn(&Ray, usize, usize) -> [f32; 3] + Sync,
{
    let (w, h, n) = (rays.width, rays.height, rays.n);
    let inv = 1.0 / (n * n) as f32;
    let data: Vec<[f32; 3]> = (0..h)
        .into_par_iter()
        .flat_map_iter(|v| {
            let shade = &shade;
            (0..w).map(move |u| {
                let mut acc = [0.0f32; 3];
                for j in 0..n {
                    for i in 0..n {
                        let (su, sv) = (u * n + i, v * n + j);
                        let ray = view.world_ray(&rays.ray(su, sv));
                        let c = shade(&ray, su, sv);
                        acc[0] += c[0];
                        acc[1] += c[1];
                        acc[2] += c[2];
                    }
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
            let row_len = self.width * 3;
            let data = img.data_typed_mut::<f32>()?;
            data.par_chunks_mut(row_len).enumerate().for_each(|(v, row)| {
                let mut rng =
                    ChaCha8Rng::seed_from_u64(seed ^ (v as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
                for x in row.iter_mut() {
                    *x += normal.sample(&mut rng);
                }
            });
        }
        img.convert_to(&mut out, CV_8UC3, 1.0, 0.0)?;
        Ok(out)
    }
}

/// Write a `Mat` as PNG with maximum compression, atomically.
pub fn write_png(path: &Path, image: &Mat) -> Result<(), SynthError> {
    let mut buf = Vector::<u8>::new();
    let params = Vector::<i32>::from_slice(&[opencv::imgcodecs::IMWRITE_PNG_COMPRESSION, 9]);
    let ok = opencv::imgcodecs::imencode(".png", image, &mut buf, &params)?;
    if !ok {
        return Err(stereo_cv::CvError::file(path, "OpenCV could not encode the PNG").into());
    }
    stereo_cv::io::write_atomic(path, buf.as_slice())?;
    Ok(())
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

/// Progress bar on stderr (hidden when stderr is not a terminal).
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
    bar
}
