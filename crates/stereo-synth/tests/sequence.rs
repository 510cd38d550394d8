//! A short rendered odometry sequence checked against its own pose and calibration files.
#![allow(clippy::unwrap_used)]

use nalgebra::{Matrix3, Point2, Point3, UnitQuaternion, Vector3};
use opencv::core::Mat;
use opencv::prelude::*;
use stereo_synth::sequence::{write_sequence, SequenceRenderer, SequenceScene};

/// Mean grey difference at truly corresponding points must stay below this.
const PHOTO_TOL_GREY: f64 = 6.0;

fn grey_at(img: &Mat, u: f64, v: f64) -> f64 {
    let (u0, v0) = (u.floor() as i32, v.floor() as i32);
    let (fu, fv) = (u - f64::from(u0), v - f64::from(v0));
    let g = |x: i32, y: i32| f64::from(*img.at_2d::<u8>(y, x).unwrap());
    g(u0, v0) * (1.0 - fu) * (1.0 - fv)
        + g(u0 + 1, v0) * fu * (1.0 - fv)
        + g(u0, v0 + 1) * (1.0 - fu) * fv
        + g(u0 + 1, v0 + 1) * fu * fv
}

fn numbers(line: &str) -> Vec<f64> {
    line.split_whitespace().filter_map(|t| t.parse().ok()).collect()
}

#[test]
fn frames_agree_with_the_written_poses_and_calibration() {
    let scene = SequenceScene {
        width: 320,
        height: 240,
        focal_px: 250.0,
        frames: 3,
        ..SequenceScene::default()
    };
    let dir = tempfile::tempdir().unwrap();
    let poses = write_sequence(dir.path(), &scene, 3).unwrap();
    assert_eq!(poses.len(), 3);
    for sub in [
        "image_l/000002.png",
        "image_r/000000.png",
        "calib.toml",
        "times.txt",
    ] {
        assert!(dir.path().join(sub).is_file(), "{sub} missing");
    }
    // calib.txt: KITTI P0/P1 lines in metres.
    let calib = std::fs::read_to_string(dir.path().join("calib.txt")).unwrap();
    let lines: Vec<&str> = calib.lines().collect();
    assert!(lines[0].starts_with("P0: ") && lines[1].starts_with("P1: "));
    let p1 = numbers(lines[1]);
    let f = p1[0];
    let baseline_m = -p1[3] / f;
    assert!((f - 250.0).abs() < 1e-9 && (baseline_m - 0.15).abs() < 1e-9);
    // poses.txt (KITTI, metres) and poses_tum.txt agree, pose 0 is the identity.
    let kitti: Vec<Vec<f64>> = std::fs::read_to_string(dir.path().join("poses.txt"))
        .unwrap()
        .lines()
        .map(numbers)
        .collect();
    let tum: Vec<Vec<f64>> = std::fs::read_to_string(dir.path().join("poses_tum.txt"))
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(numbers)
        .collect();
    assert_eq!((kitti.len(), tum.len()), (3, 3));
    let pose = |k: &[f64]| {
        (
            Matrix3::new(k[0], k[1], k[2], k[4], k[5], k[6], k[8], k[9], k[10]),
            Vector3::new(k[3], k[7], k[11]) * 1000.0,
        )
    };
    let (r0, t0) = pose(&kitti[0]);
    assert!((r0 - Matrix3::identity()).norm() < 1e-12 && t0.norm() < 1e-9);
    for (k, t) in kitti.iter().zip(&tum) {
        let (r, tr) = pose(k);
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(t[7], t[4], t[5], t[6]));
        assert!((q.to_rotation_matrix().into_inner() - r).norm() < 1e-9);
        assert!((Vector3::new(t[1], t[2], t[3]) * 1000.0 - tr).norm() < 1e-3);
        assert!(
            (t[0] - (tum[1][0] - tum[0][0]) * tum.iter().position(|x| x == t).unwrap() as f64).abs() < 1e-9
        );
    }
    // The camera moved: about speed / fps per frame.
    let step = pose(&kitti[1]).1.norm();
    assert!(
        (step - scene.speed_mm_s / scene.fps).abs() < 0.2 * scene.speed_mm_s / scene.fps,
        "step {step} mm"
    );

    // Photo-consistency, with the depth of frame 0, the poses read back from poses.txt and
    // the focal length and baseline read back from calib.txt.
    let renderer = SequenceRenderer::new(&scene, 3).unwrap();
    let f0 = renderer.render_frame(0).unwrap();
    let f2 = renderer.render_frame(2).unwrap();
    let left0 =
        opencv::imgcodecs::imread(dir.path().join("image_l/000000.png").to_str().unwrap(), 0).unwrap();
    assert_eq!(
        left0.data_bytes().unwrap(),
        f0.left.data_bytes().unwrap(),
        "written image = rendered image"
    );
    let (r02, t02) = pose(&kitti[2]);
    let cam = &renderer.rig.left;
    let (w, h) = (scene.width as f64, scene.height as f64);
    let inside = |q: &Point2<f64>| q.x > 2.0 && q.y > 2.0 && q.x < w - 3.0 && q.y < h - 3.0;
    let (mut e_motion, mut e_still, mut e_stereo, mut e_stereo_off, mut n) = (0.0, 0.0, 0.0, 0.0, 0);
    for v in (3..scene.height as usize - 3).step_by(4) {
        for u in (3..scene.width as usize - 3).step_by(4) {
            let z = f64::from(f0.depth_mm.get(u, v));
            let p0 = cam
                .unproject_at_depth(Point2::new(u as f64, v as f64), z)
                .unwrap();
            // Frame-2 camera coordinates of the point: X_2 = R^T (X_0 - t).
            let p2 = Point3::from(r02.transpose() * (p0.coords - t02));
            let Ok(q) = cam.project(&p2) else { continue };
            let d = f * baseline_m * 1000.0 / z;
            if !inside(&q) || (u as f64) - d < 3.0 {
                continue;
            }
            let g = grey_at(&f0.left, u as f64, v as f64);
            e_motion += (grey_at(&f2.left, q.x, q.y) - g).abs();
            e_still += (grey_at(&f2.left, u as f64, v as f64) - g).abs();
            e_stereo += (grey_at(&f0.right, u as f64 - d, v as f64) - g).abs();
            e_stereo_off += (grey_at(&f0.right, u as f64 - d - 2.0, v as f64) - g).abs();
            n += 1;
        }
    }
    let n_f = f64::from(n);
    let (e_motion, e_still, e_stereo, e_stereo_off) =
        (e_motion / n_f, e_still / n_f, e_stereo / n_f, e_stereo_off / n_f);
    eprintln!("over {n} px: motion {e_motion:.2} (no motion {e_still:.2}), stereo {e_stereo:.2} (2 px off {e_stereo_off:.2})");
    assert!(n > 1500);
    assert!(e_motion < PHOTO_TOL_GREY && e_motion * 2.0 < e_still);
    assert!(e_stereo < PHOTO_TOL_GREY && e_stereo * 2.0 < e_stereo_off);
}
