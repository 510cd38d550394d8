//! `stereo-depth tune`: the interactive window (default) or the automatic search (`--auto`)
//! on a pair, an image sequence, two videos or a side-by-side video, read through
//! `stereo_cv::source` and rectified through `stereo_cv::rectify::Rectifier`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{anyhow, bail, Context, Result};
use camera_model::SbsLayout;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use opencv::core::Mat;
use opencv::imgcodecs;
use opencv::prelude::*;
use stereo_cv::mat::mat_size;
use stereo_cv::rectify::Rectifier;
use stereo_cv::source::{SourceOptions, StereoInput, StereoSource};

use super::compute::load_calibration;
use crate::eval::{read_disparity, ErrorRule};
use crate::geometry::DepthGeometry;
use crate::params::{Algorithm, DepthParams};
use crate::tune::score::{score_frames, Objective, ScoreFrame, SelfSupervised};
use crate::tune::search::{coordinate_descent, SearchEvent, SearchOptions, Stop};
use crate::tune::segments;
use crate::tune::space::Space;
use crate::tune::window::{self, Script, WindowFrame, WindowOptions};
use crate::tune::write_tuned;

#[derive(Args, Debug, Clone)]
pub struct TuneArgs {
    /// Left image (file, folder or glob: a sequence) or left video.
    #[arg(long, requires = "right", conflicts_with = "sbs", value_parser = super::glob_pattern())]
    pub left: Option<String>,
    /// Right image(s) or video, as for --left.
    #[arg(long, requires = "left", value_parser = super::glob_pattern())]
    pub right: Option<String>,
    /// Side-by-side video or image(s); needs --layout.
    #[arg(long, requires = "layout", value_parser = super::glob_pattern())]
    pub sbs: Option<String>,
    /// Side-by-side layout TOML.
    #[arg(long)]
    pub layout: Option<PathBuf>,
    /// A ROS 1 .bag or ROS 2 MCAP file: the image topics --left-topic and --right-topic,
    /// paired by header stamp (as stereo-depth --bag).
    #[arg(long, requires_all = ["left_topic", "right_topic"], conflicts_with_all = ["left", "sbs"], value_parser = super::video_path())]
    pub bag: Option<PathBuf>,
    /// The left image topic of --bag.
    #[arg(long, requires = "bag")]
    pub left_topic: Option<String>,
    /// The right image topic of --bag.
    #[arg(long, requires = "bag")]
    pub right_topic: Option<String>,
    /// Calibration file(s) in any supported format; the frames are rectified first unless
    /// --rectified is given.
    #[arg(long, num_args = 1..=2)]
    pub calib: Vec<PathBuf>,
    /// Format of --calib; detected when left out.
    #[arg(long)]
    pub calib_format: Option<String>,
    /// Which pair of a KITTI calib.txt: grey (P0/P1) or colour (P2/P3).
    #[arg(long, default_value = "grey")]
    pub kitti_pair: String,
    /// The frames are already rectified.
    #[arg(long)]
    pub rectified: bool,
    /// Focal length of the rectified pair, px (with --rectified and no --calib: depth in mm
    /// at the mouse pointer).
    #[arg(long, requires = "baseline_mm")]
    pub focal_px: Option<f64>,
    /// Baseline of the rectified pair, mm (with --focal-px).
    #[arg(long, requires = "focal_px")]
    pub baseline_mm: Option<f64>,
    /// stereoRectify alpha when rectifying.
    #[arg(long, default_value_t = 0.0)]
    pub alpha: f64,
    /// Starting parameter file (TOML).
    #[arg(long, conflicts_with = "preset")]
    pub params: Option<PathBuf>,
    /// Starting preset (default: default).
    #[arg(long)]
    pub preset: Option<String>,
    /// Override a key of the starting set (repeatable; TOML syntax).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Matcher to tune: sgbm or bm (default: the starting set's).
    #[arg(long)]
    pub algorithm: Option<String>,
    /// Ground-truth disparity of the (rectified) left view of a single pair: PFM, 8-bit
    /// PNG (x4, Middlebury) or 16-bit PNG (x256, KITTI).
    #[arg(long)]
    pub gt: Option<PathBuf>,
    /// Divide ground-truth PNG values by this (default 4 for 8-bit, 256 for 16-bit).
    #[arg(long)]
    pub gt_scale: Option<f64>,
    /// Error metric with --gt: bad1 (Middlebury bad 1.0), d1 (KITTI: > 3 px and > 5 %), or
    /// auto (d1 for a 16-bit PNG, else bad1).
    #[arg(long, default_value = "auto")]
    pub metric: String,
    /// What --auto minimises: gt (the error against --gt) or self (the self-supervised
    /// score; with --gt the error is then only reported). Default: gt when --gt is given.
    #[arg(long)]
    pub score: Option<String>,
    /// Search automatically instead of opening the window.
    #[arg(long)]
    pub auto: bool,
    /// Where the tuned set is written (TOML); the window's `s` key writes it too.
    #[arg(short = 'o', long, default_value = "tuned.toml")]
    pub output: PathBuf,
    /// Frames of a sequence or video scored per parameter set (evenly spread), or shown.
    #[arg(long, default_value_t = 5)]
    pub frames: usize,
    /// Read only every n-th frame of a video or sequence.
    #[arg(long, default_value_t = 1)]
    pub every: usize,
    /// Read at most this many frames.
    #[arg(long)]
    pub max_frames: Option<usize>,
    /// One parameter set per lighting condition (segments of steady frame brightness).
    #[arg(long, requires = "auto")]
    pub per_segment: bool,
    /// A new segment starts where the mean grey level moves by more than this (0..255).
    #[arg(long, default_value_t = 20.0)]
    pub segment_threshold: f64,
    /// ... for at least this many frames in a row.
    #[arg(long, default_value_t = 5)]
    pub segment_min_frames: usize,
    /// Seed of the search (the order of the dimensions, the restarts' changes).
    #[arg(long, default_value_t = SearchOptions::default().seed)]
    pub seed: u64,
    /// Most rounds of one descent of coordinate descent.
    #[arg(long, default_value_t = SearchOptions::default().max_rounds)]
    pub rounds: usize,
    /// Descents restarted from the best set with a few dimensions changed at random (0: one
    /// plain descent).
    #[arg(long, default_value_t = SearchOptions::default().restarts)]
    pub restarts: usize,
    /// How many dimensions each restart changes.
    #[arg(long, default_value_t = SearchOptions::default().perturbed_dims as u32,
          value_parser = clap::value_parser!(u32).range(1..=8))]
    pub perturbed_dims: u32,
    /// Most parameter sets scored.
    #[arg(long, default_value_t = SearchOptions::default().max_evaluations)]
    pub max_evals: usize,
    /// Time budget of one search, s: no new set is scored after it (0: none; with a budget
    /// the result can depend on the machine's speed).
    #[arg(long, default_value_t = 540.0)]
    pub budget_s: f64,
    /// Drive the window by a script of commands instead of the keyboard (see docs).
    #[arg(long, conflicts_with = "auto")]
    pub script: Option<PathBuf>,
}

