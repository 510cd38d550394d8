#!/usr/bin/env python3
"""Compare a track CSV (forceps-track's, or paper_pipeline.py's) with the ground truth.

Truth: stereo-synth's ground_truth.csv (frame,tip_u,tip_v,tip_z_mm,...) or the drawn test
video's truth.csv (frame,tip_u,tip_v,disparity_px,depth_mm).
Prints one JSON line: frames; tip_near_10px, the fraction of frames whose *reported* point
(the tip columns when the CSV has them, else the box centre, which is what the paper's
pipeline reports) is within NEAR_PX of the true tip (scaled by --scale), and tip_median_px;
box_near_10px, the same for the box centre (which favours a tool that re-centres its box on
its own tip); depth_median_rel_err.
Needs only the standard library (run.sh runs it on /usr/bin/python3).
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
    near, tip_near, n, derr, terr = 0, 0, 0, [], []
    for r in rows(a.track):
        t = truth.get(int(r["frame"]))
        if t is None:
            continue
        n += 1
        tu, tv = float(t["tip_u"]), float(t["tip_v"])
        tz = num(t, "tip_z_mm") or num(t, "depth_mm")
        bx, by, bw, bh = (num(r, k) for k in ("box_x", "box_y", "box_w", "box_h"))
        centre = None
        if None not in (bx, by, bw, bh):
            centre = (bx + bw / 2 - 0.5, by + bh / 2 - 0.5)
            if math.hypot(centre[0] - tu, centre[1] - tv) <= NEAR_PX * a.scale:
                near += 1
        z = num(r, "depth_mm")
        if z is not None and tz:
            derr.append(abs(z - tz) / tz)
        u, v = num(r, "tip_x"), num(r, "tip_y")
        reported = (u, v) if u is not None and v is not None else centre
        if reported is not None:
            e = math.hypot(reported[0] - tu, reported[1] - tv)
            terr.append(e)
            if e <= NEAR_PX * a.scale:
                tip_near += 1
    print(json.dumps({
        "frames": n,
        "tip_near_10px": tip_near / n if n else 0.0,
        "box_near_10px": near / n if n else 0.0,
        "depth_frames": len(derr),
        "depth_median_rel_err": median(derr),
        "tip_median_px": median(terr),
    }))


if __name__ == "__main__":
    main()
