//! The stereo frame source: pairing rule, unpaired files, EuRoC timestamps, side-by-side
//! video with a layout, a pair of videos, truncated videos and frames of the wrong size. Every
//! image and video is written by the test itself.

// Tests may unwrap, helpers included (the workspace lint is for library code).
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use camera_model::{CropRect, ImageSize, SbsLayout};
use stereo_cv::mat::{mat_size, pixel};
use stereo_cv::opencv::core::{Mat, Scalar, Size, Vector, CV_8UC3};
use stereo_cv::opencv::prelude::*;
use stereo_cv::opencv::{imgcodecs, videoio};
use stereo_cv::source::{Color, SourceOptions, StereoFrame, StereoInput, StereoSource};

const W: i32 = 64;
const H: i32 = 48;

/// A `w x h` BGR image whose top-left 16x16 square holds `tag` in every channel (for telling
/// frames apart, also after JPEG coding); the rest is a gradient.
fn image(w: i32, h: i32, tag: u8) -> Mat {
    let mut m = Mat::new_rows_cols_with_default(h, w, CV_8UC3, Scalar::all(0.0)).unwrap();
    for v in 0..h {
        for u in 0..w {
            let g = ((u * 3 + v * 2) % 200) as u8;
            pixel::set(&mut m, u, v, stereo_cv::opencv::core::Vec3b::from([g, g, g])).unwrap();
        }
    }
    for v in 0..16 {
        for u in 0..16 {
            pixel::set(
                &mut m,
                u,
                v,
                stereo_cv::opencv::core::Vec3b::from([tag, tag, tag]),
            )
            .unwrap();
        }
    }
    m
}

fn write_png(path: &Path, m: &Mat) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    assert!(imgcodecs::imwrite(path.to_str().unwrap(), m, &Vector::new()).unwrap());
}

