//! Side-by-side laparoscope video: a forceps moving in 3D over a tissue-like surface, seen by
//! a rectified pinhole pair (f about 1000 px, baseline 5 mm), the two views placed in one
//! wide black frame by a [`SbsLayout`] and written as MP4 (OpenCV `VideoWriter`, `mp4v`).
//!
//! Truth per frame (`ground_truth.csv`): the tip (see [`crate::forceps`]) as a pixel of the
//! left view (after the crop, i.e. view coordinates), its position in the left camera frame
//! (mm), and the box around both jaws in left-view pixels (`x, y, w, h`: the pixels
//! `x..x+w-1`, `y..y+h-1`, clipped to the view).

use std::path::Path;

use camera_model::{Calibration, SbsLayout, StereoRig};
use nalgebra::{Point2, Point3, Vector3};
use opencv::core::{Mat, Scalar, Size, CV_8UC3};
use opencv::prelude::*;
use opencv::videoio::{VideoWriter, VideoWriterTrait, VideoWriterTraitConst};
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::forceps::{Forceps, InstrumentKind, Part, ShaftFinish};
use crate::geom::{Hit, Ray};
use crate::noise::Noise3;
use crate::render::{ensure_dir, progress, render, RayTable, Sensor, View};
use crate::rig::{rectified_calibration, rectified_rig, rig_views};
use crate::tissue::Tissue;
use crate::SynthError;

/// The layout of the forceps paper's crop table: left x 60..1260, right x 1340..2540, both
/// y 160..910, in a 2600x1000 frame.
pub fn default_layout() -> SbsLayout {
    use camera_model::CropRect;
    SbsLayout {
        left: CropRect {
            x: 60,
            y: 160,
            width: 1200,
            height: 750,
        },
        right: CropRect {
            x: 1340,
            y: 160,
            width: 1200,
            height: 750,
        },
    }
}

/// Parameters of a laparoscope video.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VideoScene {
    pub frames: usize,
    pub fps: f64,
    /// Size of the side-by-side frame at scale 1, px.
    pub frame_width: u32,
    pub frame_height: u32,
    /// Where the views sit in the frame, at scale 1.
    pub layout: SbsLayout,
    /// Scale applied to the frame, the layout and the focal length (0.5 renders 1300x500).
    pub scale: f64,
    /// Focal length at scale 1, px.
    pub focal_px: f64,
    pub baseline_mm: f64,
    /// Depth of the tissue surface's centre, mm.
    pub tissue_depth_mm: f64,
    /// Largest jaw opening, degrees (0 keeps the jaws closed).
    pub max_jaw_opening_deg: f64,
    /// Samples per pixel side.
    pub supersample: usize,
    pub sensor: Sensor,
    /// The instrument's working end.
    pub instrument: InstrumentKind,
    /// The shaft's surface.
    pub finish: ShaftFinish,
    /// Nuisances of real surgery (all off by default; their time course is seeded).
    pub nuisances: Nuisances,
}

/// Nuisances of real surgery, each a strength (0 = off). Their motion over time (smoke
/// drift, exposure swings) is drawn from the video's seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Nuisances {
    /// Multiplies the instrument's specular highlights (0 = off, i.e. the shipped metal's 1);
    /// e.g. 3 for glaring highlights.
    pub specular_gain: f64,
    /// Drifting smoke: largest share of the colour replaced by grey haze, 0..=0.9. The
    /// smoke is a layer 40 mm from the cameras (seen with its disparity in both views).
    pub smoke: f64,
    /// Blood-red tint of the tissue, 0..=1.
    pub blood_tint: f64,
    /// Auto-exposure: the brightness of both views swings by up to this share, 0..=0.8.
    pub exposure_swing: f64,
    /// Multiplies the range of the instrument's sideways motion (1 = the shipped range; above
    /// about 1.7 the tip leaves the view part of the time: partial exit).
    pub motion_range: f64,
    /// Motion blur: the shutter stays open for this share of the frame interval, 0..=1. The
    /// instrument is rendered at [`BLUR_INSTANTS`] instants spread over it, each sample of a
    /// pixel at one of them (distributed ray tracing); the truth is the frame's middle instant.
    pub motion_blur: f64,
    /// A second instrument (a black-coated grasper, or bipolar forceps when the tracked one
    /// is a grasper) from the opposite trocar sweeps across the view this many times over
    /// the video, 0..=4, 50 mm from the cameras: in front of the tracked instrument when
    /// that one is farther, behind it otherwise. The truth and the mask stay the tracked
    /// instrument's (the mask without the pixels the second one hides).
    pub crossings: f64,
}

