//! The tracker: per rectified stereo frame, features and their depth, the pose against the
//! local map, keyframes, and tracking loss with recovery.
//!
//! Per frame:
//! 1. ORB on both images (in parallel), grid-bucketed on the left; depth at the left key
//!    points ([`crate::stereo`]).
//! 2. A constant-velocity guess of the pose; local-map points projected with it and matched
//!    to key points near their prediction (Hamming distance, ratio test).
//! 3. OpenCV's `solvePnPRansac` on those 3D-2D matches, `solvePnPRefineLM` on its inliers.
//! 4. Motion-only refinement against the map: the local map projected again with the refined
//!    pose, matched in a small radius, and the pose refined with left and right reprojection
//!    errors under a Huber loss ([`crate::refine`]).
//! 5. Too few inliers: the frame is **lost**, its pose is the constant-velocity bridge. The
//!    next frames first try guided matching from the bridged pose, then relocalisation:
//!    brute-force matching (BFMatcher, Hamming, ratio test) of all key points against the
//!    local map and PnP RANSAC without a guess. After `max_lost_frames` the map restarts at
//!    the bridged pose.
//! 6. A keyframe when tracking weakens or every `keyframe_max_interval` frames: matched
//!    points get its descriptor and stereo measurement, unmatched stereo points become new map
//!    points.

use std::time::Instant;

use nalgebra::{Isometry3, Point3, Vector3};
use opencv::calib3d;
use opencv::core::{DMatch, Mat, Point2f, Point3f, Ptr, TermCriteria, TermCriteria_Type, Vector, CV_8U};
use opencv::features2d::BFMatcher;
use opencv::prelude::*;
use serde::Serialize;

use crate::check::DisparityCheck;
use crate::error::{CvResultExt, SlamError};
use crate::features::{hamming, Descriptor, Extractor, Features};
use crate::geometry::{pose_from_rvec, StereoCamera};
use crate::map::{Keyframe, KeyframeObservation, Map, MapPoint};
use crate::params::{DepthMode, SlamParams, TrackingParams};
use crate::refine::{refine_pose, Observation};
use crate::stereo::{sample_disparities, sparse_disparities, GreyView, SparseStereo};

/// How a frame's pose was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FrameStatus {
    /// The map was (re)started at this frame.
    Initialised,
    /// Tracked against the local map.
    Tracked,
    /// Found again after lost frames, by guided matching from the bridged pose.
    Recovered,
    /// Found again after lost frames by relocalisation against the local map.
    Relocalised,
    /// Too few inliers: the pose is the constant-velocity bridge.
    Lost,
}

/// What happened at one frame.
#[derive(Debug, Clone, Serialize)]
pub struct FrameReport {
    pub index: usize,
    pub status: FrameStatus,
    pub features: usize,
    /// Left features with a depth.
    pub stereo_points: usize,
    /// Map points matched before / inliers after the refinement.
    pub matches: usize,
    pub inliers: usize,
    pub keyframe: bool,
    /// Camera-to-world pose of the left camera (mm).
    #[serde(skip)]
    pub t_world_cam: Isometry3<f64>,
}

/// A run of lost frames and how it ended.
#[derive(Debug, Clone, Serialize)]
pub struct LossEvent {
    pub first_lost_frame: usize,
    pub last_lost_frame: usize,
    /// The frame tracking came back at, `None` if the input ended first.
    pub recovered_at: Option<usize>,
    /// `guided` (matching from the constant-velocity bridge), `relocalised` or `restarted`
    /// (a new map at the bridged pose); the lost frames' poses are the bridge.
    pub how: Option<String>,
}

/// Summed time of each stage, ms.
#[derive(Debug, Clone, Default, Serialize)]
pub struct StageTimes {
    pub features_ms: f64,
    pub stereo_ms: f64,
    pub tracking_ms: f64,
    pub mapping_ms: f64,
    /// Estimating the disparity offset ([`crate::offset`]).
    pub offset_ms: f64,
}

