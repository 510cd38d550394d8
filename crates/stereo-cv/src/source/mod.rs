//! The stereo frame source of the toolkit: where left/right frames come from, for every tool.
//!
//! # Inputs ([`StereoInput`])
//! - [`StereoInput::Images`]: a left and a right image set, each a file, a folder of images or
//!   a glob pattern, paired by **the pairing rule** of [`crate::files`] (equal names without the
//!   words `left`/`right`, or the number in the name, whichever pairs more; never listing
//!   order). A folder given for both sides is split by the words `left` / `right`.
//! - [`StereoInput::Videos`]: a left and a right video, frame `i` of one with frame `i` of the
//!   other.
//! - [`StereoInput::SideBySide`]: one side-by-side video (or side-by-side image files: a file,
//!   folder or glob), each frame cut into its two views by a [`SbsLayout`].
//! - [`StereoInput::Bag`]: a left and a right image topic (`sensor_msgs/Image` or
//!   `sensor_msgs/CompressedImage`) of a ROS 1 `.bag` or a ROS 2 MCAP file, paired by header
//!   stamp: exact, or each the other's nearest within half a frame period (the median step
//!   of the left stamps). Frames come in stamp order, named and timestamped by the left
//!   stamp; unpaired messages are treated as unpaired files are.
//!
//! [`StereoInput::pair`] picks images or videos for two command-line paths.
//!
//! # Frames ([`StereoFrame`])
//! [`StereoSource::next_frame`] returns `Ok(Some(frame))` until the input ends (`Ok(None)`),
//! or an error; the source is also an [`Iterator`] of `Result<StereoFrame, CvError>` that ends
//! after the first error. A frame carries:
//! - `index`: its position in the input, from 0 (frames skipped by
//!   [`SourceOptions::every`] count: with `every = 3` the indices are 0, 3, 6, ...);
//! - `name`: for image pairs the pairing key (the number as written in the left name, else
//!   the left file stem), for side-by-side images the file stem, for videos `frame000042`;
//! - `timestamp_ns`: for a bag, the left message's header stamp; from the left file name when it is a nanosecond timestamp as EuRoC writes
//!   them (`1403636579763555584.png`, see [`crate::files::timestamp_ns_in_name`]), otherwise
//!   `index / frame rate` with the frame rate of [`SourceOptions::frame_rate_hz`] or, when
//!   that is not given, the video's; `None` when no rate is known;
//! - `left`, `right`: the two views, 8-bit BGR (or grey, [`Color::Grey`]), of one size;
//! - `files`: the left and right image files it was read from (`None` for videos).
//!
//! # Guarantees
//! - Every frame has the size of the first one (or [`SourceOptions::expected_size`]), its two
//!   views alike: otherwise an error naming the frame and both sizes.
//! - The end of the input is never silent about a failure: an unreadable image, a video that
//!   stops before the frame count its header announces (`CAP_PROP_FRAME_COUNT`), one video of
//!   a pair ending before the other, or a dead decoding thread are errors naming the file and
//!   the frame, not an end of input.
//! - Unpaired image files are an error listing them by name, unless
//!   [`SourceOptions::allow_unpaired`], where [`StereoSource::unpaired`] lists them for a
//!   warning.
//! - Damage that a video's decoder conceals (frames that decode, repaired) is reported by
//!   [`StereoSource::warnings`] in programs that call [`decode_check_entry`].
//! - Frames are decoded ahead on a thread ([`SourceOptions::read_ahead`] frames at most, a
//!   bounded channel); `read_ahead = 0` decodes on the caller's thread.
//!
//! ```no_run
//! use stereo_cv::source::{SourceOptions, StereoInput, StereoSource};
//! # fn main() -> Result<(), stereo_cv::CvError> {
//! let input = StereoInput::pair("cam0/data", "cam1/data");
//! let mut source = StereoSource::open(&input, &SourceOptions::default())?;
//! while let Some(frame) = source.next_frame()? {
//!     let size = stereo_cv::mat::mat_size(&frame.left);
//!     println!("{} {} {:?} {size}", frame.index, frame.name, frame.timestamp_ns);
//! }
//! # Ok(()) }
//! ```

mod ahead;
mod bag;
mod check;
mod reader;
mod rosmsg;

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use camera_model::{ImageSize, SbsLayout};
use opencv::core::Mat;

