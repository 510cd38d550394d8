//! The ChArUco layout agrees with OpenCV's detector: a board drawn from
//! `CharucoLayout::is_black` (the function the renderer and the printed sheet use) is found
//! by `charuco::detect` with every corner, each at the pixel its print-frame position gives.

#![allow(clippy::unwrap_used)]

use opencv::core::{Mat, Scalar, CV_8UC1};
use stereo_cv::charuco::{self, CharucoSpec, Dictionary};
use stereo_cv::mat::pixel;

/// Pixels per millimetre of the drawing, and samples per pixel side.
const PX_PER_MM: f64 = 3.0;
const SAMPLES: usize = 4;
/// White border around the board, mm.
const BORDER_MM: f64 = 15.0;

/// Draw the board frontally, anti-aliased by supersampling: pixel `(u, v)` (centre) shows
/// the print-frame point `((u - BORDER) / PX_PER_MM, ...)`.
fn draw(spec: &CharucoSpec) -> Mat {
    let layout = spec.layout().unwrap();
    let (w, h) = spec.size_mm();
    let (cols, rows) = (
        ((w + 2.0 * BORDER_MM) * PX_PER_MM) as i32,
        ((h + 2.0 * BORDER_MM) * PX_PER_MM) as i32,
    );
    let mut img = Mat::new_rows_cols_with_default(rows, cols, CV_8UC1, Scalar::all(0.0)).unwrap();
    let n = SAMPLES as f64;
    for v in 0..rows {
        for u in 0..cols {
            let mut white = 0;
            for i in 0..SAMPLES {
                for j in 0..SAMPLES {
                    let x = (f64::from(u) - 0.5 + (i as f64 + 0.5) / n) / PX_PER_MM - BORDER_MM;
                    let y = (f64::from(v) - 0.5 + (j as f64 + 0.5) / n) / PX_PER_MM - BORDER_MM;
                    white += usize::from(!layout.is_black(x, y));
                }
            }
            let g = (20.0 + 215.0 * white as f64 / (n * n)).round() as u8;
            pixel::set(&mut img, u, v, g).unwrap();
        }
    }
    img
}

#[test]
fn a_drawn_board_is_detected_with_every_corner_where_the_layout_puts_it() {
    for (cols, rows, ratio, dict) in [(9, 6, 0.75, "DICT_5X5_100"), (6, 5, 0.6, "DICT_4X4_50")] {
        let dictionary: Dictionary = dict.parse().unwrap();
        let spec = CharucoSpec::new(cols, rows, 20.0, ratio, dictionary);
        let layout = spec.layout().unwrap();
        assert_eq!(layout.markers.len() as u32, spec.marker_count());
        let img = draw(&spec);
        let found = charuco::detect(&img, &spec).unwrap();
        assert_eq!(
            found.markers as u32,
            spec.marker_count(),
            "{dict}: every marker decodes"
        );
        let want: Vec<i32> = (0..spec.corner_count() as i32).collect();
        assert_eq!(found.ids, want, "{dict}: every corner, in id order");
        let mut worst: f64 = 0.0;
        for (p, &id) in found.corners.iter().zip(&found.ids) {
            let (x, y) = layout.corners_mm[id as usize];
            let (u, v) = ((x + BORDER_MM) * PX_PER_MM, (y + BORDER_MM) * PX_PER_MM);
            worst = worst.max((f64::from(p.x) - u).hypot(f64::from(p.y) - v));
        }
        assert!(worst < 0.1, "{dict}: a corner is {worst:.3} px from its place");
    }
}

#[test]
fn corners_are_numbered_row_by_row_across_the_print() {
    let spec = CharucoSpec::new(4, 3, 10.0, 0.75, Dictionary::DEFAULT);
    let layout = spec.layout().unwrap();
    // Along a row x grows by one square; rows are one square apart.
    let c = &layout.corners_mm;
    assert!(((c[1].0 - c[0].0) - 10.0).abs() < 1e-9 && (c[1].1 - c[0].1).abs() < 1e-9);
    assert!((c[4].0 - c[0].0).abs() < 1e-9 && ((c[4].1 - c[0].1).abs() - 10.0).abs() < 1e-9);
    // Every corner is an inner corner: one square from the edges at least.
    assert!(c
        .iter()
        .all(|&(x, y)| (10.0..=40.0).contains(&x) && (10.0..=30.0).contains(&y)));
}
