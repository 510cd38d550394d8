//! `stereo-calib calibrate`.

use std::process::ExitCode;

/// Arguments of `stereo-calib calibrate`.
#[derive(clap::Args, Debug)]
pub struct CalibrateArgs {}

pub fn run(_args: CalibrateArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("calibrate is not implemented yet")
}