/// One frame's left features and the measured disparity of each (px, `None`: no match);
/// for the calibration check (sparse mode), each matched feature's disparity at its best
/// match, the search beyond zero included ([`crate::stereo::SparseStereo`]).
#[derive(Debug, Clone)]
pub struct Measured {
    pub features: Features,
    pub disparities_px: Vec<Option<f64>>,
    pub check_px: Vec<(u32, f64)>,
}

/// A matched map point and the feature it matched.
#[derive(Debug, Clone, Copy)]
struct Match {
    point: usize,
    feature: usize,
}

/// The visual odometry and mapping state.
pub struct Tracker {
    cam: StereoCamera,
    params: SlamParams,
    left_ex: Extractor,
    right_ex: Extractor,
    sgbm: Option<stereo_depth::Matcher>,
    bf: Ptr<BFMatcher>,
    pub map: Map,
    last_pose: Option<Isometry3<f64>>,
    /// `T_prev_cur` of the last tracked pair of frames.
    velocity: Isometry3<f64>,
    last_tracked: bool,
    lost_run: usize,
    frames_since_keyframe: usize,
    keyframe_inliers: usize,
    pub events: Vec<LossEvent>,
    pub times: StageTimes,
    /// The calibration check ([`crate::check`]); `None` in SGBM mode or when turned off.
    pub check: Option<DisparityCheck>,
}

impl std::fmt::Debug for Tracker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tracker")
            .field("cam", &self.cam)
            .field("map_points", &self.map.points.len())
            .field("keyframes", &self.map.keyframes.len())
            .finish()
    }
}

fn ms(d: std::time::Duration) -> f64 {
    d.as_secs_f64() * 1000.0
}

impl Tracker {
    /// `cam.doffs_px` is the calibration's; `stereo.disparity_offset_px` is added to it.
    pub fn new(mut cam: StereoCamera, params: &SlamParams) -> Result<Self, SlamError> {
        params.validate()?;
        cam.doffs_px += params.stereo.disparity_offset_px;
        let left_ex = Extractor::new(&params.feature, params.features)?;
        let right_ex = Extractor::new(&params.feature, params.features)?;
        let sgbm = match params.stereo.mode {
            DepthMode::Sgbm => {
                let mut p = stereo_depth::DepthParams::preset(&params.stereo.sgbm_preset)?;
                // The preset's range is of `d + doffs`: a calibration whose rectified right
                // principal point lies right of the left one puts far points at raw
                // disparities below zero.
                p.matcher.min_disparity -= cam.doffs_px.round() as i32;
                Some(stereo_depth::Matcher::new(&p)?)
            }
            DepthMode::Sparse => None,
        };
        let bf = BFMatcher::create(opencv::core::NORM_HAMMING, false).ctx("BFMatcher::create")?;
        Ok(Self {
            cam,
            params: params.clone(),
            left_ex,
            right_ex,
            sgbm,
            bf,
            map: Map::default(),
            last_pose: None,
            velocity: Isometry3::identity(),
            last_tracked: false,
            lost_run: 0,
            frames_since_keyframe: 0,
            keyframe_inliers: 0,
            events: Vec::new(),
            times: StageTimes::default(),
            check: params
                .stereo
                .calibration_check()
                .then(|| DisparityCheck::new(params.stereo.below_zero_search_px)),
        })
    }

    pub fn camera(&self) -> &StereoCamera {
        &self.cam
    }

    /// Track one rectified grey frame pair.
    pub fn process(&mut self, index: usize, left: &Mat, right: &Mat) -> Result<FrameReport, SlamError> {
        let measured = self.measure(left, right)?;
        self.process_measured(index, &measured)
    }

