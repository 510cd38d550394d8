//! Decoding of the inputs of [`super::StereoSource`], on whichever thread owns the reader.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use camera_model::{ImageSize, SbsLayout};
use opencv::core::{Mat, CV_8U};
use opencv::imgcodecs;
use opencv::imgproc;
use opencv::prelude::*;
use opencv::videoio;

use super::check::DecodeCheck;
use super::{is_video_path, Color, SourceOptions, StereoFrame, StereoInput};
use crate::error::{CvContext, CvError};
use crate::files::{self, Unpaired};
use crate::mat::{crop, mat_size};

/// Cut a side-by-side frame into its left and right views. A layout that does not fit the
/// frame is [`CvError::Invalid`] with the layout's reason (the caller names the file).
pub fn split_side_by_side(frame: &Mat, layout: &SbsLayout) -> Result<(Mat, Mat), CvError> {
    let size = mat_size(frame);
    layout
        .check_frame(size)
        .map_err(|m| CvError::Invalid(format!("the frame is {size}: layout {m}")))?;
    Ok((crop(frame, layout.left)?, crop(frame, layout.right)?))
}

/// One open video.
#[derive(Debug)]
struct Video {
    path: PathBuf,
    cap: videoio::VideoCapture,
    announced: Option<usize>,
    /// The concealed-damage check running beside the reading ([`super::check`]).
    check: Option<DecodeCheck>,
}

impl Video {
    /// Open `path`; `frames`: how many frames will be read at most (for the damage check).
    fn open(path: &Path, frames: Option<usize>) -> Result<Self, CvError> {
        if path.is_dir() {
            return Err(CvError::file(path, "is a folder, not a video"));
        }
        if !path.is_file() {
            return Err(CvError::file(path, "no such video file"));
        }
        let cap = videoio::VideoCapture::from_file(path, videoio::CAP_ANY)
            .cv_context(|| format!("opening {}", path.display()))?;
        if !cap.is_opened().cv_context(|| "VideoCapture::isOpened".into())? {
            return Err(CvError::file(
                path,
                "not a readable video (OpenCV could not open it: unknown container or codec)",
            ));
        }
        let n = cap
            .get(videoio::CAP_PROP_FRAME_COUNT)
            .cv_context(|| "CAP_PROP_FRAME_COUNT".into())?;
        let announced = (n.is_finite() && n >= 1.0).then_some(n.round() as usize);
        Ok(Self {
            path: path.to_path_buf(),
            cap,
            announced,
            check: DecodeCheck::start(path, frames),
        })
    }

    /// Wait for the damage check, if one runs, and add its warning to `warnings`.
    fn finish_check(&mut self, warnings: &Mutex<Vec<String>>) {
        if let Some(w) = self.check.take().and_then(DecodeCheck::finish) {
            if let Ok(mut list) = warnings.lock() {
                list.push(w);
            }
        }
    }

    fn fps(&self) -> Option<f64> {
        self.cap
            .get(videoio::CAP_PROP_FPS)
            .ok()
            .filter(|f| f.is_finite() && *f > 0.0)
    }

    fn ended(&self, index: usize) -> Result<(), CvError> {
        match self.announced {
            Some(n) if index < n => Err(CvError::file(
                &self.path,
                format!("video ended early: frame {index} could not be read, the file announces {n} frames"),
            )),
            _ => Ok(()),
        }
    }

    /// Frame `index` (the next one), `None` at the regular end.
    fn read(&mut self, index: usize) -> Result<Option<Mat>, CvError> {
        let mut m = Mat::default();
        let ok = self
            .cap
            .read(&mut m)
            .cv_context(|| format!("reading frame {index} of {}", self.path.display()))?;
        if ok && !m.empty() {
            return Ok(Some(m));
        }
        self.ended(index)?;
        Ok(None)
    }

