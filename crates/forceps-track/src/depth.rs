//! From a tip disparity to millimetres, and the rectification of the views.
//!
//! - With a calibration (`--calib`): the views are rectified first (unless the calibration
//!   says they already are: identity rotations, no distortion, rectified intrinsics equal
//!   to the cameras'), and `(X, Y, Z)` come from `Q * [u, v, d, 1]` in the rectified left
//!   camera frame, mm.
//! - With `--focal-px F --baseline-mm B`: `Z = F * B / d`, and `X = (u - cx) * Z / F`,
//!   `Y = (v - cy) * Z / F` with the principal point assumed at the view's centre.
//! - With neither: depth is relative (only the disparity is reported; `1 / d` is
//!   proportional to depth), and the CSV and summary say so.

use std::borrow::Cow;

use camera_model::nalgebra::{Point2, Point3};
use camera_model::{Calibration, ImageSize, Rectification};
use opencv::core::{Mat, Rect};
use opencv::prelude::*;

use crate::error::{cv, TrackError};

/// How disparities become 3D points.
#[derive(Debug, Clone)]
pub enum DepthModel {
    Calibrated {
        rectification: Box<Rectification>,
    },
    FocalBaseline {
        focal_px: f64,
        baseline_mm: f64,
        cx_px: f64,
        cy_px: f64,
    },
    Relative,
}

impl DepthModel {
    /// Focal length and baseline; principal point at the centre of a `view` sized image.
    pub fn focal_baseline(focal_px: f64, baseline_mm: f64, view: ImageSize) -> Result<Self, TrackError> {
        if !(focal_px.is_finite() && focal_px > 0.0) {
            return Err(TrackError::invalid(
                "--focal-px",
                format!("must be a positive number of pixels, got {focal_px}"),
            ));
        }
        if !(baseline_mm.is_finite() && baseline_mm > 0.0) {
            return Err(TrackError::invalid(
                "--baseline-mm",
                format!("must be a positive length in mm, got {baseline_mm}"),
            ));
        }
        Ok(DepthModel::FocalBaseline {
            focal_px,
            baseline_mm,
            cx_px: (f64::from(view.width) - 1.0) / 2.0,
            cy_px: (f64::from(view.height) - 1.0) / 2.0,
        })
    }

    pub fn is_metric(&self) -> bool {
        !matches!(self, DepthModel::Relative)
    }

    /// One line for the CSV header and the summary.
    pub fn describe(&self) -> String {
        match self {
            DepthModel::Calibrated { rectification: r } => format!(
                "depth in mm from the calibration (Q of the rectified pair: focal {:.2} px, baseline {:.3} mm); X, Y, Z in the rectified left camera frame",
                r.focal_px(),
                r.baseline_mm()
            ),
            DepthModel::FocalBaseline { focal_px, baseline_mm, .. } => format!(
                "depth in mm = {focal_px} px * {baseline_mm} mm / disparity; X, Y with the principal point assumed at the view centre"
            ),
            DepthModel::Relative => "depth is RELATIVE: no calibration and no focal length/baseline were given, so only the disparity is reported (depth is proportional to 1/disparity); depth_mm, x_mm, y_mm, z_mm are empty".into(),
        }
    }

    /// The 3D point (mm) of view pixel `(u, v)` with disparity `d` px; `None` when relative
    /// or the disparity gives no finite point.
    pub fn point_mm(&self, u: f64, v: f64, d: f64) -> Option<Point3<f64>> {
        if !(d.is_finite() && d > 0.0) {
            return None;
        }
        let p = match self {
            DepthModel::Calibrated { rectification } => rectification.reproject(Point2::new(u, v), d)?,
            DepthModel::FocalBaseline {
                focal_px,
                baseline_mm,
                cx_px,
                cy_px,
            } => {
                let z = camera_model::depth_mm_from_disparity(*focal_px, *baseline_mm, d, 0.0)?;
                Point3::new((u - cx_px) * z / focal_px, (v - cy_px) * z / focal_px, z)
            }
            DepthModel::Relative => return None,
        };
        (p.x.is_finite() && p.y.is_finite() && p.z.is_finite() && p.z > 0.0).then_some(p)
    }
}

/// Rectifies the views (the toolkit's [`stereo_cv::rectify::Rectifier`]), or passes them
/// through when there is no calibration or it already describes a rectified pair.
#[derive(Debug)]
pub struct Rectifier {
    mode: Mode,
}

