//! A short rendered laparoscope video checked against its own truth, through the MP4.
#![allow(clippy::unwrap_used)]

use opencv::core::{Mat, Vec3b};
use opencv::prelude::*;
use opencv::videoio::{VideoCapture, CAP_ANY};
use stereo_synth::video::{write_video, VideoRenderer, VideoScene};

/// A pixel is metal (forceps) when its channels differ by less than this (tissue is pink).
const GREY_SPREAD: i32 = 28;
/// The tip pixel and the midpoint of the projected jaw ends differ only by perspective.
const TIP_MID_TOL_PX: f64 = 0.5;

fn is_metal(frame: &Mat, u: i32, v: i32) -> bool {
    let p = *frame.at_2d::<Vec3b>(v, u).unwrap();
    let (b, g, r) = (i32::from(p[0]), i32::from(p[1]), i32::from(p[2]));
    (r - g).abs() < GREY_SPREAD && (g - b).abs() < GREY_SPREAD
}

fn metal_near(frame: &Mat, u: f64, v: f64, radius: i32) -> bool {
    let (u0, v0) = (u.round() as i32, v.round() as i32);
    (-radius..=radius).any(|dv| (-radius..=radius).any(|du| is_metal(frame, u0 + du, v0 + dv)))
}

#[test]
fn the_tip_in_the_video_lies_where_the_truth_says() {
    let scene = VideoScene {
        frames: 10,
        scale: 0.25,
        ..VideoScene::default()
    };
    let dir = tempfile::tempdir().unwrap();
    let truth = write_video(dir.path(), &scene, 4).unwrap();
    let renderer = VideoRenderer::new(&scene, 4).unwrap();
    assert_eq!(truth.len(), 10);
    for name in [
        "layout.toml",
        "calib.toml",
        "ground_truth.csv",
        "init_bbox.txt",
        "scene.toml",
    ] {
        assert!(dir.path().join(name).is_file(), "{name} missing");
    }
    // The suggested first box is centred on the true tip (within the rounding to whole pixels).
    let init = std::fs::read_to_string(dir.path().join("init_bbox.txt")).unwrap();
    let b: Vec<f64> = init.trim().split(',').map(|x| x.parse().unwrap()).collect();
    let (cu, cv) = (b[0] + b[2] / 2.0 - 0.5, b[1] + b[3] / 2.0 - 0.5);
    assert!(
        (cu - truth[0].tip_px.x).abs() <= 0.5 && (cv - truth[0].tip_px.y).abs() <= 0.5,
        "{init} vs {:?}",
        truth[0].tip_px
    );
    assert_eq!(
        (b[2] as i32, b[3] as i32),
        (truth[0].jaw_box[2], truth[0].jaw_box[3])
    );
    let layout = camera_model::SbsLayout::load(&dir.path().join("layout.toml")).unwrap();
    let (expected_layout, fw, fh) = scene.scaled_layout();
    assert_eq!(layout, expected_layout);
    let cal = camera_model::Calibration::load(&dir.path().join("calib.toml")).unwrap();
    let rect = cal.rectification.unwrap();
    let csv = std::fs::read_to_string(dir.path().join("ground_truth.csv")).unwrap();
    assert_eq!(csv.lines().count(), 11);
    assert!(csv.starts_with(
        "frame,tip_u,tip_v,tip_z_mm,tip_x_mm,tip_y_mm,box_x,box_y,box_w,box_h,end1_u,end1_v,end2_u,end2_v,hinge_u,hinge_v\n"
    ));

    let mut cap = VideoCapture::from_file(dir.path().join("video.mp4").to_str().unwrap(), CAP_ANY).unwrap();
    assert!(cap.is_opened().unwrap());
    let mut frames = 0;
    let mut frame = Mat::default();
    while cap.read(&mut frame).unwrap() && !frame.empty() {
        assert_eq!((frame.cols() as u32, frame.rows() as u32), (fw, fh));
        let t = &truth[frames];
        let (lx, ly) = (f64::from(layout.left.x), f64::from(layout.left.y));
        let (rx, ry) = (f64::from(layout.right.x), f64::from(layout.right.y));
        // The tip is in its box, on the forceps, at the end of the forceps.
        let [bx, by, bw, bh] = t.jaw_box;
        assert!(bw > 3 && bh > 3, "frame {frames}: box {:?}", t.jaw_box);
        assert!(
            t.tip_px.x >= f64::from(bx) - 0.5
                && t.tip_px.x <= f64::from(bx + bw)
                && t.tip_px.y >= f64::from(by) - 0.5
                && t.tip_px.y <= f64::from(by + bh),
            "frame {frames}: tip outside its box"
        );
        // The tip is the midpoint of the jaw ends, and each jaw end shows forceps in both
        // views where the rig puts it (right view: u - f B / Z).
        let forceps = renderer.forceps(frames);
        let ends = forceps.jaw_ends();
        let cam = &cal.rig.left;
        let px = ends.map(|e| cam.project(&nalgebra::Point3::from(e)).unwrap());
        let mid = nalgebra::center(&px[0], &px[1]);
        assert!(
            (mid - t.tip_px).norm() < TIP_MID_TOL_PX,
            "frame {frames}: tip {} vs jaw ends' midpoint {mid}",
            t.tip_px
        );
        assert!((forceps.tip() - t.tip_mm).norm() < 1e-9);
        for (e, p) in ends.iter().zip(&px) {
            assert!(
                metal_near(&frame, p.x + lx, p.y + ly, 2),
                "frame {frames}: no forceps at a jaw end"
            );
            let d = rect.focal_px() * rect.baseline_mm() / e.z;
            assert!(
                metal_near(&frame, p.x - d + rx, p.y + ry, 2),
                "frame {frames}: no forceps at a jaw end in the right view"
            );
        }
        // The box is mostly filled by the jaws.
        let mut metal = 0;
        for v in by..by + bh {
            for u in bx..bx + bw {
                metal += i32::from(is_metal(
                    &frame,
                    u + layout.left.x as i32,
                    v + layout.left.y as i32,
                ));
            }
        }
        assert!(
            f64::from(metal) > 0.2 * f64::from(bw * bh),
            "frame {frames}: box holds {metal} metal pixels"
        );
        // The black border stays black.
        let corner = *frame.at_2d::<Vec3b>(1, 1).unwrap();
        assert!(corner.0.iter().all(|&c| c < 16), "border pixel {corner:?}");
        frames += 1;
    }
    assert_eq!(frames, 10);
}

