//! Where the views come from: left/right image sets paired by the toolkit's rule
//! (`stereo_cv::files::pair_files`: equal names without `left`/`right`, or the number in the
//! name, whichever pairs more), side-by-side images, or frames of a side-by-side video
//! (`stereo_cv::source`) split by a layout.

use std::path::{Path, PathBuf};

use camera_model::SbsLayout;
use opencv::core::Mat;
use opencv::imgcodecs;
use opencv::prelude::*;
use stereo_cv::io::read_image;
use stereo_cv::source::{SourceOptions, StereoInput, StereoSource};
use stereo_cv::{CvContext, CvError};

use super::error::CalibError;

pub use stereo_cv::files::{number_in_name, Pairing, Unpaired, IMAGE_EXTENSIONS};
pub use stereo_cv::mat::mat_size;

/// Where the two images of one view come from.
#[derive(Debug)]
pub enum ViewSource {
    /// A left and a right image file.
    Files { left: PathBuf, right: PathBuf },
    /// One side-by-side image file, split by the layout.
    SbsFile { path: PathBuf, layout: SbsLayout },
    /// One decoded frame of a side-by-side video, already split by the layout, or of a pair
    /// of videos (`video` is the left one); BGR views.
    SbsFrame {
        video: PathBuf,
        frame_index: usize,
        left: Mat,
        right: Mat,
    },
}

/// One stereo view to calibrate from.
#[derive(Debug)]
pub struct PairInput {
    /// Name used in reports: the number in the file names, the side-by-side file stem or
    /// `frame<index>`.
    pub name: String,
    pub source: ViewSource,
}

/// A file-naming error of `stereo_cv` as an input error naming the file or pattern.
fn input_error(e: CvError) -> CalibError {
    match e {
        CvError::File { path, message } => CalibError::Input {
            pattern: path.display().to_string(),
            message,
        },
        other => CalibError::Cv(other),
    }
}

/// Pair left and right files by the number in their names only, never by listing order
/// (`stereo_cv::files::pair_by_number`: `left01.jpg` <-> `right1.jpg` too).
pub fn pair_by_number(left: &[PathBuf], right: &[PathBuf]) -> Result<Pairing, CalibError> {
    stereo_cv::files::pair_by_number(left, right).map_err(input_error)
}

/// Expand a glob pattern or a folder into image files (sorted by name, for stable
/// messages; pairing does not depend on this order). `side` filters a folder shared by
/// both sides: only names containing `left` / `right`.
pub fn expand(pattern: &str, side_filter: Option<&str>) -> Result<Vec<PathBuf>, CalibError> {
    stereo_cv::files::expand(pattern, side_filter).map_err(input_error)
}

/// Left/right inputs from two patterns (globs or folders; one folder for both sides is split
/// by the words `left` / `right`), paired by the toolkit's rule; each view is named by the
/// number in its left file name (the left stem when there is none).
pub fn file_pairs(left: &str, right: &str) -> Result<(Vec<PairInput>, Vec<Unpaired>), CalibError> {
    let (lf, rf) = stereo_cv::files::expand_pair(left, right).map_err(input_error)?;
    let pairing = stereo_cv::files::pair_files(&lf, &rf).map_err(input_error)?;
    let inputs = pairing
        .pairs
        .into_iter()
        .map(|(name, left, right)| PairInput {
            name,
            source: ViewSource::Files { left, right },
        })
        .collect();
    Ok((inputs, pairing.unpaired))
}

/// Side-by-side image files, each split by the layout.
pub fn sbs_files(pattern: &str, layout: &SbsLayout) -> Result<Vec<PairInput>, CalibError> {
    Ok(expand(pattern, None)?
        .into_iter()
        .map(|path| PairInput {
            name: path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| path.display().to_string()),
            source: ViewSource::SbsFile {
                path,
                layout: *layout,
            },
        })
        .collect())
}

/// Every `every`-th frame of a side-by-side video (frames 0, every, 2*every, ...), split by
/// the layout. A video that stops before the frame count it announces is an error.
pub fn sbs_video_frames(
    video: &Path,
    layout: &SbsLayout,
    every: usize,
) -> Result<Vec<PairInput>, CalibError> {
    let input = StereoInput::SideBySide {
        input: video.display().to_string(),
        layout: *layout,
    };
    Ok(video_frames(&input, video, every)?.0)
}

