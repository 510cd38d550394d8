//! The command-line conventions every tool of the toolkit shares, written once (the rules are
//! in `docs/conventions.md`, "The command line"):
//!
//! - [`Verbosity`]: `-q` / `--quiet` and `-v` / `--verbose` on every tool and subcommand, and
//!   the process-wide [`level`] that the tools' code (and the libraries' progress bars) read.
//! - [`progress`]: a progress bar shown only at the normal level, on a terminal.
//! - [`generate`]: `TOOL completions SHELL` and `TOOL man [--dir DIR]`, shell completions and
//!   man pages generated from the tool's own clap definitions (`scripts/install.sh` installs
//!   them).
//! - [`suggest`]: the closest known name to a mistyped one ("did you mean `block_size`?").
//! - [`selftest`]: the checks each tool's tests run on its binary (versions, completions,
//!   man pages).
//!
//! Pure Rust (clap, indicatif, strsim): no OpenCV.
//!
//! # Conventions
//! See `docs/conventions.md`.

pub mod generate;
pub mod selftest;
pub mod suggest;
mod verbosity;

pub use generate::intercept;
pub use verbosity::{
    level, progress, quiet, set_level, stage_times, verbose, with_default_subcommand, Level, Verbosity,
};

/// Print a line on stderr when the run is verbose (`-v`): the parameters used, one line per
/// pair, frame or view, the time of each stage. Takes `eprintln!`'s arguments.
#[macro_export]
macro_rules! verbose {
    ($($arg:tt)*) => {
        if $crate::verbose() {
            eprintln!($($arg)*);
        }
    };
}

/// Print a line on stderr unless the run is quiet (`-q`): a note on what the tool does
/// (never a warning or an error: those are printed at every level). Takes `eprintln!`'s
/// arguments.
#[macro_export]
macro_rules! note {
    ($($arg:tt)*) => {
        if !$crate::quiet() {
            eprintln!($($arg)*);
        }
    };
}
