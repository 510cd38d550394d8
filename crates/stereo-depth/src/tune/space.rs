//! The space of parameter sets that `stereo-depth tune` explores, by hand (one trackbar per
//! dimension) and automatically (coordinate descent over the dimensions).
//!
//! A [`Dimension`] is one tunable quantity with a finite list of **legal values only**
//! (`num_disparities` in steps of 16, odd block sizes, ...): a trackbar position or a search
//! step is an index into that list, so no illegal value can be reached. Each dimension reads
//! its value from a [`DepthParams`] and writes it back; applying a whole [`Point`] to a base
//! set gives a complete, validated parameter set that `stereo-depth --params` reads.
//!
//! The SGBM penalties are searched per window area (`P1 = p1_per_area * channels *
//! block_size^2`, likewise `P2`), as OpenCV's documentation writes them, so that a change of
//! block size keeps the smoothness it had.

use crate::params::{Algorithm, BmPreFilter, ColorInput, DepthParams, SgbmMode};

/// One tunable quantity with its legal values.
#[derive(Debug, Clone)]
pub struct Dimension {
    /// Short name (trackbar label, progress output): the TOML key where there is one.
    pub name: &'static str,
    /// The legal values, in increasing order (enums and switches as 0, 1, ...).
    pub values: Vec<f64>,
    read: fn(&DepthParams) -> f64,
    write: fn(&mut DepthParams, f64),
    /// Whether the dimension has any effect in this parameter set (WLS sigma without WLS
    /// has none), so that the search does not spend evaluations on it.
    active: fn(&DepthParams) -> bool,
    label: fn(f64) -> String,
}

impl Dimension {
    /// The value of this dimension in `p`.
    pub fn read(&self, p: &DepthParams) -> f64 {
        (self.read)(p)
    }

    /// Set this dimension of `p` to `value`.
    pub fn write(&self, p: &mut DepthParams, value: f64) {
        (self.write)(p, value)
    }

    /// Whether changing this dimension changes anything in `p`.
    pub fn is_active(&self, p: &DepthParams) -> bool {
        (self.active)(p)
    }

    /// Human-readable value (`sgbm_3way`, `true`, `64`).
    pub fn label(&self, value: f64) -> String {
        (self.label)(value)
    }

    /// Index of `value` in [`Dimension::values`] (the nearest one).
    pub fn index_of(&self, value: f64) -> usize {
        let mut best = 0;
        for (i, v) in self.values.iter().enumerate() {
            if (v - value).abs() < (self.values[best] - value).abs() {
                best = i;
            }
        }
        best
    }
}

/// A point of the space: one index into [`Dimension::values`] per dimension.
pub type Point = Vec<usize>;

/// The dimensions of one matcher (SGBM or BM) and its post-processing.
#[derive(Debug, Clone)]
pub struct Space {
    pub algorithm: Algorithm,
    pub dims: Vec<Dimension>,
}

fn num(v: f64) -> String {
    if v.fract() == 0.0 {
        format!("{v:.0}")
    } else {
        format!("{v}")
    }
}

fn switch(v: f64) -> String {
    (v > 0.5).to_string()
}

fn always(_: &DepthParams) -> bool {
    true
}

fn list(values: &[f64]) -> Vec<f64> {
    values.to_vec()
}

fn penalty_area(p: &DepthParams) -> f64 {
    f64::from(p.channels() * p.matcher.block_size * p.matcher.block_size)
}

