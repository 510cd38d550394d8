//! `-q` and `-v`: one set of flags and one process-wide level.
//!
//! - **quiet** (`-q`): errors and warnings only. No progress bar, no result line; the data a
//!   command is asked to print on stdout (`stereo-depth eval`'s JSON, `completions`, `man`)
//!   is still printed.
//! - **normal**: a progress bar on a terminal and the result line(s) the tool prints today.
//! - **verbose** (`-v`): the result line(s), and on stderr the parameter set used, one line per
//!   pair / frame / view as it is done, and the time of each stage at the end. The progress
//!   bar is left out: the lines say how far the run is.

use std::sync::atomic::{AtomicU8, Ordering};

/// How much a tool prints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default)]
pub enum Level {
    /// `-q`: errors and warnings only.
    Quiet,
    /// Progress bar and result lines.
    #[default]
    Normal,
    /// `-v`: also parameters, a line per item and stage times (stderr).
    Verbose,
}

/// `-q` / `--quiet` and `-v` / `--verbose`, flattened into every tool's top-level parser.
/// Both are global: they may be given before or after a subcommand.
#[derive(clap::Args, Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Verbosity {
    /// Print errors and warnings only: no progress bar, no result line.
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    pub quiet: bool,
    /// Also print (on stderr) the parameters used, a line per pair, frame or view, and the
    /// time of each stage; no progress bar.
    #[arg(short, long, global = true)]
    pub verbose: bool,
}

impl Verbosity {
    /// The level these flags ask for.
    pub fn level(&self) -> Level {
        if self.quiet {
            Level::Quiet
        } else if self.verbose {
            Level::Verbose
        } else {
            Level::Normal
        }
    }

    /// Make these flags the process-wide level (call once, right after parsing).
    pub fn install(&self) -> Level {
        let level = self.level();
        set_level(level);
        level
    }
}

/// True for `-q`, `--quiet`, `-v` and `--verbose`: [`with_default_subcommand`] looks past
/// them for the first word (`stereo-depth -q --left ...`).
fn is_verbosity_flag(arg: &str) -> bool {
    matches!(arg, "-q" | "--quiet" | "-v" | "--verbose")
}

/// `args` (the program's, its name first) with `default` inserted as the subcommand when the
/// first word past the verbosity flags is not one of `subcommands`: `stereo-depth -q --left
/// ...` runs `stereo-depth compute -q --left ...`. Without arguments nothing is inserted, so
/// the tool prints its help.
pub fn with_default_subcommand(
    mut args: Vec<std::ffi::OsString>,
    subcommands: &[&str],
    default: &str,
) -> Vec<std::ffi::OsString> {
    let first = args
        .iter()
        .skip(1)
        .find(|a| !a.to_str().is_some_and(is_verbosity_flag))
        .and_then(|a| a.to_str());
    if args.len() > 1 && !first.is_some_and(|f| subcommands.contains(&f)) {
        args.insert(1, default.into());
    }
    args
}

static LEVEL: AtomicU8 = AtomicU8::new(1);

/// Set the process-wide level (the default is [`Level::Normal`]).
pub fn set_level(level: Level) {
    let v = match level {
        Level::Quiet => 0,
        Level::Normal => 1,
        Level::Verbose => 2,
    };
    LEVEL.store(v, Ordering::Relaxed);
}

/// The process-wide level.
pub fn level() -> Level {
    match LEVEL.load(Ordering::Relaxed) {
        0 => Level::Quiet,
        1 => Level::Normal,
        _ => Level::Verbose,
    }
}

/// True under `-q`.
pub fn quiet() -> bool {
    level() == Level::Quiet
}

/// True under `-v`.
pub fn verbose() -> bool {
    level() == Level::Verbose
}

/// `bar`, hidden unless the level is normal (under `-q` there is no bar; under `-v` the
/// per-item lines take its place). indicatif itself draws only on a terminal.
pub fn progress(bar: indicatif::ProgressBar) -> indicatif::ProgressBar {
    if level() != Level::Normal {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar
}

/// The `-v` line of stage times: `times: read 0.120 s, match 1.402 s` (seconds).
pub fn stage_times(stages: &[(&str, f64)]) -> String {
    let parts: Vec<String> = stages
        .iter()
        .map(|(name, s)| format!("{name} {s:.3} s"))
        .collect();
    format!("times: {}", parts.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_subcommand_goes_before_the_first_word_that_is_not_one() {
        let run = |words: &[&str]| -> Vec<String> {
            let args = words.iter().map(std::ffi::OsString::from).collect();
            with_default_subcommand(args, &["compute", "eval"], "compute")
                .into_iter()
                .map(|a| a.to_string_lossy().into_owned())
                .collect()
        };
        assert_eq!(
            run(&["t", "-q", "--left", "l"]),
            ["t", "compute", "-q", "--left", "l"]
        );
        assert_eq!(run(&["t", "-v", "eval", "x"]), ["t", "-v", "eval", "x"]);
        assert_eq!(run(&["t"]), ["t"]);
        assert_eq!(run(&["t", "-q"]), ["t", "compute", "-q"]);
    }

    #[test]
    fn flags_map_to_levels() {
        let v = |quiet, verbose| Verbosity { quiet, verbose }.level();
        assert_eq!(v(false, false), Level::Normal);
        assert_eq!(v(true, false), Level::Quiet);
        assert_eq!(v(false, true), Level::Verbose);
    }

    #[test]
    fn stage_times_reads_as_one_line() {
        assert_eq!(
            stage_times(&[("read", 0.12), ("match", 1.4021)]),
            "times: read 0.120 s, match 1.402 s"
        );
    }
}
