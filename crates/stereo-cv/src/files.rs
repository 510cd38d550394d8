//! Image files of a stereo set: which files are images, expanding a file / folder / glob,
//! the number or timestamp in a file name, and **the one pairing rule** of the toolkit
//! ([`pair_files`]), never listing order. Shared by every tool that reads image sets.
//!
//! # The pairing rule
//! Left and right files are paired by one of two keys, whichever pairs more files (equal
//! names on a tie):
//! 1. **equal names**: the file stems, lower-cased, with the words `left` and `right`
//!    removed, are equal (`left_007.png` <-> `right_007.png`, KITTI's
//!    `image_2/000005_10.png` <-> `image_3/000005_10.png`, EuRoC's
//!    `cam0/data/1403636579763555584.png` <-> `cam1/data/1403636579763555584.png`);
//! 2. **the number in the name**: the last run of digits of the stem, compared by value
//!    (`left01.jpg` <-> `right1.jpg`); two files of one side with the same number make this
//!    rule unusable (an error naming both when the name rule pairs nothing either).
//!
//! Files left without a partner are returned in [`Pairing::unpaired`], each with the reason;
//! every tool reports them by name (a warning, or an error where a gap matters). Pairs come
//! in increasing order of the number in the left name, then of the left name.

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

/// A command-line input that may be a glob pattern or a video, as text: the `glob` crate
/// matches UTF-8 patterns only and OpenCV opens videos by a UTF-8 name, so a value that is not
/// valid UTF-8 is refused with the rule (the caller's argument parser names the argument).
/// For clap: `value_parser = OsStringValueParser::new().try_map(stereo_cv::files::utf8_input)`
/// gives "invalid value '...' for '--left <LEFT>': the path is not valid UTF-8; ...".
/// Paths that are only opened by Rust code (calibrations, layouts, outputs) need no such rule.
pub fn utf8_input(value: std::ffi::OsString) -> Result<String, String> {
    value.into_string().map_err(|_| {
        "the path is not valid UTF-8; glob patterns and video names must be UTF-8 \
         (OpenCV opens videos by name)"
            .to_owned()
    })
}

/// [`utf8_input`] for an argument held as a path.
pub fn utf8_input_path(value: std::ffi::OsString) -> Result<PathBuf, String> {
    utf8_input(value).map(PathBuf::from)
}

/// Expand a file, a folder (its image files, by [`is_image_file`]) or a glob pattern into
/// files, sorted by path (for stable messages: pairing does not depend on this order).
/// `side`, for a folder holding both sides, keeps only names that contain it (`"left"`,
/// compared lower-case). An empty result is an error naming the pattern.
pub fn expand(spec: &str, side: Option<&str>) -> Result<Vec<PathBuf>, CvError> {
    let err = |message: String| CvError::file(spec, message);
    let path = Path::new(spec);
    if path.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    let mut files = Vec::new();
    if path.is_dir() {
        let entries = std::fs::read_dir(path).map_err(|e| err(format!("cannot list folder: {e}")))?;
        for entry in entries {
            let p = entry.map_err(|e| err(format!("cannot list folder: {e}")))?.path();
            let side_ok = side.is_none_or(|s| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.to_ascii_lowercase().contains(s))
            });
            if p.is_file() && is_image_file(&p) && side_ok {
                files.push(p);
            }
        }
    } else {
        let paths = glob::glob(spec)
            .map_err(|e| err(format!("not a file, a folder or a valid glob pattern: {e}")))?;
        for p in paths {
            let p = p.map_err(|e| err(format!("cannot read a matched path: {e}")))?;
            if p.is_file() {
                files.push(p);
            }
        }
    }
    files.sort();
    if files.is_empty() {
        return Err(err(match side {
            Some(s) => format!("no image files with '{s}' in the name"),
            None => "matches no image file (give a file, a folder of images or a glob)".to_owned(),
        }));
    }
    Ok(files)
}