    /// The features of a rectified grey frame pair and the measured disparity of each left
    /// key point.
    pub fn measure(&mut self, left: &Mat, right: &Mat) -> Result<Measured, SlamError> {
        let t0 = Instant::now();
        let n = self.params.features;
        let bucket = self.params.feature.bucket;
        let need_right = self.params.stereo.mode == DepthMode::Sparse;
        let (lf, rf) = {
            let (le, re) = (&mut self.left_ex, &mut self.right_ex);
            let (a, b) = rayon::join(
                || le.extract(left, n, bucket),
                || {
                    if need_right {
                        re.extract(right, n, bucket).map(Some)
                    } else {
                        Ok(None)
                    }
                },
            );
            (a?, b?)
        };
        let t1 = Instant::now();
        self.times.features_ms += ms(t1 - t0);
        let stereo = match (&mut self.sgbm, rf) {
            (Some(m), _) => {
                let (d, _) = m.compute_timed(left, right)?;
                SparseStereo {
                    disparities_px: sample_disparities(&lf, &d),
                    check_px: Vec::new(),
                }
            }
            (None, Some(rf)) => {
                let lv = grey_view(left)?;
                let rv = grey_view(right)?;
                sparse_disparities(&lf, &rf, lv, rv, &self.params.stereo, self.cam.doffs_px)
            }
            (None, None) => SparseStereo {
                disparities_px: vec![None; lf.len()],
                check_px: Vec::new(),
            },
        };
        self.times.stereo_ms += ms(t1.elapsed());
        Ok(Measured {
            features: lf,
            disparities_px: stereo.disparities_px,
            check_px: stereo.check_px,
        })
    }

    /// Make map points of points up to `max_baselines` (and give full stereo constraints up
    /// to `far_baselines`) for the frames tracked from now on.
    pub fn set_depth_limits(&mut self, max_baselines: f64, far_baselines: f64) {
        self.params.stereo.max_depth_baselines = max_baselines;
        self.params.stereo.far_baselines = far_baselines;
    }

    /// Use `doffs_px` as the camera's disparity offset for the frames tracked from now on.
    pub fn set_doffs_px(&mut self, doffs_px: f64) {
        self.cam.doffs_px = doffs_px;
    }

    /// Track one frame from its measurements ([`Tracker::measure`]).
    pub fn process_measured(&mut self, index: usize, measured: &Measured) -> Result<FrameReport, SlamError> {
        let t1 = Instant::now();
        if let Some(c) = self.check.as_mut() {
            let doffs = self.cam.doffs_px;
            c.add_frame(&measured.features, &measured.check_px, doffs);
        }
        let lf = &measured.features;
        let far_mm = self.params.stereo.far_baselines * self.cam.baseline_mm;
        let max_mm = self.params.stereo.max_depth_baselines * self.cam.baseline_mm;
        // (right column, or None for far points; camera-frame point)
        let stereo: Vec<Option<(Option<f64>, Point3<f64>)>> = lf
            .points
            .iter()
            .zip(&measured.disparities_px)
            .map(|(p, d)| {
                let d = (*d)?;
                let pc = self.cam.triangulate(p.u_px, p.v_px, d)?;
                (pc.z <= max_mm).then_some(((pc.z <= far_mm).then_some(p.u_px - d), pc))
            })
            .collect();
        let t2 = Instant::now();
        self.times.stereo_ms += ms(t2 - t1);
        let stereo_points = stereo.iter().filter(|s| s.is_some()).count();

        let (mut report, inliers) = self.track(index, lf, &stereo)?;
        report.features = lf.len();
        report.stereo_points = stereo_points;
        let t3 = Instant::now();
        self.times.tracking_ms += ms(t3 - t2);
        match report.status {
            FrameStatus::Lost => {}
            FrameStatus::Initialised => {
                self.initialise(index, &report.t_world_cam, lf, &stereo);
                self.keyframe_inliers = stereo_points;
                report.keyframe = true;
            }
            _ => {
                self.frames_since_keyframe += 1;
                let t = &self.params.tracking;
                let weak = (report.inliers as f64) < t.keyframe_track_ratio * self.keyframe_inliers as f64;
                if self.frames_since_keyframe >= t.keyframe_max_interval
                    || weak
                    || report.inliers < t.keyframe_min_inliers
                {
                    self.insert_keyframe(index, &report.t_world_cam, lf, &stereo, &inliers);
                    self.keyframe_inliers = report.inliers;
                    report.keyframe = true;
                    let (window, rounds) = (
                        self.params.tracking.ba_keyframes,
                        self.params.tracking.ba_iterations,
                    );
                    if window > 0 {
                        crate::ba::adjust_window(&self.cam, &mut self.map, window, rounds);
                        if let Some(kf) = self.map.keyframes.last() {
                            // This frame is the window's newest keyframe: its adjusted pose
                            // is the frame's, and the constant velocity follows it.
                            let delta = report.t_world_cam.inverse() * kf.t_world_cam;
                            self.velocity *= delta;
                            self.last_pose = Some(kf.t_world_cam);
                            report.t_world_cam = kf.t_world_cam;
                        }
                    }
                }
            }
        }
        self.times.mapping_ms += ms(Instant::now() - t3);
        Ok(report)
    }

