//! The one rule every tool applies to its output paths, before any work:
//!
//! 1. An output never replaces an input: a file output may not be an input file, a folder
//!    output may not hold an input at a name the tool writes (compared on canonical paths, so
//!    `./a/../left.png` and a symbolic link are caught).
//! 2. A folder output may not be the folder an input is in (outputs would mix with the
//!    inputs and be picked up by the next glob), unless `--force`.
//! 3. A folder that already holds ground truth (a `stereo-synth` set: `scene.toml`) or
//!    another tool's outputs is refused unless `--force`; an existing file that would be
//!    replaced inside a ground-truth folder likewise.
//! 4. A file output may not be an existing folder, a folder output not an existing file, and
//!    two outputs of one run may not be the same path.
//!
//! Errors name the argument, the path and the rule.

use std::ffi::OsStr;
use std::path::{Component, Path, PathBuf};

use thiserror::Error;

/// The tools of the toolkit, as producers of output folders.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tool {
    StereoCalib,
    StereoDepth,
    ForcepsTrack,
    StereoSynth,
}

impl Tool {
    fn name(self) -> &'static str {
        match self {
            Tool::StereoCalib => "stereo-calib",
            Tool::StereoDepth => "stereo-depth",
            Tool::ForcepsTrack => "forceps-track",
            Tool::StereoSynth => "stereo-synth",
        }
    }

    /// A file only this tool writes into its output folders, which marks a folder as its.
    fn marker(self) -> Option<&'static str> {
        match self {
            Tool::StereoDepth => Some("disparity_color.png"),
            Tool::StereoSynth => Some(GROUND_TRUTH_MARKER),
            Tool::StereoCalib | Tool::ForcepsTrack => None,
        }
    }
}

/// Every `stereo-synth` set holds its scene description next to its ground truth.
pub const GROUND_TRUTH_MARKER: &str = "scene.toml";

const TOOLS: [Tool; 4] = [
    Tool::StereoCalib,
    Tool::StereoDepth,
    Tool::ForcepsTrack,
    Tool::StereoSynth,
];

/// One input of a run: the argument that named it and the file (or folder).
#[derive(Debug, Clone)]
pub struct Input {
    pub arg: String,
    pub path: PathBuf,
}

impl Input {
    pub fn new(arg: impl Into<String>, path: impl Into<PathBuf>) -> Self {
        Self {
            arg: arg.into(),
            path: path.into(),
        }
    }
}

/// What an output argument names.
#[derive(Debug, Clone)]
pub enum OutputKind {
    /// One file.
    File,
    /// A folder the tool writes these files into (relative paths; sub-folders allowed).
    Folder { writes: Vec<PathBuf> },
}

/// One output of a run: the argument, the path and whether it is a file or a folder.
#[derive(Debug, Clone)]
pub struct Output {
    pub arg: String,
    pub path: PathBuf,
    pub kind: OutputKind,
}

impl Output {
    pub fn file(arg: impl Into<String>, path: impl Into<PathBuf>) -> Self {
        Self {
            arg: arg.into(),
            path: path.into(),
            kind: OutputKind::File,
        }
    }

    pub fn folder<P: Into<PathBuf>>(
        arg: impl Into<String>,
        path: impl Into<PathBuf>,
        writes: impl IntoIterator<Item = P>,
    ) -> Self {
        Self {
            arg: arg.into(),
            path: path.into(),
            kind: OutputKind::Folder {
                writes: writes.into_iter().map(Into::into).collect(),
            },
        }
    }
}

