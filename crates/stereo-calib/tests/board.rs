//! `stereo-calib board`: the SVG is at true scale, and OpenCV's own detector finds the
//! stated pattern, with the stated spacing, in a rasterised copy of it.

#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::process::Command;

use opencv::calib3d;
use opencv::core::{Mat, Point, Point2f, Scalar, Size, Vector, CV_8UC1};
use opencv::imgproc;

/// Pixels per millimetre of the rasterised sheet.
const PX_PER_MM: f64 = 4.0;

fn board(dir: &Path, args: &[&str]) -> (String, std::process::Output) {
    let out = dir.join("board.svg");
    let o = Command::new(env!("CARGO_BIN_EXE_stereo-calib"))
        .arg("board")
        .args(args)
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    (std::fs::read_to_string(&out).unwrap_or_default(), o)
}

fn mm(attr: &str) -> f64 {
    attr.trim_end_matches("mm").parse().unwrap()
}

/// Draw the SVG's rectangles and circles (the only shapes it uses) in black on white.
fn rasterise(svg: &str) -> Mat {
    let doc = roxmltree::Document::parse(svg).unwrap();
    let root = doc.root_element();
    let (w, h) = (
        mm(root.attribute("width").unwrap()),
        mm(root.attribute("height").unwrap()),
    );
    assert_eq!(
        root.attribute("viewBox").unwrap(),
        format!("0 0 {w} {h}"),
        "the user unit must be 1 mm"
    );
    let mut img = Mat::new_rows_cols_with_default(
        (h * PX_PER_MM) as i32,
        (w * PX_PER_MM) as i32,
        CV_8UC1,
        Scalar::all(255.0),
    )
    .unwrap();
    let target = root
        .descendants()
        .find(|n| n.attribute("id") == Some("target"))
        .unwrap();
    let t = target.attribute("transform").unwrap();
    let nums: Vec<f64> = t
        .trim_start_matches("translate(")
        .trim_end_matches(')')
        .split(' ')
        .map(|v| v.parse().unwrap())
        .collect();
    let px = |v: f64| v * PX_PER_MM;
    let f = |n: &roxmltree::Node, a: &str| n.attribute(a).unwrap().parse::<f64>().unwrap();
    for n in target.children().filter(|n| n.is_element()) {
        match n.tag_name().name() {
            "rect" => {
                let (x, y) = (px(nums[0] + f(&n, "x")), px(nums[1] + f(&n, "y")));
                let (rw, rh) = (px(f(&n, "width")), px(f(&n, "height")));
                let r = opencv::core::Rect::new(
                    x.round() as i32,
                    y.round() as i32,
                    rw.round() as i32,
                    rh.round() as i32,
                );
                imgproc::rectangle(&mut img, r, Scalar::all(0.0), -1, imgproc::LINE_8, 0).unwrap();
            }
            "circle" => {
                let c = Point::new(
                    px(nums[0] + f(&n, "cx")).round() as i32,
                    px(nums[1] + f(&n, "cy")).round() as i32,
                );
                imgproc::circle(
                    &mut img,
                    c,
                    px(f(&n, "r")).round() as i32,
                    Scalar::all(0.0),
                    -1,
                    imgproc::LINE_AA,
                    0,
                )
                .unwrap();
            }
            other => panic!("unexpected shape {other}"),
        }
    }
    img
}

fn spacing_mm(points: &Vector<Point2f>, a: usize, b: usize) -> f64 {
    let (p, q) = (points.get(a).unwrap(), points.get(b).unwrap());
    (((p.x - q.x).powi(2) + (p.y - q.y).powi(2)).sqrt() as f64) / PX_PER_MM
}

#[test]
fn the_chessboard_sheet_is_found_at_its_size_and_scale() {
    let dir = tempfile::tempdir().unwrap();
    let (svg, o) = board(
        dir.path(),
        &["--kind", "chessboard", "--size", "9x6", "--square-mm", "25"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        svg.contains("--board 9x6 --square-mm 25"),
        "the sheet states the arguments"
    );
    assert!(
        svg.contains(r#"id="scale-bar" x="7" y="201.5" width="100""#),
        "{svg}"
    );
    let img = rasterise(&svg);
    let mut corners = Vector::<Point2f>::new();
    assert!(calib3d::find_chessboard_corners(
        &img,
        Size::new(9, 6),
        &mut corners,
        calib3d::CALIB_CB_ADAPTIVE_THRESH
    )
    .unwrap());
    let s = spacing_mm(&corners, 0, 1);
    assert!((s - 25.0).abs() < 0.3, "corner spacing {s} mm");
}

#[test]
fn circle_grids_are_found_by_find_circles_grid() {
    for (kind, size, flag, (a, b, want)) in [
        (
            "circles",
            "7x5",
            calib3d::CALIB_CB_SYMMETRIC_GRID,
            (0usize, 1usize, 20.0),
        ),
        // OpenCV's asymmetric convention: neighbours along a row of the pattern are 2 s apart.
        (
            "acircles",
            "4x11",
            calib3d::CALIB_CB_ASYMMETRIC_GRID,
            (0, 1, 40.0),
        ),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let (svg, o) = board(dir.path(), &["--kind", kind, "--size", size, "--square-mm", "20"]);
        assert!(
            o.status.success(),
            "{kind}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let img = rasterise(&svg);
        let (c, r) = size.split_once('x').unwrap();
        let pattern = Size::new(c.parse().unwrap(), r.parse().unwrap());
        let mut centres = Vector::<Point2f>::new();
        let blobs: opencv::core::Ptr<opencv::features2d::Feature2D> =
            opencv::features2d::SimpleBlobDetector::create_def()
                .unwrap()
                .into();
        let found = calib3d::find_circles_grid(&img, pattern, &mut centres, flag, Some(&blobs)).unwrap();
        assert!(found, "{kind} {size} not found");
        let s = spacing_mm(&centres, a, b);
        assert!((s - want).abs() < 0.3, "{kind}: spacing {s} mm, expected {want}");
    }
}

#[test]
fn bad_board_arguments_are_named() {
    let dir = tempfile::tempdir().unwrap();
    for (args, needle) in [
        (
            vec!["--size", "9x6", "--square-mm", "40"],
            "larger than a 210 x 297 mm sheet",
        ),
        (vec!["--size", "9", "--square-mm", "25"], "--size"),
        (vec!["--size", "9x6", "--square-mm", "0"], "--square-mm"),
        (
            vec!["--kind", "circles", "--size", "2x2", "--square-mm", "20"],
            "at least 3",
        ),
    ] {
        let (_, o) = board(dir.path(), &args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!dir.path().join("board.svg").exists(), "{args:?} wrote a file");
    }
}

#[test]
fn every_subcommand_answers_version() {
    for sub in ["calibrate", "convert", "board"] {
        let o = Command::new(env!("CARGO_BIN_EXE_stereo-calib"))
            .args([sub, "--version"])
            .output()
            .unwrap();
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success() && out.contains(env!("CARGO_PKG_VERSION")),
            "{sub}: {out}"
        );
    }
}
