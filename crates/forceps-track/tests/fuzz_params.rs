//! Fuzzing forceps-track's parameter file (`--track-params`, `configs/forceps-default.toml`;
//! issue 10) with the workspace's shared fuzz driver (`crates/stereo-cv/tests/fuzz/mod.rs`:
//! no panic, no allocation beyond 64 MiB + 64 x the input). `FUZZ_CASES`, `FUZZ_SECONDS` and
//! `FUZZ_SEED` work as documented there; a long run:
//! `FUZZ_SECONDS=600 cargo test --release -p forceps-track --test fuzz_params -- --nocapture`.
//!
//! forceps-track writes `track.csv` but reads no CSV, so there is no CSV reader to fuzz.

#![allow(clippy::unwrap_used)]

#[path = "../../stereo-cv/tests/fuzz/mod.rs"]
mod fuzz;

use std::path::Path;

use forceps_track::TrackParams;

#[test]
fn fuzz_track_params() {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/forceps-default.toml");
    let base = std::fs::read(shipped).unwrap();
    assert!(TrackParams::from_toml(std::str::from_utf8(&base).unwrap(), "shipped").is_ok());
    fuzz::fuzz("track-params", &[("track.toml", base)], |d| {
        let _ = TrackParams::load(&d.join("track.toml"));
    });
}
