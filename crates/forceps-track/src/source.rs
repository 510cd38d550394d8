//! Where stereo frames come from: the toolkit's frame source (`stereo_cv::source`) with the
//! choices of this tool: one side-by-side video cropped by a layout, a pair of left/right
//! videos, or a pair of image folders paired by the toolkit's rule (equal names without
//! `left`/`right`, or the number in the name). Views are 8-bit BGR; an unpaired image, a
//! video that ends before the frame count it announces, or one input ending before the other
//! is an error naming the file.

use std::path::PathBuf;

use camera_model::SbsLayout;
use stereo_cv::source::{SourceOptions, StereoInput, StereoSource};

use crate::error::TrackError;

pub use stereo_cv::mat::mat_size;
pub use stereo_cv::source::StereoFrame;

/// What to read.
#[derive(Debug, Clone)]
pub enum SourceSpec {
    /// One side-by-side video; the layout says where each view sits in the frame.
    SideBySide { video: PathBuf, layout: SbsLayout },
    /// Two videos or two image folders (a folder is read as an image sequence).
    Pair { left: PathBuf, right: PathBuf },
    /// Two image topics of a ROS 1 `.bag` or ROS 2 MCAP file, paired by header stamp
    /// ([`StereoInput::Bag`]).
    Bag(StereoInput),
}

impl SourceSpec {
    fn input(&self) -> StereoInput {
        match self {
            SourceSpec::SideBySide { video, layout } => StereoInput::SideBySide {
                input: video.display().to_string(),
                layout: *layout,
            },
            SourceSpec::Pair { left, right } => StereoInput::pair(left, right),
            SourceSpec::Bag(input) => input.clone(),
        }
    }
}

/// Reads stereo frames in order, on the caller's thread (see [`Prefetch`]).
#[derive(Debug)]
pub struct FrameSource {
    source: StereoSource,
}

impl FrameSource {
    /// Open `spec`, to read `max_frames` frames at most (`None`: all).
    pub fn open(spec: &SourceSpec, max_frames: Option<usize>) -> Result<Self, TrackError> {
        // A bag's message without a partner (a dropped frame) is skipped with a warning, not
        // an error: the rest of the recording is still worth tracking.
        let bag = matches!(spec, SourceSpec::Bag(_));
        let options = SourceOptions {
            read_ahead: 0,
            max_frames,
            allow_unpaired: bag,
            ..SourceOptions::default()
        };
        let source = StereoSource::open(&spec.input(), &options)?;
        let unpaired = source.unpaired();
        if let Some(first) = unpaired.first() {
            eprintln!(
                "forceps-track: warning: {} message(s) without a partner skipped, first {}: {}",
                unpaired.len(),
                first.file.display(),
                first.reason
            );
        }
        Ok(Self { source })
    }

    /// Frames per second of the video (`None` for image sequences).
    pub fn fps(&self) -> Option<f64> {
        self.source.fps()
    }

    /// Number of frames the input announces, when it does.
    pub fn announced_len(&self) -> Option<usize> {
        self.source.announced_len()
    }

    /// The next frame, `None` at the end of the input.
    pub fn next_frame(&mut self) -> Result<Option<StereoFrame>, TrackError> {
        Ok(self.source.next_frame()?)
    }
}

/// Decodes frames on a second thread, a few frames ahead of the caller (decoding a
/// 2600x1000 frame costs about as much as the disparity of the box).
#[derive(Debug)]
pub struct Prefetch {
    source: StereoSource,
}

impl Prefetch {
    /// Start reading `source` ahead, keeping at most `depth` decoded frames.
    pub fn start(source: FrameSource, depth: usize) -> Self {
        Self {
            source: source.source.read_ahead(depth.max(1)),
        }
    }

    /// The next frame, `None` at the end; a decoder that dies is an error, not an end.
    pub fn next_frame(&mut self) -> Result<Option<StereoFrame>, TrackError> {
        Ok(self.source.next_frame()?)
    }

    /// Warnings about the input (damage the video decoder concealed), complete once the
    /// input was read to its end or to the last frame asked for.
    pub fn warnings(&self) -> Vec<String> {
        self.source.warnings()
    }
}
