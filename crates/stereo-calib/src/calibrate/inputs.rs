//! Where the views come from: left/right image sets paired by the number in the file name,
//! side-by-side images, or frames of a side-by-side video split by a layout.

use std::path::{Path, PathBuf};

use camera_model::{ImageSize, SbsLayout};
use opencv::core::{Mat, Rect};
use opencv::imgcodecs;
use opencv::prelude::*;
use opencv::videoio;
use stereo_cv::io::read_image;
use stereo_cv::CvContext;

use super::error::CalibError;

pub use stereo_cv::files::{number_in_name, Pairing, Unpaired, IMAGE_EXTENSIONS};

/// Where the two images of one view come from.
#[derive(Debug)]
pub enum ViewSource {
    /// A left and a right image file.
    Files { left: PathBuf, right: PathBuf },
    /// One side-by-side image file, split by the layout.
    SbsFile { path: PathBuf, layout: SbsLayout },
    /// One decoded frame of a side-by-side video, split by the layout.
    SbsFrame {
        video: PathBuf,
        frame_index: usize,
        frame: Mat,
        layout: SbsLayout,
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

/// Pair left and right files by the number in their names, never by listing order
/// (`stereo_cv::files::pair_by_number`: `left01.jpg` <-> `right1.jpg` too).
pub fn pair_by_number(left: &[PathBuf], right: &[PathBuf]) -> Result<Pairing, CalibError> {
    stereo_cv::files::pair_by_number(left, right).map_err(|e| match e {
        stereo_cv::CvError::File { path, message } => CalibError::Input {
            pattern: path.display().to_string(),
            message,
        },
        other => CalibError::Cv(other),
    })
}

/// Expand a glob pattern or a folder into image files (sorted by name, for stable
/// messages; pairing does not depend on this order). `side` filters a folder shared by
/// both sides: only names containing `left` / `right`.
pub fn expand(pattern: &str, side_filter: Option<&str>) -> Result<Vec<PathBuf>, CalibError> {
    let err = |message: String| CalibError::Input {
        pattern: pattern.to_owned(),
        message,
    };
    let path = Path::new(pattern);
    let mut files: Vec<PathBuf> = if path.is_dir() {
        let entries = std::fs::read_dir(path).map_err(|e| err(format!("cannot list folder: {e}")))?;
        let mut v = Vec::new();
        for entry in entries {
            let p = entry.map_err(|e| err(format!("cannot list folder: {e}")))?.path();
            let is_image = stereo_cv::files::is_image_file(&p);
            let side_ok = match side_filter {
                None => true,
                Some(s) => p
                    .file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.to_ascii_lowercase().contains(s)),
            };
            if p.is_file() && is_image && side_ok {
                v.push(p);
            }
        }
        v
    } else {
        let paths = glob::glob(pattern).map_err(|e| err(format!("not a valid glob pattern: {e}")))?;
        let mut v = Vec::new();
        for p in paths {
            let p = p.map_err(|e| err(format!("cannot read a matched path: {e}")))?;
            if p.is_file() {
                v.push(p);
            }
        }
        v
    };
    files.sort();
    if files.is_empty() {
        let what = match side_filter {
            Some(s) => format!("no image files with '{s}' in the name"),
            None => "matches no image file".to_owned(),
        };
        return Err(err(what));
    }
    Ok(files)
}

/// Left/right inputs from two patterns (globs or folders), paired by number.
pub fn file_pairs(left: &str, right: &str) -> Result<(Vec<PairInput>, Vec<Unpaired>), CalibError> {
    let same_dir = Path::new(left).is_dir()
        && Path::new(right).is_dir()
        && std::fs::canonicalize(left).ok() == std::fs::canonicalize(right).ok();
    let (lf, rf) = if same_dir {
        (Some("left"), Some("right"))
    } else {
        (None, None)
    };
    let pairing = pair_by_number(&expand(left, lf)?, &expand(right, rf)?)?;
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

/// Every `every`-th frame of a side-by-side video (frames 0, every, 2*every, ...).
pub fn sbs_video_frames(
    video: &Path,
    layout: &SbsLayout,
    every: usize,
) -> Result<Vec<PairInput>, CalibError> {
    if every == 0 {
        return Err(CalibError::setting("--every", "must be at least 1"));
    }
    if !video.is_file() {
        return Err(CalibError::Input {
            pattern: video.display().to_string(),
            message: "no such video file".into(),
        });
    }
    let name = video.to_string_lossy().into_owned();
    let mut cap = videoio::VideoCapture::from_file(&name, videoio::CAP_ANY)
        .cv_context(|| format!("opening video {}", video.display()))?;
    if !cap
        .is_opened()
        .cv_context(|| format!("opening video {}", video.display()))?
    {
        return Err(CalibError::Input {
            pattern: video.display().to_string(),
            message: "OpenCV cannot open this video (unknown container or codec)".into(),
        });
    }
    let mut out = Vec::new();
    let mut index = 0usize;
    loop {
        let take = index.checked_rem(every) == Some(0);
        let more = if take {
            let mut frame = Mat::default();
            let ok = cap
                .read(&mut frame)
                .cv_context(|| format!("reading frame {index} of {}", video.display()))?;
            if ok && !frame.empty() {
                out.push(PairInput {
                    name: format!("frame{index:06}"),
                    source: ViewSource::SbsFrame {
                        video: video.to_path_buf(),
                        frame_index: index,
                        frame,
                        layout: *layout,
                    },
                });
            }
            ok
        } else {
            cap.grab()
                .cv_context(|| format!("skipping frame {index} of {}", video.display()))?
        };
        if !more {
            break;
        }
        index += 1;
    }
    if out.is_empty() {
        return Err(CalibError::Input {
            pattern: video.display().to_string(),
            message: "the video has no readable frame".into(),
        });
    }
    Ok(out)
}

/// The size of a `Mat` as an [`ImageSize`].
pub fn mat_size(m: &Mat) -> ImageSize {
    ImageSize {
        width: m.cols().max(0) as u32,
        height: m.rows().max(0) as u32,
    }
}

fn split_sbs(frame: &Mat, layout: &SbsLayout, what: &Path) -> Result<(Mat, Mat), CalibError> {
    layout
        .check_frame(mat_size(frame))
        .map_err(|message| CalibError::Layout {
            path: what.to_path_buf(),
            message,
        })?;
    let crop = |r: camera_model::CropRect| -> Result<Mat, CalibError> {
        let rect = Rect::new(r.x as i32, r.y as i32, r.width as i32, r.height as i32);
        Ok(Mat::roi(frame, rect)
            .and_then(|m| m.try_clone())
            .cv_context(|| format!("cropping {}", what.display()))?)
    };
    Ok((crop(layout.left)?, crop(layout.right)?))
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
        let to_flags = |m: Mat| -> Result<Mat, CalibError> {
            if grey && m.channels() == 3 {
                let mut g = Mat::default();
                opencv::imgproc::cvt_color(&m, &mut g, opencv::imgproc::COLOR_BGR2GRAY, 0)
                    .cv_context(|| "converting a frame to grey".into())?;
                Ok(g)
            } else {
                Ok(m)
            }
        };
        match &self.source {
            ViewSource::Files { left, right } => Ok((read_image(left, flags)?, read_image(right, flags)?)),
            ViewSource::SbsFile { path, layout } => {
                let frame = read_image(path, flags)?;
                split_sbs(&frame, layout, path)
            }
            ViewSource::SbsFrame { frame, layout, .. } => {
                let (l, r) = split_sbs(frame, layout, &self.files().0)?;
                Ok((to_flags(l)?, to_flags(r)?))
            }
        }
    }
}
