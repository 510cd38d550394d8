//! Shell completions and man pages generated from a tool's own clap definitions.
//!
//! Every tool answers two hidden commands before its own argument parsing:
//! - `TOOL completions SHELL` prints the completion script for `bash`, `zsh`, `fish`,
//!   `elvish` or `powershell` on stdout (`clap_complete`);
//! - `TOOL man` prints the tool's man page (roff, section 1) on stdout, and
//!   `TOOL man --dir DIR` writes `TOOL.1` and one `TOOL-SUBCOMMAND.1` per subcommand into
//!   `DIR` (`clap_mangen`).
//!
//! They are hidden (not in `--help`: they are for installers, see `scripts/install.sh`) and
//! taken only as the first argument, which no tool otherwise accepts as a word.

use std::ffi::OsString;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{value_parser, Arg, Command};
use clap_complete::Shell;

/// The first argument that asks for a completion script.
pub const COMPLETIONS: &str = "completions";
/// The first argument that asks for man pages.
pub const MAN: &str = "man";

/// Answer `completions SHELL` or `man [--dir DIR]` when the process was started with one of
/// them as its first argument; `None` otherwise (the tool parses its arguments as usual).
/// `command` builds the tool's clap command (`Cli::command()`), only when it is needed.
pub fn intercept(command: impl FnOnce() -> Command) -> Option<ExitCode> {
    let args: Vec<OsString> = std::env::args_os().collect();
    intercept_from(&args, command)
}

/// [`intercept`] for explicit arguments (`args[0]` is the program).
pub fn intercept_from(args: &[OsString], command: impl FnOnce() -> Command) -> Option<ExitCode> {
    let which = args.get(1)?.to_str()?;
    if which != COMPLETIONS && which != MAN {
        return None;
    }
    let cmd = command();
    let name = cmd.get_name().to_owned();
    let rest = &args[2..];
    let mut stdout = std::io::stdout().lock();
    let result = if which == COMPLETIONS {
        let m = completions_command(&name).get_matches_from(prefixed(COMPLETIONS, rest));
        let shell = m.get_one::<Shell>("shell").copied().unwrap_or(Shell::Bash);
        write_completions(cmd, shell, &mut stdout)
    } else {
        let m = man_command(&name).get_matches_from(prefixed(MAN, rest));
        match m.get_one::<PathBuf>("dir") {
            Some(dir) => write_man_pages(cmd, dir).map(|files| {
                for f in files {
                    let _ = writeln!(stdout, "{}", f.display());
                }
            }),
            None => write_man(cmd, &mut stdout),
        }
    };
    match result {
        Ok(()) => Some(ExitCode::SUCCESS),
        // `| head` closed the pipe: what was asked for was taken.
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Some(ExitCode::SUCCESS),
        Err(e) => {
            eprintln!("{name}: error: {which}: {e}");
            Some(ExitCode::FAILURE)
        }
    }
}

fn prefixed(first: &str, rest: &[OsString]) -> Vec<OsString> {
    std::iter::once(OsString::from(first))
        .chain(rest.iter().cloned())
        .collect()
}

fn completions_command(tool: &str) -> Command {
    Command::new(COMPLETIONS)
        .bin_name(format!("{tool} {COMPLETIONS}"))
        .about(format!("Print {tool}'s shell completion script on stdout"))
        .arg(
            Arg::new("shell")
                .required(true)
                .value_parser(value_parser!(Shell))
                .help("bash, zsh, fish, elvish or powershell"),
        )
}

fn man_command(tool: &str) -> Command {
    Command::new(MAN)
        .bin_name(format!("{tool} {MAN}"))
        .about(format!(
            "Print {tool}'s man page on stdout, or write every page into a folder"
        ))
        .arg(
            Arg::new("dir")
                .long("dir")
                .value_name("DIR")
                .value_parser(value_parser!(PathBuf))
                .help("Write TOOL.1 and TOOL-SUBCOMMAND.1 into DIR (created if missing); prints the files"),
        )
}

/// The completion script of `cmd` for `shell`.
pub fn write_completions(
    mut cmd: Command,
    shell: Shell,
    out: &mut dyn std::io::Write,
) -> std::io::Result<()> {
    let name = cmd.get_name().to_owned();
    let mut buf = Vec::new();
    clap_complete::generate(shell, &mut cmd, name, &mut buf);
    out.write_all(&buf)?;
    out.flush()
}

/// The man page of `cmd` itself (its subcommands are listed in it, with their own pages
/// from [`write_man_pages`]).
pub fn write_man(cmd: Command, out: &mut dyn std::io::Write) -> std::io::Result<()> {
    let mut buf = Vec::new();
    // As `generate_to` renders it: no `help` pseudo-subcommand (there is no page for it).
    clap_mangen::Man::new(cmd.disable_help_subcommand(true)).render(&mut buf)?;
    out.write_all(&buf)?;
    out.flush()
}

/// Write `NAME.1` and `NAME-SUBCOMMAND.1` for every (visible) subcommand into `dir`;
/// returns the files written, sorted.
pub fn write_man_pages(cmd: Command, dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    clap_mangen::generate_to(cmd.clone(), dir)?;
    let name = cmd.get_name().to_owned();
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| {
            p.file_name().and_then(|f| f.to_str()).is_some_and(|f| {
                f.ends_with(".1") && (f == format!("{name}.1") || f.starts_with(&format!("{name}-")))
            })
        })
        .collect();
    files.sort();
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tool() -> Command {
        Command::new("demo-tool")
            .version("1.0")
            .about("A demo")
            .arg(Arg::new("left").long("left").help("Left image"))
            .subcommand(Command::new("eval").about("Evaluate"))
    }

    #[test]
    fn other_first_arguments_are_left_to_the_tool() {
        let args: Vec<OsString> = ["demo-tool", "--left", "x.png"]
            .iter()
            .map(OsString::from)
            .collect();
        assert!(intercept_from(&args, tool).is_none());
        let args: Vec<OsString> = vec!["demo-tool".into()];
        assert!(intercept_from(&args, tool).is_none());
    }

    #[test]
    fn bash_completion_names_the_flags() {
        let mut buf = Vec::new();
        write_completions(tool(), Shell::Bash, &mut buf).unwrap();
        let text = String::from_utf8(buf).unwrap();
        assert!(text.contains("--left"), "{text}");
        assert!(text.contains("eval"), "{text}");
    }

    #[test]
    fn man_pages_per_subcommand() {
        let dir = tempfile::tempdir().unwrap();
        let files = write_man_pages(tool(), dir.path()).unwrap();
        let names: Vec<String> = files
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["demo-tool-eval.1", "demo-tool.1"]);
        let page = std::fs::read_to_string(&files[1]).unwrap();
        assert!(page.starts_with(".ie") || page.contains(".TH"), "{page}");
    }
}