/// Instants over the open shutter when [`Nuisances::motion_blur`] is on.
pub const BLUR_INSTANTS: usize = 8;

impl Nuisances {
    fn check(&self) -> Result<(), SynthError> {
        let range = |name: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(SynthError::param(
                    &format!("nuisances.{name}"),
                    format!("must be in {lo}..={hi}, got {v}"),
                ))
            }
        };
        range("specular_gain", self.specular_gain, 0.0, 20.0)?;
        range("smoke", self.smoke, 0.0, 0.9)?;
        range("blood_tint", self.blood_tint, 0.0, 1.0)?;
        range("exposure_swing", self.exposure_swing, 0.0, 0.8)?;
        range("motion_range", self.motion_range, 0.0, 3.0)?;
        range("motion_blur", self.motion_blur, 0.0, 1.0)?;
        range("crossings", self.crossings, 0.0, 4.0)
    }
}

impl Default for VideoScene {
    fn default() -> Self {
        Self {
            frames: 100,
            fps: 20.0,
            frame_width: 2600,
            frame_height: 1000,
            layout: default_layout(),
            scale: 1.0,
            focal_px: 1000.0,
            baseline_mm: 5.0,
            tissue_depth_mm: 95.0,
            max_jaw_opening_deg: 30.0,
            supersample: 2,
            sensor: Sensor::default(),
            instrument: InstrumentKind::default(),
            finish: ShaftFinish::default(),
            nuisances: Nuisances::default(),
        }
    }
}

fn scaled(v: u32, s: f64) -> u32 {
    (f64::from(v) * s).round() as u32
}

impl VideoScene {
    /// The layout and frame size after scaling (frame sides rounded to even numbers, as
    /// video codecs want).
    pub fn scaled_layout(&self) -> (SbsLayout, u32, u32) {
        let s = self.scale;
        let r = |c: &camera_model::CropRect| camera_model::CropRect {
            x: scaled(c.x, s),
            y: scaled(c.y, s),
            width: scaled(c.width, s),
            height: scaled(c.height, s),
        };
        let even = |v: u32| v + (v & 1);
        (
            SbsLayout {
                left: r(&self.layout.left),
                right: r(&self.layout.right),
            },
            even(scaled(self.frame_width, s)),
            even(scaled(self.frame_height, s)),
        )
    }

