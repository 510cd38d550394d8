#!/usr/bin/env python3
"""forceps-track without calibration on rigs out of row alignment (issue 12).

For each instrument kind and seed: stereo-synth renders a side-by-side video (rectified,
with exact truth); the seed also draws a misalignment of the right view (a roll of up to
2 degrees about its centre, a vertical shift of up to 10 px at full size, a zoom of up to
1 %), which this script applies to every frame (cv2.warpAffine) into tilted.mp4. forceps-track
runs three times with the true focal length and baseline but no calibration: on the aligned
video, on the tilted one (the rectification estimated from the video, the default) and on
the tilted one taken as it is (--no-rectify-estimate). Figures per run:

  tip10   share of frames whose reported tip is within 10 px (x scale) of the true tip
  depth   median relative error of depth_mm against the true tip depth
  before / after   the row errors track.json reports (px), and which rectification was used

Prints one line per video and writes everything as JSON (--json); scripts/bench_report.py
makes the table (per kind, median and worst seed) from that JSON.

Usage, from the repository root (after cargo build --release -p stereo-synth -p forceps-track):
  /usr/bin/python3 crates/forceps-track/bench/uncalibrated_sweep.py [--seeds 5] [--frames 30]
      [--scale 0.5] [--kinds grasper,hook] [--out target/uncalibrated-sweep] [--json out.json]
"""
import argparse
import csv
import json
import math
import os
import random
import re
import statistics
import subprocess
import tomllib

import cv2

from sweep import KINDS, NEAR_PX, focal_baseline


def misalignment(seed):
    rng = random.Random(7919 * seed + 3)
    return {
        "roll_deg": round(rng.uniform(-2.0, 2.0), 3),
        "shift_px_full": round(rng.uniform(-10.0, 10.0), 2),
        "zoom": round(rng.uniform(0.99, 1.01), 4),
    }


def tilt(src, dst, layout, m, scale):
    r = layout["right"]
    x, y, w, h = r["x"], r["y"], r["width"], r["height"]
    rot = cv2.getRotationMatrix2D((w / 2.0, h / 2.0), m["roll_deg"], m["zoom"])
    rot[1, 2] += m["shift_px_full"] * scale
    cap = cv2.VideoCapture(src)
    fps = cap.get(cv2.CAP_PROP_FPS)
    out = None
    while True:
        ok, f = cap.read()
        if not ok:
            break
        if out is None:
            out = cv2.VideoWriter(dst, cv2.VideoWriter_fourcc(*"mp4v"), fps, (f.shape[1], f.shape[0]))
        view = f[y:y + h, x:x + w].copy()
        f[y:y + h, x:x + w] = cv2.warpAffine(view, rot, (w, h), borderMode=cv2.BORDER_REPLICATE)
        out.write(f)
    out.release()


def score(track_csv, truth, scale):
    with open(track_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    near, errs = 0, []
    for r, t in zip(rows, truth):
        try:
            tx, ty = float(r["tip_x"]), float(r["tip_y"])
            if math.hypot(tx - t["u"], ty - t["v"]) <= NEAR_PX * scale:
                near += 1
        except ValueError:
            pass
        try:
            errs.append(abs(float(r["depth_mm"]) - t["z"]) / t["z"])
        except ValueError:
            pass
    return near / max(len(truth), 1), (statistics.median(errs) if errs else float("nan"))


def run_one(args, kind, seed):
    d = os.path.join(args.out, f"{kind}-{seed}")
    os.makedirs(d, exist_ok=True)
    subprocess.run([args.synth, "video", "--out", d, "--force", "--instrument", kind, "--seed", str(seed),
                    "--frames", str(args.frames), "--scale", str(args.scale), "-q"], check=True)
    with open(os.path.join(d, "layout.toml"), "rb") as f:
        layout = tomllib.load(f)
    fx, baseline = focal_baseline(os.path.join(d, "calib.toml"))
    with open(os.path.join(d, "ground_truth.csv"), newline="") as f:
        truth = [{"u": float(r["tip_u"]), "v": float(r["tip_v"]), "z": float(r["tip_z_mm"])} for r in csv.DictReader(f)]
    with open(os.path.join(d, "init_bbox.txt")) as f:
        bbox = f.read().strip()
    m = misalignment(seed)
    tilt(os.path.join(d, "video.mp4"), os.path.join(d, "tilted.mp4"), layout, m, args.scale)
    res = {"kind": kind, "seed": seed, "misalignment": m}
    out_dir = os.path.join(d, "runs")
    os.makedirs(out_dir, exist_ok=True)
    for name, video, extra in [("aligned", "video.mp4", []), ("estimated", "tilted.mp4", []),
                               ("unchecked", "tilted.mp4", ["--no-rectify-estimate"])]:
        csv_path = os.path.join(out_dir, name + ".csv")
        p = subprocess.run([args.track, "--video", os.path.join(d, video), "--layout", os.path.join(d, "layout.toml"),
                            "--bbox", bbox, "--focal-px", str(fx), "--baseline-mm", str(baseline),
                            "-o", csv_path, "-q", "--force"] + extra, capture_output=True, text=True)
        if p.returncode != 0:
            res[name] = {"error": p.stderr.strip()[-300:]}
            continue
        with open(csv_path[:-4] + ".json") as f:
            how = json.load(f)["rectification"]
        tip10, depth = score(csv_path, truth, args.scale)
        nums = [float(x) for x in re.findall(r"([0-9.]+) px before, ([0-9.]+) px after", how)[0]] if "before" in how else []
        res[name] = {"tip10": tip10, "depth": depth, "rectification": how.split(":")[0],
                     "before_px": nums[0] if nums else None, "after_px": nums[1] if nums else None}
    return res


DATE = __import__("datetime").date.today().isoformat()
LOAD = os.getloadavg()[0]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--scale", type=float, default=0.5)
    ap.add_argument("--kinds", default=",".join(KINDS))
    ap.add_argument("--out", default="target/uncalibrated-sweep")
    ap.add_argument("--synth", default="target/release/stereo-synth")
    ap.add_argument("--track", default="target/release/forceps-track")
    ap.add_argument("--json")
    args = ap.parse_args()
    results = []
    for kind in args.kinds.split(","):
        for seed in range(1, args.seeds + 1):
            r = run_one(args, kind, seed)
            results.append(r)
            cells = []
            for n in ("aligned", "estimated", "unchecked"):
                x = r[n]
                cells.append(f"{n} " + (f"tip10 {x['tip10']:.2f} depth {100 * x['depth']:.1f}%" if "error" not in x else "ERROR " + x["error"][:80]))
            e = r["estimated"]
            print(f"{kind} seed {seed} {r['misalignment']}: " + "; ".join(cells)
                  + (f"; rows {e.get('before_px')} -> {e.get('after_px')} px ({e.get('rectification')})" if "error" not in e else ""), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"date": DATE, "load_before": LOAD, "frames": args.frames, "scale": args.scale,
                       "runs": results}, f, indent=1)


if __name__ == "__main__":
    main()
