use std::process::ExitCode;

use clap::Parser;
use stereo_slam::cli::{run_args, Args};

fn main() -> ExitCode {
    let args = Args::parse();
    match run_args(&args) {
        Ok(s) => {
            let lost = if s.frames_lost.is_empty() {
                String::new()
            } else {
                format!(
                    ", {} lost ({} recovered)",
                    s.frames_lost.len(),
                    s.frames_recovered
                )
            };
            println!(
                "{} frames, {} keyframes, {} map points{lost}, {:.1} frames/s -> {}",
                s.frames,
                s.keyframes,
                s.map_points,
                s.frames_per_s,
                args.output.display()
            );
            if let Some(g) = &s.ground_truth {
                println!(
                    "ATE RMSE {:.3} m ({:.2} % of {:.1} m), RPE {:.3} m / {:.3} deg per frame, drift {:.2} % and {:.2} deg per 100 m",
                    g.ate_rmse_m,
                    g.ate_pct_of_path,
                    g.path_length_m,
                    g.rpe_trans_rmse_m,
                    g.rpe_rot_rmse_deg,
                    g.drift_trans_pct,
                    g.drift_rot_deg_per_100m
                );
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("stereo-slam: error: {:#}", anyhow::Error::from(e));
            ExitCode::FAILURE
        }
    }
}