    /// The pose of one frame, its status and the inlier matches.
    fn track(
        &mut self,
        index: usize,
        lf: &Features,
        stereo: &[Option<(Option<f64>, Point3<f64>)>],
    ) -> Result<(FrameReport, Vec<Match>), SlamError> {
        let t = self.params.tracking.clone();
        let stereo_count = stereo.iter().filter(|s| s.is_some()).count();
        let report = |status, pose, matches, inliers| FrameReport {
            index,
            status,
            features: 0,
            stereo_points: 0,
            matches,
            inliers,
            keyframe: false,
            t_world_cam: pose,
        };
        let Some(last) = self.last_pose else {
            // The first frame: the world frame is this left camera.
            if stereo_count >= t.reloc_min_inliers {
                let pose = Isometry3::identity();
                self.accept(pose, true);
                return Ok((
                    report(FrameStatus::Initialised, pose, stereo_count, stereo_count),
                    Vec::new(),
                ));
            }
            // Nothing to start from yet: hold the origin.
            self.lost_frame(index);
            self.last_pose = None;
            return Ok((report(FrameStatus::Lost, Isometry3::identity(), 0, 0), Vec::new()));
        };
        let predicted = last * self.velocity;
        if self.map.local_start >= self.map.keyframes.len() {
            if stereo_count >= t.reloc_min_inliers {
                self.accept(predicted, false);
                self.close_loss(index, "restarted");
                return Ok((
                    report(FrameStatus::Initialised, predicted, stereo_count, stereo_count),
                    Vec::new(),
                ));
            }
            self.lost_frame(index);
            self.last_pose = Some(predicted);
            return Ok((report(FrameStatus::Lost, predicted, 0, 0), Vec::new()));
        }
        let local = self.map.local_points(t.local_keyframes, index);
        let was_lost = !self.last_tracked;
        // Guided matching from the constant-velocity guess (wider after a loss).
        let radius = if was_lost {
            2.0 * t.match_radius_px
        } else {
            t.match_radius_px
        };
        let mut result = None;
        if !lf.is_empty() {
            let t_cam_world = predicted.inverse();
            let matches = self.guided_match(&local, lf, &t_cam_world, radius, false);
            if matches.len() >= t.min_inliers {
                result = self.solve(&local, lf, stereo, &matches, t.min_inliers, t.ransac_iterations)?;
            }
            if result.is_none() && matches.len() < 3 * t.min_inliers && !was_lost {
                // A sudden motion: try again with a wider window.
                let wide = self.guided_match(&local, lf, &t_cam_world, 3.0 * t.match_radius_px, false);
                if wide.len() >= t.min_inliers {
                    result = self.solve(&local, lf, stereo, &wide, t.min_inliers, t.ransac_iterations)?;
                }
            }
        }
        let mut how = "guided";
        if result.is_none() && lf.len() >= t.reloc_min_inliers {
            result = self.relocalise(&local, lf, stereo)?;
            how = "relocalised";
        }
        match result {
            Some(Solved {
                t_cam_world,
                inliers,
                matches: matched,
            }) => {
                let pose = t_cam_world.inverse();
                let status = if was_lost {
                    self.close_loss(index, how);
                    if how == "guided" {
                        FrameStatus::Recovered
                    } else {
                        FrameStatus::Relocalised
                    }
                } else {
                    FrameStatus::Tracked
                };
                for m in &inliers {
                    self.map.points[m.point].found += 1;
                }
                self.map.cull(&local);
                self.accept(pose, !was_lost);
                Ok((report(status, pose, matched, inliers.len()), inliers))
            }
            None => {
                self.lost_frame(index);
                if self.lost_run > t.max_lost_frames {
                    // Start a new map at the bridged pose with the next usable frame.
                    self.map.local_start = self.map.keyframes.len();
                }
                self.last_pose = Some(predicted);
                Ok((report(FrameStatus::Lost, predicted, 0, 0), Vec::new()))
            }
        }
    }

