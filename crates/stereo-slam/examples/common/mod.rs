//! What the rendered-sequence sweeps (`check_sweep`, `offset_sweep`) share: a wrong
//! calibration written beside the sequence, and one run of the tool scored against its truth.

use std::path::{Path, PathBuf};

use anyhow::Result;
use stereo_cv::source::StereoInput;
use stereo_slam::metrics::evaluate;
use stereo_slam::output::{read_trajectory, to_metres};
use stereo_slam::pipeline::{run, RunOptions, RunResult};
use stereo_slam::SlamParams;
use stereo_synth::rig::rectified_calibration_right_cx_moved;
use stereo_synth::sequence::SequenceRenderer;

/// Write the sequence's calibration with the right principal point moved by `px`.
pub fn write_calibration(dir: &Path, renderer: &SequenceRenderer, px: f64) -> Result<PathBuf> {
    let cal = rectified_calibration_right_cx_moved(&renderer.rig, px);
    let path = dir.join(format!("calib_{px:+.1}.toml"));
    std::fs::write(&path, cal.to_toml_string())?;
    Ok(path)
}

/// Run the tool on the sequence in `dir` (`image_l`, `image_r`, `poses.txt`) with `calib` and
/// `params`: the ATE in % of the path, and the run.
pub fn run_scored(dir: &Path, calib: &Path, params: SlamParams) -> Result<(f64, RunResult)> {
    let opts = RunOptions {
        input: StereoInput::Images {
            left: dir.join("image_l/*.png").display().to_string(),
            right: dir.join("image_r/*.png").display().to_string(),
        },
        calib: vec![calib.to_path_buf()],
        fps: Some(10.0),
        params,
        max_frames: None,
        progress: false,
    };
    let result = run(&opts)?;
    let est: Vec<_> = result.poses_mm().iter().map(to_metres).collect();
    let gt: Vec<_> = read_trajectory(&dir.join("poses.txt"))?
        .iter()
        .map(|p| p.t_world_cam_m)
        .collect();
    Ok((evaluate(&est, &gt).ate_pct_of_path, result))
}
