//! Fuzzing stereo-slam's parameter file (`--params`, `configs/slam-default.toml`; issue 10)
//! with the workspace's shared fuzz driver (`crates/stereo-cv/tests/fuzz/mod.rs`: no panic,
//! no allocation beyond 64 MiB + 64 x the input). `FUZZ_CASES`, `FUZZ_SECONDS` and
//! `FUZZ_SEED` work as documented there; a long run:
//! `FUZZ_SECONDS=600 cargo test --release -p stereo-slam --test fuzz_params -- --nocapture`.

#![allow(clippy::unwrap_used)]

#[path = "../../stereo-cv/tests/fuzz/mod.rs"]
mod fuzz;

use std::path::Path;

use stereo_slam::params::SlamParams;

#[test]
fn fuzz_slam_params() {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/slam-default.toml");
    let base = std::fs::read(shipped).unwrap();
    fuzz::fuzz("slam-params", &[("slam.toml", base)], |d| {
        let _ = SlamParams::load(&d.join("slam.toml"));
    });
}