    /// Take `pose` as the frame's; the velocity is updated only between two tracked frames.
    fn accept(&mut self, pose: Isometry3<f64>, update_velocity: bool) {
        if update_velocity && self.last_tracked {
            if let Some(last) = self.last_pose {
                self.velocity = last.inverse() * pose;
            }
        }
        self.last_pose = Some(pose);
        self.last_tracked = true;
        self.lost_run = 0;
    }

    fn lost_frame(&mut self, index: usize) {
        match self.events.last_mut() {
            Some(e) if !self.last_tracked && e.recovered_at.is_none() => e.last_lost_frame = index,
            _ => self.events.push(LossEvent {
                first_lost_frame: index,
                last_lost_frame: index,
                recovered_at: None,
                how: None,
            }),
        }
        self.last_tracked = false;
        self.lost_run += 1;
    }

    fn close_loss(&mut self, index: usize, how: &str) {
        if let Some(e) = self.events.last_mut() {
            if e.recovered_at.is_none() {
                e.recovered_at = Some(index);
                e.how = Some(how.to_owned());
            }
        }
    }

    /// Match local-map points projected with `t_cam_world` to features within `radius_px`
    /// (times the feature's level scale). `count_visible` counts points predicted in view.
    fn guided_match(
        &mut self,
        local: &[usize],
        lf: &Features,
        t_cam_world: &Isometry3<f64>,
        radius_px: f64,
        count_visible: bool,
    ) -> Vec<Match> {
        let t = &self.params.tracking;
        let max_scale = self
            .params
            .feature
            .scale_factor
            .powi(self.params.feature.levels - 1);
        let mut best_of_feature: Vec<(u32, usize)> = vec![(u32::MAX, usize::MAX); lf.len()];
        for &id in local {
            let mp = &mut self.map.points[id];
            let pc = t_cam_world * mp.position_world_mm;
            let Some(uv) = self.cam.project(&pc) else {
                continue;
            };
            if !self.cam.inside(&uv, 0.0) {
                continue;
            }
            if count_visible {
                mp.visible += 1;
            }
            let (mut best, mut second, mut best_i) = (u32::MAX, u32::MAX, usize::MAX);
            let desc = mp.descriptor;
            lf.for_each_near(uv.x, uv.y, radius_px * max_scale.min(2.0), |i| {
                let f = &lf.points[i];
                let du = f.u_px - uv.x;
                let dv = f.v_px - uv.y;
                let r = radius_px * f.scale.min(2.0);
                if du * du + dv * dv > r * r {
                    return;
                }
                let d = hamming(&desc, &lf.descriptors[i]);
                if d < best {
                    second = best;
                    best = d;
                    best_i = i;
                } else if d < second {
                    second = d;
                }
            });
            if best > t.max_hamming || best_i == usize::MAX {
                continue;
            }
            if second != u32::MAX && f64::from(best) > t.ratio * f64::from(second) {
                continue;
            }
            if best < best_of_feature[best_i].0 {
                best_of_feature[best_i] = (best, id);
            }
        }
        best_of_feature
            .iter()
            .enumerate()
            .filter(|(_, (d, _))| *d != u32::MAX)
            .map(|(feature, &(_, point))| Match { point, feature })
            .collect()
    }

