//! stereo-slam on the other input paths (issue 11): the rendered room seen raw (distorted,
//! unrectified) through a rig given as EuRoC `sensor.yaml` files, which the toolkit
//! rectifies; and the rectified sequence as one side-by-side video cut by a layout.

// Tests may unwrap, helpers included (the workspace lint is for library code).
#![allow(clippy::unwrap_used)]

use std::fmt::Write as _;
use std::path::Path;

use camera_model::{CameraModel, ImageSize, SbsLayout, StereoRig};
use nalgebra::{Isometry3, Matrix4, Translation3, UnitQuaternion};
use opencv::core::{Mat, Size, Vector};
use opencv::prelude::*;
use opencv::{imgcodecs, videoio};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use stereo_cv::source::StereoInput;
use stereo_slam::metrics::evaluate;
use stereo_slam::output::to_metres;
use stereo_slam::pipeline::{run, RunOptions};
use stereo_slam::{FrameStatus, SlamParams};
use stereo_synth::render::RayTable;
use stereo_synth::rig::{rectified_calibration, unrectified_rig};
use stereo_synth::sequence::{SequenceRenderer, SequenceScene};

/// Frames rendered per test (the rendered-sequence test in slam.rs has 30).
const FRAMES: usize = 20;
/// The issue's accuracy bar, % of the path length.
const MAX_ATE_PCT: f64 = 0.5;

fn scene() -> SequenceScene {
    SequenceScene {
        width: 480,
        height: 360,
        focal_px: 375.0,
        frames: FRAMES,
        supersample: 1,
        ..SequenceScene::default()
    }
}

/// The true left-camera poses `T_0_i`, metres.
fn truth(r: &SequenceRenderer) -> Vec<Isometry3<f64>> {
    let first = r.pose(0);
    (0..FRAMES)
        .map(|i| {
            let rel = r.pose(i).relative_to(&first);
            Isometry3::from_parts(
                Translation3::from(rel.t_0_i_mm / 1000.0),
                UnitQuaternion::from_matrix(&rel.r_0_i),
            )
        })
        .collect()
}

fn write_png(path: &Path, img: &Mat) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    assert!(imgcodecs::imwrite(path.to_str().unwrap(), img, &Vector::new()).unwrap());
}

/// A EuRoC `sensor.yaml` for one camera of the rig (`T_BS` in metres, body = left camera).
fn sensor_yaml(cam: &CameraModel, t_body_sensor_m: &Matrix4<f64>, index: u32) -> String {
    let mut s =
        format!("sensor_type: camera\ncomment: rendered cam{index}\nT_BS:\n  cols: 4\n  rows: 4\n  data: [");
    let data: Vec<String> = (0..4)
        .flat_map(|r| (0..4).map(move |c| (r, c)))
        .map(|(r, c)| format!("{:e}", t_body_sensor_m[(r, c)]))
        .collect();
    s.push_str(&data.join(", "));
    s.push_str("]\nrate_hz: 10\n");
    let k = &cam.intrinsics;
    let d = cam.distortion.coeffs();
    let _ = writeln!(s, "resolution: [{}, {}]", cam.size.width, cam.size.height);
    let _ = writeln!(s, "camera_model: pinhole");
    let _ = writeln!(s, "intrinsics: [{:e}, {:e}, {:e}, {:e}]", k.fx, k.fy, k.cx, k.cy);
    let _ = writeln!(s, "distortion_model: radial-tangential");
    let _ = writeln!(
        s,
        "distortion_coefficients: [{:e}, {:e}, {:e}, {:e}]",
        d[0], d[1], d[2], d[3]
    );
    s
}

/// `cam0/sensor.yaml` and `cam1/sensor.yaml` under `dir` describing `rig`.
fn write_euroc(dir: &Path, rig: &StereoRig) -> Vec<std::path::PathBuf> {
    // Body = left camera: T_BS_left = I, T_BS_right = T_left_right = inverse(T_right_left).
    let mut right = Matrix4::identity();
    let r_left_right = rig.r_right_left.transpose();
    right.fixed_view_mut::<3, 3>(0, 0).copy_from(&r_left_right);
    right
        .fixed_view_mut::<3, 1>(0, 3)
        .copy_from(&(-(r_left_right * rig.t_right_left_mm) / 1000.0));
    [(0, &rig.left, Matrix4::identity()), (1, &rig.right, right)]
        .into_iter()
        .map(|(i, cam, t)| {
            let p = dir.join(format!("cam{i}/sensor.yaml"));
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(&p, sensor_yaml(cam, &t, i)).unwrap();
            p
        })
        .collect()
}

fn options(input: StereoInput, calib: Vec<std::path::PathBuf>) -> RunOptions {
    RunOptions {
        input,
        calib,
        fps: Some(10.0),
        params: SlamParams::default(),
        max_frames: None,
        progress: false,
    }
}

