//! Where stereo frames come from: one side-by-side video cropped by a layout, a pair of
//! left/right videos, or a pair of image folders paired by the number in the file names.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use camera_model::{ImageSize, SbsLayout};
use opencv::core::{Mat, Rect};
use opencv::prelude::*;
use opencv::videoio;

use crate::error::{cv, TrackError};

/// What to read.
#[derive(Debug, Clone)]
pub enum SourceSpec {
    /// One side-by-side video; the layout says where each view sits in the frame.
    SideBySide { video: PathBuf, layout: SbsLayout },
    /// Two videos or two image folders (a folder is read as an image sequence).
    Pair { left: PathBuf, right: PathBuf },
}

/// One frame's two views, 8-bit BGR, same size.
#[derive(Debug)]
pub struct StereoFrame {
    pub index: usize,
    pub left: Mat,
    pub right: Mat,
}

#[derive(Debug)]
enum Stream {
    Video {
        path: PathBuf,
        cap: videoio::VideoCapture,
        announced: Option<usize>,
    },
    Images {
        files: Vec<PathBuf>,
    },
}

impl Stream {
    fn open(path: &Path) -> Result<Self, TrackError> {
        if path.is_dir() {
            return Err(TrackError::input(
                path,
                "is a folder; read it with `image_sequence`",
            ));
        }
        if !path.is_file() {
            return Err(TrackError::input(path, "no such video file"));
        }
        let cap = cv(videoio::VideoCapture::from_file(path, videoio::CAP_ANY), || {
            format!("opening {}", path.display())
        })?;
        if !cv(cap.is_opened(), || "VideoCapture::isOpened".into())? {
            return Err(TrackError::input(
                path,
                "not a readable video (OpenCV could not open it)",
            ));
        }
        let n = cv(cap.get(videoio::CAP_PROP_FRAME_COUNT), || {
            "CAP_PROP_FRAME_COUNT".into()
        })?;
        let announced = (n.is_finite() && n >= 1.0).then_some(n.round() as usize);
        Ok(Stream::Video {
            path: path.to_path_buf(),
            cap,
            announced,
        })
    }

    fn fps(&self) -> Option<f64> {
        match self {
            Stream::Video { cap, .. } => cap
                .get(videoio::CAP_PROP_FPS)
                .ok()
                .filter(|f| f.is_finite() && *f > 0.0),
            Stream::Images { .. } => None,
        }
    }

    fn len(&self) -> Option<usize> {
        match self {
            Stream::Video { announced, .. } => *announced,
            Stream::Images { files } => Some(files.len()),
        }
    }

    /// The next image, `None` at the regular end; an error when a video stops before the
    /// number of frames its header announces, or an image cannot be read.
    fn read(&mut self, index: usize) -> Result<Option<Mat>, TrackError> {
        match self {
            Stream::Video { path, cap, announced } => {
                let mut m = Mat::default();
                let ok = cv(cap.read(&mut m), || {
                    format!("reading frame {index} of {}", path.display())
                })?;
                if ok && !m.empty() {
                    return Ok(Some(m));
                }
                match announced {
                    Some(n) if index < *n => Err(TrackError::input(
                        path.clone(),
                        format!("video ended early: frame {index} could not be read, the file announces {n} frames"),
                    )),
                    _ => Ok(None),
                }
            }
            Stream::Images { files } => match files.get(index) {
                None => Ok(None),
                Some(p) => Ok(Some(stereo_cv::io::read_image(
                    p,
                    opencv::imgcodecs::IMREAD_COLOR,
                )?)),
            },
        }
    }
}

/// Reads stereo frames in order.
#[derive(Debug)]
pub struct FrameSource {
    streams: Streams,
    next: usize,
}

#[derive(Debug)]
enum Streams {
    SideBySide {
        path: PathBuf,
        stream: Stream,
        layout: SbsLayout,
    },
    Pair {
        left: (PathBuf, Stream),
        right: (PathBuf, Stream),
    },
}

