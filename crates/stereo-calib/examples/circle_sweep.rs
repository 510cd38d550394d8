//! Circle grids rendered with exact truth (`stereo-synth`), calibrated with and without the
//! centroid correction (`stereo_calib::calibrate::centroids`): for each grid and seed the
//! worst focal-length error (fx, fy of both cameras), the baseline error and the rig
//! rotation error, before and after, and the size of the correction; then the median and
//! the worst over the seeds.
//!
//!   cargo run --release -p stereo-calib --example circle_sweep [SEEDS [VIEWS [SUPERSAMPLE [KIND]]]]
//!
//! SEEDS (default 8): seeds 1..=SEEDS of each grid; VIEWS (default 15) views per set;
//! SUPERSAMPLE (default 4) samples per pixel side; KIND: `circles` or `acircles` only.
//! The grids are the test's: asymmetric 4x11 at s = 15 mm, symmetric 7x5 at 20 mm, 640x480.
//! With `BENCH_JSON=FILE` every set is also written there as JSON (scripts/bench.sh passes
//! docs/bench/circles.json, from which `scripts/bench_report.py` makes the table of
//! docs/stereo-calib.md).

use anyhow::{Context, Result};
use camera_model::StereoRig;
use stereo_calib::calibrate::{calibrate, Board, Settings, Source, Target};
use stereo_synth::chessboard::{render_chessboard, write_chessboard, ChessboardScene, Pattern};

/// (worst focal, baseline) relative errors, rotation error in degrees.
fn errors(est: &StereoRig, truth: &StereoRig) -> (f64, f64, f64) {
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    let (el, er, tl, tr) = (
        &est.left.intrinsics,
        &est.right.intrinsics,
        &truth.left.intrinsics,
        &truth.right.intrinsics,
    );
    let focal = [
        rel(el.fx, tl.fx),
        rel(el.fy, tl.fy),
        rel(er.fx, tr.fx),
        rel(er.fy, tr.fy),
    ]
    .into_iter()
    .fold(0.0, f64::max);
    let d = est.r_right_left * truth.r_right_left.transpose();
    let rotation_deg = ((d.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees();
    (focal, rel(est.baseline_mm(), truth.baseline_mm()), rotation_deg)
}

fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn arg<T: std::str::FromStr>(i: usize, default: T) -> Result<T> {
    match std::env::args().nth(i) {
        Some(a) => a
            .parse()
            .ok()
            .with_context(|| format!("argument {i}: cannot parse '{a}'")),
        None => Ok(default),
    }
}

fn main() -> Result<()> {
    let seeds: u64 = arg(1, 8)?;
    let views: usize = arg(2, 15)?;
    let supersample: usize = arg(3, 4)?;
    let only: Option<String> = std::env::args().nth(4);
    println!(
        "seeds 1..={seeds}, {views} views, {supersample} samples per pixel side, 640x480; errors against the truth"
    );
    println!(
        "| grid | seed | pairs | focal before % | focal after % | baseline before % | baseline after % | rotation before / after deg | correction median / max px | rounds |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let grids = [
        ("acircles", Pattern::Acircles, Target::Acircles, 4, 11, 15.0),
        ("circles", Pattern::Circles, Target::Circles, 7, 5, 20.0),
    ];
    let mut summary = Vec::new();
    let mut json_sets = Vec::new();
    for (name, pattern, target, cols, rows, s) in grids {
        if only.as_deref().is_some_and(|k| k != name) {
            continue;
        }
        let mut rows_out: Vec<[f64; 4]> = Vec::new();
        for seed in 1..=seeds {
            let scene = ChessboardScene {
                pattern,
                cols,
                rows,
                square_mm: s,
                views,
                supersample,
                ..ChessboardScene::default()
            };
            let set = render_chessboard(&scene, seed)?;
            let dir = tempfile::tempdir()?;
            write_chessboard(dir.path(), &set)?;
            let mut settings = Settings::new(
                Source::Pairs {
                    left: dir.path().join("left_*.png").display().to_string(),
                    right: dir.path().join("right_*.png").display().to_string(),
                },
                Board {
                    target,
                    ..Board::chessboard(cols, rows, s)
                },
            );
            settings.solve.correct_centroids = false;
            let before = calibrate(&settings)?;
            settings.solve.correct_centroids = true;
            let after = calibrate(&settings)?;
            let (fb, bb, rb) = errors(&before.calibration.rig, &set.rig);
            let (fa, ba, ra) = errors(&after.calibration.rig, &set.rig);
            let c = after
                .report
                .centroid_correction
                .clone()
                .context("no centroid correction in the report")?;
            println!(
                "| {name} | {seed} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.4} / {:.4} | {:.3} / {:.3} | {} |",
                after.report.pairs_used,
                100.0 * fb,
                100.0 * fa,
                100.0 * bb,
                100.0 * ba,
                rb,
                ra,
                c.median_px,
                c.max_px,
                c.rounds
            );
            json_sets.push(serde_json::json!({
                "grid": name, "cols": cols, "rows": rows, "spacing_mm": s, "seed": seed,
                "pairs_used": after.report.pairs_used,
                "off": { "focal_rel": fb, "baseline_rel": bb, "rotation_deg": rb },
                "on": { "focal_rel": fa, "baseline_rel": ba, "rotation_deg": ra },
                "correction_median_px": c.median_px, "correction_max_px": c.max_px,
                "rounds": c.rounds,
            }));
            rows_out.push([fb, fa, bb, ba]);
        }
        summary.push((name, rows_out));
    }
    println!();
    println!(
        "| grid | seeds | focal before: median / worst % | focal after | baseline before | baseline after |"
    );
    println!("|---|---|---|---|---|---|");
    for (name, r) in summary {
        let col = |i: usize| r.iter().map(|x| x[i]).collect::<Vec<_>>();
        let fmt = |i: usize| {
            let v = col(i);
            format!(
                "{:.3} / {:.3}",
                100.0 * median(&v),
                100.0 * v.iter().cloned().fold(0.0, f64::max)
            )
        };
        println!(
            "| {name} | {} | {} | {} | {} | {} |",
            r.len(),
            fmt(0),
            fmt(1),
            fmt(2),
            fmt(3)
        );
    }
    if let Some(path) = std::env::var_os("BENCH_JSON") {
        let json = serde_json::json!({
            "seeds": seeds, "views": views, "supersample": supersample, "width": 640,
            "height": 480, "sets": json_sets,
        });
        let bytes = serde_json::to_vec_pretty(&json)?;
        stereo_cv::io::write_atomic(std::path::Path::new(&path), &bytes)?;
    }
    Ok(())
}