    pub fn check(&self) -> Result<(), SynthError> {
        if self.frames == 0 || self.frames > 100_000 {
            return Err(SynthError::param(
                "frames",
                format!("must be in 1..=100000, got {}", self.frames),
            ));
        }
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return Err(SynthError::param("fps", format!("must be > 0, got {}", self.fps)));
        }
        if !(self.scale.is_finite() && (0.05..=4.0).contains(&self.scale)) {
            return Err(SynthError::param(
                "scale",
                format!("must be in 0.05..=4, got {}", self.scale),
            ));
        }
        if !(self.focal_px.is_finite() && self.focal_px > 10.0) {
            return Err(SynthError::param(
                "focal_px",
                format!("must be > 10, got {}", self.focal_px),
            ));
        }
        if !(self.baseline_mm.is_finite() && self.baseline_mm > 0.0) {
            return Err(SynthError::param(
                "baseline_mm",
                format!("must be > 0, got {}", self.baseline_mm),
            ));
        }
        if !(60.0..=400.0).contains(&self.tissue_depth_mm) {
            return Err(SynthError::param(
                "tissue_depth_mm",
                format!(
                    "must be in 60..=400 (the forceps moves at 45..70 mm), got {}",
                    self.tissue_depth_mm
                ),
            ));
        }
        if !(0.0..=90.0).contains(&self.max_jaw_opening_deg) {
            return Err(SynthError::param(
                "max_jaw_opening_deg",
                format!("must be in 0..=90, got {}", self.max_jaw_opening_deg),
            ));
        }
        if !(1..=8).contains(&self.supersample) {
            return Err(SynthError::param(
                "supersample",
                format!("must be in 1..=8, got {}", self.supersample),
            ));
        }
        let (layout, w, h) = self.scaled_layout();
        let frame =
            camera_model::ImageSize::new(w, h).map_err(|e| SynthError::param("scale", e.to_string()))?;
        layout
            .check_frame(frame)
            .map_err(|m| SynthError::param("layout", format!("{m} (at scale {})", self.scale)))?;
        if layout.left.width < 16 || layout.left.height < 16 {
            return Err(SynthError::param(
                "scale",
                format!("views of {} are too small", layout.view_size()),
            ));
        }
        self.nuisances.check()?;
        self.sensor.check()
    }
}

/// Truth of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameTruth {
    pub frame: usize,
    /// Tip pixel in the left view.
    pub tip_px: Point2<f64>,
    /// Tip in the left camera frame, mm.
    pub tip_mm: Vector3<f64>,
    /// Box around the jaws in left-view pixels `[x, y, w, h]`.
    pub jaw_box: [i32; 4],
    /// The hinge (where the working end meets the shaft; the jaws' pivot) in the left view:
    /// a point a user may box instead of the tip.
    pub hinge_px: Point2<f64>,
    /// The two jaw ends in the left view (both the hook's tip for the hook): the tip of an
    /// open instrument is their midpoint, which lies between the jaws, off the metal.
    pub jaw_ends_px: [Point2<f64>; 2],
}

/// One rendered frame.
#[derive(Debug)]
pub struct VideoFrame {
    /// The side-by-side frame, 8-bit BGR.
    pub sbs: Mat,
    pub truth: FrameTruth,
}

/// Smooth seeded motion of the hinge (normalised image position and depth) and the jaws.
#[derive(Debug, Clone)]
struct Motion {
    freq_hz: [f64; 4],
    phase: [f64; 4],
}

impl Motion {
    fn random(rng: &mut ChaCha8Rng) -> Self {
        Self {
            freq_hz: [
                rng.gen_range(0.08..0.16),
                rng.gen_range(0.1..0.2),
                rng.gen_range(0.06..0.14),
                rng.gen_range(0.3..0.6),
            ],
            phase: [
                rng.gen_range(0.0..6.3),
                rng.gen_range(0.0..6.3),
                rng.gen_range(0.0..6.3),
                rng.gen_range(0.0..6.3),
            ],
        }
    }

    fn wave(&self, k: usize, t: f64) -> f64 {
        (std::f64::consts::TAU * self.freq_hz[k] * t + self.phase[k]).sin()
    }
}

/// Ray parameter (= depth, mm) and colour of the tissue seen at a pixel centre.
type TissueSample = (f32, [f32; 3]);

/// Renders the frames of a video (the tissue is traced once; each frame traces the forceps).
#[derive(Debug)]
pub struct VideoRenderer {
    pub scene: VideoScene,
    pub layout: SbsLayout,
    pub frame_size: (u32, u32),
    /// The rectified rig of the two views.
    pub rig: StereoRig,
    views: (View, View),
    rays: RayTable,
    /// Per pixel of each view: ray parameter (= depth, mm) and colour of the tissue.
    tissue_left: Vec<TissueSample>,
    tissue_right: Vec<TissueSample>,
    trocar: Vector3<f64>,
    motion: Motion,
    /// Smoke density field and the exposure's frequency and phase (seeded).
    smoke: Noise3,
    exposure_wave: (f64, f64),
    seed: u64,
}

