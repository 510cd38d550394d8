//! Draw the test video of `tests/common` at any scale (for trying the tool and the bench
//! when no rendered video is at hand): `cargo run -p forceps-track --example draw_sbs -- DIR FRAMES SCALE`.
//! Writes DIR/sbs.mp4, DIR/layout.toml, DIR/init_bbox.txt and DIR/truth.csv
//! (frame,tip_u,tip_v,disparity_px,depth_mm; focal 1000 px * scale, baseline 5 mm).
#![allow(clippy::unwrap_used)]

#[path = "../tests/common/draw.rs"]
mod draw;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 4 {
        eprintln!("usage: draw_sbs DIR FRAMES SCALE");
        std::process::exit(2);
    }
    let dir = std::path::PathBuf::from(&args[1]);
    std::fs::create_dir_all(&dir).unwrap();
    let v = draw::draw_video(&dir, args[2].parse().unwrap(), args[3].parse().unwrap());
    std::fs::write(dir.join("init_bbox.txt"), format!("{}\n", v.bbox)).unwrap();
    let mut t = String::from("frame,tip_u,tip_v,disparity_px,depth_mm\n");
    for (i, x) in v.truth.iter().enumerate() {
        t += &format!("{i},{},{},{},{}\n", x.tip_u, x.tip_v, x.disparity_px, x.depth_mm);
    }
    std::fs::write(dir.join("truth.csv"), t).unwrap();
    println!(
        "focal_px {} baseline_mm {} bbox {}",
        v.focal_px,
        draw::BASELINE_MM,
        v.bbox
    );
}
