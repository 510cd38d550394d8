//! Fuzzing the depth parameter sets (issue 10): the shipped presets (`configs/*.toml` read by
//! `--params`) and `--set key=value` overrides, mutated with the workspace's shared fuzz
//! driver (`crates/stereo-cv/tests/fuzz/mod.rs`: no panic, no allocation beyond 64 MiB + 64 x
//! the input). `FUZZ_CASES`, `FUZZ_SECONDS` and `FUZZ_SEED` work as documented there; a long
//! run: `FUZZ_SECONDS=600 cargo test --release -p stereo-depth --test fuzz_params -- --nocapture`.

#![allow(clippy::unwrap_used)]

#[path = "../../stereo-cv/tests/fuzz/mod.rs"]
mod fuzz;

use stereo_depth::params::PRESETS;
use stereo_depth::DepthParams;

/// Overrides that the shipped sets accept, one a line, mutated like a file.
const OVERRIDES: &str = "matcher.num_disparities=64\nmatcher.block_size=5\n\
                         matcher.mode=\"hh\"\nprefilter.scale=0.5\npost.wls=true\n";

#[test]
fn fuzz_depth_params() {
    let names: Vec<String> = PRESETS.iter().map(|(n, _)| format!("{n}.toml")).collect();
    let mut bases: Vec<(&str, Vec<u8>)> = names
        .iter()
        .zip(PRESETS)
        .map(|(file, (_, text))| (file.as_str(), text.as_bytes().to_vec()))
        .collect();
    bases.push(("overrides.txt", OVERRIDES.as_bytes().to_vec()));
    fuzz::fuzz("depth-params", &bases, |d| {
        for file in &names {
            let _ = DepthParams::load(&d.join(file));
        }
        let overrides = std::fs::read(d.join("overrides.txt")).unwrap();
        let overrides: Vec<String> = String::from_utf8_lossy(&overrides)
            .lines()
            .map(str::to_owned)
            .collect();
        let _ = DepthParams::load_with_overrides(&d.join(&names[0]), &overrides);
    });
}

/// The overrides above are valid on the shipped default (the fuzzing starts from data that
/// parses).
#[test]
fn fuzz_base_overrides_are_valid() {
    let overrides: Vec<String> = OVERRIDES.lines().map(str::to_owned).collect();
    let p = DepthParams::preset_with_overrides("default", &overrides).unwrap();
    assert_eq!(p.matcher.num_disparities, 64);
    assert!(p.post.wls);
}