fn tag(m: &Mat) -> u8 {
    pixel::get::<stereo_cv::opencv::core::Vec3b>(m, 8, 8).unwrap()[0]
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

fn read_all(input: &StereoInput, options: &SourceOptions) -> Vec<StereoFrame> {
    StereoSource::open(input, options)
        .unwrap()
        .collect::<Result<Vec<_>, _>>()
        .unwrap()
}

fn err_of(input: &StereoInput, options: &SourceOptions) -> String {
    match StereoSource::open(input, options) {
        Err(e) => e.to_string(),
        Ok(source) => match source.collect::<Result<Vec<_>, _>>() {
            Err(e) => e.to_string(),
            Ok(frames) => panic!("expected an error, got {} frames", frames.len()),
        },
    }
}

/// Write a video of `frames` BGR frames of `w x h` (frame `i` tagged `(10 * i + base) % 250`), MJPEG in
/// AVI (written by OpenCV's own encoder, read by any backend).
fn write_video(path: &Path, w: i32, h: i32, frames: usize, base: u8) {
    let fourcc = videoio::VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap();
    let mut wr =
        videoio::VideoWriter::new(path.to_str().unwrap(), fourcc, 25.0, Size::new(w, h), true).unwrap();
    assert!(wr.is_opened().unwrap(), "cannot write {}", path.display());
    for i in 0..frames {
        wr.write(&image(w, h, ((usize::from(base) + 10 * i) % 250) as u8))
            .unwrap();
    }
    wr.release().unwrap();
}

/// The side-by-side image of two views, with a black border: left at x 2, right at x 2 + W + 4.
fn sbs_layout() -> SbsLayout {
    SbsLayout {
        left: CropRect {
            x: 2,
            y: 3,
            width: W as u32,
            height: H as u32,
        },
        right: CropRect {
            x: W as u32 + 6,
            y: 3,
            width: W as u32,
            height: H as u32,
        },
    }
}

fn sbs_frame(tag_left: u8, tag_right: u8) -> Mat {
    let mut frame = Mat::new_rows_cols_with_default(H + 6, 2 * W + 10, CV_8UC3, Scalar::all(0.0)).unwrap();
    let layout = sbs_layout();
    for (c, t) in [(layout.left, tag_left), (layout.right, tag_right)] {
        let mut roi = Mat::roi_mut(&mut frame, stereo_cv::mat::crop_rect(c)).unwrap();
        image(W, H, t).copy_to(&mut roi).unwrap();
    }
    frame
}

#[test]
fn image_pairs_by_number_with_names_and_index_timestamps() {
    let dir = tempfile::tempdir().unwrap();
    // Padding differs between sides: only the number pairs them; listing order is not number order.
    for (i, n) in [(0u8, 10), (1, 2), (2, 1)] {
        write_png(
            &dir.path().join(format!("l/left{n:02}.png")),
            &image(W, H, 100 + i),
        );
        write_png(&dir.path().join(format!("r/right{n}.png")), &image(W, H, 200 + i));
    }
    let input = StereoInput::pair(dir.path().join("l"), dir.path().join("r"));
    assert!(matches!(input, StereoInput::Images { .. }));
    let options = SourceOptions {
        frame_rate_hz: Some(10.0),
        ..SourceOptions::default()
    };
    let frames = read_all(&input, &options);
    let got: Vec<(usize, &str, Option<u64>, u8, u8)> = frames
        .iter()
        .map(|f| {
            (
                f.index,
                f.name.as_str(),
                f.timestamp_ns,
                tag(&f.left),
                tag(&f.right),
            )
        })
        .collect();
    assert_eq!(
        got,
        vec![
            (0, "01", Some(0), 102, 202),
            (1, "02", Some(100_000_000), 101, 201),
            (2, "10", Some(200_000_000), 100, 200),
        ]
    );
    let (l, r) = frames[0].files.clone().unwrap();
    assert!(l.ends_with("left01.png") && r.ends_with("right1.png"));
    assert_eq!(
        mat_size(&frames[0].left),
        ImageSize {
            width: W as u32,
            height: H as u32
        }
    );
}

#[test]
fn equal_names_pair_and_euroc_names_give_nanosecond_timestamps() {
    let dir = tempfile::tempdir().unwrap();
    let stamps = [
        1_403_636_579_763_555_584u64,
        1_403_636_579_813_555_456,
        1_403_636_579_863_555_584,
    ];
    for (i, t) in stamps.iter().enumerate() {
        write_png(
            &dir.path().join(format!("cam0/data/{t}.png")),
            &image(W, H, i as u8),
        );
        write_png(
            &dir.path().join(format!("cam1/data/{t}.png")),
            &image(W, H, 50 + i as u8),
        );
    }
    let input = StereoInput::pair(dir.path().join("cam0/data"), dir.path().join("cam1/data"));
    let frames = read_all(
        &input,
        &SourceOptions {
            read_ahead: 0,
            ..SourceOptions::default()
        },
    );
    assert_eq!(frames.len(), 3);
    for (f, t) in frames.iter().zip(stamps) {
        assert_eq!(f.timestamp_ns, Some(t));
        assert_eq!(f.name, t.to_string());
        assert_eq!(tag(&f.right), 50 + tag(&f.left));
    }
}

#[test]
fn unpaired_files_are_named_in_the_error_or_listed_when_allowed() {
    let dir = tempfile::tempdir().unwrap();
    for n in [1, 2, 3] {
        write_png(&dir.path().join(format!("left_{n:03}.png")), &image(W, H, n));
    }
    for n in [1, 3, 4] {
        write_png(&dir.path().join(format!("right_{n:03}.png")), &image(W, H, n));
    }
    // One folder for both sides: split by the words left / right.
    let d = s(dir.path());
    let input = StereoInput::Images {
        left: d.clone(),
        right: d,
    };
    let e = err_of(&input, &SourceOptions::default());
    assert!(
        e.contains("do not pair") && e.contains("left_002.png") && e.contains("right_004.png"),
        "{e}"
    );
    let source = StereoSource::open(
        &input,
        &SourceOptions {
            allow_unpaired: true,
            ..SourceOptions::default()
        },
    )
    .unwrap();
    let mut unpaired: Vec<String> = source
        .unpaired()
        .iter()
        .map(|u| u.file.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    unpaired.sort();
    assert_eq!(unpaired, vec!["left_002.png", "right_004.png"]);
    let names: Vec<String> = source.map(|f| f.unwrap().name).collect();
    assert_eq!(names, vec!["001", "003"]);
    // Nothing pairs at all: the error says so, with both sides.
    let e = err_of(
        &StereoInput::Images {
            left: s(&dir.path().join("left_00[12].png")),
            right: s(&dir.path().join("right_004.png")),
        },
        &SourceOptions::default(),
    );
    assert!(
        e.contains("no left image has a partner") && e.contains("left_001.png"),
        "{e}"
    );
}

#[test]
fn a_frame_of_another_size_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("l/0.png"), &image(W, H, 0));
    write_png(&dir.path().join("r/0.png"), &image(W, H, 0));
    write_png(&dir.path().join("l/1.png"), &image(W, H - 2, 1));
    write_png(&dir.path().join("r/1.png"), &image(W, H - 2, 1));
    let input = StereoInput::pair(dir.path().join("l"), dir.path().join("r"));
    let mut source = StereoSource::open(&input, &SourceOptions::default()).unwrap();
    assert!(source.next_frame().unwrap().is_some());
    let e = source.next_frame().unwrap_err().to_string();
    assert!(
        e.contains("1.png") && e.contains("64x46") && e.contains("64x48"),
        "{e}"
    );
    // Against a size asked for, the first frame already fails; left and right must agree.
    let e = err_of(
        &input,
        &SourceOptions {
            expected_size: Some(ImageSize {
                width: 32,
                height: 24,
            }),
            ..SourceOptions::default()
        },
    );
    assert!(e.contains("0.png") && e.contains("32x24"), "{e}");
    write_png(&dir.path().join("r/0.png"), &image(W - 4, H, 0));
    let e = err_of(&input, &SourceOptions::default());
    assert!(e.contains("60x48") && e.contains("same size"), "{e}");
}

