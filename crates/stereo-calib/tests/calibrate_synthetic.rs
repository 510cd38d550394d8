//! Rendered chessboard sets with exact truth (from `stereo-synth`): the calibration
//! recovers the cameras and the rig, and its reported uncertainty covers the truth.

// Tests may unwrap, helpers included (the workspace lint is for library code).
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use camera_model::{Calibration, StereoRig};
use stereo_calib::calibrate::report::Report;
use stereo_calib::calibrate::{calibrate, Board, Settings, Source};
use stereo_synth::chessboard::{render_chessboard, write_chessboard, ChessboardScene};

/// The issue's bounds for a rendered set.
const FOCAL_REL_TOL: f64 = 0.0005;
const BASELINE_REL_TOL: f64 = 0.0005;
const ROTATION_TOL_DEG: f64 = 0.02;
/// The committed set has only 12 views: its per-camera focal-length uncertainty is
/// ~0.17 % (one sigma, from calibrateCameraExtended), so fx/fy are held to 0.1 % there
/// and to the reported uncertainty (within 3 sigma); the 0.05 % bound is checked on a
/// 30-view render (about 25 s in the dev profile).
const FOCAL_REL_TOL_12_VIEWS: f64 = 0.001;
const SIGMA_BOUND: f64 = 3.0;
/// Circle grids: the rig rotation bound (see `circle_grid_sets_meet_the_chessboard_bounds`).
const CIRCLE_ROTATION_TOL_DEG: f64 = 0.03;

fn committed_set() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../calib-data/synthetic-9x6")
}

fn settings(dir: &Path) -> Settings {
    Settings::new(
        Source::Pairs {
            left: dir.join("left_*.png").display().to_string(),
            right: dir.join("right_*.png").display().to_string(),
        },
        Board::chessboard(9, 6, 25.0),
    )
}

struct Errors {
    focal_rel: [f64; 4],
    baseline_rel: f64,
    rotation_deg: f64,
}

