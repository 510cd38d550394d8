//! `stereo-depth eval`: compare a disparity map with ground truth, print JSON.

use anyhow::{bail, Result};

use super::EvalArgs;
use crate::eval::{evaluate, read_disparity, ErrorRule};

pub fn run(args: &EvalArgs) -> Result<()> {
    if !(args.max_error >= 0.0 && args.max_error.is_finite()) {
        bail!("--max-error {} must be >= 0", args.max_error);
    }
    if let Some(r) = args.relative {
        if !(r >= 0.0 && r.is_finite()) {
            bail!("--relative {r} must be >= 0");
        }
    }
    let est = read_disparity(&args.disparity, args.disparity_scale)?;
    let gt = read_disparity(&args.gt, args.gt_scale)?;
    let rule = ErrorRule {
        max_error_px: args.max_error,
        relative: args.relative,
    };
    let report = evaluate(&est, &gt, rule)?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
