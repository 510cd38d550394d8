//! Concealed video damage: a second decode of a video in a child process, whose FFmpeg log
//! tells which frames the decoder had to repair.
//!
//! FFmpeg conceals a damaged frame: `VideoCapture` returns a whole frame, OpenCV reports
//! nothing, and only FFmpeg's own log on stderr says `error while decoding MB 12 5` or
//! `ac-tex damaged`. OpenCV gives no way to read that log in the process, so a tool that
//! calls [`decode_check_entry`] first thing in `main` decodes each video it opens a second
//! time in a child process (the same program, started with an environment variable), on one
//! decoding thread, and reads the child's stderr. The child decodes without converting
//! pixels (`grab`), as far as the tool reads, beside the tool's own work.
//!
//! A process that did not call [`decode_check_entry`] (a library user, a test binary)
//! starts no child and gets no damage warnings.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

use opencv::prelude::*;
use opencv::videoio;

/// Set in the child's environment: the video to decode.
const ENV_VIDEO: &str = "STEREO_CV_DECODE_CHECK";
/// Set in the child's environment: the number of frames to decode at most.
const ENV_FRAMES: &str = "STEREO_CV_DECODE_CHECK_FRAMES";
/// The child's line before each frame it decodes: `MARK index`.
const MARK: &str = "@@stereo-cv-frame";
/// Frames listed by number in a warning; more are counted.
const LISTED: usize = 8;

static ENABLED: AtomicBool = AtomicBool::new(false);

/// Call first thing in a tool's `main`. In a decode-check child this decodes the video it
/// was given and exits; in the tool itself it turns the damage check on for the videos the
/// process opens.
pub fn decode_check_entry() {
    if let Some(video) = std::env::var_os(ENV_VIDEO) {
        let limit = std::env::var(ENV_FRAMES)
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(usize::MAX);
        let code = match decode_all(Path::new(&video), limit) {
            Ok(()) => 0,
            Err(e) => {
                eprintln!("{MARK} failed: {e}");
                2
            }
        };
        std::process::exit(code);
    }
    ENABLED.store(true, Ordering::Relaxed);
}

/// The child's work: grab up to `limit` frames, each announced on stderr first.
fn decode_all(video: &Path, limit: usize) -> opencv::Result<()> {
    let mut cap = videoio::VideoCapture::from_file(video, videoio::CAP_ANY)?;
    let mut index = 0;
    while index < limit {
        eprintln!("{MARK} {index}");
        if !cap.grab()? {
            break;
        }
        index += 1;
    }
    Ok(())
}

/// A running check of one video.
#[derive(Debug)]
pub(super) struct DecodeCheck {
    path: PathBuf,
    child: Child,
    log: Option<JoinHandle<Damage>>,
}

/// What the child's log says.
#[derive(Debug, Default, PartialEq)]
struct Damage {
    /// Frames (decode order, from 0) during whose decoding FFmpeg reported an error.
    frames: Vec<usize>,
    /// The first message, without FFmpeg's `[codec @ 0x...]` prefix.
    first: Option<String>,
    /// The child could not decode at all (its own message).
    failed: Option<String>,
}

impl DecodeCheck {
    /// Start checking `path` (at most `frames` frames), when the process turned checks on.
    /// A child that cannot start means no check, not an error.
    pub(super) fn start(path: &Path, frames: Option<usize>) -> Option<Self> {
        if !ENABLED.load(Ordering::Relaxed) {
            return None;
        }
        let exe = std::env::current_exe().ok()?;
        let mut command = Command::new(exe);
        command
            .env(ENV_VIDEO, path)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        if let Some(n) = frames {
            command.env(ENV_FRAMES, n.to_string());
        }
        // One decoding thread: each message comes out while its own frame is decoded.
        if std::env::var_os("OPENCV_FFMPEG_CAPTURE_OPTIONS").is_none() {
            command.env("OPENCV_FFMPEG_CAPTURE_OPTIONS", "threads;1");
        }
        let mut child = command.spawn().ok()?;
        let stderr = child.stderr.take()?;
        let log = std::thread::Builder::new()
            .name("decode-check".into())
            .spawn(move || parse_log(BufReader::new(stderr)))
            .ok()?;
        Some(Self {
            path: path.to_path_buf(),
            child,
            log: Some(log),
        })
    }

