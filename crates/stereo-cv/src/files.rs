//! Image files named by number: which files are images, the number in a file name, and
//! pairing left and right files by that number (never by listing order). Shared by every
//! tool that reads image sets.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::CvError;

/// File extensions taken as images when a folder is given (compared case-insensitively).
pub const IMAGE_EXTENSIONS: &[&str] = &["png", "jpg", "jpeg", "bmp", "tif", "tiff", "pgm", "ppm"];

/// True when the path's extension is one of [`IMAGE_EXTENSIONS`].
pub fn is_image_file(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

/// The last run of ASCII digits in the file stem (`left_07.png` -> `"07"`).
pub fn number_in_name(path: &Path) -> Option<String> {
    let stem = path.file_stem()?.to_str()?;
    let bytes = stem.as_bytes();
    let end = bytes.iter().rposition(u8::is_ascii_digit)? + 1;
    let start = bytes[..end]
        .iter()
        .rposition(|b| !b.is_ascii_digit())
        .map_or(0, |i| i + 1);
    Some(stem[start..end].to_owned())
}

/// [`number_in_name`] as a value (`frame_0012.png` -> 12); `None` when there is none or it
/// does not fit in a `u64`.
pub fn frame_number(path: &Path) -> Option<u64> {
    number_in_name(path)?.parse().ok()
}

/// A file that has no partner on the other side, and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Unpaired {
    pub file: PathBuf,
    pub reason: String,
}

/// Left and right files paired by number, plus the files left over.
#[derive(Debug, Default)]
pub struct Pairing {
    /// `(number as written in the left name, left, right)` in increasing number order.
    pub pairs: Vec<(String, PathBuf, PathBuf)>,
    pub unpaired: Vec<Unpaired>,
}

fn number_key(text: &str) -> u128 {
    // Long digit runs saturate; such names are refused as duplicates rather than mispaired.
    text.parse().unwrap_or(u128::MAX)
}

/// Pair left and right files by the number in their names; numbers compare by value, so
/// `left01.jpg` pairs with `right1.jpg`. Files without a number or without a partner are
/// returned in [`Pairing::unpaired`]; two files of one side with the same number are an
/// error naming both.
pub fn pair_by_number(left: &[PathBuf], right: &[PathBuf]) -> Result<Pairing, CvError> {
    type ByNumber = BTreeMap<u128, (String, PathBuf)>;
    let index = |files: &[PathBuf], side: &str| -> Result<(ByNumber, Vec<Unpaired>), CvError> {
        let mut map = ByNumber::new();
        let mut without = Vec::new();
        for f in files {
            let Some(num) = number_in_name(f) else {
                without.push(Unpaired {
                    file: f.clone(),
                    reason: format!("{side} file has no number in its name to pair it by"),
                });
                continue;
            };
            if let Some((_, other)) = map.get(&number_key(&num)) {
                return Err(CvError::file(
                    f,
                    format!(
                        "has the same number ({num}) as {}: cannot tell which {side} image to pair",
                        other.display()
                    ),
                ));
            }
            map.insert(number_key(&num), (num, f.clone()));
        }
        Ok((map, without))
    };
    let (lmap, mut unpaired) = index(left, "left")?;
    let (mut rmap, r_without) = index(right, "right")?;
    unpaired.extend(r_without);
    let mut out = Pairing::default();
    for (key, (num, lpath)) in lmap {
        match rmap.remove(&key) {
            Some((_, rpath)) => out.pairs.push((num, lpath, rpath)),
            None => unpaired.push(Unpaired {
                file: lpath,
                reason: format!("no right image with number {num}"),
            }),
        }
    }
    for (_, (num, rpath)) in rmap {
        unpaired.push(Unpaired {
            file: rpath,
            reason: format!("no left image with number {num}"),
        });
    }
    out.unpaired = unpaired;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paths(names: &[&str]) -> Vec<PathBuf> {
        names.iter().map(PathBuf::from).collect()
    }

    #[test]
    fn number_is_the_last_digit_run_of_the_stem() {
        assert_eq!(number_in_name(Path::new("d/left01.jpg")).as_deref(), Some("01"));
        assert_eq!(number_in_name(Path::new("left_3.png")).as_deref(), Some("3"));
        assert_eq!(
            number_in_name(Path::new("cam0_frame12.png")).as_deref(),
            Some("12")
        );
        assert_eq!(number_in_name(Path::new("left.png")), None);
        assert_eq!(frame_number(Path::new("img_000050.png")), Some(50));
        assert_eq!(frame_number(Path::new("left_cam2_000017.png")), Some(17));
        assert_eq!(frame_number(Path::new("img12b.png")), Some(12));
    }

    #[test]
    fn pairs_by_number_not_by_order() {
        let p = pair_by_number(
            &paths(&["left10.jpg", "left7.jpg", "left_3.png", "left9.jpg"]),
            &paths(&["right_3.png", "right07.jpg", "right10.jpg", "right11.jpg"]),
        )
        .unwrap();
        let got: Vec<(&str, &str, &str)> = p
            .pairs
            .iter()
            .map(|(n, l, r)| (n.as_str(), l.to_str().unwrap(), r.to_str().unwrap()))
            .collect();
        assert_eq!(
            got,
            vec![
                ("3", "left_3.png", "right_3.png"),
                ("7", "left7.jpg", "right07.jpg"),
                ("10", "left10.jpg", "right10.jpg")
            ]
        );
        let left_over: Vec<&str> = p.unpaired.iter().map(|u| u.file.to_str().unwrap()).collect();
        assert_eq!(left_over, vec!["left9.jpg", "right11.jpg"]);
    }

    #[test]
    fn duplicate_numbers_are_refused_naming_both_files() {
        let e = pair_by_number(&paths(&["left2.png", "left02.png"]), &paths(&["right2.png"])).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("left02.png") && msg.contains("left2.png"), "{msg}");
    }

    #[test]
    fn image_extensions_ignore_case() {
        assert!(is_image_file(Path::new("a/B.PNG")) && is_image_file(Path::new("x.jpeg")));
        assert!(!is_image_file(Path::new("notes.txt")) && !is_image_file(Path::new("noext")));
    }
}
