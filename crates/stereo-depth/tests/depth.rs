//! Whole-tool tests: accuracy targets on the shared real pairs, parameter validation,
//! evaluation counts, output conventions, point clouds, and the whole path on a synthetic
//! unrectified pair.

// Test helpers unwrap like the tests themselves (clippy only exempts `#[test]` bodies).
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use camera_model::nalgebra::Point2;
use opencv::core::{Mat, Scalar, CV_16UC1, CV_8UC1};
use opencv::imgcodecs;
use opencv::prelude::*;
use stereo_cv::io::{read_image, read_pfm, write_image, write_pfm, FloatImage};
use stereo_cv::testdata::require;
use stereo_depth::eval::{evaluate, read_disparity, ErrorRule};
use stereo_depth::geometry::DepthGeometry;
use stereo_depth::{DepthError, DepthParams, Matcher};

/// Targets of the issue (all pixels with ground truth, invalid counts as error).
const CONES_BAD1_MAX_PCT: f64 = 13.0;
const KITTI_D1_MAX_PCT: f64 = 10.0;

fn tool() -> Command {
    Command::new(env!("CARGO_BIN_EXE_stereo-depth"))
}

fn run(cmd: &mut Command) -> Output {
    cmd.output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn cones() -> Option<PathBuf> {
    require("stereo/middlebury2003-cones")
}

fn preset_error(preset: &str, left: &Path, right: &Path, gt: &Path, nd: i32, rule: ErrorRule) -> f64 {
    let p = DepthParams::preset_with_overrides(preset, &[format!("matcher.num_disparities={nd}")]).unwrap();
    let mut m = Matcher::new(&p).unwrap();
    let l = read_image(left, imgcodecs::IMREAD_COLOR).unwrap();
    let r = read_image(right, imgcodecs::IMREAD_COLOR).unwrap();
    let d = FloatImage::from_mat(&m.compute(&l, &r).unwrap()).unwrap();
    let gt = read_disparity(gt, None).unwrap();
    evaluate(&d, &gt, rule).unwrap().error_all_pct
}

#[test]
fn cones_middlebury_preset_reaches_bad1_target() {
    let Some(dir) = cones() else { return };
    let (l, r, gt) = (dir.join("im2.png"), dir.join("im6.png"), dir.join("disp2.png"));
    let ours = preset_error("middlebury", &l, &r, &gt, 64, ErrorRule::BAD1);
    let plain = preset_error("plain-sgbm", &l, &r, &gt, 64, ErrorRule::BAD1);
    assert!(
        ours <= CONES_BAD1_MAX_PCT,
        "cones bad 1.0 {ours:.2} % > {CONES_BAD1_MAX_PCT} %"
    );
    assert!(
        ours < plain,
        "ours {ours:.2} % is not better than plain SGBM {plain:.2} %"
    );
}

#[test]
fn kitti_preset_reaches_d1_target() {
    let Some(dir) = require("stereo/kitti2012-000070") else {
        return;
    };
    let ours = preset_error(
        "kitti",
        &dir.join("colored_0/000070_10.png"),
        &dir.join("colored_1/000070_10.png"),
        &dir.join("disp_occ/000070_10.png"),
        128,
        ErrorRule::KITTI_D1,
    );
    assert!(
        ours <= KITTI_D1_MAX_PCT,
        "KITTI D1 {ours:.2} % > {KITTI_D1_MAX_PCT} %"
    );
}

fn param_error(overrides: &[&str]) -> String {
    let ov: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    DepthParams::preset_with_overrides("default", &ov)
        .unwrap_err()
        .to_string()
}

#[test]
fn invalid_parameters_name_key_value_and_rule() {
    let e = param_error(&["matcher.block_size=4"]);
    assert!(
        e.contains("matcher.block_size") && e.contains('4') && e.contains("odd"),
        "{e}"
    );
    let e = param_error(&["matcher.num_disparities=40"]);
    assert!(
        e.contains("matcher.num_disparities") && e.contains("40") && e.contains("multiple of 16"),
        "{e}"
    );
    let e = param_error(&["matcher.num_disparities=0"]);
    assert!(e.contains("positive"), "{e}");
    let e = param_error(&["matcher.p1=100", "matcher.p2=100"]);
    assert!(
        e.contains("matcher.p2") && e.contains("100") && e.contains("greater than p1"),
        "{e}"
    );
    let e = param_error(&["post.median_size=4"]);
    assert!(e.contains("post.median_size") && e.contains("3 or 5"), "{e}");
    let e = param_error(&["post.plane_fill_segment_k=0"]);
    assert!(
        e.contains("post.plane_fill_segment_k") && e.contains("> 0"),
        "{e}"
    );
    let e = param_error(&["post.plane_fill_min_segment_px=0"]);
    assert!(
        e.contains("post.plane_fill_min_segment_px") && e.contains(">= 1"),
        "{e}"
    );
    let text = DepthParams::preset("default")
        .unwrap()
        .to_toml_string()
        .replace("[post]", "[post]\nmedian_sise = 3");
    let e = DepthParams::from_toml(&text, "my.toml", &[])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("my.toml")
            && e.contains("unknown key `post.median_sise`")
            && e.contains("did you mean `median_size`?"),
        "{e}"
    );
    assert!(matches!(
        DepthParams::preset("nope"),
        Err(DepthError::UnknownPreset { .. })
    ));
}

