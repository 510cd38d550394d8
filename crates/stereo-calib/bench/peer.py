#!/usr/bin/env python3
"""Python/OpenCV peer of `stereo-calib calibrate`, the same steps done the usual way:
findChessboardCorners + cornerSubPix (11x11) for every image in turn, calibrateCamera per
camera, stereoCalibrate with CALIB_FIX_INTRINSIC, stereoRectify (alpha 0), and the mean
|y_left - y_right| of the rectified corners. Pairs by the number in the file name.

Runs on Debian's python3-opencv or on the pip wheel (`bash scripts/bench_wheel.sh --install`
prints its interpreter):
    /usr/bin/python3 crates/stereo-calib/bench/peer.py DIR COLSxROWS SQUARE_MM
Prints one JSON line: pairs_total, pairs_used, rms_px, left_rms_px, right_rms_px,
baseline_mm, fx_px, rectified_y_error_mean_px, seconds (detection + calibration),
detection_s, calibration_s.
"""
import glob
import json
import os
import re
import sys
import time

import cv2 as cv
import numpy as np



CRITERIA = (cv.TERM_CRITERIA_COUNT + cv.TERM_CRITERIA_EPS, 100, 1e-10)


def undistort(points, k, d, r, p):
    """undistortPoints run to convergence: OpenCV 4.x names it undistortPointsIter, 5.x
    takes the criteria as a keyword."""
    if hasattr(cv, "undistortPointsIter"):
        return cv.undistortPointsIter(points, k, d, r, p, CRITERIA)
    return cv.undistortPoints(points, k, d, R=r, P=p, criteria=CRITERIA)


def number(path):
    m = re.findall(r"\d+", os.path.splitext(os.path.basename(path))[0])
    return int(m[-1]) if m else None


def main():
    folder, board, square = sys.argv[1], sys.argv[2], float(sys.argv[3])
    cols, rows = (int(v) for v in board.lower().split("x"))
    cv.setNumThreads(int(os.environ.get("PEER_THREADS", "0")) or cv.getNumThreads())
    t0 = time.perf_counter()
    exts = ("*.png", "*.jpg", "*.jpeg")
    left = {number(p): p for e in exts for p in glob.glob(os.path.join(folder, "left" + e))}
    right = {number(p): p for e in exts for p in glob.glob(os.path.join(folder, "right" + e))}
    keys = sorted(set(left) & set(right))
    objp = np.zeros((cols * rows, 3), np.float32)
    objp[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    crit = (cv.TERM_CRITERIA_EPS + cv.TERM_CRITERIA_MAX_ITER, 30, 0.001)
    obj, pts_l, pts_r, size = [], [], [], None
    for k in keys:
        found = []
        for path in (left[k], right[k]):
            grey = cv.imread(path, cv.IMREAD_GRAYSCALE)
            size = grey.shape[::-1]
            ok, corners = cv.findChessboardCorners(
                grey, (cols, rows), cv.CALIB_CB_ADAPTIVE_THRESH | cv.CALIB_CB_NORMALIZE_IMAGE
            )
            if not ok:
                break
            found.append(cv.cornerSubPix(grey, corners, (11, 11), (-1, -1), crit))
        if len(found) == 2:
            obj.append(objp)
            pts_l.append(found[0])
            pts_r.append(found[1])
    t_detect = time.perf_counter() - t0
    rms_l, k1, d1, _, _ = cv.calibrateCamera(obj, pts_l, size, None, None)
    rms_r, k2, d2, _, _ = cv.calibrateCamera(obj, pts_r, size, None, None)
    rms, k1, d1, k2, d2, r, t, _, _ = cv.stereoCalibrate(
        obj, pts_l, pts_r, k1, d1, k2, d2, size, flags=cv.CALIB_FIX_INTRINSIC
    )
    r1, r2, p1, p2, _, _, _ = cv.stereoRectify(k1, d1, k2, d2, size, r, t, alpha=0)
    seconds = time.perf_counter() - t0
    dy = []
    for a, b in zip(pts_l, pts_r):
        ra = undistort(a, k1, d1, r1, p1)
        rb = undistort(b, k2, d2, r2, p2)
        dy.extend(np.abs(ra[:, 0, 1] - rb[:, 0, 1]).tolist())
    print(json.dumps({
        "pairs_total": len(set(left) | set(right)),
        "pairs_used": len(obj),
        "rms_px": rms,
        "left_rms_px": rms_l,
        "right_rms_px": rms_r,
        "baseline_mm": float(np.linalg.norm(t)),
        "fx_px": float(k1[0, 0]),
        "rectified_y_error_mean_px": float(np.mean(dy)),
        "seconds": seconds,
        "detection_s": t_detect,
        "calibration_s": seconds - t_detect,
    }))


if __name__ == "__main__":
    main()
