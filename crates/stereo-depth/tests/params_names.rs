//! Parameter names (issue 14): parameter files and `--set` take OpenCV's own names of the
//! keys as well as the toolkit's, a mistyped key is reported with the closest key, and what
//! the toolkit writes keeps its own names.

use stereo_depth::params::names::{KEYS, OPENCV_NAMES};
use stereo_depth::params::SgbmMode;
use stereo_depth::DepthParams;

const DEFAULT: &str = include_str!("../../../configs/default.toml");

fn with_matcher_lines(lines: &str) -> String {
    // The default preset with its [matcher] keys given by `lines` instead.
    let mut out = String::new();
    let mut in_matcher = false;
    for l in DEFAULT.lines() {
        let t = l.trim();
        if t.starts_with('[') {
            in_matcher = t == "[matcher]";
            out.push_str(l);
            out.push('\n');
            if in_matcher {
                out.push_str(lines);
                out.push('\n');
            }
            continue;
        }
        if in_matcher && !t.is_empty() && !t.starts_with('#') {
            let key = t.split('=').next().unwrap_or("").trim();
            if key != "algorithm" && key != "mode" {
                continue;
            }
        }
        out.push_str(l);
        out.push('\n');
    }
    out
}

const OPENCV_MATCHER: &str = "minDisparity = 0\nnumDisparities = 96\nblockSize = 7\nP1 = 300\nP2 = 1200\n\
disp12MaxDiff = 2\npreFilterCap = 31\nuniquenessRatio = 12\nspeckleWindowSize = 80\nspeckleRange = 2";

#[test]
fn a_parameter_file_in_opencv_names_reads_as_the_same_set() {
    let cv = DepthParams::from_toml(&with_matcher_lines(OPENCV_MATCHER), "cv.toml", &[]).unwrap();
    let own = with_matcher_lines(
        "min_disparity = 0\nnum_disparities = 96\nblock_size = 7\np1 = 300\np2 = 1200\n\
         disp12_max_diff = 2\npre_filter_cap = 31\nuniqueness_ratio = 12\nspeckle_window_size = 80\nspeckle_range = 2",
    );
    let own = DepthParams::from_toml(&own, "own.toml", &[]).unwrap();
    assert_eq!(cv, own);
    assert_eq!(cv.matcher.block_size, 7);
    assert_eq!(cv.matcher.p2, Some(1200));
}

#[test]
fn what_the_toolkit_writes_keeps_its_own_names() {
    let cv = DepthParams::from_toml(&with_matcher_lines(OPENCV_MATCHER), "cv.toml", &[]).unwrap();
    let written = cv.to_toml_string();
    let as_key = |k: &str| {
        written
            .lines()
            .any(|l| l.split('=').next().map(str::trim) == Some(k))
    };
    for (_, opencv, own) in OPENCV_NAMES {
        assert!(!as_key(opencv), "`{opencv}` written:\n{written}");
        assert!(as_key(own), "`{own}` not written:\n{written}");
    }
    // And it reads back as the same set.
    assert_eq!(DepthParams::from_toml(&written, "written.toml", &[]).unwrap(), cv);
}

#[test]
fn set_takes_opencv_names_with_or_without_the_table() {
    let p = DepthParams::preset_with_overrides(
        "default",
        &[
            "blockSize=7".into(),
            "matcher.numDisparities=128".into(),
            "uniquenessRatio=5".into(),
            "post.lambda=9000".into(),
            "sigmaColor=1.2".into(),
            "wls=true".into(),
            "mode=1".into(),
        ],
    )
    .unwrap();
    assert_eq!(p.matcher.block_size, 7);
    assert_eq!(p.matcher.num_disparities, 128);
    assert_eq!(p.matcher.uniqueness_ratio, 5);
    assert_eq!(p.post.wls_lambda, 9000.0);
    assert_eq!(p.post.wls_sigma_color, 1.2);
    assert!(p.post.wls);
    // OpenCV's StereoSGBM::MODE_HH is 1.
    assert_eq!(p.matcher.mode, SgbmMode::Hh);
}

