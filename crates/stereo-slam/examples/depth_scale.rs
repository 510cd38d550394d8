//! Translation scale between consecutive frames of a rectified sequence with ground truth,
//! found from the stereo points of one disparity band at a time: for each pair of frames,
//! the points of the first frame (key-point stereo of stereo-slam, depth
//! `f B / (d + doffs)`) are matched to the second frame's key points (mutual nearest
//! Hamming), the pose is found by PnP RANSAC and refined on the inliers, and the length of
//! its translation is divided by the true one. A disparity (depth) error that is an offset
//! makes the ratio grow as the band gets farther; a wrong baseline or focal length makes it
//! the same in every band. The last column needs no ground truth: each band's translation
//! over the 25..50 px band's, in the same pair of frames (1 when depths agree). A second
//! table gives the same ratios for each third of the sequence, with the true rotation per
//! frame there: whether the bands agree with each other and with the truth in a turn as on a
//! straight.
//!
//!   cargo run --release -p stereo-slam --example depth_scale [SEQ_DIR [DISPARITY_OFFSET_PX]]
//!
//! SEQ_DIR (default `$STEREO_DATA/sequences/kitti-clip-a`) holds `image_l/*.png`,
//! `image_r/*.png`, a KITTI `calib.txt` and `poses.txt`. The offset (default 0) is added to
//! the calibration's. With `BENCH_JSON=FILE` both tables are also written there as JSON
//! (`bench/analysis.py`, from which `scripts/bench_report.py` makes the tables of
//! docs/stereo-slam.md).

use std::path::PathBuf;

use anyhow::{Context, Result};
use nalgebra::Vector3;
use opencv::core::{Mat, Point2f, Point3f, Vector};
use opencv::prelude::*;
use opencv::{calib3d, imgcodecs};
use stereo_slam::features::{hamming, Extractor, Features};
use stereo_slam::geometry::{pose_from_rvec, StereoCamera};
use stereo_slam::refine::{refine_pose, Observation};
use stereo_slam::stereo::{sparse_disparities, GreyView};
use stereo_slam::SlamParams;

/// Disparity bands, px.
const BANDS: [(f64, f64); 4] = [(4.0, 12.0), (12.0, 25.0), (25.0, 50.0), (50.0, 200.0)];
/// The band the others are compared with when no ground truth is used (25..50 px).
const REFERENCE_BAND: usize = 2;

struct Frame {
    features: Features,
    disparities_px: Vec<Option<f64>>,
}

fn view(m: &Mat) -> Result<GreyView<'_>> {
    Ok(GreyView {
        data: m.data_bytes()?,
        width: m.cols() as usize,
        height: m.rows() as usize,
    })
}