impl VideoRenderer {
    pub fn new(scene: &VideoScene, seed: u64) -> Result<Self, SynthError> {
        scene.check()?;
        let (layout, fw, fh) = scene.scaled_layout();
        let rig = rectified_rig(
            layout.view_size(),
            scene.focal_px * scene.scale,
            scene.baseline_mm,
        )?;
        let views = rig_views(&rig);
        let rays = RayTable::new(&rig.left, scene.supersample)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let tissue = Tissue::random(scene.tissue_depth_mm, &mut rng);
        let light = Vector3::new(scene.baseline_mm / 2.0, 0.0, 0.0);
        // The tissue is smooth at the pixel scale (its finest texture spans several pixels
        // and it has no edges), so it is traced once per pixel centre; the forceps, with its
        // sharp outline, gets every sample.
        let trace = |view: &View| -> Result<Vec<TissueSample>, SynthError> {
            let (w, h) = (rig.left.size.width as usize, rig.left.size.height as usize);
            let rows: Result<Vec<Vec<TissueSample>>, SynthError> = (0..h)
                .into_par_iter()
                .map(|v| {
                    (0..w)
                        .map(|u| {
                            let ray = view.pixel_ray(u as f64, v as f64)?;
                            Ok(match tissue.intersect(&ray) {
                                Some(t) => (t as f32, shade_tissue(&tissue, &ray, t, &light)),
                                None => (f32::INFINITY, [0.0; 3]),
                            })
                        })
                        .collect()
                })
                .collect();
            Ok(rows?.concat())
        };
        let tissue_left = trace(&views.0)?;
        let tissue_right = trace(&views.1)?;
        // Trocar: up and to the right, near the lens plane, well outside the view.
        let side = if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
        let trocar = Vector3::new(side * rng.gen_range(45.0..65.0), rng.gen_range(-55.0..-35.0), 5.0);
        let motion = Motion::random(&mut rng);
        // Drawn after everything else, so that the scenes of earlier versions are unchanged.
        let smoke = Noise3::new(rng.gen());
        let exposure_wave = (rng.gen_range(0.15..0.4), rng.gen_range(0.0..6.3));
        Ok(Self {
            scene: scene.clone(),
            layout,
            frame_size: (fw, fh),
            rig,
            views,
            rays,
            tissue_left,
            tissue_right,
            trocar,
            motion,
            smoke,
            exposure_wave,
            seed,
        })
    }

    /// The forceps at frame `index`.
    pub fn forceps(&self, index: usize) -> Forceps {
        self.forceps_at(index as f64 / self.scene.fps)
    }

    /// The forceps at time `t` (s; frame `index` is at `index / fps`).
    fn forceps_at(&self, t: f64) -> Forceps {
        let m = &self.motion;
        let z = 57.0 + 11.0 * m.wave(2, t);
        let range = if self.scene.nuisances.motion_range > 0.0 {
            self.scene.nuisances.motion_range
        } else {
            1.0
        };
        let nx = 0.3 * range * m.wave(0, t);
        let ny = 0.16 * range * m.wave(1, t);
        let hinge = Vector3::new(nx * z, ny * z, z);
        let opening = self.scene.max_jaw_opening_deg.to_radians() * (0.5 + 0.5 * m.wave(3, t));
        let mut f = Forceps::of_kind(
            self.scene.instrument,
            self.scene.finish,
            hinge,
            self.trocar,
            opening,
        );
        if self.scene.nuisances.specular_gain > 0.0 {
            f.specular_gain = self.scene.nuisances.specular_gain as f32;
        }
        f
    }

