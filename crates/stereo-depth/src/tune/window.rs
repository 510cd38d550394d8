//! The interactive tuner: an OpenCV highgui window with the rectified left image, the
//! coloured disparity, one trackbar per dimension of the chosen matcher's [`Space`] (so only
//! legal values are reachable) and a status panel (time per frame, error against ground
//! truth, the value of every parameter, the depth at the mouse pointer).
//!
//! Keys: `n` / `p` next / previous frame, `m` switch SGBM <-> BM, `s` save the current set
//! as TOML, `d` toggle the depth (mm) at the mouse pointer, `q` or Esc quit.
//!
//! The window can be driven by a [`Script`] (one command a line) for tests and
//! demonstrations: `set NAME VALUE` moves the trackbar of a dimension to the legal value
//! nearest `VALUE` (through highgui, as a user would), `key C` presses a key, `mouse U V`
//! puts the pointer at pixel `(U, V)` of the left view, `screenshot FILE` writes the shown
//! image, `disparity FILE` writes the shown disparity as PFM, `wait MS` waits.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use opencv::core::{Mat, Point, Rect, Scalar, CV_8UC3};
use opencv::highgui;
use opencv::imgproc;
use opencv::prelude::*;
use stereo_cv::color::colorize_disparity;
use stereo_cv::io::FloatImage;

use super::space::{short, Point as SpacePoint, Space};
use super::write_tuned;
use crate::error::{CvResultExt, DepthError};
use crate::eval::{evaluate, ErrorRule};
use crate::geometry::DepthGeometry;
use crate::matcher::Matcher;
use crate::params::{Algorithm, DepthParams};

const WINDOW: &str = "stereo-depth tune";
const MATCHER_BAR: &str = "matcher: 0 SGBM, 1 BM";
/// Height of one text line of the status panel, px.
const LINE_PX: i32 = 18;

/// One rectified frame shown in the window.
#[derive(Debug)]
pub struct WindowFrame {
    /// Name shown in the status line (file name or frame number).
    pub name: String,
    pub left: Mat,
    pub right: Mat,
    /// Ground truth of the left view and the rule to score it with.
    pub gt: Option<(FloatImage, ErrorRule)>,
}

/// One scripted step (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    Set { name: String, value: f64 },
    Key(char),
    Mouse { u: i32, v: i32 },
    Screenshot(PathBuf),
    Disparity(PathBuf),
    Wait(i32),
}

/// A list of steps, parsed from text (one command a line, `#` comments).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Script {
    pub steps: Vec<Step>,
}

impl Script {
    /// Parse a script; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, DepthError> {
        let mut steps = Vec::new();
        for (n, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let bad =
                |m: &str| DepthError::input(format!("{origin} line {}", n + 1), format!("{m}: '{line}'"));
            let words: Vec<&str> = line.split_whitespace().collect();
            let step = match words.as_slice() {
                ["set", name, value] => Step::Set {
                    name: (*name).to_owned(),
                    value: value.parse().map_err(|_| bad("value is not a number"))?,
                },
                ["key", k] if k.chars().count() == 1 => Step::Key(k.chars().next().unwrap_or('q')),
                ["mouse", u, v] => Step::Mouse {
                    u: u.parse().map_err(|_| bad("pixel column is not an integer"))?,
                    v: v.parse().map_err(|_| bad("pixel row is not an integer"))?,
                },
                ["screenshot", f] => Step::Screenshot(PathBuf::from(f)),
                ["disparity", f] => Step::Disparity(PathBuf::from(f)),
                ["wait", ms] => Step::Wait(ms.parse().map_err(|_| bad("milliseconds must be an integer"))?),
                _ => {
                    return Err(bad(
                        "expected 'set NAME VALUE', 'key C', 'mouse U V', 'screenshot FILE', 'disparity FILE' or 'wait MS'",
                    ))
                }
            };
            steps.push(step);
        }
        Ok(Self { steps })
    }
}

