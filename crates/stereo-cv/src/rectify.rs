//! OpenCV's `stereoRectify` and rectification maps for a [`StereoRig`], and the one
//! "calibration + image size -> rectification maps, Q, focal length, baseline" step of the
//! toolkit: [`Rectifier::new`], where the checks live (the images have the calibration's
//! size, the rig is horizontal, the baseline is not zero).

use std::borrow::Cow;

use camera_model::{Calibration, ImageSize, PixelRect, Rectification, StereoRig};
use nalgebra::{Matrix3, Matrix3x4, Matrix4};
use opencv::calib3d;
use opencv::core::{Mat, Rect, Size, ToInputArray, CV_32FC1};
use opencv::imgproc;
use opencv::prelude::*;

use crate::error::{CvContext, CvError};
use crate::mat::{row_to_mat, to_mat, to_smatrix};

/// The calibration with its rectification: as it is when it has one, else with OpenCV's
/// `stereoRectify(alpha = 0)` (what the OpenCV and ROS exports need, as they store one).
pub fn with_rectification(calib: &Calibration) -> Result<Calibration, CvError> {
    let mut out = calib.clone();
    if out.rectification.is_none() {
        out.rectification = Some(stereo_rectify(&calib.rig, 0.0)?);
    }
    Ok(out)
}

/// Rectify a rig with OpenCV (`CALIB_ZERO_DISPARITY`). `alpha` as in OpenCV: 0 keeps only
/// valid pixels, 1 keeps every source pixel, -1 lets OpenCV choose.
pub fn stereo_rectify(rig: &StereoRig, alpha: f64) -> Result<Rectification, CvError> {
    check_rig(rig)?;
    let size = Size::new(rig.left.size.width as i32, rig.left.size.height as i32);
    let k1 = to_mat(&rig.left.intrinsics.matrix())?;
    let k2 = to_mat(&rig.right.intrinsics.matrix())?;
    let d1 = row_to_mat(rig.left.distortion.coeffs())?;
    let d2 = row_to_mat(rig.right.distortion.coeffs())?;
    let r = to_mat(&rig.r_right_left)?;
    let t = to_mat(&rig.t_right_left_mm)?;
    let (mut r1, mut r2, mut p1, mut p2, mut q) = (
        Mat::default(),
        Mat::default(),
        Mat::default(),
        Mat::default(),
        Mat::default(),
    );
    let (mut roi1, mut roi2) = (Rect::default(), Rect::default());
    calib3d::stereo_rectify(
        &k1,
        &d1,
        &k2,
        &d2,
        size,
        &r,
        &t,
        &mut r1,
        &mut r2,
        &mut p1,
        &mut p2,
        &mut q,
        calib3d::CALIB_ZERO_DISPARITY,
        alpha,
        size,
        Some(&mut roi1),
        Some(&mut roi2),
    )
    .cv_context(|| "stereoRectify".into())?;
    let r_rect_left: Matrix3<f64> = to_smatrix(&r1)?;
    let r_rect_right: Matrix3<f64> = to_smatrix(&r2)?;
    let p_left: Matrix3x4<f64> = to_smatrix(&p1)?;
    let p_right: Matrix3x4<f64> = to_smatrix(&p2)?;
    let q: Matrix4<f64> = to_smatrix(&q)?;
    Ok(Rectification {
        size: rig.left.size,
        r_rect_left,
        r_rect_right,
        p_left,
        p_right,
        q,
        valid_left: PixelRect::new(roi1.x, roi1.y, roi1.width, roi1.height),
        valid_right: PixelRect::new(roi2.x, roi2.y, roi2.width, roi2.height),
    })
}

/// What `stereoRectify` would otherwise assert on (`nt > 0.0`) or turn into NaN maps: the
/// rig's translation must be finite and non-zero, the rotation and camera matrices finite,
/// the focal lengths positive.
fn check_rig(rig: &StereoRig) -> Result<(), CvError> {
    let t = &rig.t_right_left_mm;
    if !t.iter().all(|x| x.is_finite()) {
        return Err(invalid(format!(
            "the calibration's translation right-from-left is [{}, {}, {}] mm: every entry must be a finite number",
            t.x, t.y, t.z
        )));
    }
    if t.norm() <= 0.0 {
        return Err(invalid(
            "the calibration's baseline is 0 mm (translation right-from-left is zero): the two cameras must be apart"
                .into(),
        ));
    }
    if !rig.r_right_left.iter().all(|x| x.is_finite()) {
        return Err(invalid(
            "the calibration's rotation right-from-left has a non-finite entry".into(),
        ));
    }
    for (side, cam) in [("left", &rig.left), ("right", &rig.right)] {
        let k = cam.intrinsics.matrix();
        if !(k.iter().all(|x| x.is_finite()) && k[(0, 0)] > 0.0 && k[(1, 1)] > 0.0) {
            return Err(invalid(format!(
                "the {side} camera's focal lengths are fx {} px, fy {} px: they must be positive finite numbers",
                k[(0, 0)],
                k[(1, 1)]
            )));
        }
        if !cam.distortion.coeffs().iter().all(|x| x.is_finite()) {
            return Err(invalid(format!(
                "the {side} camera's distortion has a non-finite coefficient"
            )));
        }
    }
    Ok(())
}

