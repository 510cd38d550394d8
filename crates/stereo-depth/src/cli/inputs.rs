//! Which image pairs to process: files, globs or folders for `--left` / `--right`, paired by
//! the toolkit's rule (`stereo_cv::files::pair_files`: equal names without `left`/`right`, or
//! the number in the name, whichever pairs more; never listing order); and the image topics
//! of a ROS bag for `--bag`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use stereo_cv::files::Unpaired;
use stereo_cv::source::StereoInput;

/// One left/right pair and the name its outputs go under in a batch (the left file stem).
#[derive(Debug, Clone, PartialEq)]
pub struct PairPaths {
    pub name: String,
    pub left: PathBuf,
    pub right: PathBuf,
}

/// Expand a file, a folder (its images) or a glob pattern into image files.
pub fn expand(spec: &str) -> Result<Vec<PathBuf>> {
    Ok(stereo_cv::files::expand(spec, None)?)
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn to_pairs(pairing: stereo_cv::files::Pairing) -> (Vec<PairPaths>, Vec<PathBuf>) {
    let pairs = pairing
        .pairs
        .into_iter()
        .map(|(_, left, right)| PairPaths {
            name: stem(&left),
            left,
            right,
        })
        .collect();
    (pairs, pairing.unpaired.into_iter().map(|u| u.file).collect())
}

/// The pairs of two `--left` / `--right` specs (one file each is a pair whatever the names)
/// and the files left without a partner.
pub fn pairs_of(left: &str, right: &str) -> Result<(Vec<PairPaths>, Vec<PathBuf>)> {
    Ok(to_pairs(stereo_cv::files::pair_specs(left, right)?))
}

/// Pair left and right files by the toolkit's rule. Returns the pairs (in order of the number
/// in the left name, then of the name) and the files left without a partner.
pub fn pair_files(left: &[PathBuf], right: &[PathBuf]) -> Result<(Vec<PairPaths>, Vec<PathBuf>)> {
    let (pairs, unmatched) = to_pairs(stereo_cv::files::pair_files(left, right)?);
    if pairs.is_empty() {
        bail!(
            "no left image has a right partner ({} left, {} right files; pairing is by file name or by the number in it)",
            left.len(),
            right.len()
        );
    }
    Ok((pairs, unmatched))
}

/// `--bag FILE --left-topic T --right-topic T` as a source input.
pub fn bag_input(bag: &Path, left: &Option<String>, right: &Option<String>) -> Result<StereoInput> {
    Ok(StereoInput::bag(bag, left.as_deref(), right.as_deref())?)
}

/// Warn about the messages of a bag that have no partner (skipped): the first few by name,
/// then a count.
/// Print the source's warnings about its input (damage the decoder concealed) and return
/// them, for the run's summary.
pub fn warn_source(source: &stereo_cv::source::StereoSource) -> Vec<String> {
    let warnings = source.warnings();
    for w in &warnings {
        eprintln!("stereo-depth: warning: {w}");
    }
    warnings
}

pub fn warn_unpaired(unpaired: &[Unpaired]) {
    const SHOWN: usize = 5;
    for u in unpaired.iter().take(SHOWN) {
        eprintln!(
            "stereo-depth: warning: {}: {}, skipped",
            u.file.display(),
            u.reason
        );
    }
    if unpaired.len() > SHOWN {
        eprintln!(
            "stereo-depth: warning: {} more messages without a partner, skipped",
            unpaired.len() - SHOWN
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_by_number_not_by_order() {
        let l: Vec<PathBuf> = ["a/left2.jpg", "a/left10.jpg", "a/left1.jpg"]
            .iter()
            .map(PathBuf::from)
            .collect();
        let r: Vec<PathBuf> = ["b/right10.jpg", "b/right1.jpg", "b/right3.jpg"]
            .iter()
            .map(PathBuf::from)
            .collect();
        let (pairs, unmatched) = pair_files(&l, &r).unwrap();
        assert_eq!(pairs.len(), 2);
        assert_eq!(pairs[0].left, PathBuf::from("a/left1.jpg"));
        assert_eq!(pairs[0].right, PathBuf::from("b/right1.jpg"));
        assert_eq!(pairs[1].right, PathBuf::from("b/right10.jpg"));
        assert_eq!(unmatched.len(), 2);
    }

    #[test]
    fn pairs_by_equal_name() {
        let l: Vec<PathBuf> = ["l/000001.png", "l/000000.png"]
            .iter()
            .map(PathBuf::from)
            .collect();
        let r: Vec<PathBuf> = ["r/000000.png", "r/000001.png"]
            .iter()
            .map(PathBuf::from)
            .collect();
        let (pairs, unmatched) = pair_files(&l, &r).unwrap();
        assert_eq!(pairs[0].name, "000000");
        assert_eq!(pairs[1].right, PathBuf::from("r/000001.png"));
        assert!(unmatched.is_empty());
    }
}