#[test]
fn side_by_side_video_is_split_by_the_layout_every_nth_frame() {
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("sbs.avi");
    let fourcc = videoio::VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap();
    let mut wr = videoio::VideoWriter::new(
        s(&video).as_str(),
        fourcc,
        20.0,
        Size::new(2 * W + 10, H + 6),
        true,
    )
    .unwrap();
    for i in 0..7u8 {
        wr.write(&sbs_frame(10 * i, 10 * i + 5)).unwrap();
    }
    wr.release().unwrap();
    let input = StereoInput::SideBySide {
        input: s(&video),
        layout: sbs_layout(),
    };
    let options = SourceOptions {
        every: 3,
        color: Color::Grey,
        ..SourceOptions::default()
    };
    let source = StereoSource::open(&input, &options).unwrap();
    assert_eq!(source.announced_len(), Some(7));
    assert_eq!(source.fps(), Some(20.0));
    let frames: Vec<StereoFrame> = source.collect::<Result<_, _>>().unwrap();
    let got: Vec<(usize, String, Option<u64>)> = frames
        .iter()
        .map(|f| (f.index, f.name.clone(), f.timestamp_ns))
        .collect();
    assert_eq!(
        got,
        vec![
            (0, "frame000000".into(), Some(0)),
            (3, "frame000003".into(), Some(150_000_000)),
            (6, "frame000006".into(), Some(300_000_000)),
        ]
    );
    // MJPEG is lossy: the tags come back within a few levels.
    const JPEG_TOL: i32 = 6;
    for f in &frames {
        assert_eq!(f.left.channels(), 1);
        assert_eq!(
            mat_size(&f.right),
            ImageSize {
                width: W as u32,
                height: H as u32
            }
        );
        let (l, r) = (
            pixel::get::<u8>(&f.left, 8, 8).unwrap(),
            pixel::get::<u8>(&f.right, 8, 8).unwrap(),
        );
        assert!(
            (i32::from(l) - 10 * f.index as i32).abs() <= JPEG_TOL,
            "{l} at {}",
            f.index
        );
        assert!((i32::from(r) - l as i32 - 5).abs() <= 2 * JPEG_TOL, "{r} vs {l}");
    }
    // A layout that does not fit the frame names the video and the rectangle.
    let mut bad = sbs_layout();
    bad.right.x += 10;
    let e = err_of(
        &StereoInput::SideBySide {
            input: s(&video),
            layout: bad,
        },
        &SourceOptions::default(),
    );
    assert!(
        e.contains("sbs.avi") && e.contains("[right]") && e.contains("does not fit"),
        "{e}"
    );
}