impl FrameSource {
    pub fn open(spec: &SourceSpec) -> Result<Self, TrackError> {
        let streams = match spec {
            SourceSpec::SideBySide { video, layout } => {
                layout
                    .check_shape()
                    .map_err(|m| TrackError::invalid("layout", m))?;
                Streams::SideBySide {
                    path: video.clone(),
                    stream: Stream::open(video)?,
                    layout: *layout,
                }
            }
            SourceSpec::Pair { left, right } => {
                let (l, r) = if left.is_dir() || right.is_dir() {
                    let (l, r) = image_sequence(left, right)?;
                    (Stream::Images { files: l }, Stream::Images { files: r })
                } else {
                    (Stream::open(left)?, Stream::open(right)?)
                };
                Streams::Pair {
                    left: (left.clone(), l),
                    right: (right.clone(), r),
                }
            }
        };
        Ok(Self { streams, next: 0 })
    }

    /// Frames per second of the video (`None` for image sequences).
    pub fn fps(&self) -> Option<f64> {
        match &self.streams {
            Streams::SideBySide { stream, .. } => stream.fps(),
            Streams::Pair { left, .. } => left.1.fps(),
        }
    }

    /// Number of frames the input announces, when it does.
    pub fn announced_len(&self) -> Option<usize> {
        match &self.streams {
            Streams::SideBySide { stream, .. } => stream.len(),
            Streams::Pair { left, right } => match (left.1.len(), right.1.len()) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            },
        }
    }

    /// The next frame, `None` at the end of the input.
    pub fn next_frame(&mut self) -> Result<Option<StereoFrame>, TrackError> {
        let index = self.next;
        let pair = match &mut self.streams {
            Streams::SideBySide { path, stream, layout } => {
                let Some(frame) = stream.read(index)? else {
                    return Ok(None);
                };
                let size = mat_size(&frame);
                layout.check_frame(size).map_err(|m| {
                    TrackError::input(path.clone(), format!("frame {index} is {size}: layout {m}"))
                })?;
                let crop = |r: camera_model::CropRect| -> Result<Mat, TrackError> {
                    let rect = Rect::new(r.x as i32, r.y as i32, r.width as i32, r.height as i32);
                    cv(Mat::roi(&frame, rect).and_then(|m| m.try_clone()), || {
                        format!("cropping frame {index}")
                    })
                };
                (crop(layout.left)?, crop(layout.right)?)
            }
            Streams::Pair { left, right } => {
                let l = left.1.read(index)?;
                let r = right.1.read(index)?;
                match (l, r) {
                    (None, None) => return Ok(None),
                    (Some(l), Some(r)) => {
                        let (ls, rs) = (mat_size(&l), mat_size(&r));
                        if ls != rs {
                            return Err(TrackError::frame(
                                index,
                                format!("left view is {ls} but right view is {rs}: the two views must have the same size"),
                            ));
                        }
                        (l, r)
                    }
                    (Some(_), None) => {
                        return Err(TrackError::input(
                            right.0.clone(),
                            format!("ended early: no frame {index}, the left input has one"),
                        ))
                    }
                    (None, Some(_)) => {
                        return Err(TrackError::input(
                            left.0.clone(),
                            format!("ended early: no frame {index}, the right input has one"),
                        ))
                    }
                }
            }
        };
        let (left, right) = pair;
        let (left, right) = (to_bgr(left, index)?, to_bgr(right, index)?);
        self.next += 1;
        Ok(Some(StereoFrame { index, left, right }))
    }
}

/// Decodes frames on a second thread, a few frames ahead of the caller (decoding a
/// 2600x1000 frame costs about as much as the disparity of the box).
#[derive(Debug)]
pub struct Prefetch {
    rx: std::sync::mpsc::Receiver<Result<Option<StereoFrame>, TrackError>>,
    done: bool,
}

