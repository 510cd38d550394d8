//! `stereo-depth tune`: the interactive window under a (virtual) X display, driven by a
//! script, whose saved parameter file must reproduce the shown disparity exactly; the
//! self-supervised score's ranking of random parameter sets against the true error; the
//! automatic search on a small pair.

// Test helpers unwrap like the tests themselves (clippy only exempts `#[test]` bodies).
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use opencv::core::Rect;
use opencv::imgcodecs;
use opencv::prelude::*;
use stereo_cv::color::colorize_disparity;
use stereo_cv::io::{read_image, read_pfm, FloatImage};
use stereo_cv::testdata::require;
use stereo_depth::eval::{read_disparity, ErrorRule};
use stereo_depth::params::Algorithm;
use stereo_depth::tune::score::{rank_study, ScoreFrame, SelfSupervised};
use stereo_depth::tune::space::Space;
use stereo_depth::tune::window::disparity_origin;
use stereo_depth::{DepthParams, Matcher};

/// The issue's bar for the rank correlation of the self-supervised score with the true error.
const MIN_SPEARMAN: f64 = 0.8;
/// Random parameter sets per pair (the issue's figure).
const RANK_SETS: usize = 30;

fn tool() -> Command {
    Command::new(env!("CARGO_BIN_EXE_stereo-depth"))
}

/// An X display for the window: the caller's `DISPLAY`, or an Xvfb started for the test
/// (and stopped when dropped).
struct Display {
    name: String,
    server: Option<Child>,
}

