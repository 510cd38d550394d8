//! `stereo-depth tune`: find the matcher parameters for a scene, by hand in a window or
//! automatically.
//!
//! - [`space`]: the tunable dimensions of SGBM, BM and the post-processing, each a list of
//!   legal values (trackbar positions and search steps are indices into it).
//! - [`score`]: the error rate against ground truth, and the self-supervised score for
//!   footage without ground truth (left-right consistency, density, census error of the
//!   right image warped to the left, edge-aware smoothness).
//! - [`search`]: seeded coordinate descent over a space.
//! - [`segments`]: splitting a video into lighting conditions by frame brightness.
//! - [`window`]: the interactive OpenCV highgui window.
//!
//! A tuned set is written by [`write_tuned`] as an ordinary parameter file (what
//! `stereo-depth --params` reads) whose header comments and `description` state the score
//! it reached and how it was found.

pub mod score;
pub mod search;
pub mod segments;
pub mod space;
pub mod window;

use std::path::Path;

use crate::error::DepthError;
use crate::params::DepthParams;

/// Write `params` to `path` (atomically) with `header` lines as TOML comments. The file is
/// read back and compared, so a written set always loads to exactly `params`.
pub fn write_tuned(path: &Path, params: &DepthParams, header: &[String]) -> Result<(), DepthError> {
    let mut text = String::new();
    for line in header {
        for l in line.lines() {
            text.push_str("# ");
            text.push_str(l);
            text.push('\n');
        }
    }
    text.push_str(&params.to_toml_string());
    let back = DepthParams::from_toml(&text, &path.display().to_string(), &[])?;
    if &back != params {
        return Err(DepthError::file(
            path,
            "the tuned parameter set does not read back unchanged (a bug)",
        ));
    }
    stereo_cv::io::write_atomic(path, text.as_bytes())?;
    Ok(())
}