// One per run: the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
enum Mode {
    /// No calibration and no alignment check: the views pass through.
    Identity,
    /// A calibration's rectification (a pass-through when it describes a rectified pair).
    Calibrated(stereo_cv::rectify::Rectifier),
    /// No calibration: what the alignment check of the first frame found and, when the rows
    /// disagreed, the rectification estimated from the views.
    Estimated {
        check: stereo_cv::uncalibrated::Estimate,
        maps: Option<stereo_cv::rectify::RectifyMaps>,
    },
}

/// Rows of the left and right views that disagree by more than this (median over feature
/// matches) are not aligned: the usual bar for a good rectification.
pub const ROW_TOLERANCE_PX: f64 = 1.0;

impl Rectifier {
    pub fn identity() -> Self {
        Self { mode: Mode::Identity }
    }

    /// No calibration: measure the row alignment of `left`/`right` (raw views of the first
    /// frame) and rectify by homographies estimated from them when rows disagree by more than
    /// [`ROW_TOLERANCE_PX`]; views that are not aligned and cannot be rectified are an error.
    pub fn estimated_from(left: &Mat, right: &Mat, what: &str) -> Result<Self, TrackError> {
        let check =
            stereo_cv::uncalibrated::estimate(&[(left, right)], ROW_TOLERANCE_PX).map_err(|e| match e {
                stereo_cv::CvError::Invalid(m) => TrackError::invalid(what, m),
                other => other.into(),
            })?;
        let maps = check.maps(stereo_cv::mat::mat_size(left))?;
        Ok(Self {
            mode: Mode::Estimated { check, maps },
        })
    }

    /// What the alignment check found, for the summary (`None` with a calibration, or when
    /// the check was turned off).
    pub fn estimate(&self) -> Option<&stereo_cv::uncalibrated::Estimate> {
        match &self.mode {
            Mode::Estimated { check, .. } => Some(check),
            _ => None,
        }
    }

    /// The rectifier and the depth model of a calibration for views of size `view`; `what`
    /// names the calibration in errors (its size, a vertical rig, a zero baseline).
    pub fn from_calibration(
        cal: &Calibration,
        view: ImageSize,
        what: &str,
    ) -> Result<(Self, DepthModel), TrackError> {
        let inner = stereo_cv::rectify::Rectifier::new(cal, view).map_err(|e| match e {
            stereo_cv::CvError::Invalid(m) => TrackError::invalid(what, m),
            other => other.into(),
        })?;
        let model = DepthModel::Calibrated {
            rectification: Box::new(inner.rectification().clone()),
        };
        Ok((
            Self {
                mode: Mode::Calibrated(inner),
            },
            model,
        ))
    }

    /// True when images are remapped (a calibration not of a rectified pair, or an estimated
    /// rectification).
    pub fn remaps(&self) -> bool {
        match &self.mode {
            Mode::Identity => false,
            Mode::Calibrated(r) => r.remaps(),
            Mode::Estimated { maps, .. } => maps.is_some(),
        }
    }