/// What the window starts from and where it saves.
#[derive(Debug)]
pub struct WindowOptions {
    pub base: DepthParams,
    /// Where `s` writes the current set.
    pub save_path: PathBuf,
    /// Depth geometry for the depth at the mouse pointer (none: disparity only).
    pub geometry: Option<DepthGeometry>,
    /// Steps to run instead of waiting for the user; the window closes after the last.
    pub script: Option<Script>,
}

/// Where the views sit in the shown image.
#[derive(Debug, Clone, Copy)]
struct Layout {
    disparity_at: Point,
    panel_y: i32,
}

struct State {
    frames: Vec<WindowFrame>,
    frame: usize,
    space: Space,
    point: SpacePoint,
    base: DepthParams,
    params: DepthParams,
    disparity: Option<FloatImage>,
    time_ms: f64,
    message: String,
    show_depth: bool,
    mouse: Arc<Mutex<(i32, i32)>>,
    geometry: Option<DepthGeometry>,
    save_path: PathBuf,
    shown: Mat,
}

/// Open the window on `frames` and run until the user (or the script) quits.
pub fn run(frames: Vec<WindowFrame>, options: WindowOptions) -> Result<(), DepthError> {
    if frames.is_empty() {
        return Err(DepthError::input("tune", "no frame to show"));
    }
    let width = frames[0].left.cols() as u32;
    let algorithm = options.base.matcher.algorithm;
    let space = Space::new(algorithm, width, &options.base);
    let point = space.point_of(&options.base);
    let params = space.apply(&options.base, &point);
    let mut st = State {
        frames,
        frame: 0,
        space,
        point,
        base: options.base.clone(),
        params,
        disparity: None,
        time_ms: 0.0,
        message: String::new(),
        show_depth: false,
        mouse: Arc::new(Mutex::new((-1, -1))),
        geometry: options.geometry,
        save_path: options.save_path,
        shown: Mat::default(),
    };
    open_window(&st)?;
    st.recompute()?;
    st.show()?;
    match options.script {
        Some(script) => {
            for step in script.steps {
                st.run_step(&step)?;
                if !st.pump(1)? {
                    break;
                }
            }
        }
        // Until `q` / Esc, or until the user closes the window.
        None => while st.pump(30)? && window_open()? {},
    }
    highgui::destroy_all_windows().ctx("destroyAllWindows")?;
    highgui::wait_key(1).ctx("waitKey")?;
    Ok(())
}

fn window_open() -> Result<bool, DepthError> {
    let visible = highgui::get_window_property(WINDOW, highgui::WND_PROP_VISIBLE).ctx("getWindowProperty")?;
    Ok(visible >= 1.0)
}

fn open_window(st: &State) -> Result<(), DepthError> {
    highgui::named_window(WINDOW, highgui::WINDOW_AUTOSIZE).ctx("namedWindow")?;
    highgui::create_trackbar(MATCHER_BAR, WINDOW, None, 1, None).ctx("createTrackbar")?;
    let m = i32::from(st.space.algorithm == Algorithm::Bm);
    highgui::set_trackbar_pos(MATCHER_BAR, WINDOW, m).ctx("setTrackbarPos")?;
    for (d, &i) in st.space.dims.iter().zip(&st.point) {
        let name = short(d.name);
        highgui::create_trackbar(name, WINDOW, None, (d.values.len() - 1) as i32, None)
            .ctx("createTrackbar")?;
        highgui::set_trackbar_pos(name, WINDOW, i as i32).ctx("setTrackbarPos")?;
    }
    let mouse = Arc::clone(&st.mouse);
    let layout = st.layout();
    highgui::set_mouse_callback(
        WINDOW,
        Some(Box::new(move |_event, x, y, _flags| {
            let (u, v) = (x, y);
            if let Ok(mut m) = mouse.lock() {
                // The pointer over either view gives the pixel of the left view.
                *m = if u >= layout.disparity_at.x && v >= layout.disparity_at.y && layout.disparity_at.x > 0
                {
                    (u - layout.disparity_at.x, v)
                } else if v >= layout.disparity_at.y && layout.disparity_at.y > 0 {
                    (u, v - layout.disparity_at.y)
                } else {
                    (u, v)
                };
            }
        })),
    )
    .ctx("setMouseCallback")?;
    Ok(())
}