    /// The crossing instrument at time `t` (s), when [`Nuisances::crossings`] is on. It
    /// moves along a fixed path, so it needs no draw from the seed.
    fn second_at(&self, t: f64) -> Option<Forceps> {
        let c = self.scene.nuisances.crossings;
        if c <= 0.0 {
            return None;
        }
        let duration = self.scene.frames.max(1) as f64 / self.scene.fps;
        let z = 50.0;
        let x = 0.5 * z * (std::f64::consts::PI * c * t / duration).cos();
        let hinge = Vector3::new(x, -0.05 * z, z);
        let trocar = Vector3::new(-self.trocar.x, self.trocar.y, self.trocar.z);
        let kind = if self.scene.instrument == InstrumentKind::Grasper {
            InstrumentKind::BipolarForceps
        } else {
            InstrumentKind::Grasper
        };
        Some(Forceps::of_kind(
            kind,
            ShaftFinish::BlackCoated,
            hinge,
            trocar,
            0.3,
        ))
    }

    /// The brightness gain of frame `index` (auto-exposure; 1 without that nuisance).
    fn exposure_gain(&self, index: usize) -> f32 {
        let t = index as f64 / self.scene.fps;
        let (freq, phase) = self.exposure_wave;
        (1.0 + self.scene.nuisances.exposure_swing * (std::f64::consts::TAU * freq * t + phase).sin()) as f32
    }

    /// Share of the colour replaced by smoke at pixel `(u, v)` of the left view at frame
    /// `index` (the right view samples it at `u + smoke disparity`).
    fn smoke_at(&self, u: f64, v: f64, index: usize) -> f32 {
        let n = &self.scene.nuisances;
        if n.smoke <= 0.0 {
            return 0.0;
        }
        let t = index as f64 / self.scene.fps;
        let px = self.scene.focal_px * self.scene.scale;
        // Normalised image coordinates: the same smoke at any scale; it drifts up and sideways.
        let p = Vector3::new(u / px * 6.0 + 0.15 * t, v / px * 6.0 - 0.25 * t, 0.3 * t);
        let density = (0.5 + 0.5 * self.smoke.fbm(&p, 1.0, 3)).clamp(0.0, 1.0);
        (n.smoke * density * density) as f32
    }

    /// Instrument mask of the left view at frame `index`: 255 where the pixel centre's ray
    /// hits the instrument before the tissue, 0 elsewhere; row-major, view size.
    pub fn instrument_mask(&self, index: usize) -> Result<Vec<u8>, SynthError> {
        let forceps = self.forceps(index);
        let second = self.second_at(index as f64 / self.scene.fps);
        let view = &self.views.0;
        let cover = forceps.coverage_mask(view);
        let (w, h) = (
            self.rig.left.size.width as usize,
            self.rig.left.size.height as usize,
        );
        let mut mask = vec![0u8; w * h];
        for (i, m) in mask.iter_mut().enumerate() {
            if !cover[i] {
                continue;
            }
            let ray = view.pixel_ray((i % w) as f64, (i / w) as f64)?;
            let hit = nearest(&ray, f64::from(self.tissue_left[i].0), &forceps, second.as_ref());
            if hit.is_some_and(|(f, ..)| std::ptr::eq(f, &forceps)) {
                *m = 255;
            }
        }
        Ok(mask)
    }

