//! Debug view of the tip rule on one frame: `debug_tip VIDEO LAYOUT X,Y,W,H FRAME OUT.png`.
//! Writes the box's disparity (grey), the instrument pixels (green) and the tip (red), x4.
#![allow(clippy::unwrap_used)]

use opencv::core::{Mat, Rect, Scalar, Size, CV_8UC3};
use opencv::imgproc;
use opencv::prelude::*;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let layout = camera_model::SbsLayout::load(std::path::Path::new(&a[2])).unwrap();
    let b = camera_model::CropRect::parse(&a[3]).unwrap();
    let index: usize = a[4].parse().unwrap();
    let input = stereo_cv::source::StereoInput::SideBySide {
        input: a[1].clone(),
        layout,
    };
    let options = stereo_cv::source::SourceOptions {
        every: index.max(1),
        max_frames: Some(if index == 0 { 1 } else { 2 }),
        ..Default::default()
    };
    let frame = stereo_cv::source::StereoSource::open(&input, &options)
        .unwrap()
        .last()
        .expect("the video has no frame")
        .unwrap();
    assert_eq!(frame.index, index, "the video has no frame {index}");
    let (left, right) = (frame.left, frame.right);
    let params_file = std::env::var_os("DEBUG_TIP_PARAMS").map(std::path::PathBuf::from);
    let p = forceps_track::matcher::load_params(params_file.as_deref()).unwrap();
    let mut m = forceps_track::matcher::StripMatcher::new(&p).unwrap();
    m.widen_for_first_frame(layout.left.width).unwrap();
    let bx = forceps_track::geometry::BoxPx::new(b.x as f64, b.y as f64, b.width as f64, b.height as f64);
    let size = camera_model::ImageSize {
        width: layout.left.width,
        height: layout.left.height,
    };
    let strip = forceps_track::geometry::Strip::plan(bx, size, m.search_range_px(), m.margin_px()).unwrap();
    let strip_of = |m: &Mat| forceps_track::matcher::strip_of(m, strip.rect, strip.pad_left).unwrap();
    let (l, r) = (strip_of(&left), strip_of(&right));
    let d = m.compute(&l, &r).unwrap();
    let bis = strip.box_in_strip;
    let vals = forceps_track::matcher::float_values_in(&d.0, bis).unwrap();
    let chroma = forceps_track::matcher::chroma_in(&l, bis).unwrap();
    let est = forceps_track::tip::estimate_tip(
        &vals,
        Some(&chroma),
        bis.width as usize,
        bis.height as usize,
        &Default::default(),
        index == 0,
    )
    .unwrap();
    let t = forceps_track::tip::otsu_u8(&chroma, forceps_track::tip::TipParams::default().min_chroma_gap);
    println!("{est:?}");
    let (w, h) = (bis.width, bis.height);
    let mut img = Mat::new_rows_cols_with_default(h, w, CV_8UC3, Scalar::all(0.0)).unwrap();
    let lo = est.threshold_px.unwrap_or(0.0);
    for v in 0..h {
        for u in 0..w {
            let x = vals[(v * w + u) as usize];
            let px = img.at_2d_mut::<opencv::core::Vec3b>(v, u).unwrap();
            let grey = t.is_some_and(|t| chroma[(v * w + u) as usize] < t);
            if (grey || x < lo) && x > 0.0 && x.is_finite() {
                let g = (x * 2.0).clamp(0.0, 255.0) as u8;
                *px = if x >= lo {
                    opencv::core::Vec3b::from([0, g, 0])
                } else {
                    opencv::core::Vec3b::from([g, g, g])
                };
            } else {
                *px = opencv::core::Vec3b::from([0, 0, 90]);
            }
        }
    }
    let mut big = Mat::default();
    imgproc::resize(
        &img,
        &mut big,
        Size::new(w * 4, h * 4),
        0.0,
        0.0,
        imgproc::INTER_NEAREST,
    )
    .unwrap();
    let c = opencv::core::Point::new((est.tip_u * 4.0 + 2.0) as i32, (est.tip_v * 4.0 + 2.0) as i32);
    imgproc::circle(
        &mut big,
        c,
        5,
        Scalar::new(0.0, 0.0, 255.0, 0.0),
        2,
        imgproc::LINE_8,
        0,
    )
    .unwrap();
    if a.len() > 6 {
        let t: Vec<f64> = a[6].split(',').map(|x| x.parse().unwrap()).collect();
        let c = opencv::core::Point::new(
            ((t[0] - b.x as f64) * 4.0 + 2.0) as i32,
            ((t[1] - b.y as f64) * 4.0 + 2.0) as i32,
        );
        imgproc::circle(
            &mut big,
            c,
            5,
            Scalar::new(255.0, 0.0, 255.0, 0.0),
            2,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
    }
    let mut lbig = Mat::default();
    let lroi = Mat::roi(&left, Rect::new(b.x as i32, b.y as i32, w, h)).unwrap();
    imgproc::resize(
        &lroi,
        &mut lbig,
        Size::new(w * 4, h * 4),
        0.0,
        0.0,
        imgproc::INTER_NEAREST,
    )
    .unwrap();
    let mut both = Mat::default();
    let v: opencv::core::Vector<Mat> = vec![lbig, big].into();
    opencv::core::hconcat(&v, &mut both).unwrap();
    opencv::imgcodecs::imwrite(&a[5], &both, &opencv::core::Vector::new()).unwrap();
}