pub fn run(args: &TuneArgs) -> Result<()> {
    if args.frames == 0 || args.every == 0 {
        bail!("--frames and --every must be at least 1");
    }
    if !(args.budget_s >= 0.0 && args.budget_s.is_finite()) {
        bail!(
            "--budget-s {}: must be >= 0 seconds (0: no budget)",
            args.budget_s
        );
    }
    let base = start_params(args)?;
    let input = input_of(args)?;
    if args.per_segment {
        return run_segments(args, &base, &input);
    }
    let frames = read_frames(args, &input, None)?;
    if args.auto {
        let objective = objective(args)?;
        run_auto(args, &base, &frames.frames, objective, &args.output, &frames.name)?;
        Ok(())
    } else {
        run_window(args, base, frames)
    }
}

fn start_params(args: &TuneArgs) -> Result<DepthParams> {
    let mut p = match (&args.params, &args.preset) {
        (Some(path), _) => DepthParams::load_with_overrides(path, &args.set)?,
        (None, name) => DepthParams::preset_with_overrides(name.as_deref().unwrap_or("default"), &args.set)?,
    };
    if let Some(a) = &args.algorithm {
        p.matcher.algorithm = match a.as_str() {
            "sgbm" => Algorithm::Sgbm,
            "bm" => Algorithm::Bm,
            other => bail!("--algorithm {other}: expected sgbm or bm"),
        };
        if p.matcher.algorithm == Algorithm::Bm {
            p.prefilter.color = crate::params::ColorInput::Grey;
            if p.matcher.block_size < 5 {
                p.matcher.block_size = 5;
            }
        }
        p.validate().context("--algorithm")?;
    }
    Ok(p)
}

