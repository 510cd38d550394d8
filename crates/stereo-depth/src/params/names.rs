//! The keys of a parameter set and OpenCV's names for them.
//!
//! A parameter file and `--set KEY=VALUE` take the toolkit's keys (`matcher.block_size`) and
//! also OpenCV's own names, as the `StereoSGBM` / `StereoBM` / `DisparityWLSFilter` setters
//! spell them (`matcher.blockSize`, `post.lambda`); `--set` also takes a key without its
//! table (`--set blockSize=7`, `--set wls=true`). OpenCV's integer enum values of `mode`
//! and `preFilterType` are taken too (`mode = 1` is `"hh"`). A key that is neither is an
//! error naming the closest key. Files the toolkit writes (`tune`'s output, the presets)
//! always use its own names.

use crate::error::DepthError;

/// The tables of a parameter set and their keys, in the toolkit's names.
pub const KEYS: &[(&str, &[&str])] = &[
    (
        "matcher",
        &[
            "algorithm",
            "min_disparity",
            "num_disparities",
            "block_size",
            "p1",
            "p2",
            "disp12_max_diff",
            "pre_filter_cap",
            "uniqueness_ratio",
            "speckle_window_size",
            "speckle_range",
            "mode",
            "bm_pre_filter_type",
            "bm_pre_filter_size",
            "bm_texture_threshold",
        ],
    ),
    (
        "prefilter",
        &[
            "color",
            "bilateral_diameter",
            "bilateral_sigma_color",
            "bilateral_sigma_space",
            "pad_left",
            "scale",
        ],
    ),
    (
        "post",
        &[
            "lr_check",
            "lr_max_diff_px",
            "wls",
            "wls_lambda",
            "wls_sigma_color",
            "wls_min_confidence",
            "plane_fill",
            "plane_fill_segment_k",
            "plane_fill_min_segment_px",
            "plane_fill_inlier_px",
            "fill_holes",
            "fill_interpolate_max_step_px",
            "median_size",
            "subpixel_refine",
            "subpixel_radius",
            "subpixel_max_change_px",
        ],
    ),
];

/// Keys outside the tables.
pub const TOP_KEYS: &[&str] = &["description"];

/// OpenCV's names: `(table, OpenCV's name, the toolkit's key)`. `mode` is the same in both.
pub const OPENCV_NAMES: &[(&str, &str, &str)] = &[
    ("matcher", "minDisparity", "min_disparity"),
    ("matcher", "numDisparities", "num_disparities"),
    ("matcher", "blockSize", "block_size"),
    ("matcher", "P1", "p1"),
    ("matcher", "P2", "p2"),
    ("matcher", "disp12MaxDiff", "disp12_max_diff"),
    ("matcher", "preFilterCap", "pre_filter_cap"),
    ("matcher", "uniquenessRatio", "uniqueness_ratio"),
    ("matcher", "speckleWindowSize", "speckle_window_size"),
    ("matcher", "speckleRange", "speckle_range"),
    ("matcher", "preFilterType", "bm_pre_filter_type"),
    ("matcher", "preFilterSize", "bm_pre_filter_size"),
    ("matcher", "textureThreshold", "bm_texture_threshold"),
    ("post", "lambda", "wls_lambda"),
    ("post", "sigmaColor", "wls_sigma_color"),
];

/// OpenCV's integer values of the enum keys: `(key, value, the toolkit's name)`
/// (`StereoSGBM::MODE_*`, `StereoBM::PREFILTER_*`).
const ENUM_VALUES: &[(&str, i64, &str)] = &[
    ("mode", 0, "sgbm"),
    ("mode", 1, "hh"),
    ("mode", 2, "sgbm_3way"),
    ("mode", 3, "hh4"),
    ("bm_pre_filter_type", 0, "normalized_response"),
    ("bm_pre_filter_type", 1, "xsobel"),
];

fn table_keys(table: &str) -> Option<&'static [&'static str]> {
    KEYS.iter().find(|(t, _)| *t == table).map(|(_, k)| *k)
}

/// The toolkit's key for `name` in `table` (its own name, or OpenCV's).
fn canonical(table: &str, name: &str) -> Option<&'static str> {
    if let Some(k) = table_keys(table)?.iter().find(|k| **k == name) {
        return Some(k);
    }
    OPENCV_NAMES
        .iter()
        .find(|(t, cv, _)| *t == table && *cv == name)
        .map(|(_, _, k)| *k)
}

