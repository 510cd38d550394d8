//! Which image pairs to process: files, globs or folders for `--left` / `--right`, paired
//! by file name (or, failing that, by the last number in the name), never by listing order.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

/// One left/right pair and the name its outputs go under in a batch.
#[derive(Debug, Clone, PartialEq)]
pub struct PairPaths {
    pub name: String,
    pub left: PathBuf,
    pub right: PathBuf,
}

/// Expand a file, a folder (its images) or a glob pattern into image files.
pub fn expand(spec: &str) -> Result<Vec<PathBuf>> {
    let path = Path::new(spec);
    if path.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    let mut files = Vec::new();
    if path.is_dir() {
        for entry in std::fs::read_dir(path).with_context(|| format!("listing {}", path.display()))? {
            let p = entry
                .with_context(|| format!("listing {}", path.display()))?
                .path();
            if p.is_file() && stereo_cv::files::is_image_file(&p) {
                files.push(p);
            }
        }
    } else {
        let pattern =
            glob::glob(spec).with_context(|| format!("'{spec}' is not a file, folder or valid glob"))?;
        for p in pattern.flatten() {
            if p.is_file() {
                files.push(p);
            }
        }
    }
    if files.is_empty() {
        bail!("{spec}: no image found (give a file, a folder of images or a glob)");
    }
    files.sort();
    Ok(files)
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Pair left and right files: by equal file name when any names agree, else by the last
/// number in the name (`left07.jpg` with `right7.jpg`; `stereo_cv::files::pair_by_number`). Returns the pairs (sorted by
/// name) and the files left without a partner.
pub fn pair_files(left: &[PathBuf], right: &[PathBuf]) -> Result<(Vec<PairPaths>, Vec<PathBuf>)> {
    if left.len() == 1 && right.len() == 1 {
        return Ok((
            vec![PairPaths {
                name: stem(&left[0]),
                left: left[0].clone(),
                right: right[0].clone(),
            }],
            vec![],
        ));
    }
    let by_name = |files: &[PathBuf]| -> BTreeMap<String, PathBuf> {
        files
            .iter()
            .filter_map(|p| {
                p.file_name()
                    .map(|n| (n.to_string_lossy().into_owned(), p.clone()))
            })
            .collect()
    };
    let (ln, rn) = (by_name(left), by_name(right));
    let same_names = ln.keys().any(|k| rn.contains_key(k));
    let mut pairs = Vec::new();
    let mut unmatched = Vec::new();
    if same_names {
        for (k, l) in &ln {
            match rn.get(k) {
                Some(r) => pairs.push(PairPaths {
                    name: stem(l),
                    left: l.clone(),
                    right: r.clone(),
                }),
                None => unmatched.push(l.clone()),
            }
        }
        unmatched.extend(
            rn.iter()
                .filter(|(k, _)| !ln.contains_key(*k))
                .map(|(_, p)| p.clone()),
        );
    } else {
        let pairing = stereo_cv::files::pair_by_number(left, right)?;
        for (_, l, r) in pairing.pairs {
            pairs.push(PairPaths {
                name: stem(&l),
                left: l,
                right: r,
            });
        }
        unmatched.extend(pairing.unpaired.into_iter().map(|u| u.file));
    }
    if pairs.is_empty() {
        bail!(
            "no left image has a right partner ({} left, {} right files; pairing is by file name or by the number in it)",
            left.len(),
            right.len()
        );
    }
    Ok((pairs, unmatched))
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