fn input_of(args: &TuneArgs) -> Result<StereoInput> {
    if let Some(bag) = &args.bag {
        return super::inputs::bag_input(bag, &args.left_topic, &args.right_topic);
    }
    if let Some(sbs) = &args.sbs {
        let layout_path = args
            .layout
            .as_ref()
            .ok_or_else(|| anyhow!("--sbs needs --layout"))?;
        return Ok(StereoInput::SideBySide {
            input: sbs.clone(),
            layout: SbsLayout::load(layout_path)?,
        });
    }
    let (Some(l), Some(r)) = (&args.left, &args.right) else {
        bail!("give --left and --right, --sbs with --layout, or --bag with --left-topic and --right-topic");
    };
    Ok(StereoInput::pair(l, r))
}

/// The frames read for tuning, rectified, with the depth geometry when known.
struct Frames {
    name: String,
    frames: Vec<ScoreFrame>,
    indices: Vec<usize>,
    names: Vec<String>,
    geometry: Option<DepthGeometry>,
}

fn source_options(args: &TuneArgs) -> SourceOptions {
    SourceOptions {
        every: args.every,
        max_frames: args.max_frames,
        // A bag's message without a partner is skipped: tuning needs a sample, not every frame.
        allow_unpaired: args.bag.is_some(),
        ..SourceOptions::default()
    }
}

/// Positions to keep out of `n` frames: `k` evenly spread (all when `k >= n`).
fn spread(n: usize, k: usize) -> Vec<usize> {
    if k >= n {
        return (0..n).collect();
    }
    (0..k).map(|i| (i * n + n / 2) / k).collect()
}

/// Read the input; keep the frames at positions `keep` (by default `--frames` evenly spread).
fn read_frames(args: &TuneArgs, input: &StereoInput, keep: Option<&[usize]>) -> Result<Frames> {
    let mut source = StereoSource::open(input, &source_options(args))?;
    let announced = source
        .announced_len()
        .map(|n| n.div_ceil(args.every))
        .map(|n| args.max_frames.map_or(n, |m| n.min(m)));
    let wanted: Option<Vec<usize>> = match keep {
        Some(k) => Some(k.to_vec()),
        None => announced.map(|n| spread(n, args.frames)),
    };
    let name = describe_input(input);
    let mut rectifier: Option<Rectifier> = None;
    let mut geometry = None;
    let mut kept: Vec<(usize, String, Mat, Mat)> = Vec::new();
    let mut position = 0usize;
    while let Some(frame) = source.next_frame()? {
        let here = position;
        position += 1;
        if let Some(w) = &wanted {
            if !w.contains(&here) {
                if w.iter().all(|&p| p < here) {
                    break;
                }
                continue;
            }
        }
        if kept.is_empty() {
            let (r, g) = rectification(args, &frame.left)?;
            rectifier = r;
            geometry = g;
        }
        let (l, r) = match &rectifier {
            Some(rect) => (
                rect.left(&frame.left)?.into_owned(),
                rect.right(&frame.right)?.into_owned(),
            ),
            None => (frame.left, frame.right),
        };
        kept.push((frame.index, frame.name, l, r));
    }
    // Complete when the input was read to its end (not when the last sample came first).
    super::inputs::warn_source(&source);
    if kept.is_empty() {
        bail!("{name}: no frame could be read");
    }
    if wanted.is_none() && kept.len() > args.frames {
        // Length unknown beforehand: spread over what was read.
        let pick = spread(kept.len(), args.frames);
        kept = kept
            .into_iter()
            .enumerate()
            .filter(|(i, _)| pick.contains(i))
            .map(|(_, f)| f)
            .collect();
    }
    let gt = match &args.gt {
        Some(path) => {
            if kept.len() != 1 || announced.is_some_and(|n| n > 1) {
                bail!(
                    "--gt {}: ground truth is for a single pair; this input has several frames",
                    path.display()
                );
            }
            Some((read_disparity(path, args.gt_scale)?, error_rule(args, path)?))
        }
        None => None,
    };
    let mut frames = Vec::new();
    let (mut indices, mut names) = (Vec::new(), Vec::new());
    for (index, fname, l, r) in kept {
        let f = ScoreFrame::new(l, r, gt.clone()).with_context(|| {
            format!(
                "{name} frame {index}{}",
                args.gt
                    .as_ref()
                    .map_or(String::new(), |g| format!(" with --gt {}", g.display()))
            )
        })?;
        frames.push(f);
        indices.push(index);
        names.push(fname);
    }
    Ok(Frames {
        name,
        frames,
        indices,
        names,
        geometry,
    })
}