#[test]
fn parameter_file_errors_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mine.toml");
    std::fs::write(&path, "[matcher]\nblock_size = 5\n").unwrap();
    let e = DepthParams::load(&path).unwrap_err().to_string();
    assert!(e.contains("mine.toml") && e.contains("missing field"), "{e}");
    // Every shipped preset file loads from disk as well as compiled in.
    for name in stereo_depth::params::preset_names() {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../configs/{name}.toml"));
        assert_eq!(
            DepthParams::load(&file).unwrap(),
            DepthParams::preset(name).unwrap()
        );
    }
}

#[test]
fn eval_counts_a_hand_made_disparity() {
    // 4x2 ground truth, one pixel unknown; estimate: exact, 0.5 off, 2 off, invalid, ...
    let dir = tempfile::tempdir().unwrap();
    let inf = f32::INFINITY;
    let gt = FloatImage {
        width: 4,
        height: 2,
        data: vec![10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, inf],
    };
    let est = FloatImage {
        width: 4,
        height: 2,
        data: vec![10.0, 20.5, 32.0, inf, 50.0, 64.0, 70.0, 5.0],
    };
    write_pfm(&dir.path().join("gt.pfm"), &gt).unwrap();
    write_pfm(&dir.path().join("est.pfm"), &est).unwrap();
    let gt = read_disparity(&dir.path().join("gt.pfm"), None).unwrap();
    let est = read_disparity(&dir.path().join("est.pfm"), None).unwrap();
    let r = evaluate(&est, &gt, ErrorRule::BAD1).unwrap();
    assert_eq!(r.pixels_with_gt, 7);
    assert_eq!(r.covered_pixels, 6);
    assert_eq!(r.bad_pixels_all, 3, "2 px off, 4 px off, and the invalid one");
    assert!((r.error_all_pct - 300.0 / 7.0).abs() < 1e-9);
    assert!((r.error_covered_pct - 200.0 / 6.0).abs() < 1e-9);
    assert!((r.mae_px - 6.5 / 6.0).abs() < 1e-9);
    assert!((r.rms_px - (20.25f64 / 6.0).sqrt()).abs() < 1e-9);
    let kitti = evaluate(&est, &gt, ErrorRule::KITTI_D1).unwrap();
    assert_eq!(
        kitti.bad_pixels_all, 2,
        "4 px off at gt 60 is above 3 px and 5 %; plus the invalid one"
    );

    // The same through the command line, with the KITTI uint16 and Middlebury x4 PNGs.
    let mut g16 = Mat::new_rows_cols_with_default(2, 4, CV_16UC1, Scalar::all(0.0)).unwrap();
    let mut e8 = Mat::new_rows_cols_with_default(2, 4, CV_8UC1, Scalar::all(0.0)).unwrap();
    for (i, (&g, &e)) in gt.data.iter().zip(&est.data).enumerate() {
        let (u, v) = ((i % 4) as i32, (i / 4) as i32);
        *g16.at_2d_mut::<u16>(v, u).unwrap() = if g.is_finite() { (g * 256.0) as u16 } else { 0 };
        *e8.at_2d_mut::<u8>(v, u).unwrap() = if e.is_finite() {
            (e * 4.0).min(255.0) as u8
        } else {
            0
        };
    }
    write_image(&dir.path().join("gt16.png"), &g16).unwrap();
    write_image(&dir.path().join("est8.png"), &e8).unwrap();
    let o = run(tool()
        .args(["eval", "--disparity"])
        .arg(dir.path().join("est8.png"))
        .arg("--gt")
        .arg(dir.path().join("gt16.png")));
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["pixels_with_gt"], 7);
    // 8 bits hold at most 63.75 px: 64 and 70 both clamp to it (bad), 32 is 2 px off, one invalid.
    assert_eq!(j["bad_pixels_all"], 4);
}