    /// Render frame `index` (0-based).
    pub fn render_frame(&self, index: usize) -> Result<VideoFrame, SynthError> {
        let forceps = self.forceps(index);
        // With motion blur, the instrument at instants over the open shutter.
        let shutter = self.scene.nuisances.motion_blur;
        let t = index as f64 / self.scene.fps;
        let times: Vec<f64> = if shutter > 0.0 {
            (0..BLUR_INSTANTS)
                .map(|j| t + shutter * ((j as f64 + 0.5) / BLUR_INSTANTS as f64 - 0.5) / self.scene.fps)
                .collect()
        } else {
            vec![t]
        };
        let instants: Vec<Forceps> = times.iter().map(|&ti| self.forceps_at(ti)).collect();
        // The crossing instrument at the same instants, if any.
        let seconds: Vec<Forceps> = times.iter().filter_map(|&ti| self.second_at(ti)).collect();
        let light = Vector3::new(self.scene.baseline_mm / 2.0, 0.0, 0.0);
        let samples = self.rays.samples();
        let n = &self.scene.nuisances;
        let gain = self.exposure_gain(index);
        let blood = n.blood_tint as f32;
        let width = self.rig.left.size.width as usize;
        let smoke_disparity_px = self.scene.focal_px * self.scene.scale * self.scene.baseline_mm / 40.0;
        let smoke_map = |shift_px: f64| -> Vec<f32> {
            if n.smoke <= 0.0 {
                return Vec::new();
            }
            let h = self.rig.left.size.height as usize;
            (0..width * h)
                .into_par_iter()
                .map(|i| self.smoke_at((i % width) as f64 + shift_px, (i / width) as f64, index))
                .collect()
        };
        let view_image =
            |view: &View, tissue: &[TissueSample], salt: u64, smoke: &[f32]| -> Result<Mat, SynthError> {
                let mut mask = instants[0].coverage_mask(view);
                for f in instants[1..].iter().chain(&seconds) {
                    for (m, c) in mask.iter_mut().zip(f.coverage_mask(view)) {
                        *m |= c;
                    }
                }
                let shade = |ray: &Ray, sample: usize| {
                    let pixel = sample / samples;
                    // Each sample of a pixel sees the instrument at one instant; a hash of
                    // the pixel staggers them, so neighbours cover every instant.
                    let instant = (pixel.wrapping_mul(2_654_435_761) % instants.len()
                        + (sample % samples) * instants.len() / samples)
                        % instants.len();
                    let forceps = &instants[instant];
                    let second = seconds.get(instant);
                    let (t_tissue, mut c) = tissue[pixel];
                    if blood > 0.0 {
                        c = [
                            c[0] * (1.0 + 0.15 * blood),
                            c[1] * (1.0 - 0.65 * blood),
                            c[2] * (1.0 - 0.6 * blood),
                        ];
                    }
                    if mask[pixel] {
                        if let Some((f, part, hit)) = nearest(ray, f64::from(t_tissue), forceps, second) {
                            c = f.shade(part, ray, &hit, &light);
                        }
                    }
                    if let Some(&a) = smoke.get(pixel) {
                        c = c.map(|x| x * (1.0 - a) + 0.78 * a);
                    }
                    c.map(|x| x * gain)
                };
                let seed = self.seed.wrapping_mul(0x9E37_79B9).wrapping_add(index as u64) ^ salt;
                render(view, &self.rays, shade).to_bgr8(&self.scene.sensor, seed)
            };
        // The smoke layer is 40 mm away: a left pixel u sees it where the right pixel
        // u - d does, so the right view samples the field at u + d.
        let left = view_image(&self.views.0, &self.tissue_left, 0x1EF7, &smoke_map(0.0))?;
        let right = view_image(
            &self.views.1,
            &self.tissue_right,
            0x6A17,
            &smoke_map(smoke_disparity_px),
        )?;
        let (fw, fh) = self.frame_size;
        let mut sbs = Mat::new_rows_cols_with_default(fh as i32, fw as i32, CV_8UC3, Scalar::all(0.0))?;
        for (img, r) in [(&left, self.layout.left), (&right, self.layout.right)] {
            let mut roi = Mat::roi_mut(&mut sbs, stereo_cv::mat::crop_rect(r))?;
            img.copy_to(&mut roi)?;
        }
        let tip = forceps.tip();
        let cam = &self.rig.left;
        let tip_px = cam.project(&Point3::from(tip))?;
        let size = cam.size;
        let jaw_box = forceps
            .jaw_box(|p| cam.project(p).ok(), size.width, size.height)
            .unwrap_or([0, 0, 0, 0]);
        let [e0, e1] = forceps.jaw_ends();
        let jaw_ends_px = [cam.project(&Point3::from(e0))?, cam.project(&Point3::from(e1))?];
        Ok(VideoFrame {
            sbs,
            truth: FrameTruth {
                frame: index,
                tip_px,
                tip_mm: tip,
                jaw_box,
                hinge_px: cam.project(&Point3::from(forceps.hinge))?,
                jaw_ends_px,
            },
        })
    }

