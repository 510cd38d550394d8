//! `stereo-calib board`: a printable calibration target as SVG, at true scale.
//!
//! The sheet is an A4 or Letter page in millimetres (`width="210mm"`, a `viewBox` in mm), so
//! a printer at 100 % (no "fit to page") reproduces the squares exactly. The sheet states the
//! target's parameters, the `stereo-calib` arguments that match it, and carries a 100 mm bar
//! to check the print with a ruler.
//!
//! - `chessboard`: `--size COLSxROWS` counts inner corners, as `--board` does, so the sheet
//!   has `(cols + 1) x (rows + 1)` squares of `--square-mm`.
//! - `circles`: a symmetric grid of `cols x rows` black circles, centres `--square-mm` apart.
//! - `acircles`: OpenCV's asymmetric grid: `rows` rows of `cols` circles, row `i` shifted
//!   by half the in-row spacing, the circle centres at `((2j + i mod 2) s, i s)` with
//!   `s = --square-mm` (OpenCV's `calib3d` sample convention).
//!
//! - `charuco`: a chessboard of `(cols + 1) x (rows + 1)` squares (`--size` counts inner
//!   corners, as for the chessboard) with an ArUco marker of `--dict` in every white square,
//!   `--marker-ratio` of the square side, ids from 0 in OpenCV's order (the layout of
//!   `cv::aruco::CharucoBoard::create(cols + 1, rows + 1, square, marker, dictionary)`, taken
//!   from OpenCV itself: `stereo_cv::charuco`). The marker bits are the dictionary's, one
//!   black or white cell each inside a one-cell black border.
//!
//! Circle diameters are 0.4 of the centre spacing for `circles` and 0.8 of `s` for
//! `acircles` (whose nearest neighbours are `s * sqrt 2` apart): `stereo_cv::circle_grid`,
//! the one place the renderer and the calibration's centroid correction take them from too.
//! The sheet states the diameter.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context as _};

use stereo_cv::charuco::{self, CharucoSpec, Dictionary};
use stereo_cv::circle_grid;

use crate::calibrate::Target;

/// The sheet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Paper {
    /// 210 x 297 mm.
    A4,
    /// 8.5 x 11 in (215.9 x 279.4 mm).
    Letter,
}

impl Paper {
    fn size_mm(self) -> (f64, f64) {
        match self {
            Paper::A4 => (210.0, 297.0),
            Paper::Letter => (215.9, 279.4),
        }
    }
}

/// Arguments of `stereo-calib board`.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    stereo-calib board --kind chessboard --size 9x6 --square-mm 25 -o board.svg\n  \
    stereo-calib board --kind acircles --size 4x11 --square-mm 20 --paper letter -o acircles.svg\n  \
    stereo-calib board --kind charuco --size 9x6 --square-mm 25 --dict DICT_5X5_100 -o charuco.svg\n\
    Print at 100 % (no \"fit to page\") and measure the 100 mm bar and one square before calibrating.")]
pub struct BoardArgs {
    /// Target kind.
    #[arg(long, value_enum, default_value_t = Target::Chessboard)]
    pub kind: Target,
    /// COLSxROWS: inner corners for a chessboard (as --board), circles for a grid.
    #[arg(long)]
    pub size: String,
    /// Square side (chessboard) or centre spacing (circle grids), millimetres.
    #[arg(long)]
    pub square_mm: f64,
    /// ChArUco: the ArUco dictionary of the markers (OpenCV's name: DICT_5X5_100, or 5x5_100).
    #[arg(long, default_value_t = Dictionary::DEFAULT, value_parser = str::parse::<Dictionary>)]
    pub dict: Dictionary,
    /// ChArUco: marker side as a fraction of the square side.
    #[arg(long, default_value_t = charuco::DEFAULT_MARKER_RATIO)]
    pub marker_ratio: f64,
    /// Sheet size; the target is turned sideways when it fits only that way.
    #[arg(long, value_enum, default_value_t = Paper::A4)]
    pub paper: Paper,
    /// SVG file to write.
    #[arg(short = 'o', long)]
    pub output: PathBuf,
}

