//! Conversions between OpenCV `Mat`s and nalgebra / plain Rust values. The only place that
//! does so; also the one [`mat_size`] and the one crop of a [`CropRect`] ([`crop`]).

use camera_model::{CropRect, ImageSize};
use nalgebra::{DMatrix, Point2, SMatrix};
use opencv::core::{Mat, Point2f, Rect, Vector, CV_64F};
use opencv::prelude::*;

use crate::error::{CvContext, CvError};

/// The size of a `Mat` (columns x rows) as an [`ImageSize`]; an empty `Mat` is `0x0`.
pub fn mat_size(m: &Mat) -> ImageSize {
    ImageSize {
        width: m.cols().max(0) as u32,
        height: m.rows().max(0) as u32,
    }
}

/// A crop rectangle as an OpenCV `Rect` (columns `x .. x + width`, rows `y .. y + height`).
/// Values above `i32::MAX` saturate, so that such a rectangle never fits an image.
pub fn crop_rect(c: CropRect) -> Rect {
    let i = |v: u32| i32::try_from(v).unwrap_or(i32::MAX);
    Rect::new(i(c.x), i(c.y), i(c.width), i(c.height))
}

/// An owned copy of the `c` part of `image`; an error naming both sizes when `c` does not
/// lie inside the image.
pub fn crop(image: &Mat, c: CropRect) -> Result<Mat, CvError> {
    let size = mat_size(image);
    if !c.to_pixel_rect().fits_in(size) {
        return Err(CvError::Invalid(format!(
            "crop x={} y={} {}x{} does not fit in the {size} image",
            c.x, c.y, c.width, c.height
        )));
    }
    Mat::roi(image, crop_rect(c))
        .and_then(|m| m.try_clone())
        .cv_context(|| format!("cropping x={} y={} {}x{}", c.x, c.y, c.width, c.height))
}

/// A fixed-size nalgebra matrix as an `R x C` `CV_64F` `Mat`.
pub fn to_mat<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> Result<Mat, CvError> {
    let rows: Vec<Vec<f64>> = (0..R).map(|r| (0..C).map(|c| m[(r, c)]).collect()).collect();
    Mat::from_slice_2d(&rows).cv_context(|| format!("building a {R}x{C} matrix"))
}

/// A slice as a `1 x N` `CV_64F` `Mat` (distortion coefficients).
pub fn row_to_mat(values: &[f64]) -> Result<Mat, CvError> {
    if values.is_empty() {
        return Mat::zeros(1, 0, CV_64F)
            .and_then(|m| m.to_mat())
            .cv_context(|| "an empty row".into());
    }
    Mat::from_slice(values)
        .and_then(|m| m.try_clone())
        .cv_context(|| "building a row vector".into())
}

/// Any numeric `Mat` as a `DMatrix<f64>` (converted to `CV_64F`, single channel).
pub fn to_dmatrix(mat: &Mat) -> Result<DMatrix<f64>, CvError> {
    let mut m64 = Mat::default();
    mat.convert_to(&mut m64, CV_64F, 1.0, 0.0)
        .cv_context(|| "converting to f64".into())?;
    let m64 = m64.reshape(1, mat.rows()).cv_context(|| "reshaping".into())?;
    let (rows, cols) = (m64.rows() as usize, m64.cols() as usize);
    let mut out = DMatrix::zeros(rows, cols);
    for r in 0..rows {
        for c in 0..cols {
            out[(r, c)] = *m64
                .at_2d::<f64>(r as i32, c as i32)
                .cv_context(|| "reading element".into())?;
        }
    }
    Ok(out)
}

/// A `Mat` of exactly `R x C` as a fixed-size matrix.
pub fn to_smatrix<const R: usize, const C: usize>(mat: &Mat) -> Result<SMatrix<f64, R, C>, CvError> {
    let d = to_dmatrix(mat)?;
    if d.nrows() != R || d.ncols() != C {
        return Err(CvError::Invalid(format!(
            "expected a {R}x{C} matrix, got {}x{}",
            d.nrows(),
            d.ncols()
        )));
    }
    Ok(SMatrix::from_fn(|r, c| d[(r, c)]))
}

/// All elements of a `Mat` in row-major order, as f64.
pub fn to_vec(mat: &Mat) -> Result<Vec<f64>, CvError> {
    let d = to_dmatrix(mat)?;
    Ok((0..d.nrows())
        .flat_map(|r| (0..d.ncols()).map(move |c| (r, c)))
        .map(|(r, c)| d[(r, c)])
        .collect())
}

/// Points as an OpenCV vector of `Point2f`.
pub fn points_to_cv(points: &[Point2<f64>]) -> Vector<Point2f> {
    points
        .iter()
        .map(|p| Point2f::new(p.x as f32, p.y as f32))
        .collect()
}

/// An OpenCV vector of `Point2f` as nalgebra points.
pub fn points_from_cv(points: &Vector<Point2f>) -> Vec<Point2<f64>> {
    points
        .iter()
        .map(|p| Point2::new(f64::from(p.x), f64::from(p.y)))
        .collect()
}

/// Pixel access by `(u, v)` = (column, row): wraps `Mat::at_2d(row, col)` so that the
/// order is written once.
pub mod pixel {
    use opencv::core::{DataType, Mat};
    use opencv::prelude::*;

    use crate::error::{CvContext, CvError};

    /// The value at column `u`, row `v`.
    pub fn get<T: DataType + Copy>(mat: &Mat, u: i32, v: i32) -> Result<T, CvError> {
        mat.at_2d::<T>(v, u)
            .copied()
            .cv_context(|| format!("reading pixel (u={u}, v={v})"))
    }

    /// Set the value at column `u`, row `v`.
    pub fn set<T: DataType>(mat: &mut Mat, u: i32, v: i32, value: T) -> Result<(), CvError> {
        *mat.at_2d_mut::<T>(v, u)
            .cv_context(|| format!("writing pixel (u={u}, v={v})"))? = value;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3x4;

    #[test]
    fn matrix_round_trip_keeps_row_major_order() {
        let m = Matrix3x4::from_fn(|r, c| (r * 10 + c) as f64 + 0.25);
        let mat = to_mat(&m).unwrap();
        assert_eq!(mat.rows(), 3);
        assert_eq!(mat.cols(), 4);
        assert_eq!(*mat.at_2d::<f64>(1, 2).unwrap(), 12.25);
        let back: Matrix3x4<f64> = to_smatrix(&mat).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn crop_takes_columns_x_and_rows_y_and_refuses_outside() {
        use opencv::core::{Scalar, CV_8UC1};
        let mut m = Mat::new_rows_cols_with_default(4, 6, CV_8UC1, Scalar::all(0.0)).unwrap();
        super::pixel::set::<u8>(&mut m, 4, 1, 200).unwrap();
        assert_eq!(mat_size(&m), ImageSize { width: 6, height: 4 });
        let c = CropRect {
            x: 3,
            y: 1,
            width: 3,
            height: 2,
        };
        let part = crop(&m, c).unwrap();
        assert_eq!(mat_size(&part), ImageSize { width: 3, height: 2 });
        assert_eq!(super::pixel::get::<u8>(&part, 1, 0).unwrap(), 200);
        let e = crop(&m, CropRect { x: 4, ..c }).unwrap_err().to_string();
        assert!(e.contains("does not fit") && e.contains("6x4"), "{e}");
        assert!(crop(&m, CropRect { width: 0, ..c }).is_err());
    }
}
