//! OpenCV's `stereoRectify` and rectification maps for a [`StereoRig`].

use camera_model::{ImageSize, PixelRect, Rectification, StereoRig};
use nalgebra::{Matrix3, Matrix3x4, Matrix4};
use opencv::calib3d;
use opencv::core::{Mat, Rect, Size, CV_32FC1};
use opencv::imgproc;

use crate::error::{CvContext, CvError};
use crate::mat::{row_to_mat, to_mat, to_smatrix};

/// Rectify a rig with OpenCV (`CALIB_ZERO_DISPARITY`). `alpha` as in OpenCV: 0 keeps only
/// valid pixels, 1 keeps every source pixel, -1 lets OpenCV choose.
pub fn stereo_rectify(rig: &StereoRig, alpha: f64) -> Result<Rectification, CvError> {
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
}

fn remap(image: &Mat, mx: &Mat, my: &Mat) -> Result<Mat, CvError> {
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
