//! Benchmark of every preset on the shared Middlebury cones and KITTI pairs (error over all
//! pixels with ground truth, error over the estimated pixels, density, median time per pair),
//! then the kitti-clip-a batch throughput, parallel (rayon, one OpenCV thread per worker)
//! against a sequential loop of the same per-pair work. Prints JSON; `bench/depth_bench.sh`
//! runs it beside the Python peers and `scripts/bench_report.py` makes the tables.
//!
//! `cargo run --release -p stereo-depth --example depth_bench -- [--runs N] [--threads N]
//! [--only PRESET] [--set KEY=VALUE ...] [--no-batch]` (`--only`/`--set` for tuning a preset).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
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
    if let Some(t) = opt("--threads") {
        opencv::core::set_num_threads(t.parse()?)?;
    }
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
    let mut rows = Vec::new();
    for pair in &pairs {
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
                // Colour in, grey conversion inside the timed call (as the Python peers).
                let t = Instant::now();
                let (d, _) = m.compute_timed(&pair.left, &pair.right)?;
                times.push(t.elapsed().as_secs_f64() * 1e3);
                report = Some(evaluate(&d, &pair.gt, pair.rule)?);
            }
            if let Some(r) = report {
                rows.push(serde_json::json!({
                    "pair": pair.name,
                    "metric": pair.metric,
                    "preset": preset,
                    "error_all_pct": r.error_all_pct,
                    "error_estimated_pct": r.error_covered_pct,
                    "density_pct": r.density_pct,
                    "ms": median(times),
                }));
            }
        }
    }
    let batch = if args.iter().any(|a| a == "--no-batch") {
        serde_json::Value::Null
    } else {
        batch_throughput(&data.join("sequences/kitti-clip-a"))?
    };
    let out = serde_json::json!({
        "tool": "stereo-depth",
        "opencv": opencv::core::CV_VERSION,
        "threads": opencv::core::get_num_threads()?,
        "runs": runs,
        "rows": rows,
        "batch": batch,
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}
/// kitti-clip-a: 51 pairs, the default preset, decode + match per pair (no file output).
fn batch_throughput(dir: &Path) -> Result<serde_json::Value> {
    let pairing = stereo_cv::files::pair_specs(
        &dir.join("image_l").display().to_string(),
        &dir.join("image_r").display().to_string(),
    )?;
    let pairs: Vec<(PathBuf, PathBuf)> = pairing.pairs.into_iter().map(|(_, l, r)| (l, r)).collect();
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
    Ok(serde_json::json!({
        "pairs": pairs.len(),
        "workers": rayon::current_num_threads(),
        "sequential_cv_threads": cv_threads,
        "sequential_pairs_per_s": seq_cv,
        "sequential_1_thread_pairs_per_s": seq_1,
        "parallel_pairs_per_s": par,
    }))
}