#[test]
fn a_layout_that_does_not_fit_the_frame_is_refused() {
    let mut scene = VideoScene::default();
    scene.layout.right.x = 2000;
    let e = scene.check().unwrap_err().to_string();
    assert!(e.contains("layout") && e.contains("right"), "{e}");
}

#[test]
fn the_shipped_layout_file_is_the_default_layout() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/layout-laparoscope.toml");
    let layout = camera_model::SbsLayout::load(&path).unwrap();
    assert_eq!(layout, stereo_synth::video::default_layout());
    layout
        .check_frame(camera_model::ImageSize::new(2600, 1000).unwrap())
        .unwrap();
}

#[test]
fn the_coverage_mask_holds_every_forceps_sample() {
    let scene = VideoScene {
        frames: 12,
        scale: 0.25,
        ..VideoScene::default()
    };
    let renderer = VideoRenderer::new(&scene, 8).unwrap();
    let (left, right) = stereo_synth::rig::rig_views(&renderer.rig);
    let offsets = stereo_synth::render::sample_offsets(3);
    for i in 0..scene.frames {
        let forceps = renderer.forceps(i);
        for view in [&left, &right] {
            let mask = forceps.coverage_mask(view);
            let (w, h) = (view.model.size.width as usize, view.model.size.height as usize);
            let mut hits = 0;
            for v in 0..h {
                for u in 0..w {
                    for (dx, dy) in &offsets {
                        let ray = view.pixel_ray(u as f64 + dx, v as f64 + dy).unwrap();
                        if forceps.trace(&ray, f64::INFINITY).is_some() {
                            hits += 1;
                            assert!(
                                mask[v * w + u],
                                "frame {i}: forceps at ({u}, {v}) outside the mask"
                            );
                        }
                    }
                }
            }
            assert!(hits > 100, "frame {i}: the forceps is in view");
        }
    }
}

#[test]
fn the_tip_stays_inside_both_views_for_many_seeds() {
    let scene = VideoScene {
        frames: 400,
        scale: 0.1,
        ..VideoScene::default()
    };
    for seed in 0..40 {
        let r = VideoRenderer::new(&scene, seed).unwrap();
        let cam = &r.rig.left;
        let (w, h) = (f64::from(cam.size.width), f64::from(cam.size.height));
        let f_b = cam.intrinsics.fx * scene.baseline_mm;
        for i in 0..scene.frames {
            let fc = r.forceps(i);
            for end in fc.jaw_ends().iter().chain(std::iter::once(&fc.tip())) {
                let q = cam.project(&nalgebra::Point3::from(*end)).unwrap();
                let u_right = q.x - f_b / end.z;
                assert!(
                    q.y > 0.0 && q.y < h - 1.0 && q.x < w - 1.0 && u_right > 0.0,
                    "seed {seed} frame {i}: jaw point at ({:.1}, {:.1}), right u {u_right:.1}, view {w}x{h}",
                    q.x,
                    q.y
                );
            }
        }
    }
}