/// Why an output path is refused; each names the argument, the path and the rule.
#[derive(Debug, Error)]
pub enum OutputError {
    #[error("{arg} {}: is the input {input_arg} {}; an output never replaces an input", path.display(), input.display())]
    IsInput {
        arg: String,
        path: PathBuf,
        input_arg: String,
        input: PathBuf,
    },
    #[error("{arg} {}: writing {} there would replace the input {input_arg}; an output never replaces an input", path.display(), file.display())]
    WouldReplaceInput {
        arg: String,
        path: PathBuf,
        file: PathBuf,
        input_arg: String,
    },
    #[error("{arg} {}: is the folder of the input {input_arg} {}; outputs would mix with the inputs (choose another folder, or --force)", path.display(), input.display())]
    InputFolder {
        arg: String,
        path: PathBuf,
        input_arg: String,
        input: PathBuf,
    },
    #[error("{arg} {}: holds {what} ({marker}); choose another folder, or --force to write over it", path.display())]
    Occupied {
        arg: String,
        path: PathBuf,
        what: String,
        marker: String,
    },
    #[error("{arg} {}: is a folder; {arg} takes a file name", path.display())]
    IsFolder { arg: String, path: PathBuf },
    #[error("{arg} {}: is a file; {arg} takes a folder", path.display())]
    IsFile { arg: String, path: PathBuf },
    #[error("{arg} and {other_arg} are the same path {}; each output needs its own", path.display())]
    SameOutput {
        arg: String,
        other_arg: String,
        path: PathBuf,
    },
    #[error("{arg} {}: {source}", path.display())]
    Io {
        arg: String,
        path: PathBuf,
        source: std::io::Error,
    },
}

/// Check the outputs of one run of `tool` against its inputs and the file system (the rule
/// in the module documentation). `force` lifts rules 2 and 3, never 1 or 4.
pub fn check_outputs(
    tool: Tool,
    inputs: &[Input],
    outputs: &[Output],
    force: bool,
) -> Result<(), OutputError> {
    let canon_inputs: Vec<(&Input, PathBuf)> = inputs.iter().map(|i| (i, canonical(&i.path))).collect();
    let mut seen: Vec<(&str, PathBuf)> = Vec::new();
    for out in outputs {
        let target = canonical(&out.path);
        if let Some((other, _)) = seen.iter().find(|(_, p)| *p == target) {
            return Err(OutputError::SameOutput {
                arg: out.arg.clone(),
                other_arg: (*other).to_owned(),
                path: out.path.clone(),
            });
        }
        seen.push((&out.arg, target.clone()));
        match &out.kind {
            OutputKind::File => check_file(out, &target, &canon_inputs, force)?,
            OutputKind::Folder { writes } => check_folder(tool, out, &target, writes, &canon_inputs, force)?,
        }
    }
    Ok(())
}

fn check_file(
    out: &Output,
    target: &Path,
    inputs: &[(&Input, PathBuf)],
    force: bool,
) -> Result<(), OutputError> {
    if out.path.is_dir() {
        return Err(OutputError::IsFolder {
            arg: out.arg.clone(),
            path: out.path.clone(),
        });
    }
    if let Some((input, _)) = inputs.iter().find(|(_, p)| p == target) {
        return Err(OutputError::IsInput {
            arg: out.arg.clone(),
            path: out.path.clone(),
            input_arg: input.arg.clone(),
            input: input.path.clone(),
        });
    }
    // An existing file of a ground-truth set is truth, not a previous output.
    if !force && out.path.is_file() {
        if let Some(dir) = target.parent() {
            if dir.join(GROUND_TRUTH_MARKER).is_file() {
                return Err(OutputError::Occupied {
                    arg: out.arg.clone(),
                    path: out.path.clone(),
                    what: format!(
                        "an existing file of a stereo-synth set with its ground truth in {}",
                        dir.display()
                    ),
                    marker: GROUND_TRUTH_MARKER.into(),
                });
            }
        }
    }
    Ok(())
}