fn describe_input(input: &StereoInput) -> String {
    match input {
        StereoInput::Images { left, right } => format!("{left} + {right}"),
        StereoInput::Videos { left, right } => format!("{} + {}", left.display(), right.display()),
        StereoInput::SideBySide { input, .. } => input.clone(),
        StereoInput::Bag {
            path,
            left_topic,
            right_topic,
        } => format!("{} ({left_topic} + {right_topic})", path.display()),
    }
}

fn rectification(args: &TuneArgs, first_left: &Mat) -> Result<(Option<Rectifier>, Option<DepthGeometry>)> {
    let size = mat_size(first_left);
    if args.calib.is_empty() {
        if !args.rectified {
            bail!("say how the pair relates: --calib FILE (it is rectified first) or --rectified (already rectified)");
        }
        return Ok(match (args.focal_px, args.baseline_mm) {
            (Some(f), Some(b)) if f > 0.0 && b > 0.0 => {
                let (cx, cy) = (
                    (f64::from(size.width) - 1.0) / 2.0,
                    (f64::from(size.height) - 1.0) / 2.0,
                );
                (None, Some(DepthGeometry::from_pinhole(f, b, cx, cy, 0.0)))
            }
            (Some(f), Some(b)) => bail!("--focal-px {f} and --baseline-mm {b} must both be > 0"),
            _ => (None, None),
        });
    }
    let calib = load_calibration(&args.calib, args.calib_format.as_deref(), &args.kitti_pair, size)?;
    if args.rectified {
        return Ok((None, Some(DepthGeometry::from_rectified_calibration(&calib))));
    }
    let r = Rectifier::with_alpha(&calib, size, args.alpha).with_context(|| {
        let files: Vec<String> = args.calib.iter().map(|p| p.display().to_string()).collect();
        format!("--calib {}", files.join(" "))
    })?;
    let g = DepthGeometry::from_rectification(r.rectification());
    Ok((Some(r), Some(g)))
}

fn error_rule(args: &TuneArgs, gt: &Path) -> Result<ErrorRule> {
    Ok(match args.metric.as_str() {
        "bad1" => ErrorRule::BAD1,
        "d1" => ErrorRule::KITTI_D1,
        "auto" => {
            let is_png = gt.extension().is_some_and(|e| e.eq_ignore_ascii_case("png"));
            let deep = is_png
                && stereo_cv::io::read_image(gt, imgcodecs::IMREAD_UNCHANGED)?.depth()
                    == opencv::core::CV_16U;
            if deep {
                ErrorRule::KITTI_D1
            } else {
                ErrorRule::BAD1
            }
        }
        other => bail!("--metric {other}: expected bad1, d1 or auto"),
    })
}

fn objective(args: &TuneArgs) -> Result<Objective> {
    Ok(match (args.score.as_deref(), &args.gt) {
        (Some("gt") | None, Some(gt)) => Objective::GroundTruth(error_rule(args, gt)?),
        (Some("gt"), None) => bail!("--score gt needs --gt"),
        (Some("self") | None, _) => Objective::SelfSupervised(SelfSupervised::default()),
        (Some(other), _) => bail!("--score {other}: expected gt or self"),
    })
}

fn rule_name(r: ErrorRule) -> String {
    if r.relative.is_some() {
        "D1".into()
    } else {
        format!("bad {:.1}", r.max_error_px)
    }
}

fn metric_name(o: Objective) -> String {
    match o {
        Objective::GroundTruth(r) => format!("{} (%)", rule_name(r)),
        Objective::SelfSupervised(_) => "self-supervised score".into(),
    }
}

/// What one automatic search reached.
#[derive(Debug, serde::Serialize)]
struct AutoOutcome {
    start_score: f64,
    best_score: f64,
    evaluations: usize,
    time_s: f64,
    params_file: String,
}

