//! The whole calibration, from inputs to calibration + report + previews, in memory.
//! Nothing is written here: the caller writes the outputs once everything succeeded.

use std::path::PathBuf;
use std::time::Instant;

use camera_model::{Calibration, ImageSize, SbsLayout};
use indicatif::{ParallelProgressIterator, ProgressBar, ProgressStyle};
use opencv::core::Mat;
use opencv::imgcodecs;
use rayon::prelude::*;
use stereo_cv::rectify::{stereo_rectify, RectifyMaps};

use super::centroids;
use super::detect::{self, Board, Detection, Detector, SubPixWindow, Target};
use super::error::CalibError;
use super::inputs::{self, mat_size, PairInput, Unpaired};
use super::preview;
use super::quality::{self, QualityInputs};
use super::report::{BoardReport, CameraReport, PerView, Rejected, Report, Timing};
use super::solve::{self, DistortionModel, PairCorners, SolveOptions};
use super::worker::{Budget, Pool};

/// Where the views come from.
#[derive(Debug, Clone)]
pub enum Source {
    /// Left and right image sets (globs or folders), paired by the number in the names.
    Pairs { left: String, right: String },
    /// Side-by-side images (glob or folder), split by a layout file.
    SbsImages { pattern: String, layout: PathBuf },
    /// Every `every`-th frame pair of a left and a right video, read in step.
    Videos {
        left: PathBuf,
        right: PathBuf,
        every: usize,
    },
    /// Every `every`-th frame of a side-by-side video, split by a layout file.
    SbsVideo {
        video: PathBuf,
        layout: PathBuf,
        every: usize,
    },
    /// Every `every`-th stereo pair of two image topics of a ROS 1 `.bag` or ROS 2 MCAP file
    /// (a [`stereo_cv::source::StereoInput::Bag`]).
    Bag {
        input: stereo_cv::source::StereoInput,
        every: usize,
    },
}

/// Validated settings of one calibration.
#[derive(Debug, Clone)]
pub struct Settings {
    pub source: Source,
    pub board: Board,
    pub detector: Detector,
    /// `cornerSubPix` window for the classic detector.
    pub subpix_window: SubPixWindow,
    /// `stereoRectify` alpha (0: only valid pixels, 1: all source pixels, -1: OpenCV's choice).
    pub alpha: f64,
    pub solve: SolveOptions,
    /// How many used pairs get corner and rectified previews (0: no previews at all).
    pub preview_pairs: usize,
    /// Worker threads for detection (0: one per core).
    pub threads: usize,
    /// Time budget per detection attempt, run in worker processes; `None` runs the
    /// detectors in this process without a bound.
    pub budget: Option<Budget>,
}

impl Settings {
    /// Settings with the command line's defaults for everything but the input and the board:
    /// automatic detector and `cornerSubPix` window, `alpha` 0, intrinsics refined in the
    /// stereo step, 5-coefficient distortion, at least 5 pairs, outlier rejection on, circle
    /// centroids corrected, no previews, one detection thread per core, no detection time budget (the command line
    /// sets one: it needs the `stereo-calib` program, see [`Budget`]). Change fields with struct update syntax:
    /// `Settings { preview_pairs: 1, ..Settings::new(source, board) }`.
    pub fn new(source: Source, board: Board) -> Self {
        Settings {
            source,
            board,
            detector: Detector::Auto,
            subpix_window: SubPixWindow::Auto,
            alpha: 0.0,
            solve: SolveOptions {
                refine_intrinsics: true,
                distortion: DistortionModel::Radtan5,
                min_pairs: 5,
                reject_outliers: true,
                correct_centroids: true,
            },
            preview_pairs: 0,
            threads: 0,
            budget: None,
        }
    }
}

/// The result of a calibration: the calibration itself, the report, and preview pictures
/// (`(file name, image)`), all in memory.
#[derive(Debug)]
pub struct Outcome {
    pub calibration: Calibration,
    pub report: Report,
    pub previews: Vec<(String, Mat)>,
}

struct Detected {
    input: PairInput,
    size: ImageSize,
    left: Detection,
    right: Detection,
}

fn detect_pair(input: PairInput, settings: &Settings, pool: Option<&Pool>) -> Result<Detected, CalibError> {
    let (board, detector, window) = (&settings.board, settings.detector, settings.subpix_window);
    let (l, r) = input.load(imgcodecs::IMREAD_GRAYSCALE)?;
    let (ls, rs) = (mat_size(&l), mat_size(&r));
    if ls != rs {
        let (lp, rp) = input.files();
        return Err(CalibError::SizeMismatch {
            path: rp,
            size: rs.to_string(),
            first: lp,
            first_size: ls.to_string(),
        });
    }
    board.check_fits(ls)?;
    let left = detect::detect(&l, board, detector, window, pool)?;
    let right = detect::detect(&r, board, detector, window, pool)?;
    Ok(Detected {
        input,
        size: ls,
        left,
        right,
    })
}