use crate::files::Unpaired;
use crate::CvError;

pub use check::decode_check_entry;
pub use reader::split_side_by_side;

/// Where the frames come from (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub enum StereoInput {
    /// Left and right images: each a file, a folder of images or a glob pattern.
    Images { left: String, right: String },
    /// Two videos read in step.
    Videos { left: PathBuf, right: PathBuf },
    /// A side-by-side video, or side-by-side image files (a file, a folder or a glob), split
    /// by `layout`.
    SideBySide { input: String, layout: SbsLayout },
    /// Two image topics of a ROS 1 bag or an MCAP file.
    Bag {
        path: PathBuf,
        left_topic: String,
        right_topic: String,
    },
}

impl StereoInput {
    /// `--bag FILE --left-topic T --right-topic T` as a command line gives them: both topics
    /// are needed.
    pub fn bag(path: &Path, left_topic: Option<&str>, right_topic: Option<&str>) -> Result<Self, CvError> {
        let (Some(left_topic), Some(right_topic)) = (left_topic, right_topic) else {
            return Err(CvError::Invalid(
                "--bag needs --left-topic and --right-topic (the image topics of the left and right camera)"
                    .into(),
            ));
        };
        Ok(StereoInput::Bag {
            path: path.to_path_buf(),
            left_topic: left_topic.to_string(),
            right_topic: right_topic.to_string(),
        })
    }

    /// Two paths as a user gives them: two videos when neither is a folder, an image file or
    /// a glob pattern; two image sets otherwise.
    pub fn pair(left: impl AsRef<Path>, right: impl AsRef<Path>) -> Self {
        let (left, right) = (left.as_ref(), right.as_ref());
        if is_video_path(left) && is_video_path(right) {
            StereoInput::Videos {
                left: left.to_path_buf(),
                right: right.to_path_buf(),
            }
        } else {
            StereoInput::Images {
                left: left.display().to_string(),
                right: right.display().to_string(),
            }
        }
    }
}

/// A path read as a video: not a folder, not an image file (a PFM counts as one: OpenCV
/// would open it as a one-frame "video"), no glob characters.
pub(crate) fn is_video_path(p: &Path) -> bool {
    let glob_chars = p.to_string_lossy().contains(['*', '?', '[']);
    let pfm = p.extension().is_some_and(|e| e.eq_ignore_ascii_case("pfm"));
    !p.is_dir() && !crate::files::is_image_file(p) && !pfm && !glob_chars
}

/// Pixel format of the views.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Color {
    /// 8-bit, 3 channels, BGR (OpenCV's `IMREAD_COLOR`; grey and BGRA videos converted).
    #[default]
    Bgr,
    /// 8-bit, 1 channel (`IMREAD_GRAYSCALE`; video frames converted with `COLOR_BGR2GRAY`).
    Grey,
}

/// How to read the input. `SourceOptions::default()` reads every frame, BGR, two frames
/// ahead, and refuses unpaired files.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceOptions {
    pub color: Color,
    /// Frame rate for timestamps, frames/s; `None`: the video's own rate, if any.
    pub frame_rate_hz: Option<f64>,
    /// Size every view must have; `None`: the size of the first frame.
    pub expected_size: Option<ImageSize>,
    /// Keep frames 0, `every`, `2 * every`, ... (at least 1).
    pub every: usize,
    /// Stop after this many frames.
    pub max_frames: Option<usize>,
    /// Skip image files without a partner (listed by [`StereoSource::unpaired`]) instead of
    /// refusing the input.
    pub allow_unpaired: bool,
    /// Frames decoded ahead on a second thread; 0 decodes on the caller's thread.
    pub read_ahead: usize,
}

impl Default for SourceOptions {
    fn default() -> Self {
        Self {
            color: Color::Bgr,
            frame_rate_hz: None,
            expected_size: None,
            every: 1,
            max_frames: None,
            allow_unpaired: false,
            read_ahead: 2,
        }
    }
}

/// One stereo frame (see the module doc for each field's rule).
#[derive(Debug)]
pub struct StereoFrame {
    /// Position in the input, from 0 (skipped frames count).
    pub index: usize,
    /// The pairing key, the side-by-side file stem, or `frame000042` for videos.
    pub name: String,
    /// From a nanosecond file name, else `index / frame rate`; `None` without either.
    pub timestamp_ns: Option<u64>,
    pub left: Mat,
    pub right: Mat,
    /// The left and right files (the same file twice for side-by-side images); `None` for
    /// videos.
    pub files: Option<(PathBuf, PathBuf)>,
}

