//! The stereo frame source on ROS bags: a ROS 1 `.bag` and an MCAP file written by the test
//! (`support/ros_writer.rs`), raw and compressed image topics, pairing by header stamp, the
//! errors for unknown topics and wrong types, and damaged or truncated files (errors naming the
//! file, never a panic).

#![allow(clippy::unwrap_used)]

#[path = "support/ros_writer.rs"]
mod ros_writer;

use std::path::{Path, PathBuf};

use ros_writer::{compressed_msg, image_msg, write_mcap, write_ros1_bag, BagMsg, Ser};
use stereo_cv::opencv::core::{Mat, Scalar, Vector, CV_8UC3};
use stereo_cv::opencv::imgcodecs;
use stereo_cv::opencv::prelude::*;
use stereo_cv::source::{Color, SourceOptions, StereoFrame, StereoInput, StereoSource};

const W: i32 = 40;
const H: i32 = 30;
const T0: u64 = 1_700_000_000_000_000_000;
const PERIOD: u64 = 33_333_333;

/// A BGR image that differs from frame to frame and from side to side.
fn image(frame: u8, side: u8) -> Mat {
    let mut m = Mat::new_rows_cols_with_default(H, W, CV_8UC3, Scalar::all(0.0)).unwrap();
    for (i, b) in m.data_bytes_mut().unwrap().iter_mut().enumerate() {
        *b = ((i * 7 + usize::from(frame) * 31 + usize::from(side) * 101) % 251) as u8;
    }
    m
}

fn png(m: &Mat) -> Vec<u8> {
    let mut buf = Vector::<u8>::new();
    assert!(imgcodecs::imencode(".png", m, &mut buf, &Vector::new()).unwrap());
    buf.to_vec()
}

fn rgb(m: &Mat) -> Vec<u8> {
    m.data_bytes()
        .unwrap()
        .chunks_exact(3)
        .flat_map(|p| [p[2], p[1], p[0]])
        .collect()
}

fn msg(topic: &str, type_name: &str, log_time_ns: u64, data: Vec<u8>) -> BagMsg {
    BagMsg {
        topic: topic.into(),
        type_name: type_name.into(),
        log_time_ns,
        data,
    }
}

/// `frames` stereo frames on four topics (`/cam/{left,right}/image_raw` as bgr8 and rgb8, and
/// `.../compressed` as PNG), right stamps `right_delay` ns after the left, one string topic.
fn messages(ser: Ser, frames: u8, right_delay: u64) -> Vec<BagMsg> {
    let mut out = vec![msg(
        "/chatter",
        "std_msgs/String",
        T0,
        vec![5, 0, 0, 0, b'h', b'e', b'l', b'l', b'o'],
    )];
    for f in 0..frames {
        let t = T0 + u64::from(f) * PERIOD;
        let (l, r) = (image(f, 0), image(f, 1));
        let raw = "sensor_msgs/Image";
        let comp = "sensor_msgs/CompressedImage";
        let size = (W as u32, H as u32);
        out.push(msg(
            "/cam/left/image_raw",
            raw,
            t + 1000,
            image_msg(ser, t, size, "bgr8", 3 * W as u32, l.data_bytes().unwrap()),
        ));
        out.push(msg(
            "/cam/right/image_raw",
            raw,
            t + right_delay + 1000,
            image_msg(ser, t + right_delay, size, "rgb8", 3 * W as u32, &rgb(&r)),
        ));
        out.push(msg(
            "/cam/left/image_raw/compressed",
            comp,
            t + 2000,
            compressed_msg(ser, t, "png", &png(&l)),
        ));
        out.push(msg(
            "/cam/right/image_raw/compressed",
            comp,
            t + right_delay + 2000,
            compressed_msg(ser, t + right_delay, "png", &png(&r)),
        ));
    }
    out
}

fn bag(path: &Path, compressed: bool) -> StereoInput {
    let topic = |side| {
        let t = format!("/cam/{side}/image_raw");
        if compressed {
            format!("{t}/compressed")
        } else {
            t
        }
    };
    StereoInput::Bag {
        path: path.to_path_buf(),
        left_topic: topic("left"),
        right_topic: topic("right"),
    }
}

