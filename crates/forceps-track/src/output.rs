//! The track CSV (plain CSV: one header line, then one row per frame, no comment lines;
//! written row by row, flushed after each, under a temporary name that is renamed when the
//! run ends, also when it ends with an error), the JSON summary (which also says what the
//! columns mean for this run: units, tracker, matcher, frame rate, smoothing) and the TUM
//! trajectory of the tip.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::TrackError;
use crate::health::Status;

/// The CSV header line.
pub const CSV_COLUMNS: &str =
    "frame,time_s,status,box_x,box_y,box_w,box_h,tip_x,tip_y,tip_confidence,end_x,end_y,disparity_px,depth_mm,x_mm,y_mm,z_mm,point_x,point_y";

/// One frame of the track. Box and tip in (rectified) left-view pixels: the box in
/// pixel-edge coordinates (`box_x..box_x + box_w`), the tip in pixel-centre coordinates.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Row {
    pub frame: usize,
    pub time_s: Option<f64>,
    pub status: Option<Status>,
    pub bbox: Option<[f64; 4]>,
    pub tip: Option<[f64; 2]>,
    /// The tip measurement's support, 0..=1 ([`crate::tip::TipEstimate::confidence`]).
    pub tip_confidence: Option<f64>,
    /// The instrument's far end as a pixel of its segmented region, view pixel centres
    /// ([`crate::tip::TipEstimate::end_u`]).
    pub instrument_end: Option<[f64; 2]>,
    pub disparity_px: Option<f64>,
    pub depth_mm: Option<f64>,
    pub xyz_mm: Option<[f64; 3]>,
    /// The point the user chose (the first box's centre) as the tracker follows it: the
    /// tracker's box centre, view pixel centres.
    pub chosen_point: Option<[f64; 2]>,
}

impl Row {
    pub fn to_csv(&self) -> String {
        fn opt(v: Option<f64>, digits: usize) -> String {
            v.map(|x| format!("{x:.digits$}")).unwrap_or_default()
        }
        let b = self.bbox.map_or([None; 4], |b| b.map(Some));
        let t = self.tip.map_or([None; 2], |t| t.map(Some));
        let e = self.instrument_end.map_or([None; 2], |t| t.map(Some));
        let p = self.xyz_mm.map_or([None; 3], |p| p.map(Some));
        let c = self.chosen_point.map_or([None; 2], |c| c.map(Some));
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            self.frame,
            opt(self.time_s, 4),
            self.status.map(|s| s.as_str()).unwrap_or(""),
            opt(b[0], 2),
            opt(b[1], 2),
            opt(b[2], 2),
            opt(b[3], 2),
            opt(t[0], 2),
            opt(t[1], 2),
            opt(self.tip_confidence, 3),
            opt(e[0], 2),
            opt(e[1], 2),
            opt(self.disparity_px, 3),
            opt(self.depth_mm, 2),
            opt(p[0], 2),
            opt(p[1], 2),
            opt(p[2], 2),
            opt(c[0], 2),
            opt(c[1], 2),
        )
    }
}

/// Appends rows to a temporary file next to the target; [`CsvWriter::finish`] renames it.
#[derive(Debug)]
pub struct CsvWriter {
    path: PathBuf,
    tmp: PathBuf,
    out: Option<BufWriter<File>>,
}

impl CsvWriter {
    /// Create the temporary file and write the header line.
    pub fn create(path: &Path) -> Result<Self, TrackError> {
        let io = |source| TrackError::Io {
            path: path.to_path_buf(),
            source,
        };
        if let Some(dir) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let tmp = stereo_cv::io::temp_path_for(path);
        let mut out = BufWriter::new(File::create(&tmp).map_err(io)?);
        writeln!(out, "{CSV_COLUMNS}").map_err(io)?;
        out.flush().map_err(io)?;
        Ok(Self {
            path: path.to_path_buf(),
            tmp,
            out: Some(out),
        })
    }

    /// Append one row and flush it to the file.
    pub fn push(&mut self, row: &Row) -> Result<(), TrackError> {
        let io = |source| TrackError::Io {
            path: self.tmp.clone(),
            source,
        };
        let out = self
            .out
            .as_mut()
            .ok_or_else(|| TrackError::invalid("CSV", "already finished"))?;
        writeln!(out, "{}", row.to_csv()).map_err(io)?;
        out.flush().map_err(io)?;
        Ok(())
    }