impl State {
    fn current(&self) -> &WindowFrame {
        &self.frames[self.frame]
    }

    fn layout(&self) -> Layout {
        let (w, h) = (self.frames[0].left.cols(), self.frames[0].left.rows());
        // Side by side unless that would be very wide (KITTI): then one above the other.
        if 2 * w <= 1400 {
            Layout {
                disparity_at: Point::new(w, 0),
                panel_y: h,
            }
        } else {
            Layout {
                disparity_at: Point::new(0, h),
                panel_y: 2 * h,
            }
        }
    }

    /// Compute the disparity of the current frame with the current parameters.
    fn recompute(&mut self) -> Result<(), DepthError> {
        let params = self.space.apply(&self.base, &self.point);
        if let Err(e) = params.validate() {
            self.message = format!("not applied: {e}");
            return Ok(());
        }
        let f = &self.frames[self.frame];
        let mut m = Matcher::new(&params)?;
        let (d, times) = m.compute_timed(&f.left, &f.right)?;
        self.params = params;
        self.disparity = Some(d);
        self.time_ms = times.total_ms;
        self.message.clear();
        Ok(())
    }

    fn status_lines(&self) -> Vec<String> {
        let f = self.current();
        let mut lines = vec![format!(
            "frame {}/{} {}   {:?}   {:.1} ms per frame   keys: n/p frame, m matcher, s save, d depth, q quit",
            self.frame + 1,
            self.frames.len(),
            f.name,
            self.space.algorithm,
            self.time_ms
        )];
        if let (Some(d), Some((gt, rule))) = (&self.disparity, &f.gt) {
            if let Ok(r) = evaluate(d, gt, *rule) {
                let what = if rule.relative.is_some() {
                    "D1".to_owned()
                } else {
                    format!("bad {:.1}", rule.max_error_px)
                };
                lines.push(format!(
                    "error vs ground truth: {what} = {:.2} % (density {:.1} %)",
                    r.error_all_pct, r.density_pct
                ));
            }
        }
        if self.show_depth {
            let (u, v) = self.mouse.lock().map(|m| *m).unwrap_or((-1, -1));
            lines.push(self.depth_text(u, v));
        }
        if !self.message.is_empty() {
            lines.push(self.message.clone());
        }
        let mut row = String::new();
        for (d, &i) in self.space.dims.iter().zip(&self.point) {
            let item = format!("{}={}  ", short(d.name), d.label(d.values[i]));
            if row.len() + item.len() > 110 {
                lines.push(std::mem::take(&mut row));
            }
            row.push_str(&item);
        }
        lines.push(row);
        lines
    }

    fn depth_text(&self, u: i32, v: i32) -> String {
        let Some(d) = &self.disparity else {
            return "depth: no disparity".into();
        };
        if u < 0 || v < 0 || u as usize >= d.width || v as usize >= d.height {
            return "depth at pointer: move the mouse over an image".into();
        }
        let disp = d.get(u as usize, v as usize);
        if !disp.is_finite() {
            return format!("depth at ({u}, {v}): no disparity");
        }
        match self.geometry.as_ref().and_then(|g| g.depth_mm(disp)) {
            Some(z) => format!("depth at ({u}, {v}): {z:.1} mm (disparity {disp:.2} px)"),
            None => format!("depth at ({u}, {v}): disparity {disp:.2} px (no calibration for mm)"),
        }
    }

