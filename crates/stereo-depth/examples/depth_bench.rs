//! Benchmark of every preset on the shared Middlebury cones and KITTI pairs, next to the
//! Python OpenCV peer (its JSON from `bench/peer.py`), as a markdown table; then the
//! kitti-clip-a batch throughput, parallel (rayon, one OpenCV thread per worker) against a
//! sequential loop of the same per-pair work. Run through `bench/depth_bench.sh`.
//!
//! `cargo run --release -p stereo-depth --example depth_bench -- [--runs N] [--peer peer.json]
//! [--only PRESET] [--set KEY=VALUE ...] [--no-batch]` (`--only`/`--set` for tuning a preset).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use opencv::core::Mat;
use opencv::imgcodecs;
use rayon::prelude::*;
use stereo_cv::io::read_image;
use stereo_depth::eval::{evaluate, read_disparity, ErrorRule};
use stereo_depth::params::preset_names;
use stereo_depth::{DepthParams, Matcher};

struct Pair {
    name: &'static str,
    metric: &'static str,
    left: Mat,
    right: Mat,
    gt: stereo_cv::io::FloatImage,
    num_disparities: i32,
    rule: ErrorRule,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let opt = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let runs: usize = opt("--runs").map(|s| s.parse()).transpose()?.unwrap_or(7);
    let peer: Option<serde_json::Value> = opt("--peer")
        .map(|p| -> Result<serde_json::Value> {
            Ok(serde_json::from_str(
                &std::fs::read_to_string(&p).with_context(|| p.clone())?,
            )?)
        })
        .transpose()?;
    let only = opt("--only");
    let sets: Vec<String> = args
        .windows(2)
        .filter(|w| w[0] == "--set")
        .map(|w| w[1].clone())
        .collect();
    let data = stereo_cv::testdata::shared_data_dir();
    let s = data.join("stereo");
    let load = |p: &str| read_image(&s.join(p), imgcodecs::IMREAD_COLOR);
    let pairs = [
        Pair {
            name: "cones",
            metric: "bad 1.0",
            left: load("middlebury2003-cones/im2.png")?,
            right: load("middlebury2003-cones/im6.png")?,
            gt: read_disparity(&s.join("middlebury2003-cones/disp2.png"), None)?,
            num_disparities: 64,
            rule: ErrorRule::BAD1,
        },
        Pair {
            name: "kitti",
            metric: "D1",
            left: load("kitti2012-000070/colored_0/000070_10.png")?,
            right: load("kitti2012-000070/colored_1/000070_10.png")?,
            gt: read_disparity(&s.join("kitti2012-000070/disp_occ/000070_10.png"), None)?,
            num_disparities: 128,
            rule: ErrorRule::KITTI_D1,
        },
    ];
    println!("| pair | tool | preset | error (all, invalid = error) | density | ms/pair | time vs Python plain SGBM |");
    println!("|---|---|---|---|---|---|---|");
    for pair in &pairs {
        let peer_ms = peer.as_ref().and_then(|p| p[pair.name]["plain"]["ms"].as_f64());
        if let Some(p) = &peer {
            for (key, label) in [
                ("plain", "plain SGBM (usual settings)"),
                ("wls", "SGBM + WLS (lambda 8000, sigma 1.5)"),
            ] {
                let r = &p[pair.name][key];
                if let (Some(e), Some(d), Some(ms)) =
                    (r["error"].as_f64(), r["density"].as_f64(), r["ms"].as_f64())
                {
                    let ratio = peer_ms.map_or(String::from("-"), |b| format!("{:.2}x", ms / b));
                    println!(
                        "| {} | Python OpenCV {} | {label} | {} {e:.2} % | {d:.1} % | {ms:.1} | {ratio} |",
                        pair.name,
                        p["opencv"].as_str().unwrap_or("?"),
                        pair.metric
                    );
                }
            }
        }
        for preset in preset_names() {
            if only.as_deref().is_some_and(|o| o != preset) {
                continue;
            }
            let mut ov = vec![format!("matcher.num_disparities={}", pair.num_disparities)];
            ov.extend(sets.iter().cloned());
            let params = DepthParams::preset_with_overrides(preset, &ov)?;
            let mut m = Matcher::new(&params)?;
            let mut times = Vec::new();
            let mut report = None;
            m.compute_timed(&pair.left, &pair.right)?; // warm-up
            for _ in 0..runs {
                let t = Instant::now();
                let (d, _) = m.compute_timed(&pair.left, &pair.right)?;
                times.push(t.elapsed().as_secs_f64() * 1e3);
                report = Some(evaluate(&d, &pair.gt, pair.rule)?);
            }
            let ms = median(times);
            let ratio = peer_ms.map_or(String::from("-"), |b| format!("{:.2}x", ms / b));
            if let Some(r) = report {
                println!(
                    "| {} | stereo-depth (OpenCV {}) | {preset} | {} {:.2} % | {:.1} % | {ms:.1} | {ratio} |",
                    pair.name,
                    opencv::core::CV_VERSION,
                    pair.metric,
                    r.error_all_pct,
                    r.density_pct
                );
            }
        }
    }
    if args.iter().any(|a| a == "--no-batch") {
        return Ok(());
    }
    batch_throughput(&data.join("sequences/kitti-clip-a"))
}