fn load_inputs(source: &Source) -> Result<(Vec<PairInput>, Vec<Unpaired>), CalibError> {
    let layout = |p: &PathBuf| {
        SbsLayout::load(p).map_err(|e| CalibError::Layout {
            path: p.clone(),
            message: e.to_string(),
        })
    };
    match source {
        Source::Pairs { left, right } => inputs::file_pairs(left, right),
        Source::SbsImages { pattern, layout: l } => {
            Ok((inputs::sbs_files(pattern, &layout(l)?)?, Vec::new()))
        }
        Source::SbsVideo {
            video,
            layout: l,
            every,
        } => Ok((inputs::sbs_video_frames(video, &layout(l)?, *every)?, Vec::new())),
        Source::Videos { left, right, every } => {
            Ok((inputs::two_video_frames(left, right, *every)?, Vec::new()))
        }
        Source::Bag { input, every } => inputs::bag_frames(input, *every),
    }
}

fn list_files(files: &[PathBuf], max: usize) -> String {
    let mut names: Vec<String> = files.iter().take(max).map(|p| p.display().to_string()).collect();
    if files.len() > max {
        names.push(format!("and {} more", files.len() - max));
    }
    names.join(", ")
}

fn progress(len: usize) -> ProgressBar {
    let pb = ProgressBar::new(len as u64);
    if let Ok(style) = ProgressStyle::with_template("detecting corners {bar:40} {pos}/{len} pairs {elapsed}")
    {
        pb.set_style(style);
    }
    stereo_cli::progress(pb)
}

fn run_detection(
    inputs: Vec<PairInput>,
    settings: &Settings,
    pool: Option<&Pool>,
) -> Result<Vec<Detected>, CalibError> {
    let pb = progress(inputs.len());
    let work = || -> Vec<Result<Detected, CalibError>> {
        inputs
            .into_par_iter()
            .progress_with(pb.clone())
            .map(|input| detect_pair(input, settings, pool))
            .collect()
    };
    let results = if settings.threads > 0 {
        rayon::ThreadPoolBuilder::new()
            .num_threads(settings.threads)
            .build()
            .map_err(|e| CalibError::setting("--threads", e.to_string()))?
            .install(work)
    } else {
        work()
    };
    pb.finish_and_clear();
    results.into_iter().collect()
}

/// Check that every pair has the size of the first one.
fn common_size(detected: &[Detected]) -> Result<ImageSize, CalibError> {
    let first = detected
        .first()
        .ok_or_else(|| CalibError::Solve("no input pairs".into()))?;
    for d in detected {
        if d.size != first.size {
            return Err(CalibError::SizeMismatch {
                path: d.input.files().0,
                size: d.size.to_string(),
                first: first.input.files().0,
                first_size: first.size.to_string(),
            });
        }
    }
    Ok(first.size)
}

fn no_board_error(detected: &[Detected], board: &Board, pool: Option<&Pool>) -> CalibError {
    let files: Vec<PathBuf> = detected
        .iter()
        .flat_map(|d| {
            let (l, r) = d.input.files();
            if l == r {
                vec![l]
            } else {
                vec![l, r]
            }
        })
        .collect();
    let hint = detected
        .first()
        .and_then(|d| d.input.load(imgcodecs::IMREAD_GRAYSCALE).ok())
        .and_then(|(l, _)| detect::guess_board_size(&l, board, pool))
        .map(|(c, r)| {
            format!(
                ". A {c}x{r} board is visible in the first image: try --board {c}x{r} \
                 (--board counts inner corners, one less than the squares per side)"
            )
        })
        .unwrap_or_else(|| {
            if board.target == Target::Charuco {
                format!(
                    ". Check --dict ({} here; the printed sheet states it), --board (inner corners, one less than the squares per side), focus and lighting",
                    board.dictionary
                )
            } else {
                ". Check --board (inner corners, one less than the squares per side), focus and lighting".into()
            }
        });
    // Views whose search was stopped by the time budget: say so, with the attempts of the
    // first one (usually a board running out of the view).
    let over_budget: Vec<String> = detected
        .iter()
        .flat_map(|d| {
            let (l, r) = d.input.files();
            [(l, &d.left), (r, &d.right)]
        })
        .filter_map(|(path, det)| match det {
            Err(why) if why.contains("time budget") => Some(format!("{}: {why}", path.display())),
            _ => None,
        })
        .collect();
    let hint = match over_budget.first() {
        Some(first) => format!(
            "{hint}. {} image(s) ran out of the detection time budget (--detect-budget-s), usually a board running out of the view; {first}",
            over_budget.len()
        ),
        None => hint,
    };
    CalibError::NoBoard {
        board: board.to_string(),
        count: files.len(),
        files: list_files(&files, 8),
        hint,
    }
}

