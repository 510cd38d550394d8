//! Issue 14: `stereo-depth --bag`: a ROS 1 bag and an MCAP file written by the test, holding
//! rendered stereo pairs as raw and as compressed image topics, give the same disparity and
//! depth maps as the images they hold, with the header stamps in the summaries; an unknown
//! topic lists the topics, a truncated bag is a clear error.

#![allow(clippy::unwrap_used)]

#[path = "../../stereo-cv/tests/support/ros_writer.rs"]
mod ros_writer;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use opencv::prelude::*;
use ros_writer::{compressed_msg, image_msg, write_mcap, write_ros1_bag, BagMsg, Ser};
use stereo_cv::io::write_image;
use stereo_synth::pair::{render_pair, PairScene};

const T0: u64 = 1_650_000_000_000_000_000;
const PERIOD: u64 = 40_000_000;
const NAMES: [&str; 3] = ["a", "b", "c"];

fn tool() -> Command {
    Command::new(env!("CARGO_BIN_EXE_stereo-depth"))
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn msg(topic: &str, type_name: &str, log_time_ns: u64, data: Vec<u8>) -> BagMsg {
    BagMsg {
        topic: topic.into(),
        type_name: type_name.into(),
        log_time_ns,
        data,
    }
}

/// Three rendered rectified pairs as `a_left.png`, ... in `dir`, and the messages holding
/// them: raw (left bgr8, right rgb8) and compressed (the PNG files' bytes), the right camera
/// `right_delay` ns after the left.
fn scene(dir: &Path, ser: Ser, right_delay: u64) -> Vec<BagMsg> {
    let scene = PairScene {
        width: 320,
        height: 240,
        focal_px: 300.0,
        baseline_mm: 60.0,
        min_disparity_px: 16.0,
        max_disparity_px: 56.0,
        objects: 4,
        supersample: 1,
        ..PairScene::default()
    };
    let mut out = Vec::new();
    for (i, name) in NAMES.iter().enumerate() {
        let pair = render_pair(&scene, 3 + i as u64).unwrap();
        let (lp, rp) = (
            dir.join(format!("{name}_left.png")),
            dir.join(format!("{name}_right.png")),
        );
        write_image(&lp, &pair.left).unwrap();
        write_image(&rp, &pair.right).unwrap();
        let t = T0 + i as u64 * PERIOD;
        let tr = t + right_delay;
        let size = (320, 240);
        let bgr = pair.left.data_bytes().unwrap().to_vec();
        let rgb: Vec<u8> = pair
            .right
            .data_bytes()
            .unwrap()
            .chunks_exact(3)
            .flat_map(|p| [p[2], p[1], p[0]])
            .collect();
        let (raw, comp) = ("sensor_msgs/Image", "sensor_msgs/CompressedImage");
        out.push(msg(
            "/stereo/left/image_raw",
            raw,
            t,
            image_msg(ser, t, size, "bgr8", 960, &bgr),
        ));
        out.push(msg(
            "/stereo/right/image_raw",
            raw,
            tr,
            image_msg(ser, tr, size, "rgb8", 960, &rgb),
        ));
        let (lpng, rpng) = (std::fs::read(&lp).unwrap(), std::fs::read(&rp).unwrap());
        out.push(msg(
            "/stereo/left/image_raw/compressed",
            comp,
            t,
            compressed_msg(ser, t, "png", &lpng),
        ));
        out.push(msg(
            "/stereo/right/image_raw/compressed",
            comp,
            tr,
            compressed_msg(ser, tr, "png", &rpng),
        ));
    }
    out
}

const DEPTH: [&str; 7] = [
    "--rectified",
    "--focal-px",
    "300",
    "--baseline-mm",
    "60",
    "--num-disparities",
    "64",
];

fn run_bag(bag: &Path, topic: &str, out: &Path) -> Output {
    tool()
        .arg("--bag")
        .arg(bag)
        .args(["--left-topic", &format!("/stereo/left/{topic}")])
        .args(["--right-topic", &format!("/stereo/right/{topic}")])
        .args(DEPTH)
        .arg("-o")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn a_ros1_bag_and_an_mcap_file_give_the_depth_maps_of_the_images_they_hold() {
    let dir = tempfile::tempdir().unwrap();
    let images = dir.path().join("images");
    std::fs::create_dir_all(&images).unwrap();
    let ros1 = scene(&images, Ser::Ros1, 0);
    let bag = dir.path().join("stereo.bag");
    write_ros1_bag(&bag, &ros1, 256 * 1024);
    // The MCAP file: CDR, the right camera 3 ms late (paired within half a frame period).
    let cdr = scene(&images, Ser::Cdr, 3_000_000);
    let mcap = dir.path().join("stereo.mcap");
    write_mcap(&mcap, &cdr, false);

    let from_images = dir.path().join("from-images");
    let o = tool()
        .arg("--left")
        .arg(images.join("*_left.png"))
        .arg("--right")
        .arg(images.join("*_right.png"))
        .args(DEPTH)
        .arg("-o")
        .arg(&from_images)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let mut runs: Vec<PathBuf> = Vec::new();
    for (file, name) in [(&bag, "bag"), (&mcap, "mcap")] {
        for topic in ["image_raw", "image_raw/compressed"] {
            let out = dir
                .path()
                .join(format!("from-{name}-{}", topic.replace('/', "-")));
            let o = run_bag(file, topic, &out);
            assert!(o.status.success(), "{name} {topic}: {}", stderr(&o));
            let line = String::from_utf8_lossy(&o.stdout);
            assert!(line.starts_with("stereo-depth: 3 pair(s)"), "{line}");
            runs.push(out);
        }
    }
    for out in &runs {
        for (i, name) in NAMES.iter().enumerate() {
            for map in ["disparity.pfm", "depth.pfm", "disparity.png"] {
                let want = std::fs::read(from_images.join(format!("{name}_left")).join(map)).unwrap();
                let got = std::fs::read(out.join(format!("frame_{i:06}")).join(map)).unwrap();
                assert!(
                    want == got,
                    "{}: frame {i} {map} differs from {name}'s",
                    out.display()
                );
            }
        }
        // The header stamps of the left messages reach both summaries.
        let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert!(lines[0].ends_with(",depth_max_mm,timestamp_ns,total_ms"), "{csv}");
        let json: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
        for i in 0..3 {
            let t = T0 + i as u64 * PERIOD;
            let (row, _total) = lines[1 + i].rsplit_once(',').unwrap();
            assert!(row.ends_with(&format!(",{t}")), "{csv}");
            assert_eq!(json["rows"][i]["summary"]["timestamp_ns"], t, "{json}");
        }
    }
}

#[test]
fn an_unknown_topic_lists_the_topics_and_a_truncated_bag_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let msgs = scene(dir.path(), Ser::Ros1, 0);
    let bag = dir.path().join("stereo.bag");
    write_ros1_bag(&bag, &msgs[..4], 256 * 1024);
    let o = tool()
        .arg("--bag")
        .arg(&bag)
        .args([
            "--left-topic",
            "/left",
            "--right-topic",
            "/stereo/right/image_raw",
        ])
        .args(DEPTH)
        .arg("-o")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    let e = stderr(&o);
    assert!(!o.status.success());
    assert!(
        e.contains("stereo.bag")
            && e.contains("--left-topic /left: no such topic")
            && e.contains("/stereo/left/image_raw (sensor_msgs/Image)")
            && e.contains("/stereo/right/image_raw/compressed (sensor_msgs/CompressedImage)"),
        "{e}"
    );
    let bytes = std::fs::read(&bag).unwrap();
    let cut = dir.path().join("cut.bag");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let o = run_bag(&cut, "image_raw", &dir.path().join("out2"));
    let e = stderr(&o);
    assert!(!o.status.success());
    assert!(e.contains("cut.bag") && e.contains("truncated"), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    // The topics are required with --bag.
    let o = tool()
        .arg("--bag")
        .arg(&bag)
        .args(DEPTH)
        .arg("-o")
        .arg(dir.path().join("out3"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--left-topic"), "{}", stderr(&o));
}

/// `stereo-depth tune --auto --bag`: a short seeded search on the MCAP file's raw topics ends
/// at the parameter set the same search finds on the images they hold.
#[test]
fn tune_on_a_bag_finds_what_it_finds_on_the_images() {
    let dir = tempfile::tempdir().unwrap();
    let images = dir.path().join("images");
    std::fs::create_dir_all(&images).unwrap();
    let mcap = dir.path().join("stereo.mcap");
    write_mcap(&mcap, &scene(&images, Ser::Cdr, 0), false);
    let search = [
        "--auto",
        "--rectified",
        "--score",
        "self",
        "--frames",
        "3",
        "--max-evals",
        "6",
        "--budget-s",
        "0",
        "-q",
    ];
    let tuned = |input: &[&std::ffi::OsStr], name: &str| -> String {
        let out = dir.path().join(name);
        let o = tool()
            .arg("tune")
            .args(input)
            .args(search)
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        // The set itself, without the header comments that name the input and the time.
        std::fs::read_to_string(&out)
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with('#') && !l.starts_with("description"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    let (l, r) = (images.join("*_left.png"), images.join("*_right.png"));
    let from_images = tuned(
        &[
            "--left".as_ref(),
            l.as_os_str(),
            "--right".as_ref(),
            r.as_os_str(),
        ],
        "images.toml",
    );
    let from_bag = tuned(
        &[
            "--bag".as_ref(),
            mcap.as_os_str(),
            "--left-topic".as_ref(),
            "/stereo/left/image_raw".as_ref(),
            "--right-topic".as_ref(),
            "/stereo/right/image_raw".as_ref(),
        ],
        "bag.toml",
    );
    assert!(from_images.contains("num_disparities"), "{from_images}");
    assert_eq!(from_bag, from_images);
}
