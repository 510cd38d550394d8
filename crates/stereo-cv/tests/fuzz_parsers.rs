//! Fuzzing on stable Rust (issue 10): every parser of the toolkit's input files is fed seeded
//! mutations of a valid file (bit flips, cut, inserted and duplicated ranges, numbers replaced
//! by extreme values) and must return `Ok` or an error, never panic, and never make one
//! allocation larger than the input justifies (`fuzz::alloc_bound`: 64 MiB
//! plus 64 times the input's size; a counting global allocator records the largest single
//! allocation of each parse).
//!
//! A case that runs longer than 20 s is a hang: its input is kept and the process exits.
//!
//! Environment:
//! - `FUZZ_CASES` (default 1000): cases per parser; CI runs the default, a second or two per
//!   parser.
//! - `FUZZ_SECONDS`: when set, each parser runs cases until that many seconds have passed
//!   (instead of `FUZZ_CASES`) and prints how many it ran.
//! - `FUZZ_SEED` (default 10): the seed; a failing case prints its parser, case and seed.
//!
//! A long run, one parser at a time:
//! `FUZZ_SECONDS=600 cargo test --release -p stereo-cv --test fuzz_parsers -- --test-threads 1 --nocapture`
//!
//! The mutator and the driver live in `fuzz/mod.rs`, shared with the tools' own fuzz tests
//! (stereo-depth's and forceps-track's parameter files) through `#[path]`.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

mod fuzz;

use std::path::{Path, PathBuf};

use calib_io::{load_calibration_with, save_calibration, Format, LoadOptions};
use camera_model::{Calibration, ImageSize, SbsLayout};
use fuzz::fuzz;

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(rel)
}

fn truth() -> Calibration {
    calib_io::load_calibration(
        &[repo("calib-data/synthetic-9x6/truth.toml")],
        Some(Format::Native),
    )
    .unwrap()
}

fn load(paths: &[PathBuf], format: Format) {
    let options = LoadOptions {
        image_size: Some(ImageSize::new(640, 480).unwrap()),
        ..LoadOptions::default()
    };
    let _ = load_calibration_with(paths, Some(format), &options);
}

/// A calibration written by the toolkit in `format` to `names` (in a scratch folder).
fn written(format: Format, names: &[&str]) -> Vec<Vec<u8>> {
    let dir = tempfile::tempdir().unwrap();
    let paths: Vec<PathBuf> = names.iter().map(|n| dir.path().join(n)).collect();
    let calib = stereo_cv::rectify::with_rectification(&truth()).unwrap();
    save_calibration(&paths, format, &calib).unwrap();
    paths.iter().map(|p| std::fs::read(p).unwrap()).collect()
}

#[test]
fn fuzz_native_toml() {
    let base = std::fs::read(repo("calib-data/synthetic-9x6/truth.toml")).unwrap();
    fuzz("native", &[("rig.toml", base)], |d| {
        load(&[d.join("rig.toml")], Format::Native)
    });
}

#[test]
fn fuzz_opencv_yaml() {
    let base = std::fs::read(repo("calib-data/synthetic-9x6/truth.yml")).unwrap();
    fuzz("opencv-yaml", &[("rig.yml", base)], |d| {
        load(&[d.join("rig.yml")], Format::OpencvYaml)
    });
}

#[test]
fn fuzz_opencv_xml() {
    let base = written(Format::OpencvXml, &["rig.xml"]).remove(0);
    fuzz("opencv-xml", &[("rig.xml", base)], |d| {
        load(&[d.join("rig.xml")], Format::OpencvXml)
    });
}

#[test]
fn fuzz_ros() {
    let mut two = written(Format::Ros, &["left.yaml", "right.yaml"]);
    let right = two.pop().unwrap();
    let left = two.pop().unwrap();
    fuzz("ros", &[("left.yaml", left), ("right.yaml", right)], |d| {
        load(&[d.join("left.yaml"), d.join("right.yaml")], Format::Ros)
    });
}

