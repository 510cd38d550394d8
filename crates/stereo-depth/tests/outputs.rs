//! Issue 14's outputs: the uint16 depth PNG, the organised point cloud, the depth cut, the
//! rectified views, the batch summary (JSON and CSV), the one line on success, and JSON
//! keys that `jq` can follow.

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use opencv::imgcodecs;
use opencv::prelude::*;
use stereo_cv::io::{read_image, read_pfm, write_image};
use stereo_synth::pair::{render_pair, PairScene};

fn tool() -> Command {
    Command::new(env!("CARGO_BIN_EXE_stereo-depth"))
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Two small rendered unrectified pairs in `dir` (`a_left.png`, ...), and their calibration.
fn pairs(dir: &Path) -> PathBuf {
    let scene = PairScene {
        width: 320,
        height: 240,
        focal_px: 300.0,
        baseline_mm: 60.0,
        min_disparity_px: 16.0,
        max_disparity_px: 56.0,
        objects: 4,
        supersample: 1,
        unrectified: true,
        ..PairScene::default()
    };
    let mut calib = PathBuf::new();
    for (seed, name) in [(3, "a"), (4, "b")] {
        let pair = render_pair(&scene, seed).unwrap();
        write_image(&dir.join(format!("{name}_left.png")), &pair.left).unwrap();
        write_image(&dir.join(format!("{name}_right.png")), &pair.right).unwrap();
        calib = dir.join("calib.toml");
        std::fs::write(&calib, pair.calibration.to_toml_string()).unwrap();
    }
    calib
}

fn ply_header(path: &Path) -> (String, usize) {
    let ply = std::fs::read(path).unwrap();
    let end = ply.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    (String::from_utf8_lossy(&ply[..end]).into_owned(), ply.len() - end)
}

#[test]
fn one_pair_writes_depth_png_organised_cloud_and_rectified_views_within_the_depth_cut() {
    let dir = tempfile::tempdir().unwrap();
    let calib = pairs(dir.path());
    let out = dir.path().join("out");
    let o = tool()
        .arg("--left")
        .arg(dir.path().join("a_left.png"))
        .arg("--right")
        .arg(dir.path().join("a_right.png"))
        .arg("--calib")
        .arg(&calib)
        .args([
            "--num-disparities",
            "64",
            "--max-depth-mm",
            "800",
            "--organised",
            "--rectified-out",
            "-o",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let line = String::from_utf8_lossy(&o.stdout);
    assert!(
        line.starts_with("stereo-depth: 1 pair(s), density ") && line.contains("depth "),
        "{line}"
    );
    // depth.png: round(depth.pfm) in mm, 0 where unknown; nothing beyond the cut.
    let depth = read_pfm(&out.join("depth.pfm")).unwrap();
    let png = read_image(&out.join("depth.png"), imgcodecs::IMREAD_UNCHANGED).unwrap();
    assert_eq!(png.depth(), opencv::core::CV_16U);
    let png = png.data_typed::<u16>().unwrap().to_vec();
    let mut valid = 0;
    for (&z, &p) in depth.data.iter().zip(&png) {
        if z.is_finite() {
            assert!(z <= 800.0, "depth {z} beyond --max-depth-mm");
            assert_eq!(p, z.round() as u16);
            valid += 1;
        } else {
            assert_eq!(p, 0);
        }
    }
    assert!(valid > 1000, "{valid} valid depths");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["tool"], "stereo-depth");
    assert_eq!(summary["schema"], 2);
    assert!(
        summary["beyond_max_depth_px"].as_u64().unwrap() > 0,
        "the cut must drop something here"
    );
    assert!(
        summary["times_ms"]["match"]["total"].as_f64().is_some(),
        "{summary}"
    );
    assert!(summary["times_ms"]
        .as_object()
        .unwrap()
        .keys()
        .all(|k| !k.contains('.')));
    // Organised cloud: one vertex per pixel, PCL's obj_info lines, NaN where no point.
    let (header, body) = ply_header(&out.join("cloud.ply"));
    assert!(
        header.contains("obj_info num_cols 320\nobj_info num_rows 240\n"),
        "{header}"
    );
    assert!(header.contains("element vertex 76800\n"), "{header}");
    assert_eq!(body, 76800 * 15);
    assert_eq!(summary["ply_points"].as_u64().unwrap() as usize, valid);
    for side in ["rectified_left.png", "rectified_right.png"] {
        let m = read_image(&out.join(side), imgcodecs::IMREAD_UNCHANGED).unwrap();
        assert_eq!((m.cols(), m.rows()), (320, 240));
    }
}

#[test]
fn a_batch_writes_summary_json_and_csv_and_quiet_prints_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let calib = pairs(dir.path());
    for quiet in [false, true] {
        let out = dir.path().join(format!("out-{quiet}"));
        let mut cmd = tool();
        cmd.arg("--left")
            .arg(dir.path().join("*_left.png"))
            .arg("--right")
            .arg(dir.path().join("*_right.png"))
            .arg("--calib")
            .arg(&calib)
            .args(["--num-disparities", "64", "-o"])
            .arg(&out);
        if quiet {
            cmd.arg("-q");
        }
        let o = cmd.output().unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        let stdout = String::from_utf8_lossy(&o.stdout);
        if quiet {
            assert!(stdout.is_empty(), "{stdout}");
        } else {
            assert!(
                stdout.contains("2 pair(s)") && stdout.contains("summary.csv"),
                "{stdout}"
            );
        }
        let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 3, "{csv}");
        assert!(lines[0].starts_with("name,left,right,density_pct,"));
        // Each pair is named by its left file's stem, in name order.
        assert!(
            lines[1].starts_with("a_left,") && lines[2].starts_with("b_left,"),
            "{csv}"
        );
        let json: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
        assert_eq!(json["pairs"], 2);
        assert_eq!(json["failed"], 0);
        assert_eq!(json["rows"][0]["name"], "a_left");
        assert!(out.join("a_left").join("depth.png").is_file());
    }
}