    /// The native calibration of the views (rectified, identity rectification).
    pub fn calibration(&self) -> Calibration {
        rectified_calibration(&self.rig)
    }
}

/// The instrument `ray` meets first before `t_max`: the tracked one (`first`) or the
/// crossing one (`second`), with the part and the hit.
fn nearest<'a>(
    ray: &Ray,
    t_max: f64,
    first: &'a Forceps,
    second: Option<&'a Forceps>,
) -> Option<(&'a Forceps, Part, Hit)> {
    let near = first.trace(ray, t_max).map(|(part, hit)| (first, part, hit));
    let limit = near.as_ref().map_or(t_max, |(_, _, hit)| hit.t);
    second
        .and_then(|s| s.trace(ray, limit).map(|(part, hit)| (s, part, hit)))
        .or(near)
}

fn shade_tissue(tissue: &Tissue, ray: &Ray, t: f64, light: &Vector3<f64>) -> [f32; 3] {
    let p = ray.origin + ray.dir * t;
    let albedo = tissue.albedo(&p);
    let n = tissue.normal(p.x, p.y);
    let to_light = light - p;
    let dist = to_light.norm();
    let l = to_light / dist;
    let v = (ray.origin - p).normalize();
    let h = (l + v).normalize();
    let diffuse = n.dot(&l).max(0.0) as f32;
    // Wet tissue: a soft specular sheen; light falls off with distance from the scope.
    let spec = 0.18 * (n.dot(&h).max(0.0) as f32).powi(30);
    let falloff = ((90.0 / dist).powi(2) as f32).clamp(0.3, 1.6);
    let k = (0.15 + 0.85 * diffuse) * falloff;
    [albedo[0] * k + spec, albedo[1] * k + spec, albedo[2] * k + spec]
}

/// Render and write a video: `video.mp4` (mp4v, `fps` frames/s), `layout.toml`,
/// `calib.toml`, `ground_truth.csv`, `init_bbox.txt` (a box of the jaw box's size centred on
/// the first frame's tip, cut to the view where it reaches past an edge, as a user draws it;
/// `X,Y,W,H` in left-view pixels), `scene.toml` and `mask/NNNNNN.png`
/// (the instrument's mask in the left view per frame, 255 on the instrument, see
/// [`VideoRenderer::instrument_mask`]). Returns the truth of every frame.
pub fn write_video(dir: &Path, scene: &VideoScene, seed: u64) -> Result<Vec<FrameTruth>, SynthError> {
    ensure_dir(dir)?;
    let bar = progress(scene.frames as u64, "frames");
    bar.set_message("tissue");
    let renderer = VideoRenderer::new(scene, seed)?;
    bar.set_message("frames");
    let path = dir.join("video.mp4");
    let tmp = stereo_cv::io::temp_path_for(&path);
    let (fw, fh) = renderer.frame_size;
    let result = (|| -> Result<Vec<FrameTruth>, SynthError> {
        let fourcc = VideoWriter::fourcc('m', 'p', '4', 'v')?;
        let mut writer = VideoWriter::new(&tmp, fourcc, scene.fps, Size::new(fw as i32, fh as i32), true)?;
        if !writer.is_opened()? {
            return Err(stereo_cv::CvError::file(
                &tmp,
                "OpenCV's VideoWriter could not open an mp4v MP4 for writing",
            )
            .into());
        }
        let mut truth = Vec::with_capacity(scene.frames);
        let mask_dir = dir.join("mask");
        ensure_dir(&mask_dir)?;
        let size = renderer.rig.left.size;
        for i in 0..scene.frames {
            let f = renderer.render_frame(i)?;
            writer.write(&f.sbs)?;
            let mask = renderer.instrument_mask(i)?;
            let img = Mat::from_slice(&mask)?
                .reshape(1, size.height as i32)?
                .try_clone()?;
            stereo_cv::io::write_image(&mask_dir.join(format!("{i:06}.png")), &img)?;
            truth.push(f.truth);
            bar.inc(1);
        }
        writer.release()?;
        Ok(truth)
    })();
    bar.finish_and_clear();
    let truth = match result {
        Ok(t) => t,
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            return Err(e);
        }
    };
    stereo_cv::io::finish_temp_path(&tmp, &path)?;
    let write = |name: &str, text: String| stereo_cv::io::write_atomic(&dir.join(name), text.as_bytes());
    write("layout.toml", renderer.layout.to_toml())?;
    write("calib.toml", renderer.calibration().to_toml_string())?;
    write("ground_truth.csv", truth_csv(&truth))?;
    let size = renderer.rig.left.size;
    let b = truth
        .first()
        .map_or([0; 4], |t| inside_view(initial_box(t), size.width, size.height));
    write("init_bbox.txt", format!("{},{},{},{}\n", b[0], b[1], b[2], b[3]))?;
    let params = toml::to_string(scene).map_err(|e| SynthError::param("scene", e.to_string()))?;
    write("scene.toml", params)?;
    Ok(truth)
}

