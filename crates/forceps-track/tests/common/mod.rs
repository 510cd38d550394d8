//! Test helpers: the drawn side-by-side video ([`draw`]), running the binary, reading the CSV.
#![allow(dead_code, unused_imports, clippy::unwrap_used)]

pub mod draw;

use std::path::Path;
use std::process::Command;

pub use draw::*;

/// Run the binary; (exit success, stderr).
pub fn run_tool(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_forceps-track"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// One CSV row as a map column -> value (empty = None).
#[derive(Debug, Clone)]
pub struct CsvRow(pub Vec<(String, Option<String>)>);

impl CsvRow {
    pub fn f(&self, key: &str) -> Option<f64> {
        self.0
            .iter()
            .find(|(k, _)| k == key)
            .and_then(|(_, v)| v.as_ref())
            .and_then(|v| v.parse().ok())
    }
    pub fn s(&self, key: &str) -> String {
        self.0
            .iter()
            .find(|(k, _)| k == key)
            .and_then(|(_, v)| v.clone())
            .unwrap_or_default()
    }
}

/// The `notes` of the JSON summary next to a track CSV (what the columns mean in that run).
pub fn read_notes(csv: &Path) -> Vec<String> {
    let json = csv.with_extension("json");
    let text = std::fs::read_to_string(&json).unwrap_or_else(|e| panic!("{}: {e}", json.display()));
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["notes"]
        .as_array()
        .unwrap_or_else(|| panic!("{}: no notes array", json.display()))
        .iter()
        .map(|n| n.as_str().unwrap().to_owned())
        .collect()
}

/// Read the track CSV, which must be plain CSV (a header line, then rows, no comment lines,
/// every row as wide as the header), and the notes of its JSON summary ([`read_notes`]).
pub fn read_csv(path: &Path) -> (Vec<String>, Vec<CsvRow>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(str::to_owned).collect();
    assert_eq!(
        header[0],
        "frame",
        "plain CSV starts with its header: {}",
        path.display()
    );
    let lines: Vec<&str> = lines.collect();
    for l in &lines {
        assert!(!l.starts_with('#'), "comment line in {}: {l}", path.display());
        assert_eq!(
            l.split(',').count(),
            header.len(),
            "row width in {}: {l}",
            path.display()
        );
    }
    let comments = read_notes(path);
    let lines = lines.into_iter();
    let rows = lines
        .map(|l| {
            CsvRow(
                header
                    .iter()
                    .cloned()
                    .zip(l.split(',').map(|v| (!v.is_empty()).then(|| v.to_owned())))
                    .collect(),
            )
        })
        .collect();
    (comments, rows)
}

/// Median of a non-empty list.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Run the tool on the drawn video `v` from its first box, with its focal length and
/// baseline and `extra` arguments, writing `csv`, and read the CSV (notes and rows).
pub fn track_drawn(v: &DrawnVideo, csv: &Path, extra: &[&str]) -> (Vec<String>, Vec<CsvRow>) {
    let f = format!("{}", v.focal_px);
    let b = format!("{BASELINE_MM}");
    let mut args = vec![
        "--video",
        v.video.to_str().unwrap(),
        "--layout",
        v.layout.to_str().unwrap(),
        "--bbox",
        &v.bbox,
        "--focal-px",
        &f,
        "--baseline-mm",
        &b,
        "-o",
        csv.to_str().unwrap(),
        "-q",
    ];
    args.extend_from_slice(extra);
    let (ok, err) = run_tool(&args);
    assert!(ok, "{err}");
    read_csv(csv)
}

/// Render `scene` (seed `seed`) into `dir` with stereo-synth, run the tool on it with the
/// first box the size of the first frame's jaw box, centred on `centre(first frame's truth)`
/// (view pixel centres), and read its CSV: the truth and the rows, one per frame.
pub fn track_rendered_video(
    dir: &Path,
    scene: &stereo_synth::video::VideoScene,
    seed: u64,
    centre: impl Fn(&stereo_synth::video::FrameTruth) -> (f64, f64),
) -> (Vec<stereo_synth::video::FrameTruth>, Vec<CsvRow>) {
    track_rendered_video_boxed(dir, scene, seed, centre, 1.0)
}

/// Run the tool on the render in `dir` from the first box `bbox` (`x,y,w,h`), with `extra`
/// arguments, writing `dir/NAME.csv` (and `NAME.json`), and read the CSV's rows.
pub fn track_render(dir: &Path, bbox: &str, name: &str, extra: &[&str]) -> Vec<CsvRow> {
    let csv = dir.join(format!("{name}.csv"));
    let p = |n: &str| dir.join(n).to_str().unwrap().to_owned();
    let (video, layout, calib) = (p("video.mp4"), p("layout.toml"), p("calib.toml"));
    let mut args = vec![
        "--video",
        &video,
        "--layout",
        &layout,
        "--calib",
        &calib,
        "--bbox",
        bbox,
        "-o",
        csv.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    let (ok, err) = run_tool(&args);
    assert!(ok, "{err}");
    read_csv(&csv).1
}

/// [`track_rendered_video`] with the first box `box_factor` times the jaw box's size.
pub fn track_rendered_video_boxed(
    dir: &Path,
    scene: &stereo_synth::video::VideoScene,
    seed: u64,
    centre: impl Fn(&stereo_synth::video::FrameTruth) -> (f64, f64),
    box_factor: f64,
) -> (Vec<stereo_synth::video::FrameTruth>, Vec<CsvRow>) {
    let truth = stereo_synth::video::write_video(dir, scene, seed).unwrap();
    let t0 = &truth[0];
    let [_, _, w, h] = t0.jaw_box;
    let (w, h) = (
        (f64::from(w) * box_factor).round() as i32,
        (f64::from(h) * box_factor).round() as i32,
    );
    let (cu, cv) = centre(t0);
    let bx = (cu + 0.5 - f64::from(w) / 2.0).round() as i32;
    let by = (cv + 0.5 - f64::from(h) / 2.0).round() as i32;
    let bbox = format!("{bx},{by},{w},{h}");
    let rows = track_render(dir, &bbox, "track", &[]);
    assert_eq!(rows.len(), truth.len());
    (truth, rows)
}

/// Track the render in `dir` again from the box `track_rendered_video` used (the first jaw
/// box centred on the first true tip), with the shipped parameter set's `line` (its start,
/// `\nkey = value `) replaced by `replacement`; writes `dir/NAME.csv` and returns its rows.
pub fn track_with_shipped_line(
    dir: &Path,
    truth: &[stereo_synth::video::FrameTruth],
    line: &str,
    replacement: &str,
    name: &str,
) -> Vec<CsvRow> {
    let b = stereo_synth::video::initial_box(&truth[0]);
    let bbox = format!("{},{},{},{}", b[0], b[1], b[2], b[3]);
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/forceps-default.toml");
    let text = std::fs::read_to_string(&shipped).unwrap();
    assert!(text.contains(line), "the shipped key moved: {line:?}");
    let params = dir.join(format!("{name}.toml"));
    std::fs::write(&params, text.replace(line, replacement)).unwrap();
    track_render(dir, &bbox, name, &["--track-params", params.to_str().unwrap()])
}

/// The first letter of each row's status (`-` for none): `itttsllr...`.
pub fn statuses(rows: &[CsvRow]) -> String {
    rows.iter()
        .map(|r| r.s("status").chars().next().unwrap_or('-'))
        .collect()
}

/// A grasper with bright metal and the nuisances that `bench/sweep.py` draws for seed 1 (an
/// exposure swing, highlights, a second instrument crossing in front), to be rendered with
/// seed 1: `frames` frames at `scale` of the full size.
pub fn grasper_crossed_as_seed_1(frames: usize, scale: f64) -> stereo_synth::video::VideoScene {
    stereo_synth::video::VideoScene {
        frames,
        scale,
        instrument: stereo_synth::forceps::InstrumentKind::Grasper,
        finish: stereo_synth::forceps::ShaftFinish::BrightMetal,
        nuisances: stereo_synth::video::Nuisances {
            exposure_swing: 0.263,
            specular_gain: 1.801,
            crossings: 1.0,
            ..stereo_synth::video::Nuisances::default()
        },
        ..stereo_synth::video::VideoScene::default()
    }
}

/// Share of the `rows` whose tip is within `near_px` of the rendered truth's tip.
pub fn near_share(rows: &[CsvRow], truth: &[stereo_synth::video::FrameTruth], near_px: f64) -> f64 {
    assert_eq!(rows.len(), truth.len());
    let near = rows
        .iter()
        .zip(truth)
        .filter(|(r, t)| match (r.f("tip_x"), r.f("tip_y")) {
            (Some(u), Some(v)) => (u - t.tip_px.x).hypot(v - t.tip_px.y) <= near_px,
            _ => false,
        })
        .count();
    near as f64 / rows.len() as f64
}

/// A count `key` of the JSON summary of the run that wrote `dir/NAME.csv`.
pub fn summary_count(dir: &Path, name: &str, key: &str) -> u64 {
    let text = std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap();
    let summary: serde_json::Value = serde_json::from_str(&text).unwrap();
    summary[key]
        .as_u64()
        .unwrap_or_else(|| panic!("{name}.json has no count {key}"))
}
