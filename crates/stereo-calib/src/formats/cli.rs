//! `stereo-calib convert`.

use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `stereo-calib convert`.
#[derive(clap::Args, Debug)]
pub struct ConvertArgs {
    /// Input file (twice for two-file formats).
    #[arg(long = "from", required = true)]
    pub from: Vec<PathBuf>,
    /// Output file.
    #[arg(long = "to", required = true)]
    pub to: PathBuf,
}

pub fn run(args: ConvertArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!(
        "convert is not implemented yet ({:?} -> {:?})",
        args.from,
        args.to
    )
}