    /// Flush, close and rename the file onto its final name.
    pub fn finish(&mut self) -> Result<(), TrackError> {
        let Some(out) = self.out.take() else { return Ok(()) };
        let file = out.into_inner().map_err(|e| TrackError::Io {
            path: self.tmp.clone(),
            source: e.into_error(),
        })?;
        file.sync_all().map_err(|source| TrackError::Io {
            path: self.tmp.clone(),
            source,
        })?;
        drop(file);
        if let Err(e) = stereo_cv::io::finish_temp_path(&self.tmp, &self.path) {
            // Not renamed (the target is a folder, or not writable): no hidden file stays.
            let _ = std::fs::remove_file(&self.tmp);
            return Err(e.into());
        }
        Ok(())
    }

    /// Remove the temporary file without writing the target (a run that failed before its
    /// first row).
    pub fn discard(mut self) {
        self.out = None;
        let _ = std::fs::remove_file(&self.tmp);
    }
}

impl Drop for CsvWriter {
    /// A writer dropped without `finish` (a panic) still keeps its rows.
    fn drop(&mut self) {
        if self.out.is_some() {
            let _ = self.finish();
        }
    }
}

/// Version of `track.json`'s layout: 2 adds `tool`, `version`, `schema`.
pub const SUMMARY_SCHEMA: u32 = 2;

/// The JSON summary written next to the CSV.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct Summary {
    /// Always `forceps-track`.
    pub tool: &'static str,
    pub version: &'static str,
    /// [`SUMMARY_SCHEMA`].
    pub schema: u32,
    pub frames: usize,
    pub tracked: usize,
    pub suspect: usize,
    pub reacquired: usize,
    pub lost: usize,
    /// Frames per second of the whole run (decode, tracking, disparity, CSV; and the
    /// annotated video when asked for).
    pub frames_per_s: f64,
    pub seconds: f64,
    pub depth_units: String,
    pub tracker: String,
    pub track_width_px: u32,
    pub rectified_by_tool: bool,
    pub smoothing: Option<String>,
    /// Frame rate of the input (the video's, or `--fps`); `time_s` of the CSV is
    /// `frame / frame_rate_fps` (empty when unknown).
    pub frame_rate_fps: Option<f64>,
    /// How the views were made row-aligned: `"calibration"` (remapped by `--calib`),
    /// `"calibration (already rectified)"`, or `"none"` (taken as rectified).
    pub rectification: String,
    /// What the CSV's columns mean in this run (coordinates, depth model, tracker, matcher,
    /// frame rate, smoothing), one sentence each.
    pub notes: Vec<String>,
    /// Warnings about the input, each naming its file (damage the video decoder concealed).
    pub warnings: Vec<String>,
    pub csv: String,
    /// The TUM trajectory file (`--tum`), when written.
    pub tum: Option<String>,
    /// The error that stopped the run early (`None` for a complete run).
    pub error: Option<String>,
    /// Frames whose tip was measured on the second thread while the tracker ran (the
    /// predicted window agreed with the tracker's).
    pub parallel_measurements: usize,
    /// Frames whose tip came from a window grown because a jaw had opened past the first one
    /// (`measure.regrow`).
    pub regrown_measurements: usize,
    /// Re-acquisition candidates refused because their tip lay at another depth than the
    /// last good frame's (`health.reacquire_depth_frames`).
    pub refused_reacquisitions: usize,
    /// Frames re-acquired by depth, not by the template (`health.reacquire_by_depth`).
    pub depth_reacquisitions: usize,
    /// Candidates found by depth and refused: another disparity, a shaft axis turned more
    /// than `health.reacquire_max_turn_deg`, or more than `health.reacquire_max_nearer_frac`
    /// of the window nearer than the tip.
    pub refused_depth_candidates: usize,
    /// Frames whose measured tip jumped away from the tracker's motion and its own, so the
    /// last tip moved with the tracker was reported instead (status suspect, confidence 0;
    /// `measure.max_tip_jump_frac`).
    pub held_tips: usize,
    /// Measurements whose window was longer than `matcher.max_window_px`, so matched at a
    /// lower resolution, and the lowest resolution used (share of the depth parameter set's
    /// own; 1 when every window was matched at it).
    pub coarse_measurements: usize,
    pub lowest_match_scale: f64,
    /// The first frame's tip was measured again at full resolution and kept
    /// (`measure.first_frame_full_res_frac`).
    pub first_frame_full_resolution: bool,
    /// The user's box lay inside the instrument's outline, so every tip window after the
    /// first frame was grown to `measure.min_window_frac` of the view.
    pub small_box: bool,
    /// Where the time went, ms per frame (tracking and disparity overlap in time).
    pub timing_ms_per_frame: Timing,
}