    /// PnP RANSAC on `matches` (`ransac_iterations` draws), `solvePnPRefineLM` on its
    /// inliers, then the motion-only refinement against the local map. `None` when RANSAC
    /// finds no pose or fewer than `min_inliers` survive.
    fn solve(
        &mut self,
        local: &[usize],
        lf: &Features,
        stereo: &[Option<(Option<f64>, Point3<f64>)>],
        matches: &[Match],
        min_inliers: usize,
        ransac_iterations: i32,
    ) -> Result<Option<Solved>, SlamError> {
        let ransac = self.ransac(matches, lf, min_inliers, ransac_iterations)?;
        let Some((start, first)) = ransac else {
            return Ok(None);
        };
        // Motion-only refinement against the local map: matched again in a tight radius
        // around the RANSAC pose (its own inliers when that finds fewer than half as many),
        // then refined.
        let radius = self.params.tracking.refine_radius_px;
        let rematched = self.guided_match(local, lf, &start, radius, true);
        let used: Vec<Match> = if rematched.len() >= first.len() / 2 {
            rematched
        } else {
            first
        };
        let obs: Vec<Observation> = used
            .iter()
            .map(|m| {
                let f = &lf.points[m.feature];
                Observation {
                    point_world_mm: self.map.points[m.point].position_world_mm,
                    u_px: f.u_px,
                    v_px: f.v_px,
                    u_right_px: stereo[m.feature].and_then(|(ur, _)| ur),
                    inv_sigma2: f.inv_sigma2(),
                    rotation_only: self.map.points[m.point].far,
                }
            })
            .collect();
        let (pose, flags) = refine_pose(&self.cam, &start, &obs, 4);
        let inliers: Vec<Match> = used
            .iter()
            .zip(&flags)
            .filter(|(_, ok)| **ok)
            .map(|(m, _)| *m)
            .collect();
        let used_n = used.len();
        if inliers.len() < min_inliers {
            return Ok(None);
        }
        Ok(Some(Solved {
            t_cam_world: pose,
            inliers,
            matches: used_n,
        }))
    }

    /// OpenCV's `solvePnPRansac` (EPnP) on the near map points of `matches`, then
    /// `solvePnPRefineLM` on its inliers: `t_cam_world` and the inlier matches.
    fn ransac(
        &mut self,
        matches: &[Match],
        lf: &Features,
        min_inliers: usize,
        iterations: i32,
    ) -> Result<Option<RansacPose>, SlamError> {
        let t = &self.params.tracking;
        let near: Vec<Match> = matches
            .iter()
            .copied()
            .filter(|m| !self.map.points[m.point].far)
            .collect();
        let matches = if near.len() >= min_inliers {
            &near[..]
        } else {
            matches
        };
        if matches.len() < min_inliers.max(6) {
            return Ok(None);
        }
        let object: Vector<Point3f> = matches
            .iter()
            .map(|m| {
                let p = self.map.points[m.point].position_world_mm;
                Point3f::new(p.x as f32, p.y as f32, p.z as f32)
            })
            .collect();
        let image: Vector<Point2f> = matches
            .iter()
            .map(|m| {
                let f = &lf.points[m.feature];
                Point2f::new(f.u_px as f32, f.v_px as f32)
            })
            .collect();
        let k = stereo_cv::mat::to_mat(&self.cam.k())?;
        let dist = Mat::default();
        let Some((mut rvec, mut tvec, inl)) = pnp_ransac(&object, &image, &k, t, iterations)? else {
            return Ok(None);
        };
        if inl.len() < min_inliers || inl.len() < 6 {
            return Ok(None);
        }
        let obj_in: Vector<Point3f> = inl.iter().filter_map(|i| object.get(i as usize).ok()).collect();
        let img_in: Vector<Point2f> = inl.iter().filter_map(|i| image.get(i as usize).ok()).collect();
        let criteria = TermCriteria::new(
            TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
            20,
            f64::EPSILON,
        )
        .ctx("TermCriteria")?;
        calib3d::solve_pnp_refine_lm(&obj_in, &img_in, &k, &dist, &mut rvec, &mut tvec, criteria)
            .ctx("solvePnPRefineLM")?;
        let Some(pose) = pose_of_mats(&rvec, &tvec)? else {
            return Ok(None);
        };
        Ok(Some((pose, inl.iter().map(|i| matches[i as usize]).collect())))
    }