/// Margin kept free on every side of the sheet, mm (most printers cannot print the edge).
pub const MARGIN_MM: f64 = 7.0;
/// Height of the text block under the target, mm (at least: four more per line above three).
const TEXT_MM: f64 = 17.0;
/// Smallest printed marker cell, mm: a laser printer renders finer cells, but a camera at a
/// working distance does not resolve them.
pub const MIN_CELL_MM: f64 = 0.5;

/// A target laid out in millimetres, origin at its top-left corner.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Width and height of the printed pattern, mm.
    pub size_mm: (f64, f64),
    /// Black squares: top-left corner and side, mm.
    pub squares: Vec<(f64, f64, f64)>,
    /// Black circles: centre and radius, mm.
    pub circles: Vec<(f64, f64, f64)>,
    /// Black rectangles (marker cells, a row's run of black cells each): top-left corner,
    /// width and height, mm.
    pub rects: Vec<(f64, f64, f64, f64)>,
}

/// Lay out the pattern of `kind` with `cols x rows` (as `--size` counts) and spacing `s`.
pub fn layout(kind: Target, cols: u32, rows: u32, s: f64) -> Layout {
    let mut t = Layout {
        size_mm: (0.0, 0.0),
        squares: Vec::new(),
        circles: Vec::new(),
        rects: Vec::new(),
    };
    match kind {
        // Without markers: the ChArUco sheet is laid out by `charuco_layout`.
        Target::Chessboard | Target::Charuco => {
            // (cols + 1) x (rows + 1) squares; the top-left one black, as OpenCV draws it.
            for r in 0..=rows {
                for c in 0..=cols {
                    if (r + c) % 2 == 0 {
                        t.squares.push((c as f64 * s, r as f64 * s, s));
                    }
                }
            }
            t.size_mm = ((cols + 1) as f64 * s, (rows + 1) as f64 * s);
        }
        Target::Circles => {
            // A white border of one spacing around the centres, so the blobs stand alone.
            let radius = 0.5 * circle_grid::diameter(false, s);
            for r in 0..rows {
                for c in 0..cols {
                    t.circles.push(((c + 1) as f64 * s, (r + 1) as f64 * s, radius));
                }
            }
            t.size_mm = ((cols + 1) as f64 * s, (rows + 1) as f64 * s);
        }
        Target::Acircles => {
            let radius = 0.5 * circle_grid::diameter(true, s);
            for i in 0..rows {
                for j in 0..cols {
                    let x = (2 * j + i % 2) as f64 * s;
                    t.circles.push((x + s, i as f64 * s + s, radius));
                }
            }
            t.size_mm = ((2 * cols) as f64 * s + s, (rows + 1) as f64 * s);
        }
    }
    t
}

/// Lay out a ChArUco board: the black squares, then each marker's black cells (border
/// included) as one rectangle per run of black cells in a row.
pub fn charuco_layout(spec: &CharucoSpec) -> anyhow::Result<Layout> {
    let board = spec.layout().context("laying out the ChArUco board")?;
    let s = spec.square_mm;
    let (sx, sy) = spec.squares();
    let mut t = Layout {
        size_mm: spec.size_mm(),
        squares: Vec::new(),
        circles: Vec::new(),
        rects: Vec::new(),
    };
    for j in 0..sy {
        for i in 0..sx {
            if board.square_is_black(i, j) {
                t.squares.push((f64::from(i) * s, f64::from(j) * s, s));
            }
        }
    }
    for m in &board.markers {
        let cell = m.cell_mm();
        for row in 0..m.cells {
            let mut col = 0;
            while col < m.cells {
                if !m.black[row * m.cells + col] {
                    col += 1;
                    continue;
                }
                let start = col;
                while col < m.cells && m.black[row * m.cells + col] {
                    col += 1;
                }
                t.rects.push((
                    m.x_mm + start as f64 * cell,
                    m.y_mm + row as f64 * cell,
                    (col - start) as f64 * cell,
                    cell,
                ));
            }
        }
    }
    Ok(t)
}

