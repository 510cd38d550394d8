//! The map: 3D points (world frame, mm) with a descriptor each, made from the stereo key
//! points of keyframes; the local map is the points of the last few keyframes.

use nalgebra::{Isometry3, Point3};

use crate::features::Descriptor;
use crate::refine::Observation;

/// One map point.
#[derive(Debug, Clone)]
pub struct MapPoint {
    pub position_world_mm: Point3<f64>,
    /// The descriptor of its latest keyframe observation.
    pub descriptor: Descriptor,
    /// Stereo measurements averaged into the position (capped, so it keeps adapting).
    pub measurements: u32,
    /// Frames in which it was predicted inside the image / matched as an inlier.
    pub visible: u32,
    pub found: u32,
    /// The keyframe that made it.
    pub keyframe: usize,
    /// Measured only beyond the far limit: constrains rotation only.
    pub far: bool,
    /// Dropped by culling (too rarely found where predicted).
    pub bad: bool,
    /// Last frame whose local map listed it (dedup stamp).
    pub(crate) stamp: usize,
}

/// A keyframe: its frame index, pose and the map points it saw.
#[derive(Debug, Clone)]
pub struct Keyframe {
    pub frame: usize,
    pub t_world_cam: Isometry3<f64>,
    pub points: Vec<usize>,
    /// Where it saw them, for the windowed adjustment ([`crate::ba`]): empty when that is
    /// off, and emptied when the keyframe leaves its window.
    pub observations: Vec<KeyframeObservation>,
}

/// A map point as a keyframe saw it: its key point and, for a stereo point, the right column.
#[derive(Debug, Clone, Copy)]
pub struct KeyframeObservation {
    pub point: usize,
    pub u_px: f64,
    pub v_px: f64,
    pub u_right_px: Option<f64>,
    /// `1 / scale^2` of the key point's pyramid level.
    pub inv_sigma2: f64,
}

impl KeyframeObservation {
    /// As an observation of the point at `position_world_mm`, for the pose refinement.
    pub fn at(&self, position_world_mm: Point3<f64>) -> Observation {
        Observation {
            point_world_mm: position_world_mm,
            u_px: self.u_px,
            v_px: self.v_px,
            u_right_px: self.u_right_px,
            inv_sigma2: self.inv_sigma2,
            rotation_only: false,
        }
    }
}

/// All map points and keyframes.
#[derive(Debug, Clone, Default)]
pub struct Map {
    pub points: Vec<MapPoint>,
    pub keyframes: Vec<Keyframe>,
    /// The local map uses keyframes from this one on (a restart after a long loss moves it).
    pub local_start: usize,
}

impl Map {
    /// Indices of the good points seen by the last `n` keyframes, each once.
    pub fn local_points(&mut self, n: usize, stamp: usize) -> Vec<usize> {
        let mut out = Vec::new();
        let first = self.keyframes.len().saturating_sub(n).max(self.local_start);
        for kf in &self.keyframes[first..] {
            for &p in &kf.points {
                let mp = &mut self.points[p];
                if mp.bad || mp.stamp == stamp + 1 {
                    continue;
                }
                mp.stamp = stamp + 1;
                out.push(p);
            }
        }
        out
    }

    /// Good map points (for the PLY and the picture).
    pub fn good_points(&self) -> impl Iterator<Item = &MapPoint> {
        self.points.iter().filter(|p| !p.bad)
    }

    /// Mark points bad that were predicted in view often but rarely found.
    pub fn cull(&mut self, ids: &[usize]) {
        for &i in ids {
            let p = &mut self.points[i];
            if p.visible >= 4 && f64::from(p.found) < 0.25 * f64::from(p.visible) {
                p.bad = true;
            }
        }
    }
}
