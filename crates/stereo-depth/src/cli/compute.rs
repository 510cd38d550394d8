//! `stereo-depth compute`: one pair, a batch (in parallel, with a progress bar) or the
//! frames of a side-by-side image or video; rectification, matching, outputs.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{anyhow, bail, Context, Result};
use camera_model::{Calibration, ImageSize, SbsLayout};
use indicatif::{ProgressBar, ProgressStyle};
use opencv::core::Mat;
use opencv::imgcodecs;
use rayon::prelude::*;
use stereo_cv::io::read_image;
use stereo_cv::mat::mat_size;
use stereo_cv::rectify::Rectifier;
use stereo_cv::source::{SourceOptions, StereoInput, StereoSource};
use stereo_cv::CvContext;

use super::inputs::{pairs_of, PairPaths};
use super::ComputeArgs;
use crate::geometry::DepthGeometry;
use crate::matcher::Matcher;
use crate::output::{self, Summary};
use crate::params::DepthParams;

/// What every pair of one run shares: parameters, rectification and depth geometry.
struct Setup {
    params: DepthParams,
    params_name: String,
    rectify: Option<Rectifier>,
    geometry: Option<DepthGeometry>,
    size: Option<ImageSize>,
    ply: bool,
    organised: bool,
    max_depth_mm: Option<f64>,
    rectified_out: bool,
}

/// What one pair writes into its folder.
const PAIR_OUTPUTS: [&str; 11] = [
    "disparity.pfm",
    "disparity.png",
    "disparity_color.png",
    "depth.pfm",
    "depth.png",
    "cloud.ply",
    "rectified_left.png",
    "rectified_right.png",
    "summary.json",
    "summary.csv",
    "params.toml",
];

/// What a video run may write in `-o`: one frame's outputs (a side-by-side image), or the
/// frame folders.
fn video_writes() -> Vec<String> {
    let mut writes: Vec<String> = PAIR_OUTPUTS.iter().map(|s| s.to_string()).collect();
    writes.push("frame_000000".into());
    writes
}

/// The toolkit's rule for outputs (`stereo_cv::outputs`), before any work: `-o` never
/// replaces an input, and is not the inputs' folder, a stereo-synth set or another tool's
/// output folder unless `--force`. `images` are the input images; `writes` what goes in `-o`.
fn check_output(args: &ComputeArgs, images: &[(&str, &Path)], writes: &[String]) -> Result<()> {
    use stereo_cv::outputs::{check_outputs, Input, Output, Tool};
    let mut inputs: Vec<Input> = images.iter().map(|(arg, p)| Input::new(*arg, p)).collect();
    inputs.extend(args.calib.iter().map(|p| Input::new("--calib", p)));
    inputs.extend(args.params.iter().map(|p| Input::new("--params", p)));
    inputs.extend(args.layout.iter().map(|p| Input::new("--layout", p)));
    let out = Output::folder("-o", &args.output, writes.iter().map(PathBuf::from));
    Ok(check_outputs(Tool::StereoDepth, &inputs, &[out], args.force)?)
}