/// Run the whole calibration in memory.
pub fn calibrate(settings: &Settings) -> Result<Outcome, CalibError> {
    let t0 = Instant::now();
    if settings.solve.min_pairs < 3 {
        return Err(CalibError::setting("--min-pairs", "must be at least 3"));
    }
    let (inputs, unpaired) = load_inputs(&settings.source)?;
    let mut rejected: Vec<Rejected> = unpaired
        .iter()
        .map(|u| Rejected {
            pair: u.file.display().to_string(),
            reason: u.reason.clone(),
        })
        .collect();
    let pairs_total = inputs.len() + unpaired.len();
    if inputs.is_empty() {
        return Err(CalibError::TooFewPairs {
            used: 0,
            min: settings.solve.min_pairs,
            details: rejected
                .iter()
                .map(|r| format!("  {}: {}", r.pair, r.reason))
                .collect::<Vec<_>>()
                .join("\n"),
        });
    }
    let pool = settings.budget.clone().map(Pool::new);
    let detected = run_detection(inputs, settings, pool.as_ref())?;
    let size = common_size(&detected)?;
    let t_detect = t0.elapsed().as_secs_f64();

    if detected.iter().all(|d| d.left.is_err() && d.right.is_err()) {
        return Err(no_board_error(&detected, &settings.board, pool.as_ref()));
    }
    let mut pairs = Vec::new();
    let mut methods = std::collections::HashMap::new();
    let mut sources = std::collections::HashMap::new();
    let board = &settings.board;
    let whole_board = board.object_points();
    let charuco = match board.target {
        Target::Charuco => Some(board.charuco_spec().layout()?),
        _ => None,
    };
    for d in detected {
        match (&d.left, &d.right, &charuco) {
            (Ok(l), Ok(r), Some(layout)) => match detect::common_charuco(l, r, board) {
                Ok((ids, left, right)) => {
                    methods.insert(d.input.name.clone(), (l.method.clone(), r.method.clone()));
                    pairs.push(PairCorners {
                        name: d.input.name.clone(),
                        left,
                        right,
                        object: layout.object_points(&ids)?,
                        ids: Some(ids),
                    });
                }
                Err(why) => rejected.push(Rejected {
                    pair: d.input.name.clone(),
                    reason: why,
                }),
            },
            (Ok(l), Ok(r), None) => {
                methods.insert(d.input.name.clone(), (l.method.clone(), r.method.clone()));
                pairs.push(PairCorners {
                    name: d.input.name.clone(),
                    left: l.corners.clone(),
                    right: detect::match_order(&l.corners, &r.corners),
                    object: whole_board.clone(),
                    ids: None,
                });
            }
            (l, r, _) => {
                let mut why = Vec::new();
                let (lf, rf) = d.input.files();
                if let Err(e) = l {
                    why.push(format!("left {}: {e}", lf.display()));
                }
                if let Err(e) = r {
                    why.push(format!("right {}: {e}", rf.display()));
                }
                rejected.push(Rejected {
                    pair: d.input.name.clone(),
                    reason: why.join("; "),
                });
            }
        }
        sources.insert(d.input.name.clone(), d.input);
    }
    let too_few = |used: usize, rejected: &[Rejected]| CalibError::TooFewPairs {
        used,
        min: settings.solve.min_pairs,
        details: rejected
            .iter()
            .map(|r| format!("  {}: {}", r.pair, r.reason))
            .collect::<Vec<_>>()
            .join("\n"),
    };
    if pairs.len() < settings.solve.min_pairs {
        return Err(too_few(pairs.len(), &rejected));
    }

    let t1 = Instant::now();
    let sol = solve::solve(pairs, size, &settings.solve)?;
    let (sol, centroid_correction) = match settings.board.circle_radius_mm() {
        Some(radius_mm) if settings.solve.correct_centroids => {
            let (sol, c) = centroids::correct(sol, size, &settings.solve, radius_mm)?;
            (sol, Some(c))
        }
        _ => (sol, None),
    };
    for d in &sol.dropped {
        rejected.push(Rejected {
            pair: d.name.clone(),
            reason: d.reason.clone(),
        });
    }
    let fit = &sol.fit;
    let rect = stereo_rectify(&fit.rig, settings.alpha)?;
    let rows = quality::row_alignment(&sol.used, &fit.rig, &rect)?;
    let cov_l = quality::coverage(sol.used.iter().map(|p| &p.left), size);
    let cov_r = quality::coverage(sol.used.iter().map(|p| &p.right), size);
    let spread = quality::pose_spread_deg(&fit.left.board_rvecs);
    let warnings = quality::warnings(&cov_l, &cov_r, sol.used.len(), spread);
    let verdict = quality::verdict(&QualityInputs {
        rms_px: fit.rms_px,
        dy_mean_px: rows.mean_px,
        coverage_min: cov_l.fraction.min(cov_r.fraction),
        pairs_used: sol.used.len(),
        pose_spread_deg: spread,
    });
    let t_calib = t1.elapsed().as_secs_f64();

    let per_view = sol
        .used
        .iter()
        .zip(&fit.per_view_px)
        .map(|(p, &(l, r))| {
            let (lm, rm) = methods.get(&p.name).cloned().unwrap_or_default();
            let (left_file, right_file) = sources
                .get(&p.name)
                .map(|s| s.files())
                .map(|(a, b)| (a.display().to_string(), b.display().to_string()))
                .unwrap_or_default();
            PerView {
                pair: p.name.clone(),
                left_file,
                right_file,
                left_rms_px: l,
                right_rms_px: r,
                left_detector: lm,
                right_detector: rm,
            }
        })
        .collect();
    let calibration = Calibration {
        rig: fit.rig.clone(),
        rectification: Some(rect.clone()),
    };

    let mut previews = Vec::new();
    if settings.preview_pairs > 0 {
        let maps = RectifyMaps::new(&fit.rig, &rect)?;
        let n = sol.used.len();
        let k = settings.preview_pairs.min(n);
        let mut picks: Vec<usize> = (0..k)
            .map(|i| if k == 1 { 0 } else { i * (n - 1) / (k - 1) })
            .collect();
        picks.dedup();
        let mut base: Option<(Mat, Mat)> = None;
        for i in picks {
            let p = &sol.used[i];
            let Some(src) = sources.get(&p.name) else { continue };
            let (l, r) = src.load(imgcodecs::IMREAD_COLOR)?;
            let title = format!("pair {}", p.name);
            previews.push((
                format!("corners_{}.png", p.name),
                preview::corners_pair(&l, &r, p, &settings.board, &title)?,
            ));
            previews.push((
                format!("rectified_{}.png", p.name),
                preview::rectified_pair(&l, &r, &maps, &format!("{title} rectified"))?,
            ));
            if base.is_none() {
                base = Some((l, r));
            }
        }
        if let Some((l, r)) = base {
            previews.push((
                "coverage_left.png".into(),
                preview::coverage_map(&l, &cov_l, sol.used.iter().map(|p| &p.left), "left")?,
            ));
            previews.push((
                "coverage_right.png".into(),
                preview::coverage_map(&r, &cov_r, sol.used.iter().map(|p| &p.right), "right")?,
            ));
        }
    }

    let b = &settings.board;
    let report = Report {
        tool: "stereo-calib",
        version: env!("CARGO_PKG_VERSION"),
        schema: super::report::REPORT_SCHEMA,
        board: BoardReport::new(b),
        image_width: size.width,
        image_height: size.height,
        detector: settings.detector,
        subpix_window_px: match settings.subpix_window {
            SubPixWindow::Auto => None,
            SubPixWindow::Fixed(h) => Some(h),
        },
        distortion_model: settings.solve.distortion,
        pairs_total,
        pairs_used: sol.used.len(),
        rejected,
        rms_px: fit.rms_px,
        left_rms_px: fit.left.rms_px,
        right_rms_px: fit.right.rms_px,
        per_view,
        rectified_y_error_mean_px: rows.mean_px,
        rectified_y_error_max_px: rows.max_px,
        baseline_mm: fit.rig.baseline_mm(),
        rotation_deg: fit.rig.rotation_angle_deg(),
        alpha: settings.alpha,
        rectified_focal_px: rect.focal_px(),
        left: CameraReport::new(
            &fit.rig.left,
            fit.left.std_fx_fy_cx_cy_px,
            fit.left.rms_px,
            &cov_l,
        ),
        right: CameraReport::new(
            &fit.rig.right,
            fit.right.std_fx_fy_cx_cy_px,
            fit.right.rms_px,
            &cov_r,
        ),
        pose_spread_deg: spread,
        intrinsics_refined_in_stereo: settings.solve.refine_intrinsics,
        centroid_correction,
        warnings,
        verdict,
        timing: Timing {
            detection_s: t_detect,
            calibration_s: t_calib,
            total_s: t0.elapsed().as_secs_f64(),
        },
    };
    Ok(Outcome {
        calibration,
        report,
        previews,
    })
}