#[test]
fn fuzz_kitti() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("calib.txt");
    let calib = stereo_cv::rectify::with_rectification(&truth()).unwrap();
    calib_io::kitti::write(&path, &calib).unwrap();
    let base = std::fs::read(&path).unwrap();
    fuzz("kitti", &[("calib.txt", base)], |d| {
        load(&[d.join("calib.txt")], Format::Kitti)
    });
}

#[test]
fn fuzz_middlebury() {
    let base = std::fs::read(repo(
        "crates/calib-io/tests/data/formats/middlebury-adirondack/calib.txt",
    ))
    .unwrap();
    fuzz("middlebury", &[("calib.txt", base)], |d| {
        load(&[d.join("calib.txt")], Format::Middlebury)
    });
}

#[test]
fn fuzz_euroc() {
    let data = repo("crates/calib-io/tests/data/formats/euroc");
    let a = std::fs::read(data.join("cam0/sensor.yaml")).unwrap();
    let b = std::fs::read(data.join("cam1/sensor.yaml")).unwrap();
    fuzz("euroc", &[("cam0.yaml", a), ("cam1.yaml", b)], |d| {
        load(&[d.join("cam0.yaml"), d.join("cam1.yaml")], Format::Euroc)
    });
}

#[test]
fn fuzz_kalibr() {
    let base = calib_io::kalibr::to_string(&truth()).unwrap().into_bytes();
    fuzz("kalibr", &[("camchain.yaml", base)], |d| {
        load(&[d.join("camchain.yaml")], Format::Kalibr)
    });
}

#[test]
fn fuzz_layout_toml() {
    let base = std::fs::read(repo("configs/layout-laparoscope.toml")).unwrap();
    fuzz("layout", &[("layout.toml", base)], |d| {
        let _ = SbsLayout::load(&d.join("layout.toml"));
    });
}

#[test]
fn fuzz_pfm() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("d.pfm");
    let mut img = stereo_cv::io::FloatImage::new(7, 5, 2.5);
    img.set(3, 2, f32::INFINITY);
    stereo_cv::io::write_pfm(&path, &img).unwrap();
    let base = std::fs::read(&path).unwrap();
    fuzz("pfm", &[("d.pfm", base)], |d| {
        let bytes = std::fs::read(d.join("d.pfm")).unwrap();
        if let Ok(img) = stereo_cv::io::parse_pfm(&bytes) {
            // What was parsed is what the bytes hold: no allocation beyond the input.
            assert!(img.data.len() * 4 <= bytes.len());
            assert_eq!(img.data.len(), img.width * img.height);
        }
    });
}

/// A PFM header claiming 2147483648 x 2147483648 (the byte count wraps on 32 bits) and the
/// largest legal sides with a few bytes of data are refused before any allocation of the
/// claimed size (issue 10, item 3).
#[test]
fn pfm_huge_header_refused_before_allocating() {
    for header in [
        "Pf\n2147483648 2147483648\n-1.0\n",
        "Pf\n65536 65536\n-1.0\n",
        "Pf\n65536 1\n1.0\n",
    ] {
        let mut bytes = header.as_bytes().to_vec();
        bytes.extend_from_slice(&[0u8; 16]);
        let (r, peak) = fuzz::peak_alloc(|| stereo_cv::io::parse_pfm(&bytes));
        let err = r.expect_err(header);
        assert!(
            err.contains("out of range") || err.contains("truncated"),
            "{header:?}: {err}"
        );
        assert!(
            peak < 64 * 1024,
            "{header:?}: an allocation of {peak} bytes before the refusal"
        );
    }
}

/// The allocation hook sees a parse's allocations (so the bound above can fail).
#[test]
fn fuzz_allocation_hook_records_the_largest_allocation() {
    let (v, peak) = fuzz::peak_alloc(|| vec![7u8; 3 << 20]);
    assert_eq!(v.len(), 3 << 20);
    assert!(peak >= 3 << 20, "largest allocation seen: {peak} bytes");
    let (_, none) = fuzz::peak_alloc(|| 1 + 1);
    assert_eq!(none, 0);
}