pub fn run(args: &ComputeArgs) -> Result<()> {
    let (params, params_name) = load_params(args)?;
    if let Some(n) = args.threads {
        if n == 0 {
            bail!("--threads must be at least 1");
        }
    }
    if args.shard.is_some() && (args.sbs.is_some() || args.bag.is_some() || args.max_frames.is_some()) {
        bail!("--shard splits a batch of image pairs; a video is one input (split it by frames first)");
    }
    if let Some(sbs) = &args.sbs {
        let layout_path = args
            .layout
            .as_ref()
            .ok_or_else(|| anyhow!("--sbs needs --layout"))?;
        let layout = SbsLayout::load(layout_path)?;
        check_output(args, &[("--sbs", sbs.as_path())], &video_writes())?;
        return run_sbs(args, params, params_name, sbs, &layout);
    }
    if let Some(bag) = &args.bag {
        let input = super::inputs::bag_input(bag, &args.left_topic, &args.right_topic)?;
        check_output(args, &[("--bag", bag.as_path())], &video_writes())?;
        let options = SourceOptions {
            allow_unpaired: true,
            ..frame_options(args)
        };
        let mut source = StereoSource::open(&input, &options)?;
        super::inputs::warn_unpaired(source.unpaired());
        return run_frames(args, params, params_name, &mut source, &bag.display().to_string());
    }
    let (Some(l), Some(r)) = (&args.left, &args.right) else {
        bail!("give --left and --right, --sbs with --layout, or --bag with --left-topic and --right-topic");
    };
    // A left and a right video, read in step.
    if let StereoInput::Videos { left, right } = StereoInput::pair(l, r) {
        check_output(
            args,
            &[("--left", left.as_path()), ("--right", right.as_path())],
            &video_writes(),
        )?;
        let name = left.display().to_string();
        let mut source = StereoSource::open(&StereoInput::Videos { left, right }, &frame_options(args))?;
        return run_frames(args, params, params_name, &mut source, &name);
    }
    let (mut pairs, unmatched) = pairs_of(l, r)?;
    if let Some(shard) = args.shard {
        pairs.sort_by(|a, b| a.name.cmp(&b.name));
        let range = shard.range(pairs.len());
        pairs = pairs[range].to_vec();
        if pairs.is_empty() {
            // More shards than pairs: this one has nothing to do, which is not an error;
            // its empty summary lets `merge` see that it ran.
            check_output(
                args,
                &[],
                &[
                    format!("{}.json", shard.summary_stem()),
                    format!("{}.csv", shard.summary_stem()),
                ],
            )?;
            std::fs::create_dir_all(&args.output)
                .with_context(|| format!("creating {}", args.output.display()))?;
            if !stereo_cli::quiet() {
                println!(
                    "stereo-depth: shard {}/{}: no pairs (the batch has fewer pairs than shards)",
                    shard.index, shard.count
                );
            }
            return finish_run(args, &[], 0, true, &[]);
        }
    }
    let images: Vec<(&str, &Path)> = pairs
        .iter()
        .flat_map(|p| [("--left", p.left.as_path()), ("--right", p.right.as_path())])
        .collect();
    let writes: Vec<String> = if pairs.len() > 1 || args.shard.is_some() {
        let mut w: Vec<String> = pairs.iter().map(|p| p.name.clone()).collect();
        let stem = summary_stem(args);
        w.extend([
            "params.toml".into(),
            format!("{stem}.json"),
            format!("{stem}.csv"),
        ]);
        w
    } else {
        PAIR_OUTPUTS.iter().map(|s| s.to_string()).collect()
    };
    check_output(args, &images, &writes)?;
    for p in &unmatched {
        eprintln!("stereo-depth: warning: {} has no partner, skipped", p.display());
    }
    let first = read_image(&pairs[0].left, imgcodecs::IMREAD_COLOR)?;
    // The range and block against the image once, before a batch starts.
    let size = mat_size(&first);
    params.check_image(size.width as i32, size.height as i32)?;
    let setup = make_setup(args, params, params_name, mat_size(&first))?;
    run_batch(args, &setup, &pairs)
}

fn load_params(args: &ComputeArgs) -> Result<(DepthParams, String)> {
    let mut overrides = Vec::new();
    if let Some(n) = args.num_disparities {
        overrides.push(format!("matcher.num_disparities={n}"));
    }
    if let Some(n) = args.min_disparity {
        overrides.push(format!("matcher.min_disparity={n}"));
    }
    if let Some(n) = args.block_size {
        overrides.push(format!("matcher.block_size={n}"));
    }
    overrides.extend(args.set.iter().cloned());
    Ok(match (&args.params, &args.preset) {
        (Some(path), _) => (
            DepthParams::load_with_overrides(path, &overrides)?,
            path.display().to_string(),
        ),
        (None, name) => {
            let name = name.as_deref().unwrap_or("default");
            (
                DepthParams::preset_with_overrides(name, &overrides)?,
                format!("preset {name}"),
            )
        }
    })
}

fn load_calib(args: &ComputeArgs, size: ImageSize) -> Result<Calibration> {
    load_calibration(&args.calib, args.calib_format.as_deref(), &args.kitti_pair, size)
}

