//! Textured stereo pairs with dense exact truth: a tilted background plane and several
//! spheres, cylinders, boxes and tilted rectangles at different depths that occlude each
//! other. Rectified by default; `unrectified` renders a raw pair through a distorted,
//! slightly rotated rig.
//!
//! Truth (left image, evaluated at pixel centres): disparity `d = u_left - u_right` of the
//! surface point seen there (rectified pairs only), its depth `Z` in the left camera frame,
//! and the occlusion mask: 255 where that point is hidden from the right camera by another
//! surface or projects outside the right image (or where the ray hits nothing), 0 where it
//! is visible in both views. Disparity and depth are `+inf` where the ray hits nothing or the
//! point is occluded.

use std::path::Path;

use camera_model::{Calibration, StereoRig};
use nalgebra::{Matrix3, Point3, Vector3};
use opencv::core::Mat;
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use stereo_cv::io::{write_atomic, write_pfm, FloatImage};

use crate::geom::{rotation, Shape};
use crate::noise::Noise3;
use crate::render::{ensure_dir, mask_mat, render, write_png, RayTable, Sensor, View};
use crate::rig::{check_size, rectified_calibration, rectified_rig, rig_views, unrectified_rig};
use crate::scene::{Material, Object, Scene};
use crate::SynthError;

/// Parameters of a textured pair.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PairScene {
    pub width: u32,
    pub height: u32,
    pub focal_px: f64,
    pub baseline_mm: f64,
    /// Smallest disparity of the scene (the far background), px.
    pub min_disparity_px: f64,
    /// Largest disparity of the scene (the nearest surface), px.
    pub max_disparity_px: f64,
    /// Number of foreground objects.
    pub objects: usize,
    /// Samples per pixel side for antialiasing (n x n samples).
    pub supersample: usize,
    /// Make some objects flat-coloured (textureless) and write `textured.png`.
    pub flat_regions: bool,
    /// Render a raw pair through a distorted, slightly rotated rig instead of a rectified one.
    pub unrectified: bool,
    pub sensor: Sensor,
}

impl Default for PairScene {
    fn default() -> Self {
        Self {
            width: 640,
            height: 480,
            focal_px: 500.0,
            baseline_mm: 60.0,
            min_disparity_px: 5.0,
            max_disparity_px: 100.0,
            objects: 7,
            supersample: 2,
            flat_regions: false,
            unrectified: false,
            sensor: Sensor::default(),
        }
    }
}

impl PairScene {
    pub fn check(&self) -> Result<(), SynthError> {
        check_size(self.width, self.height)?;
        if !(self.focal_px.is_finite() && self.focal_px > 10.0) {
            return Err(SynthError::param(
                "focal_px",
                format!("must be > 10 px, got {}", self.focal_px),
            ));
        }
        if !(self.baseline_mm.is_finite() && self.baseline_mm > 0.0) {
            return Err(SynthError::param(
                "baseline_mm",
                format!("must be > 0, got {}", self.baseline_mm),
            ));
        }
        if !(self.min_disparity_px > 0.5 && self.max_disparity_px >= 3.0 * self.min_disparity_px) {
            return Err(SynthError::param(
                "min_disparity_px/max_disparity_px",
                format!(
                    "need min > 0.5 px and max >= 3 * min, got {}..{}",
                    self.min_disparity_px, self.max_disparity_px
                ),
            ));
        }
        if self.objects > 64 {
            return Err(SynthError::param(
                "objects",
                format!("at most 64, got {}", self.objects),
            ));
        }
        if !(1..=8).contains(&self.supersample) {
            return Err(SynthError::param(
                "supersample",
                format!("must be in 1..=8, got {}", self.supersample),
            ));
        }
        self.sensor.check()
    }
}