    /// Wait for the child and say what it found: a warning naming the file and the frames,
    /// or `None` for a clean decode.
    pub(super) fn finish(mut self) -> Option<String> {
        let status = self.child.wait().ok()?;
        let damage = self.log.take()?.join().ok()?;
        if !status.success() && damage.failed.is_none() {
            return Some(format!(
                "{}: a second decode to check the video for damage stopped ({status}): the video may be damaged",
                self.path.display()
            ));
        }
        damage.warning(&self.path)
    }
}

impl Drop for DecodeCheck {
    /// A check still running when the tool stops reading (an error, an early end) is killed.
    fn drop(&mut self) {
        if self.log.is_some() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

fn parse_log(log: impl BufRead) -> Damage {
    let mut damage = Damage::default();
    let mut frame = 0;
    for line in log.lines().map_while(Result::ok) {
        if let Some(rest) = line.strip_prefix(MARK) {
            let rest = rest.trim();
            match rest.strip_prefix("failed: ") {
                Some(message) => damage.failed = Some(message.to_string()),
                None => frame = rest.parse().unwrap_or(frame),
            }
            continue;
        }
        let Some(message) = ffmpeg_message(&line) else {
            continue;
        };
        if damage.frames.last() != Some(&frame) {
            damage.frames.push(frame);
        }
        if damage.first.is_none() {
            damage.first = Some(message.to_string());
        }
    }
    damage
}

/// The text of an FFmpeg log line (`[mpeg4 @ 0x55d0c8a3e2c0] ac-tex damaged at 3 7`).
fn ffmpeg_message(line: &str) -> Option<&str> {
    let rest = line.strip_prefix('[')?;
    let (context, message) = rest.split_once("] ")?;
    let (_, address) = context.split_once(" @ ")?;
    address.starts_with("0x").then_some(message.trim())
}

impl Damage {
    fn warning(&self, path: &Path) -> Option<String> {
        if let Some(m) = &self.failed {
            return Some(format!(
                "{}: a second decode to check for damage failed ({m})",
                path.display()
            ));
        }
        if self.frames.is_empty() {
            return None;
        }
        let mut listed: Vec<String> = self.frames.iter().take(LISTED).map(|f| f.to_string()).collect();
        if self.frames.len() > LISTED {
            listed.push(format!("and {} more", self.frames.len() - LISTED));
        }
        Some(format!(
            "{}: the video is damaged: the decoder reported errors in {} frame(s) ({}) and concealed them, \
             so those frames may show wrong pixels and what was computed from them may be wrong \
             (first message: {}); re-copy or re-encode the file",
            path.display(),
            self.frames.len(),
            listed.join(", "),
            self.first.as_deref().unwrap_or("?"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_log_gives_the_frames_whose_decoding_reported_errors() {
        let log = format!(
            "{MARK} 0\n{MARK} 1\n[mpeg4 @ 0x55d0c8a3e2c0] ac-tex damaged at 3 7\n\
             [mpeg4 @ 0x55d0c8a3e2c0] Error at MB: 310\n{MARK} 2\n{MARK} 3\n\
             [ WARN:0@0.1] global cap_ffmpeg_impl.hpp (1234) something\n\
             [h264 @ 0x1] error while decoding MB 40 3\n{MARK} 4\n"
        );
        let damage = parse_log(log.as_bytes());
        assert_eq!(damage.frames, vec![1, 3]);
        assert_eq!(damage.first.as_deref(), Some("ac-tex damaged at 3 7"));
        let w = damage.warning(Path::new("v.mp4")).unwrap();
        assert!(w.starts_with("v.mp4: the video is damaged"), "{w}");
        assert!(w.contains("2 frame(s) (1, 3)"), "{w}");
    }

    #[test]
    fn a_clean_log_gives_no_warning() {
        let log = format!("{MARK} 0\n{MARK} 1\n{MARK} 2\n");
        assert_eq!(parse_log(log.as_bytes()).warning(Path::new("v.mp4")), None);
    }

    #[test]
    fn many_frames_are_counted_not_listed() {
        let damage = Damage {
            frames: (0..20).collect(),
            first: Some("x".into()),
            failed: None,
        };
        let w = damage.warning(Path::new("v.mp4")).unwrap();
        assert!(
            w.contains("20 frame(s) (0, 1, 2, 3, 4, 5, 6, 7, and 12 more)"),
            "{w}"
        );
    }
}