#[test]
fn outputs_follow_the_pfm_and_kitti_png_conventions_and_ply_has_only_valid_points() {
    let Some(dir) = cones() else { return };
    let out = tempfile::tempdir().unwrap();
    // plain SGBM leaves invalid pixels, so the invalid encodings are exercised.
    let o = run(tool()
        .arg("--left")
        .arg(dir.join("im2.png"))
        .arg("--right")
        .arg(dir.join("im6.png"))
        .args([
            "--rectified",
            "--focal-px",
            "700",
            "--baseline-mm",
            "160",
            "--preset",
            "plain-sgbm",
            "--ply",
            "-o",
        ])
        .arg(out.path()));
    assert!(o.status.success(), "{}", stderr(&o));
    let pfm = read_pfm(&out.path().join("disparity.pfm")).unwrap();
    let png = read_image(&out.path().join("disparity.png"), imgcodecs::IMREAD_UNCHANGED).unwrap();
    assert_eq!(png.depth(), opencv::core::CV_16U);
    let png = png.data_typed::<u16>().unwrap().to_vec();
    let mut invalid = 0;
    for (&d, &p) in pfm.data.iter().zip(&png) {
        if d.is_finite() {
            assert_eq!(p, (d * 256.0).round() as u16);
        } else {
            assert!(d == f32::INFINITY, "invalid must be +inf, got {d}");
            assert_eq!(p, 0);
            invalid += 1;
        }
    }
    assert!(invalid > 1000, "plain SGBM should leave holes ({invalid})");
    // Depth: f * B / d.
    let depth = read_pfm(&out.path().join("depth.pfm")).unwrap();
    for (&d, &z) in pfm.data.iter().zip(&depth.data) {
        if d.is_finite() && d > 0.0 {
            assert!((f64::from(z) - 700.0 * 160.0 / f64::from(d)).abs() < 1e-3 * f64::from(z));
        } else {
            assert!(z.is_infinite());
        }
    }
    // PLY: header count = valid pixels with a positive disparity; body size matches.
    let ply = std::fs::read(out.path().join("cloud.ply")).unwrap();
    let end = ply.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let header = String::from_utf8_lossy(&ply[..end]);
    let n: usize = header
        .lines()
        .find_map(|l| l.strip_prefix("element vertex "))
        .unwrap()
        .parse()
        .unwrap();
    let valid = pfm.data.iter().filter(|d| d.is_finite() && **d > 0.0).count();
    assert_eq!(n, valid);
    assert_eq!(ply.len() - end, n * 15, "3 floats + 3 bytes per point");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.path().join("summary.json")).unwrap()).unwrap();
    let density = summary["density_pct"].as_f64().unwrap();
    assert!((density - 100.0 * (pfm.data.len() - invalid) as f64 / pfm.data.len() as f64).abs() < 1e-6);
    assert!(out.path().join("disparity_color.png").is_file());
}

#[test]
fn known_disparity_gives_known_depth() {
    let g = DepthGeometry::from_pinhole(700.0, 120.0, 320.0, 240.0, 0.0);
    assert!((g.depth_mm(8.0).unwrap() - 700.0 * 120.0 / 8.0).abs() < 1e-9);
    assert!(g.depth_mm(0.0).is_none() && g.depth_mm(f32::INFINITY).is_none());
    // Q agrees with triangulation and back-projects through the principal point model.
    let d = FloatImage {
        width: 1,
        height: 1,
        data: vec![8.0],
    };
    let q = camera_model::reproject_with_q(&g.q, Point2::new(420.0, 240.0), 8.0).unwrap();
    assert!((q.z - 10500.0).abs() < 1e-6);
    assert!((q.x - 100.0 * 10500.0 / 700.0).abs() < 1e-6);
    assert_eq!(g.points(&d).len(), 1);
}