/// Every `every`-th stereo pair of two image topics of a ROS 1 `.bag` or ROS 2 MCAP file,
/// paired by header stamp (`stereo_cv::source`); messages without a partner are returned to
/// be named in a warning, as unpaired image files are.
pub fn bag_frames(input: &StereoInput, every: usize) -> Result<(Vec<PairInput>, Vec<Unpaired>), CalibError> {
    // The file names the views in messages (`FILE#frameN`).
    let name = match input {
        StereoInput::Bag { path, .. } => path.as_path(),
        _ => Path::new("bag"),
    };
    video_frames(input, name, every)
}

/// Every `every`-th frame pair of a left and a right video, read in step. Videos of
/// different lengths, or one that stops before its announced frame count, are an error.
pub fn two_video_frames(left: &Path, right: &Path, every: usize) -> Result<Vec<PairInput>, CalibError> {
    let input = StereoInput::Videos {
        left: left.to_path_buf(),
        right: right.to_path_buf(),
    };
    Ok(video_frames(&input, left, every)?.0)
}

/// `video` names the views in messages (`VIDEO#frameN`).
fn video_frames(
    input: &StereoInput,
    video: &Path,
    every: usize,
) -> Result<(Vec<PairInput>, Vec<Unpaired>), CalibError> {
    if every == 0 {
        return Err(CalibError::setting("--every", "must be at least 1"));
    }
    let options = SourceOptions {
        every,
        allow_unpaired: true,
        ..SourceOptions::default()
    };
    let layout_error = |e: CvError| match e {
        CvError::Invalid(message) => CalibError::Layout {
            path: video.to_path_buf(),
            message,
        },
        other => input_error(other),
    };
    let mut out = Vec::new();
    let mut source = StereoSource::open(input, &options).map_err(layout_error)?;
    while let Some(frame) = source.next_frame().map_err(layout_error)? {
        out.push(PairInput {
            name: frame.name,
            source: ViewSource::SbsFrame {
                video: video.to_path_buf(),
                frame_index: frame.index,
                left: frame.left,
                right: frame.right,
            },
        });
    }
    if out.is_empty() {
        return Err(CalibError::Input {
            pattern: video.display().to_string(),
            message: "the video has no readable frame".into(),
        });
    }
    for w in source.warnings() {
        eprintln!("stereo-calib: warning: {w}");
    }
    Ok((out, source.unpaired().to_vec()))
}

fn split_sbs(frame: &Mat, layout: &SbsLayout, what: &Path) -> Result<(Mat, Mat), CalibError> {
    stereo_cv::source::split_side_by_side(frame, layout).map_err(|e| match e {
        CvError::Invalid(message) => CalibError::Layout {
            path: what.to_path_buf(),
            message,
        },
        other => CalibError::Cv(other),
    })
}

impl PairInput {
    /// The files this view comes from (for messages), as `(left, right)`.
    pub fn files(&self) -> (PathBuf, PathBuf) {
        match &self.source {
            ViewSource::Files { left, right } => (left.clone(), right.clone()),
            ViewSource::SbsFile { path, .. } => (path.clone(), path.clone()),
            ViewSource::SbsFrame {
                video, frame_index, ..
            } => {
                let p = PathBuf::from(format!("{}#frame{frame_index}", video.display()));
                (p.clone(), p)
            }
        }
    }

    /// Load the left and right images (`imgcodecs::IMREAD_*` flags: grey or colour).
    pub fn load(&self, flags: i32) -> Result<(Mat, Mat), CalibError> {
        let grey = flags == imgcodecs::IMREAD_GRAYSCALE;
        let to_flags = |m: &Mat| -> Result<Mat, CalibError> {
            if grey && m.channels() == 3 {
                let mut g = Mat::default();
                opencv::imgproc::cvt_color(m, &mut g, opencv::imgproc::COLOR_BGR2GRAY, 0)
                    .cv_context(|| "converting a frame to grey".into())?;
                Ok(g)
            } else {
                Ok(m.try_clone().cv_context(|| "copying a frame".into())?)
            }
        };
        match &self.source {
            ViewSource::Files { left, right } => Ok((read_image(left, flags)?, read_image(right, flags)?)),
            ViewSource::SbsFile { path, layout } => {
                let frame = read_image(path, flags)?;
                split_sbs(&frame, layout, path)
            }
            ViewSource::SbsFrame { left, right, .. } => Ok((to_flags(left)?, to_flags(right)?)),
        }
    }
}
