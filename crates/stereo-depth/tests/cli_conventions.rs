//! The command-line conventions (docs/conventions.md, "The command line"): `--version` on
//! the tool and every subcommand, shell completions and man pages generated from the clap
//! definitions (what scripts/install.sh installs).

use std::path::Path;

const EXE: &str = env!("CARGO_BIN_EXE_stereo-depth");
const SUBCOMMANDS: &[&str] = &["compute", "eval", "tune", "merge"];

#[test]
fn version_on_the_tool_and_every_subcommand() {
    stereo_cli::selftest::check_versions(
        Path::new(EXE),
        "stereo-depth",
        env!("CARGO_PKG_VERSION"),
        SUBCOMMANDS,
    );
}

#[test]
fn completions_for_bash_zsh_and_fish() {
    stereo_cli::selftest::check_completions(Path::new(EXE), "stereo-depth", "--num-disparities");
}

#[test]
fn man_pages_that_man_reads() {
    stereo_cli::selftest::check_man_pages(Path::new(EXE), "stereo-depth", SUBCOMMANDS);
}

fn small_pair(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    use stereo_synth::pair::{render_pair, PairScene};
    let scene = PairScene {
        width: 160,
        height: 120,
        focal_px: 150.0,
        baseline_mm: 60.0,
        min_disparity_px: 4.0,
        max_disparity_px: 24.0,
        objects: 2,
        supersample: 1,
        ..PairScene::default()
    };
    let pair = render_pair(&scene, 5).expect("render");
    let (l, r) = (dir.join("left.png"), dir.join("right.png"));
    stereo_cv::io::write_image(&l, &pair.left).expect("write");
    stereo_cv::io::write_image(&r, &pair.right).expect("write");
    (l, r)
}

fn depth(args: &[&std::ffi::OsStr]) -> std::process::Output {
    std::process::Command::new(EXE)
        .args(args)
        .output()
        .expect("run stereo-depth")
}

/// `-q` prints nothing on success; `-v` prints the parameter set used, a line per pair and
/// the stage times on stderr, and the result line still on stdout; both at once are refused.
#[test]
fn quiet_prints_nothing_and_verbose_prints_parameters_pairs_and_times() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (l, r) = small_pair(dir.path());
    let base = |out: &str| -> Vec<std::ffi::OsString> {
        vec![
            "--left".into(),
            l.clone().into(),
            "--right".into(),
            r.clone().into(),
            "--rectified".into(),
            "--preset".into(),
            "fast".into(),
            "-o".into(),
            dir.path().join(out).into(),
        ]
    };
    let run = |extra: &[&str], out: &str| {
        let mut a: Vec<std::ffi::OsString> = extra.iter().map(Into::into).collect();
        a.extend(base(out));
        let refs: Vec<&std::ffi::OsStr> = a.iter().map(|s| s.as_os_str()).collect();
        depth(&refs)
    };
    let o = run(&["-q"], "q");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(o.stdout.is_empty() && o.stderr.is_empty(), "-q printed: {o:?}");

    let o = run(&["-v", "--set", "blockSize=7"], "v");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("stereo-depth: parameters (preset fast):"), "{err}");
    assert!(
        err.contains("block_size = 7"),
        "the set used, in the toolkit's names: {err}"
    );
    assert!(
        err.contains("% dense") && err.contains("ms: rectify"),
        "a line per pair: {err}"
    );
    assert!(err.contains("stereo-depth: times: rectify"), "stage times: {err}");
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("1 pair(s)"),
        "result line: {o:?}"
    );

    let o = run(&["-q", "-v"], "qv");
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));

    let o = run(&["--set", "matcher.blockSze=7"], "typo");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("unknown key `matcher.blockSze`") && err.contains("did you mean `block_size`?"),
        "{err}"
    );
}

/// scripts/install.sh writes a tool's completions and man pages into the prefix (here with
/// the test's own binary, `--no-build`).
#[test]
fn install_script_writes_completions_and_man_pages() {
    let dir = tempfile::tempdir().expect("temp dir");
    let bin = dir.path().join("bin");
    std::fs::create_dir_all(&bin).expect("bin");
    std::os::unix::fs::symlink(EXE, bin.join("stereo-depth")).expect("link");
    let prefix = dir.path().join("prefix");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/install.sh");
    let o = std::process::Command::new("bash")
        .arg(&script)
        .args(["--no-build", "--tools", "stereo-depth", "--bin-dir"])
        .arg(&bin)
        .arg("--prefix")
        .arg(&prefix)
        .output()
        .expect("run install.sh");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "share/bash-completion/completions/stereo-depth",
        "share/zsh/site-functions/_stereo-depth",
        "share/fish/vendor_completions.d/stereo-depth.fish",
        "share/man/man1/stereo-depth.1",
        "share/man/man1/stereo-depth-compute.1",
    ] {
        let len = std::fs::metadata(prefix.join(f)).map(|m| m.len()).unwrap_or(0);
        assert!(len > 0, "{f} is missing or empty");
    }
    let o = std::process::Command::new("bash")
        .arg(&script)
        .args(["--no-build", "--tools", "stereo-nothing"])
        .output()
        .expect("run install.sh");
    assert_eq!(o.status.code(), Some(2));
}