    /// Brute-force matching of every feature against the local map (ratio test), then PnP
    /// RANSAC without a guess.
    fn relocalise(
        &mut self,
        local: &[usize],
        lf: &Features,
        stereo: &[Option<(Option<f64>, Point3<f64>)>],
    ) -> Result<Option<Solved>, SlamError> {
        let min = self.params.tracking.reloc_min_inliers;
        if local.len() < min {
            return Ok(None);
        }
        let train: Vec<Descriptor> = local.iter().map(|&i| self.map.points[i].descriptor).collect();
        let query = descriptor_mat(&lf.descriptors)?;
        let train_m = descriptor_mat(&train)?;
        let mut knn = Vector::<Vector<DMatch>>::new();
        self.bf
            .knn_train_match(&query, &train_m, &mut knn, 2, &Mat::default(), false)
            .ctx("BFMatcher::knnMatch")?;
        let ratio = self.params.tracking.bf_ratio as f32;
        let max_d = self.params.tracking.max_hamming as f32;
        let mut matches = Vec::new();
        for pair in knn.iter() {
            if pair.len() < 2 {
                continue;
            }
            let (a, b) = (pair.get(0).ctx("knn match")?, pair.get(1).ctx("knn match")?);
            if a.distance <= ratio * b.distance && a.distance <= max_d {
                matches.push(Match {
                    point: local[a.train_idx as usize],
                    feature: a.query_idx as usize,
                });
            }
        }
        if matches.len() < min {
            return Ok(None);
        }
        let iterations = self.params.tracking.reloc_ransac_iterations;
        self.solve(local, lf, stereo, &matches, min, iterations)
    }

    /// Start a map at `pose` from every stereo point of the frame.
    fn initialise(
        &mut self,
        index: usize,
        pose: &Isometry3<f64>,
        lf: &Features,
        stereo: &[Option<(Option<f64>, Point3<f64>)>],
    ) {
        self.map.local_start = self.map.keyframes.len();
        self.insert_keyframe(index, pose, lf, stereo, &[]);
    }

    /// A keyframe: matched points take its descriptor and stereo measurement, unmatched
    /// stereo points become new map points.
    fn insert_keyframe(
        &mut self,
        index: usize,
        pose: &Isometry3<f64>,
        lf: &Features,
        stereo: &[Option<(Option<f64>, Point3<f64>)>],
        inliers: &[Match],
    ) {
        let kf = self.map.keyframes.len();
        let mut matched = vec![false; lf.len()];
        let mut ids = Vec::with_capacity(lf.len());
        let mut observations = Vec::with_capacity(lf.len());
        let observe = |point: usize, feature: usize| {
            let f = &lf.points[feature];
            KeyframeObservation {
                point,
                u_px: f.u_px,
                v_px: f.v_px,
                u_right_px: stereo[feature].and_then(|(ur, _)| ur),
                inv_sigma2: f.inv_sigma2(),
            }
        };
        // Observations are kept for the windowed adjustment only, and only while the keyframe
        // is in its window.
        let window = self.params.tracking.ba_keyframes;
        for m in inliers {
            matched[m.feature] = true;
            if window > 0 {
                observations.push(observe(m.point, m.feature));
            }
            let mp = &mut self.map.points[m.point];
            mp.descriptor = lf.descriptors[m.feature];
            if let Some((ur, pc)) = stereo[m.feature] {
                let w = pose * pc;
                let near = ur.is_some();
                if mp.far && near {
                    // First near measurement: it replaces the far one.
                    mp.position_world_mm = w;
                    mp.measurements = 1;
                    mp.far = false;
                } else if near || mp.far {
                    let n = f64::from(mp.measurements.min(4));
                    mp.position_world_mm =
                        Point3::from((mp.position_world_mm.coords * n + w.coords) / (n + 1.0));
                    mp.measurements += 1;
                }
            }
            ids.push(m.point);
        }
        for (i, s) in stereo.iter().enumerate() {
            let Some((ur, pc)) = s else {
                continue;
            };
            if matched[i] {
                continue;
            }
            if window > 0 {
                observations.push(observe(self.map.points.len(), i));
            }
            ids.push(self.map.points.len());
            self.map.points.push(MapPoint {
                position_world_mm: pose * pc,
                descriptor: lf.descriptors[i],
                measurements: 1,
                visible: 0,
                found: 0,
                keyframe: kf,
                far: ur.is_none(),
                bad: false,
                stamp: 0,
            });
        }
        self.map.keyframes.push(Keyframe {
            frame: index,
            t_world_cam: *pose,
            points: ids,
            observations,
        });
        if let Some(old) = self.map.keyframes.len().checked_sub(window + 1) {
            self.map.keyframes[old].observations = Vec::new();
        }
        self.frames_since_keyframe = 0;
    }
}