fn run_auto(
    args: &TuneArgs,
    base: &DepthParams,
    frames: &[ScoreFrame],
    objective: Objective,
    out: &Path,
    input_name: &str,
) -> Result<AutoOutcome> {
    let t0 = Instant::now();
    let width = frames[0].width() as u32;
    let space = Space::new(base.matcher.algorithm, width, base);
    let options = SearchOptions {
        seed: args.seed,
        max_rounds: args.rounds,
        max_evaluations: args.max_evals,
        budget: (args.budget_s > 0.0).then(|| std::time::Duration::from_secs_f64(args.budget_s)),
        restarts: args.restarts,
        perturbed_dims: args.perturbed_dims as usize,
    };
    let metric = metric_name(objective);
    stereo_cli::note!(
        "tune: {} frame(s) of {input_name}, {} dimensions, minimising the {metric}",
        frames.len(),
        space.dims.len()
    );
    let pb = ProgressBar::new(0);
    if let Ok(s) =
        ProgressStyle::with_template("round {prefix} {bar:30} {pos}/{len} sets  best {msg}  {elapsed}")
    {
        pb.set_style(s);
    }
    let pb = stereo_cli::progress(pb);
    let result = coordinate_descent(
        &space,
        base,
        options,
        |p| Ok(score_frames(frames, p, objective)?.score),
        |e| match e {
            SearchEvent::RoundStarted {
                descent,
                round,
                planned,
            } => {
                pb.reset();
                pb.set_length(planned as u64);
                pb.set_prefix(if descent == 0 {
                    round.to_string()
                } else {
                    format!("{round} of restart {descent}")
                });
            }
            SearchEvent::Evaluated {
                evaluations,
                score,
                best,
            } => {
                stereo_cli::verbose!("tune: set {evaluations}: {metric} {score:.3} (best {best:.3})");
                pb.inc(1);
                pb.set_message(format!("{best:.3}"));
            }
            SearchEvent::RoundFinished {
                descent,
                round,
                score,
                best,
                evaluations,
                changes,
            } => {
                let moved = if changes.is_empty() {
                    " (no change)".to_owned()
                } else {
                    format!(" ({})", changes.join(" "))
                };
                pb.suspend(|| {
                    if descent == 0 {
                        stereo_cli::note!("tune: round {round}: best {metric} {best:.3} after {evaluations} sets{moved}")
                    } else {
                        stereo_cli::note!(
                            "tune: restart {descent}, round {round}: {metric} {score:.3} (best {best:.3}) after {evaluations} sets{moved}"
                        )
                    }
                });
            }
            SearchEvent::Restarted {
                descent,
                score,
                changes,
            } => {
                pb.suspend(|| {
                    stereo_cli::note!(
                        "tune: restart {descent}: from the best set with {}: {metric} {score:.3}",
                        changes.join(" ")
                    )
                });
            }
        },
    )?;
    pb.finish_and_clear();
    let time_s = t0.elapsed().as_secs_f64();
    let why = match result.stop {
        Stop::Converged => "converged".to_owned(),
        Stop::Rounds => format!("the last descent stopped after --rounds {}", args.rounds),
        Stop::Evaluations => format!("stopped after --max-evals {}", args.max_evals),
        Stop::Budget => format!("stopped by the time budget --budget-s {}", args.budget_s),
    };
    stereo_cli::note!("tune: {why}");
    let mut best = result.best.clone();
    let final_scores = score_frames(frames, &best, objective)?;
    let start_scores = score_frames(frames, base, objective)?;
    let mut header = vec![
        format!(
            "Tuned by `stereo-depth tune --auto` on {input_name} ({} frame(s)).",
            frames.len()
        ),
        format!(
            "Seeded coordinate descent (seed {}), {} parameter sets scored in {} round(s), {time_s:.0} s, {why}.",
            args.seed, result.evaluations, result.rounds
        ),
        format!(
            "Restarts: {} of --restarts {} run, changing {} dimension(s) each; the best set came from {}.",
            result.restarts,
            args.restarts,
            args.perturbed_dims,
            if result.best_descent == 0 {
                "the first descent".to_owned()
            } else {
                format!("restart {}", result.best_descent)
            }
        ),
        format!(
            "{metric}: {:.3} at the start, {:.3} tuned.",
            result.start_score, result.best_score
        ),
    ];
    if let (Objective::SelfSupervised(_), Some(a), Some(b)) =
        (objective, start_scores.gt_error_pct, final_scores.gt_error_pct)
    {
        let rule = frames[0].gt.as_ref().map_or(ErrorRule::BAD1, |(_, r)| *r);
        let line = format!(
            "Error against ground truth (reported, not used by the search): {} {a:.2} % -> {b:.2} %.",
            rule_name(rule)
        );
        stereo_cli::note!("tune: {line}");
        header.push(line);
    }
    best.description = format!(
        "Tuned automatically on {input_name}: {metric} {:.3} (start {:.3}). Started from: {}",
        result.best_score, result.start_score, base.description
    );
    write_tuned(out, &best, &header)?;
    stereo_cli::note!(
        "tune: {metric} {:.3} -> {:.3}; density {:.1} %; {:.1} ms per frame; wrote {}",
        result.start_score,
        result.best_score,
        final_scores.density_pct,
        final_scores.time_ms,
        out.display()
    );
    Ok(AutoOutcome {
        start_score: result.start_score,
        best_score: result.best_score,
        evaluations: result.evaluations,
        time_s,
        params_file: out.display().to_string(),
    })
}

