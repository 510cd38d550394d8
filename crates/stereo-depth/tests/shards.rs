//! Issue 14: four shards of a 40-pair batch, run by the example Slurm array script of
//! `docs/examples/`, give exactly the outputs of one run; so does the GNU parallel example
//! where `parallel` is installed.

#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use stereo_cv::io::write_image;
use stereo_synth::pair::{render_pair, PairScene};

const PAIRS: usize = 40;
const SHARDS: usize = 4;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_stereo-depth")
}

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../docs/examples")
        .join(name)
}

/// 40 rectified pairs in `dir/in` (four rendered scenes, each under ten names), and their
/// calibration.
fn batch(dir: &Path) -> PathBuf {
    let scene = PairScene {
        width: 320,
        height: 240,
        supersample: 1,
        objects: 4,
        ..PairScene::default()
    };
    let input = dir.join("in");
    std::fs::create_dir_all(&input).unwrap();
    let rendered: Vec<_> = (0..4).map(|seed| render_pair(&scene, seed).unwrap()).collect();
    for i in 0..PAIRS {
        let pair = &rendered[i % rendered.len()];
        write_image(&input.join(format!("p{i:02}_left.png")), &pair.left).unwrap();
        write_image(&input.join(format!("p{i:02}_right.png")), &pair.right).unwrap();
    }
    let calib = dir.join("calib.toml");
    std::fs::write(&calib, rendered[0].calibration.to_toml_string()).unwrap();
    calib
}

/// The settings the example scripts read from the environment.
fn settings(cmd: &mut Command, dir: &Path, calib: &Path, out: &Path) {
    cmd.env("LEFT", dir.join("in/*_left.png"))
        .env("RIGHT", dir.join("in/*_right.png"))
        .env("CALIB", calib)
        .env("OUT", out)
        .env("STEREO_DEPTH", bin());
}

/// A JSON value without its timings (`times_ms`), which differ from run to run.
fn without_times(mut v: serde_json::Value) -> serde_json::Value {
    match &mut v {
        serde_json::Value::Object(m) => {
            m.remove("times_ms");
            for x in m.values_mut() {
                *x = without_times(x.take());
            }
        }
        serde_json::Value::Array(a) => {
            for x in a.iter_mut() {
                *x = without_times(x.take());
            }
        }
        _ => {}
    }
    v
}

/// Every file of each pair's folder (JSON without its timings), by relative path.
fn pair_outputs(out: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut files = BTreeMap::new();
    for entry in std::fs::read_dir(out).unwrap() {
        let folder = entry.unwrap().path();
        if !folder.is_dir() {
            continue;
        }
        for f in std::fs::read_dir(&folder).unwrap() {
            let f = f.unwrap().path();
            let mut bytes = std::fs::read(&f).unwrap();
            if f.extension().is_some_and(|e| e == "json") {
                let v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
                bytes = serde_json::to_vec(&without_times(v)).unwrap();
            }
            let key = f.strip_prefix(out).unwrap().display().to_string();
            files.insert(key, bytes);
        }
    }
    files
}

/// The batch summary's rows without their timings.
fn summary_rows(out: &Path) -> serde_json::Value {
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    without_times(v["rows"].clone())
}

/// The CSV summary without its `total_ms` column.
fn csv_without_times(out: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len()).filter(|&i| header[i] != "total_ms").collect();
    std::iter::once(header.join(","))
        .chain(lines.map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            keep.iter().map(|&i| cells[i]).collect::<Vec<_>>().join(",")
        }))
        .collect()
}

fn assert_same_as_one_run(one: &Path, sharded: &Path) {
    let (a, b) = (pair_outputs(one), pair_outputs(sharded));
    assert_eq!(a.len(), PAIRS * 6, "{} files in one run", a.len());
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (k, v) in &a {
        assert!(b[k] == *v, "{k} differs between the sharded run and one run");
    }
    assert_eq!(summary_rows(one), summary_rows(sharded));
    assert_eq!(csv_without_times(one), csv_without_times(sharded));
}

#[test]
fn four_shards_by_the_slurm_example_give_the_outputs_of_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let calib = batch(dir.path());
    let one = dir.path().join("one");
    let o = Command::new(bin())
        .arg("--left")
        .arg(dir.path().join("in/*_left.png"))
        .arg("--right")
        .arg(dir.path().join("in/*_right.png"))
        .arg("--calib")
        .arg(&calib)
        .args(["--rectified", "-q", "-o"])
        .arg(&one)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    // The array's tasks, as Slurm would start them (any order).
    let sharded = dir.path().join("sharded");
    for task in [3, 1, 4, 2] {
        let mut cmd = Command::new("bash");
        cmd.arg(example("stereo-depth-array.sbatch"))
            .env("SLURM_ARRAY_TASK_ID", task.to_string())
            .env("SLURM_ARRAY_TASK_COUNT", SHARDS.to_string())
            .env("SLURM_CPUS_PER_TASK", "1");
        settings(&mut cmd, dir.path(), &calib, &sharded);
        let o = cmd.output().unwrap();
        assert!(
            o.status.success(),
            "task {task}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    // Each shard wrote its own summary; merged, they are the one run's.
    for k in 1..=SHARDS {
        assert!(sharded.join(format!("summary-{k}-of-{SHARDS}.json")).is_file());
    }
    let o = Command::new(bin())
        .arg("merge")
        .arg("-o")
        .arg(&sharded)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_as_one_run(&one, &sharded);

    // Outside a job array the script says how to start it.
    let mut cmd = Command::new("bash");
    cmd.arg(example("stereo-depth-array.sbatch"))
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("SLURM_ARRAY_TASK_COUNT");
    settings(&mut cmd, dir.path(), &calib, &dir.path().join("never"));
    let o = cmd.output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("sbatch --array=1-N"));

    // The GNU parallel example, where GNU parallel is installed (CI installs it).
    if Command::new("parallel")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
    {
        let by_parallel = dir.path().join("parallel");
        let mut cmd = Command::new("bash");
        cmd.arg(example("stereo-depth-parallel.sh"))
            .env("N", SHARDS.to_string());
        settings(&mut cmd, dir.path(), &calib, &by_parallel);
        let o = cmd.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_same_as_one_run(&one, &by_parallel);
    } else {
        eprintln!("GNU parallel is not installed: its example is not run here");
    }
}