/// A rendered pair and its truth.
#[derive(Debug)]
pub struct RenderedPair {
    /// Left and right images, 8-bit BGR.
    pub left: Mat,
    pub right: Mat,
    /// The true rig; for rectified pairs with its (identity) rectification.
    pub calibration: Calibration,
    /// Disparity of the left image, px (`None` for unrectified pairs, where it is undefined).
    pub disparity: Option<FloatImage>,
    /// Depth `Z` (left camera frame, mm) of each left pixel.
    pub depth_mm: FloatImage,
    /// 255 = occluded in the right view (or no surface), 0 = visible in both; row-major.
    pub occlusion: Vec<u8>,
    /// 255 = textured surface, 0 = flat region or no surface; row-major.
    pub textured: Vec<u8>,
}

fn random_colour(rng: &mut ChaCha8Rng) -> ([f32; 3], [f32; 3]) {
    let base = [
        rng.gen_range(0.3f32..1.0),
        rng.gen_range(0.3f32..1.0),
        rng.gen_range(0.3f32..1.0),
    ];
    let m = base.iter().cloned().fold(0.0f32, f32::max);
    let bright = [base[0] / m * 0.95, base[1] / m * 0.95, base[2] / m * 0.95];
    let dark = [bright[0] * 0.08, bright[1] * 0.08, bright[2] * 0.08];
    (dark, bright)
}

fn random_rotation(rng: &mut ChaCha8Rng, max_deg: f64) -> Matrix3<f64> {
    let axis = Vector3::new(
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.0..1.0),
    );
    rotation(&axis, rng.gen_range(-max_deg..max_deg).to_radians())
}

/// The scene of a pair, drawn from `rng` (world frame = left camera frame).
fn build_scene(p: &PairScene, rng: &mut ChaCha8Rng) -> Scene {
    let fb = p.focal_px * p.baseline_mm;
    let z_near = fb / p.max_disparity_px;
    let half_w = f64::from(p.width) / (2.0 * p.focal_px);
    let half_h = f64::from(p.height) / (2.0 * p.focal_px);
    let mut objects = Vec::new();
    let texture = |rng: &mut ChaCha8Rng, z: f64, flat: bool| {
        let (dark, bright) = random_colour(rng);
        if flat {
            Material::Flat(crate::scene::mix(&dark, &bright, 0.6))
        } else {
            Material::Noise {
                noise: Noise3::new(rng.gen()),
                scale_mm: z * 8.0 / p.focal_px,
                octaves: 3,
                dark,
                bright,
            }
        }
    };
    // Background: a plane at 1.6 x the smallest disparity, tilted by up to 12 deg per axis
    // (its disparity then stays above min_disparity_px over the whole view).
    let z_bg = fb / (1.6 * p.min_disparity_px);
    let tilt = rotation(&Vector3::x(), rng.gen_range(-12.0f64..12.0).to_radians())
        * rotation(&Vector3::y(), rng.gen_range(-12.0f64..12.0).to_radians());
    let material = texture(rng, z_bg, false);
    objects.push(Object::new(
        Shape::Plane {
            point: Vector3::new(0.0, 0.0, z_bg),
            normal: tilt * Vector3::new(0.0, 0.0, -1.0),
        },
        material,
    ));
    let d_lo = (2.5 * p.min_disparity_px).min(0.5 * p.max_disparity_px);
    let d_hi = 0.85 * p.max_disparity_px;
    for k in 0..p.objects {
        let d = rng.gen_range(d_lo..d_hi);
        let z = fb / d;
        let centre = Vector3::new(
            z * rng.gen_range(-0.85..0.85) * half_w,
            z * rng.gen_range(-0.8..0.8) * half_h,
            z,
        );
        // Keep the nearest point of the object behind z_near (max disparity).
        let room = (z - 1.05 * z_near).max(0.0);
        let flat = p.flat_regions && k % 3 == 1;
        let material = texture(rng, z, flat);
        let shape = match rng.gen_range(0..4) {
            0 => Shape::Sphere {
                centre,
                radius_mm: (z * rng.gen_range(0.06..0.16)).min(room),
            },
            1 => {
                let axis = random_rotation(rng, 35.0) * Vector3::y();
                let length_mm = z * rng.gen_range(0.4..1.0) * half_h * 2.0;
                Shape::Cylinder {
                    base: centre - axis * (length_mm / 2.0),
                    axis,
                    length_mm,
                    radius_mm: (z * rng.gen_range(0.04..0.1)).min(room / 2.0),
                }
            }
            2 => {
                let half = Vector3::new(
                    z * rng.gen_range(0.05..0.14),
                    z * rng.gen_range(0.05..0.14),
                    z * rng.gen_range(0.03..0.1),
                );
                let scale = (room / half.norm()).min(1.0);
                Shape::Cuboid {
                    centre,
                    axes: random_rotation(rng, 40.0),
                    half_mm: half * scale,
                }
            }
            _ => {
                let r = random_rotation(rng, 50.0);
                let (hu, hv) = (z * rng.gen_range(0.08..0.22), z * rng.gen_range(0.08..0.22));
                let scale = (room / hu.hypot(hv)).min(1.0);
                Shape::Rect {
                    centre,
                    axis_u: r * Vector3::x(),
                    axis_v: r * Vector3::y(),
                    half_u_mm: hu * scale,
                    half_v_mm: hv * scale,
                }
            }
        };
        objects.push(Object::new(shape, material));
    }
    Scene {
        objects,
        light_dir: Vector3::new(-0.35, -0.5, -0.8).normalize(),
        ambient: 0.45,
        sky: [0.0, 0.0, 0.0],
    }
}

