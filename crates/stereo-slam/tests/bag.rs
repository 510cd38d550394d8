//! stereo-slam on a ROS bag (issue 14): the rendered room as two image topics of an MCAP file
//! (raw mono8) and of a ROS 1 bag (compressed PNG), read through `stereo_cv::source`: one pose
//! per frame, the header stamps as the poses' timestamps, the same trajectory as from the
//! image files; `--bag` with an unknown topic is refused listing the topics.

#![allow(clippy::unwrap_used)]

#[path = "../../stereo-cv/tests/support/ros_writer.rs"]
mod ros_writer;

use std::path::Path;
use std::process::Command;

use opencv::core::Vector;
use opencv::imgcodecs;
use opencv::prelude::*;
use ros_writer::{compressed_msg, image_msg, write_mcap, write_ros1_bag, BagMsg, Ser};
use stereo_cv::source::StereoInput;
use stereo_slam::pipeline::{run, RunOptions};
use stereo_slam::{FrameStatus, SlamParams};
use stereo_synth::rig::rectified_calibration;
use stereo_synth::sequence::{SequenceRenderer, SequenceScene};

const FRAMES: usize = 12;
const T0: u64 = 1_600_000_000_000_000_000;
const PERIOD: u64 = 100_000_000;

fn options(input: StereoInput, calib: &Path) -> RunOptions {
    RunOptions {
        input,
        calib: vec![calib.to_path_buf()],
        fps: None,
        params: SlamParams::default(),
        max_frames: None,
        progress: false,
    }
}

fn png(m: &Mat) -> Vec<u8> {
    let mut buf = Vector::<u8>::new();
    assert!(imgcodecs::imencode(".png", m, &mut buf, &Vector::new()).unwrap());
    buf.to_vec()
}

#[test]
fn the_rendered_room_from_a_bag_is_tracked_as_from_its_images_with_the_header_stamps() {
    let s = SequenceScene {
        width: 480,
        height: 360,
        focal_px: 375.0,
        frames: FRAMES,
        supersample: 1,
        ..SequenceScene::default()
    };
    let renderer = SequenceRenderer::new(&s, 3).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let calib = d.join("calib.toml");
    std::fs::write(&calib, rectified_calibration(&renderer.rig).to_toml_string()).unwrap();
    let (mut raw, mut comp) = (Vec::new(), Vec::new());
    for i in 0..FRAMES {
        let f = renderer.render_frame_with(i, false).unwrap();
        let t = T0 + i as u64 * PERIOD;
        for (side, img) in [("left", &f.left), ("right", &f.right)] {
            assert_eq!(img.channels(), 1);
            let p = d.join(format!("{side}/{i:06}.png"));
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(&p, png(img)).unwrap();
            let size = (s.width, s.height);
            raw.push(BagMsg {
                topic: format!("/{side}/image_raw"),
                type_name: "sensor_msgs/Image".into(),
                log_time_ns: t,
                data: image_msg(Ser::Cdr, t, size, "mono8", s.width, img.data_bytes().unwrap()),
            });
            comp.push(BagMsg {
                topic: format!("/{side}/image_raw/compressed"),
                type_name: "sensor_msgs/CompressedImage".into(),
                log_time_ns: t,
                data: compressed_msg(Ser::Ros1, t, "png", &png(img)),
            });
        }
    }
    let (mcap, bag) = (d.join("room.mcap"), d.join("room.bag"));
    write_mcap(&mcap, &raw, false);
    write_ros1_bag(&bag, &comp, 1 << 20);

    let images = StereoInput::Images {
        left: d.join("left/*.png").display().to_string(),
        right: d.join("right/*.png").display().to_string(),
    };
    let want = run(&options(images, &calib)).unwrap().poses_mm();
    for (path, topic) in [(&mcap, "image_raw"), (&bag, "image_raw/compressed")] {
        let input = StereoInput::Bag {
            path: path.clone(),
            left_topic: format!("/left/{topic}"),
            right_topic: format!("/right/{topic}"),
        };
        let result = run(&options(input, &calib)).unwrap();
        assert_eq!(result.frames.len(), FRAMES);
        assert!(result.frames.iter().all(|f| f.report.status != FrameStatus::Lost));
        for (i, f) in result.frames.iter().enumerate() {
            let t = (T0 + i as u64 * PERIOD) as f64 * 1e-9;
            assert!((f.timestamp_s - t).abs() < 1e-6, "frame {i}: {} s", f.timestamp_s);
        }
        let got = result.poses_mm();
        for (a, b) in got.iter().zip(&want) {
            let dt = (a.translation.vector - b.translation.vector).norm();
            assert!(
                dt < 1e-6,
                "{}: a pose differs by {dt} mm from the images'",
                path.display()
            );
        }
    }

    // The command line: --bag with an unknown topic names the topics of the file.
    let o = Command::new(env!("CARGO_BIN_EXE_stereo-slam"))
        .arg("--bag")
        .arg(&mcap)
        .args(["--left-topic", "/left", "--right-topic", "/right/image_raw"])
        .arg("--calib")
        .arg(&calib)
        .arg("-o")
        .arg(d.join("traj.txt"))
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        e.contains("no such topic") && e.contains("/left/image_raw (sensor_msgs/msg/Image)"),
        "{e}"
    );
}
