//! The annotated video (the paper's Figure 7): the left view with the box, the tip, the
//! depth and the status, written with OpenCV's `mp4v` writer under a temporary name and
//! renamed when finished.

use std::path::{Path, PathBuf};

use opencv::core::{Mat, Point, Rect, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;
use opencv::videoio;

use crate::error::{cv, TrackError};
use crate::health::Status;
use crate::output::Row;

/// Writes annotated left views.
#[derive(Debug)]
pub struct Annotator {
    path: PathBuf,
    tmp: PathBuf,
    writer: videoio::VideoWriter,
}

impl Annotator {
    pub fn create(path: &Path, fps: f64, size: Size) -> Result<Self, TrackError> {
        if let Some(dir) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| TrackError::Io {
                path: dir.to_path_buf(),
                source,
            })?;
        }
        let tmp = stereo_cv::io::temp_path_for(path);
        let fourcc = cv(videoio::VideoWriter::fourcc('m', 'p', '4', 'v'), || {
            "fourcc".into()
        })?;
        let writer = cv(videoio::VideoWriter::new(&tmp, fourcc, fps, size, true), || {
            format!("creating the video writer for {}", path.display())
        })?;
        if !cv(writer.is_opened(), || "VideoWriter::isOpened".into())? {
            return Err(TrackError::input(path, "OpenCV cannot write an mp4v video here"));
        }
        Ok(Self {
            path: path.to_path_buf(),
            tmp,
            writer,
        })
    }

    /// Draw the row on a copy of `left` and append it.
    pub fn push(&mut self, left: &Mat, row: &Row, metric: bool) -> Result<(), TrackError> {
        let mut img = cv(left.try_clone(), || "copying the frame".into())?;
        draw(&mut img, row, metric)?;
        cv(self.writer.write(&img), || {
            format!("writing frame {} to {}", row.frame, self.path.display())
        })
    }

    /// Close the file and rename it onto its final name.
    pub fn finish(mut self) -> Result<(), TrackError> {
        cv(self.writer.release(), || {
            format!("closing {}", self.path.display())
        })?;
        if let Err(e) = stereo_cv::io::finish_temp_path(&self.tmp, &self.path) {
            let _ = std::fs::remove_file(&self.tmp);
            return Err(e.into());
        }
        Ok(())
    }
}

fn colour(status: Option<Status>) -> Scalar {
    match status {
        Some(Status::Lost) => Scalar::new(40.0, 40.0, 230.0, 0.0),
        Some(Status::Suspect) => Scalar::new(0.0, 200.0, 255.0, 0.0),
        Some(Status::Reacquired) => Scalar::new(255.0, 200.0, 0.0, 0.0),
        _ => Scalar::new(60.0, 220.0, 60.0, 0.0),
    }
}

/// Draw box, tip, depth text and status on `img` (BGR).
pub fn draw(img: &mut Mat, row: &Row, metric: bool) -> Result<(), TrackError> {
    let c = colour(row.status);
    let scale = (f64::from(img.cols()) / 1200.0).max(0.4);
    let thick = ((2.0 * scale).round() as i32).max(1);
    if let Some([x, y, w, h]) = row.bbox {
        let r = Rect::new(
            x.round() as i32,
            y.round() as i32,
            w.round() as i32,
            h.round() as i32,
        );
        cv(imgproc::rectangle(img, r, c, thick, imgproc::LINE_AA, 0), || {
            "drawing the box".into()
        })?;
    }
    if let Some([u, v]) = row.tip {
        let p = Point::new(u.round() as i32, v.round() as i32);
        let red = Scalar::new(0.0, 0.0, 255.0, 0.0);
        cv(
            imgproc::circle(img, p, (6.0 * scale) as i32 + 1, red, thick, imgproc::LINE_AA, 0),
            || "drawing the tip".into(),
        )?;
        cv(imgproc::circle(img, p, 1, red, -1, imgproc::LINE_8, 0), || {
            "drawing the tip".into()
        })?;
    }
    let depth = match (row.depth_mm, row.disparity_px) {
        (Some(z), _) if metric => format!("depth {z:.1} mm"),
        (_, Some(d)) => format!("disparity {d:.2} px (relative depth)"),
        _ => "depth unknown".into(),
    };
    let status = row.status.map_or("", |s| s.as_str());
    let lines = [format!("frame {}  {status}", row.frame), depth];
    for (i, s) in lines.iter().enumerate() {
        let org = Point::new((12.0 * scale) as i32, ((34.0 + 34.0 * i as f64) * scale) as i32);
        cv(
            imgproc::put_text(
                img,
                s,
                org,
                imgproc::FONT_HERSHEY_SIMPLEX,
                0.9 * scale,
                Scalar::all(0.0),
                thick + 2,
                imgproc::LINE_AA,
                false,
            ),
            || "drawing text".into(),
        )?;
        cv(
            imgproc::put_text(
                img,
                s,
                org,
                imgproc::FONT_HERSHEY_SIMPLEX,
                0.9 * scale,
                c,
                thick,
                imgproc::LINE_AA,
                false,
            ),
            || "drawing text".into(),
        )?;
    }
    Ok(())
}
