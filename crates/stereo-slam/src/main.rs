use std::process::ExitCode;

use clap::Parser;
use stereo_slam::cli::{run_args, Args};

fn main() -> ExitCode {
    // A child that checks a video for concealed damage runs here and exits.
    stereo_cv::source::decode_check_entry();
    // `stereo-slam completions SHELL` and `stereo-slam man`: for installers.
    if let Some(code) = stereo_cli::intercept(<Args as clap::CommandFactory>::command) {
        return code;
    }
    let args = Args::parse();
    args.verbosity.install();
    match run_args(&args) {
        Ok(s) => {
            if stereo_cli::verbose() {
                let t = &s.time_ms;
                let st = &t.stages;
                eprintln!(
                    "stereo-slam: {}",
                    stereo_cli::stage_times(&[
                        ("read", t.read_ms / 1e3),
                        ("rectify", t.rectify_ms / 1e3),
                        ("features", st.features_ms / 1e3),
                        ("stereo", st.stereo_ms / 1e3),
                        ("tracking", st.tracking_ms / 1e3),
                        ("mapping", st.mapping_ms / 1e3),
                        ("offset", st.offset_ms / 1e3),
                        ("total", t.total_ms / 1e3),
                    ])
                );
            }
            if let Some(w) = s.speaking_check().and_then(|(r, applied)| r.warning(applied)) {
                let picture = s
                    .disparity_check_png
                    .as_ref()
                    .map_or(String::new(), |p| format!(" and {}", p.display()));
                eprintln!("stereo-slam: warning: {w}{picture}");
            }
            if stereo_cli::quiet() {
                return ExitCode::SUCCESS;
            }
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
