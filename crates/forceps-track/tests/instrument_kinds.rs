//! Issue 12 in CI: one short half-size video of every instrument kind of `stereo-synth
//! video` (a finish and nuisances per kind, chosen by rule, not by result), tracked with the
//! true calibration from a first box centred on the first true tip. The full sweep over 20
//! seeds per kind is `bench/sweep.py`; this test holds what the tool reaches on every kind:
//! the instrument's end point (`end_x, end_y`) on the rendered instrument mask and the tip
//! depth. The distribution it prints is the figure to read.

#![allow(clippy::unwrap_used)]

mod common;

use common::*;
use stereo_synth::forceps::{InstrumentKind, ShaftFinish};
use stereo_synth::video::{Nuisances, VideoRenderer, VideoScene};

const FRAMES: usize = 12;
const SCALE: f64 = 0.5;
/// "On the mask": the rounded end point within this many px of a mask pixel (half a pixel
/// of rounding and the matcher's one-pixel edge uncertainty at half size).
const ON_MASK_PX: i64 = 1;
/// Shares of frames that must hold, for every kind.
const MIN_END_ON_MASK: f64 = 0.8;
const MAX_MEDIAN_DEPTH_ERR: f64 = 0.05;

// Until the strips near the view's left edge were padded (geometry::Strip), the scissors'
// end point was on the mask in 42 % of frames here: the instrument reaches the view's left
// edge, where the matcher left the first search-range columns without a disparity.
#[test]
fn every_kind_is_followed_with_its_end_on_the_instrument_and_its_depth_right() {
    let mut report = Vec::new();
    for (i, kind) in InstrumentKind::ALL.into_iter().enumerate() {
        let dir = tempfile::tempdir().unwrap();
        let scene = VideoScene {
            frames: FRAMES,
            scale: SCALE,
            instrument: kind,
            // Every finish and every nuisance is met by some kind.
            finish: ShaftFinish::ALL[i % ShaftFinish::ALL.len()],
            nuisances: Nuisances {
                smoke: if i % 2 == 1 { 0.3 } else { 0.0 },
                blood_tint: if i % 3 == 2 { 0.5 } else { 0.0 },
                exposure_swing: if i % 2 == 0 { 0.2 } else { 0.0 },
                specular_gain: if i == 0 { 3.0 } else { 0.0 },
                motion_range: 0.0,
                ..Nuisances::default()
            },
            ..VideoScene::default()
        };
        let seed = 21 + i as u64;
        let truth = stereo_synth::video::write_video(dir.path(), &scene, seed).unwrap();
        let renderer = VideoRenderer::new(&scene, seed).unwrap();
        let b = stereo_synth::video::initial_box(&truth[0]);
        let csv = dir.path().join("track.csv");
        let p = |n: &str| dir.path().join(n).to_str().unwrap().to_owned();
        let (ok, err) = run_tool(&[
            "--video",
            &p("video.mp4"),
            "--layout",
            &p("layout.toml"),
            "--calib",
            &p("calib.toml"),
            "--bbox",
            &format!("{},{},{},{}", b[0], b[1], b[2], b[3]),
            "--no-plot",
            "-q",
            "-o",
            csv.to_str().unwrap(),
        ]);
        assert!(ok, "{kind:?}: {err}");
        let (_, rows) = read_csv(&csv);
        assert_eq!(rows.len(), FRAMES);
        let w = renderer.rig.left.size.width as i64;
        let (mut on, mut depth_err) = (0usize, Vec::new());
        for (r, t) in rows.iter().zip(&truth) {
            let mask = renderer.instrument_mask(t.frame).unwrap();
            let h = mask.len() as i64 / w;
            if let (Some(u), Some(v)) = (r.f("end_x"), r.f("end_y")) {
                let (u0, v0) = (u.round() as i64, v.round() as i64);
                let r = ON_MASK_PX;
                let hit = (-r..=r).any(|dv| {
                    (-r..=r).any(|du| {
                        let (x, y) = (u0 + du, v0 + dv);
                        x >= 0 && y >= 0 && x < w && y < h && mask[(y * w + x) as usize] > 0
                    })
                });
                on += usize::from(hit);
            }
            if let Some(z) = r.f("depth_mm") {
                depth_err.push((z - t.tip_mm.z).abs() / t.tip_mm.z);
            }
        }
        let on_frac = on as f64 / FRAMES as f64;
        let med = if depth_err.is_empty() {
            f64::INFINITY
        } else {
            median(depth_err)
        };
        report.push(format!(
            "{kind:?}: end on mask {:.0} %, median depth error {:.2} %",
            100.0 * on_frac,
            100.0 * med
        ));
        eprintln!("{}", report.last().unwrap());
    }
    let failing: Vec<_> = report
        .iter()
        .filter(|l| {
            let pct = |key: &str| -> f64 {
                let s = l.split(key).nth(1).unwrap().trim_start();
                s.split(' ').next().unwrap().parse().unwrap()
            };
            pct("end on mask") < 100.0 * MIN_END_ON_MASK || pct("depth error") > 100.0 * MAX_MEDIAN_DEPTH_ERR
        })
        .collect();
    assert!(
        failing.is_empty(),
        "below the bounds: {failing:#?}\nall: {report:#?}"
    );
}