#[test]
fn missing_input_fails_with_its_name_and_writes_nothing() {
    let out = tempfile::tempdir().unwrap();
    let target = out.path().join("o");
    let o = run(tool()
        .args([
            "--left",
            "no/such/left.png",
            "--right",
            "no/such/right.png",
            "--rectified",
            "-o",
        ])
        .arg(&target));
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("left.png") && !e.contains("panicked"), "{e}");
    assert!(!target.join("disparity.pfm").exists());
    let o = run(tool()
        .args([
            "--left",
            "a.png",
            "--right",
            "b.png",
            "--preset",
            "default",
            "--block-size",
            "4",
            "--rectified",
            "-o",
        ])
        .arg(&target));
    assert!(!o.status.success());
    assert!(stderr(&o).contains("matcher.block_size"), "{}", stderr(&o));
}

/// Relative depth errors, on textured, non-occluded pixels away from depth edges, of the
/// whole path (rectify with the true calibration, match, depth) on a rendered raw pair.
fn synthetic_depth_errors(extra: &[&str]) -> (usize, f64, f64) {
    use stereo_synth::pair::{render_pair, PairScene};
    let scene = PairScene {
        width: 480,
        height: 360,
        focal_px: 420.0,
        baseline_mm: 60.0,
        min_disparity_px: 24.0,
        max_disparity_px: 80.0,
        objects: 5,
        supersample: 2,
        unrectified: true,
        ..PairScene::default()
    };
    let pair = render_pair(&scene, 7).unwrap();
    let dir = tempfile::tempdir().unwrap();
    write_image(&dir.path().join("left.png"), &pair.left).unwrap();
    write_image(&dir.path().join("right.png"), &pair.right).unwrap();
    std::fs::write(dir.path().join("calib.toml"), pair.calibration.to_toml_string()).unwrap();
    let out = dir.path().join("out");
    let o = run(tool()
        .arg("--left")
        .arg(dir.path().join("left.png"))
        .arg("--right")
        .arg(dir.path().join("right.png"))
        .arg("--calib")
        .arg(dir.path().join("calib.toml"))
        .args(["--num-disparities", "96"])
        .args(extra)
        .arg("-o")
        .arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    let depth = read_pfm(&out.join("depth.pfm")).unwrap();
    // Map each rectified left pixel back into the raw left image and compare with the truth there.
    let rig = &pair.calibration.rig;
    let rect = stereo_cv::rectify::stereo_rectify(rig, 0.0).unwrap();
    let (w, h) = (scene.width as usize, scene.height as usize);
    let truth = &pair.depth_mm;
    let mut rel = Vec::new();
    for v in 0..depth.height {
        for u in 0..depth.width {
            let z = f64::from(depth.get(u, v));
            if !z.is_finite() {
                continue;
            }
            let f = rect.focal_px();
            let (cx, cy) = (rect.p_left[(0, 2)], rect.p_left[(1, 2)]);
            let x_rect =
                camera_model::nalgebra::Point3::new((u as f64 - cx) * z / f, (v as f64 - cy) * z / f, z);
            let x_left = rect.r_rect_left.transpose() * x_rect.coords;
            let Ok(px) = rig.left.project(&x_left.into()) else {
                continue;
            };
            let (ur, vr) = (px.x.round(), px.y.round());
            if ur < 1.0 || vr < 1.0 || ur >= (w - 1) as f64 || vr >= (h - 1) as f64 {
                continue;
            }
            let (ur, vr) = (ur as usize, vr as usize);
            let i = vr * w + ur;
            if pair.textured[i] != 255 || pair.occlusion[i] != 0 {
                continue;
            }
            // Away from depth edges: the 3x3 truth neighbourhood is one surface.
            let zt = f64::from(truth.get(ur, vr));
            let smooth = (0..3).all(|a| {
                (0..3).all(|b| (f64::from(truth.get(ur + a - 1, vr + b - 1)) - zt).abs() < 0.02 * zt)
            });
            if !smooth {
                continue;
            }
            rel.push((x_left.z - zt).abs() / zt);
        }
    }
    rel.sort_by(f64::total_cmp);
    let within = rel.iter().filter(|&&r| r <= 0.01).count() as f64 / rel.len().max(1) as f64;
    let median = rel.get(rel.len() / 2).copied().unwrap_or(f64::INFINITY);
    eprintln!(
        "synthetic whole path {extra:?}: {} px, {:.1} % within 1 %, median {:.3} %",
        rel.len(),
        100.0 * within,
        100.0 * median
    );
    (rel.len(), within, median)
}

#[test]
fn whole_path_on_a_synthetic_unrectified_pair_is_within_one_percent() {
    let (n, within, median) = synthetic_depth_errors(&[]);
    assert!(n > 480 * 360 / 4, "too few comparable pixels: {n}");
    assert!(
        median < 0.01,
        "median relative depth error {:.3} %",
        100.0 * median
    );
    assert!(
        within > 0.9,
        "only {:.1} % of textured pixels within 1 %",
        100.0 * within
    );
}

#[test]
fn subpixel_refinement_tightens_depth_on_textured_synthetic_surfaces() {
    let (_, _, plain) = synthetic_depth_errors(&[]);
    let (_, within, refined) = synthetic_depth_errors(&["--set", "post.subpixel_refine=true"]);
    assert!(within > 0.9);
    assert!(
        refined < 0.5 * plain,
        "median {:.3} % refined vs {:.3} % without",
        100.0 * refined,
        100.0 * plain
    );
}

#[test]
fn default_and_fast_presets_beat_plain_sgbm_on_both_pairs() {
    let (Some(c), Some(k)) = (cones(), require("stereo/kitti2012-000070")) else {
        return;
    };
    let cases = [
        (
            c.join("im2.png"),
            c.join("im6.png"),
            c.join("disp2.png"),
            64,
            ErrorRule::BAD1,
        ),
        (
            k.join("colored_0/000070_10.png"),
            k.join("colored_1/000070_10.png"),
            k.join("disp_occ/000070_10.png"),
            128,
            ErrorRule::KITTI_D1,
        ),
    ];
    for (l, r, gt, nd, rule) in &cases {
        let plain = preset_error("plain-sgbm", l, r, gt, *nd, *rule);
        for preset in ["default", "fast"] {
            let ours = preset_error(preset, l, r, gt, *nd, *rule);
            assert!(
                ours < plain,
                "{preset} on {}: {ours:.2} % vs plain {plain:.2} %",
                l.display()
            );
        }
    }
}

/// Issue 13: the holes the left-right check leaves are filled better by each segment's plane
/// than by the row fill alone, on both real pairs (KITTI: car paint, road; cones: the
/// slanted cones and wall).
#[test]
fn issue_13_plane_fill_beats_the_row_fill_on_both_pairs() {
    let (Some(c), Some(k)) = (cones(), require("stereo/kitti2012-000070")) else {
        return;
    };
    let cases = [
        (
            "middlebury",
            c.join("im2.png"),
            c.join("im6.png"),
            c.join("disp2.png"),
            ErrorRule::BAD1,
        ),
        (
            "kitti",
            k.join("colored_0/000070_10.png"),
            k.join("colored_1/000070_10.png"),
            k.join("disp_occ/000070_10.png"),
            ErrorRule::KITTI_D1,
        ),
    ];
    for (preset, l, r, gt, rule) in &cases {
        let l = read_image(l, imgcodecs::IMREAD_COLOR).unwrap();
        let r = read_image(r, imgcodecs::IMREAD_COLOR).unwrap();
        let gt = read_disparity(gt, None).unwrap();
        let error = |plane: bool| {
            let p = DepthParams::preset_with_overrides(
                preset,
                &[
                    "post.wls=false".into(),
                    "post.lr_check=true".into(),
                    format!("post.plane_fill={plane}"),
                ],
            )
            .unwrap();
            let d = FloatImage::from_mat(&Matcher::new(&p).unwrap().compute(&l, &r).unwrap()).unwrap();
            assert!(d.data.iter().all(|x| x.is_finite()), "{preset}: not dense");
            evaluate(&d, &gt, *rule).unwrap().error_all_pct
        };
        let (rows, planes) = (error(false), error(true));
        assert!(
            planes < rows - 0.2,
            "{preset}: plane fill {planes:.2} % vs row fill {rows:.2} %"
        );
    }
}

/// The plane fill is a key of the parameter set like any other: `--set` turns it on, the
/// output folder's `params.toml` says so, and matching again with that file gives the same
/// disparity bit for bit (the fit is seeded).
#[test]
fn issue_13_plane_fill_set_on_the_command_line_reproduces_from_params_toml() {
    let Some(dir) = cones() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let pair = |cmd: &mut Command| {
        cmd.arg("--left")
            .arg(dir.join("im2.png"))
            .arg("--right")
            .arg(dir.join("im6.png"))
            .args(["--rectified", "-q"]);
    };
    let mut first = tool();
    pair(&mut first);
    first.args([
        "--preset",
        "middlebury",
        "--set",
        "post.lr_check=true",
        "--set",
        "wls=false",
        "--set",
        "post.plane_fill=true",
        "--set",
        "post.plane_fill_segment_k=200",
        "-o",
    ]);
    let o = run(first.arg(&a));
    assert!(o.status.success(), "{}", stderr(&o));
    let saved = DepthParams::load(&a.join("params.toml")).unwrap();
    assert!(saved.post.plane_fill);
    assert_eq!(saved.post.plane_fill_segment_k, 200.0);
    let mut again = tool();
    pair(&mut again);
    let o = run(again.arg("--params").arg(a.join("params.toml")).arg("-o").arg(&b));
    assert!(o.status.success(), "{}", stderr(&o));
    let (da, db) = (
        read_pfm(&a.join("disparity.pfm")).unwrap(),
        read_pfm(&b.join("disparity.pfm")).unwrap(),
    );
    assert!(da
        .data
        .iter()
        .zip(&db.data)
        .all(|(x, y)| x.to_bits() == y.to_bits()));
}

#[test]
fn matcher_can_move_between_threads() {
    fn is_send<T: Send>() {}
    is_send::<Matcher>();
}

/// The automatic search reuses a raw match between sets that differ only in their
/// post-processing: the result must be the one a fresh match gives, bit for bit, also when
/// a switch that changes what is matched (WLS: the right view and the guide) moves.
#[test]
fn a_cached_raw_match_gives_the_disparity_of_a_fresh_one() {
    use stereo_depth::matcher::RawCache;
    let Some(dir) = cones() else { return };
    let l = read_image(&dir.join("im2.png"), imgcodecs::IMREAD_COLOR).unwrap();
    let r = read_image(&dir.join("im6.png"), imgcodecs::IMREAD_COLOR).unwrap();
    let base = DepthParams::preset("middlebury").unwrap();
    let with = |edit: &dyn Fn(&mut DepthParams)| {
        let mut p = base.clone();
        edit(&mut p);
        p
    };
    let sets = [
        with(&|_| {}),
        with(&|p| p.post.wls_lambda = 500.0),
        with(&|p| p.post.median_size = 3),
        with(&|p| p.post.wls = false),
        with(&|p| {
            p.post.wls = false;
            p.post.lr_check = true;
        }),
        with(&|p| p.post.plane_fill = true),
        with(&|p| p.matcher.uniqueness_ratio = 3),
        with(&|_| {}),
    ];
    let mut cache = RawCache::default();
    for (i, p) in sets.iter().enumerate() {
        let fresh = Matcher::new(p).unwrap().compute_timed(&l, &r).unwrap().0;
        let cached = Matcher::new(p)
            .unwrap()
            .compute_cached(&l, &r, &mut cache)
            .unwrap()
            .0;
        assert!(
            fresh
                .data
                .iter()
                .zip(&cached.data)
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "set {i}: the cached match differs"
        );
    }
    // Sets 1, 2, 5 and 7 reuse an earlier match; 3 (no guide), 4 (no guide, right view) and
    // 6 (another matcher) match anew.
    assert_eq!(cache.hits, 4);
}
