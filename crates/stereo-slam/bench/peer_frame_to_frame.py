#!/usr/bin/env python3
"""The SLAM paper's plain frame-to-frame design in OpenCV's Python bindings, built correctly.

Per frame: ORB (3000 features) on the left image, BFMatcher (Hamming, cross check) against
the previous frame's descriptors, StereoSGBM disparity of the previous frame (computed once
per frame and kept), 3D points of the previous key points from it, and solvePnPRansac of
those 3D points against the current 2D key points. The pose is chained frame to frame; no
map, no refinement. Writes a KITTI trajectory (camera-to-world, metres).

This is the peer stereo-slam is measured against (bench/run_kitti.sh); the matcher and SGBM
objects are built once, as the paper's pseudo-code does not.
"""
import argparse
import glob
import sys
import time

import cv2
import numpy as np


def read_kitti_calib(path):
    rows = []
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line:
                continue
            if ":" in line:
                name, line = line.split(":", 1)
            vals = [float(v) for v in line.split()]
            if len(vals) == 12:
                rows.append(np.array(vals).reshape(3, 4))
    if len(rows) < 2:
        sys.exit(f"{path}: expected two 3x4 projection matrices")
    p0, p1 = rows[0], rows[1]
    k = p0[:, :3]
    baseline = -p1[0, 3] / p1[0, 0]
    return k, baseline


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--left", required=True)
    ap.add_argument("--right", required=True)
    ap.add_argument("--calib", required=True)
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("--features", type=int, default=3000)
    ap.add_argument("--num-disparities", type=int, default=128)
    args = ap.parse_args()
    cv2.setNumThreads(2)
    lefts, rights = sorted(glob.glob(args.left)), sorted(glob.glob(args.right))
    if len(lefts) != len(rights) or not lefts:
        sys.exit(f"left/right counts differ or are empty: {len(lefts)} / {len(rights)}")
    k, baseline = read_kitti_calib(args.calib)
    f, cx, cy = k[0, 0], k[0, 2], k[1, 2]
    orb = cv2.ORB_create(args.features)
    bf = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True)
    block = 5
    sgbm = cv2.StereoSGBM_create(
        minDisparity=0, numDisparities=args.num_disparities, blockSize=block,
        P1=8 * block * block, P2=32 * block * block, disp12MaxDiff=1,
        uniquenessRatio=10, speckleWindowSize=100, speckleRange=2,
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
    t_world_cam = np.eye(4)
    poses = [t_world_cam.copy()]
    t0 = time.perf_counter()
    prev = None
    for i, (lp, rp) in enumerate(zip(lefts, rights)):
        left = cv2.imread(lp, cv2.IMREAD_GRAYSCALE)
        right = cv2.imread(rp, cv2.IMREAD_GRAYSCALE)
        kps, desc = orb.detectAndCompute(left, None)
        disp = sgbm.compute(left, right).astype(np.float32) / 16.0
        if prev is not None and desc is not None and prev[1] is not None:
            pk, pd, pdisp = prev
            matches = bf.match(pd, desc)
            obj, img = [], []
            for m in matches:
                u, v = pk[m.queryIdx].pt
                d = pdisp[int(round(v)), int(round(u))]
                if d <= 0.5:
                    continue
                z = f * baseline / d
                obj.append(((u - cx) * z / f, (v - cy) * z / f, z))
                img.append(kps[m.trainIdx].pt)
            if len(obj) >= 6:
                ok, rvec, tvec, inl = cv2.solvePnPRansac(
                    np.array(obj, np.float64), np.array(img, np.float64), k, None)
                if ok:
                    r, _ = cv2.Rodrigues(rvec)
                    t_cur_prev = np.eye(4)
                    t_cur_prev[:3, :3], t_cur_prev[:3, 3] = r, tvec.ravel()
                    t_world_cam = t_world_cam @ np.linalg.inv(t_cur_prev)
            poses.append(t_world_cam.copy())
        prev = (kps, desc, disp)
    elapsed = time.perf_counter() - t0
    with open(args.output, "w") as out:
        for p in poses:
            out.write(" ".join(f"{v:.9e}" for v in p[:3, :].ravel()) + "\n")
    print(f"frames {len(lefts)} time_s {elapsed:.3f} fps {len(lefts) / elapsed:.2f} "
          f"opencv {cv2.__version__} threads {cv2.getNumThreads()}")


if __name__ == "__main__":
    main()