fn check_folder(
    tool: Tool,
    out: &Output,
    target: &Path,
    writes: &[PathBuf],
    inputs: &[(&Input, PathBuf)],
    force: bool,
) -> Result<(), OutputError> {
    if out.path.exists() && !out.path.is_dir() {
        return Err(OutputError::IsFile {
            arg: out.arg.clone(),
            path: out.path.clone(),
        });
    }
    for file in writes {
        let written = normalise(&target.join(file));
        if let Some((input, _)) = inputs
            .iter()
            .find(|(_, p)| *p == written || p.starts_with(&written))
        {
            return Err(OutputError::WouldReplaceInput {
                arg: out.arg.clone(),
                path: out.path.clone(),
                file: file.clone(),
                input_arg: input.arg.clone(),
            });
        }
    }
    if force {
        return Ok(());
    }
    if let Some((input, _)) = inputs
        .iter()
        .find(|(_, p)| p.parent() == Some(target) || p == target)
    {
        return Err(OutputError::InputFolder {
            arg: out.arg.clone(),
            path: out.path.clone(),
            input_arg: input.arg.clone(),
            input: input.path.clone(),
        });
    }
    if !out.path.is_dir() {
        return Ok(());
    }
    if out.path.join(GROUND_TRUTH_MARKER).is_file() {
        return Err(OutputError::Occupied {
            arg: out.arg.clone(),
            path: out.path.clone(),
            what: "a stereo-synth set with its ground truth".into(),
            marker: GROUND_TRUTH_MARKER.into(),
        });
    }
    for other in TOOLS.into_iter().filter(|t| *t != tool) {
        if let Some(marker) = other.marker() {
            if out.path.join(marker).is_file() {
                return Err(OutputError::Occupied {
                    arg: out.arg.clone(),
                    path: out.path.clone(),
                    what: format!("{}'s outputs", other.name()),
                    marker: marker.into(),
                });
            }
        }
    }
    Ok(())
}

/// The canonical form of `path`, which need not exist: the deepest existing ancestor is
/// canonicalised (symbolic links resolved) and the rest appended with `.` and `..` folded.
pub fn canonical(path: &Path) -> PathBuf {
    if let Ok(p) = path.canonicalize() {
        return p;
    }
    let absolute = normalise(&if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir()
            .map(|d| d.join(path))
            .unwrap_or_else(|_| path.to_path_buf())
    });
    let mut rest: Vec<&OsStr> = Vec::new();
    let mut base = absolute.as_path();
    loop {
        if let Ok(c) = base.canonicalize() {
            let mut out = c;
            for part in rest.iter().rev() {
                out.push(part);
            }
            return normalise(&out);
        }
        match (base.parent(), base.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name);
                base = parent;
            }
            _ => return absolute,
        }
    }
}

