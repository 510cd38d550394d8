//! The calibration check (`[stereo] below_zero_correction`, `crate::check`) on rendered
//! sequences whose true offset is 0: the closed room (no far points), and open scenes whose
//! walls stand 400 m away (far points nearly at infinity, as outdoors). Each is run with its
//! exact calibration and with the calibration's right principal point moved by -0.5, -1 and
//! +1 px (so the calibration claims an offset the images do not have: -1 puts far points
//! 1 px below zero, +1 above it, where the check cannot see it). For each run it prints
//! whether the check corrected the offset, by how much, the offset used (0 is right), the
//! measured disparity noise and the depth limit it sets, and the ATE with the shipped
//! settings, without the check's correction, and with the fixed 30-baseline depth limit
//! (`max_depth_rel_noise = 0`, `checked_depth_baselines = 0`).
//!
//!   cargo run --release -p stereo-slam --example check_sweep [SEEDS [FRAMES [KIND]]]
//!
//! SEEDS (default 5) seeds per kind, FRAMES (default 20) frames per sequence, KIND: only the
//! kinds whose name contains this. With `BENCH_JSON=FILE` every run is also written there
//! as JSON (`bench/check.py`, from which `scripts/bench_report.py` makes the table of
//! docs/stereo-slam.md).

use std::path::Path;

use anyhow::{Context, Result};
use stereo_slam::pipeline::RunResult;
use stereo_slam::SlamParams;
use stereo_synth::sequence::{write_sequence, SequenceRenderer, SequenceScene};

mod common;
use common::{run_scored, write_calibration};

/// Offsets added to the calibration's right principal point, px.
const INJECTED_PX: [f64; 4] = [0.0, -0.5, -1.0, 1.0];

fn kinds(frames: usize) -> Vec<(&'static str, SequenceScene)> {
    let small = SequenceScene {
        width: 480,
        height: 360,
        focal_px: 375.0,
        frames,
        supersample: 1,
        ..SequenceScene::default()
    };
    let open = SequenceScene {
        far_walls_mm: 400_000.0,
        ..small.clone()
    };
    vec![
        ("480x360 room (the test's)", small.clone()),
        ("480x360 open, walls at 400 m", open.clone()),
        (
            "640x480 f500 open, walls at 400 m",
            SequenceScene {
                width: 640,
                height: 480,
                focal_px: 500.0,
                ..open.clone()
            },
        ),
        (
            "480x360 open, walls at 100 m",
            SequenceScene {
                far_walls_mm: 100_000.0,
                ..open
            },
        ),
    ]
}

fn run_one(dir: &Path, calib: &Path, correction: bool, noise_limit: bool) -> Result<(f64, RunResult)> {
    let mut params = SlamParams::default();
    params.stereo.below_zero_correction = correction;
    if !noise_limit {
        params.stereo.max_depth_rel_noise = 0.0;
        params.stereo.checked_depth_baselines = 0.0;
    }
    run_scored(dir, calib, params)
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
        .unwrap_or(20);
    let only = args.get(3).cloned().unwrap_or_default();
    println!("| scene | seed | injected px | corrected | correction px | offset used px | noise px | depth limit | ATE with % | ATE without % | ATE at 30 baselines % |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let mut json_runs = Vec::new();
    for (name, scene) in kinds(frames)
        .into_iter()
        .filter(|(n, _)| n.contains(only.as_str()))
    {
        for seed in 1..=seeds {
            let tmp = tempfile::tempdir()?;
            let dir = tmp.path();
            write_sequence(dir, &scene, seed)?;
            let renderer = SequenceRenderer::new(&scene, seed)?;
            for px in INJECTED_PX {
                let calib = write_calibration(dir, &renderer, px)?;
                let (ate_on, result) = run_one(dir, &calib, true, true)?;
                let (ate_off, _) = run_one(dir, &calib, false, true)?;
                let (ate_fixed, _) = run_one(dir, &calib, true, false)?;
                let c = result.offset_correction.as_ref().context("no check")?;
                let noise = c.report.noise.map(|n| n.sigma_px);
                println!(
                    "| {name} | {seed} | {px:+.1} | {} | {:.2} | {:+.2} | {} | {:.1} | {ate_on:.3} | {ate_off:.3} | {ate_fixed:.3} |",
                    if c.applied { "yes" } else { "no" },
                    c.report.correction_px,
                    result.camera.doffs_px,
                    noise.map_or("-".into(), |s| format!("{s:.3}")),
                    result.depth_limit.max_baselines,
                );
                json_runs.push(serde_json::json!({
                    "scene": name, "seed": seed, "injected_px": px, "applied": c.applied,
                    "correction_px": c.report.correction_px, "doffs_used_px": result.camera.doffs_px,
                    "noise_px": noise, "gap_px": c.report.gap_px,
                    "ratio_at_calibration": c.report.at_calibration.ratio, "ratio_least": c.report.least.ratio,
                    "ate_with_pct": ate_on, "ate_without_pct": ate_off, "ate_fixed_limit_pct": ate_fixed,
                    "depth_limit_baselines": result.depth_limit.max_baselines,
                }));
            }
        }
    }
    if let Some(path) = std::env::var_os("BENCH_JSON") {
        let json = serde_json::json!({ "seeds": seeds, "frames": frames, "runs": json_runs });
        stereo_cv::io::write_atomic(Path::new(&path), &serde_json::to_vec_pretty(&json)?)?;
    }
    Ok(())
}
