//! ORB features spread over the image: OpenCV's ORB detects more candidates than needed,
//! a grid keeps the strongest of each cell (as ORB-SLAM's bucketing does), and OpenCV then
//! computes the descriptors of the kept ones. Descriptors are 256-bit, compared by Hamming
//! distance.

use opencv::core::{KeyPoint, Mat, Vector};
use opencv::features2d::{ORB_ScoreType, ORB};
use opencv::prelude::*;

use crate::error::{CvResultExt, SlamError};
use crate::params::FeatureParams;

/// A 256-bit ORB descriptor.
pub type Descriptor = [u8; 32];

/// Hamming distance of two descriptors.
#[inline]
pub fn hamming(a: &Descriptor, b: &Descriptor) -> u32 {
    let mut d = 0;
    for k in 0..4 {
        let x = u64::from_le_bytes(a[8 * k..8 * k + 8].try_into().unwrap_or([0; 8]));
        let y = u64::from_le_bytes(b[8 * k..8 * k + 8].try_into().unwrap_or([0; 8]));
        d += (x ^ y).count_ones();
    }
    d
}

/// One key point, at full resolution (px, pixel-centre origin).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feature {
    pub u_px: f64,
    pub v_px: f64,
    /// Pyramid level it was found at.
    pub octave: i32,
    /// `scale_factor ^ octave`: the key point's size relative to level 0.
    pub scale: f64,
    pub response: f32,
}

impl Feature {
    /// `1 / scale^2`: the weight of its position's error, measured in level pixels.
    pub fn inv_sigma2(&self) -> f64 {
        1.0 / (self.scale * self.scale)
    }
}

/// The features of one image with a grid index for radius searches.
#[derive(Debug, Clone, Default)]
pub struct Features {
    pub points: Vec<Feature>,
    pub descriptors: Vec<Descriptor>,
    grid: Grid,
}

#[derive(Debug, Clone, Default)]
struct Grid {
    cell_px: f64,
    cols: usize,
    rows: usize,
    cells: Vec<Vec<u32>>,
}

impl Features {
    pub(crate) fn new(points: Vec<Feature>, descriptors: Vec<Descriptor>, width: u32, height: u32) -> Self {
        let cell_px = 24.0;
        let cols = (f64::from(width) / cell_px).ceil().max(1.0) as usize;
        let rows = (f64::from(height) / cell_px).ceil().max(1.0) as usize;
        let mut cells = vec![Vec::new(); cols * rows];
        for (i, p) in points.iter().enumerate() {
            let c = ((p.u_px / cell_px).floor().max(0.0) as usize).min(cols - 1);
            let r = ((p.v_px / cell_px).floor().max(0.0) as usize).min(rows - 1);
            cells[r * cols + c].push(i as u32);
        }
        Self {
            points,
            descriptors,
            grid: Grid {
                cell_px,
                cols,
                rows,
                cells,
            },
        }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Indices of the features within `radius_px` of `(u, v)`, calling `f` for each.
    pub fn for_each_near(&self, u: f64, v: f64, radius_px: f64, mut f: impl FnMut(usize)) {
        let g = &self.grid;
        if g.cells.is_empty() {
            return;
        }
        let c0 = ((u - radius_px) / g.cell_px).floor().max(0.0) as usize;
        let r0 = ((v - radius_px) / g.cell_px).floor().max(0.0) as usize;
        let c1 = (((u + radius_px) / g.cell_px).floor().max(0.0) as usize).min(g.cols - 1);
        let r1 = (((v + radius_px) / g.cell_px).floor().max(0.0) as usize).min(g.rows - 1);
        let r2 = radius_px * radius_px;
        for r in r0..=r1 {
            for c in c0..=c1 {
                for &i in &g.cells[r * g.cols + c] {
                    let p = &self.points[i as usize];
                    let (du, dv) = (p.u_px - u, p.v_px - v);
                    if du * du + dv * dv <= r2 {
                        f(i as usize);
                    }
                }
            }
        }
    }
}

/// Detects and describes ORB features, built once.
pub struct Extractor {
    orb: opencv::core::Ptr<ORB>,
    params: FeatureParams,
}

impl std::fmt::Debug for Extractor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Extractor").field("params", &self.params).finish()
    }
}

impl Extractor {
    pub fn new(params: &FeatureParams, features: usize) -> Result<Self, SlamError> {
        let candidates = (features as f64 * params.candidate_factor).round() as i32;
        let orb = ORB::create(
            candidates.max(16),
            params.scale_factor as f32,
            params.levels,
            params.edge_threshold_px,
            0,
            2,
            ORB_ScoreType::HARRIS_SCORE,
            31,
            params.fast_threshold,
        )
        .ctx("ORB::create")?;
        Ok(Self {
            orb,
            params: params.clone(),
        })
    }