fn read_all(input: &StereoInput, options: &SourceOptions) -> Result<Vec<StereoFrame>, String> {
    StereoSource::open(input, options)
        .map_err(|e| format!("{e:#}"))?
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| format!("{e:#}"))
}

fn same(a: &Mat, b: &Mat) -> bool {
    a.data_bytes().unwrap() == b.data_bytes().unwrap()
}

fn check_frames(frames: &[StereoFrame], count: u8) {
    assert_eq!(frames.len(), usize::from(count));
    for (f, frame) in frames.iter().enumerate() {
        let t = T0 + f as u64 * PERIOD;
        assert_eq!(frame.index, f);
        assert_eq!(frame.timestamp_ns, Some(t));
        assert_eq!(frame.name, t.to_string());
        assert!(same(&frame.left, &image(f as u8, 0)), "frame {f} left");
        assert!(same(&frame.right, &image(f as u8, 1)), "frame {f} right");
        assert!(frame.files.is_none());
    }
}

fn files(dir: &Path, ser: Ser, right_delay: u64) -> (PathBuf, PathBuf) {
    let msgs = messages(ser, 3, right_delay);
    let (b, m) = (dir.join("rec.bag"), dir.join("rec.mcap"));
    write_ros1_bag(&b, &msgs, 8 * 1024);
    write_mcap(&m, &msgs, ser == Ser::Ros1);
    (b, m)
}

#[test]
fn ros1_bag_and_mcap_give_the_images_they_hold_raw_and_compressed() {
    let dir = tempfile::tempdir().unwrap();
    let (b, _) = files(dir.path(), Ser::Ros1, 0);
    let m = dir.path().join("rec2.mcap");
    write_mcap(&m, &messages(Ser::Cdr, 3, 0), false);
    let m1 = dir.path().join("rec1.mcap");
    write_mcap(&m1, &messages(Ser::Ros1, 3, 0), true);
    for path in [&b, &m, &m1] {
        for compressed in [false, true] {
            for read_ahead in [0, 2] {
                let o = SourceOptions {
                    read_ahead,
                    ..SourceOptions::default()
                };
                let frames = read_all(&bag(path, compressed), &o).unwrap();
                check_frames(&frames, 3);
            }
        }
        let source = StereoSource::open(&bag(path, false), &SourceOptions::default()).unwrap();
        assert_eq!(source.announced_len(), Some(3));
        let fps = source.fps().unwrap();
        assert!((fps - 30.0).abs() < 1e-3, "{fps}");
    }
    // Grey, every 2nd frame, at most one.
    let o = SourceOptions {
        color: Color::Grey,
        every: 2,
        ..SourceOptions::default()
    };
    let frames = read_all(&bag(&b, true), &o).unwrap();
    assert_eq!(frames.iter().map(|f| f.index).collect::<Vec<_>>(), vec![0, 2]);
    assert_eq!(frames[0].left.channels(), 1);
    let o = SourceOptions {
        max_frames: Some(1),
        ..SourceOptions::default()
    };
    assert_eq!(read_all(&bag(&m, false), &o).unwrap().len(), 1);
    // A ROS 2 bag folder: its one .mcap file; with two, the error names them.
    let folder = dir.path().join("rosbag2_run");
    std::fs::create_dir(&folder).unwrap();
    std::fs::write(folder.join("metadata.yaml"), "rosbag2_bagfile_information: {}\n").unwrap();
    std::fs::copy(&m, folder.join("rosbag2_run_0.mcap")).unwrap();
    check_frames(
        &read_all(&bag(&folder, true), &SourceOptions::default()).unwrap(),
        3,
    );
    std::fs::copy(&m, folder.join("rosbag2_run_1.mcap")).unwrap();
    let e = read_all(&bag(&folder, true), &SourceOptions::default()).unwrap_err();
    assert!(
        e.contains("holds 2 .mcap files") && e.contains("rosbag2_run_1.mcap"),
        "{e}"
    );
}

