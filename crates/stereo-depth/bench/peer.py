#!/usr/bin/env python3
"""The Python OpenCV peer of stereo-depth's benchmark: StereoSGBM with its usual settings
(MODE_SGBM_3WAY, blockSize 5, P1 = 8*5*5, P2 = 32*5*5, uniquenessRatio 10, speckle 100/2,
disp12MaxDiff 1, grey images), and the same plus the ximgproc WLS filter (lambda 8000,
sigma 1.5) with a right matcher. Prints JSON: error over all pixels with ground truth
(invalid = error), density, median milliseconds per pair.

Needs a venv: python3 -m venv .venv && .venv/bin/pip install opencv-contrib-python-headless numpy
Usage: .venv/bin/python crates/stereo-depth/bench/peer.py DATA_DIR [RUNS]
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
    invalid = ~np.isfinite(d)
    bad = bad | invalid
    return 100.0 * bad[has].mean(), 100.0 * (~invalid[has]).mean()


def run(left, right, gt, nd, kitti, runs, wls):
    l = cv2.cvtColor(left, cv2.COLOR_BGR2GRAY)
    r = cv2.cvtColor(right, cv2.COLOR_BGR2GRAY)
    sgbm = cv2.StereoSGBM_create(0, nd, 5, P1=8 * 25, P2=32 * 25, disp12MaxDiff=1, preFilterCap=63,
                                 uniquenessRatio=10, speckleWindowSize=100, speckleRange=2,
                                 mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
    if wls:
        right_matcher = cv2.ximgproc.createRightMatcher(sgbm)
        filt = cv2.ximgproc.createDisparityWLSFilter(sgbm)
        filt.setLambda(8000.0)
        filt.setSigmaColor(1.5)
    times = []
    for i in range(runs + 1):
        t = time.perf_counter()
        dl = sgbm.compute(l, r)
        if wls:
            dr = right_matcher.compute(r, l)
            dl = filt.filter(dl, left, None, dr)  # guided by the colour left image
        d = dl.astype(np.float32) / 16.0
        d[dl < 0] = np.inf
        if i > 0:
            times.append((time.perf_counter() - t) * 1e3)
    e, dens = evaluate(d, gt, kitti)
    return {"error": e, "density": dens, "ms": float(np.median(times))}


def main():
    data = sys.argv[1] if len(sys.argv) > 1 else os.environ.get("STEREO_DATA", "../shared/data")
    runs = int(sys.argv[2]) if len(sys.argv) > 2 else 7
    s = os.path.join(data, "stereo")
    out = {"opencv": cv2.__version__, "threads": cv2.getNumThreads()}
    cones = os.path.join(s, "middlebury2003-cones")
    kitti = os.path.join(s, "kitti2012-000070")
    pairs = {
        "cones": (cv2.imread(os.path.join(cones, "im2.png")), cv2.imread(os.path.join(cones, "im6.png")),
                  cv2.imread(os.path.join(cones, "disp2.png"), cv2.IMREAD_UNCHANGED).astype(np.float32) / 4.0, 64, False),
        "kitti": (cv2.imread(os.path.join(kitti, "colored_0/000070_10.png")), cv2.imread(os.path.join(kitti, "colored_1/000070_10.png")),
                  cv2.imread(os.path.join(kitti, "disp_occ/000070_10.png"), cv2.IMREAD_UNCHANGED).astype(np.float32) / 256.0, 128, True),
    }
    for name, (l, r, gt, nd, is_kitti) in pairs.items():
        out[name] = {
            "plain": run(l, r, gt, nd, is_kitti, runs, False),
            "wls": run(l, r, gt, nd, is_kitti, runs, True),
        }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