/// kitti-clip-a: 51 pairs, the default preset, decode + match per pair (no file output).
fn batch_throughput(dir: &Path) -> Result<()> {
    let mut names: Vec<PathBuf> = std::fs::read_dir(dir.join("image_l"))
        .with_context(|| dir.display().to_string())?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    names.sort();
    let pairs: Vec<(PathBuf, PathBuf)> = names
        .iter()
        .filter_map(|l| l.file_name().map(|n| (l.clone(), dir.join("image_r").join(n))))
        .collect();
    let params = DepthParams::preset("default")?;
    let work = |m: &mut Matcher, (l, r): &(PathBuf, PathBuf)| -> Result<f64> {
        let left = read_image(l, imgcodecs::IMREAD_COLOR)?;
        let right = read_image(r, imgcodecs::IMREAD_COLOR)?;
        let (d, _) = m.compute_timed(&left, &right)?;
        Ok(stereo_depth::post::density(&d))
    };
    let cv_threads = opencv::core::get_num_threads()?;
    let sequential = |threads: i32| -> Result<f64> {
        opencv::core::set_num_threads(threads)?;
        let mut m = Matcher::new(&params)?;
        let t = Instant::now();
        for p in &pairs {
            work(&mut m, p)?;
        }
        Ok(pairs.len() as f64 / t.elapsed().as_secs_f64())
    };
    let parallel = || -> Result<f64> {
        opencv::core::set_num_threads(1)?;
        let t = Instant::now();
        pairs
            .par_iter()
            .map_init(
                || Matcher::new(&params),
                |m, p| match m {
                    Ok(m) => work(m, p),
                    Err(e) => Err(anyhow::anyhow!("{e}")),
                },
            )
            .collect::<Result<Vec<_>>>()?;
        Ok(pairs.len() as f64 / t.elapsed().as_secs_f64())
    };
    // Three interleaved rounds, best of each: the machine is shared, so the best round is
    // the least disturbed one.
    let (mut seq_cv, mut seq_1, mut par) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..3 {
        seq_cv = seq_cv.max(sequential(cv_threads)?);
        seq_1 = seq_1.max(sequential(1)?);
        par = par.max(parallel()?);
    }
    opencv::core::set_num_threads(cv_threads)?;
    println!();
    println!(
        "kitti-clip-a, {} pairs, default preset, decode + match ({} rayon workers; best of 3 interleaved rounds):",
        pairs.len(),
        rayon::current_num_threads()
    );
    println!();
    println!("| run | pairs/s | parallel speed-up |");
    println!("|---|---|---|");
    println!(
        "| sequential loop, OpenCV's own threads ({cv_threads}) | {seq_cv:.2} | {:.2}x |",
        par / seq_cv
    );
    println!(
        "| sequential loop, 1 OpenCV thread | {seq_1:.2} | {:.2}x |",
        par / seq_1
    );
    println!("| rayon batch, 1 OpenCV thread per worker | {par:.2} | - |");
    Ok(())
}
