//! Issue 12, "no calibration needed": a side-by-side video whose right view is turned by 1
//! degree and raised by 6 px (a stereo head out of row alignment), tracked without
//! `--calib`. The tool measures the row error of the first frame, estimates a rectification
//! from the video, says so in `track.json`, and tracks and measures as on the aligned video;
//! `--no-rectify-estimate` takes the views as they are and says that too.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;

use common::*;
use opencv::core::{Mat, Rect, Scalar, Size, BORDER_REPLICATE};
use opencv::prelude::*;
use opencv::{imgproc, videoio};

const SCALE: f64 = 0.5;
const FRAMES: usize = 24;

/// The rendered video with its right view turned by `deg` about its centre and raised by
/// `up_px`, as `dir/tilted.mp4`; returns the truth and the renderer's focal length.
fn tilted_video(dir: &Path, deg: f64, up_px: f64) -> (Vec<stereo_synth::video::FrameTruth>, f64) {
    let scene = stereo_synth::video::VideoScene {
        frames: FRAMES,
        scale: SCALE,
        ..Default::default()
    };
    let renderer = stereo_synth::video::VideoRenderer::new(&scene, 7).unwrap();
    let r = renderer.layout.right;
    let (w, h) = (r.width as i32, r.height as i32);
    let (c, s) = (deg.to_radians().cos(), deg.to_radians().sin());
    let (cx, cy) = (f64::from(w) / 2.0, f64::from(h) / 2.0);
    let turn = Mat::from_slice_2d(&[
        [c, -s, cx - c * cx + s * cy],
        [s, c, cy - s * cx - c * cy - up_px],
        [0.0, 0.0, 1.0],
    ])
    .unwrap();
    let (fw, fh) = renderer.frame_size;
    let fourcc = videoio::VideoWriter::fourcc('m', 'p', '4', 'v').unwrap();
    let mut writer = videoio::VideoWriter::new(
        dir.join("tilted.mp4").to_str().unwrap(),
        fourcc,
        scene.fps,
        Size::new(fw as i32, fh as i32),
        true,
    )
    .unwrap();
    let mut truth = Vec::new();
    for i in 0..FRAMES {
        let mut f = renderer.render_frame(i).unwrap();
        let rect = Rect::new(r.x as i32, r.y as i32, w, h);
        let view = Mat::roi(&f.sbs, rect).unwrap().try_clone().unwrap();
        let mut turned = Mat::default();
        imgproc::warp_perspective(
            &view,
            &mut turned,
            &turn,
            Size::new(w, h),
            imgproc::INTER_LINEAR,
            BORDER_REPLICATE,
            Scalar::default(),
        )
        .unwrap();
        let mut target = Mat::roi_mut(&mut f.sbs, rect).unwrap();
        turned.copy_to(&mut target).unwrap();
        writer.write(&f.sbs).unwrap();
        truth.push(f.truth);
    }
    writer.release().unwrap();
    std::fs::write(dir.join("layout.toml"), renderer.layout.to_toml()).unwrap();
    let fx = renderer.calibration().rig.left.intrinsics.fx;
    (truth, fx)
}

fn track(
    dir: &Path,
    name: &str,
    box_: [i32; 4],
    fx: f64,
    extra: &[&str],
) -> (Vec<CsvRow>, serde_json::Value) {
    let csv = dir.join(format!("{name}.csv"));
    let p = |n: &str| dir.join(n).to_str().unwrap().to_owned();
    let bbox = format!("{},{},{},{}", box_[0], box_[1], box_[2], box_[3]);
    let fx = fx.to_string();
    let mut args = vec![
        "--video",
        "TILTED",
        "--layout",
        "LAYOUT",
        "--bbox",
        &bbox,
        "--focal-px",
        &fx,
        "--baseline-mm",
        "5",
        "-o",
        csv.to_str().unwrap(),
        "--quiet",
    ];
    let (video, layout) = (p("tilted.mp4"), p("layout.toml"));
    args[1] = &video;
    args[3] = &layout;
    args.extend_from_slice(extra);
    let (ok, err) = run_tool(&args);
    assert!(ok, "{err}");
    let (_, rows) = read_csv(&csv);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(csv.with_extension("json")).unwrap()).unwrap();
    (rows, json)
}

#[test]
fn a_view_out_of_row_alignment_is_rectified_from_the_video() {
    let dir = tempfile::tempdir().unwrap();
    let (truth, fx) = tilted_video(dir.path(), 1.0, 6.0);
    let b = stereo_synth::video::initial_box(&truth[0]);

    let (rows, json) = track(dir.path(), "estimated", b, fx, &[]);
    let how = json["rectification"].as_str().unwrap();
    assert!(how.starts_with("estimated from the video"), "{how}");
    assert!(how.contains("turned by -1.0"), "{how}");
    assert_eq!(rows.len(), FRAMES);
    let near = rows
        .iter()
        .zip(&truth)
        .filter(|(r, t)| {
            let (x, y) = (r.f("tip_x").unwrap(), r.f("tip_y").unwrap());
            (x - t.tip_px.x).hypot(y - t.tip_px.y) <= 10.0 * SCALE
        })
        .count();
    assert!(
        near as f64 >= 0.95 * FRAMES as f64,
        "tip near the truth in {near} of {FRAMES} frames"
    );
    let depth_err = median(
        rows.iter()
            .zip(&truth)
            .filter_map(|(r, t)| r.f("depth_mm").map(|d| (d - t.tip_mm.z).abs() / t.tip_mm.z))
            .collect(),
    );
    assert!(depth_err <= 0.03, "median depth error {depth_err}");

    // Taken as they are, the views are said to be unchecked.
    let (_, json) = track(dir.path(), "unchecked", b, fx, &["--no-rectify-estimate"]);
    let how = json["rectification"].as_str().unwrap();
    assert!(how.contains("unchecked"), "{how}");
}