/// Pixel maps that turn raw left/right images into rectified ones (`CV_32FC1` x/y maps).
#[derive(Debug)]
pub struct RectifyMaps {
    pub left_x: Mat,
    pub left_y: Mat,
    pub right_x: Mat,
    pub right_y: Mat,
    pub size: ImageSize,
}

impl RectifyMaps {
    /// Build the maps with `initUndistortRectifyMap`.
    pub fn new(rig: &StereoRig, rect: &Rectification) -> Result<Self, CvError> {
        let size = Size::new(rect.size.width as i32, rect.size.height as i32);
        let one = |cam: &camera_model::CameraModel,
                   r: &Matrix3<f64>,
                   p: &Matrix3x4<f64>|
         -> Result<(Mat, Mat), CvError> {
            let (mut mx, mut my) = (Mat::default(), Mat::default());
            calib3d::init_undistort_rectify_map(
                &to_mat(&cam.intrinsics.matrix())?,
                &row_to_mat(cam.distortion.coeffs())?,
                &to_mat(r)?,
                &to_mat(p)?,
                size,
                CV_32FC1,
                &mut mx,
                &mut my,
            )
            .cv_context(|| "initUndistortRectifyMap".into())?;
            Ok((mx, my))
        };
        let (left_x, left_y) = one(&rig.left, &rect.r_rect_left, &rect.p_left)?;
        let (right_x, right_y) = one(&rig.right, &rect.r_rect_right, &rect.p_right)?;
        Ok(Self {
            left_x,
            left_y,
            right_x,
            right_y,
            size: rect.size,
        })
    }

    /// Rectify a raw left image (bilinear).
    pub fn rectify_left(&self, image: &Mat) -> Result<Mat, CvError> {
        remap(image, &self.left_x, &self.left_y)
    }

    /// Rectify a raw right image (bilinear).
    pub fn rectify_right(&self, image: &Mat) -> Result<Mat, CvError> {
        remap(image, &self.right_x, &self.right_y)
    }

    /// Only the `rect` part of the rectified right image, remapping just those pixels (equal
    /// to the same part of [`RectifyMaps::rectify_right`]).
    pub fn rectify_right_part(&self, image: &Mat, rect: Rect) -> Result<Mat, CvError> {
        let mx = Mat::roi(&self.right_x, rect).cv_context(|| format!("right map x {rect:?}"))?;
        let my = Mat::roi(&self.right_y, rect).cv_context(|| format!("right map y {rect:?}"))?;
        remap(image, &mx, &my)
    }
}

fn remap(image: &Mat, mx: &impl ToInputArray, my: &impl ToInputArray) -> Result<Mat, CvError> {
    let mut out = Mat::default();
    imgproc::remap(
        image,
        &mut out,
        mx,
        my,
        imgproc::INTER_LINEAR,
        opencv::core::BORDER_CONSTANT,
        Default::default(),
    )
    .cv_context(|| "remap".into())?;
    Ok(out)
}

/// Why a calibration cannot rectify images: each names the sizes or values that disagree.
fn invalid(message: String) -> CvError {
    CvError::Invalid(message)
}

/// The rectification of one calibration for images of one size: the maps (unless the
/// calibration already describes a rectified pair), `Q`, the rectified focal length and
/// baseline. Built once per run by every tool through [`Rectifier::new`].
#[derive(Debug)]
pub struct Rectifier {
    rectification: Rectification,
    maps: Option<RectifyMaps>,
    size: ImageSize,
}

impl Rectifier {
    /// Rectify `calib` for raw images of `size` (both views): the calibration's own
    /// rectification when it has one, else OpenCV's `stereoRectify` with `alpha` 0 (only
    /// valid pixels). See [`Rectifier::with_alpha`] for the checks.
    pub fn new(calib: &Calibration, size: ImageSize) -> Result<Self, CvError> {
        Self::with_alpha(calib, size, 0.0)
    }