    /// Features of a grey 8-bit image: at most `max_features`, the strongest of each grid
    /// cell first (bucketing), when `bucket` is set.
    pub fn extract(&mut self, image: &Mat, max_features: usize, bucket: bool) -> Result<Features, SlamError> {
        let (w, h) = (image.cols().max(0) as u32, image.rows().max(0) as u32);
        let mut kps = Vector::<KeyPoint>::new();
        self.orb
            .detect(image, &mut kps, &Mat::default())
            .ctx("ORB::detect")?;
        let all: Vec<KeyPoint> = kps.to_vec();
        let kept = if bucket {
            bucket_keypoints(&all, max_features, self.params.cell_px, w, h)
        } else {
            let mut v = all;
            v.sort_by(|a, b| b.response().total_cmp(&a.response()));
            v.truncate(max_features);
            v
        };
        let mut kps = Vector::<KeyPoint>::from_iter(kept);
        let mut desc = Mat::default();
        self.orb.compute(image, &mut kps, &mut desc).ctx("ORB::compute")?;
        let mut points = Vec::with_capacity(kps.len());
        let mut descriptors = Vec::with_capacity(kps.len());
        let bytes = if desc.rows() > 0 {
            desc.data_bytes().ctx("ORB descriptors")?
        } else {
            &[]
        };
        let sf = self.params.scale_factor;
        for (i, kp) in kps.iter().enumerate() {
            let Some(row) = bytes.get(32 * i..32 * i + 32) else {
                break;
            };
            let mut d = [0u8; 32];
            d.copy_from_slice(row);
            let pt = kp.pt();
            let scale = sf.powi(kp.octave());
            // OpenCV's ORB scales a level's key point by `scale` alone; with pixel centres at
            // whole numbers on every level (as the pyramid's resize has them) the level-0
            // position is `scale * x + (scale - 1) / 2` (test below).
            let centre = 0.5 * (scale - 1.0);
            points.push(Feature {
                u_px: f64::from(pt.x) + centre,
                v_px: f64::from(pt.y) + centre,
                octave: kp.octave(),
                scale,
                response: kp.response(),
            });
            descriptors.push(d);
        }
        Ok(Features::new(points, descriptors, w, h))
    }
}

/// Keep at most `target` key points spread over a grid of `cell_px` cells: every cell gives
/// its strongest first, round by round, so textured corners cannot take the whole budget.
fn bucket_keypoints(all: &[KeyPoint], target: usize, cell_px: f64, width: u32, height: u32) -> Vec<KeyPoint> {
    if all.len() <= target {
        return all.to_vec();
    }
    let cols = (f64::from(width) / cell_px).ceil().max(1.0) as usize;
    let rows = (f64::from(height) / cell_px).ceil().max(1.0) as usize;
    let mut cells: Vec<Vec<usize>> = vec![Vec::new(); cols * rows];
    for (i, kp) in all.iter().enumerate() {
        let p = kp.pt();
        let c = ((f64::from(p.x) / cell_px).floor().max(0.0) as usize).min(cols - 1);
        let r = ((f64::from(p.y) / cell_px).floor().max(0.0) as usize).min(rows - 1);
        cells[r * cols + c].push(i);
    }
    for cell in &mut cells {
        cell.sort_by(|&a, &b| all[b].response().total_cmp(&all[a].response()));
    }
    let mut out = Vec::with_capacity(target);
    let mut round = 0;
    while out.len() < target {
        let mut any = false;
        for cell in &cells {
            if let Some(&i) = cell.get(round) {
                any = true;
                out.push(all[i].clone());
                if out.len() == target {
                    break;
                }
            }
        }
        if !any {
            break;
        }
        round += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{Size, CV_8UC1};

    /// A level-1 key point of an image enlarged twice (`INTER_LINEAR`, so that its pixel
    /// `2 x + 0.5` is the small image's pixel `x`) lies where the small image's level-0 key
    /// point does, mapped so: the pyramid's half-pixel is put back (OpenCV's ORB alone puts it
    /// 0.5 px up and left).
    #[test]
    fn key_points_of_upper_levels_are_in_level_0_pixels_with_centres_at_whole_numbers() {
        let mut small =
            Mat::new_rows_cols_with_default(240, 320, CV_8UC1, opencv::core::Scalar::all(0.0)).expect("mat");
        opencv::core::randu(
            &mut small,
            &opencv::core::Scalar::all(0.0),
            &opencv::core::Scalar::all(255.0),
        )
        .expect("randu");
        let mut blurred = Mat::default();
        opencv::imgproc::gaussian_blur_def(&small, &mut blurred, Size::new(5, 5), 1.5).expect("blur");
        let mut big = Mat::default();
        opencv::imgproc::resize(
            &blurred,
            &mut big,
            Size::new(640, 480),
            0.0,
            0.0,
            opencv::imgproc::INTER_LINEAR,
        )
        .expect("resize");
        let params = |levels| FeatureParams {
            scale_factor: 2.0,
            levels,
            ..FeatureParams::default()
        };
        let f0 = Extractor::new(&params(1), 1000)
            .expect("orb")
            .extract(&blurred, 1000, false)
            .expect("small");
        let f1 = Extractor::new(&params(2), 4000)
            .expect("orb")
            .extract(&big, 4000, false)
            .expect("big");
        let mut offsets = Vec::new();
        for q in f1.points.iter().filter(|p| p.octave == 1) {
            let near = f0
                .points
                .iter()
                .map(|p| (2.0 * p.u_px + 0.5 - q.u_px, 2.0 * p.v_px + 0.5 - q.v_px))
                .min_by(|a, b| (a.0.abs() + a.1.abs()).total_cmp(&(b.0.abs() + b.1.abs())));
            if let Some((du, dv)) = near.filter(|(du, dv)| du.abs() + dv.abs() < 3.0) {
                offsets.push(du + dv);
            }
        }
        assert!(offsets.len() > 100, "{} pairs", offsets.len());
        offsets.sort_by(f64::total_cmp);
        let median = offsets[offsets.len() / 2];
        assert!(
            median.abs() < 0.05,
            "median offset {median} px over {} pairs",
            offsets.len()
        );
    }
}
