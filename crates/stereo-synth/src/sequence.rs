//! Stereo sequences for odometry: a rectified pair moving along a smooth path through a
//! textured room (walls, floor, ceiling and boxes).
//!
//! World frame (mm): origin at the room's centre at camera height, `x` right, `y` down,
//! `z` forward (the first camera looks roughly along `+z`); floor at `y = +camera_height_mm`.
//! Poses are written as KITTI and TUM files **in metres** (as those formats are): pose `i` is
//! `T_0_i`, mapping points of the left camera at frame `i` into the left camera frame at
//! frame 0 (so pose 0 is the identity).

use std::fmt::Write as _;
use std::path::Path;

use camera_model::StereoRig;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use opencv::core::Mat;
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use stereo_cv::io::{write_atomic, FloatImage};

use crate::geom::{rotation, Shape};
use crate::noise::Noise3;
use crate::render::{ensure_dir, progress, render, write_png, RayTable, Sensor, View};
use crate::rig::{check_size, rectified_calibration, rectified_rig};
use crate::scene::{Material, Object, Scene};
use crate::SynthError;

/// Parameters of an odometry sequence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SequenceScene {
    pub width: u32,
    pub height: u32,
    pub focal_px: f64,
    pub baseline_mm: f64,
    pub frames: usize,
    /// Frame rate, Hz (timestamps of poses_tum.txt and times.txt).
    pub fps: f64,
    /// Camera speed along the path, mm/s.
    pub speed_mm_s: f64,
    pub room_width_mm: f64,
    pub room_length_mm: f64,
    pub room_height_mm: f64,
    /// Height of the cameras above the floor, mm.
    pub camera_height_mm: f64,
    /// Number of boxes on the floor.
    pub boxes: usize,
    /// An open scene: 0 for the closed room; else the four walls stand this far from the
    /// room's centre, mm, and there is no ceiling (the walls fill the view above the
    /// horizon), so the far points are nearly at infinity (their disparity `f B / Z` well
    /// under 1 px), as outdoors. The camera path and the boxes stay in the room's footprint.
    pub far_walls_mm: f64,
    pub supersample: usize,
    /// Also write `depth_l/NNNNNN.pfm`: `Z` (mm) of each left pixel.
    pub write_depth: bool,
    pub sensor: Sensor,
}

impl Default for SequenceScene {
    fn default() -> Self {
        Self {
            width: 640,
            height: 480,
            focal_px: 500.0,
            baseline_mm: 150.0,
            frames: 50,
            fps: 10.0,
            speed_mm_s: 800.0,
            room_width_mm: 8000.0,
            room_length_mm: 12000.0,
            room_height_mm: 3000.0,
            camera_height_mm: 1400.0,
            boxes: 10,
            far_walls_mm: 0.0,
            supersample: 2,
            write_depth: false,
            sensor: Sensor::default(),
        }
    }
}