/// Reads [`StereoFrame`]s in order (see the module doc).
#[derive(Debug)]
pub struct StereoSource {
    fps: Option<f64>,
    announced: Option<usize>,
    unpaired: Vec<Unpaired>,
    frames: Frames,
    failed: bool,
    warnings: Arc<Mutex<Vec<String>>>,
}

#[derive(Debug)]
enum Frames {
    Here(Box<reader::Reader>),
    Ahead(ahead::Ahead),
}

impl StereoSource {
    /// Open the input and check what can be checked before the first frame: the files exist
    /// and pair, the videos open, the layout's two views have one size.
    pub fn open(input: &StereoInput, options: &SourceOptions) -> Result<Self, CvError> {
        if options.every == 0 {
            return Err(CvError::Invalid(
                "every: must be at least 1 (1 keeps every frame)".into(),
            ));
        }
        if let Some(f) = options.frame_rate_hz.filter(|f| !(f.is_finite() && *f > 0.0)) {
            return Err(CvError::Invalid(format!(
                "frame rate: must be a positive number of frames/s, got {f}"
            )));
        }
        let warnings = Arc::new(Mutex::new(Vec::new()));
        let mut reader = reader::Reader::open(input, options, Arc::clone(&warnings))?;
        let fps = options.frame_rate_hz.or(reader.video_fps());
        let announced = reader.announced_len();
        let unpaired = reader.unpaired().to_vec();
        let frames = if options.read_ahead == 0 {
            Frames::Here(Box::new(reader))
        } else {
            Frames::Ahead(ahead::Ahead::start(
                move || reader.next_frame(),
                options.read_ahead,
            ))
        };
        Ok(Self {
            fps,
            announced,
            unpaired,
            frames,
            failed: false,
            warnings,
        })
    }

    /// Warnings about the input, each naming its file: today, damage that a video's decoder
    /// concealed (see [`decode_check_entry`]). Complete once [`StereoSource::next_frame`]
    /// has returned `Ok(None)` or the last of [`SourceOptions::max_frames`] frames.
    pub fn warnings(&self) -> Vec<String> {
        self.warnings.lock().map(|w| w.clone()).unwrap_or_default()
    }

    /// The frame rate used for timestamps: [`SourceOptions::frame_rate_hz`], else the video's
    /// (`CAP_PROP_FPS`), else `None`.
    pub fn fps(&self) -> Option<f64> {
        self.fps
    }

    /// The number of frames in the input as announced before reading (image pairs; a video's
    /// `CAP_PROP_FRAME_COUNT`, the smaller of two), before `every` and `max_frames`.
    pub fn announced_len(&self) -> Option<usize> {
        self.announced
    }

    /// Image files skipped for want of a partner (only with
    /// [`SourceOptions::allow_unpaired`]; otherwise they make [`StereoSource::open`] fail).
    pub fn unpaired(&self) -> &[Unpaired] {
        &self.unpaired
    }

    /// Start decoding ahead on a thread now, at most `frames` frames ahead (for a source
    /// opened with `read_ahead: 0`, for example to read the first frame before choosing
    /// what to do with the rest). No effect when it already reads ahead or `frames` is 0.
    pub fn read_ahead(self, frames: usize) -> Self {
        match self.frames {
            Frames::Here(mut reader) if frames > 0 => Self {
                frames: Frames::Ahead(ahead::Ahead::start(move || reader.next_frame(), frames)),
                ..self
            },
            _ => self,
        }
    }

    /// The next frame; `Ok(None)` at the regular end of the input.
    pub fn next_frame(&mut self) -> Result<Option<StereoFrame>, CvError> {
        let next = match &mut self.frames {
            Frames::Here(r) => r.next_frame(),
            Frames::Ahead(a) => a.next_frame(),
        };
        if next.is_err() {
            self.failed = true;
        }
        next
    }
}

impl Iterator for StereoSource {
    type Item = Result<StereoFrame, CvError>;

    /// Frames until the end of the input; an error is the last item.
    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        self.next_frame().transpose()
    }
}
