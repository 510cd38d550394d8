//! Render-speed benchmark: prints a table of wall-clock times per kind.
//!
//! `cargo run --release -p stereo-synth --example bench_render` (all cores), or under
//! `taskset -c 0` / `RAYON_NUM_THREADS=1` for the one-core figure.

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
    let threads = rayon::current_num_threads();
    println!("| scene | threads | best of 3, s |");
    println!("|---|---|---|");
    let s = PairScene::default();
    render_pair(&s, 1)?;
    let t = time(3, || render_pair(&s, 1));
    println!("| pair 640x480, 2x2 samples (default) | {threads} | {t:.3} |");
    let s3 = PairScene {
        supersample: 3,
        ..PairScene::default()
    };
    let t = time(3, || render_pair(&s3, 1));
    println!("| pair 640x480, 3x3 samples | {threads} | {t:.3} |");
    let s = PairScene {
        unrectified: true,
        ..PairScene::default()
    };
    let t = time(3, || render_pair(&s, 1));
    println!("| pair --unrectified 640x480, 2x2 (ray cache built each time) | {threads} | {t:.3} |");
    let v = stereo_synth::video::VideoScene::default();
    let t0 = Instant::now();
    let r = stereo_synth::video::VideoRenderer::new(&v, 1)?;
    let setup = t0.elapsed().as_secs_f64();
    println!("| video setup (tissue, 2 views 1200x750, 2x2) | {threads} | {setup:.3} |");
    let t = time(3, || r.render_frame(5));
    println!("| video frame 2600x1000 (2 views 1200x750, 2x2) | {threads} | {t:.3} |");
    Ok(())
}