impl SequenceScene {
    pub fn check(&self) -> Result<(), SynthError> {
        check_size(self.width, self.height)?;
        let positive = [
            ("focal_px", self.focal_px),
            ("baseline_mm", self.baseline_mm),
            ("fps", self.fps),
            ("speed_mm_s", self.speed_mm_s),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(SynthError::param(key, format!("must be > 0, got {v}")));
            }
        }
        if self.frames == 0 || self.frames > 100_000 {
            return Err(SynthError::param(
                "frames",
                format!("must be in 1..=100000, got {}", self.frames),
            ));
        }
        if !(self.room_width_mm >= 3000.0 && self.room_length_mm >= 3000.0) {
            return Err(SynthError::param(
                "room_width_mm/room_length_mm",
                format!(
                    "the room must be at least 3000 mm each way, got {}x{}",
                    self.room_width_mm, self.room_length_mm
                ),
            ));
        }
        if !(self.camera_height_mm > 100.0 && self.camera_height_mm < self.room_height_mm - 100.0) {
            return Err(SynthError::param(
                "camera_height_mm",
                format!(
                    "must lie between floor and ceiling (room height {}), got {}",
                    self.room_height_mm, self.camera_height_mm
                ),
            ));
        }
        let room = self.room_width_mm.max(self.room_length_mm);
        if !(self.far_walls_mm == 0.0 || (self.far_walls_mm.is_finite() && self.far_walls_mm >= room)) {
            return Err(SynthError::param(
                "far_walls_mm",
                format!(
                    "must be 0 (a closed room) or at least the room's size ({room} mm), got {}",
                    self.far_walls_mm
                ),
            ));
        }
        if self.boxes > 200 {
            return Err(SynthError::param(
                "boxes",
                format!("at most 200, got {}", self.boxes),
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

    /// The path's ellipse semi-axes (x, z), mm: inside the room with a margin.
    fn path_axes(&self) -> (f64, f64) {
        (0.3 * self.room_width_mm, 0.3 * self.room_length_mm)
    }
}

/// Pose of the left camera at a frame, in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPose {
    /// Camera-frame vectors into the world frame.
    pub r_world_cam: Matrix3<f64>,
    /// Camera centre in the world frame, mm.
    pub centre_world_mm: Vector3<f64>,
}

/// `T_0_i`: maps points of the left camera frame at frame `i` into the one at frame 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelativePose {
    pub r_0_i: Matrix3<f64>,
    pub t_0_i_mm: Vector3<f64>,
}

impl CameraPose {
    /// This pose relative to `first` (frame 0).
    pub fn relative_to(&self, first: &CameraPose) -> RelativePose {
        RelativePose {
            r_0_i: first.r_world_cam.transpose() * self.r_world_cam,
            t_0_i_mm: first.r_world_cam.transpose() * (self.centre_world_mm - first.centre_world_mm),
        }
    }
}

/// One rendered frame.
#[derive(Debug)]
pub struct SequenceFrame {
    /// Grey 8-bit images of the rectified pair.
    pub left: Mat,
    pub right: Mat,
    /// Depth `Z` (left camera frame, mm) at each left pixel centre.
    pub depth_mm: FloatImage,
    pub pose: CameraPose,
}

/// Renders the frames of a sequence.
#[derive(Debug)]
pub struct SequenceRenderer {
    pub scene: SequenceScene,
    /// The rectified rig (left camera frame = the moving body frame).
    pub rig: StereoRig,
    world: Scene,
    rays: RayTable,
    phase0: f64,
    wobble: [f64; 4],
    seed: u64,
}

fn noise_material(rng: &mut ChaCha8Rng, scale_mm: f64, octaves: u32, colour: [f32; 3]) -> Material {
    let bright = colour.map(|c| c * 1.15);
    Material::Blotches {
        noise: Noise3::new(rng.gen()),
        scale_mm,
        octaves,
        gain: 2.0,
        dark: [bright[0] * 0.12, bright[1] * 0.12, bright[2] * 0.12],
        bright,
    }
}

impl SequenceRenderer {
    pub fn new(scene: &SequenceScene, seed: u64) -> Result<Self, SynthError> {
        scene.check()?;
        let size = check_size(scene.width, scene.height)?;
        let rig = rectified_rig(size, scene.focal_px, scene.baseline_mm)?;
        let rays = RayTable::new(&rig.left, scene.supersample)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (hw, hl) = (scene.room_width_mm / 2.0, scene.room_length_mm / 2.0);
        let floor_y = scene.camera_height_mm;
        let ceiling_y = scene.camera_height_mm - scene.room_height_mm;
        let open = scene.far_walls_mm > 0.0;
        // Far walls keep their texture's size in the image: blotches grow with distance.
        let (ww, wl, wall_scale) = if open {
            let d = scene.far_walls_mm;
            (d, d, 320.0 * d / hw.max(hl))
        } else {
            (hw, hl, 320.0)
        };
        let mut objects = Vec::new();
        let walls = [
            (
                Vector3::new(-ww, 0.0, 0.0),
                Vector3::x(),
                [0.95, 0.85, 0.6],
                wall_scale,
            ),
            (
                Vector3::new(ww, 0.0, 0.0),
                -Vector3::x(),
                [0.55, 0.75, 0.95],
                wall_scale,
            ),
            (
                Vector3::new(0.0, 0.0, -wl),
                Vector3::z(),
                [0.75, 0.95, 0.6],
                wall_scale,
            ),
            (
                Vector3::new(0.0, 0.0, wl),
                -Vector3::z(),
                [0.95, 0.6, 0.7],
                wall_scale,
            ),
            (
                Vector3::new(0.0, floor_y, 0.0),
                -Vector3::y(),
                [0.7, 0.55, 0.4],
                320.0,
            ),
            (
                Vector3::new(0.0, ceiling_y, 0.0),
                Vector3::y(),
                [0.95, 0.95, 0.95],
                320.0,
            ),
        ];
        for (i, (point, normal, colour, scale_mm)) in walls.into_iter().enumerate() {
            // The same draws in either scene, so the boxes are the same.
            let material = noise_material(&mut rng, scale_mm, 6, colour);
            if open && i == 5 {
                continue;
            }
            objects.push(Object::new(Shape::Plane { point, normal }, material));
        }
        let (ax, az) = scene.path_axes();
        let mut placed = 0;
        let mut attempts = 0;
        while placed < scene.boxes && attempts < 10_000 {
            attempts += 1;
            let half: Vector3<f64> = Vector3::new(
                rng.gen_range(200.0..600.0),
                rng.gen_range(200.0..700.0),
                rng.gen_range(200.0..600.0),
            );
            let x = rng.gen_range(-hw + 700.0..hw - 700.0);
            let z = rng.gen_range(-hl + 700.0..hl - 700.0);
            // Keep clear of the camera path (an ellipse): 1 m plus the box's size.
            let r = ((x / ax).powi(2) + (z / az).powi(2)).sqrt();
            let clearance = (r - 1.0).abs() * ax.min(az);
            if clearance < 1000.0 + half.x.max(half.z) * 1.5 {
                continue;
            }
            let colour = [
                rng.gen_range(0.4f32..1.0),
                rng.gen_range(0.4f32..1.0),
                rng.gen_range(0.4f32..1.0),
            ];
            let material = noise_material(&mut rng, 200.0, 6, colour);
            let shape = Shape::Cuboid {
                centre: Vector3::new(x, floor_y - half.y, z),
                axes: rotation(&Vector3::y(), rng.gen_range(0.0..std::f64::consts::PI)),
                half_mm: half,
            };
            objects.push(Object::new(shape, material));
            placed += 1;
        }
        let world = Scene {
            objects,
            light_dir: Vector3::new(0.3, -1.0, 0.4).normalize(),
            ambient: 0.75,
            sky: [0.0; 3],
        };
        let wobble = [
            rng.gen_range(0.0..6.3),
            rng.gen_range(0.0..6.3),
            rng.gen_range(0.0..6.3),
            rng.gen_range(0.0..6.3),
        ];
        Ok(Self {
            scene: scene.clone(),
            rig,
            world,
            rays,
            phase0: rng.gen_range(0.0..std::f64::consts::TAU),
            wobble,
            seed,
        })
    }