impl Drop for Display {
    fn drop(&mut self) {
        if let Some(child) = self.server.as_mut() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

fn display() -> Display {
    if let Some(d) = std::env::var_os("DISPLAY").filter(|d| !d.is_empty()) {
        return Display {
            name: d.to_string_lossy().into_owned(),
            server: None,
        };
    }
    // A display number of our own (from the process id), away from the usual :0.
    let n = 100 + std::process::id() % 800;
    let server = Command::new("Xvfb")
        .args([
            format!(":{n}").as_str(),
            "-screen",
            "0",
            "1600x1400x24",
            "-nolisten",
            "tcp",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| {
            panic!("no DISPLAY and Xvfb could not start ({e}): install it with `apt-get install -y xvfb`")
        });
    let socket = PathBuf::from(format!("/tmp/.X11-unix/X{n}"));
    for _ in 0..100 {
        if socket.exists() {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(socket.exists(), "Xvfb :{n} did not come up");
    Display {
        name: format!(":{n}"),
        server: Some(server),
    }
}

fn cones() -> Option<PathBuf> {
    require("stereo/middlebury2003-cones")
}

/// Run the window on cones with `script` (lines); returns the saved TOML, the shown
/// disparity and the screenshot paths.
fn run_window(dir: &Path, out: &Path, script: &str) -> (PathBuf, PathBuf, PathBuf) {
    let saved = out.join("tuned.toml");
    let shown = out.join("shown.pfm");
    let shot = out.join("screenshot.png");
    let script = format!(
        "{script}\nkey s\ndisparity {}\nscreenshot {}\nkey q\n",
        shown.display(),
        shot.display()
    );
    let script_path = out.join("script.txt");
    std::fs::write(&script_path, script).unwrap();
    let disp = display();
    let o = tool()
        .env("DISPLAY", &disp.name)
        .args(["tune", "--rectified", "--preset", "plain-sgbm", "--left"])
        .arg(dir.join("im2.png"))
        .arg("--right")
        .arg(dir.join("im6.png"))
        .arg("--gt")
        .arg(dir.join("disp2.png"))
        .arg("-o")
        .arg(&saved)
        .arg("--script")
        .arg(&script_path)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    (saved, shown, shot)
}

fn same_bits(a: &FloatImage, b: &FloatImage) -> bool {
    (a.width, a.height) == (b.width, b.height)
        && a.data
            .iter()
            .zip(&b.data)
            .all(|(x, y)| x.to_bits() == y.to_bits())
}

/// The saved file, loaded as `stereo-depth --params` loads it, gives bit for bit the
/// disparity the window showed, and the screenshot shows exactly its colouring.
fn check_reproduces(dir: &Path, saved: &Path, shown: &Path, shot: &Path) -> DepthParams {
    let params = DepthParams::load(saved).unwrap();
    let l = read_image(&dir.join("im2.png"), imgcodecs::IMREAD_COLOR).unwrap();
    let r = read_image(&dir.join("im6.png"), imgcodecs::IMREAD_COLOR).unwrap();
    let again = Matcher::new(&params).unwrap().compute_timed(&l, &r).unwrap().0;
    let displayed = read_pfm(shown).unwrap();
    assert!(
        same_bits(&again, &displayed),
        "the saved TOML does not reproduce the shown disparity"
    );
    let screenshot = read_image(shot, imgcodecs::IMREAD_COLOR).unwrap();
    let (x, y) = disparity_origin(l.cols(), l.rows());
    let panel = Mat::roi(&screenshot, Rect::new(x, y, l.cols(), l.rows()))
        .unwrap()
        .try_clone()
        .unwrap();
    let lo = params.matcher.min_disparity as f32;
    let colour = colorize_disparity(&again, lo, lo + params.matcher.num_disparities as f32, false).unwrap();
    let mut diff = Mat::default();
    opencv::core::absdiff(&panel, &colour, &mut diff).unwrap();
    let max = diff.data_bytes().unwrap().iter().copied().max().unwrap();
    assert_eq!(
        max, 0,
        "the screenshot's disparity panel differs from the saved set's colouring"
    );
    // The left view is shown as it is, apart from the mouse marker (at most 15 x 15 px).
    let left_panel = Mat::roi(&screenshot, Rect::new(0, 0, l.cols(), l.rows()))
        .unwrap()
        .try_clone()
        .unwrap();
    opencv::core::absdiff(&left_panel, &l, &mut diff).unwrap();
    let changed = diff
        .data_bytes()
        .unwrap()
        .chunks(3)
        .filter(|p| p.iter().any(|&c| c > 0))
        .count();
    assert!(
        changed <= 15 * 15,
        "left view: {changed} pixels differ from the image"
    );
    params
}

#[test]
fn issue_13_window_saves_a_set_that_reproduces_the_shown_sgbm_disparity() {
    let Some(dir) = cones() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let script = "set block_size 7\nset uniqueness_ratio 5\nset num_disparities 80\nset fill_holes 1\nkey d\nmouse 200 150";
    let (saved, shown, shot) = run_window(&dir, tmp.path(), script);
    let p = check_reproduces(&dir, &saved, &shown, &shot);
    assert_eq!(p.matcher.algorithm, Algorithm::Sgbm);
    assert_eq!(p.matcher.block_size, 7, "the trackbar moved the block size");
    assert_eq!(p.matcher.uniqueness_ratio, 5);
    assert_eq!(p.matcher.num_disparities, 80);
    assert!(p.post.fill_holes);
    let text = std::fs::read_to_string(&saved).unwrap();
    assert!(text.starts_with("# Set by hand"), "{text}");
}

#[test]
fn issue_13_window_switches_to_bm_with_legal_values_only() {
    let Some(dir) = cones() else { return };
    let tmp = tempfile::tempdir().unwrap();
    // 20 is not a legal BM block size (odd only) and 70 not a legal disparity count: the
    // trackbars can only reach the nearest legal values.
    let script = "key m\nset block_size 20\nset num_disparities 70\nset bm_texture_threshold 5";
    let (saved, shown, shot) = run_window(&dir, tmp.path(), script);
    let p = check_reproduces(&dir, &saved, &shown, &shot);
    assert_eq!(p.matcher.algorithm, Algorithm::Bm);
    assert_eq!(p.matcher.block_size % 2, 1, "block size {}", p.matcher.block_size);
    assert_eq!(p.matcher.num_disparities % 16, 0);
    assert_eq!(p.matcher.bm_texture_threshold, 5);
}

fn rank_case(dir: &Path, left: &str, right: &str, gt: &str, rule: ErrorRule) -> f64 {
    let l = read_image(&dir.join(left), imgcodecs::IMREAD_COLOR).unwrap();
    let r = read_image(&dir.join(right), imgcodecs::IMREAD_COLOR).unwrap();
    let gt = read_disparity(&dir.join(gt), None).unwrap();
    let frame = ScoreFrame::new(l, r, Some((gt, rule))).unwrap();
    let base = DepthParams::preset("plain-sgbm").unwrap();
    let space = Space::new(Algorithm::Sgbm, frame.width() as u32, &base);
    let s = rank_study(&[frame], &space, &base, SelfSupervised::default(), RANK_SETS, 7).unwrap();
    assert_eq!(s.gt_error_pct.len(), RANK_SETS);
    s.spearman
}

#[test]
fn issue_13_self_supervised_score_ranks_like_bad1_on_cones() {
    let Some(dir) = cones() else { return };
    let rho = rank_case(&dir, "im2.png", "im6.png", "disp2.png", ErrorRule::BAD1);
    assert!(rho >= MIN_SPEARMAN, "Spearman {rho:.3} < {MIN_SPEARMAN} on cones");
}

#[test]
fn issue_13_self_supervised_score_ranks_like_d1_on_kitti() {
    let Some(dir) = require("stereo/kitti2012-000070") else {
        return;
    };
    let rho = rank_case(
        &dir,
        "colored_0/000070_10.png",
        "colored_1/000070_10.png",
        "disp_occ/000070_10.png",
        ErrorRule::KITTI_D1,
    );
    assert!(
        rho >= MIN_SPEARMAN,
        "Spearman {rho:.3} < {MIN_SPEARMAN} on KITTI #70"
    );
}

#[test]
fn auto_search_lowers_the_error_and_writes_a_loadable_set() {
    let Some(dir) = cones() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("auto.toml");
    // A short search (one round, no restart) on the real pair with ground truth.
    let o = tool()
        .args([
            "tune",
            "--auto",
            "--rectified",
            "--preset",
            "plain-sgbm",
            "--rounds",
            "1",
            "--restarts",
            "0",
            "--left",
        ])
        .arg(dir.join("im2.png"))
        .arg("--right")
        .arg(dir.join("im6.png"))
        .arg("--gt")
        .arg(dir.join("disp2.png"))
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("round 1: best bad 1.0"), "{err}");
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.contains("bad 1.0 (%): "), "{text}");
    assert!(
        text.contains("# Restarts: 0 of --restarts 0 run")
            && text.contains("the best set came from the first descent"),
        "{text}"
    );
    let tuned = DepthParams::load(&out).unwrap();
    let l = read_image(&dir.join("im2.png"), imgcodecs::IMREAD_COLOR).unwrap();
    let r = read_image(&dir.join("im6.png"), imgcodecs::IMREAD_COLOR).unwrap();
    let gt = read_disparity(&dir.join("disp2.png"), None).unwrap();
    let err_of = |p: &DepthParams| {
        let d = Matcher::new(p).unwrap().compute_timed(&l, &r).unwrap().0;
        stereo_depth::eval::evaluate(&d, &gt, ErrorRule::BAD1)
            .unwrap()
            .error_all_pct
    };
    let start = err_of(&DepthParams::preset("plain-sgbm").unwrap());
    let after = err_of(&tuned);
    assert!(after < start - 5.0, "one round: {start:.2} % -> {after:.2} %");
}

#[test]
fn per_segment_gives_one_set_per_lighting_condition() {
    let Some(dir) = cones() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let seq = tmp.path().join("seq");
    std::fs::create_dir_all(&seq).unwrap();
    let l = read_image(&dir.join("im2.png"), imgcodecs::IMREAD_COLOR).unwrap();
    let r = read_image(&dir.join("im6.png"), imgcodecs::IMREAD_COLOR).unwrap();
    // Frames 0..=5 as recorded, 6..=11 at half the light.
    for i in 0..12 {
        let gain = if i < 6 { 1.0 } else { 0.5 };
        for (side, img) in [("left", &l), ("right", &r)] {
            let mut dim = Mat::default();
            img.convert_to(&mut dim, -1, gain, 0.0).unwrap();
            stereo_cv::io::write_image(&seq.join(format!("{side}_{i:02}.png")), &dim).unwrap();
        }
    }
    let out = tmp.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    let o = tool()
        .args([
            "tune",
            "--auto",
            "--per-segment",
            "--rectified",
            "--preset",
            "plain-sgbm",
        ])
        .args([
            "--frames",
            "2",
            "--rounds",
            "1",
            "--max-evals",
            "12",
            "--segment-min-frames",
            "3",
        ])
        .arg("--left")
        .arg(seq.join("left_*.png"))
        .arg("--right")
        .arg(seq.join("right_*.png"))
        .arg("-o")
        .arg(out.join("scope.toml"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("2 lighting segment(s)"), "{err}");
    for k in 1..=2 {
        DepthParams::load(&out.join(format!("scope-seg{k:02}.toml"))).unwrap();
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("scope-segments.json")).unwrap()).unwrap();
    let segs = report.as_array().unwrap();
    assert_eq!(segs.len(), 2);
    assert_eq!(
        (segs[0]["first_frame"].as_u64(), segs[0]["last_frame"].as_u64()),
        (Some(0), Some(5))
    );
    assert_eq!(
        (segs[1]["first_frame"].as_u64(), segs[1]["last_frame"].as_u64()),
        (Some(6), Some(11))
    );
    let scored: Vec<u64> = segs[1]["scored_frames"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|v| v.as_u64())
        .collect();
    assert!(
        scored.iter().all(|&f| (6..=11).contains(&f)) && scored.len() == 2,
        "{scored:?}"
    );
}
