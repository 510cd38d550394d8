#!/usr/bin/env python3
"""Compare a track CSV (forceps-track's, or paper_pipeline.py's) with the ground truth.

Truth: stereo-synth's ground_truth.csv (frame,tip_u,tip_v,tip_z_mm,...) or the drawn test
video's truth.csv (frame,tip_u,tip_v,disparity_px,depth_mm).
Prints one JSON line: frames, near_10px (fraction of frames whose box centre is within
NEAR_PX of the true tip, scaled by --scale), depth_median_rel_err, tip_median_px (when the
CSV has tip columns).
Setup: python3 -m venv .venv && .venv/bin/pip install opencv-contrib-python-headless numpy
"""
import argparse
import csv
import json
import math

NEAR_PX = 10.0


def rows(path):
    # Plain CSV (forceps-track writes no comment lines; its notes are in the JSON summary).
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def num(r, k):
    v = r.get(k, "")
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def median(v):
    v = sorted(v)
    return v[len(v) // 2] if v else None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("track")
    ap.add_argument("truth")
    ap.add_argument("--scale", type=float, default=1.0, help="video scale (the 10 px bound scales with it)")
    a = ap.parse_args()
    truth = {int(r["frame"]): r for r in rows(a.truth)}
    near, n, derr, terr = 0, 0, [], []
    for r in rows(a.track):
        t = truth.get(int(r["frame"]))
        if t is None:
            continue
        n += 1
        tu, tv = float(t["tip_u"]), float(t["tip_v"])
        tz = num(t, "tip_z_mm") or num(t, "depth_mm")
        bx, by, bw, bh = (num(r, k) for k in ("box_x", "box_y", "box_w", "box_h"))
        if None not in (bx, by, bw, bh):
            cu, cv = bx + bw / 2 - 0.5, by + bh / 2 - 0.5
            if math.hypot(cu - tu, cv - tv) <= NEAR_PX * a.scale:
                near += 1
        z = num(r, "depth_mm")
        if z is not None and tz:
            derr.append(abs(z - tz) / tz)
        u, v = num(r, "tip_x"), num(r, "tip_y")
        if u is not None and v is not None:
            terr.append(math.hypot(u - tu, v - tv))
    print(json.dumps({
        "frames": n,
        "near_10px": near / n if n else 0.0,
        "depth_frames": len(derr),
        "depth_median_rel_err": median(derr),
        "tip_median_px": median(terr),
    }))


if __name__ == "__main__":
    main()
