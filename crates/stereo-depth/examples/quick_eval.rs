//! Run presets on the shared cones and KITTI pairs and print the errors (development aid;
//! the benchmark script is `bench/depth_bench.sh`).
//! `cargo run --release -p stereo-depth --example quick_eval -- [preset] [key=value ...]`

use opencv::imgcodecs;
use stereo_cv::io::read_image;
use stereo_depth::eval::{evaluate, read_disparity, ErrorRule};
use stereo_depth::{DepthParams, Matcher};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let preset = args.first().cloned().unwrap_or_else(|| "default".into());
    let overrides: Vec<String> = args.iter().skip(1).cloned().collect();
    let data = stereo_cv::testdata::shared_data_dir().join("stereo");
    let pairs = [
        (
            "cones",
            "middlebury2003-cones/im2.png",
            "middlebury2003-cones/im6.png",
            "middlebury2003-cones/disp2.png",
            64,
            ErrorRule::BAD1,
        ),
        (
            "kitti",
            "kitti2012-000070/colored_0/000070_10.png",
            "kitti2012-000070/colored_1/000070_10.png",
            "kitti2012-000070/disp_occ/000070_10.png",
            128,
            ErrorRule::KITTI_D1,
        ),
    ];
    for (name, l, r, gt, nd, rule) in pairs {
        let mut ov = vec![format!("matcher.num_disparities={nd}")];
        ov.extend(overrides.iter().cloned());
        let p = DepthParams::preset_with_overrides(&preset, &ov)?;
        let mut m = Matcher::new(&p)?;
        let left = read_image(&data.join(l), imgcodecs::IMREAD_COLOR)?;
        let right = read_image(&data.join(r), imgcodecs::IMREAD_COLOR)?;
        let gt = read_disparity(&data.join(gt), None)?;
        let mut best = f64::INFINITY;
        let mut rep = None;
        for _ in 0..3 {
            let (d, t) = m.compute_timed(&left, &right)?;
            best = best.min(t.total_ms);
            rep = Some(evaluate(&d, &gt, rule)?);
        }
        if let Some(rep) = rep {
            println!(
                "{preset:12} {name:6} err {:6.2}%  density {:6.2}%  {best:7.1} ms",
                rep.error_all_pct, rep.density_pct
            );
        }
    }
    Ok(())
}
