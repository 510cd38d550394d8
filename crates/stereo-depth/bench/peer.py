#!/usr/bin/env python3
"""The Python OpenCV peer of stereo-depth's benchmark, three peers a user could write in a few
lines, on the shared cones and KITTI #70 pairs:

- plain: StereoSGBM with its usual settings (MODE_SGBM_3WAY, blockSize 5, P1 = 8*5*5,
  P2 = 32*5*5, uniquenessRatio 10, speckle 100/2, disp12MaxDiff 1) on grey images;
- wls: the same plus the ximgproc WLS filter (lambda 8000, sigma 1.5) with a right matcher;
- dense: the strongest OpenCV-only peer we found: SGBM + WLS with its right matcher (whose
  left-right consistency is the check: it drives WLS's confidence) + background hole filling
  along rows (each invalid run takes the smaller, farther, of its two valid neighbours, as
  KITTI's devkit interpolates before scoring), so it is dense like the tool. An explicit 1 px
  left-right check before WLS was tried and is worse (cones 18.5 %, KITTI 14.3 % D1).

Each row reports the error over every pixel with ground truth (a missing estimate counts as an
error), the error over the pixels the method estimates, and the density, so density is told
apart from accuracy. The conversion to grey is inside the timed region (as in the tool);
OpenCV's thread count is set with cv2.setNumThreads and reported.

Usage: python3 crates/stereo-depth/bench/peer.py DATA_DIR [RUNS] [THREADS]   (prints JSON)
"""
import json
import os
import sys
import time

import cv2
import numpy as np


def evaluate(d, gt, kitti):
    has = gt > 0
    err = np.abs(d - gt)
    bad = (err > 3) & (err > 0.05 * gt) if kitti else err > 1
    valid = np.isfinite(d)
    bad_all = bad | ~valid
    est = has & valid
    return {
        "error_all_pct": 100.0 * bad_all[has].mean(),
        "error_estimated_pct": 100.0 * bad[est].mean() if est.any() else float("nan"),
        "density_pct": 100.0 * valid[has].mean(),
    }


def fill_background(d):
    """Fill each invalid run of a row with min(left, right valid neighbour) (KITTI devkit's
    background interpolation); runs at a border take the one neighbour they have."""
    out = d.copy()
    for row in out:
        valid = np.isfinite(row)
        if not valid.any():
            continue
        idx = np.arange(row.size)
        left_idx = np.maximum.accumulate(np.where(valid, idx, -1))
        right_idx = np.minimum.accumulate(np.where(valid, idx, row.size)[::-1])[::-1]
        holes = ~valid
        left_val = np.where(left_idx >= 0, row[np.clip(left_idx, 0, None)], np.inf)
        right_val = np.where(right_idx < row.size, row[np.clip(right_idx, None, row.size - 1)], np.inf)
        row[holes] = np.minimum(left_val, right_val)[holes]
    return out


def run(left, right, gt, nd, kitti, runs, variant):
    sgbm = cv2.StereoSGBM_create(0, nd, 5, P1=8 * 25, P2=32 * 25, disp12MaxDiff=1, preFilterCap=63,
                                 uniquenessRatio=10, speckleWindowSize=100, speckleRange=2,
                                 mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
    if variant != "plain":
        right_matcher = cv2.ximgproc.createRightMatcher(sgbm)
        filt = cv2.ximgproc.createDisparityWLSFilter(sgbm)
        filt.setLambda(8000.0)
        filt.setSigmaColor(1.5)
    times = []
    for i in range(runs + 1):
        t = time.perf_counter()
        l = cv2.cvtColor(left, cv2.COLOR_BGR2GRAY)
        r = cv2.cvtColor(right, cv2.COLOR_BGR2GRAY)
        dl = sgbm.compute(l, r)
        if variant == "plain":
            d = dl.astype(np.float32) / 16.0
            d[dl < 0] = np.inf
        else:
            dr = right_matcher.compute(r, l)
            f = filt.filter(dl, left, None, dr)  # guided by the colour left image
            d = f.astype(np.float32) / 16.0
            d[f < 0] = np.inf
            if variant == "dense":
                d = fill_background(d)
        if i > 0:
            times.append((time.perf_counter() - t) * 1e3)
    out = evaluate(d, gt, kitti)
    out["ms"] = float(np.median(times))
    return out


def main():
    data = sys.argv[1] if len(sys.argv) > 1 else os.environ.get("STEREO_DATA", "../shared/data")
    runs = int(sys.argv[2]) if len(sys.argv) > 2 else 7
    if len(sys.argv) > 3:
        cv2.setNumThreads(int(sys.argv[3]))
    s = os.path.join(data, "stereo")
    out = {"peer": "python", "opencv": cv2.__version__, "threads": cv2.getNumThreads(), "runs": runs}
    cones = os.path.join(s, "middlebury2003-cones")
    kitti = os.path.join(s, "kitti2012-000070")
    pairs = {
        "cones": (cv2.imread(os.path.join(cones, "im2.png")), cv2.imread(os.path.join(cones, "im6.png")),
                  cv2.imread(os.path.join(cones, "disp2.png"), cv2.IMREAD_UNCHANGED).astype(np.float32) / 4.0, 64, False),
        "kitti": (cv2.imread(os.path.join(kitti, "colored_0/000070_10.png")), cv2.imread(os.path.join(kitti, "colored_1/000070_10.png")),
                  cv2.imread(os.path.join(kitti, "disp_occ/000070_10.png"), cv2.IMREAD_UNCHANGED).astype(np.float32) / 256.0, 128, True),
    }
    for name, (l, r, gt, nd, is_kitti) in pairs.items():
        out[name] = {v: run(l, r, gt, nd, is_kitti, runs, v) for v in ("plain", "wls", "dense")}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
