//! Issue 12's test bed: every instrument kind and shaft finish renders with a mask and a tip
//! that agree with the geometry, and each nuisance changes the images the way it says.
#![allow(clippy::unwrap_used)]

use nalgebra::Point3;
use opencv::core::Vec3b;
use opencv::prelude::*;
use stereo_synth::forceps::{InstrumentKind, ShaftFinish};
use stereo_synth::video::{Nuisances, VideoRenderer, VideoScene};

/// The jaw ends and the hook's tip lie on the surface: the mask (pixel centres whose ray
/// hits the instrument) has a pixel within this distance of them.
const END_ON_MASK_PX: i64 = 2;

fn scene(kind: InstrumentKind, finish: ShaftFinish) -> VideoScene {
    VideoScene {
        frames: 3,
        scale: 0.25,
        instrument: kind,
        finish,
        ..VideoScene::default()
    }
}

fn mask_near(mask: &[u8], w: usize, u: f64, v: f64, r: i64) -> bool {
    let (u0, v0) = (u.round() as i64, v.round() as i64);
    let h = (mask.len() / w) as i64;
    (-r..=r).any(|dv| {
        (-r..=r).any(|du| {
            let (x, y) = (u0 + du, v0 + dv);
            x >= 0 && y >= 0 && (x as usize) < w && y < h && mask[y as usize * w + x as usize] > 0
        })
    })
}

#[test]
fn every_kind_has_its_ends_on_its_mask_and_its_mask_inside_the_coverage() {
    for (i, kind) in InstrumentKind::ALL.into_iter().enumerate() {
        let finish = ShaftFinish::ALL[i % ShaftFinish::ALL.len()];
        let s = scene(kind, finish);
        let r = VideoRenderer::new(&s, 11 + i as u64).unwrap();
        let cam = &r.rig.left;
        let w = cam.size.width as usize;
        let (left, _) = stereo_synth::rig::rig_views(&r.rig);
        for frame in 0..s.frames {
            let f = r.forceps(frame);
            assert_eq!(f.kind, kind);
            let mask = r.instrument_mask(frame).unwrap();
            let cover = f.coverage_mask(&left);
            let on = mask.iter().filter(|m| **m > 0).count();
            assert!(on > 200, "{kind:?} frame {frame}: {on} mask pixels");
            assert!(
                mask.iter().zip(&cover).all(|(m, c)| *m == 0 || *c),
                "{kind:?}: a mask pixel outside the coverage mask"
            );
            for end in f.jaw_ends() {
                let q = cam.project(&Point3::from(end)).unwrap();
                assert!(
                    mask_near(&mask, w, q.x, q.y, END_ON_MASK_PX),
                    "{kind:?} frame {frame}: jaw end ({:.1}, {:.1}) not on the mask",
                    q.x,
                    q.y
                );
            }
            if kind == InstrumentKind::Hook {
                assert_eq!(f.opening_rad, 0.0, "the hook does not open");
                let q = cam.project(&Point3::from(f.tip())).unwrap();
                assert!(
                    mask_near(&mask, w, q.x, q.y, END_ON_MASK_PX),
                    "hook tip off the mask"
                );
            }
        }
    }
}

#[test]
fn kinds_differ_in_their_working_end() {
    // Same seed and motion: the kinds' tips (jaw length, opening) are not the same point.
    let tips: Vec<_> = InstrumentKind::ALL
        .into_iter()
        .map(|k| {
            VideoRenderer::new(&scene(k, ShaftFinish::Marked), 5)
                .unwrap()
                .forceps(1)
                .tip()
        })
        .collect();
    for i in 0..tips.len() {
        for j in i + 1..tips.len() {
            assert!(
                (tips[i] - tips[j]).norm() > 0.5,
                "kinds {i} and {j} share the tip"
            );
        }
    }
}

