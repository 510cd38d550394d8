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
                // Round the corners, not the sizes: touching rectangles stay touching.
                let r = opencv::core::Rect::new(
                    x.round() as i32,
                    y.round() as i32,
                    ((x + rw).round() - x.round()) as i32,
                    ((y + rh).round() - y.round()) as i32,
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

/// Issue 14: the ChArUco sheet is found by OpenCV's own ChArUco detector (markers, then the
/// corners between them), every corner with its id, at true scale: the distance across the
/// whole board measures true to 0.1 mm.
#[test]
fn the_charuco_sheet_is_found_with_every_corner_at_true_scale() {
    use opencv::aruco;
    let dir = tempfile::tempdir().unwrap();
    let (svg, o) = board(
        dir.path(),
        &[
            "--kind",
            "charuco",
            "--size",
            "9x6",
            "--square-mm",
            "20",
            "--dict",
            "DICT_5X5_100",
            "--marker-ratio",
            "0.75",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for stated in [
        "10x7 squares",
        "squares 20 mm, markers 15 mm",
        "DICT_5X5_100",
        "--target charuco --board 9x6 --square-mm 20 --marker-ratio 0.75 --dict DICT_5X5_100",
        "CharucoBoard::create(10, 7, 20, 15,",
    ] {
        assert!(svg.contains(stated), "the sheet must state '{stated}'");
    }
    let img = rasterise(&svg);
    // OpenCV's detector with OpenCV's board, not the toolkit's wrapper.
    let dict = aruco::get_predefined_dictionary_i32(5).unwrap();
    let cv_board = aruco::CharucoBoard::create(10, 7, 20.0, 15.0, &dict).unwrap();
    let (mut marker_corners, mut marker_ids) = (Vector::<Mat>::new(), Vector::<i32>::new());
    aruco::detect_markers_def(&img, &dict, &mut marker_corners, &mut marker_ids).unwrap();
    assert_eq!(marker_ids.len(), 35, "every marker decodes");
    let (mut corners, mut ids) = (Vector::<Point2f>::new(), Vector::<i32>::new());
    aruco::interpolate_corners_charuco_def(
        &marker_corners,
        &marker_ids,
        &img,
        &cv_board,
        &mut corners,
        &mut ids,
    )
    .unwrap();
    assert_eq!(ids.len(), 54, "every corner is found");
    let at = |id: i32| corners.get(ids.iter().position(|i| i == id).unwrap()).unwrap();
    let dist_mm =
        |a: Point2f, b: Point2f| (((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt() as f64) / PX_PER_MM;
    // Corners 0 and 8 span a row (8 squares), 0 and 45 a column (5 squares).
    let (row, col) = (dist_mm(at(0), at(8)), dist_mm(at(0), at(45)));
    assert!(
        (row - 160.0).abs() < 0.1,
        "a row of the board measures {row} mm, not 160"
    );
    assert!(
        (col - 100.0).abs() < 0.1,
        "a column of the board measures {col} mm, not 100"
    );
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
        (
            vec![
                "--kind",
                "charuco",
                "--size",
                "14x14",
                "--square-mm",
                "10",
                "--dict",
                "4x4_50",
            ],
            "112 markers",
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