/// The SVG text of a sheet with `target` centred, its description under it.
pub fn svg(target: &Layout, paper: Paper, lines: &[String]) -> anyhow::Result<String> {
    let (pw, ph) = paper.size_mm();
    let (tw, th) = target.size_mm;
    // Four millimetres per line of text, and the scale bar.
    let text_mm = TEXT_MM.max(4.0 * lines.len() as f64 + 5.0);
    let fits = |w: f64, h: f64| w + 2.0 * MARGIN_MM <= pw && h + 2.0 * MARGIN_MM + text_mm <= ph;
    // Portrait sheet, or landscape when the target only fits that way.
    let (w, h) = if fits(tw, th) {
        (pw, ph)
    } else if tw + 2.0 * MARGIN_MM <= ph && th + 2.0 * MARGIN_MM + text_mm <= pw {
        (ph, pw)
    } else {
        bail!(
            "the target is {tw:.1} x {th:.1} mm, larger than a {pw} x {ph} mm sheet with {MARGIN_MM} mm margins and {text_mm} mm of text; use a smaller --square-mm or --size"
        );
    };
    let x0 = (w - tw) / 2.0;
    let y0 = MARGIN_MM + ((h - 2.0 * MARGIN_MM - text_mm) - th) / 2.0;
    let mut s = String::new();
    let _ = writeln!(s, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}mm" height="{h}mm" viewBox="0 0 {w} {h}">"#
    );
    let _ = writeln!(s, r#"<rect x="0" y="0" width="{w}" height="{h}" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<g id="target" transform="translate({x0:.4} {y0:.4})" fill="black">"#
    );
    for &(x, y, side) in &target.squares {
        let _ = writeln!(
            s,
            r#"<rect x="{x:.4}" y="{y:.4}" width="{side:.4}" height="{side:.4}"/>"#
        );
    }
    for &(x, y, r) in &target.circles {
        let _ = writeln!(s, r#"<circle cx="{x:.4}" cy="{y:.4}" r="{r:.4}"/>"#);
    }
    for &(x, y, rw, rh) in &target.rects {
        let _ = writeln!(
            s,
            r#"<rect x="{x:.4}" y="{y:.4}" width="{rw:.4}" height="{rh:.4}"/>"#
        );
    }
    let _ = writeln!(s, "</g>");
    // The description and a 100 mm bar to check the print scale.
    let ty = h - MARGIN_MM - text_mm + 3.5;
    let _ = writeln!(
        s,
        r#"<g id="label" font-family="sans-serif" font-size="3.5" fill="black">"#
    );
    for (i, line) in lines.iter().enumerate() {
        let _ = writeln!(
            s,
            r#"<text x="{MARGIN_MM}" y="{:.1}">{}</text>"#,
            ty + 4.0 * i as f64,
            escape(line)
        );
    }
    let by = h - MARGIN_MM - 1.5;
    let _ = writeln!(
        s,
        r#"<rect id="scale-bar" x="{MARGIN_MM}" y="{by:.1}" width="100" height="1.5"/>"#
    );
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}">100 mm</text>"#,
        MARGIN_MM + 102.0,
        by + 1.5
    );
    let _ = writeln!(s, "</g>\n</svg>");
    Ok(s)
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Run `stereo-calib board`.
pub fn run(args: BoardArgs) -> anyhow::Result<ExitCode> {
    let (cols, rows) = crate::calibrate::detect::Board::parse_size(&args.size)
        .map_err(|e| anyhow::anyhow!("invalid setting --size: {e}"))?;
    if !(args.square_mm.is_finite() && args.square_mm >= 1.0) {
        bail!(
            "invalid setting --square-mm: {} must be at least 1 mm (printers and detectors need the squares large)",
            args.square_mm
        );
    }
    let min = match args.kind {
        Target::Chessboard | Target::Charuco => 2,
        Target::Circles | Target::Acircles => 3,
    };
    if cols < min || rows < min {
        bail!(
            "invalid setting --size: {cols}x{rows}: a {:?} target needs at least {min} along each side",
            args.kind
        );
    }
    let spec = CharucoSpec::new(cols, rows, args.square_mm, args.marker_ratio, args.dict);
    let target = if args.kind == Target::Charuco {
        spec.check()
            .map_err(|e| anyhow::anyhow!("invalid setting --size/--marker-ratio/--dict: {e}"))?;
        let cell = spec.marker_mm / f64::from(spec.dictionary.marker_bits() + 2);
        if cell < MIN_CELL_MM {
            bail!(
                "invalid setting --square-mm: the {} markers' cells would be {cell:.2} mm, under {MIN_CELL_MM} mm; use larger squares, a larger --marker-ratio or a dictionary with fewer bits",
                spec.dictionary
            );
        }
        charuco_layout(&spec)?
    } else {
        layout(args.kind, cols, rows, args.square_mm)
    };
    let s = args.square_mm;
    let (name, what, detector) = match args.kind {
        Target::Chessboard => (
            "chessboard",
            format!(
                "{cols}x{rows} inner corners ({}x{} squares), squares {s} mm",
                cols + 1,
                rows + 1
            ),
            format!("stereo-calib --board {cols}x{rows} --square-mm {s}"),
        ),
        Target::Circles => (
            "symmetric circle grid",
            format!(
                "{cols}x{rows} circles, centres {s} mm apart, diameter {} mm",
                circle_grid::diameter(false, s)
            ),
            format!("findCirclesGrid(patternSize=({cols}, {rows}), CALIB_CB_SYMMETRIC_GRID), spacing {s} mm"),
        ),
        Target::Acircles => (
            "asymmetric circle grid",
            format!(
                "{cols}x{rows} circles (OpenCV's convention), s = {s} mm, in-row spacing {} mm, diameter {} mm",
                2.0 * s,
                circle_grid::diameter(true, s)
            ),
            format!("findCirclesGrid(patternSize=({cols}, {rows}), CALIB_CB_ASYMMETRIC_GRID), s = {s} mm"),
        ),
        Target::Charuco => (
            "ChArUco board",
            format!(
                "{cols}x{rows} inner corners ({}x{} squares), squares {s} mm, markers {} mm ({} x square), {}, marker ids 0-{}",
                cols + 1,
                rows + 1,
                spec.marker_mm,
                spec.marker_ratio(),
                spec.dictionary,
                spec.marker_count() - 1
            ),
            format!(
                "stereo-calib --target charuco --board {cols}x{rows} --square-mm {s} --marker-ratio {} --dict {}",
                spec.marker_ratio(),
                spec.dictionary
            ),
        ),
    };
    let mut lines = vec![
        format!("{name}: {what}; pattern {:.1} x {:.1} mm", target.size_mm.0, target.size_mm.1),
        format!("detect with: {detector}"),
        format!(
            "Print at 100 % (no \"fit to page\"), measure the bar and one square, glue flat on a rigid board. stereo-calib {}",
            env!("CARGO_PKG_VERSION")
        ),
    ];
    if args.kind == Target::Charuco {
        lines.insert(
            2,
            format!(
                "OpenCV: cv::aruco::CharucoBoard::create({}, {}, {s}, {}, getPredefinedDictionary({})), lengths in mm",
                cols + 1,
                rows + 1,
                spec.marker_mm,
                spec.dictionary
            ),
        );
    }
    let text = svg(&target, args.paper, &lines)?;
    calib_io::atomic::write_atomic(&args.output, text.as_bytes())
        .with_context(|| format!("writing {}", args.output.display()))?;
    if !stereo_cli::quiet() {
        eprintln!(
            "{}: {name}, {what}, {:.1} x {:.1} mm on {:?}",
            args.output.display(),
            target.size_mm.0,
            target.size_mm.1,
            args.paper
        );
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chessboard_has_one_more_square_than_inner_corners_per_side() {
        let t = layout(Target::Chessboard, 9, 6, 25.0);
        assert_eq!(t.size_mm, (250.0, 175.0));
        assert_eq!(t.squares.len(), 35);
    }

    #[test]
    fn asymmetric_rows_are_shifted_by_s() {
        let t = layout(Target::Acircles, 4, 11, 20.0);
        assert_eq!(t.circles.len(), 44);
        assert_eq!(t.circles[0].0 + 20.0, t.circles[4].0);
        assert_eq!(t.circles[1].0 - t.circles[0].0, 40.0);
    }

    #[test]
    fn a_target_too_large_for_the_sheet_is_refused() {
        let t = layout(Target::Chessboard, 9, 6, 40.0);
        let e = svg(&t, Paper::A4, &[]).unwrap_err().to_string();
        assert!(e.contains("400.0 x 280.0 mm") && e.contains("--square-mm"), "{e}");
    }

    #[test]
    fn a_wide_target_turns_the_sheet() {
        let t = layout(Target::Chessboard, 9, 6, 25.0); // 250 x 175 mm
        let text = svg(&t, Paper::A4, &[]).unwrap();
        assert!(text.contains(r#"width="297mm" height="210mm""#), "{text}");
    }
}
