//! Issue 14: `forceps-track --bag`: the views of a rendered side-by-side video, recorded as
//! two raw image topics of an MCAP file (ROS 2, CDR), track exactly as the video does.
#![allow(clippy::unwrap_used)]

mod common;
#[path = "../../stereo-cv/tests/support/ros_writer.rs"]
mod ros_writer;

use common::*;
use opencv::core::{Mat, Rect};
use opencv::prelude::*;
use opencv::videoio;
use ros_writer::{image_msg, write_mcap, BagMsg, Ser};

#[test]
fn a_bag_of_the_videos_views_tracks_as_the_video() {
    let dir = tempfile::tempdir().unwrap();
    let scene = stereo_synth::video::VideoScene {
        frames: 12,
        scale: 0.25,
        supersample: 1,
        ..Default::default()
    };
    let truth = stereo_synth::video::write_video(dir.path(), &scene, 3).unwrap();
    let layout = camera_model::SbsLayout::load(&dir.path().join("layout.toml")).unwrap();
    // The decoded frames' views, so both runs see the same pixels.
    let mut cap =
        videoio::VideoCapture::from_file(dir.path().join("video.mp4").to_str().unwrap(), videoio::CAP_ANY)
            .unwrap();
    let video_fps = cap.get(videoio::CAP_PROP_FPS).unwrap();
    let (mut msgs, mut frame, mut i) = (Vec::new(), Mat::default(), 0u64);
    while cap.read(&mut frame).unwrap() {
        // Stamped at the video's rate: the bag's frame rate comes from its stamps.
        let t = 1_700_000_000_000_000_000 + (i as f64 * 1e9 / video_fps).round() as u64;
        for (side, r) in [("left", layout.left), ("right", layout.right)] {
            let view = Mat::roi(
                &frame,
                Rect::new(r.x as i32, r.y as i32, r.width as i32, r.height as i32),
            )
            .unwrap()
            .try_clone()
            .unwrap();
            let data = image_msg(
                Ser::Cdr,
                t,
                (r.width, r.height),
                "bgr8",
                3 * r.width,
                view.data_bytes().unwrap(),
            );
            msgs.push(BagMsg {
                topic: format!("/{side}/image_raw"),
                type_name: "sensor_msgs/Image".into(),
                log_time_ns: t,
                data,
            });
        }
        i += 1;
    }
    let bag = dir.path().join("scope.mcap");
    write_mcap(&bag, &msgs, false);

    let b = stereo_synth::video::initial_box(&truth[0]);
    let bbox = format!("{},{},{},{}", b[0], b[1], b[2], b[3]);
    let out = |n: &str| dir.path().join("out").join(n).to_str().unwrap().to_owned();
    std::fs::create_dir_all(dir.path().join("out")).unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_owned();
    let (ok, err) = run_tool(&[
        "--video",
        &p("video.mp4"),
        "--layout",
        &p("layout.toml"),
        "--bbox",
        &bbox,
        "-o",
        &out("video.csv"),
        "-q",
    ]);
    assert!(ok, "{err}");
    let (ok, err) = run_tool(&[
        "--bag",
        &p("scope.mcap"),
        "--left-topic",
        "/left/image_raw",
        "--right-topic",
        "/right/image_raw",
        "--bbox",
        &bbox,
        "-o",
        &out("bag.csv"),
        "-q",
    ]);
    assert!(ok, "{err}");
    let (video, bag_csv) = (
        std::fs::read_to_string(out("video.csv")).unwrap(),
        std::fs::read_to_string(out("bag.csv")).unwrap(),
    );
    assert_eq!(video.lines().count(), 13);
    assert_eq!(bag_csv, video);

    // An unknown topic names the bag and lists its topics.
    let (ok, err) = run_tool(&[
        "--bag",
        &p("scope.mcap"),
        "--left-topic",
        "/left",
        "--right-topic",
        "/right/image_raw",
        "--bbox",
        &bbox,
        "-o",
        &out("x.csv"),
        "-q",
    ]);
    assert!(!ok);
    assert!(
        err.contains("scope.mcap") && err.contains("/left/image_raw"),
        "{err}"
    );
}