/// `--calib` files (with `--calib-format` and `--kitti-pair`) for images of `size`.
pub(super) fn load_calibration(
    calib: &[PathBuf],
    calib_format: Option<&str>,
    kitti_pair: &str,
    size: ImageSize,
) -> Result<Calibration> {
    use calib_io::{load_calibration_with, Format, LoadOptions};
    let format = calib_format.map(str::parse::<Format>).transpose()?;
    let options = LoadOptions {
        image_size: Some(size),
        kitti_pair: kitti_pair
            .parse()
            .map_err(|e: String| anyhow!("--kitti-pair: {e}"))?,
    };
    Ok(load_calibration_with(calib, format, &options)?)
}

fn make_setup(
    args: &ComputeArgs,
    params: DepthParams,
    params_name: String,
    size: ImageSize,
) -> Result<Setup> {
    let mut setup = Setup {
        params,
        params_name,
        rectify: None,
        geometry: None,
        size: None,
        ply: args.ply || args.organised,
        organised: args.organised,
        max_depth_mm: args.max_depth_mm,
        rectified_out: args.rectified_out,
    };
    let calib = if args.calib.is_empty() {
        None
    } else {
        Some(load_calib(args, size)?)
    };
    match (calib, args.rectified) {
        (Some(calib), false) => {
            let rectifier = Rectifier::with_alpha(&calib, size, args.alpha)
                .with_context(|| {
                    let files: Vec<String> = args.calib.iter().map(|p| p.display().to_string()).collect();
                    format!("--calib {}", files.join(" "))
                })?;
            setup.geometry = Some(DepthGeometry::from_rectification(rectifier.rectification()));
            setup.rectify = Some(rectifier);
            setup.size = Some(size);
        }
        (Some(calib), true) => {
            setup.geometry = Some(DepthGeometry::from_rectified_calibration(&calib));
        }
        (None, true) => {
            if let (Some(f), Some(b)) = (args.focal_px, args.baseline_mm) {
                if !(f > 0.0 && b > 0.0) {
                    bail!("--focal-px {f} and --baseline-mm {b} must both be > 0");
                }
                let (cx, cy) = (
                    (f64::from(size.width) - 1.0) / 2.0,
                    (f64::from(size.height) - 1.0) / 2.0,
                );
                setup.geometry = Some(DepthGeometry::from_pinhole(f, b, cx, cy, 0.0));
            }
        }
        (None, false) => bail!(
            "say how the pair relates: --calib FILE (it is rectified first) or --rectified (already rectified; add --focal-px and --baseline-mm for depth)"
        ),
    }
    if setup.ply && setup.geometry.is_none() {
        bail!("--ply needs depth: give --calib, or --focal-px and --baseline-mm");
    }
    if let Some(z) = setup.max_depth_mm {
        if !(z.is_finite() && z > 0.0) {
            bail!("invalid --max-depth-mm {z}: must be a depth in mm above 0");
        }
        if setup.geometry.is_none() {
            bail!("--max-depth-mm needs depth: give --calib, or --focal-px and --baseline-mm");
        }
    }
    if setup.rectified_out && setup.rectify.is_none() {
        bail!("--rectified-out writes the views this run rectifies: it needs --calib without --rectified");
    }
    stereo_cli::verbose!(
        "stereo-depth: parameters ({}):\n{}",
        setup.params_name,
        indent(&setup.params.to_toml_string())
    );
    // The exact parameter set used, next to the outputs.
    stereo_cv::io::write_atomic(
        &args.output.join("params.toml"),
        setup.params.to_toml_string().as_bytes(),
    )?;
    Ok(setup)
}

fn progress(n: u64) -> ProgressBar {
    let pb = ProgressBar::new(n);
    if let Ok(style) = ProgressStyle::with_template("{bar:40} {pos}/{len} pairs {elapsed_precise} eta {eta}")
    {
        pb.set_style(style);
    }
    stereo_cli::progress(pb)
}

/// `summary`, or `summary-K-of-N` for a shard.
fn summary_stem(args: &ComputeArgs) -> String {
    args.shard
        .map_or_else(|| "summary".to_owned(), |s| s.summary_stem())
}