    /// Pass over frame `index` without decoding it; false at the regular end.
    fn skip(&mut self, index: usize) -> Result<bool, CvError> {
        let ok = self
            .cap
            .grab()
            .cv_context(|| format!("skipping frame {index} of {}", self.path.display()))?;
        if !ok {
            self.ended(index)?;
        }
        Ok(ok)
    }
}

#[derive(Debug)]
enum Streams {
    Pairs(Vec<(String, PathBuf, PathBuf)>),
    SbsImages(Vec<PathBuf>, SbsLayout),
    SbsVideo(Video, SbsLayout),
    Videos(Video, Video),
    Bag(Box<super::bag::BagStream>),
}

/// Reads frames on the thread that owns it.
#[derive(Debug)]
pub(super) struct Reader {
    streams: Streams,
    unpaired: Vec<Unpaired>,
    color: Color,
    every: usize,
    max_frames: usize,
    rate_hz: Option<f64>,
    size: Option<ImageSize>,
    /// Position in the input of the next frame to read.
    next: usize,
    yielded: usize,
    done: bool,
    /// Warnings about the input (concealed video damage), shared with the source.
    warnings: Arc<Mutex<Vec<String>>>,
}

impl Reader {
    pub(super) fn open(
        input: &StereoInput,
        o: &SourceOptions,
        warnings: Arc<Mutex<Vec<String>>>,
    ) -> Result<Self, CvError> {
        let mut unpaired = Vec::new();
        // Frames of a video that will be decoded at most: the last kept one and those before.
        let frames = o.max_frames.map(|n| {
            n.saturating_sub(1)
                .saturating_mul(o.every.max(1))
                .saturating_add(1)
        });
        let streams = match input {
            StereoInput::Images { left, right } => {
                let pairing = files::pair_specs(left, right)?;
                if !pairing.unpaired.is_empty() && !o.allow_unpaired {
                    return Err(CvError::file(
                        left,
                        format!(
                            "left and right images do not pair (with {right}): {}",
                            pairing.unpaired_list()
                        ),
                    ));
                }
                unpaired = pairing.unpaired;
                Streams::Pairs(pairing.pairs)
            }
            StereoInput::Videos { left, right } => {
                Streams::Videos(Video::open(left, frames)?, Video::open(right, frames)?)
            }
            StereoInput::Bag {
                path,
                left_topic,
                right_topic,
            } => {
                let bag = super::bag::BagStream::open_for(path, left_topic, right_topic, o)?;
                unpaired = bag.unpaired().to_vec();
                Streams::Bag(Box::new(bag))
            }
            StereoInput::SideBySide { input, layout } => {
                layout
                    .check_shape()
                    .map_err(|m| CvError::Invalid(format!("layout: {m}")))?;
                if is_video_path(Path::new(input)) {
                    Streams::SbsVideo(Video::open(Path::new(input), frames)?, *layout)
                } else {
                    Streams::SbsImages(files::expand(input, None)?, *layout)
                }
            }
        };
        let video_fps = match &streams {
            Streams::SbsVideo(v, _) | Streams::Videos(v, _) => v.fps(),
            _ => None,
        };
        Ok(Self {
            streams,
            unpaired,
            color: o.color,
            every: o.every.max(1),
            max_frames: o.max_frames.unwrap_or(usize::MAX),
            rate_hz: o.frame_rate_hz.or(video_fps),
            size: o.expected_size,
            next: 0,
            yielded: 0,
            done: false,
            warnings,
        })
    }

    pub(super) fn video_fps(&self) -> Option<f64> {
        match &self.streams {
            Streams::SbsVideo(v, _) | Streams::Videos(v, _) => v.fps(),
            Streams::Bag(b) => b.fps(),
            _ => None,
        }
    }