#[test]
fn side_by_side_images_and_a_pair_of_videos() {
    let dir = tempfile::tempdir().unwrap();
    for i in 0..2u8 {
        write_png(
            &dir.path().join(format!("sbs/view{i}.png")),
            &sbs_frame(i, 100 + i),
        );
    }
    let frames = read_all(
        &StereoInput::SideBySide {
            input: s(&dir.path().join("sbs")),
            layout: sbs_layout(),
        },
        &SourceOptions::default(),
    );
    let got: Vec<(String, u8, u8)> = frames
        .iter()
        .map(|f| (f.name.clone(), tag(&f.left), tag(&f.right)))
        .collect();
    assert_eq!(got, vec![("view0".into(), 0, 100), ("view1".into(), 1, 101)]);

    let (l, r) = (dir.path().join("left.avi"), dir.path().join("right.avi"));
    write_video(&l, W, H, 4, 0);
    write_video(&r, W, H, 4, 5);
    let input = StereoInput::pair(&l, &r);
    assert!(matches!(input, StereoInput::Videos { .. }));
    let frames = read_all(
        &input,
        &SourceOptions {
            max_frames: Some(3),
            ..SourceOptions::default()
        },
    );
    assert_eq!(frames.len(), 3);
    assert_eq!(frames[2].timestamp_ns, Some(80_000_000));
    assert!(frames.iter().all(|f| f.files.is_none() && f.left.channels() == 3));
    // One video shorter than the other: an error naming the short one, not an end.
    write_video(&r, W, H, 2, 5);
    let e = err_of(&StereoInput::pair(&l, &r), &SourceOptions::default());
    assert!(e.contains("right.avi") && e.contains("no frame 2"), "{e}");
    // A missing video is named.
    let e = err_of(
        &StereoInput::pair(&l, dir.path().join("nope.avi")),
        &SourceOptions::default(),
    );
    assert!(e.contains("nope.avi") && e.contains("no such video file"), "{e}");
}

/// A copy of a video file cut to the fraction `keep` of its bytes (its header still
/// announces every frame).
fn truncated_copy(src: &Path, dst: &Path, keep: f64) -> PathBuf {
    let bytes = std::fs::read(src).unwrap();
    std::fs::write(dst, &bytes[..(bytes.len() as f64 * keep) as usize]).unwrap();
    dst.to_path_buf()
}

#[test]
fn a_truncated_video_is_an_error_not_an_end() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.avi");
    write_video(&full, W, H, 30, 0);
    let cut = truncated_copy(&full, &dir.path().join("cut.avi"), 0.5);
    let input = StereoInput::SideBySide {
        input: s(&cut),
        layout: SbsLayout {
            left: CropRect {
                x: 0,
                y: 0,
                width: W as u32 / 2,
                height: H as u32,
            },
            right: CropRect {
                x: W as u32 / 2,
                y: 0,
                width: W as u32 / 2,
                height: H as u32,
            },
        },
    };
    let mut source = StereoSource::open(&input, &SourceOptions::default()).unwrap();
    let announced = source.announced_len().unwrap();
    assert_eq!(announced, 30, "the header still announces every frame");
    let mut read = 0;
    let e = loop {
        match source.next_frame() {
            Ok(Some(_)) => read += 1,
            Ok(None) => panic!("a truncated video ended silently after {read} frames"),
            Err(e) => break e.to_string(),
        }
    };
    assert!(read < 30, "{read}");
    assert!(
        e.contains("cut.avi") && e.contains("ended early") && e.contains("30 frames"),
        "{e}"
    );
}
