//! Test helpers: the drawn side-by-side video ([`draw`]), running the binary, reading the CSV.
#![allow(dead_code, unused_imports, clippy::unwrap_used)]

pub mod draw;

use std::path::Path;
use std::process::Command;

pub use draw::*;

/// Run the binary; (exit success, stderr).
pub fn run_tool(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_forceps-track"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// One CSV row as a map column -> value (empty = None).
#[derive(Debug, Clone)]
pub struct CsvRow(pub Vec<(String, Option<String>)>);

impl CsvRow {
    pub fn f(&self, key: &str) -> Option<f64> {
        self.0
            .iter()
            .find(|(k, _)| k == key)
            .and_then(|(_, v)| v.as_ref())
            .and_then(|v| v.parse().ok())
    }
    pub fn s(&self, key: &str) -> String {
        self.0
            .iter()
            .find(|(k, _)| k == key)
            .and_then(|(_, v)| v.clone())
            .unwrap_or_default()
    }
}

/// Read the track CSV (skipping `#` comment lines).
pub fn read_csv(path: &Path) -> (Vec<String>, Vec<CsvRow>) {
    let text = std::fs::read_to_string(path).unwrap();
    let comments: Vec<String> = text
        .lines()
        .filter(|l| l.starts_with('#'))
        .map(str::to_owned)
        .collect();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<String> = lines.next().unwrap().split(',').map(str::to_owned).collect();
    let rows = lines
        .map(|l| {
            CsvRow(
                header
                    .iter()
                    .cloned()
                    .zip(l.split(',').map(|v| (!v.is_empty()).then(|| v.to_owned())))
                    .collect(),
            )
        })
        .collect();
    (comments, rows)
}

/// Median of a non-empty list.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}