#[test]
fn stamps_apart_by_less_than_half_a_period_pair_and_a_dropped_frame_is_unpaired() {
    let dir = tempfile::tempdir().unwrap();
    let mut msgs = messages(Ser::Cdr, 4, 3_000_000);
    // Drop the third right raw image.
    let third = T0 + 2 * PERIOD + 3_000_000;
    msgs.retain(|m| !(m.topic == "/cam/right/image_raw" && m.log_time_ns == third + 1000));
    let m = dir.path().join("late.mcap");
    write_mcap(&m, &msgs, false);
    let e = read_all(&bag(&m, false), &SourceOptions::default()).unwrap_err();
    assert!(
        e.contains("late.mcap")
            && e.contains("do not pair")
            && e.contains("left message 2 of /cam/left/image_raw"),
        "{e}"
    );
    let o = SourceOptions {
        allow_unpaired: true,
        ..SourceOptions::default()
    };
    let source = StereoSource::open(&bag(&m, false), &o).unwrap();
    assert_eq!(source.unpaired().len(), 1);
    let frames = source.collect::<Result<Vec<_>, _>>().unwrap();
    let got: Vec<u64> = frames.iter().map(|f| f.timestamp_ns.unwrap()).collect();
    assert_eq!(got, vec![T0, T0 + PERIOD, T0 + 3 * PERIOD]);
    assert!(same(&frames[2].right, &image(3, 1)));
    // The compressed topics still have every frame.
    assert_eq!(
        read_all(&bag(&m, true), &SourceOptions::default()).unwrap().len(),
        4
    );
}

#[test]
fn unknown_topics_are_listed_with_their_types_and_other_types_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (b, m) = files(dir.path(), Ser::Cdr, 0);
    for path in [&b, &m] {
        let input = StereoInput::Bag {
            path: path.clone(),
            left_topic: "/left".into(),
            right_topic: "/cam/right/image_raw".into(),
        };
        let e = read_all(&input, &SourceOptions::default()).unwrap_err();
        assert!(
            e.contains("--left-topic /left: no such topic")
                && e.contains("/cam/left/image_raw (sensor_msgs/")
                && e.contains("/chatter (std_msgs/"),
            "{e}"
        );
        let input = StereoInput::Bag {
            path: path.clone(),
            left_topic: "/cam/left/image_raw".into(),
            right_topic: "/chatter".into(),
        };
        let e = read_all(&input, &SourceOptions::default()).unwrap_err();
        assert!(
            e.contains("topic /chatter is std_msgs/") && e.contains("String, not sensor_msgs/Image"),
            "{e}"
        );
    }
    let not_a_bag = dir.path().join("x.bag");
    std::fs::write(&not_a_bag, b"hello, this is not a bag").unwrap();
    let e = read_all(&bag(&not_a_bag, false), &SourceOptions::default()).unwrap_err();
    assert!(e.contains("x.bag") && e.contains("not a ROS bag"), "{e}");
}

/// Every cut of a file (at 64 places) and every byte flipped (in 200 places) gives frames or an
/// error naming the file, never a panic; a cut is always an error.
#[test]
fn damaged_and_truncated_bags_are_errors_naming_the_file_never_panics() {
    let dir = tempfile::tempdir().unwrap();
    let (b, m) = files(dir.path(), Ser::Ros1, 0);
    let o = SourceOptions {
        read_ahead: 0,
        ..SourceOptions::default()
    };
    for (path, name) in [(&b, "cut.bag"), (&m, "cut.mcap")] {
        let bytes = std::fs::read(path).unwrap();
        let cut_path = dir.path().join(name);
        for k in 1..64 {
            let cut = bytes.len() * k / 64;
            std::fs::write(&cut_path, &bytes[..cut]).unwrap();
            for compressed in [false, true] {
                let e = read_all(&bag(&cut_path, compressed), &o)
                    .err()
                    .unwrap_or_else(|| panic!("{name} cut at {cut} of {} read", bytes.len()));
                assert!(e.contains(name), "{e}");
            }
        }
        let flip_path = dir.path().join(format!("flip-{name}"));
        let mut state = 0x9e37_79b9_u64;
        for _ in 0..200 {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let at = (state >> 33) as usize % bytes.len();
            let mut damaged = bytes.clone();
            damaged[at] ^= 1 << ((state >> 20) % 8);
            std::fs::write(&flip_path, &damaged).unwrap();
            if let Err(e) = read_all(&bag(&flip_path, true), &o) {
                assert!(e.contains("flip-"), "{e}");
            }
        }
    }
    // The classic case, named: a ROS 1 bag cut short keeps its header, whose index position
    // is then past the end.
    let bytes = std::fs::read(&b).unwrap();
    let cut_path = dir.path().join("short.bag");
    std::fs::write(&cut_path, &bytes[..bytes.len() / 2]).unwrap();
    let e = read_all(&bag(&cut_path, false), &o).unwrap_err();
    assert!(e.contains("short.bag") && e.contains("truncated"), "{e}");
}

