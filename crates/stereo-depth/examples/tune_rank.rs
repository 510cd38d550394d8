//! How well `stereo-depth tune`'s self-supervised score ranks parameter sets like the true
//! error: N random SGBM parameter sets (seeded) on Middlebury cones (bad 1.0) and KITTI 2012
//! #70 (D1), each scored both ways, and Spearman's rank correlation.
//!
//! ```sh
//! cargo run --release -p stereo-depth --example tune_rank -- [SETS] [SEED] [--json]
//! ```
//! Prints a Markdown table, or with `--json` one JSON object (the tool, OpenCV version and
//! threads, and a row per pair) for `crates/stereo-depth/bench/tune_bench.sh`.
//! Reads the shared data from `$STEREO_DATA` (default `../shared/data`).

use std::time::Instant;

use anyhow::{Context, Result};
use opencv::imgcodecs;
use stereo_cv::io::read_image;
use stereo_depth::eval::{read_disparity, ErrorRule};
use stereo_depth::tune::score::{rank_study, ScoreFrame, SelfSupervised};
use stereo_depth::tune::space::Space;
use stereo_depth::DepthParams;

fn main() -> Result<()> {
    let mut args: Vec<String> = std::env::args().collect();
    let json = args.iter().any(|a| a == "--json");
    args.retain(|a| a != "--json");
    let sets: usize = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(30);
    let seed: u64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(7);
    let data = stereo_cv::testdata::shared_data_dir().join("stereo");
    let cases = [
        (
            "middlebury2003-cones",
            "im2.png",
            "im6.png",
            "disp2.png",
            ErrorRule::BAD1,
            "bad 1.0",
        ),
        (
            "kitti2012-000070",
            "colored_0/000070_10.png",
            "colored_1/000070_10.png",
            "disp_occ/000070_10.png",
            ErrorRule::KITTI_D1,
            "D1",
        ),
    ];
    let base = DepthParams::preset("plain-sgbm")?;
    if !json {
        println!("| pair | metric | sets | Spearman | true error min..max | time |");
        println!("|---|---|---|---|---|---|");
    }
    let mut rows = Vec::new();
    for (dir, l, r, gt, rule, metric) in cases {
        let d = data.join(dir);
        let t0 = Instant::now();
        let left = read_image(&d.join(l), imgcodecs::IMREAD_COLOR).context(dir)?;
        let right = read_image(&d.join(r), imgcodecs::IMREAD_COLOR)?;
        let gt = read_disparity(&d.join(gt), None)?;
        let frame = ScoreFrame::new(left, right, Some((gt, rule)))?;
        let space = Space::new(base.matcher.algorithm, frame.width() as u32, &base);
        let s = rank_study(&[frame], &space, &base, SelfSupervised::default(), sets, seed)?;
        let lo = s.gt_error_pct.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = s.gt_error_pct.iter().copied().fold(0.0, f64::max);
        let time_s = t0.elapsed().as_secs_f64();
        if json {
            rows.push(serde_json::json!({
                "pair": dir,
                "metric": metric,
                "sets": s.gt_error_pct.len(),
                "spearman": s.spearman,
                "true_error_min_pct": lo,
                "true_error_max_pct": hi,
                "time_s": time_s,
            }));
            continue;
        }
        println!(
            "| {dir} | {metric} | {} | {:.3} | {lo:.1} .. {hi:.1} % | {time_s:.0} s |",
            s.gt_error_pct.len(),
            s.spearman,
        );
        if std::env::var_os("TUNE_RANK_VERBOSE").is_some() {
            for (a, b) in s.gt_error_pct.iter().zip(&s.self_supervised) {
                println!("  {a:8.2} {b:8.2}");
            }
        }
    }
    if json {
        let out = serde_json::json!({
            "tool": "stereo-depth tune_rank",
            "opencv": opencv::core::CV_VERSION,
            "threads": opencv::core::get_num_threads()?,
            "start": "plain-sgbm",
            "seed": seed,
            "rows": rows,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    }
    Ok(())
}