fn run_batch(args: &ComputeArgs, setup: &Setup, pairs: &[PairPaths]) -> Result<()> {
    // A shard is always a batch: its pairs go in sub-folders, as in the whole run.
    let batch = pairs.len() > 1 || args.shard.is_some();
    let out_dir = |p: &PairPaths| -> PathBuf {
        if batch {
            args.output.join(&p.name)
        } else {
            args.output.clone()
        }
    };
    let pb = progress(pairs.len() as u64);
    let failures = Mutex::new(Vec::<String>::new());
    let done = Mutex::new(Vec::<(String, Summary)>::new());
    let work = |matcher: &mut Matcher, p: &PairPaths| {
        let r = (|| -> Result<Summary> {
            let l = read_image(&p.left, imgcodecs::IMREAD_COLOR)?;
            let r = read_image(&p.right, imgcodecs::IMREAD_COLOR)?;
            process(
                matcher,
                setup,
                &l,
                &r,
                &p.left.display().to_string(),
                &p.right.display().to_string(),
                &out_dir(p),
                stereo_cv::files::timestamp_ns_in_name(&p.left),
            )
        })();
        match r {
            Ok(summary) => {
                verbose_pair(&p.name, &summary);
                if let Ok(mut d) = done.lock() {
                    d.push((p.name.clone(), summary));
                }
            }
            Err(e) => {
                if let Ok(mut f) = failures.lock() {
                    f.push(format!("{}: {e:#}", p.left.display()));
                }
            }
        }
        pb.inc(1);
    };
    if !batch || args.sequential {
        let mut m = Matcher::new(&setup.params)?;
        for p in pairs {
            work(&mut m, p);
        }
    } else {
        let threads = args
            .threads
            .unwrap_or_else(|| rayon::current_num_threads().max(1));
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
        // One OpenCV thread per worker: the parallelism is across pairs.
        let cv_threads = opencv::core::get_num_threads().unwrap_or(1);
        opencv::core::set_num_threads(1).cv_context(|| "setNumThreads".into())?;
        let params = &setup.params;
        pool.install(|| {
            pairs.par_iter().for_each_init(
                || Matcher::new(params),
                |m, p| match m {
                    Ok(m) => work(m, p),
                    Err(e) => {
                        if let Ok(mut f) = failures.lock() {
                            f.push(format!("{}: {e:#}", p.left.display()));
                        }
                        pb.inc(1);
                    }
                },
            );
        });
        opencv::core::set_num_threads(cv_threads).cv_context(|| "setNumThreads".into())?;
    }
    pb.finish_and_clear();
    let failures = failures.into_inner().unwrap_or_default();
    let mut done = done.into_inner().unwrap_or_default();
    done.sort_by(|a, b| a.0.cmp(&b.0));
    finish_run(args, &done, failures.len(), batch, &[])?;
    if !failures.is_empty() {
        for f in &failures {
            eprintln!("stereo-depth: error: {f}");
        }
        bail!("{} of {} pairs failed", failures.len(), pairs.len());
    }
    Ok(())
}

fn run_sbs(
    args: &ComputeArgs,
    params: DepthParams,
    params_name: String,
    sbs: &Path,
    layout: &SbsLayout,
) -> Result<()> {
    let name = sbs.display().to_string();
    let input = StereoInput::SideBySide {
        input: name.clone(),
        layout: *layout,
    };
    let mut source = StereoSource::open(&input, &frame_options(args))?;
    if stereo_cv::files::is_image_file(sbs) {
        let frame = source
            .next_frame()?
            .ok_or_else(|| anyhow!("{name}: no frame could be read"))?;
        let setup = make_setup(args, params, params_name, mat_size(&frame.left))?;
        let mut m = Matcher::new(&setup.params)?;
        let summary = process(
            &mut m,
            &setup,
            &frame.left,
            &frame.right,
            &format!("{name} [left]"),
            &format!("{name} [right]"),
            &args.output,
            None,
        )?;
        return finish_run(args, &[(name, summary)], 0, false, &[]);
    }
    run_frames(args, params, params_name, &mut source, &name)
}

fn frame_options(args: &ComputeArgs) -> SourceOptions {
    SourceOptions {
        max_frames: args.max_frames,
        ..SourceOptions::default()
    }
}