/// The box a user would draw on the first frame for `forceps-track --bbox`: the size of the
/// jaw box, centred on the true tip (pixel-centre convention: the box covers columns
/// `x..x+w`, so its centre is at `x + w/2 - 0.5`).
pub fn initial_box(t: &FrameTruth) -> [i32; 4] {
    let (w, h) = (t.jaw_box[2], t.jaw_box[3]);
    let x = (t.tip_px.x + 0.5 - f64::from(w) / 2.0).round() as i32;
    let y = (t.tip_px.y + 0.5 - f64::from(h) / 2.0).round() as i32;
    [x, y, w, h]
}

/// The part of box `[x, y, w, h]` inside a `width x height` view.
fn inside_view(b: [i32; 4], width: u32, height: u32) -> [i32; 4] {
    let (w, h) = (width as i32, height as i32);
    let (x0, y0) = (b[0].clamp(0, w), b[1].clamp(0, h));
    let (x1, y1) = ((b[0] + b[2]).clamp(0, w), (b[1] + b[3]).clamp(0, h));
    [x0, y0, x1 - x0, y1 - y0]
}

/// `ground_truth.csv`: `frame,tip_u,tip_v,tip_z_mm,tip_x_mm,tip_y_mm,box_x,box_y,box_w,box_h,
/// end1_u,end1_v,end2_u,end2_v,hinge_u,hinge_v` (the jaw ends and the hinge, left-view pixels).
pub fn truth_csv(truth: &[FrameTruth]) -> String {
    let mut s = String::from(
        "frame,tip_u,tip_v,tip_z_mm,tip_x_mm,tip_y_mm,box_x,box_y,box_w,box_h,end1_u,end1_v,end2_u,end2_v,hinge_u,hinge_v\n",
    );
    for t in truth {
        let [e1, e2] = t.jaw_ends_px;
        s.push_str(&format!(
            "{},{:.4},{:.4},{:.4},{:.4},{:.4},{},{},{},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4}\n",
            t.frame,
            t.tip_px.x,
            t.tip_px.y,
            t.tip_mm.z,
            t.tip_mm.x,
            t.tip_mm.y,
            t.jaw_box[0],
            t.jaw_box[1],
            t.jaw_box[2],
            t.jaw_box[3],
            e1.x,
            e1.y,
            e2.x,
            e2.y,
            t.hinge_px.x,
            t.hinge_px.y
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::inside_view;

    #[test]
    fn a_first_box_past_an_edge_is_cut_to_the_view() {
        // Grasper seed 12 of the sweep: 230,496 294x267 in a 1200x750 view.
        assert_eq!(inside_view([230, 496, 294, 267], 1200, 750), [230, 496, 294, 254]);
        assert_eq!(inside_view([-10, -5, 40, 30], 1200, 750), [0, 0, 30, 25]);
        assert_eq!(inside_view([100, 100, 50, 50], 1200, 750), [100, 100, 50, 50]);
    }
}
