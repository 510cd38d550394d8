#!/usr/bin/env python3
"""How much of forceps-track's depth error on the test bed is the rendered jaws' thickness.

The tool measures the depth of the instrument's visible surface. stereo-synth's true tip is
the midpoint of the jaws' end faces on the jaws' centre plane, and its jaws are plates whose
half width along the hinge axis (which faces the camera) is 1.2-2.2 mm by kind (the table
below, from `InstrumentKind::jaw_shape` in crates/stereo-synth/src/forceps.rs; the hook is a
rod of radius 0.7 mm). To first order the visible face is that much nearer than the true tip,
so the signed error it alone causes is -half_width / true depth.

For each kind this prints the median over the seeds of each video's signed median depth error
(measured minus true over true, on the frames whose tip is within 10 px of the true tip, so
that a lost tip does not count), its range, the error that half width alone predicts, and
what is left after removing it; then the median seed of the absolute error (as bench/sweep.py
counts it, but on the frames with the tip found) and the same with the half thickness removed
frame by frame (the error against the jaws' near face). It reads the tracks that bench/sweep.py wrote (run that
first, with the same --out, --seeds and --frames); it runs nothing itself.

Usage, from the repository root:
  /usr/bin/python3 crates/forceps-track/bench/depth_bias.py [--out target/forceps-sweep]
      [--seeds 20] [--frames 40] [--tag NAME]
"""
import argparse
import csv
import math
import os
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import sweep  # noqa: E402  (the test bed's kinds and the tip distance)

# Half extent along the line of sight, mm: the jaws' half width along the hinge axis, the
# hook rod's radius (crates/stereo-synth/src/forceps.rs).
HALF_DEPTH_MM = {
    "bipolar-forceps": 1.6,
    "grasper": 2.2,
    "scissors": 1.2,
    "needle-driver": 1.9,
    "hook": 0.7,
}


def signed_errors(video_dir, track_csv, kind):
    """Signed relative depth errors and the thickness-predicted ones, per frame with the tip
    within sweep.NEAR_PX of the truth."""
    with open(os.path.join(video_dir, "ground_truth.csv"), newline="") as f:
        truth = {int(r["frame"]): r for r in csv.DictReader(f)}
    err, pred = [], []
    with open(track_csv, newline="") as f:
        for r in csv.DictReader(f):
            t = truth[int(r["frame"])]
            u, v, z = sweep.num(r, "tip_x"), sweep.num(r, "tip_y"), sweep.num(r, "depth_mm")
            if u is None or v is None or z is None:
                continue
            if math.hypot(u - float(t["tip_u"]), v - float(t["tip_v"])) > sweep.NEAR_PX:
                continue
            tz = float(t["tip_z_mm"])
            err.append((z - tz) / tz)
            pred.append(-HALF_DEPTH_MM[kind] / tz)
    return err, pred


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="target/forceps-sweep")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--tag", default="", help="suffix of the track files, as given to sweep.py")
    a = ap.parse_args()
    tag = "-" + a.tag if a.tag else ""
    print("kind: median seed of the signed depth error (range over seeds) | predicted by the "
          "half thickness alone | left after removing it | median seed of the absolute error | "
          "the same against the jaws' near face (the true depth less the half thickness)")
    for kind in sweep.KINDS:
        seeds, predicted, left, absolute, absolute_left = [], [], [], [], []
        for seed in range(1, a.seeds + 1):
            vd = os.path.join(a.out, f"{kind}-{seed}-{a.frames}f-x1")
            track = vd + tag + ".csv"
            if not os.path.exists(track):
                sys.exit(f"{track}: no track; run bench/sweep.py with the same --out, --seeds and --frames first")
            err, pred = signed_errors(vd, track, kind)
            if len(err) < 5:
                continue  # a video whose tip is lost says nothing about the surface
            m = statistics.median(err)
            p = statistics.median(pred)
            seeds.append(m)
            predicted.append(p)
            left.append(m - p)
            absolute.append(statistics.median(abs(e) for e in err))
            absolute_left.append(statistics.median(abs(e - q) for e, q in zip(err, pred)))
        if not seeds:
            print(f"{kind}: no video with 5 frames or more of the tip within {sweep.NEAR_PX} px")
            continue
        print(f"{kind} ({len(seeds)} videos): {100 * statistics.median(seeds):+.2f} % "
              f"({100 * min(seeds):+.2f} to {100 * max(seeds):+.2f}) | "
              f"{100 * statistics.median(predicted):+.2f} % | {100 * statistics.median(left):+.2f} % | "
              f"{100 * statistics.median(absolute):.2f} % | {100 * statistics.median(absolute_left):.2f} %")


if __name__ == "__main__":
    main()