#[test]
fn bm_keys_by_opencv_names() {
    let p = DepthParams::preset_with_overrides(
        "default",
        &[
            "matcher.algorithm=\"bm\"".into(),
            "blockSize=15".into(),
            "textureThreshold=20".into(),
            "preFilterSize=11".into(),
            "preFilterType=0".into(),
        ],
    )
    .unwrap();
    assert_eq!(p.matcher.bm_texture_threshold, 20);
    assert_eq!(p.matcher.bm_pre_filter_size, 11);
    assert_eq!(
        p.matcher.bm_pre_filter_type,
        stereo_depth::params::BmPreFilter::NormalizedResponse
    );
}

#[test]
fn a_typo_in_a_file_names_the_closest_key() {
    let text = with_matcher_lines(&OPENCV_MATCHER.replace("blockSize", "blockSze"));
    let e = DepthParams::from_toml(&text, "mine.toml", &[])
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "unknown key `matcher.blockSze` in mine.toml: did you mean `block_size`?"
    );
    let text = DEFAULT.replace("[post]\n", "[post]\nwls_lamda = 8000\n");
    let e = DepthParams::from_toml(&text, "mine.toml", &[])
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "unknown key `post.wls_lamda` in mine.toml: did you mean `wls_lambda`?"
    );
}

#[test]
fn a_key_in_the_wrong_table_names_its_table() {
    let text = DEFAULT.replace("[post]\n", "[post]\nblock_size = 5\n");
    let e = DepthParams::from_toml(&text, "mine.toml", &[])
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "unknown key `post.block_size` in mine.toml: did you mean `matcher.block_size`?"
    );
    let text = format!("numDisparities = 64\n{DEFAULT}");
    let e = DepthParams::from_toml(&text, "mine.toml", &[])
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "unknown key `numDisparities` in mine.toml: did you mean `matcher.num_disparities`?"
    );
}

#[test]
fn a_typo_in_set_names_the_closest_key() {
    let e = DepthParams::preset_with_overrides("default", &["matcher.blockSze=7".into()])
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "unknown key `matcher.blockSze` in override 'matcher.blockSze=7': did you mean `block_size`?"
    );
    let e = DepthParams::preset_with_overrides("default", &["numDisparity=64".into()])
        .unwrap_err()
        .to_string();
    assert!(e.ends_with("did you mean `matcher.num_disparities`?"), "{e}");
    let e = DepthParams::preset_with_overrides("default", &["matchr.block_size=5".into()])
        .unwrap_err()
        .to_string();
    assert!(e.ends_with("did you mean `matcher.block_size`?"), "{e}");
    // Nothing close: the keys are listed instead.
    let e = DepthParams::preset_with_overrides("default", &["post.zzzzzzzz=1".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("the keys of [post]: lr_check"), "{e}");
}

#[test]
fn both_names_of_one_key_are_refused() {
    let text = with_matcher_lines(&format!("{OPENCV_MATCHER}\nblock_size = 5"));
    let e = DepthParams::from_toml(&text, "mine.toml", &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("`matcher.block_size` is given too"), "{e}");
}

/// The key list the names rely on is every key the parameter set has.
#[test]
fn the_key_list_is_the_parameter_set() {
    let mut p = DepthParams::preset("default").unwrap();
    p.matcher.p1 = Some(1);
    p.matcher.p2 = Some(2);
    let table: toml::Table = toml::from_str(&p.to_toml_string()).unwrap();
    for (name, keys) in KEYS {
        let t = table[*name].as_table().unwrap();
        let mut have: Vec<&str> = t.keys().map(String::as_str).collect();
        let mut want: Vec<&str> = keys.to_vec();
        have.sort_unstable();
        want.sort_unstable();
        assert_eq!(have, want, "[{name}]");
    }
}