/// Render a pair from `seed` (bit-for-bit reproducible).
pub fn render_pair(p: &PairScene, seed: u64) -> Result<RenderedPair, SynthError> {
    render_pair_through(p, seed, None)
}

/// Render a raw (unrectified) pair through a given rig, for example a calibration set's true
/// rig, so that a calibration estimated from that set can rectify it. The rig's image size,
/// focal length and baseline replace the scene's; like `unrectified`, no disparity truth.
pub fn render_pair_with_rig(p: &PairScene, seed: u64, rig: &StereoRig) -> Result<RenderedPair, SynthError> {
    let mut scene = p.clone();
    scene.width = rig.left.size.width;
    scene.height = rig.left.size.height;
    scene.focal_px = rig.left.intrinsics.fx;
    scene.baseline_mm = rig.baseline_mm();
    scene.unrectified = true;
    render_pair_through(&scene, seed, Some(rig))
}

fn render_pair_through(
    p: &PairScene,
    seed: u64,
    given: Option<&StereoRig>,
) -> Result<RenderedPair, SynthError> {
    p.check()?;
    let size = check_size(p.width, p.height)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let rig = match given {
        Some(rig) => rig.clone(),
        None if p.unrectified => unrectified_rig(size, p.focal_px, p.baseline_mm, &mut rng)?,
        None => rectified_rig(size, p.focal_px, p.baseline_mm)?,
    };
    let scene = build_scene(p, &mut rng);
    let (left_view, right_view) = rig_views(&rig);
    let left_rays = RayTable::new(&rig.left, p.supersample)?;
    let right_rays = if rig.right == rig.left {
        left_rays.clone()
    } else {
        RayTable::new(&rig.right, p.supersample)?
    };
    let shade = |ray: &crate::geom::Ray, _: usize| scene.shade(ray);
    let left = render(&left_view, &left_rays, shade).to_bgr8(&p.sensor, seed ^ 0x1EF7)?;
    let right = render(&right_view, &right_rays, shade).to_bgr8(&p.sensor, seed ^ 0x6A17)?;
    let truth = pixel_truth(&scene, &rig, &left_view, &right_view)?;
    let calibration = if p.unrectified {
        Calibration {
            rig,
            rectification: None,
        }
    } else {
        rectified_calibration(&rig)
    };
    Ok(RenderedPair {
        left,
        right,
        calibration,
        disparity: (!p.unrectified).then_some(truth.disparity),
        depth_mm: truth.depth_mm,
        occlusion: truth.occlusion,
        textured: truth.textured,
    })
}