/// Mean time per frame of each stage, ms.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct Timing {
    pub decode: f64,
    pub rectify_and_resize: f64,
    pub track: f64,
    pub disparity: f64,
    /// Parts of `disparity` (the depth matcher's own stage times).
    pub disparity_prefilter: f64,
    pub disparity_match: f64,
    pub disparity_post: f64,
    pub tip_and_health: f64,
    pub output: f64,
}

/// The tip as a TUM trajectory (`timestamp tx ty tz qx qy qz qw`, metres, one line per
/// frame with a 3D tip, in the (rectified) left camera frame; the orientation is unknown and
/// written as the identity quaternion), for evo and ROS tools. `timestamp` is the row's
/// `time_s`; rows without a time or a point are left out.
pub fn tum_text(rows: &[Row]) -> String {
    let mut out = String::from("# timestamp tx ty tz qx qy qz qw\n");
    for r in rows {
        if let (Some(t), Some([x, y, z])) = (r.time_s, r.xyz_mm) {
            out.push_str(&format!(
                "{t:.6} {:.6} {:.6} {:.6} 0 0 0 1\n",
                x / 1e3,
                y / 1e3,
                z / 1e3
            ));
        }
    }
    out
}

/// Write [`tum_text`] to `path` (temporary file, then renamed).
pub fn write_tum(path: &Path, rows: &[Row]) -> Result<(), TrackError> {
    stereo_cv::io::write_atomic(path, tum_text(rows).as_bytes())?;
    Ok(())
}

impl Summary {
    pub fn write(&self, path: &Path) -> Result<(), TrackError> {
        let json = serde_json::to_string_pretty(self)
            .map_err(|e| TrackError::invalid("summary", format!("cannot serialise: {e}")))?;
        stereo_cv::io::write_atomic(path, format!("{json}\n").as_bytes())?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn row_has_every_column_and_empty_unknowns() {
        let r = Row {
            frame: 3,
            status: Some(Status::Lost),
            ..Row::default()
        };
        let line = r.to_csv();
        assert_eq!(line.split(',').count(), CSV_COLUMNS.split(',').count());
        assert_eq!(line, "3,,lost,,,,,,,,,,,,,,,,");
    }

    #[test]
    fn rows_are_kept_when_finished_early() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        let mut w = CsvWriter::create(&path).unwrap();
        w.push(&Row {
            frame: 0,
            ..Row::default()
        })
        .unwrap();
        assert!(!path.exists(), "the final name appears only when finished");
        drop(w);
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.lines().count(), 2, "{text}");
        assert!(text.starts_with("frame,time_s"), "plain CSV: the header first");
    }

    #[test]
    fn tum_lines_are_metres_at_the_row_time_and_skip_rows_without_a_point() {
        let rows = [
            Row {
                frame: 0,
                time_s: Some(0.0),
                xyz_mm: Some([1.0, -2.0, 60.0]),
                ..Row::default()
            },
            Row {
                frame: 1,
                time_s: Some(0.04),
                ..Row::default()
            },
            Row {
                frame: 2,
                time_s: Some(0.08),
                xyz_mm: Some([0.5, 0.0, 61.5]),
                ..Row::default()
            },
        ];
        let text = tum_text(&rows);
        let lines: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).collect();
        assert_eq!(
            lines,
            [
                "0.000000 0.001000 -0.002000 0.060000 0 0 0 1",
                "0.080000 0.000500 0.000000 0.061500 0 0 0 1"
            ]
        );
    }
}