    pub(super) fn announced_len(&self) -> Option<usize> {
        match &self.streams {
            Streams::Pairs(p) => Some(p.len()),
            Streams::SbsImages(f, _) => Some(f.len()),
            Streams::Bag(b) => Some(b.len()),
            Streams::SbsVideo(v, _) => v.announced,
            Streams::Videos(l, r) => match (l.announced, r.announced) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            },
        }
    }

    pub(super) fn unpaired(&self) -> &[Unpaired] {
        &self.unpaired
    }

    pub(super) fn next_frame(&mut self) -> Result<Option<StereoFrame>, CvError> {
        if self.done || self.yielded >= self.max_frames {
            self.done = true;
            return Ok(None);
        }
        let frame = self.read_next();
        match &frame {
            Ok(Some(_)) => self.yielded += 1,
            _ => self.done = true,
        }
        if matches!(frame, Ok(None)) || (frame.is_ok() && self.yielded >= self.max_frames) {
            self.finish_checks();
        }
        frame
    }

    /// The input was read as far as it will be: wait for the damage checks.
    fn finish_checks(&mut self) {
        match &mut self.streams {
            Streams::SbsVideo(v, _) => v.finish_check(&self.warnings),
            Streams::Videos(l, r) => {
                l.finish_check(&self.warnings);
                r.finish_check(&self.warnings);
            }
            Streams::Pairs(_) | Streams::SbsImages(..) | Streams::Bag(_) => {}
        }
    }

    /// Pass over the frames `every` leaves out, before the frame at `self.next`.
    fn skip_to_next(&mut self) -> Result<bool, CvError> {
        if self.yielded == 0 || self.every == 1 {
            return Ok(true);
        }
        let first = self.next - (self.every - 1);
        for index in first..self.next {
            let more = match &mut self.streams {
                Streams::SbsVideo(v, _) => v.skip(index)?,
                Streams::Videos(l, r) => {
                    let (a, b) = (l.skip(index)?, r.skip(index)?);
                    if a != b {
                        return Err(one_ended(l, r, a, index));
                    }
                    a
                }
                Streams::Pairs(_) | Streams::SbsImages(..) | Streams::Bag(_) => true,
            };
            if !more {
                return Ok(false);
            }
        }
        Ok(true)
    }

    fn read_next(&mut self) -> Result<Option<StereoFrame>, CvError> {
        if !self.skip_to_next()? {
            return Ok(None);
        }
        let index = self.next;
        let grey = self.color == Color::Grey;
        let flags = if grey {
            imgcodecs::IMREAD_GRAYSCALE
        } else {
            imgcodecs::IMREAD_COLOR
        };
        let mut bag_stamp = None;
        let (name, stamp_file, files, left, right, what) = match &mut self.streams {
            Streams::Pairs(pairs) => {
                let Some((key, l, r)) = pairs.get(index) else {
                    return Ok(None);
                };
                let (lm, rm) = (crate::io::read_image(l, flags)?, crate::io::read_image(r, flags)?);
                let what = l.display().to_string();
                (
                    key.clone(),
                    Some(l.clone()),
                    Some((l.clone(), r.clone())),
                    lm,
                    rm,
                    what,
                )
            }
            Streams::SbsImages(list, layout) => {
                let Some(path) = list.get(index) else {
                    return Ok(None);
                };
                let frame = crate::io::read_image(path, flags)?;
                let (l, r) = split(&frame, layout, path, index)?;
                let stem = path.file_stem().map_or_else(
                    || path.display().to_string(),
                    |s| s.to_string_lossy().into_owned(),
                );
                let what = path.display().to_string();
                (
                    stem,
                    Some(path.clone()),
                    Some((path.clone(), path.clone())),
                    l,
                    r,
                    what,
                )
            }
            Streams::SbsVideo(video, layout) => {
                let Some(frame) = video.read(index)? else {
                    return Ok(None);
                };
                let (l, r) = split(&frame, layout, &video.path, index)?;
                let what = format!("{} frame {index}", video.path.display());
                (video_name(index), None, None, l, r, what)
            }
            Streams::Bag(bag) => {
                let Some(f) = bag.frame(index, self.color)? else {
                    return Ok(None);
                };
                bag_stamp = Some(f.stamp_ns);
                let what = format!("{} frame {index}", bag.path().display());
                (f.name, None, None, f.left, f.right, what)
            }
            Streams::Videos(lv, rv) => {
                let (l, r) = (lv.read(index)?, rv.read(index)?);
                let (l, r) = match (l, r) {
                    (None, None) => return Ok(None),
                    (Some(l), Some(r)) => (l, r),
                    (l, _) => return Err(one_ended(lv, rv, l.is_some(), index)),
                };
                let what = format!("{} frame {index}", lv.path.display());
                (video_name(index), None, None, l, r, what)
            }
        };
        let (left, right) = (
            to_color(left, self.color, &what)?,
            to_color(right, self.color, &what)?,
        );
        self.check_size(&left, &right, &what, &name)?;
        let timestamp_ns = bag_stamp
            .or_else(|| stamp_file.as_deref().and_then(files::timestamp_ns_in_name))
            .or_else(|| self.rate_hz.map(|hz| (index as f64 * 1e9 / hz).round() as u64));
        self.next += self.every;
        Ok(Some(StereoFrame {
            index,
            name,
            timestamp_ns,
            left,
            right,
            files,
        }))
    }

    fn check_size(&mut self, left: &Mat, right: &Mat, what: &str, name: &str) -> Result<(), CvError> {
        let (ls, rs) = (mat_size(left), mat_size(right));
        let frame = |message: String| CvError::Invalid(format!("{what} ({name}): {message}"));
        if ls != rs {
            return Err(frame(format!(
                "the left view is {ls} but the right view is {rs}: the two views must have the same size"
            )));
        }
        match self.size {
            None => self.size = Some(ls),
            Some(want) if want != ls => {
                return Err(frame(format!(
                    "the views are {ls} but {want} was expected (the size of the first frame, or the size asked for)"
                )))
            }
            Some(_) => {}
        }
        Ok(())
    }
}

