//! The disparity-offset estimate (`[stereo] estimate_disparity_offset`) on rendered
//! sequences whose true offset is 0: with the exact calibration and with the calibration's
//! right principal point moved by `+-1 px` (so the calibration claims an offset the images
//! do not have). For each kind of scene and seed it prints the estimate (which should be 0:
//! the images' true offset), its standard error, whether it was used, and the ATE with the
//! estimate off and on; then the median and worst over seeds.
//!
//!   cargo run --release -p stereo-slam --example offset_sweep [SEEDS [FRAMES [KIND]]]
//!
//! SEEDS (default 5) seeds per kind, FRAMES (default 30) frames per sequence, KIND: only the
//! kinds whose name contains this. With `BENCH_JSON=FILE` every run is also written there as
//! JSON (`bench/analysis.py`, from which `scripts/bench_report.py` makes the table of
//! docs/stereo-slam.md).

use std::path::Path;

use anyhow::{Context, Result};
use stereo_slam::SlamParams;
use stereo_synth::sequence::{write_sequence, SequenceRenderer, SequenceScene};

mod common;
use common::{run_scored, write_calibration};

/// Offsets added to the calibration's right principal point, px.
const INJECTED_PX: [f64; 3] = [0.0, 1.0, -1.0];

fn kinds(frames: usize) -> Vec<(&'static str, SequenceScene)> {
    let small = SequenceScene {
        width: 480,
        height: 360,
        focal_px: 375.0,
        frames,
        supersample: 1,
        ..SequenceScene::default()
    };
    vec![
        ("480x360 (the test's)", small.clone()),
        (
            "640x480 f500",
            SequenceScene {
                width: 640,
                height: 480,
                focal_px: 500.0,
                ..small.clone()
            },
        ),
        (
            "480x360 fast (1.6 m/s)",
            SequenceScene {
                speed_mm_s: 1600.0,
                ..small.clone()
            },
        ),
        ("480x360 no boxes", SequenceScene { boxes: 0, ..small }),
    ]
}

struct Row {
    estimate_px: Option<f64>,
    sigma_px: Option<f64>,
    used: bool,
    ate_off_pct: f64,
    ate_on_pct: f64,
}

fn ate_pct(
    dir: &Path,
    calib: &Path,
    estimate: bool,
) -> Result<(f64, Option<stereo_slam::offset::OffsetEstimate>)> {
    let mut params = SlamParams::default();
    params.stereo.estimate_disparity_offset = estimate;
    let (ate, result) = run_scored(dir, calib, params)?;
    Ok((ate, result.offset_estimate))
}

fn median_and_worst(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[v.len() - 1])
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let seeds: u64 = args
        .get(1)
        .map(|s| s.parse())
        .transpose()
        .context("SEEDS")?
        .unwrap_or(5);
    let frames: usize = args
        .get(2)
        .map(|s| s.parse())
        .transpose()
        .context("FRAMES")?
        .unwrap_or(30);
    let only = args.get(3).cloned().unwrap_or_default();
    let kinds = |frames| -> Vec<(&'static str, SequenceScene)> {
        kinds(frames)
            .into_iter()
            .filter(|(n, _)| n.contains(only.as_str()))
            .collect()
    };
    println!("| scene | seed | injected px | estimate px | sigma px | used | ATE off % | ATE on % |");
    println!("|---|---|---|---|---|---|---|---|");
    let mut rows: Vec<(&str, f64, Row)> = Vec::new();
    let mut json_runs = Vec::new();
    for (name, scene) in kinds(frames) {
        for seed in 1..=seeds {
            let tmp = tempfile::tempdir()?;
            let dir = tmp.path();
            write_sequence(dir, &scene, seed)?;
            let renderer = SequenceRenderer::new(&scene, seed)?;
            for px in INJECTED_PX {
                let calib = write_calibration(dir, &renderer, px)?;
                let (ate_off_pct, _) = ate_pct(dir, &calib, false)?;
                let (ate_on_pct, e) = ate_pct(dir, &calib, true)?;
                let e = e.context("no estimate")?;
                let row = Row {
                    estimate_px: e.estimate_px,
                    sigma_px: e.sigma_px,
                    used: e.used,
                    ate_off_pct,
                    ate_on_pct,
                };
                let f = |v: Option<f64>| v.map_or("-".into(), |x| format!("{x:+.3}"));
                println!(
                    "| {name} | {seed} | {px:+.1} | {} | {} | {} | {:.3} | {:.3} |",
                    f(row.estimate_px),
                    f(row.sigma_px),
                    if row.used { "yes" } else { "no" },
                    row.ate_off_pct,
                    row.ate_on_pct
                );
                json_runs.push(serde_json::json!({
                    "scene": name, "seed": seed, "injected_px": px, "estimate_px": row.estimate_px,
                    "sigma_px": row.sigma_px, "used": row.used, "ate_off_pct": row.ate_off_pct,
                    "ate_on_pct": row.ate_on_pct,
                }));
                rows.push((name, px, row));
            }
        }
    }
    println!();
    println!("| scene | injected px | used | median / worst abs(estimate) px | median / worst ATE on % | worst (on - off) % |");
    println!("|---|---|---|---|---|---|");
    for (name, _) in kinds(frames) {
        for px in INJECTED_PX {
            let sel: Vec<&Row> = rows
                .iter()
                .filter(|(n, p, _)| *n == name && *p == px)
                .map(|(_, _, r)| r)
                .collect();
            let used = sel.iter().filter(|r| r.used).count();
            let est: Vec<f64> = sel.iter().filter_map(|r| r.estimate_px.map(f64::abs)).collect();
            let (em, ew) = if est.is_empty() {
                (f64::NAN, f64::NAN)
            } else {
                median_and_worst(est)
            };
            let (am, aw) = median_and_worst(sel.iter().map(|r| r.ate_on_pct).collect());
            let worse = sel
                .iter()
                .map(|r| r.ate_on_pct - r.ate_off_pct)
                .fold(f64::NEG_INFINITY, f64::max);
            println!(
                "| {name} | {px:+.1} | {used}/{} | {em:.3} / {ew:.3} | {am:.3} / {aw:.3} | {worse:+.3} |",
                sel.len()
            );
        }
    }
    if let Some(path) = std::env::var_os("BENCH_JSON") {
        let json = serde_json::json!({ "seeds": seeds, "frames": frames, "runs": json_runs });
        stereo_cv::io::write_atomic(Path::new(&path), &serde_json::to_vec_pretty(&json)?)?;
    }
    Ok(())
}