    /// Compose the shown image: left view, coloured disparity, status panel.
    fn compose(&self) -> Result<Mat, DepthError> {
        let f = self.current();
        let (w, h) = (f.left.cols(), f.left.rows());
        let layout = self.layout();
        let lines = self.status_lines();
        let total_w = layout.disparity_at.x + w;
        let total_h = layout.panel_y + LINE_PX * lines.len() as i32 + 8;
        let mut canvas =
            Mat::new_rows_cols_with_default(total_h, total_w, CV_8UC3, Scalar::all(40.0)).ctx("alloc")?;
        let left = bgr(&f.left)?;
        copy_into(&left, &mut canvas, Point::new(0, 0))?;
        if let Some(d) = &self.disparity {
            let (lo, n) = (
                self.params.matcher.min_disparity,
                self.params.matcher.num_disparities,
            );
            let c = colorize_disparity(d, lo as f32, (lo + n) as f32, false)?;
            copy_into(&c, &mut canvas, layout.disparity_at)?;
        }
        if self.show_depth {
            let (u, v) = self.mouse.lock().map(|m| *m).unwrap_or((-1, -1));
            if u >= 0 && v >= 0 && u < w && v < h {
                // On the left view only: the disparity panel shows exactly the disparity.
                {
                    imgproc::draw_marker(
                        &mut canvas,
                        Point::new(u, v),
                        Scalar::new(255.0, 255.0, 255.0, 0.0),
                        imgproc::MARKER_CROSS,
                        15,
                        1,
                        imgproc::LINE_8,
                    )
                    .ctx("drawMarker")?;
                }
            }
        }
        for (k, line) in lines.iter().enumerate() {
            imgproc::put_text(
                &mut canvas,
                line,
                Point::new(6, layout.panel_y + LINE_PX * (k as i32 + 1)),
                imgproc::FONT_HERSHEY_SIMPLEX,
                0.45,
                Scalar::new(235.0, 235.0, 235.0, 0.0),
                1,
                imgproc::LINE_AA,
                false,
            )
            .ctx("putText")?;
        }
        Ok(canvas)
    }

    fn show(&mut self) -> Result<(), DepthError> {
        self.shown = self.compose()?;
        highgui::imshow(WINDOW, &self.shown).ctx("imshow")?;
        Ok(())
    }

    /// Handle GUI events for `delay_ms`, read the trackbars, react to a key. False: quit.
    fn pump(&mut self, delay_ms: i32) -> Result<bool, DepthError> {
        let key = highgui::wait_key(delay_ms).ctx("waitKey")?;
        if key >= 0 && !self.key((key & 0xff) as u8 as char)? {
            return Ok(false);
        }
        self.read_trackbars()?;
        if self.show_depth {
            self.show()?;
        }
        Ok(true)
    }

    fn read_trackbars(&mut self) -> Result<(), DepthError> {
        let m = highgui::get_trackbar_pos(MATCHER_BAR, WINDOW).ctx("getTrackbarPos")?;
        let want = if m == 1 { Algorithm::Bm } else { Algorithm::Sgbm };
        if want != self.space.algorithm {
            return self.switch_matcher(want);
        }
        let mut point = self.point.clone();
        for (d, p) in self.space.dims.iter().zip(point.iter_mut()) {
            let pos = highgui::get_trackbar_pos(short(d.name), WINDOW).ctx("getTrackbarPos")?;
            *p = (pos.max(0) as usize).min(d.values.len() - 1);
        }
        if point != self.point {
            self.point = point;
            self.recompute()?;
            self.show()?;
        }
        Ok(())
    }

    fn switch_matcher(&mut self, algorithm: Algorithm) -> Result<(), DepthError> {
        let current = self.space.apply(&self.base, &self.point);
        self.space = Space::new(algorithm, self.frames[0].left.cols() as u32, &current);
        self.base = current;
        self.point = self
            .space
            .point_of(&self.space.apply(&self.base, &self.space.point_of(&self.base)));
        highgui::destroy_window(WINDOW).ctx("destroyWindow")?;
        highgui::wait_key(1).ctx("waitKey")?;
        open_window(self)?;
        self.recompute()?;
        self.show()
    }