/// The closest key to `name`: within `table` first (as `key`), else anywhere (as
/// `table.key`); `None` when nothing is close.
fn suggestion(table: Option<&str>, name: &str) -> Option<String> {
    if let Some(t) = table {
        let own = table_keys(t).unwrap_or(&[]).iter().map(|k| (*k, *k));
        let cv = OPENCV_NAMES
            .iter()
            .filter(|(tt, _, _)| *tt == t)
            .map(|(_, cv, k)| (*cv, *k));
        let names: Vec<(&str, &str)> = own.chain(cv).collect();
        if let Some(best) = stereo_cli::suggest::closest(name, names.iter().map(|(n, _)| *n)) {
            return names
                .iter()
                .find(|(n, _)| *n == best)
                .map(|(_, k)| (*k).to_owned());
        }
    }
    let mut names: Vec<(String, String)> = Vec::new();
    for (t, keys) in KEYS {
        for k in *keys {
            names.push(((*k).to_owned(), format!("{t}.{k}")));
            names.push((format!("{t}.{k}"), format!("{t}.{k}")));
        }
    }
    for (t, cv, k) in OPENCV_NAMES {
        names.push(((*cv).to_owned(), format!("{t}.{k}")));
        names.push((format!("{t}.{cv}"), format!("{t}.{k}")));
    }
    for k in TOP_KEYS {
        names.push(((*k).to_owned(), (*k).to_owned()));
    }
    let full = match table {
        Some(t) => format!("{t}.{name}"),
        None => name.to_owned(),
    };
    let best = stereo_cli::suggest::closest(&full, names.iter().map(|(n, _)| n.as_str()))
        .or_else(|| stereo_cli::suggest::closest(name, names.iter().map(|(n, _)| n.as_str())))?;
    names.iter().find(|(n, _)| n == best).map(|(_, k)| k.clone())
}

fn unknown(origin: &str, key: String, hint_table: Option<&str>, name: &str) -> DepthError {
    let hint = match suggestion(hint_table, name) {
        Some(s) => format!(": did you mean `{s}`?"),
        None => match hint_table.and_then(table_keys) {
            Some(keys) => format!(
                " (the keys of [{}]: {})",
                hint_table.unwrap_or(""),
                keys.join(", ")
            ),
            None => format!(
                " (the tables: {})",
                KEYS.iter().map(|(t, _)| *t).collect::<Vec<_>>().join(", ")
            ),
        },
    };
    DepthError::UnknownKey {
        origin: origin.to_owned(),
        key,
        hint,
    }
}

/// A key of `--set KEY=VALUE`, as `(table, key)` in the toolkit's names (`None` for a key
/// outside the tables). `table.name` or a bare `name`, either in the toolkit's names or
/// OpenCV's; a bare name must belong to one table only.
pub fn resolve_key(key: &str, origin: &str) -> Result<(Option<&'static str>, &'static str), DepthError> {
    if let Some((table, name)) = key.split_once('.') {
        let Some(&(table, _)) = KEYS.iter().find(|(t, _)| *t == table) else {
            return Err(unknown(origin, key.to_owned(), None, key));
        };
        return match canonical(table, name) {
            Some(k) => Ok((Some(table), k)),
            None => Err(unknown(origin, key.to_owned(), Some(table), name)),
        };
    }
    if let Some(k) = TOP_KEYS.iter().find(|k| **k == key) {
        return Ok((None, k));
    }
    let found: Vec<(&'static str, &'static str)> = KEYS
        .iter()
        .filter_map(|(t, _)| canonical(t, key).map(|k| (*t, k)))
        .collect();
    match found.as_slice() {
        [(t, k)] => Ok((Some(t), k)),
        [] => Err(unknown(origin, key.to_owned(), None, key)),
        many => Err(DepthError::UnknownKey {
            origin: origin.to_owned(),
            key: key.to_owned(),
            hint: format!(
                ": it is a key of more than one table, name the table: {}",
                many.iter()
                    .map(|(t, k)| format!("`{t}.{k}`"))
                    .collect::<Vec<_>>()
                    .join(" or ")
            ),
        }),
    }
}

/// `value` for the toolkit's `key`: OpenCV's integer enum values become the toolkit's names.
pub fn normalise_value(key: &str, value: toml::Value) -> toml::Value {
    if let toml::Value::Integer(i) = value {
        if let Some((_, _, name)) = ENUM_VALUES.iter().find(|(k, v, _)| *k == key && *v == i) {
            return toml::Value::String((*name).to_owned());
        }
    }
    value
}

/// Rename OpenCV's names in a parsed parameter file to the toolkit's keys (and OpenCV's
/// enum values to names); an unknown key is an error naming the closest key.
pub fn normalise(root: &mut toml::Table, origin: &str) -> Result<(), DepthError> {
    let top: Vec<String> = root.keys().cloned().collect();
    for key in top {
        if TOP_KEYS.contains(&key.as_str()) {
            continue;
        }
        let Some(table) = KEYS.iter().find(|(t, _)| *t == key).map(|(t, _)| *t) else {
            return Err(unknown(origin, key.clone(), None, &key));
        };
        let Some(toml::Value::Table(t)) = root.get_mut(table) else {
            // A table given as another type: serde names it.
            continue;
        };
        let names: Vec<String> = t.keys().cloned().collect();
        for name in names {
            let Some(k) = canonical(table, &name) else {
                return Err(unknown(origin, format!("{table}.{name}"), Some(table), &name));
            };
            if k != name && t.contains_key(k) {
                return Err(DepthError::UnknownKey {
                    origin: origin.to_owned(),
                    key: format!("{table}.{name}"),
                    hint: format!(
                        ": `{table}.{k}` is given too, and `{name}` is OpenCV's name for it: keep one"
                    ),
                });
            }
            if let Some(v) = t.remove(&name) {
                t.insert(k.to_owned(), normalise_value(k, v));
            }
        }
    }
    Ok(())
}