/// The first pass keeps only a message's first 4096 bytes (its header); the frames are then
/// read whole. A header that does not fit there (a frame_id of 5000 characters) is an error
/// that says so, never a wrong stamp.
#[test]
fn messages_beyond_what_the_first_pass_keeps_are_read_whole_and_a_longer_header_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (160, 120); // 57,600 bytes of bgr8
    let big = |frame: u8, side: u8| -> Mat {
        let mut m = Mat::new_rows_cols_with_default(h, w, CV_8UC3, Scalar::all(0.0)).unwrap();
        for (i, b) in m.data_bytes_mut().unwrap().iter_mut().enumerate() {
            *b = ((i * 13 + usize::from(frame) * 7 + usize::from(side) * 53) % 241) as u8;
        }
        m
    };
    let raw = "sensor_msgs/Image";
    let frames = |ser: Ser, frame_id_len: Option<usize>| -> Vec<BagMsg> {
        let mut out = Vec::new();
        for f in 0..3u8 {
            let t = T0 + u64::from(f) * PERIOD;
            for (side, topic) in [(0, "/cam/left/image_raw"), (1, "/cam/right/image_raw")] {
                let img = big(f, side);
                let mut data = image_msg(
                    ser,
                    t,
                    (w as u32, h as u32),
                    "bgr8",
                    3 * w as u32,
                    img.data_bytes().unwrap(),
                );
                if let Some(n) = frame_id_len {
                    // ROS 1: seq, sec, nsec, then frame_id ("camera": a length and 6 bytes).
                    assert_eq!(ser, Ser::Ros1);
                    let mut long = data[..12].to_vec();
                    long.extend_from_slice(&(n as u32).to_le_bytes());
                    long.extend(std::iter::repeat_n(b'x', n));
                    long.extend_from_slice(&data[22..]);
                    data = long;
                }
                out.push(msg(topic, raw, t + 1000 + u64::from(side), data));
            }
        }
        out
    };
    let b = dir.path().join("big.bag");
    write_ros1_bag(&b, &frames(Ser::Ros1, None), 64 * 1024);
    let m = dir.path().join("big.mcap");
    write_mcap(&m, &frames(Ser::Cdr, None), false);
    for path in [&b, &m] {
        let got = read_all(&bag(path, false), &SourceOptions::default()).unwrap();
        assert_eq!(got.len(), 3, "{}", path.display());
        for (f, frame) in got.iter().enumerate() {
            assert_eq!(frame.timestamp_ns, Some(T0 + f as u64 * PERIOD));
            assert!(
                same(&frame.left, &big(f as u8, 0)),
                "{}: frame {f} left",
                path.display()
            );
            assert!(
                same(&frame.right, &big(f as u8, 1)),
                "{}: frame {f} right",
                path.display()
            );
        }
    }
    let long = dir.path().join("long-frame-id.bag");
    write_ros1_bag(&long, &frames(Ser::Ros1, Some(5000)), 64 * 1024);
    let e = read_all(&bag(&long, false), &SourceOptions::default()).unwrap_err();
    assert!(
        e.contains("long-frame-id.bag") && e.contains("not within the first 4096 bytes"),
        "{e}"
    );
}
