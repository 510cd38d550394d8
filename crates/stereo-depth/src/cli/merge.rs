//! `stereo-depth merge -o DIR`: join the `summary-K-of-N.json` / `.csv` files that the shards
//! of a batch (`--shard K/N`) wrote into `DIR` into the `summary.json` / `summary.csv` one
//! whole run would have written. Every shard 1..N must be there, all with the same N.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;

use crate::output::SUMMARY_SCHEMA;

#[derive(Args, Debug, Clone)]
pub struct MergeArgs {
    /// The output folder the shards wrote into (the same -o for every shard).
    #[arg(short = 'o', long)]
    pub output: PathBuf,
}

/// `summary-K-of-N.json` -> (K, N).
fn shard_of(name: &str) -> Option<(usize, usize)> {
    let rest = name.strip_prefix("summary-")?.strip_suffix(".json")?;
    let (k, n) = rest.split_once("-of-")?;
    Some((k.parse().ok()?, n.parse().ok()?))
}

fn read_json(path: &Path) -> Result<serde_json::Value> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text)
        .with_context(|| format!("{}: not a shard summary (invalid JSON)", path.display()))
}

pub fn run(args: &MergeArgs) -> Result<()> {
    let dir = &args.output;
    let entries = std::fs::read_dir(dir).with_context(|| format!("reading the folder {}", dir.display()))?;
    let mut shards: BTreeMap<usize, (usize, PathBuf)> = BTreeMap::new();
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if let Some((k, n)) = shard_of(&name) {
            shards.insert(k, (n, entry.path()));
        }
    }
    let Some(&(count, _)) = shards.values().next() else {
        bail!(
            "{}: no shard summaries (summary-K-of-N.json) to merge",
            dir.display()
        );
    };
    if let Some((k, (n, _))) = shards.iter().find(|(_, (n, _))| *n != count) {
        bail!(
            "{}: shard {k} is one of {n}, the others of {count}: runs with different N cannot be merged",
            dir.display()
        );
    }
    let missing: Vec<String> = (1..=count)
        .filter(|k| !shards.contains_key(k))
        .map(|k| k.to_string())
        .collect();
    if !missing.is_empty() {
        bail!(
            "{}: shard(s) {} of {count} missing (summary-K-of-{count}.json): run them, then merge",
            dir.display(),
            missing.join(", ")
        );
    }
    let mut rows = Vec::new();
    let mut failed = 0u64;
    let mut csv_rows = Vec::new();
    let mut header = None;
    for (k, (_, json_path)) in &shards {
        let j = read_json(json_path)?;
        let Some(r) = j["rows"].as_array() else {
            bail!("{}: no rows: not a shard summary", json_path.display());
        };
        rows.extend(r.iter().cloned());
        failed += j["failed"].as_u64().unwrap_or(0);
        let csv_path = json_path.with_extension("csv");
        let csv = std::fs::read_to_string(&csv_path)
            .with_context(|| format!("reading {} (shard {k})", csv_path.display()))?;
        let mut lines = csv.lines();
        let h = lines.next().unwrap_or_default().to_owned();
        match &header {
            None => header = Some(h),
            Some(first) if *first != h => bail!(
                "{}: its columns differ from the other shards'",
                csv_path.display()
            ),
            Some(_) => {}
        }
        csv_rows.extend(lines.map(str::to_owned));
    }
    let name_of = |r: &serde_json::Value| r["name"].as_str().unwrap_or_default().to_owned();
    rows.sort_by_key(name_of);
    csv_rows.sort();
    let mut densities: Vec<f64> = rows
        .iter()
        .filter_map(|r| r["summary"]["density_pct"].as_f64())
        .collect();
    densities.sort_by(f64::total_cmp);
    let density = densities.get(densities.len() / 2).copied();
    let depth = |key: &'static str| rows.iter().filter_map(move |r| r["summary"][key].as_f64());
    let json = serde_json::json!({
        "tool": "stereo-depth",
        "version": env!("CARGO_PKG_VERSION"),
        "schema": SUMMARY_SCHEMA,
        "pairs": rows.len(),
        "failed": failed,
        "merged_shards": count,
        "density_median_pct": density,
        "depth_min_mm": depth("depth_min_mm").reduce(f64::min),
        "depth_max_mm": depth("depth_max_mm").reduce(f64::max),
        "rows": rows,
    });
    let mut csv = header.unwrap_or_default();
    csv.push('\n');
    for r in &csv_rows {
        csv.push_str(r);
        csv.push('\n');
    }
    stereo_cv::io::write_atomic(&dir.join("summary.csv"), csv.as_bytes())?;
    let text = serde_json::to_string_pretty(&json)?;
    stereo_cv::io::write_atomic(&dir.join("summary.json"), format!("{text}\n").as_bytes())?;
    if !stereo_cli::quiet() {
        println!(
            "stereo-depth merge: {count} shards, {} pairs ({failed} failed) -> {} (summary.csv, summary.json)",
            json["pairs"],
            dir.display()
        );
    }
    Ok(())
}