/// Expand the left and right specs ([`expand`]); when both name the same folder, its files
/// are split by the words `left` and `right` in their names.
pub fn expand_pair(left: &str, right: &str) -> Result<(Vec<PathBuf>, Vec<PathBuf>), CvError> {
    let same_dir = Path::new(left).is_dir()
        && Path::new(right).is_dir()
        && std::fs::canonicalize(left).ok() == std::fs::canonicalize(right).ok();
    let (ls, rs) = if same_dir {
        (Some("left"), Some("right"))
    } else {
        (None, None)
    };
    Ok((expand(left, ls)?, expand(right, rs)?))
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

/// The timestamp in ns of a file named as EuRoC (ASL) writes its frames: a stem of 16 to 20
/// digits only (`1403636579763555584.png` -> 1403636579763555584 ns). `None` otherwise.
pub fn timestamp_ns_in_name(path: &Path) -> Option<u64> {
    let stem = path.file_stem()?.to_str()?;
    let digits_only = stem.bytes().all(|b| b.is_ascii_digit());
    (digits_only && (16..=20).contains(&stem.len()))
        .then(|| stem.parse().ok())
        .flatten()
}

/// The name key of the pairing rule: the stem, lower-cased, without `left` / `right`.
pub fn name_key(path: &Path) -> String {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    stem.replace("left", "").replace("right", "")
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

impl Pairing {
    /// The unpaired files as one line for a message: `a.png (reason); b.png (reason)`.
    pub fn unpaired_list(&self) -> String {
        self.unpaired
            .iter()
            .map(|u| format!("{} ({})", u.file.display(), u.reason))
            .collect::<Vec<_>>()
            .join("; ")
    }
}

/// Pair left and right files by **the pairing rule** of the module doc: by equal names
/// (without `left` / `right`) or by the number in the name, whichever pairs more. Each pair's
/// key is the number as written in the left name, or the left stem when it has none. An error
/// only when no rule pairs anything for a reason worth naming (duplicate numbers); no pair
/// at all is not an error here: callers say what they needed.
pub fn pair_files(left: &[PathBuf], right: &[PathBuf]) -> Result<Pairing, CvError> {
    let by_name = pair_by_name(left, right);
    match pair_by_number(left, right) {
        Ok(by_number) if by_number.pairs.len() > by_name.pairs.len() => Ok(by_number),
        Err(e) if by_name.pairs.is_empty() => Err(e),
        _ => Ok(by_name),
    }
}

/// Expand two specs ([`expand_pair`]) and pair them ([`pair_files`]); one file on each side
/// is a pair whatever the names (`--left a.png --right b.png`). No pair at all is an error
/// naming both specs and listing the files left over.
pub fn pair_specs(left: &str, right: &str) -> Result<Pairing, CvError> {
    let (lf, rf) = expand_pair(left, right)?;
    if let ([l], [r]) = (lf.as_slice(), rf.as_slice()) {
        return Ok(Pairing {
            pairs: vec![(
                number_in_name(l).unwrap_or_else(|| stem_of(l)),
                l.clone(),
                r.clone(),
            )],
            unpaired: Vec::new(),
        });
    }
    let pairing = pair_files(&lf, &rf)?;
    if pairing.pairs.is_empty() {
        return Err(CvError::file(
            left,
            format!(
                "no left image has a partner in {right} ({} left, {} right files; pairing is by equal names without 'left'/'right', or by the number in the name): {}",
                lf.len(),
                rf.len(),
                pairing.unpaired_list()
            ),
        ));
    }
    Ok(pairing)
}

fn stem_of(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Pair by [`name_key`] only (one half of [`pair_files`]). Two files of one side with the
/// same key are both left unpaired (it cannot tell which one is meant).
fn pair_by_name(left: &[PathBuf], right: &[PathBuf]) -> Pairing {
    let mut out = Pairing::default();
    let index = |files: &[PathBuf], side: &str, unpaired: &mut Vec<Unpaired>| {
        let mut map: BTreeMap<String, Vec<PathBuf>> = BTreeMap::new();
        for f in files {
            map.entry(name_key(f)).or_default().push(f.clone());
        }
        map.retain(|_, files| {
            if files.len() == 1 {
                return true;
            }
            for f in files.iter() {
                let others: Vec<String> = files
                    .iter()
                    .filter(|o| *o != f)
                    .map(|o| o.display().to_string())
                    .collect();
                unpaired.push(Unpaired {
                    file: f.clone(),
                    reason: format!(
                        "{side} file with the same name (without 'left'/'right') as {}",
                        others.join(", ")
                    ),
                });
            }
            false
        });
        map.into_iter()
            .filter_map(|(k, mut v)| v.pop().map(|f| (k, f)))
            .collect::<BTreeMap<String, PathBuf>>()
    };
    let lmap = index(left, "left", &mut out.unpaired);
    let mut rmap = index(right, "right", &mut out.unpaired);
    for (key, l) in lmap {
        match rmap.remove(&key) {
            Some(r) => out
                .pairs
                .push((number_in_name(&l).unwrap_or_else(|| stem_of(&l)), l, r)),
            None => out.unpaired.push(Unpaired {
                file: l,
                reason: "no right image of the same name (without 'left'/'right')".into(),
            }),
        }
    }
    for (_, r) in rmap {
        out.unpaired.push(Unpaired {
            file: r,
            reason: "no left image of the same name (without 'left'/'right')".into(),
        });
    }
    out.pairs
        .sort_by_key(|(_, l, _)| (number_in_name(l).map_or(u128::MAX, |n| number_key(&n)), l.clone()));
    out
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
    fn the_rule_that_pairs_more_wins_names_on_a_tie() {
        // KITTI: the last number is the same on every file, equal names pair them.
        let p = pair_files(
            &paths(&["l/000001_10.png", "l/000000_10.png", "l/000002_10.png"]),
            &paths(&["r/000000_10.png", "r/000001_10.png"]),
        )
        .unwrap();
        let got: Vec<(&str, &str)> = p
            .pairs
            .iter()
            .map(|(_, l, r)| (l.to_str().unwrap(), r.to_str().unwrap()))
            .collect();
        assert_eq!(
            got,
            vec![
                ("l/000000_10.png", "r/000000_10.png"),
                ("l/000001_10.png", "r/000001_10.png")
            ]
        );
        assert_eq!(p.unpaired.len(), 1);
        assert!(
            p.unpaired_list().contains("l/000002_10.png"),
            "{}",
            p.unpaired_list()
        );
        // Padding differs: the number pairs more than the names.
        let p = pair_files(
            &paths(&["left01.jpg", "left2.jpg", "left10.jpg"]),
            &paths(&["right1.jpg", "right2.jpg", "right10.jpg"]),
        )
        .unwrap();
        assert_eq!(p.pairs.len(), 3);
        assert_eq!(p.pairs[0].0, "01");
        // Side words are removed before comparing; EuRoC names pair by name.
        let p = pair_files(&paths(&["a/Left_cam.png"]), &paths(&["b/RIGHT_cam.png"])).unwrap();
        assert_eq!(p.pairs.len(), 1);
        assert_eq!(p.pairs[0].0, "Left_cam");
    }

    #[test]
    fn euroc_names_carry_a_timestamp_in_ns() {
        assert_eq!(
            timestamp_ns_in_name(Path::new("cam0/data/1403636579763555584.png")),
            Some(1_403_636_579_763_555_584)
        );
        assert_eq!(timestamp_ns_in_name(Path::new("000017.png")), None);
        assert_eq!(
            timestamp_ns_in_name(Path::new("left_1403636579763555584.png")),
            None
        );
    }

    #[test]
    fn image_extensions_ignore_case() {
        assert!(is_image_file(Path::new("a/B.PNG")) && is_image_file(Path::new("x.jpeg")));
        assert!(!is_image_file(Path::new("notes.txt")) && !is_image_file(Path::new("noext")));
    }
}