#[test]
fn cuts_and_rectified_views_that_cannot_apply_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let _ = pairs(dir.path());
    for (extra, needle) in [
        (
            vec!["--rectified", "--max-depth-mm", "500"],
            "--max-depth-mm needs depth",
        ),
        (
            vec![
                "--rectified",
                "--focal-px",
                "300",
                "--baseline-mm",
                "60",
                "--rectified-out",
            ],
            "--rectified-out",
        ),
        (
            vec![
                "--rectified",
                "--focal-px",
                "300",
                "--baseline-mm",
                "60",
                "--max-depth-mm=-3",
            ],
            "--max-depth-mm",
        ),
    ] {
        let out = dir.path().join("refused");
        let o = tool()
            .arg("--left")
            .arg(dir.path().join("a_left.png"))
            .arg("--right")
            .arg(dir.path().join("a_right.png"))
            .args(&extra)
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{extra:?}: {err}");
        assert!(err.contains(needle), "{extra:?}: {err}");
        assert!(!out.join("disparity.png").exists());
    }
}

#[test]
fn every_subcommand_answers_version() {
    for sub in ["compute", "eval", "tune"] {
        let o = tool().args([sub, "--version"]).output().unwrap();
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success() && out.contains(env!("CARGO_PKG_VERSION")),
            "{sub}: {out}"
        );
    }
}

/// Issue 14: a left and a right video (`--left L.avi --right R.avi`), read in step: one
/// folder per frame and the run's summary, as for a side-by-side video.
#[test]
fn a_pair_of_videos_is_read_frame_by_frame() {
    use opencv::core::Size;
    use opencv::videoio;
    let dir = tempfile::tempdir().unwrap();
    let _ = pairs(dir.path());
    let fourcc = videoio::VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap();
    for side in ["left", "right"] {
        let path = dir.path().join(format!("{side}.avi"));
        let mut w =
            videoio::VideoWriter::new(path.to_str().unwrap(), fourcc, 10.0, Size::new(320, 240), true)
                .unwrap();
        if !w.is_opened().unwrap() {
            eprintln!("skipping: this OpenCV build cannot write MJPG video");
            return;
        }
        for name in ["a", "b", "a"] {
            let img = read_image(
                &dir.path().join(format!("{name}_{side}.png")),
                imgcodecs::IMREAD_COLOR,
            )
            .unwrap();
            w.write(&img).unwrap();
        }
        w.release().unwrap();
    }
    let out = dir.path().join("out");
    let o = tool()
        .arg("--left")
        .arg(dir.path().join("left.avi"))
        .arg("--right")
        .arg(dir.path().join("right.avi"))
        .args(["--rectified", "--num-disparities", "64", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    for f in 0..3 {
        assert!(
            out.join(format!("frame_{f:06}")).join("disparity.png").is_file(),
            "frame {f}"
        );
    }
    let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");
}

/// Issue 14: `--shard K/N` splits a batch into disjoint parts that cover it exactly once, and
/// `stereo-depth merge` joins their summaries into the whole run's.
#[test]
fn shards_cover_the_batch_once_and_merge_into_its_summary() {
    let dir = tempfile::tempdir().unwrap();
    let calib = pairs(dir.path());
    let run = |out: &Path, extra: &[&str]| {
        let o = tool()
            .arg("--left")
            .arg(dir.path().join("*_left.png"))
            .arg("--right")
            .arg(dir.path().join("*_right.png"))
            .arg("--calib")
            .arg(&calib)
            .args(["--num-disparities", "64", "-q"])
            .args(extra)
            .arg("-o")
            .arg(out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{extra:?}: {}", stderr(&o));
    };
    let whole = dir.path().join("whole");
    run(&whole, &[]);
    let sharded = dir.path().join("sharded");
    // Three shards of two pairs: one shard is empty, which is not an error.
    for k in 1..=3 {
        run(&sharded, &["--shard", &format!("{k}/3")]);
    }
    assert!(sharded.join("a_left").join("disparity.png").is_file());
    assert!(sharded.join("b_left").join("disparity.png").is_file());
    let o = tool().arg("merge").arg("-o").arg(&sharded).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let columns = |p: &Path| -> Vec<String> {
        // Everything but the time column, which differs between runs.
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .map(|l| l.rsplit_once(',').unwrap().0.to_owned())
            .collect()
    };
    assert_eq!(
        columns(&sharded.join("summary.csv")),
        columns(&whole.join("summary.csv"))
    );
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(sharded.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["pairs"], 2);
    assert_eq!(json["merged_shards"], 3);
    // A missing shard is named.
    std::fs::remove_file(sharded.join("summary-2-of-3.json")).unwrap();
    let o = tool().arg("merge").arg("-o").arg(&sharded).output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("shard(s) 2 of 3 missing"), "{err}");
    for bad in ["0/2", "3/2", "2", "a/b"] {
        let o = tool()
            .args([
                "--left",
                "x.png",
                "--right",
                "y.png",
                "--rectified",
                "--shard",
                bad,
                "-o",
            ])
            .arg(dir.path().join("bad"))
            .output()
            .unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{bad}: {err}");
        assert!(err.contains("--shard"), "{bad}: {err}");
    }
}