impl Prefetch {
    /// Start reading `source` ahead, keeping at most `depth` decoded frames.
    pub fn start(mut source: FrameSource, depth: usize) -> Self {
        let (tx, rx) = std::sync::mpsc::sync_channel(depth.max(1));
        std::thread::spawn(move || loop {
            let next = source.next_frame();
            let stop = !matches!(next, Ok(Some(_)));
            if tx.send(next).is_err() || stop {
                break;
            }
        });
        Self { rx, done: false }
    }

    /// The next frame, `None` at the end.
    pub fn next_frame(&mut self) -> Result<Option<StereoFrame>, TrackError> {
        if self.done {
            return Ok(None);
        }
        let next = self.rx.recv().unwrap_or(Ok(None));
        if !matches!(next, Ok(Some(_))) {
            self.done = true;
        }
        next
    }
}

/// Size of a `Mat` as an [`ImageSize`].
pub fn mat_size(m: &Mat) -> ImageSize {
    ImageSize {
        width: m.cols().max(0) as u32,
        height: m.rows().max(0) as u32,
    }
}

fn to_bgr(m: Mat, index: usize) -> Result<Mat, TrackError> {
    use opencv::core::CV_8U;
    if m.depth() != CV_8U {
        return Err(TrackError::frame(
            index,
            format!("expected 8-bit images, got OpenCV depth {}", m.depth()),
        ));
    }
    match m.channels() {
        3 => Ok(m),
        1 | 4 => {
            let code = if m.channels() == 1 {
                opencv::imgproc::COLOR_GRAY2BGR
            } else {
                opencv::imgproc::COLOR_BGRA2BGR
            };
            let mut out = Mat::default();
            cv(opencv::imgproc::cvt_color(&m, &mut out, code, 0), || {
                format!("converting frame {index} to BGR")
            })?;
            Ok(out)
        }
        c => Err(TrackError::frame(
            index,
            format!("unsupported number of channels {c}"),
        )),
    }
}

/// Pair the images of two folders by the last number in each file name; refuses unmatched
/// files (naming them) and empty folders.
pub fn image_sequence(left: &Path, right: &Path) -> Result<(Vec<PathBuf>, Vec<PathBuf>), TrackError> {
    let l = numbered_images(left)?;
    let r = numbered_images(right)?;
    let only_l: Vec<_> = l
        .iter()
        .filter(|(k, _)| !r.contains_key(*k))
        .map(|(_, p)| p.display().to_string())
        .collect();
    let only_r: Vec<_> = r
        .iter()
        .filter(|(k, _)| !l.contains_key(*k))
        .map(|(_, p)| p.display().to_string())
        .collect();
    if !only_l.is_empty() || !only_r.is_empty() {
        return Err(TrackError::input(
            left,
            format!(
                "left and right images do not pair by number: only left: [{}]; only right: [{}]",
                only_l.join(", "),
                only_r.join(", ")
            ),
        ));
    }
    Ok((l.into_values().collect(), r.into_values().collect()))
}

fn numbered_images(dir: &Path) -> Result<BTreeMap<u64, PathBuf>, TrackError> {
    if !dir.is_dir() {
        return Err(TrackError::input(
            dir,
            "not a folder of images (the other input is one)",
        ));
    }
    let entries = std::fs::read_dir(dir).map_err(|source| TrackError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut out = BTreeMap::new();
    for e in entries {
        let p = e
            .map_err(|source| TrackError::Io {
                path: dir.to_path_buf(),
                source,
            })?
            .path();
        if !stereo_cv::files::is_image_file(&p) {
            continue;
        }
        let Some(n) = stereo_cv::files::frame_number(&p) else {
            return Err(TrackError::input(&p, "image name has no frame number"));
        };
        if let Some(prev) = out.insert(n, p.clone()) {
            return Err(TrackError::input(
                &p,
                format!("frame number {n} also used by {}", prev.display()),
            ));
        }
    }
    if out.is_empty() {
        return Err(TrackError::input(
            dir,
            "no images (png, jpg, bmp, tif, ppm, pgm) in this folder",
        ));
    }
    Ok(out)
}