/// Every frame of a video source (side by side, or two videos) into `-o/frame_NNNNNN/`.
fn run_frames(
    args: &ComputeArgs,
    params: DepthParams,
    params_name: String,
    source: &mut StereoSource,
    name: &str,
) -> Result<()> {
    let total = source.announced_len().unwrap_or(0) as u64;
    let limit = args.max_frames.map(|n| n as u64).unwrap_or(u64::MAX);
    let pb = progress(total.min(limit));
    let mut setup: Option<Setup> = None;
    let mut matcher: Option<Matcher> = None;
    let mut frames = 0u64;
    let mut done = Vec::new();
    while let Some(frame) = source.next_frame()? {
        let index = frame.index;
        if setup.is_none() {
            let s = make_setup(args, params.clone(), params_name.clone(), mat_size(&frame.left))?;
            matcher = Some(Matcher::new(&s.params)?);
            setup = Some(s);
        }
        if let (Some(s), Some(m)) = (setup.as_ref(), matcher.as_mut()) {
            let frame_name = format!("frame_{index:06}");
            let dir = args.output.join(&frame_name);
            let summary = process(
                m,
                s,
                &frame.left,
                &frame.right,
                &format!("{name} frame {index} [left]"),
                &format!("{name} frame {index} [right]"),
                &dir,
                frame.timestamp_ns,
            )
            .with_context(|| format!("{name}: frame {index}"))?;
            verbose_pair(&frame_name, &summary);
            done.push((frame_name, summary));
        }
        frames += 1;
        pb.inc(1);
    }
    pb.finish_and_clear();
    if frames == 0 {
        bail!("{name}: no frame could be read");
    }
    let warnings = super::inputs::warn_source(source);
    finish_run(args, &done, 0, true, &warnings)
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied()
}

/// The end of a run: for a batch or a video, `summary.json` and `summary.csv` in `-o` with
/// one row per pair (and the input's `warnings`); and, unless `--quiet`, one line saying
/// what was done and where.
fn finish_run(
    args: &ComputeArgs,
    done: &[(String, Summary)],
    failed: usize,
    many: bool,
    warnings: &[String],
) -> Result<()> {
    let density = median(done.iter().map(|(_, s)| s.density_pct).collect());
    let depth_min = done.iter().filter_map(|(_, s)| s.depth_min_mm).reduce(f64::min);
    let depth_max = done.iter().filter_map(|(_, s)| s.depth_max_mm).reduce(f64::max);
    if many {
        let opt = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:.3}"));
        let mut csv = String::from(
            "name,left,right,density_pct,disparity_min_px,disparity_max_px,depth_min_mm,depth_max_mm,timestamp_ns,total_ms\n",
        );
        for (name, s) in done {
            let total = s.times_ms.get("total").and_then(|v| v.as_f64());
            csv.push_str(&format!(
                "{},{},{},{:.3},{},{},{},{},{},{}\n",
                csv_field(name),
                csv_field(&s.left),
                csv_field(&s.right),
                s.density_pct,
                opt(s.disparity_min_px.map(f64::from)),
                opt(s.disparity_max_px.map(f64::from)),
                opt(s.depth_min_mm),
                opt(s.depth_max_mm),
                s.timestamp_ns.map_or(String::new(), |t| t.to_string()),
                opt(total)
            ));
        }
        let stem = summary_stem(args);
        stereo_cv::io::write_atomic(&args.output.join(format!("{stem}.csv")), csv.as_bytes())?;
        let json = serde_json::json!({
            "tool": "stereo-depth",
            "version": env!("CARGO_PKG_VERSION"),
            "schema": output::SUMMARY_SCHEMA,
            "pairs": done.len(),
            "failed": failed,
            "shard": args.shard.map(|s| serde_json::json!({"index": s.index, "count": s.count})),
            "density_median_pct": density,
            "depth_min_mm": depth_min,
            "depth_max_mm": depth_max,
            "warnings": warnings,
            "rows": done.iter().map(|(name, s)| serde_json::json!({"name": name, "summary": s})).collect::<Vec<_>>(),
        });
        let text = serde_json::to_string_pretty(&json)?;
        stereo_cv::io::write_atomic(
            &args.output.join(format!("{stem}.json")),
            format!("{text}\n").as_bytes(),
        )?;
    }
    verbose_times(done);
    if !stereo_cli::quiet() && !done.is_empty() {
        let depth = match (depth_min, depth_max) {
            (Some(a), Some(b)) => format!(", depth {a:.0}-{b:.0} mm"),
            _ => String::new(),
        };
        let stem = summary_stem(args);
        let what = if many {
            format!(" ({stem}.csv, {stem}.json)")
        } else {
            String::new()
        };
        println!(
            "stereo-depth: {} pair(s), density {:.1} %{}{depth} -> {}{what}",
            done.len(),
            density.unwrap_or(0.0),
            if many { " (median)" } else { "" },
            args.output.display()
        );
    }
    Ok(())
}