    /// Pose of the left camera at frame `index`: along an ellipse at constant speed (by
    /// arc length, approximately), looking along the path with a gentle yaw/pitch wobble and
    /// a small height bob.
    pub fn pose(&self, index: usize) -> CameraPose {
        let (ax, az) = self.scene.path_axes();
        let t = index as f64 / self.scene.fps;
        let mean_radius = (ax + az) / 2.0;
        let phase = self.phase0 + self.scene.speed_mm_s * t / mean_radius;
        let w = &self.wobble;
        // Counter-clockwise seen from above (-y): position and tangent.
        let centre = Vector3::new(ax * phase.cos(), 60.0 * (1.3 * t + w[0]).sin(), az * phase.sin());
        let tangent = Vector3::new(-ax * phase.sin(), 0.0, az * phase.cos()).normalize();
        let yaw = tangent.x.atan2(tangent.z) + 0.08 * (0.7 * t + w[1]).sin();
        let pitch = 0.05 * (0.9 * t + w[2]).sin();
        let roll = 0.02 * (1.1 * t + w[3]).sin();
        let r = Rotation3::from_axis_angle(&Vector3::y_axis(), yaw)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), pitch)
            * Rotation3::from_axis_angle(&Vector3::z_axis(), roll);
        CameraPose {
            r_world_cam: r.into_inner(),
            centre_world_mm: centre,
        }
    }

    /// Render frame `index`, with its depth truth.
    pub fn render_frame(&self, index: usize) -> Result<SequenceFrame, SynthError> {
        self.render_frame_with(index, true)
    }

    /// Render frame `index`; the depth truth (a second trace of every pixel) only when
    /// `with_depth`, else `depth_mm` is all infinity.
    pub fn render_frame_with(&self, index: usize, with_depth: bool) -> Result<SequenceFrame, SynthError> {
        let pose = self.pose(index);
        let left_view = View {
            model: self.rig.left.clone(),
            r_world_cam: pose.r_world_cam,
            centre_world_mm: pose.centre_world_mm,
        };
        let right_view = View {
            model: self.rig.right.clone(),
            r_world_cam: pose.r_world_cam,
            centre_world_mm: pose.centre_world_mm
                + pose.r_world_cam * Vector3::new(self.scene.baseline_mm, 0.0, 0.0),
        };
        let (left, right) = self.render_views(index, [&left_view, &right_view], [&self.rays, &self.rays])?;
        let (w, h) = (self.scene.width as usize, self.scene.height as usize);
        if !with_depth {
            return Ok(SequenceFrame {
                left,
                right,
                depth_mm: FloatImage::new(w, h, f32::INFINITY),
                pose,
            });
        }
        let depths: Result<Vec<Vec<f32>>, SynthError> = (0..h)
            .into_par_iter()
            .map(|v| {
                (0..w)
                    .map(|u| {
                        let ray = left_view.pixel_ray(u as f64, v as f64)?;
                        Ok(match self.world.trace(&ray, f64::INFINITY) {
                            Some((_, hit)) => left_view.to_cam(&(ray.origin + ray.dir * hit.t)).z as f32,
                            None => f32::INFINITY,
                        })
                    })
                    .collect()
            })
            .collect();
        let depth_mm = FloatImage {
            width: w,
            height: h,
            data: depths?.concat(),
        };
        Ok(SequenceFrame {
            left,
            right,
            depth_mm,
            pose,
        })
    }
}