/// Motion blur smears the instrument only: the truth is the frame's middle instant, pixels
/// far from the instrument are unchanged, and the instrument's pixels change.
#[test]
fn motion_blur_smears_the_instrument_and_nothing_else() {
    use opencv::core::{absdiff, Point, Size, BORDER_CONSTANT, CV_8U};
    use opencv::imgproc;
    use stereo_synth::video::Nuisances;
    let sharp_scene = VideoScene {
        frames: 8,
        scale: 0.25,
        ..VideoScene::default()
    };
    let blurred_scene = VideoScene {
        nuisances: Nuisances {
            motion_blur: 1.0,
            ..Nuisances::default()
        },
        ..sharp_scene.clone()
    };
    let (index, seed) = (5, 4);
    let sharp = VideoRenderer::new(&sharp_scene, seed).unwrap();
    let blurred = VideoRenderer::new(&blurred_scene, seed).unwrap();
    let (a, b) = (
        sharp.render_frame(index).unwrap(),
        blurred.render_frame(index).unwrap(),
    );
    assert_eq!(a.truth, b.truth);
    // The left view of each, and where they differ.
    let (layout, _, _) = sharp_scene.scaled_layout();
    let crop = stereo_cv::mat::crop_rect(layout.left);
    let (la, lb) = (
        Mat::roi(&a.sbs, crop).unwrap().try_clone().unwrap(),
        Mat::roi(&b.sbs, crop).unwrap().try_clone().unwrap(),
    );
    let mut diff = Mat::default();
    absdiff(&la, &lb, &mut diff).unwrap();
    // The instrument at the middle instant, grown by more than it moves in a frame here
    // (about 3 px at this scale).
    let (w, h) = (la.cols(), la.rows());
    let mask = sharp.instrument_mask(index).unwrap();
    let mut m = Mat::new_rows_cols_with_default(h, w, CV_8U, opencv::core::Scalar::all(0.0)).unwrap();
    m.data_bytes_mut().unwrap().copy_from_slice(&mask);
    let kernel =
        imgproc::get_structuring_element(imgproc::MORPH_ELLIPSE, Size::new(17, 17), Point::new(-1, -1))
            .unwrap();
    let mut grown = Mat::default();
    imgproc::dilate(
        &m,
        &mut grown,
        &kernel,
        Point::new(-1, -1),
        1,
        BORDER_CONSTANT,
        imgproc::morphology_default_border_value().unwrap(),
    )
    .unwrap();
    let mut changed_on_instrument = 0;
    for v in 0..h {
        for u in 0..w {
            let d = *diff.at_2d::<Vec3b>(v, u).unwrap();
            if d.iter().any(|&x| x > 0) {
                assert!(
                    *grown.at_2d::<u8>(v, u).unwrap() > 0,
                    "pixel ({u}, {v}) changed far from the instrument"
                );
                if mask[(v * w + u) as usize] > 0 {
                    changed_on_instrument += 1;
                }
            }
        }
    }
    let instrument_px = mask.iter().filter(|&&x| x > 0).count();
    assert!(instrument_px > 500, "{instrument_px} instrument pixels");
    assert!(
        changed_on_instrument * 10 > instrument_px,
        "{changed_on_instrument} of {instrument_px} instrument pixels changed"
    );
}

/// A crossing instrument is drawn without changing the tracked one's truth, and the mask
/// loses the pixels it hides.
#[test]
fn a_crossing_instrument_is_drawn_and_kept_out_of_the_truth() {
    use stereo_synth::video::Nuisances;
    let plain_scene = VideoScene {
        frames: 8,
        scale: 0.25,
        ..VideoScene::default()
    };
    let crossed_scene = VideoScene {
        nuisances: Nuisances {
            crossings: 1.0,
            ..Nuisances::default()
        },
        ..plain_scene.clone()
    };
    let (plain, crossed) = (
        VideoRenderer::new(&plain_scene, 4).unwrap(),
        VideoRenderer::new(&crossed_scene, 4).unwrap(),
    );
    // Halfway through the video the second instrument is in the middle of the view.
    let index = 4;
    let (a, b) = (
        plain.render_frame(index).unwrap(),
        crossed.render_frame(index).unwrap(),
    );
    assert_eq!(a.truth, b.truth);
    let (ma, mb) = (
        plain.instrument_mask(index).unwrap(),
        crossed.instrument_mask(index).unwrap(),
    );
    // Never more of the tracked instrument, and the scene changed well beyond it.
    assert!(mb.iter().zip(&ma).all(|(b, a)| b <= a));
    let (layout, _, _) = plain_scene.scaled_layout();
    let crop = stereo_cv::mat::crop_rect(layout.left);
    let (la, lb) = (Mat::roi(&a.sbs, crop).unwrap(), Mat::roi(&b.sbs, crop).unwrap());
    let w = la.cols();
    let changed_off_instrument = (0..la.rows())
        .flat_map(|v| (0..w).map(move |u| (u, v)))
        .filter(|&(u, v)| ma[(v * w + u) as usize] == 0)
        .filter(|&(u, v)| *la.at_2d::<Vec3b>(v, u).unwrap() != *lb.at_2d::<Vec3b>(v, u).unwrap())
        .count();
    assert!(
        changed_off_instrument > 2000,
        "{changed_off_instrument} pixels changed"
    );
}