fn mean_grey(m: &Mat) -> Result<f64> {
    let mean = opencv::core::mean_def(m)?;
    let c = m.channels().clamp(1, 3) as usize;
    Ok((0..c).map(|i| mean[i]).sum::<f64>() / c as f64)
}

fn run_segments(args: &TuneArgs, base: &DepthParams, input: &StereoInput) -> Result<()> {
    // Pass 1: brightness of every frame.
    let mut source = StereoSource::open(input, &source_options(args))?;
    let mut brightness = Vec::new();
    let mut index_of = Vec::new();
    while let Some(f) = source.next_frame()? {
        brightness.push(mean_grey(&f.left)?);
        index_of.push(f.index);
    }
    super::inputs::warn_source(&source);
    if brightness.is_empty() {
        bail!("{}: no frame could be read", describe_input(input));
    }
    let segs = segments::split(&brightness, args.segment_threshold, args.segment_min_frames);
    stereo_cli::note!(
        "tune: {} frames, {} lighting segment(s)",
        brightness.len(),
        segs.len()
    );
    let objective = objective(args)?;
    let stem = args
        .output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "tuned".into());
    let dir = args.output.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut report = Vec::new();
    for (k, s) in segs.iter().enumerate() {
        let keep: Vec<usize> = spread(s.end - s.start, args.frames)
            .into_iter()
            .map(|i| s.start + i)
            .collect();
        let frames = read_frames(args, input, Some(&keep))?;
        let out = dir.join(format!("{stem}-seg{:02}.toml", k + 1));
        let (first, last) = (index_of[s.start], index_of[s.end - 1]);
        stereo_cli::note!(
            "tune: segment {} (frames {first}..={last}, mean grey {:.1})",
            k + 1,
            s.mean_grey
        );
        let name = format!("{} frames {first}..={last}", frames.name);
        let outcome = run_auto(args, base, &frames.frames, objective, &out, &name)?;
        report.push(serde_json::json!({
            "segment": k + 1,
            "first_frame": first,
            "last_frame": last,
            "mean_grey": (s.mean_grey * 10.0).round() / 10.0,
            "scored_frames": frames.indices,
            "outcome": outcome,
        }));
    }
    let path = dir.join(format!("{stem}-segments.json"));
    stereo_cv::io::write_atomic(&path, serde_json::to_string_pretty(&report)?.as_bytes())?;
    stereo_cli::note!("tune: wrote {}", path.display());
    Ok(())
}

fn run_window(args: &TuneArgs, base: DepthParams, frames: Frames) -> Result<()> {
    let script = match &args.script {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("--script {}", p.display()))?;
            Some(Script::parse(&text, &p.display().to_string())?)
        }
        None => None,
    };
    let shown: Vec<WindowFrame> = frames
        .frames
        .into_iter()
        .zip(frames.names)
        .map(|(f, name)| WindowFrame {
            name,
            gt: f.gt.clone(),
            left: f.left,
            right: f.right,
        })
        .collect::<Vec<_>>();
    window::run(
        shown,
        WindowOptions {
            base,
            save_path: args.output.clone(),
            geometry: frames.geometry,
            script,
        },
    )?;
    Ok(())
}