/// `t_cam_world` from RANSAC + LM, with its inlier matches.
type RansacPose = (Isometry3<f64>, Vec<Match>);

/// A solved pose with its inlier matches.
#[derive(Debug)]
struct Solved {
    t_cam_world: Isometry3<f64>,
    inliers: Vec<Match>,
    matches: usize,
}

/// Descriptors as an OpenCV `CV_8U` matrix, one row each.
fn descriptor_mat(d: &[Descriptor]) -> Result<Mat, SlamError> {
    let mut m = Mat::new_rows_cols_with_default(d.len() as i32, 32, CV_8U, opencv::core::Scalar::all(0.0))
        .ctx("descriptor matrix")?;
    let bytes = m.data_bytes_mut().ctx("descriptor matrix")?;
    for (i, row) in d.iter().enumerate() {
        bytes[32 * i..32 * i + 32].copy_from_slice(row);
    }
    Ok(m)
}

/// A continuous grey 8-bit `Mat` as bytes.
fn grey_view(m: &Mat) -> Result<GreyView<'_>, SlamError> {
    if m.typ() != CV_8U || !m.is_continuous() {
        return Err(SlamError::input(
            "image",
            "expected a continuous 8-bit grey image",
        ));
    }
    Ok(GreyView {
        data: m.data_bytes().ctx("image bytes")?,
        width: m.cols() as usize,
        height: m.rows() as usize,
    })
}

/// `solvePnPRansac` (EPnP, no distortion: the points are rectified) with the tracking
/// settings' threshold and `iterations` draws: `(rvec, tvec, inlier indices)`, or `None`
/// when it finds no pose.
pub(crate) fn pnp_ransac(
    object: &Vector<Point3f>,
    image: &Vector<Point2f>,
    k: &Mat,
    t: &TrackingParams,
    iterations: i32,
) -> Result<Option<(Mat, Mat, Vector<i32>)>, SlamError> {
    let (mut rvec, mut tvec, mut inl) = (Mat::default(), Mat::default(), Vector::<i32>::new());
    let ok = calib3d::solve_pnp_ransac(
        object,
        image,
        k,
        &Mat::default(),
        &mut rvec,
        &mut tvec,
        false,
        iterations,
        t.ransac_threshold_px as f32,
        0.99,
        &mut inl,
        calib3d::SOLVEPNP_EPNP,
    )
    .ctx("solvePnPRansac")?;
    Ok(ok.then_some((rvec, tvec, inl)))
}

/// The pose of OpenCV's `rvec` and `tvec` (`None` when they are not 3-vectors).
pub(crate) fn pose_of_mats(rvec: &Mat, tvec: &Mat) -> Result<Option<Isometry3<f64>>, SlamError> {
    let r = stereo_cv::mat::to_vec(rvec)?;
    let t = stereo_cv::mat::to_vec(tvec)?;
    if r.len() != 3 || t.len() != 3 {
        return Ok(None);
    }
    Ok(Some(pose_from_rvec(
        &Vector3::new(r[0], r[1], r[2]),
        &Vector3::new(t[0], t[1], t[2]),
    )))
}