/// Mutual nearest neighbours by Hamming distance within `max_hamming`.
fn mutual(a: &Features, b: &Features, max_hamming: u32) -> Vec<(usize, usize)> {
    let mut best_b = vec![(u32::MAX, usize::MAX); b.len()];
    let mut best_a = Vec::with_capacity(a.len());
    for (i, da) in a.descriptors.iter().enumerate() {
        let mut best = (u32::MAX, usize::MAX);
        for (j, db) in b.descriptors.iter().enumerate() {
            let d = hamming(da, db);
            if d < best.0 {
                best = (d, j);
            }
            if d < best_b[j].0 {
                best_b[j] = (d, i);
            }
        }
        best_a.push(best);
    }
    best_a
        .iter()
        .enumerate()
        .filter(|(i, (d, j))| *d <= max_hamming && *j != usize::MAX && best_b[*j].1 == *i)
        .map(|(i, &(_, j))| (i, j))
        .collect()
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let dir = args
        .next()
        .map(PathBuf::from)
        .unwrap_or_else(|| stereo_cv::testdata::shared_data_dir().join("sequences/kitti-clip-a"));
    let extra_offset_px: f64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(0.0);
    let calib = calib_io::load_calibration(&[dir.join("calib.txt")], None)?;
    let rect = calib.rectification.context("calib.txt has no rectification")?;
    let (pl, pr) = (rect.p_left, rect.p_right);
    let truth = stereo_slam::output::read_trajectory(&dir.join("poses.txt"))?;
    let mut lefts: Vec<PathBuf> = std::fs::read_dir(dir.join("image_l"))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    lefts.sort();
    let first = imgcodecs::imread(&lefts[0], imgcodecs::IMREAD_GRAYSCALE)?;
    let cam = StereoCamera {
        fx_px: pl[(0, 0)],
        fy_px: pl[(1, 1)],
        cx_px: pl[(0, 2)],
        cy_px: pl[(1, 2)],
        baseline_mm: -pr[(0, 3)] / pr[(0, 0)],
        doffs_px: pr[(0, 2)] - pl[(0, 2)] + extra_offset_px,
        width: first.cols() as u32,
        height: first.rows() as u32,
    };
    let params = SlamParams::default();
    let mut lx = Extractor::new(&params.feature, params.features)?;
    let mut rx = Extractor::new(&params.feature, params.features)?;
    let mut frames = Vec::new();
    for l in &lefts {
        let r = dir.join("image_r").join(l.file_name().context("file name")?);
        let li = imgcodecs::imread(l, imgcodecs::IMREAD_GRAYSCALE)?;
        let ri = imgcodecs::imread(&r, imgcodecs::IMREAD_GRAYSCALE)?;
        anyhow::ensure!(
            !li.empty() && !ri.empty(),
            "cannot read {} or {}",
            l.display(),
            r.display()
        );
        let lf = lx.extract(&li, params.features, true)?;
        let rf = rx.extract(&ri, params.features, true)?;
        let d = sparse_disparities(&lf, &rf, view(&li)?, view(&ri)?, &params.stereo, 0.0).disparities_px;
        frames.push(Frame {
            features: lf,
            disparities_px: d,
        });
    }
    let k = stereo_cv::mat::to_mat(&cam.k())?;
    println!(
        "{} frames, f {:.3} px, B {:.1} mm, doffs {:.2} px: |t| / |t_true| per disparity band (median over pairs)",
        frames.len(),
        cam.fx_px,
        cam.baseline_mm,
        cam.doffs_px
    );
    let mut ratios = vec![Vec::new(); BANDS.len()];
    // Per pair: the true rotation (degrees) and translation length (mm).
    let mut per_pair: Vec<(f64, f64)> = Vec::new();
    // Per pair, each band's translation length (mm), for the ratio to the reference band.
    let mut lengths: Vec<Vec<Option<f64>>> = Vec::new();
    for (i, w) in frames.windows(2).enumerate() {
        lengths.push(vec![None; BANDS.len()]);
        let true_motion = truth[i + 1].t_world_cam_m.inverse() * truth[i].t_world_cam_m;
        let t_true = true_motion.translation.vector * 1000.0;
        per_pair.push((true_motion.rotation.angle().to_degrees(), t_true.norm()));
        let matches = mutual(&w[0].features, &w[1].features, params.tracking.max_hamming);
        for (band, &(lo, hi)) in BANDS.iter().enumerate() {
            let mut obs = Vec::new();
            let (mut object, mut image) = (Vector::<Point3f>::new(), Vector::<Point2f>::new());
            for &(a, b) in &matches {
                let Some(d) = w[0].disparities_px[a].filter(|d| *d >= lo && *d < hi) else {
                    continue;
                };
                let (fa, fb) = (&w[0].features.points[a], &w[1].features.points[b]);
                let Some(x) = cam.triangulate(fa.u_px, fa.v_px, d) else {
                    continue;
                };
                object.push(Point3f::new(x.x as f32, x.y as f32, x.z as f32));
                image.push(Point2f::new(fb.u_px as f32, fb.v_px as f32));
                obs.push(Observation {
                    point_world_mm: x,
                    u_px: fb.u_px,
                    v_px: fb.v_px,
                    u_right_px: w[1].disparities_px[b].map(|d| fb.u_px - d),
                    inv_sigma2: 1.0 / (fb.scale * fb.scale),
                    rotation_only: false,
                });
            }
            if obs.len() < 15 {
                continue;
            }
            let (mut rvec, mut tvec, mut inl) = (Mat::default(), Mat::default(), Vector::<i32>::new());
            let ok = calib3d::solve_pnp_ransac(
                &object,
                &image,
                &k,
                &Mat::default(),
                &mut rvec,
                &mut tvec,
                false,
                300,
                2.0,
                0.99,
                &mut inl,
                calib3d::SOLVEPNP_EPNP,
            )?;
            if !ok || inl.len() < 12 {
                continue;
            }
            let (r, t) = (stereo_cv::mat::to_vec(&rvec)?, stereo_cv::mat::to_vec(&tvec)?);
            let start = pose_from_rvec(&Vector3::new(r[0], r[1], r[2]), &Vector3::new(t[0], t[1], t[2]));
            let inliers: Vec<Observation> = inl.iter().map(|i| obs[i as usize]).collect();
            let (pose, _) = refine_pose(&cam, &start, &inliers, 4);
            ratios[band].push(pose.translation.vector.norm() / t_true.norm());
            lengths[i][band] = Some(pose.translation.vector.norm());
        }
    }
    println!(
        "{:>14} {:>10} {:>8} {:>10}",
        "disparity px", "depth m", "pairs", "ratio"
    );
    let mut json_bands = Vec::new();
    for (band, &(lo, hi)) in BANDS.iter().enumerate() {
        let v = &mut ratios[band];
        if v.is_empty() {
            continue;
        }
        v.sort_by(f64::total_cmp);
        let depth = |d: f64| cam.fx_px * cam.baseline_mm / (d + cam.doffs_px) / 1000.0;
        // No ground truth: this band's translation over the reference band's, same pair.
        let mut rel: Vec<f64> = lengths
            .iter()
            .filter_map(|l| Some(l[band]? / l[REFERENCE_BAND]?))
            .collect();
        rel.sort_by(f64::total_cmp);
        let rel_median = rel.get(rel.len() / 2).copied().unwrap_or(f64::NAN);
        println!(
            "{:>6.0}..{:<6.0} {:>4.0}..{:<4.0} {:>8} {:>10.4} {:>16.4}",
            lo,
            hi,
            depth(hi),
            depth(lo),
            v.len(),
            v[v.len() / 2],
            rel_median
        );
        json_bands.push(serde_json::json!({
            "disparity_px": [lo, hi], "depth_m": [depth(hi), depth(lo)], "pairs": v.len(),
            "ratio_to_truth": v[v.len() / 2],
            "ratio_to_reference_band": (!rel_median.is_nan()).then_some(rel_median),
        }));
    }
    let mut json_thirds = Vec::new();
    println!("by third of the sequence: mean true rotation per frame, median ratio per band");
    let n = per_pair.len();
    for part in 0..3 {
        let range = part * n / 3..(part + 1) * n / 3;
        if range.is_empty() {
            continue;
        }
        let turn = per_pair[range.clone()].iter().map(|p| p.0).sum::<f64>() / range.len() as f64;
        let cells: Vec<Option<f64>> = (0..BANDS.len())
            .map(|band| {
                let mut v: Vec<f64> = range
                    .clone()
                    .filter_map(|i| Some(lengths[i][band]? / per_pair[i].1))
                    .collect();
                v.sort_by(f64::total_cmp);
                (v.len() > 2).then(|| v[v.len() / 2])
            })
            .collect();
        json_thirds.push(serde_json::json!({
            "pairs": [part * n / 3, (part + 1) * n / 3 - 1], "turn_deg_per_frame": turn,
            "ratio_to_truth_per_band": cells,
        }));
        let cells: Vec<String> = cells
            .iter()
            .map(|c| c.map_or("     -".to_string(), |r| format!("{r:>6.3}")))
            .collect();
        println!(
            "pairs {:>2}..{:<2} {:>5.2} deg/frame  {}",
            part * n / 3,
            (part + 1) * n / 3 - 1,
            turn,
            cells.join(" ")
        );
    }
    if let Some(path) = std::env::var_os("BENCH_JSON") {
        let json = serde_json::json!({
            "frames": frames.len(), "doffs_px": cam.doffs_px, "extra_offset_px": extra_offset_px,
            "bands": json_bands, "thirds": json_thirds,
        });
        stereo_cv::io::write_atomic(std::path::Path::new(&path), &serde_json::to_vec_pretty(&json)?)?;
    }
    Ok(())
}
