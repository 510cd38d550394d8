//! Render-speed benchmark: prints a table of wall-clock times per kind (best of 3), or with
//! `--json` one JSON object (threads and a row per scene) for
//! `crates/stereo-synth/bench/render_bench.sh`.
//!
//! `cargo run --release -p stereo-synth --example bench_render [-- --json]` (all cores), or
//! under `taskset -c 0` / `RAYON_NUM_THREADS=1` for the one-core figure.

use std::time::Instant;

use stereo_synth::pair::{render_pair, PairScene};

fn time<T>(runs: usize, mut f: impl FnMut() -> T) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..runs {
        let t = Instant::now();
        std::hint::black_box(f());
        best = best.min(t.elapsed().as_secs_f64());
    }
    best
}

fn main() -> Result<(), stereo_synth::SynthError> {
    let json = std::env::args().any(|a| a == "--json");
    let threads = rayon::current_num_threads();
    let mut rows: Vec<(&str, f64)> = Vec::new();
    let s = PairScene::default();
    render_pair(&s, 1)?;
    rows.push((
        "pair 640x480, 2x2 samples (default)",
        time(3, || render_pair(&s, 1)),
    ));
    let s3 = PairScene {
        supersample: 3,
        ..PairScene::default()
    };
    rows.push(("pair 640x480, 3x3 samples", time(3, || render_pair(&s3, 1))));
    let s = PairScene {
        unrectified: true,
        ..PairScene::default()
    };
    rows.push((
        "pair --unrectified 640x480, 2x2 (ray cache built each time)",
        time(3, || render_pair(&s, 1)),
    ));
    let v = stereo_synth::video::VideoScene::default();
    let t0 = Instant::now();
    let r = stereo_synth::video::VideoRenderer::new(&v, 1)?;
    rows.push((
        "video setup (tissue, 2 views 1200x750, 2x2; once)",
        t0.elapsed().as_secs_f64(),
    ));
    rows.push((
        "video frame 2600x1000 (2 views 1200x750, 2x2)",
        time(3, || r.render_frame(5)),
    ));
    if json {
        // By hand: the scene names hold no character JSON would escape.
        let rows: Vec<String> = rows
            .iter()
            .map(|(scene, s)| format!("{{\"scene\": \"{scene}\", \"seconds\": {s}}}"))
            .collect();
        println!(
            "{{\"threads\": {threads}, \"runs\": 3, \"rows\": [{}]}}",
            rows.join(", ")
        );
        return Ok(());
    }
    println!("| scene | threads | best of 3, s |");
    println!("|---|---|---|");
    for (scene, t) in rows {
        println!("| {scene} | {threads} | {t:.3} |");
    }
    Ok(())
}