impl Space {
    /// The dimensions for `algorithm` on images `width_px` wide (the largest
    /// `num_disparities` offered leaves at least a quarter of the width to match in).
    /// `base` contributes its own value to each list when that value is legal but not listed,
    /// so that the search starts exactly at `base`.
    pub fn new(algorithm: Algorithm, width_px: u32, base: &DepthParams) -> Self {
        let max_nd = ((f64::from(width_px) * 0.75 / 16.0).floor() as i32 * 16).clamp(16, 256);
        let nd: Vec<f64> = (1..=max_nd / 16).map(|k| f64::from(k * 16)).collect();
        let mut dims = vec![Dimension {
            name: "matcher.num_disparities",
            values: nd,
            read: |p| f64::from(p.matcher.num_disparities),
            write: |p, v| p.matcher.num_disparities = v as i32,
            active: always,
            label: num,
        }];
        match algorithm {
            Algorithm::Sgbm => dims.extend(sgbm_dims()),
            Algorithm::Bm => dims.extend(bm_dims()),
        }
        dims.extend(post_dims());
        let mut start = base.clone();
        bm_rules(&mut start, algorithm);
        for d in &mut dims {
            let v = d.read(&start);
            if !d.values.iter().any(|x| (x - v).abs() < 1e-9) && v.is_finite() {
                let mut trial = start.clone();
                d.write(&mut trial, v);
                if trial.validate().is_ok() {
                    d.values.push(v);
                    d.values.sort_by(f64::total_cmp);
                }
            }
        }
        Space { algorithm, dims }
    }

    /// The point nearest to `p` (each dimension at the listed value nearest to `p`'s).
    pub fn point_of(&self, p: &DepthParams) -> Point {
        self.dims.iter().map(|d| d.index_of(d.read(p))).collect()
    }

    /// `base` with every dimension set from `point`, in the order of the dimensions (the
    /// block size before the penalties that scale with it). Not validated: see
    /// [`DepthParams::validate`].
    pub fn apply(&self, base: &DepthParams, point: &[usize]) -> DepthParams {
        let mut p = base.clone();
        bm_rules(&mut p, self.algorithm);
        for (d, &i) in self.dims.iter().zip(point) {
            d.write(&mut p, d.values[i.min(d.values.len() - 1)]);
        }
        p
    }