struct PixelTruth {
    disparity: FloatImage,
    depth_mm: FloatImage,
    occlusion: Vec<u8>,
    textured: Vec<u8>,
}

/// Geometry at the left pixel centres: (disparity, depth, occluded, textured).
fn pixel_truth(scene: &Scene, rig: &StereoRig, left: &View, right: &View) -> Result<PixelTruth, SynthError> {
    let (w, h) = (rig.left.size.width as usize, rig.left.size.height as usize);
    type Row = Vec<(f32, f32, u8, u8)>;
    let rows: Result<Vec<Row>, SynthError> = (0..h)
        .into_par_iter()
        .map(|v| {
            (0..w)
                .map(|u| {
                    let ray = left.pixel_ray(u as f64, v as f64)?;
                    let Some((i, hit)) = scene.trace(&ray, f64::INFINITY) else {
                        return Ok((f32::INFINITY, f32::INFINITY, 255, 0));
                    };
                    let p = ray.origin + ray.dir * hit.t;
                    let textured = if scene.objects[i].material.is_flat() {
                        0
                    } else {
                        255
                    };
                    let z = left.to_cam(&p).z;
                    let p_right = rig.left_to_right(&Point3::from(p));
                    let visible = if p_right.z > 0.0 {
                        rig.right
                            .project(&p_right)
                            .ok()
                            .filter(|q| rig.right.size.contains(q.x, q.y))
                            .filter(|_| !scene.blocked(&right.centre_world_mm, &p))
                            .map(|q| u as f64 - q.x)
                    } else {
                        None
                    };
                    Ok(match visible {
                        Some(d) => (d as f32, z as f32, 0, textured),
                        None => (f32::INFINITY, z as f32, 255, textured),
                    })
                })
                .collect()
        })
        .collect();
    let mut disparity = FloatImage::new(w, h, f32::INFINITY);
    let mut depth_mm = FloatImage::new(w, h, f32::INFINITY);
    let mut occlusion = vec![0u8; w * h];
    let mut textured = vec![0u8; w * h];
    for (v, row) in rows?.into_iter().enumerate() {
        for (u, (d, z, occ, tex)) in row.into_iter().enumerate() {
            disparity.set(u, v, d);
            depth_mm.set(u, v, z);
            occlusion[v * w + u] = occ;
            textured[v * w + u] = tex;
        }
    }
    Ok(PixelTruth {
        disparity,
        depth_mm,
        occlusion,
        textured,
    })
}

/// Write a rendered pair: `left.png`, `right.png`, `calib.toml`, `depth.pfm`,
/// `occlusion.png`, `disparity.pfm` (rectified only), `textured.png` (with flat regions),
/// and `scene.toml` (the parameters, to re-render with `--config`).
pub fn write_pair(dir: &Path, scene: &PairScene, pair: &RenderedPair) -> Result<(), SynthError> {
    ensure_dir(dir)?;
    let (w, h) = (pair.depth_mm.width, pair.depth_mm.height);
    write_png(&dir.join("left.png"), &pair.left)?;
    write_png(&dir.join("right.png"), &pair.right)?;
    if let Some(d) = &pair.disparity {
        write_pfm(&dir.join("disparity.pfm"), d)?;
    }
    write_pfm(&dir.join("depth.pfm"), &pair.depth_mm)?;
    write_png(&dir.join("occlusion.png"), &mask_mat(w, h, &pair.occlusion)?)?;
    if scene.flat_regions {
        write_png(&dir.join("textured.png"), &mask_mat(w, h, &pair.textured)?)?;
    }
    write_atomic(
        &dir.join("calib.toml"),
        pair.calibration.to_toml_string().as_bytes(),
    )?;
    let params = toml::to_string(scene).map_err(|e| SynthError::param("scene", e.to_string()))?;
    write_atomic(&dir.join("scene.toml"), params.as_bytes())?;
    Ok(())
}