impl SequenceRenderer {
    /// Grey images of frame `index` seen through two views (left, right) with their rays.
    fn render_views(
        &self,
        index: usize,
        views: [&View; 2],
        rays: [&RayTable; 2],
    ) -> Result<(Mat, Mat), SynthError> {
        let shade = |ray: &crate::geom::Ray, _: usize| self.world.shade(ray);
        let seed = self.seed.wrapping_mul(0x9E37_79B9).wrapping_add(index as u64);
        let grey = |img: Mat| -> Result<Mat, SynthError> {
            let mut g = Mat::default();
            opencv::imgproc::cvt_color_def(&img, &mut g, opencv::imgproc::COLOR_BGR2GRAY)?;
            Ok(g)
        };
        let left = grey(render(views[0], rays[0], shade).to_bgr8(&self.scene.sensor, seed ^ 0x1EF7)?)?;
        let right = grey(render(views[1], rays[1], shade).to_bgr8(&self.scene.sensor, seed ^ 0x6A17)?)?;
        Ok((left, right))
    }

    /// Frame `index` seen through another rig (grey left and right images, no depth), its
    /// left camera where the sequence's left camera is: raw input for a rectification path,
    /// for example a distorted, rotated [`crate::rig::unrectified_rig`] of the same size.
    /// `rays` are the rig's left and right ray tables ([`RayTable::new`], made once). The
    /// poses (`T_0_i` of the left camera) are those of the rectified sequence.
    pub fn render_raw_frame(
        &self,
        index: usize,
        rig: &StereoRig,
        rays: [&RayTable; 2],
    ) -> Result<(Mat, Mat), SynthError> {
        let pose = self.pose(index);
        let (left, right) = crate::rig::rig_views(rig);
        // The rig's views are placed in its left camera frame; move them with the pose.
        let place = |v: View| View {
            r_world_cam: pose.r_world_cam * v.r_world_cam,
            centre_world_mm: pose.centre_world_mm + pose.r_world_cam * v.centre_world_mm,
            model: v.model,
        };
        let (left, right) = (place(left), place(right));
        self.render_views(index, [&left, &right], rays)
    }
}

/// A KITTI pose line: row-major 3x4 `[R | t]`, `t` in metres.
pub fn kitti_line(r: &Matrix3<f64>, t_mm: &Vector3<f64>) -> String {
    calib_io::kitti::pose_line(r, &(t_mm / 1000.0))
}