/// `-v`: one line per pair or frame as it is done (density, ranges, the time of each stage).
fn verbose_pair(name: &str, s: &Summary) {
    if !stereo_cli::verbose() {
        return;
    }
    let range = |lo: Option<f64>, hi: Option<f64>, unit: &str| match (lo, hi) {
        (Some(a), Some(b)) => format!(", {a:.1}..{b:.1} {unit}"),
        _ => String::new(),
    };
    let times: Vec<String> = stages_ms(s)
        .into_iter()
        .map(|(k, ms)| format!("{k} {ms:.1}"))
        .collect();
    eprintln!(
        "{name}: {:.1} % dense{}{}; ms: {}",
        s.density_pct,
        range(
            s.disparity_min_px.map(f64::from),
            s.disparity_max_px.map(f64::from),
            "px"
        ),
        range(s.depth_min_mm, s.depth_max_mm, "mm"),
        times.join(", ")
    );
}

/// The stages of `times_ms` in the order they run, ms (a nested stage by its `total`).
fn stages_ms(s: &Summary) -> Vec<(&str, f64)> {
    let mut keys: Vec<&str> = ["rectify", "match", "write", "total"]
        .into_iter()
        .filter(|k| s.times_ms.contains_key(*k))
        .collect();
    let rest: Vec<&str> = s
        .times_ms
        .keys()
        .map(String::as_str)
        .filter(|k| !keys.contains(k))
        .collect();
    keys.extend(rest);
    keys.into_iter()
        .filter_map(|k| {
            let v = &s.times_ms[k];
            v.as_f64()
                .or_else(|| v.get("total").and_then(serde_json::Value::as_f64))
                .map(|ms| (k, ms))
        })
        .collect()
}

/// `-v`: the time of each stage, summed over the pairs of the run.
fn verbose_times(done: &[(String, Summary)]) {
    if !stereo_cli::verbose() || done.is_empty() {
        return;
    }
    let mut stages: Vec<(String, f64)> = Vec::new();
    for (_, s) in done {
        for (k, ms) in stages_ms(s) {
            match stages.iter_mut().find(|(n, _)| n == k) {
                Some(st) => st.1 += ms / 1000.0,
                None => stages.push((k.to_owned(), ms / 1000.0)),
            }
        }
    }
    let named: Vec<(&str, f64)> = stages.iter().map(|(n, s)| (n.as_str(), *s)).collect();
    eprintln!(
        "stereo-depth: {} over {} pair(s)",
        stereo_cli::stage_times(&named),
        done.len()
    );
}