    /// React to a key; false to quit.
    fn key(&mut self, c: char) -> Result<bool, DepthError> {
        match c {
            'q' | '\u{1b}' => return Ok(false),
            'n' | 'p' => {
                let n = self.frames.len();
                self.frame = if c == 'n' {
                    (self.frame + 1) % n
                } else {
                    (self.frame + n - 1) % n
                };
                self.recompute()?;
            }
            'm' => {
                let other = match self.space.algorithm {
                    Algorithm::Sgbm => Algorithm::Bm,
                    Algorithm::Bm => Algorithm::Sgbm,
                };
                highgui::set_trackbar_pos(MATCHER_BAR, WINDOW, i32::from(other == Algorithm::Bm))
                    .ctx("setTrackbarPos")?;
                return self.switch_matcher(other).map(|_| true);
            }
            's' => {
                let header = vec![format!(
                    "Set by hand in `stereo-depth tune` on {} ({:?}).",
                    self.current().name,
                    self.space.algorithm
                )];
                self.message = match write_tuned(&self.save_path, &self.params, &header) {
                    Ok(()) => format!("saved {}", self.save_path.display()),
                    Err(e) => format!("could not save: {e}"),
                };
            }
            'd' => self.show_depth = !self.show_depth,
            _ => return Ok(true),
        }
        self.show()?;
        Ok(true)
    }

    fn run_step(&mut self, step: &Step) -> Result<(), DepthError> {
        match step {
            Step::Set { name, value } => {
                let dim = self
                    .space
                    .dims
                    .iter()
                    .find(|d| short(d.name) == name.as_str() || d.name == name.as_str())
                    .ok_or_else(|| DepthError::input("script", format!("no trackbar named '{name}'")))?;
                highgui::set_trackbar_pos(short(dim.name), WINDOW, dim.index_of(*value) as i32)
                    .ctx("setTrackbarPos")?;
            }
            Step::Key(c) => {
                if !self.key(*c)? {
                    return Ok(());
                }
            }
            Step::Mouse { u, v } => {
                if let Ok(mut m) = self.mouse.lock() {
                    *m = (*u, *v);
                }
                self.show()?;
            }
            Step::Screenshot(path) => {
                self.read_trackbars()?;
                self.show()?;
                stereo_cv::io::write_image(path, &self.shown)?;
            }
            Step::Disparity(path) => {
                self.read_trackbars()?;
                let d = self
                    .disparity
                    .as_ref()
                    .ok_or_else(|| DepthError::input("script", "no disparity to write"))?;
                crate::output::write_disparity_pfm(path, d)?;
            }
            Step::Wait(ms) => {
                highgui::wait_key((*ms).max(1)).ctx("waitKey")?;
            }
        }
        Ok(())
    }
}

/// Where the coloured disparity sits in a screenshot of frames `width` x `height` px: its
/// top-left corner (for tests that compare the shown disparity).
pub fn disparity_origin(width: i32, height: i32) -> (i32, i32) {
    if 2 * width <= 1400 {
        (width, 0)
    } else {
        (0, height)
    }
}

fn bgr(m: &Mat) -> Result<Mat, DepthError> {
    if m.channels() == 3 {
        return m.try_clone().ctx("clone");
    }
    let mut out = Mat::default();
    imgproc::cvt_color_def(m, &mut out, imgproc::COLOR_GRAY2BGR).ctx("cvtColor GRAY2BGR")?;
    Ok(out)
}

fn copy_into(src: &Mat, dst: &mut Mat, at: Point) -> Result<(), DepthError> {
    let mut roi = Mat::roi_mut(dst, Rect::new(at.x, at.y, src.cols(), src.rows())).ctx("roi")?;
    src.copy_to(&mut roi).ctx("copyTo")?;
    Ok(())
}
