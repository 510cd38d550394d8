#!/usr/bin/env python3
"""The forceps paper's pipeline (../shared/seeds/000_851cd47861b164c5.txt), as a peer for the
forceps-track benchmark: crop each side-by-side frame with the paper's crop table, track with
CSRT on a 500 px wide copy of the left view, compute StereoSGBM on the whole 1200x750 pair at
160 disparities, and average the disparity in the box into depth = baseline * focal / disparity.

By default the paper's flaws are reproduced as described in the issue (the 500 px box used
as is on the full-size disparity, the disparity array indexed as [x, y], invalid (negative)
disparities averaged in). --fixed corrects them (same cost), to show what they cost in accuracy.

Runs on Debian's python3-opencv (/usr/bin/python3) or the pip wheel (scripts/bench_wheel.sh).
Usage: paper_pipeline.py VIDEO --bbox X,Y,W,H --focal-px F --baseline-mm B -o paper.csv [--frames N] [--fixed]
Prints one JSON line: frames, seconds, frames_per_s, opencv (version), threads (OpenCV's).
"""
import argparse
import json
import sys
import time

import cv2
import numpy as np

LEFT = (60, 160, 1200, 750)  # x, y, w, h: the paper's crop table
RIGHT = (1340, 160, 1200, 750)
TRACK_WIDTH = 500


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("video")
    ap.add_argument("--bbox", required=True)
    ap.add_argument("--focal-px", type=float, required=True)
    ap.add_argument("--baseline-mm", type=float, required=True)
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("--frames", type=int, default=0)
    ap.add_argument("--fixed", action="store_true")
    a = ap.parse_args()
    cv2.setNumThreads(2)
    bx, by, bw, bh = [int(v) for v in a.bbox.split(",")]
    cap = cv2.VideoCapture(a.video)
    if not cap.isOpened():
        sys.exit(f"{a.video}: cannot open")
    window_size = 5
    sgbm = cv2.StereoSGBM_create(
        minDisparity=0, numDisparities=160, blockSize=window_size,
        P1=8 * 3 * window_size ** 2, P2=32 * 3 * window_size ** 2,
        disp12MaxDiff=1, uniquenessRatio=15, speckleWindowSize=0, speckleRange=2,
        preFilterCap=63, mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
    s = TRACK_WIDTH / LEFT[2]
    tracker = None
    rows = []
    t0 = time.perf_counter()
    n = 0
    while True:
        ok, frame = cap.read()
        if not ok or (a.frames and n >= a.frames):
            break
        x, y, w, h = LEFT
        imgL = frame[y:y + h, x:x + w]
        x, y, w, h = RIGHT
        imgR = frame[y:y + h, x:x + w]
        small = cv2.resize(imgL, (TRACK_WIDTH, int(round(LEFT[3] * s))))
        if tracker is None:
            tracker = cv2.TrackerCSRT_create()
            tracker.init(small, (int(round(bx * s)), int(round(by * s)), int(round(bw * s)), int(round(bh * s))))
            box = (bx * s, by * s, bw * s, bh * s)
            ok_t = True
        else:
            ok_t, box = tracker.update(small)
        grayL = cv2.cvtColor(imgL, cv2.COLOR_BGR2GRAY)
        grayR = cv2.cvtColor(imgR, cv2.COLOR_BGR2GRAY)
        disparity = sgbm.compute(grayL, grayR).astype(np.float32) / 16.0
        if a.fixed:
            fx, fy, fw, fh = [v / s for v in box]
            x0, y0 = int(fx), int(fy)
            patch = disparity[y0:y0 + int(fh), x0:x0 + int(fw)]
            patch = patch[patch > 0]
            d = float(np.median(patch)) if patch.size else float("nan")
            cu, cvv = fx + fw / 2 - 0.5, fy + fh / 2 - 0.5
            out_box = (fx, fy, fw, fh)
        else:
            x0, y0, ww, hh = [int(v) for v in box]
            patch = disparity[x0:x0 + ww, y0:y0 + hh]  # the paper's [x, y] indexing
            d = float(np.mean(patch)) if patch.size else float("nan")  # invalid values included
            cu, cvv = x0 + ww / 2 - 0.5, y0 + hh / 2 - 0.5  # 500 px box read as full-size
            out_box = (x0, y0, ww, hh)
        depth = a.baseline_mm * a.focal_px / d if d > 0 else float("nan")
        rows.append((n, "tracked" if ok_t else "lost", *out_box, cu, cvv, d, depth))
        n += 1
    secs = time.perf_counter() - t0
    with open(a.output, "w") as f:
        f.write("frame,status,box_x,box_y,box_w,box_h,centre_u,centre_v,disparity_px,depth_mm\n")
        for r in rows:
            f.write(",".join(str(v) for v in r) + "\n")
    print(json.dumps({"frames": n, "seconds": secs, "frames_per_s": n / secs if secs > 0 else 0.0,
                      "opencv": cv2.__version__, "threads": cv2.getNumThreads()}))


if __name__ == "__main__":
    main()