fn errors(est: &StereoRig, truth: &StereoRig) -> Errors {
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    let (el, er, tl, tr) = (
        &est.left.intrinsics,
        &est.right.intrinsics,
        &truth.left.intrinsics,
        &truth.right.intrinsics,
    );
    let d = est.r_right_left * truth.r_right_left.transpose();
    let rotation_deg = ((d.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees();
    Errors {
        focal_rel: [
            rel(el.fx, tl.fx),
            rel(el.fy, tl.fy),
            rel(er.fx, tr.fx),
            rel(er.fy, tr.fy),
        ],
        baseline_rel: rel(est.baseline_mm(), truth.baseline_mm()),
        rotation_deg,
    }
}

fn within_sigma(report: &Report, truth: &StereoRig) {
    for (c, t) in [
        (&report.left, &truth.left.intrinsics),
        (&report.right, &truth.right.intrinsics),
    ] {
        for (est, sd, tv, name) in [
            (c.fx_px, c.std_fx_px, t.fx, "fx"),
            (c.fy_px, c.std_fy_px, t.fy, "fy"),
            (c.cx_px, c.std_cx_px, t.cx, "cx"),
            (c.cy_px, c.std_cy_px, t.cy, "cy"),
        ] {
            assert!(
                (est - tv).abs() <= SIGMA_BOUND * sd,
                "{name} {est} +- {sd} vs truth {tv}"
            );
        }
    }
}

#[test]
fn committed_synthetic_set_recovers_the_rig() {
    let dir = committed_set();
    let truth = Calibration::load(&dir.join("truth.toml")).unwrap().rig;
    let out = calibrate(&settings(&dir)).unwrap();
    let r = &out.report;
    assert_eq!(r.pairs_used, 12, "{:?}", r.rejected);
    // The report's JSON conventions (issue 14): tool, version, schema; shares in %.
    let json = serde_json::to_value(r).unwrap();
    assert_eq!(json["tool"], "stereo-calib");
    assert_eq!(json["schema"], 2);
    assert_eq!(json["board"]["target"], "chessboard");
    let cov = json["left"]["coverage_pct"].as_f64().unwrap();
    assert!(
        cov > 1.0 && cov <= 100.0,
        "coverage_pct {cov} must be a percentage"
    );
    let e = errors(&out.calibration.rig, &truth);
    assert!(
        e.baseline_rel <= BASELINE_REL_TOL,
        "baseline off by {:.4} %",
        100.0 * e.baseline_rel
    );
    assert!(
        e.rotation_deg <= ROTATION_TOL_DEG,
        "rotation off by {} deg",
        e.rotation_deg
    );
    for f in e.focal_rel {
        assert!(f <= FOCAL_REL_TOL_12_VIEWS, "focal off by {:.4} %", 100.0 * f);
    }
    within_sigma(r, &truth);
    // A noise-free render: the corners fit to a fraction of a pixel.
    assert!(
        r.rms_px < 0.1 && r.rectified_y_error_mean_px < 0.1,
        "{} {}",
        r.rms_px,
        r.rectified_y_error_mean_px
    );
}

#[test]
fn rendered_30_view_set_meets_the_issue_bounds() {
    let scene = ChessboardScene {
        views: 30,
        ..ChessboardScene::default()
    };
    let set = render_chessboard(&scene, 11).unwrap();
    let dir = tempfile::tempdir().unwrap();
    write_chessboard(dir.path(), &set).unwrap();
    let out = calibrate(&settings(dir.path())).unwrap();
    assert_eq!(out.report.pairs_used, 30, "{:?}", out.report.rejected);
    let e = errors(&out.calibration.rig, &set.rig);
    for f in e.focal_rel {
        assert!(f <= FOCAL_REL_TOL, "focal off by {:.4} %", 100.0 * f);
    }
    assert!(
        e.baseline_rel <= BASELINE_REL_TOL,
        "baseline off by {:.4} %",
        100.0 * e.baseline_rel
    );
    assert!(
        e.rotation_deg <= ROTATION_TOL_DEG,
        "rotation off by {} deg",
        e.rotation_deg
    );
    within_sigma(&out.report, &set.rig);
}

/// Issue 14: circle grids (`--target circles|acircles`), rendered with exact truth, held to
/// the chessboard's bounds on focal lengths and baseline (0.05 %) on 15 views at 4 samples
/// per pixel, one seed per kind (seed 8: the symmetric
/// grid was 0.15 % off there before the blob detector stopped merging neighbouring
/// circles). The sweep over 8 seeds of each kind, with and without the centroid
/// correction, is `cargo run --release -p stereo-calib --example circle_sweep`
/// (docs/stereo-calib.md has its figures). The rig rotation is held to
/// [`CIRCLE_ROTATION_TOL_DEG`]: the issue bounds focal lengths and baseline only, and the
/// symmetric grid's seed 8 is 0.021 degree off (the sweep's worst).
#[test]
fn circle_grid_sets_meet_the_chessboard_bounds() {
    use stereo_calib::calibrate::Target;
    use stereo_synth::chessboard::Pattern;
    for (pattern, target, cols, rows, s) in [
        (Pattern::Acircles, Target::Acircles, 4, 11, 15.0),
        (Pattern::Circles, Target::Circles, 7, 5, 20.0),
    ] {
        let seed = 8;
        let scene = ChessboardScene {
            pattern,
            cols,
            rows,
            square_mm: s,
            views: 15,
            supersample: 4,
            ..ChessboardScene::default()
        };
        let set = render_chessboard(&scene, seed).unwrap();
        let dir = tempfile::tempdir().unwrap();
        write_chessboard(dir.path(), &set).unwrap();
        let mut settings = settings(dir.path());
        settings.board = Board {
            target,
            ..Board::chessboard(cols, rows, s)
        };
        let out = calibrate(&settings).unwrap();
        let what = format!("{target:?} seed {seed}");
        assert!(out.report.pairs_used >= 10, "{what}: {:?}", out.report.rejected);
        // The correction ran, and is the size the perspective bias has on these views
        // (tenths of a pixel at most), and converged.
        let c = out.report.centroid_correction.clone().unwrap();
        assert!(
            c.median_px > 0.001 && c.max_px < 0.3 && c.last_change_px < 0.01,
            "{what}: {c:?}"
        );
        let e = errors(&out.calibration.rig, &set.rig);
        for f in e.focal_rel {
            assert!(f <= FOCAL_REL_TOL, "{what}: focal off by {:.4} %", 100.0 * f);
        }
        assert!(
            e.baseline_rel <= BASELINE_REL_TOL,
            "{what}: baseline off by {:.4} %",
            100.0 * e.baseline_rel
        );
        assert!(
            e.rotation_deg <= CIRCLE_ROTATION_TOL_DEG,
            "{what}: rotation off by {} deg",
            e.rotation_deg
        );
        eprintln!(
            "{what}: {} pairs, focal {:.3} % worst, baseline {:.3} %, rotation {:.4} deg, correction median {:.3} px, max {:.3} px",
            out.report.pairs_used,
            100.0 * e.focal_rel.iter().cloned().fold(0.0, f64::max),
            100.0 * e.baseline_rel,
            e.rotation_deg,
            c.median_px,
            c.max_px
        );
    }
}