/// Render and write a sequence: `image_l/NNNNNN.png`, `image_r/NNNNNN.png` (grey),
/// `depth_l/NNNNNN.pfm` (with `write_depth`), `calib.txt` (KITTI `P0:`/`P1:` lines, metres), `poses.txt` (KITTI), `poses_tum.txt`
/// (`timestamp tx ty tz qx qy qz qw`, metres), `times.txt`, `calib.toml` (native, mm) and
/// `scene.toml`. Returns the poses `T_0_i`.
pub fn write_sequence(dir: &Path, scene: &SequenceScene, seed: u64) -> Result<Vec<RelativePose>, SynthError> {
    ensure_dir(dir)?;
    let renderer = SequenceRenderer::new(scene, seed)?;
    for sub in ["image_l", "image_r"] {
        ensure_dir(&dir.join(sub))?;
    }
    if scene.write_depth {
        ensure_dir(&dir.join("depth_l"))?;
    }
    let first = renderer.pose(0);
    let bar = progress(scene.frames as u64, "frames");
    let mut poses = Vec::with_capacity(scene.frames);
    let (mut kitti, mut tum, mut times) = (String::new(), String::new(), String::new());
    tum.push_str("# timestamp tx ty tz qx qy qz qw (T_0_i, metres)\n");
    for i in 0..scene.frames {
        let f = renderer.render_frame_with(i, scene.write_depth)?;
        write_png(&dir.join("image_l").join(format!("{i:06}.png")), &f.left)?;
        write_png(&dir.join("image_r").join(format!("{i:06}.png")), &f.right)?;
        if scene.write_depth {
            stereo_cv::io::write_pfm(&dir.join("depth_l").join(format!("{i:06}.pfm")), &f.depth_mm)?;
        }
        let rel = f.pose.relative_to(&first);
        let (r, t) = (rel.r_0_i, rel.t_0_i_mm);
        let ts = i as f64 / scene.fps;
        kitti.push_str(&kitti_line(&r, &t));
        kitti.push('\n');
        let q = UnitQuaternion::from_matrix(&r);
        let _ = writeln!(
            tum,
            "{ts:.6} {:.9} {:.9} {:.9} {:.12} {:.12} {:.12} {:.12}",
            t.x / 1000.0,
            t.y / 1000.0,
            t.z / 1000.0,
            q.i,
            q.j,
            q.k,
            q.w
        );
        let _ = writeln!(times, "{ts:.6e}");
        poses.push(rel);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let cal = rectified_calibration(&renderer.rig);
    calib_io::kitti::write(&dir.join("calib.txt"), &cal)?;
    write_atomic(&dir.join("poses.txt"), kitti.as_bytes())?;
    write_atomic(&dir.join("poses_tum.txt"), tum.as_bytes())?;
    write_atomic(&dir.join("times.txt"), times.as_bytes())?;
    write_atomic(&dir.join("calib.toml"), cal.to_toml_string().as_bytes())?;
    let params = toml::to_string(scene).map_err(|e| SynthError::param("scene", e.to_string()))?;
    write_atomic(&dir.join("scene.toml"), params.as_bytes())?;
    Ok(poses)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_pose_of_frame_zero_is_the_identity_and_composes() {
        let r = SequenceRenderer::new(
            &SequenceScene {
                width: 64,
                height: 48,
                focal_px: 50.0,
                frames: 3,
                ..SequenceScene::default()
            },
            1,
        )
        .unwrap();
        let (p0, p1) = (r.pose(0), r.pose(1));
        let id = p0.relative_to(&p0);
        assert!((id.r_0_i - Matrix3::identity()).norm() < 1e-12 && id.t_0_i_mm.norm() < 1e-9);
        // A point seen by camera 1 maps to the same world point through either route.
        let x1 = Vector3::new(100.0, -50.0, 2000.0);
        let rel = p1.relative_to(&p0);
        let world_direct = p1.r_world_cam * x1 + p1.centre_world_mm;
        let world_via_0 = p0.r_world_cam * (rel.r_0_i * x1 + rel.t_0_i_mm) + p0.centre_world_mm;
        assert!((world_direct - world_via_0).norm() < 1e-9);
    }
}