    /// As [`Rectifier::new`], with OpenCV's `alpha` for the `stereoRectify` fallback (0 keeps
    /// only valid pixels, 1 every source pixel, -1 lets OpenCV choose). Refused, with the
    /// reason: images of another size than the calibration's (either camera), a vertical rig
    /// (the matchers of the toolkit search along rows), a zero or non-finite baseline or
    /// focal length.
    pub fn with_alpha(calib: &Calibration, size: ImageSize, alpha: f64) -> Result<Self, CvError> {
        let (ls, rs) = (calib.rig.left.size, calib.rig.right.size);
        if ls != size || rs != size {
            let cams = if ls == rs {
                format!("{ls}")
            } else {
                format!("{ls} (left) and {rs} (right)")
            };
            return Err(invalid(format!(
                "the calibration is for {cams} images but the images are {size}"
            )));
        }
        check_rig(&calib.rig)?;
        let rectification = match &calib.rectification {
            Some(r) => r.clone(),
            None => stereo_rectify(&calib.rig, alpha)?,
        };
        if rectification.is_vertical() {
            return Err(invalid(
                "the calibration describes a vertical rig (cameras above each other); only horizontal pairs are matched"
                    .into(),
            ));
        }
        let (focal_px, baseline_mm) = (rectification.focal_px(), rectification.baseline_mm());
        if !(baseline_mm.is_finite() && baseline_mm > 0.0) {
            return Err(invalid(format!(
                "the calibration's rectified baseline is {baseline_mm} mm: the two cameras must be apart"
            )));
        }
        if !(focal_px.is_finite() && focal_px > 0.0) {
            return Err(invalid(format!(
                "the calibration's rectified focal length is {focal_px} px: it must be positive"
            )));
        }
        let maps = if is_rectified_pair(calib, &rectification) {
            None
        } else {
            Some(RectifyMaps::new(&calib.rig, &rectification)?)
        };
        Ok(Self {
            rectification,
            maps,
            size,
        })
    }

    /// The rectification (`R1 R2 P1 P2 Q`, valid regions).
    pub fn rectification(&self) -> &Rectification {
        &self.rectification
    }

    /// `Q`: `(u, v, d, 1)` of the rectified left image to homogeneous 3D (mm) in the
    /// rectified left camera frame.
    pub fn q(&self) -> &Matrix4<f64> {
        &self.rectification.q
    }

    /// Focal length of the rectified cameras, px.
    pub fn focal_px(&self) -> f64 {
        self.rectification.focal_px()
    }

    /// Baseline of the rectified pair, mm (positive).
    pub fn baseline_mm(&self) -> f64 {
        self.rectification.baseline_mm()
    }

    /// Size of the raw and rectified images.
    pub fn size(&self) -> ImageSize {
        self.size
    }

    /// The remap tables; `None` when the calibration already describes a rectified pair
    /// (identity rotations, no distortion, rectified projections equal to the cameras'),
    /// whose images pass through untouched.
    pub fn maps(&self) -> Option<&RectifyMaps> {
        self.maps.as_ref()
    }

    /// True when images are remapped.
    pub fn remaps(&self) -> bool {
        self.maps.is_some()
    }

    fn check(&self, image: &Mat, side: &str) -> Result<(), CvError> {
        let got = crate::mat::mat_size(image);
        if got != self.size {
            return Err(invalid(format!(
                "the {side} image is {got} but the calibration is for {}",
                self.size
            )));
        }
        Ok(())
    }

    /// The rectified left image (borrowed when nothing is remapped).
    pub fn left<'a>(&self, raw: &'a Mat) -> Result<Cow<'a, Mat>, CvError> {
        self.check(raw, "left")?;
        match &self.maps {
            None => Ok(Cow::Borrowed(raw)),
            Some(m) => Ok(Cow::Owned(m.rectify_left(raw)?)),
        }
    }

    /// The rectified right image (borrowed when nothing is remapped).
    pub fn right<'a>(&self, raw: &'a Mat) -> Result<Cow<'a, Mat>, CvError> {
        self.check(raw, "right")?;
        match &self.maps {
            None => Ok(Cow::Borrowed(raw)),
            Some(m) => Ok(Cow::Owned(m.rectify_right(raw)?)),
        }
    }

    /// Only the `rect` part of the rectified right image, remapping just those pixels (equal
    /// to the same part of [`Rectifier::right`]).
    pub fn right_part(&self, raw: &Mat, rect: Rect) -> Result<Mat, CvError> {
        self.check(raw, "right")?;
        match &self.maps {
            None => Mat::roi(raw, rect)
                .and_then(|m| m.try_clone())
                .cv_context(|| format!("right strip {rect:?}")),
            Some(m) => m.rectify_right_part(raw, rect),
        }
    }
}

/// True when the calibration is of an already rectified pair: identity rectifying
/// rotations, no distortion, rectified projections equal to the camera matrices.
fn is_rectified_pair(cal: &Calibration, r: &Rectification) -> bool {
    const ROTATION_TOL: f64 = 1e-9;
    const INTRINSICS_TOL_PX: f64 = 1e-6;
    let close = |a: &Matrix3<f64>, b: &Matrix3<f64>, tol: f64| (a - b).abs().max() <= tol;
    let p_l: Matrix3<f64> = r.p_left.fixed_view::<3, 3>(0, 0).into_owned();
    let p_r: Matrix3<f64> = r.p_right.fixed_view::<3, 3>(0, 0).into_owned();
    close(&r.r_rect_left, &Matrix3::identity(), ROTATION_TOL)
        && close(&r.r_rect_right, &Matrix3::identity(), ROTATION_TOL)
        && cal.rig.left.distortion.is_zero()
        && cal.rig.right.distortion.is_zero()
        && close(&p_l, &cal.rig.left.intrinsics.matrix(), INTRINSICS_TOL_PX)
        && close(&p_r, &cal.rig.right.intrinsics.matrix(), INTRINSICS_TOL_PX)
}