/// `text` with every line indented by two spaces.
fn indent(text: &str) -> String {
    text.lines()
        .map(|l| format!("  {l}"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// A CSV field, quoted when it holds a comma, a quote or a line break (RFC 4180).
fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_owned()
    }
}

/// Rectify (when configured), match, and write every output of one pair into `dir`
/// (`timestamp_ns`: when the pair was taken, for its summary).
// The views, their names for messages, where and when: one call site per input kind.
#[allow(clippy::too_many_arguments)]
fn process(
    matcher: &mut Matcher,
    setup: &Setup,
    left: &Mat,
    right: &Mat,
    left_name: &str,
    right_name: &str,
    dir: &Path,
    timestamp_ns: Option<u64>,
) -> Result<Summary> {
    let t0 = Instant::now();
    if let Some(size) = setup.size {
        let got = mat_size(left);
        if got != size {
            bail!(
                "{left_name} is {}x{} but the calibration is for {}x{}",
                got.width,
                got.height,
                size.width,
                size.height
            );
        }
    }
    let (l, r) = match &setup.rectify {
        Some(rectifier) => (
            rectifier.left(left)?.into_owned(),
            rectifier.right(right)?.into_owned(),
        ),
        None => (left.clone(), right.clone()),
    };
    let t1 = Instant::now();
    let (mut disp, times) = matcher
        .compute_timed(&l, &r)
        .with_context(|| format!("matching {left_name} with {right_name}"))?;
    let t2 = Instant::now();
    // --max-depth-mm: pixels beyond it are invalid in every output. Z = f B / (d + doffs)
    // is at most `max` exactly where d >= f B / max - doffs.
    let mut beyond = None;
    if let (Some(max), Some(g)) = (setup.max_depth_mm, &setup.geometry) {
        let min_d = g.focal_px * g.baseline_mm / max - g.doffs_px;
        let mut n = 0;
        for d in &mut disp.data {
            if d.is_finite() && f64::from(*d) < min_d {
                *d = f32::NAN;
                n += 1;
            }
        }
        beyond = Some(n);
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    if setup.rectified_out {
        stereo_cv::io::write_image(&dir.join("rectified_left.png"), &l)?;
        stereo_cv::io::write_image(&dir.join("rectified_right.png"), &r)?;
    }
    output::write_disparity_pfm(&dir.join("disparity.pfm"), &disp)?;
    output::write_disparity_png(&dir.join("disparity.png"), &disp)?;
    let m = &setup.params.matcher;
    let lo = m.min_disparity as f32;
    output::write_disparity_color(
        &dir.join("disparity_color.png"),
        &disp,
        lo,
        lo + m.num_disparities as f32,
    )?;
    let mut ply_points = None;
    let mut depth_range = None;
    if let Some(g) = &setup.geometry {
        let depth = g.depth_map(&disp);
        output::write_depth_pfm(&dir.join("depth.pfm"), &depth)?;
        output::write_depth_png(&dir.join("depth.png"), &depth)?;
        depth_range = output::finite_range(&depth);
        if setup.ply {
            ply_points = Some(output::write_ply(
                &dir.join("cloud.ply"),
                &disp,
                g,
                &l,
                setup.organised,
            )?);
        }
    }
    let t3 = Instant::now();
    let range = output::finite_range(&disp);
    let mut times_ms = serde_json::Map::new();
    let ms = |d: std::time::Duration| serde_json::json!((d.as_secs_f64() * 1e4).round() / 10.0);
    times_ms.insert("rectify".into(), ms(t1 - t0));
    // The matcher's stages nested, so that `jq .times_ms.match.total` reads them.
    let mut stages_ms = serde_json::Map::new();
    if let serde_json::Value::Object(stages) = serde_json::to_value(&times)? {
        for (k, v) in stages {
            let v = v
                .as_f64()
                .map_or(v, |x| serde_json::json!((x * 10.0).round() / 10.0));
            stages_ms.insert(k.trim_end_matches("_ms").to_owned(), v);
        }
    }
    times_ms.insert("match".into(), serde_json::Value::Object(stages_ms));
    times_ms.insert("write".into(), ms(t3 - t2));
    times_ms.insert("total".into(), ms(t3 - t0));
    let summary = Summary {
        tool: "stereo-depth",
        version: env!("CARGO_PKG_VERSION"),
        schema: output::SUMMARY_SCHEMA,
        left: left_name.to_owned(),
        right: right_name.to_owned(),
        width: disp.width,
        height: disp.height,
        params: setup.params_name.clone(),
        density_pct: 100.0 * crate::post::density(&disp),
        disparity_min_px: range.map(|r| r.0),
        disparity_max_px: range.map(|r| r.1),
        depth_min_mm: depth_range.map(|r| f64::from(r.0)),
        depth_max_mm: depth_range.map(|r| f64::from(r.1)),
        focal_px: setup.geometry.as_ref().map(|g| g.focal_px),
        baseline_mm: setup.geometry.as_ref().map(|g| g.baseline_mm),
        ply_points,
        beyond_max_depth_px: beyond,
        timestamp_ns,
        times_ms,
    };
    output::write_summary(&dir.join("summary.json"), &summary)?;
    Ok(summary)
}
