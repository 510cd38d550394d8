//! Fuzzing on stable Rust (issue 10): every parser of the toolkit's input files is fed seeded
//! mutations of a valid file (bit flips, cut, inserted and duplicated ranges, numbers replaced
//! by extreme values) and must return `Ok` or an error, never panic.
//!
//! CI runs `FUZZ_CASES` (default 300) cases per parser, a few seconds in all; a long run:
//! `FUZZ_CASES=200000 cargo test --release -p stereo-cv --test fuzz_parsers -- --nocapture`
//! (`FUZZ_SEED` changes the seed). A failing case prints its parser, case and seed.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use calib_io::{load_calibration_with, save_calibration, Format, LoadOptions};
use camera_model::{Calibration, ImageSize, SbsLayout};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn cases() -> usize {
    std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(300)
}

fn seed() -> u64 {
    std::env::var("FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10)
}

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

/// Values that break naive parsers: huge, negative, not finite, overflowing integers.
const EXTREMES: [&str; 12] = [
    "2147483648",
    "-2147483649",
    "18446744073709551616",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "-0",
    "0",
    "99999999999999999999999",
    "4294967295",
    "1e-320",
];

/// One mutation of `base`.
fn mutate(base: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut b = base.to_vec();
    let rounds = rng.gen_range(1..=4);
    for _ in 0..rounds {
        let len = b.len().max(1);
        match rng.gen_range(0..7) {
            0 => {
                // flip a few bits
                for _ in 0..rng.gen_range(1..=8) {
                    if !b.is_empty() {
                        let i = rng.gen_range(0..b.len());
                        b[i] ^= 1 << rng.gen_range(0..8);
                    }
                }
            }
            1 => b.truncate(rng.gen_range(0..len)),
            2 => {
                let i = rng.gen_range(0..len).min(b.len());
                let j = (i + rng.gen_range(0..64)).min(b.len());
                b.drain(i..j);
            }
            3 => {
                let i = rng.gen_range(0..len).min(b.len());
                let junk: Vec<u8> = (0..rng.gen_range(1..32)).map(|_| rng.gen()).collect();
                b.splice(i..i, junk);
            }
            4 => {
                let i = rng.gen_range(0..len).min(b.len());
                let j = (i + rng.gen_range(0..256)).min(b.len());
                let chunk = b[i..j].to_vec();
                let at = rng.gen_range(0..len).min(b.len());
                b.splice(at..at, chunk);
            }
            _ => {
                // replace the digits of one number by an extreme value
                let starts: Vec<usize> = (0..b.len())
                    .filter(|&i| b[i].is_ascii_digit() && (i == 0 || !b[i - 1].is_ascii_digit()))
                    .collect();
                if starts.is_empty() {
                    continue;
                }
                let i = starts[rng.gen_range(0..starts.len())];
                let mut j = i;
                while j < b.len() && (b[j].is_ascii_digit() || b[j] == b'.' || b[j] == b'e') {
                    j += 1;
                }
                let v = EXTREMES[rng.gen_range(0..EXTREMES.len())];
                b.splice(i..j, v.bytes());
            }
        }
    }
    b
}

/// Feed `cases()` mutations of each of `bases` (file name -> bytes, written together into one
/// folder) to `parse`, which reads the folder. A panic fails with the case and seed.
fn fuzz(name: &str, bases: &[(&str, Vec<u8>)], parse: impl Fn(&Path)) {
    let dir = tempfile::tempdir().unwrap();
    // The unmutated inputs parse.
    for (file, bytes) in bases {
        std::fs::write(dir.path().join(file), bytes).unwrap();
    }
    parse(dir.path());
    let mut rng = ChaCha8Rng::seed_from_u64(seed() ^ name.len() as u64 ^ (name.as_bytes()[0] as u64) << 8);
    let n = cases();
    for case in 0..n {
        // Mutate one of the files of the set.
        let k = rng.gen_range(0..bases.len());
        for (i, (file, bytes)) in bases.iter().enumerate() {
            let data = if i == k {
                mutate(bytes, &mut rng)
            } else {
                bytes.clone()
            };
            std::fs::write(dir.path().join(file), data).unwrap();
        }
        let r = catch_unwind(AssertUnwindSafe(|| parse(dir.path())));
        if r.is_err() {
            let kept = std::env::temp_dir().join(format!("fuzz-{name}-{case}"));
            let _ = std::fs::create_dir_all(&kept);
            for (file, _) in bases {
                let _ = std::fs::copy(dir.path().join(file), kept.join(file));
            }
            panic!(
                "{name}: case {case} (FUZZ_SEED={}) panicked; input kept in {}",
                seed(),
                kept.display()
            );
        }
    }
    eprintln!("{name}: {n} cases, no panic");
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