/// Fold `.` and `..` without touching the file system.
fn normalise(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            other => out.push(other.as_os_str()),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn files(dir: &Path, names: &[&str]) {
        for n in names {
            std::fs::write(dir.join(n), b"x").unwrap();
        }
    }

    #[test]
    fn a_file_output_equal_to_an_input_is_refused_even_with_force() {
        let dir = tempfile::tempdir().unwrap();
        files(dir.path(), &["scope.mp4"]);
        let video = dir.path().join("scope.mp4");
        let indirect = dir.path().join("sub/../scope.mp4");
        std::fs::create_dir(dir.path().join("sub")).unwrap();
        let e = check_outputs(
            Tool::ForcepsTrack,
            &[Input::new("--video", &video)],
            &[Output::file("--annotated", &indirect)],
            true,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("--annotated ") && e.contains("is the input --video"),
            "{e}"
        );
    }

    #[cfg(unix)]
    #[test]
    fn a_symbolic_link_to_an_input_is_the_input() {
        let dir = tempfile::tempdir().unwrap();
        files(dir.path(), &["calib.toml"]);
        let link = dir.path().join("link.toml");
        std::os::unix::fs::symlink(dir.path().join("calib.toml"), &link).unwrap();
        let e = check_outputs(
            Tool::ForcepsTrack,
            &[Input::new("--calib", dir.path().join("calib.toml"))],
            &[Output::file("--summary", &link)],
            false,
        )
        .unwrap_err();
        assert!(matches!(e, OutputError::IsInput { .. }), "{e}");
    }

    #[test]
    fn a_folder_that_would_replace_an_input_is_refused_even_with_force() {
        let dir = tempfile::tempdir().unwrap();
        files(dir.path(), &["disparity.png", "right.png"]);
        let e = check_outputs(
            Tool::StereoDepth,
            &[
                Input::new("--left", dir.path().join("disparity.png")),
                Input::new("--right", dir.path().join("right.png")),
            ],
            &[Output::folder(
                "-o",
                dir.path(),
                ["disparity.png", "summary.json"],
            )],
            true,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("would replace the input --left"), "{e}");
    }

    #[test]
    fn the_inputs_folder_and_occupied_folders_need_force() {
        let dir = tempfile::tempdir().unwrap();
        files(
            dir.path(),
            &["left.png", "right.png", "scene.toml", "disparity.pfm"],
        );
        let inputs = [
            Input::new("--left", dir.path().join("left.png")),
            Input::new("--right", dir.path().join("right.png")),
        ];
        let out = [Output::folder("-o", dir.path(), ["disparity.pfm"])];
        let e = check_outputs(Tool::StereoDepth, &inputs, &out, false).unwrap_err();
        assert!(matches!(e, OutputError::InputFolder { .. }), "{e}");
        check_outputs(Tool::StereoDepth, &inputs, &out, true).unwrap();
        // Inputs elsewhere: the set's ground truth is what stops it.
        let e = check_outputs(Tool::StereoDepth, &[], &out, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("ground truth") && e.contains("scene.toml"), "{e}");
        // stereo-synth onto its own existing set too.
        let e = check_outputs(Tool::StereoSynth, &[], &out, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("ground truth"), "{e}");
    }

    #[test]
    fn another_tools_folder_needs_force_but_a_tools_own_does_not() {
        let dir = tempfile::tempdir().unwrap();
        files(dir.path(), &["disparity_color.png", "disparity.pfm"]);
        let out = [Output::folder("--out", dir.path(), ["left.png", "disparity.pfm"])];
        let e = check_outputs(Tool::StereoSynth, &[], &out, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("stereo-depth's outputs"), "{e}");
        check_outputs(Tool::StereoDepth, &[], &out, false).unwrap();
        check_outputs(Tool::StereoSynth, &[], &out, true).unwrap();
    }

    #[test]
    fn a_file_of_a_ground_truth_set_is_not_replaced_without_force() {
        let dir = tempfile::tempdir().unwrap();
        files(dir.path(), &["scene.toml", "truth.toml"]);
        let out = [Output::file("-o", dir.path().join("truth.toml"))];
        let e = check_outputs(Tool::StereoCalib, &[], &out, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("ground truth"), "{e}");
        // A new file next to it is fine.
        check_outputs(
            Tool::StereoCalib,
            &[],
            &[Output::file("-o", dir.path().join("fit.toml"))],
            false,
        )
        .unwrap();
    }

    #[test]
    fn kinds_and_duplicates() {
        let dir = tempfile::tempdir().unwrap();
        files(dir.path(), &["a.csv"]);
        let e = check_outputs(Tool::ForcepsTrack, &[], &[Output::file("-o", dir.path())], false).unwrap_err();
        assert!(matches!(e, OutputError::IsFolder { .. }), "{e}");
        let e = check_outputs(
            Tool::StereoDepth,
            &[],
            &[Output::folder("-o", dir.path().join("a.csv"), ["x"])],
            false,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("is a file; -o takes a folder"), "{e}");
        let e = check_outputs(
            Tool::ForcepsTrack,
            &[],
            &[
                Output::file("-o", dir.path().join("t.csv")),
                Output::file("--summary", dir.path().join("./t.csv")),
            ],
            false,
        )
        .unwrap_err();
        assert!(matches!(e, OutputError::SameOutput { .. }), "{e}");
    }

    #[test]
    fn canonical_of_a_missing_path_folds_dots() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().canonicalize().unwrap();
        assert_eq!(
            canonical(&dir.path().join("x/../y/./z.txt")),
            base.join("y/z.txt")
        );
    }
}