    /// `n` points drawn uniformly (each dimension independently) from a ChaCha8 generator
    /// seeded with `seed`, keeping only those that give a valid parameter set with `base`.
    pub fn random_points(&self, base: &DepthParams, n: usize, seed: u64) -> Vec<Point> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::with_capacity(n);
        // Invalid draws (P2 <= P1) are rare; the bound only guards against a space
        // without valid points.
        for _ in 0..n * 100 {
            if out.len() == n {
                break;
            }
            let pt: Point = self
                .dims
                .iter()
                .map(|d| rng.gen_range(0..d.values.len()))
                .collect();
            if self.apply(base, &pt).validate().is_ok() {
                out.push(pt);
            }
        }
        out
    }

    /// One line naming every dimension's value (`matcher.block_size=5 ...`).
    pub fn describe(&self, point: &[usize]) -> String {
        self.dims
            .iter()
            .zip(point)
            .map(|(d, &i)| format!("{}={}", short(d.name), d.label(d.values[i])))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

/// Make `p` a set for `algorithm`: BM takes grey images, and its `disp12_max_diff` stays
/// off (-1): OpenCV 4.6's StereoBM reads uninitialised memory in that check, so the same
/// parameters give a few different pixels from one run to the next, and neither a search
/// nor a saved set could be trusted to reproduce.
fn bm_rules(p: &mut DepthParams, algorithm: Algorithm) {
    p.matcher.algorithm = algorithm;
    if algorithm == Algorithm::Bm {
        p.prefilter.color = ColorInput::Grey;
        p.matcher.disp12_max_diff = -1;
    }
}

/// The key without its table (`block_size` for `matcher.block_size`).
pub fn short(name: &str) -> &str {
    name.rsplit('.').next().unwrap_or(name)
}

fn sgbm_dims() -> Vec<Dimension> {
    vec![
        Dimension {
            name: "matcher.block_size",
            values: list(&[1.0, 3.0, 5.0, 7.0, 9.0, 11.0]),
            read: |p| f64::from(p.matcher.block_size),
            write: |p, v| p.matcher.block_size = v as i32,
            active: always,
            label: num,
        },
        Dimension {
            name: "p1_per_area",
            values: list(&[1.0, 2.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0]),
            read: |p| f64::from(p.penalties().0) / penalty_area(p),
            write: |p, v| p.matcher.p1 = Some((v * penalty_area(p)).round() as i32),
            active: always,
            label: num,
        },
        Dimension {
            name: "p2_per_area",
            values: list(&[4.0, 8.0, 12.0, 16.0, 24.0, 32.0, 48.0, 64.0, 96.0, 128.0]),
            read: |p| f64::from(p.penalties().1) / penalty_area(p),
            write: |p, v| p.matcher.p2 = Some((v * penalty_area(p)).round() as i32),
            active: always,
            label: num,
        },
        Dimension {
            name: "matcher.uniqueness_ratio",
            values: list(&[0.0, 1.0, 3.0, 5.0, 7.0, 10.0, 15.0, 20.0]),
            read: |p| f64::from(p.matcher.uniqueness_ratio),
            write: |p, v| p.matcher.uniqueness_ratio = v as i32,
            active: always,
            label: num,
        },
        Dimension {
            name: "matcher.pre_filter_cap",
            values: list(&[5.0, 10.0, 15.0, 23.0, 31.0, 47.0, 63.0]),
            read: |p| f64::from(p.matcher.pre_filter_cap),
            write: |p, v| p.matcher.pre_filter_cap = v as i32,
            active: always,
            label: num,
        },
        speckle_window(),
        speckle_range(),
        disp12(),
        Dimension {
            name: "matcher.mode",
            values: list(&[0.0, 1.0, 2.0]),
            read: |p| match p.matcher.mode {
                SgbmMode::Sgbm3way => 0.0,
                SgbmMode::Sgbm => 1.0,
                SgbmMode::Hh4 => 2.0,
                SgbmMode::Hh => 3.0,
            },
            write: |p, v| {
                p.matcher.mode = match v as i32 {
                    0 => SgbmMode::Sgbm3way,
                    1 => SgbmMode::Sgbm,
                    2 => SgbmMode::Hh4,
                    _ => SgbmMode::Hh,
                }
            },
            active: always,
            label: |v| {
                match v as i32 {
                    0 => "sgbm_3way",
                    1 => "sgbm",
                    2 => "hh4",
                    _ => "hh",
                }
                .to_owned()
            },
        },
        Dimension {
            name: "prefilter.color",
            values: list(&[0.0, 1.0]),
            read: |p| match p.prefilter.color {
                ColorInput::Grey => 0.0,
                ColorInput::Color => 1.0,
            },
            write: |p, v| {
                p.prefilter.color = if v > 0.5 {
                    ColorInput::Color
                } else {
                    ColorInput::Grey
                }
            },
            active: always,
            label: |v| if v > 0.5 { "color" } else { "grey" }.to_owned(),
        },
    ]
}

fn speckle_window() -> Dimension {
    Dimension {
        name: "matcher.speckle_window_size",
        values: list(&[0.0, 25.0, 50.0, 100.0, 150.0, 200.0, 300.0]),
        read: |p| f64::from(p.matcher.speckle_window_size),
        write: |p, v| p.matcher.speckle_window_size = v as i32,
        active: always,
        label: num,
    }
}

fn speckle_range() -> Dimension {
    Dimension {
        name: "matcher.speckle_range",
        values: list(&[1.0, 2.0, 4.0, 8.0]),
        read: |p| f64::from(p.matcher.speckle_range),
        write: |p, v| p.matcher.speckle_range = v as i32,
        active: |p| p.matcher.speckle_window_size > 0,
        label: num,
    }
}

fn disp12() -> Dimension {
    Dimension {
        name: "matcher.disp12_max_diff",
        values: list(&[-1.0, 0.0, 1.0, 2.0, 4.0]),
        read: |p| f64::from(p.matcher.disp12_max_diff),
        write: |p, v| p.matcher.disp12_max_diff = v as i32,
        active: always,
        label: num,
    }
}

fn bm_dims() -> Vec<Dimension> {
    vec![
        Dimension {
            name: "matcher.block_size",
            values: list(&[5.0, 7.0, 9.0, 11.0, 13.0, 15.0, 17.0, 19.0, 21.0, 25.0, 31.0]),
            read: |p| f64::from(p.matcher.block_size),
            write: |p, v| p.matcher.block_size = v as i32,
            active: always,
            label: num,
        },
        Dimension {
            name: "matcher.uniqueness_ratio",
            values: list(&[0.0, 1.0, 3.0, 5.0, 7.0, 10.0, 15.0, 20.0]),
            read: |p| f64::from(p.matcher.uniqueness_ratio),
            write: |p, v| p.matcher.uniqueness_ratio = v as i32,
            active: always,
            label: num,
        },
        Dimension {
            name: "matcher.pre_filter_cap",
            values: list(&[5.0, 10.0, 15.0, 23.0, 31.0, 47.0, 63.0]),
            read: |p| f64::from(p.matcher.pre_filter_cap),
            write: |p, v| p.matcher.pre_filter_cap = v as i32,
            active: always,
            label: num,
        },
        speckle_window(),
        speckle_range(),
        Dimension {
            name: "matcher.bm_pre_filter_type",
            values: list(&[0.0, 1.0]),
            read: |p| match p.matcher.bm_pre_filter_type {
                BmPreFilter::NormalizedResponse => 0.0,
                BmPreFilter::Xsobel => 1.0,
            },
            write: |p, v| {
                p.matcher.bm_pre_filter_type = if v > 0.5 {
                    BmPreFilter::Xsobel
                } else {
                    BmPreFilter::NormalizedResponse
                }
            },
            active: always,
            label: |v| if v > 0.5 { "xsobel" } else { "normalized_response" }.to_owned(),
        },
        Dimension {
            name: "matcher.bm_pre_filter_size",
            values: list(&[5.0, 7.0, 9.0, 13.0, 17.0, 21.0]),
            read: |p| f64::from(p.matcher.bm_pre_filter_size),
            write: |p, v| p.matcher.bm_pre_filter_size = v as i32,
            active: |p| p.matcher.bm_pre_filter_type == BmPreFilter::NormalizedResponse,
            label: num,
        },
        Dimension {
            name: "matcher.bm_texture_threshold",
            values: list(&[0.0, 5.0, 10.0, 20.0, 40.0]),
            read: |p| f64::from(p.matcher.bm_texture_threshold),
            write: |p, v| p.matcher.bm_texture_threshold = v as i32,
            active: always,
            label: num,
        },
    ]
}

fn post_dims() -> Vec<Dimension> {
    vec![
        Dimension {
            name: "prefilter.pad_left",
            values: list(&[0.0, 1.0]),
            read: |p| f64::from(u8::from(p.prefilter.pad_left)),
            write: |p, v| p.prefilter.pad_left = v > 0.5,
            active: always,
            label: switch,
        },
        Dimension {
            name: "prefilter.bilateral_diameter",
            values: list(&[0.0, 5.0, 9.0]),
            read: |p| f64::from(p.prefilter.bilateral_diameter),
            write: |p, v| p.prefilter.bilateral_diameter = v as i32,
            active: always,
            label: num,
        },
        Dimension {
            name: "post.lr_check",
            values: list(&[0.0, 1.0]),
            read: |p| f64::from(u8::from(p.post.lr_check)),
            write: |p, v| p.post.lr_check = v > 0.5,
            active: |p| !p.post.wls,
            label: switch,
        },
        Dimension {
            name: "post.lr_max_diff_px",
            values: list(&[0.5, 1.0, 2.0, 4.0]),
            read: |p| p.post.lr_max_diff_px,
            write: |p, v| p.post.lr_max_diff_px = v,
            active: |p| p.post.lr_check && !p.post.wls,
            label: num,
        },
        Dimension {
            name: "post.wls",
            values: list(&[0.0, 1.0]),
            read: |p| f64::from(u8::from(p.post.wls)),
            write: |p, v| p.post.wls = v > 0.5,
            active: always,
            label: switch,
        },
        Dimension {
            name: "post.wls_lambda",
            values: list(&[500.0, 1000.0, 2000.0, 4000.0, 8000.0, 16000.0, 32000.0]),
            read: |p| p.post.wls_lambda,
            write: |p, v| p.post.wls_lambda = v,
            active: |p| p.post.wls,
            label: num,
        },
        Dimension {
            name: "post.wls_sigma_color",
            values: list(&[0.5, 0.8, 1.0, 1.5, 2.0, 3.0]),
            read: |p| p.post.wls_sigma_color,
            write: |p, v| p.post.wls_sigma_color = v,
            active: |p| p.post.wls,
            label: num,
        },
        Dimension {
            name: "post.plane_fill",
            values: list(&[0.0, 1.0]),
            read: |p| f64::from(u8::from(p.post.plane_fill)),
            write: |p, v| p.post.plane_fill = v > 0.5,
            active: always,
            label: switch,
        },
        Dimension {
            name: "post.plane_fill_segment_k",
            values: list(&[50.0, 100.0, 200.0, 400.0]),
            read: |p| p.post.plane_fill_segment_k,
            write: |p, v| p.post.plane_fill_segment_k = v,
            active: |p| p.post.plane_fill,
            label: num,
        },
        Dimension {
            name: "post.plane_fill_inlier_px",
            values: list(&[0.5, 1.0, 2.0]),
            read: |p| p.post.plane_fill_inlier_px,
            write: |p, v| p.post.plane_fill_inlier_px = v,
            active: |p| p.post.plane_fill,
            label: num,
        },
        Dimension {
            name: "post.fill_holes",
            values: list(&[0.0, 1.0]),
            read: |p| f64::from(u8::from(p.post.fill_holes)),
            write: |p, v| p.post.fill_holes = v > 0.5,
            active: always,
            label: switch,
        },
        Dimension {
            name: "post.fill_interpolate_max_step_px",
            values: list(&[0.0, 1.0, 2.0, 4.0, 8.0]),
            read: |p| p.post.fill_interpolate_max_step_px,
            write: |p, v| p.post.fill_interpolate_max_step_px = v,
            active: |p| p.post.fill_holes,
            label: num,
        },
        Dimension {
            name: "post.median_size",
            values: list(&[0.0, 3.0, 5.0]),
            read: |p| f64::from(p.post.median_size),
            write: |p, v| p.post.median_size = v as i32,
            active: always,
            label: num,
        },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_point_of_the_lists_is_legal() {
        let base = DepthParams::preset("plain-sgbm").unwrap_or_else(|e| panic!("{e}"));
        for algorithm in [Algorithm::Sgbm, Algorithm::Bm] {
            let space = Space::new(algorithm, 450, &base);
            let start = space.point_of(&space.apply(&base, &space.point_of(&base)));
            for (k, d) in space.dims.iter().enumerate() {
                for i in 0..d.values.len() {
                    let mut pt = start.clone();
                    pt[k] = i;
                    let p = space.apply(&base, &pt);
                    // The only rule a single dimension can break: P2 > P1.
                    if let Err(e) = p.validate() {
                        assert!(e.to_string().contains("matcher.p2"), "{}: {e}", d.name);
                    }
                    assert_eq!(space.point_of(&p)[k], i, "{} does not read back", d.name);
                }
            }
            assert!(space.dims[0].values.iter().all(|v| *v as i32 % 16 == 0));
        }
    }

    #[test]
    fn the_base_set_is_a_point_of_its_space() {
        for name in crate::params::preset_names() {
            let base = DepthParams::preset(name).unwrap_or_else(|e| panic!("{e}"));
            let space = Space::new(base.matcher.algorithm, 1241, &base);
            let back = space.apply(&base, &space.point_of(&base));
            assert_eq!(
                back.matcher.num_disparities, base.matcher.num_disparities,
                "{name}"
            );
            assert_eq!(back.penalties(), base.penalties(), "{name}");
            assert_eq!(back.post, base.post, "{name}");
        }
    }
}