fn video_name(index: usize) -> String {
    format!("frame{index:06}")
}

fn split(frame: &Mat, layout: &SbsLayout, path: &Path, index: usize) -> Result<(Mat, Mat), CvError> {
    split_side_by_side(frame, layout).map_err(|e| match e {
        CvError::Invalid(m) => CvError::file(path, format!("frame {index}: {m}")),
        other => other,
    })
}

/// The error for a pair of videos of which one has frame `index` and the other not.
fn one_ended(l: &Video, r: &Video, left_has_it: bool, index: usize) -> CvError {
    let (short, other) = if left_has_it { (r, "left") } else { (l, "right") };
    CvError::file(
        &short.path,
        format!("ended early: no frame {index}, the {other} video has one"),
    )
}

/// The view in the pixel format asked for: 8-bit, BGR or grey.
fn to_color(m: Mat, color: Color, what: &str) -> Result<Mat, CvError> {
    if m.depth() != CV_8U {
        return Err(CvError::Invalid(format!(
            "{what}: expected 8-bit images, got OpenCV depth {}",
            m.depth()
        )));
    }
    let code = match (color, m.channels()) {
        (Color::Bgr, 3) | (Color::Grey, 1) => return Ok(m),
        (Color::Bgr, 1) => imgproc::COLOR_GRAY2BGR,
        (Color::Bgr, 4) => imgproc::COLOR_BGRA2BGR,
        (Color::Grey, 3) => imgproc::COLOR_BGR2GRAY,
        (Color::Grey, 4) => imgproc::COLOR_BGRA2GRAY,
        (_, c) => {
            return Err(CvError::Invalid(format!(
                "{what}: unsupported number of channels {c}"
            )))
        }
    };
    let mut out = Mat::default();
    imgproc::cvt_color(&m, &mut out, code, 0).cv_context(|| format!("converting {what}"))?;
    Ok(out)
}