/// Mean colour (B, G, R) of the left view of a frame, over the pixels where `keep` holds.
fn mean_bgr(r: &VideoRenderer, frame: usize, keep: impl Fn(usize) -> bool) -> [f64; 3] {
    let f = r.render_frame(frame).unwrap();
    let l = r.layout.left;
    let (mut sum, mut n) = ([0.0; 3], 0.0);
    for v in 0..l.height as i32 {
        for u in 0..l.width as i32 {
            if !keep(v as usize * l.width as usize + u as usize) {
                continue;
            }
            let p = *f.sbs.at_2d::<Vec3b>(v + l.y as i32, u + l.x as i32).unwrap();
            for c in 0..3 {
                sum[c] += f64::from(p[c]);
            }
            n += 1.0;
        }
    }
    sum.map(|x| x / n)
}

#[test]
fn nuisances_do_what_they_say_and_are_checked() {
    let base = scene(InstrumentKind::Grasper, ShaftFinish::BlackCoated);
    let with = |n: Nuisances| VideoScene {
        nuisances: n,
        ..base.clone()
    };
    let plain = VideoRenderer::new(&base, 2).unwrap();
    let tissue = |r: &VideoRenderer| {
        let mask = r.instrument_mask(0).unwrap();
        move |i: usize| mask[i] == 0
    };
    let p = mean_bgr(&plain, 0, tissue(&plain));
    // Blood: the tissue turns redder (less green and blue against red).
    let blood = VideoRenderer::new(
        &with(Nuisances {
            blood_tint: 0.8,
            ..Nuisances::default()
        }),
        2,
    )
    .unwrap();
    let b = mean_bgr(&blood, 0, tissue(&blood));
    assert!(
        b[1] / b[2] < 0.7 * p[1] / p[2],
        "green/red {:.3} vs {:.3}",
        b[1] / b[2],
        p[1] / p[2]
    );
    // Smoke: grey haze lowers the contrast between the black shaft and the tissue.
    let smoke = VideoRenderer::new(
        &with(Nuisances {
            smoke: 0.8,
            ..Nuisances::default()
        }),
        2,
    )
    .unwrap();
    let on = |r: &VideoRenderer| {
        let mask = r.instrument_mask(0).unwrap();
        move |i: usize| mask[i] > 0
    };
    let contrast = |r: &VideoRenderer| {
        let (t, m) = (mean_bgr(r, 0, tissue(r)), mean_bgr(r, 0, on(r)));
        (t[2] - m[2]).abs()
    };
    assert!(contrast(&smoke) < 0.9 * contrast(&plain));
    // Auto-exposure: the brightness changes from frame to frame beyond what motion does.
    let swing = VideoRenderer::new(
        &VideoScene {
            frames: 40,
            ..with(Nuisances {
                exposure_swing: 0.5,
                ..Nuisances::default()
            })
        },
        2,
    )
    .unwrap();
    let grey = |r: &VideoRenderer, i| mean_bgr(r, i, |_| true).iter().sum::<f64>();
    let frames = [0, 13, 26, 39];
    let spread = |r: &VideoRenderer| {
        let g: Vec<f64> = frames.iter().map(|&i| grey(r, i)).collect();
        g.iter().cloned().fold(f64::MIN, f64::max) / g.iter().cloned().fold(f64::MAX, f64::min)
    };
    let plain40 = VideoRenderer::new(
        &VideoScene {
            frames: 40,
            ..base.clone()
        },
        2,
    )
    .unwrap();
    assert!(
        spread(&swing) > 1.1 * spread(&plain40),
        "{} vs {}",
        spread(&swing),
        spread(&plain40)
    );
    // Out of range: refused with the key's name.
    let bad = with(Nuisances {
        smoke: 1.5,
        ..Nuisances::default()
    });
    let e = VideoRenderer::new(&bad, 2).unwrap_err().to_string();
    assert!(e.contains("nuisances.smoke"), "{e}");
}
