//! Fuzzing stereo-slam's parameter file (`--params`, `configs/slam-default.toml`) and its
//! trajectory reader (`--gt`, KITTI or TUM poses; issue 10)
//! with the workspace's shared fuzz driver (`crates/stereo-cv/tests/fuzz/mod.rs`: no panic,
//! no allocation beyond 64 MiB + 64 x the input). `FUZZ_CASES`, `FUZZ_SECONDS` and
//! `FUZZ_SEED` work as documented there; a long run:
//! `FUZZ_SECONDS=600 cargo test --release -p stereo-slam --test fuzz_params -- --nocapture`.

#![allow(clippy::unwrap_used)]

#[path = "../../stereo-cv/tests/fuzz/mod.rs"]
mod fuzz;

use std::path::Path;

use stereo_slam::output::read_trajectory;
use stereo_slam::params::SlamParams;

#[test]
fn fuzz_slam_params() {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/slam-default.toml");
    let base = std::fs::read(shipped).unwrap();
    fuzz::fuzz("slam-params", &[("slam.toml", base)], |d| {
        let _ = SlamParams::load(&d.join("slam.toml"));
    });
}

#[test]
fn fuzz_trajectories() {
    let kitti: String = (0..6)
        .map(|i| {
            format!(
                "1 0 0 {:.6e} 0 1 0 0 0 0 1 {:.6e}\n",
                0.1 * f64::from(i),
                0.5 * f64::from(i)
            )
        })
        .collect();
    let tum: String = std::iter::once("# timestamp tx ty tz qx qy qz qw\n".to_owned())
        .chain((0..6).map(|i| format!("{}.05 0.1 0 {} 0 0 0.0499792 0.9987503\n", i, 0.5 * f64::from(i))))
        .collect();
    assert_eq!(read_trajectory_ok(&kitti), 6);
    assert_eq!(read_trajectory_ok(&tum), 6);
    fuzz::fuzz(
        "trajectories",
        &[("poses.txt", kitti.into_bytes()), ("poses.tum", tum.into_bytes())],
        |d| {
            let _ = read_trajectory(&d.join("poses.txt"));
            let _ = read_trajectory(&d.join("poses.tum"));
        },
    );
}

/// The number of poses read from `text` (which must parse).
fn read_trajectory_ok(text: &str) -> usize {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.txt");
    std::fs::write(&p, text).unwrap();
    read_trajectory(&p).unwrap().len()
}

/// Found by `fuzz_trajectories`: a KITTI line whose rotation entries are huge (1e308: finite,
/// but their squares are not) made nalgebra's nearest-rotation search loop forever, and a
/// TUM line with a zero quaternion gave a NaN pose. Both are errors naming the line.
#[test]
fn a_trajectory_whose_rotation_is_not_one_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "huge.txt",
            "1 0 0 0 0 1 0 0 0 0 1 0\n1e308 0 0 0 0 1 0 0 0 0 1 0\n",
            "line 2",
            "not a rotation",
        ),
        (
            "scaled.txt",
            "2 0 0 0 0 2 0 0 0 0 2 0\n",
            "line 1",
            "not a rotation",
        ),
        (
            "zero.tum",
            "0.0 1 2 3 0 0 0 1\n0.1 1 2 3 0 0 0 0\n",
            "line 2",
            "norm 0",
        ),
    ];
    for (name, text, line, rule) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        let e = read_trajectory(&p).map(|v| v.len()).unwrap_err().to_string();
        assert!(e.contains(name) && e.contains(line) && e.contains(rule), "{e}");
    }
}
