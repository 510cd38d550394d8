//! What one run is asked to do, validated by the command line ([`crate::cli`]) and read by
//! the run ([`crate::pipeline`]) and by each frame's step ([`crate::session`]).

use std::path::PathBuf;

use camera_model::Calibration;
use stereo_depth::DepthParams;

use crate::geometry::BoxPx;
use crate::params::TrackParams;
use crate::source::SourceSpec;
use crate::tracker::TrackerKind;

/// Where metric depth comes from.
#[derive(Debug, Clone)]
pub enum DepthSource {
    /// A calibration (the file name is kept for messages).
    Calibration {
        calibration: Box<Calibration>,
        path: PathBuf,
    },
    FocalBaseline {
        focal_px: f64,
        baseline_mm: f64,
    },
    /// No metric information: relative depth.
    None,
}

/// The first box: given, or drawn by the user on the first frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InitialBox {
    /// Left-view pixels (after the crop, rectified when a calibration is given).
    Given(BoxPx),
    /// Ask the user with OpenCV's `selectROI` (needs a display).
    Select,
}

/// Everything one run needs (validated by the CLI).
#[derive(Debug, Clone)]
pub struct Settings {
    pub source: SourceSpec,
    pub initial_box: InitialBox,
    pub csv: PathBuf,
    pub summary: PathBuf,
    /// The tip as a TUM trajectory in metres (`--tum`).
    pub tum: Option<PathBuf>,
    pub plot: Option<PathBuf>,
    pub annotated: Option<PathBuf>,
    pub depth: DepthSource,
    /// Without a calibration: check the views' row alignment and estimate a rectification
    /// when they are not aligned (`--no-rectify-estimate` turns it off).
    pub estimate_rectification: bool,
    pub tracker: TrackerKind,
    /// The depth matcher's parameter set (`--params`, or the preset named by
    /// `params.matcher`).
    pub matcher: DepthParams,
    /// The tuning of every rule (`--track-params`, default the shipped set); the tracking
    /// width is `params.track.width_px` (`--track-width` overrides it).
    pub params: TrackParams,
    pub smooth: bool,
    /// Stop after this many frames; an input that ends before is an error.
    pub max_frames: Option<usize>,
    /// Frame rate when the input does not say (image sequences).
    pub fps: Option<f64>,
    pub progress: bool,
    /// Keep the frame-0 offset between the tip rule's point and the centre of the user's box
    /// (the user's box is centred on the tip; see docs/forceps-track.md).
    pub tip_offset: bool,
}
