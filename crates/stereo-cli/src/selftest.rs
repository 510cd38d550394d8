//! Checks every tool's test suite runs on its own binary: the command-line conventions hold
//! (`--version` on the tool and every subcommand, a bash completion, man pages a man reader
//! takes). Panics with what went wrong; for tests only.

use std::path::Path;
use std::process::Command;

fn run(exe: &Path, args: &[&str]) -> std::process::Output {
    Command::new(exe)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", exe.display()))
}

fn stdout_of(exe: &Path, args: &[&str]) -> String {
    let out = run(exe, args);
    assert!(
        out.status.success(),
        "{} {}: exit {:?}\n{}",
        exe.display(),
        args.join(" "),
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// `TOOL --version` and `TOOL SUB --version` for every `subcommand` print `TOOL VERSION`.
pub fn check_versions(exe: &Path, tool: &str, version: &str, subcommands: &[&str]) {
    let want = format!("{tool} {version}");
    assert_eq!(stdout_of(exe, &["--version"]).trim(), want);
    for sub in subcommands {
        let got = stdout_of(exe, &[sub, "--version"]);
        assert!(
            got.trim().ends_with(version) && got.contains(tool),
            "{tool} {sub} --version: {got}"
        );
    }
}

/// `TOOL completions bash` is a non-empty script that completes `TOOL` and knows `-q`, `-v`
/// and `flag` (a long flag of the tool); zsh and fish scripts are produced too.
pub fn check_completions(exe: &Path, tool: &str, flag: &str) {
    let bash = stdout_of(exe, &["completions", "bash"]);
    assert!(!bash.trim().is_empty(), "{tool}: empty bash completion");
    assert!(
        bash.contains("complete -F") && bash.contains(tool),
        "{tool}: not a bash completion:\n{bash}"
    );
    for f in ["--quiet", "--verbose", flag] {
        assert!(bash.contains(f), "{tool}: the bash completion lacks {f}");
    }
    if let Some(bash_exe) = which("bash") {
        // The script parses: bash -n.
        let dir = tempfile_dir();
        let path = dir.join(format!("{tool}.bash"));
        std::fs::write(&path, &bash).expect("write the completion");
        let ok = Command::new(bash_exe)
            .arg("-n")
            .arg(&path)
            .status()
            .expect("bash -n");
        assert!(ok.success(), "{tool}: bash -n rejects the completion script");
        let _ = std::fs::remove_dir_all(dir);
    }
    for shell in ["zsh", "fish"] {
        assert!(
            !stdout_of(exe, &["completions", shell]).trim().is_empty(),
            "{tool}: empty {shell} completion"
        );
    }
    let bad = run(exe, &["completions", "tcsh"]);
    assert!(
        !bad.status.success(),
        "{tool}: completions tcsh should be refused"
    );
}

/// `TOOL man --dir DIR` writes `TOOL.1` (and one page per subcommand) that a man reader
/// renders: `man -l` where man is installed, else groff, else a roff sanity check. The main
/// page names the tool and `--verbose`.
pub fn check_man_pages(exe: &Path, tool: &str, subcommands: &[&str]) {
    let dir = tempfile_dir();
    let listed = stdout_of(exe, &["man", "--dir", &dir.display().to_string()]);
    let mut want = vec![format!("{tool}.1")];
    want.extend(subcommands.iter().map(|s| format!("{tool}-{s}.1")));
    for page in &want {
        let path = dir.join(page);
        assert!(
            path.is_file(),
            "{tool}: {page} was not written (listed: {listed})"
        );
        let text = std::fs::read_to_string(&path).expect("read the page");
        assert!(text.contains(".TH"), "{page}: no .TH header");
        assert!(
            text.contains(".SH NAME") || text.contains(".SH \"NAME\""),
            "{page}: no NAME section"
        );
        let rendered = render(&path);
        if let Some(r) = rendered {
            assert!(
                r.contains(tool),
                "{page}: the rendered page does not name {tool}:\n{r}"
            );
        }
    }
    let main = std::fs::read_to_string(dir.join(format!("{tool}.1"))).expect("main page");
    assert!(main.contains("verbose"), "{tool}.1 lacks --verbose");
    assert_eq!(
        stdout_of(exe, &["man"]),
        main,
        "{tool} man: stdout differs from {tool}.1"
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// The page as text, through `man -l` or groff; `None` when neither is installed (the roff
/// checks above are all there is then).
fn render(page: &Path) -> Option<String> {
    if which("man").is_some() {
        let out = Command::new("man")
            .arg("-l")
            .arg(page)
            .env("MANPAGER", "cat")
            .env("PAGER", "cat")
            .env("MANWIDTH", "100")
            .output()
            .expect("man -l");
        assert!(
            out.status.success(),
            "man -l {}: {}",
            page.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        return Some(String::from_utf8_lossy(&out.stdout).into_owned());
    }
    if which("groff").is_some() {
        let out = Command::new("groff")
            .args(["-man", "-Tutf8", "-ww"])
            .arg(page)
            .output()
            .expect("groff");
        assert!(
            out.status.success(),
            "groff {}: {}",
            page.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        return Some(String::from_utf8_lossy(&out.stdout).into_owned());
    }
    None
}

fn which(program: &str) -> Option<std::path::PathBuf> {
    std::env::var_os("PATH")?
        .to_str()?
        .split(':')
        .map(|d| Path::new(d).join(program))
        .find(|p| p.is_file())
}

fn tempfile_dir() -> std::path::PathBuf {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!(
        "stereo-cli-selftest-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}