    /// The rectified left view.
    pub fn left<'a>(&self, raw: &'a Mat) -> Result<Cow<'a, Mat>, TrackError> {
        match &self.mode {
            Mode::Calibrated(r) => Ok(r.left(raw)?),
            // The similarity of the right view alone leaves the left as it is: no remap.
            Mode::Estimated { check, maps: Some(m) } if check.moves_left() => {
                Ok(Cow::Owned(m.rectify_left(raw)?))
            }
            _ => Ok(Cow::Borrowed(raw)),
        }
    }

    /// Only the `rect` part of the rectified right view (remapping just those pixels).
    pub fn right_part(&self, raw: &Mat, rect: Rect) -> Result<Mat, TrackError> {
        match &self.mode {
            Mode::Calibrated(r) => Ok(r.right_part(raw, rect)?),
            Mode::Estimated { maps: Some(m), .. } => Ok(m.rectify_right_part(raw, rect)?),
            _ => cv(Mat::roi(raw, rect).and_then(|m| m.try_clone()), || {
                format!("right strip {rect:?}")
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use camera_model::nalgebra::{Matrix3, Vector3};
    use camera_model::{CameraModel, Distortion, Intrinsics, StereoRig};
    use opencv::core::{Scalar, CV_8UC3};
    use opencv::imgproc;

    fn rig(angle_rad: f64, k1: f64, ty_mm: f64) -> StereoRig {
        let size = ImageSize {
            width: 320,
            height: 240,
        };
        let k = Intrinsics::new(300.0, 300.0, 159.5, 119.5).unwrap();
        let d = Distortion::new(vec![k1, 0.0, 0.0, 0.0, 0.0]).unwrap();
        let cam = CameraModel::new(size, k, d);
        let (c, s) = (angle_rad.cos(), angle_rad.sin());
        StereoRig {
            left: cam.clone(),
            right: cam,
            r_right_left: Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c),
            t_right_left_mm: Vector3::new(-5.0, ty_mm, 0.0),
        }
    }

    #[test]
    fn remapping_only_the_strip_equals_the_strip_of_the_full_remap() {
        let cal = Calibration {
            rig: rig(0.02, -0.1, 0.1),
            rectification: None,
        };
        let view = ImageSize {
            width: 320,
            height: 240,
        };
        let (r, model) = Rectifier::from_calibration(&cal, view, "test").unwrap();
        assert!(r.remaps());
        assert!(model.is_metric());
        let mut raw = Mat::new_rows_cols_with_default(240, 320, CV_8UC3, Scalar::all(0.0)).unwrap();
        for i in 0..40 {
            let p = opencv::core::Point::new(37 * i % 320, 53 * i % 240);
            let c = Scalar::new(f64::from(i * 6), f64::from(255 - i * 6), 128.0, 0.0);
            imgproc::circle(&mut raw, p, 12, c, -1, imgproc::LINE_8, 0).unwrap();
        }
        let rect = Rect::new(40, 100, 150, 50);
        let part = r.right_part(&raw, rect).unwrap();
        let Mode::Calibrated(inner) = &r.mode else {
            panic!("a calibration gives a calibrated rectifier");
        };
        let full = inner.right(&raw).unwrap().into_owned();
        let full_part = Mat::roi(&full, rect).unwrap().try_clone().unwrap();
        let mut diff = Mat::default();
        opencv::core::absdiff(&part, &full_part, &mut diff).unwrap();
        let max = diff.data_bytes().unwrap().iter().copied().max().unwrap();
        assert_eq!(max, 0, "strip remap differs from the full remap");
    }

    #[test]
    fn a_rectified_calibration_is_not_remapped() {
        let cal = Calibration {
            rig: rig(0.0, 0.0, 0.0),
            rectification: None,
        };
        let (r, model) = Rectifier::from_calibration(
            &cal,
            ImageSize {
                width: 320,
                height: 240,
            },
            "test",
        )
        .unwrap();
        assert!(!r.remaps());
        // Q gives Z = f B / d.
        let p = model.point_mm(159.5, 119.5, 30.0).unwrap();
        assert!((p.z - 300.0 * cal.rig.baseline_mm() / 30.0).abs() < 1e-6, "{p:?}");
        assert!(Rectifier::from_calibration(
            &cal,
            ImageSize {
                width: 640,
                height: 480
            },
            "calib.toml"
        )
        .is_err());
    }

    #[test]
    fn known_disparity_gives_known_depth() {
        const TOL_MM: f64 = 1e-9;
        let view = ImageSize {
            width: 1200,
            height: 750,
        };
        let m = DepthModel::focal_baseline(1000.0, 5.0, view).unwrap();
        let p = m.point_mm(599.5, 374.5, 40.0).unwrap();
        assert!((p.z - 125.0).abs() < TOL_MM && p.x.abs() < TOL_MM && p.y.abs() < TOL_MM);
        let p = m.point_mm(699.5, 374.5, 40.0).unwrap();
        assert!((p.x - 12.5).abs() < TOL_MM);
        assert!(m.point_mm(10.0, 10.0, 0.0).is_none());
        assert!(m.point_mm(10.0, 10.0, f64::NAN).is_none());
        assert!(DepthModel::Relative.point_mm(10.0, 10.0, 40.0).is_none());
    }

    #[test]
    fn non_positive_focal_or_baseline_is_refused() {
        let view = ImageSize {
            width: 10,
            height: 10,
        };
        assert!(DepthModel::focal_baseline(0.0, 5.0, view).is_err());
        assert!(DepthModel::focal_baseline(100.0, -1.0, view).is_err());
    }
}