/// Issue 11's rectification bar: the rendered room seen through a distorted (k1 -0.1..-0.3),
/// rotated (1-2 degrees) pair given as EuRoC `sensor.yaml` files is remapped by the
/// toolkit's rectifier and tracked to ATE <= 0.5 % of the path.
#[test]
fn issue_11_raw_sequence_through_euroc_sensor_yaml_is_rectified_and_tracked() {
    let s = scene();
    let renderer = SequenceRenderer::new(&s, 3).unwrap();
    let size = ImageSize::new(s.width, s.height).unwrap();
    let rig = unrectified_rig(
        size,
        s.focal_px,
        s.baseline_mm,
        &mut ChaCha8Rng::seed_from_u64(11),
    )
    .unwrap();
    let rays = [
        RayTable::new(&rig.left, 1).unwrap(),
        RayTable::new(&rig.right, 1).unwrap(),
    ];
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for i in 0..FRAMES {
        let (l, r) = renderer.render_raw_frame(i, &rig, [&rays[0], &rays[1]]).unwrap();
        write_png(&d.join(format!("cam0/data/{i:06}.png")), &l);
        write_png(&d.join(format!("cam1/data/{i:06}.png")), &r);
    }
    let calib = write_euroc(d, &rig);
    let input = StereoInput::Images {
        left: d.join("cam0/data/*.png").display().to_string(),
        right: d.join("cam1/data/*.png").display().to_string(),
    };
    let result = run(&options(input, calib)).unwrap();
    assert!(result.rectified_here, "raw input is remapped");
    assert!(result.frames.iter().all(|f| f.report.status != FrameStatus::Lost));
    let est: Vec<_> = result.poses_mm().iter().map(to_metres).collect();
    let e = evaluate(&est, &truth(&renderer));
    eprintln!(
        "ATE {:.4} m = {:.3} % of {:.2} m",
        e.ate_rmse_m, e.ate_pct_of_path, e.path_length_m
    );
    assert!(
        e.ate_pct_of_path <= MAX_ATE_PCT,
        "ATE {:.4} m = {:.3} % of {:.2} m",
        e.ate_rmse_m,
        e.ate_pct_of_path,
        e.path_length_m
    );
}

/// A side-by-side video (MJPG at the highest quality, the views at a margin as a
/// laparoscope's output has them) cut by a layout file: one pose per frame, none lost,
/// ATE <= 0.5 % of the path.
#[test]
fn side_by_side_video_with_a_layout_is_tracked() {
    let s = scene();
    let renderer = SequenceRenderer::new(&s, 3).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (w, h) = (s.width as i32, s.height as i32);
    let (margin, gap) = (8, 16);
    let frame_size = Size::new(2 * margin + 2 * w + gap, 2 * margin + h);
    let video = d.join("sbs.avi");
    let fourcc = videoio::VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap();
    let mut writer =
        videoio::VideoWriter::new(video.to_str().unwrap(), fourcc, 10.0, frame_size, false).unwrap();
    if !writer.is_opened().unwrap() {
        eprintln!("skipping: this OpenCV build cannot write MJPG video");
        return;
    }
    writer.set(videoio::VIDEOWRITER_PROP_QUALITY, 100.0).unwrap();
    for i in 0..FRAMES {
        let f = renderer.render_frame_with(i, false).unwrap();
        let mut sbs = Mat::new_size_with_default(frame_size, opencv::core::CV_8UC1, 40.0.into()).unwrap();
        for (img, x) in [(&f.left, margin), (&f.right, margin + w + gap)] {
            let mut roi = Mat::roi_mut(&mut sbs, opencv::core::Rect::new(x, margin, w, h)).unwrap();
            img.copy_to(&mut roi).unwrap();
        }
        writer.write(&sbs).unwrap();
    }
    writer.release().unwrap();
    let crop = |x: i32| camera_model::CropRect {
        x: x as u32,
        y: margin as u32,
        width: s.width,
        height: s.height,
    };
    let layout = SbsLayout {
        left: crop(margin),
        right: crop(margin + w + gap),
    };
    // The layout goes through its file, as --layout reads it.
    let layout_file = d.join("layout.toml");
    std::fs::write(&layout_file, layout.to_toml()).unwrap();
    let layout = SbsLayout::load(&layout_file).unwrap();
    let calib = d.join("calib.toml");
    std::fs::write(&calib, rectified_calibration(&renderer.rig).to_toml_string()).unwrap();
    let input = StereoInput::SideBySide {
        input: video.display().to_string(),
        layout,
    };
    let result = run(&options(input, vec![calib])).unwrap();
    assert_eq!(result.frames.len(), FRAMES, "one pose per video frame");
    assert!(result.frames.iter().all(|f| f.report.status != FrameStatus::Lost));
    let est: Vec<_> = result.poses_mm().iter().map(to_metres).collect();
    let e = evaluate(&est, &truth(&renderer));
    eprintln!(
        "ATE {:.4} m = {:.3} % of {:.2} m",
        e.ate_rmse_m, e.ate_pct_of_path, e.path_length_m
    );
    assert!(
        e.ate_pct_of_path <= MAX_ATE_PCT,
        "ATE {:.4} m = {:.3} % of {:.2} m",
        e.ate_rmse_m,
        e.ate_pct_of_path,
        e.path_length_m
    );
}
