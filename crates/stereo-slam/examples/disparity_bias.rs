//! Disparity error of the key-point stereo (sparse row matching and SGBM samples) against
//! KITTI 2012 ground truth, binned by true disparity: is there a systematic offset?
//!
//!   cargo run --release -p stereo-slam --example disparity_bias [PAIR_DIR]
//!
//! PAIR_DIR defaults to `$STEREO_DATA/stereo/kitti2012-000070` (`image_0`, `image_1`,
//! `disp_occ`: uint16 PNG, disparity x 256, 0 = no truth). With `BENCH_JSON=FILE` the bins
//! are also written there as JSON (`bench/analysis.py`, from which `scripts/bench_report.py`
//! makes the table of docs/stereo-slam.md).

use std::path::PathBuf;

use anyhow::{Context, Result};
use opencv::imgcodecs;
use opencv::prelude::*;
use stereo_slam::features::Extractor;
use stereo_slam::stereo::{sample_disparities, sparse_disparities, GreyView};
use stereo_slam::SlamParams;

fn view(m: &Mat) -> Result<GreyView<'_>> {
    Ok(GreyView {
        data: m.data_bytes()?,
        width: m.cols() as usize,
        height: m.rows() as usize,
    })
}

fn main() -> Result<()> {
    let dir = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| stereo_cv::testdata::shared_data_dir().join("stereo/kitti2012-000070"));
    let name = "000070_10.png";
    let read = |sub: &str, flags: i32| -> Result<Mat> {
        let p = dir.join(sub).join(name);
        let m = imgcodecs::imread(&p, flags).with_context(|| format!("{}", p.display()))?;
        anyhow::ensure!(!m.empty(), "cannot read {}", p.display());
        Ok(m)
    };
    let left = read("image_0", imgcodecs::IMREAD_GRAYSCALE)?;
    let right = read("image_1", imgcodecs::IMREAD_GRAYSCALE)?;
    let gt = read("disp_occ", imgcodecs::IMREAD_UNCHANGED)?;
    let params = SlamParams::default();
    let mut lx = Extractor::new(&params.feature, params.features)?;
    let mut rx = Extractor::new(&params.feature, params.features)?;
    let lf = lx.extract(&left, params.features, params.feature.bucket)?;
    let rf = rx.extract(&right, params.features, params.feature.bucket)?;
    let sparse =
        sparse_disparities(&lf, &rf, view(&left)?, view(&right)?, &params.stereo, 0.0).disparities_px;
    let dp = stereo_depth::DepthParams::preset(&params.stereo.sgbm_preset)?;
    let mut m = stereo_depth::Matcher::new(&dp)?;
    let (dense, _) = m.compute_timed(&left, &right)?;
    let sgbm = sample_disparities(&lf, &dense);
    // Ground truth at the key point: bilinear over the four pixels around it when all four
    // have truth and agree within 1 px (a depth edge otherwise).
    let gt_at = |u: f64, v: f64| -> Option<f64> {
        let (u0, v0) = (u.floor() as i32, v.floor() as i32);
        if u0 < 0 || v0 < 0 || u0 + 1 >= gt.cols() || v0 + 1 >= gt.rows() {
            return None;
        }
        let g = |x: i32, y: i32| -> Option<f64> {
            let raw = *gt.at_2d::<u16>(y, x).ok()?;
            (raw > 0).then(|| f64::from(raw) / 256.0)
        };
        let q4 = [g(u0, v0), g(u0 + 1, v0), g(u0, v0 + 1), g(u0 + 1, v0 + 1)];
        let Some(q) = q4.iter().copied().collect::<Option<Vec<f64>>>() else {
            // Sparse truth: the valid pixels of the 2x2 around it, if they agree within 1 px.
            let valid: Vec<f64> = q4.iter().flatten().copied().collect();
            let (lo, hi) = valid
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
            return (!valid.is_empty() && hi - lo <= 1.0)
                .then(|| valid.iter().sum::<f64>() / valid.len() as f64);
        };
        let (lo, hi) = q
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        if hi - lo > 1.0 {
            return None;
        }
        let (a, b) = (u - f64::from(u0), v - f64::from(v0));
        Some((q[0] * (1.0 - a) + q[1] * a) * (1.0 - b) + (q[2] * (1.0 - a) + q[3] * a) * b)
    };
    let bins = [
        (0.0, 10.0),
        (10.0, 15.0),
        (15.0, 20.0),
        (20.0, 30.0),
        (30.0, 50.0),
        (50.0, 80.0),
        (80.0, 200.0),
    ];
    let with_gt = lf
        .points
        .iter()
        .filter(|p| gt_at(p.u_px, p.v_px).is_some())
        .count();
    println!(
        "{} left key points, {} with truth, {} sparse disparities, {} sgbm",
        lf.len(),
        with_gt,
        sparse.iter().flatten().count(),
        sgbm.iter().flatten().count()
    );
    let mut json = serde_json::Map::new();
    for (label, est) in [("sparse", &sparse), ("sgbm", &sgbm)] {
        let mut json_bins = Vec::new();
        println!("{label}: error = estimate - truth at ORB key points (|error| <= 3 px kept), px");
        println!(
            "{:>12} {:>6} {:>8} {:>8} {:>8} {:>8} {:>9}",
            "true d", "n", "mean", "median", "mad", "outl>3", "level0 mean"
        );
        for &(lo, hi) in &bins {
            let mut e = Vec::new();
            let mut e0 = Vec::new();
            let mut outliers = 0;
            for (i, p) in lf.points.iter().enumerate() {
                let (Some(d), Some(g)) = (est[i], gt_at(p.u_px, p.v_px)) else {
                    continue;
                };
                if g < lo || g >= hi {
                    continue;
                }
                if (d - g).abs() > 3.0 {
                    outliers += 1;
                    continue;
                }
                e.push(d - g);
                if p.octave == 0 {
                    e0.push(d - g);
                }
            }
            if e.is_empty() {
                continue;
            }
            let mean = e.iter().sum::<f64>() / e.len() as f64;
            let mut s = e.clone();
            s.sort_by(f64::total_cmp);
            let med = s[s.len() / 2];
            let mut a: Vec<f64> = s.iter().map(|x| (x - med).abs()).collect();
            a.sort_by(f64::total_cmp);
            let mean0 = if e0.is_empty() {
                f64::NAN
            } else {
                e0.iter().sum::<f64>() / e0.len() as f64
            };
            println!(
                "{:>5.0}..{:<5.0} {:>6} {:>8.3} {:>8.3} {:>8.3} {:>8} {:>9.3}",
                lo,
                hi,
                e.len(),
                mean,
                med,
                a[a.len() / 2],
                outliers,
                mean0
            );
            json_bins.push(serde_json::json!({
                "true_disparity_px": [lo, hi], "n": e.len(), "mean_px": mean,
                "median_px": med, "mad_px": a[a.len() / 2], "outliers": outliers,
            }));
        }
        json.insert(label.to_string(), json_bins.into());
    }
    if let Some(path) = std::env::var_os("BENCH_JSON") {
        let bytes = serde_json::to_vec_pretty(&json)?;
        stereo_cv::io::write_atomic(std::path::Path::new(&path), &bytes)?;
    }
    Ok(())
}
