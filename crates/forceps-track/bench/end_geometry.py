#!/usr/bin/env python3
"""Which point of the jaws keeps a steady offset to the true tip, with a perfect outline?

An offline study on the renders of `sweep.py` (their instrument masks and ground truth), not
a run of the tool. Per frame, the instrument's pixels are the mask's beyond a quarter of the
jaw length from the true hinge along the true axis (hinge -> tip) and within 1.5 jaw lengths
of the hinge, split into two jaws by the side of the axis they lie on. Each candidate point is
computed from those pixels; its offset to the true tip, in the axis's frame (along, across),
is compared with frame 0's: the drift is what a frame-0 offset (the tool's `--bbox` offset)
leaves as error. Printed: per video the median and worst drift of each candidate, and per
kind the median over videos of the median drift.

Candidates (the ends of each jaw are the mean of its 3 % of pixels farthest in a direction):
  jaw_axis    each jaw's end along that jaw's principal axis, the midpoint of the two
  shaft_axis  each jaw's end along the shaft axis, the midpoint
  centre_line the farthest 3 % along the shaft axis, midway between the 5 and 95 % quantiles
              across it (the tool's rule without two jaws)
  centre_z    centre_line, its frame-0 offset scaled by the true depth ratio z0 / z
  lateral     each jaw's 3 % of pixels farthest from the axis, the midpoint

Also printed per kind: how far the mask reaches beyond the true jaw ends along each jaw
(frame 0, median over videos), the part of the plate's end the true end does not mark.

Usage: end_geometry.py [--out target/forceps-sweep] [--kinds grasper,scissors] [--frames 40]
Needs numpy and OpenCV's Python bindings (Debian: python3-numpy python3-opencv).
"""
import argparse
import csv
import glob
import os
import statistics

import cv2
import numpy as np

CANDIDATES = ["jaw_axis", "shaft_axis", "centre_line", "centre_z", "lateral"]


def top_mean(pts, direction, share=0.03):
    t = pts @ direction
    k = max(1, int(len(t) * share))
    return pts[np.argpartition(-t, k - 1)[:k]].mean(0)


def principal(pts):
    c = pts - pts.mean(0)
    return np.linalg.eigh(c.T @ c)[1][:, 1]


def mask_points(mask):
    """The mask's pixel centres, an (n, 2) array of (u, v)."""
    ys, xs = np.nonzero(mask)
    return np.stack([xs + 0.5, ys + 0.5], 1)


def truth_point(row, name):
    return np.array([float(row[name + "_u"]), float(row[name + "_v"])])


def points(mask, row):
    hinge, tip = truth_point(row, "hinge"), truth_point(row, "tip")
    length = np.linalg.norm(truth_point(row, "end1") - hinge)
    axis = (tip - hinge) / np.linalg.norm(tip - hinge)
    across = np.array([-axis[1], axis[0]])
    pts = mask_points(mask)
    a, b = (pts - hinge) @ axis, (pts - hinge) @ across
    keep = (a > 0.25 * length) & (np.hypot(a, b) < 1.5 * length)
    jaws = [pts[keep & (b > 0)], pts[keep & (b <= 0)]]
    if min(len(j) for j in jaws) < 20:
        return None
    out = {}
    ends = {"jaw_axis": [], "shaft_axis": [], "lateral": []}
    for j in jaws:
        p = principal(j)
        ends["jaw_axis"].append(top_mean(j, p if p @ axis > 0 else -p))
        ends["shaft_axis"].append(top_mean(j, axis))
        side = np.abs((j - hinge) @ across)
        k = max(1, int(len(side) * 0.03))
        ends["lateral"].append(j[np.argpartition(-side, k - 1)[:k]].mean(0))
    for name, (e1, e2) in ends.items():
        out[name] = (e1 + e2) / 2
    inst = pts[keep]
    bb = (inst - hinge) @ across
    lo, hi = np.quantile(bb, [0.05, 0.95])
    along = (top_mean(inst, axis) - hinge) @ axis
    out["centre_line"] = hinge + along * axis + (lo + hi) / 2 * across
    out["centre_z"] = out["centre_line"]
    return tip, axis, across, out


def beyond_ends(mask, row):
    """How far the mask reaches past each true jaw end along the jaw, px."""
    hinge = truth_point(row, "hinge")
    pts = mask_points(mask)
    out = []
    for k in ("end1", "end2"):
        e = truth_point(row, k)
        length = np.linalg.norm(e - hinge)
        d = (e - hinge) / length
        t = (pts - hinge) @ d
        off = np.abs((pts - hinge) @ np.array([-d[1], d[0]]))
        sel = (off < 0.1 * length + 3) & (t > 0)
        if sel.any():
            out.append(t[sel].max() - length)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="target/forceps-sweep", help="the renders of sweep.py")
    ap.add_argument("--kinds", default="bipolar-forceps,grasper,scissors,needle-driver")
    ap.add_argument("--frames", type=int, default=40)
    a = ap.parse_args()
    for kind in a.kinds.split(","):
        medians = {c: [] for c in CANDIDATES}
        reach = []
        for vd in sorted(glob.glob(os.path.join(a.out, f"{kind}-*-{a.frames}f-x1"))):
            truth = list(csv.DictReader(open(os.path.join(vd, "ground_truth.csv"))))
            offsets = {c: [] for c in CANDIDATES}
            z0 = None
            for i, row in enumerate(truth):
                mask = cv2.imread(os.path.join(vd, "mask", f"{i:06d}.png"), cv2.IMREAD_GRAYSCALE)
                if mask is None:
                    continue
                if i == 0:
                    reach += beyond_ends(mask, row)
                got = points(mask, row)
                if got is None:
                    continue
                tip, axis, across, pts = got
                z = float(row["tip_z_mm"])
                z0 = z0 or z
                for c in CANDIDATES:
                    o = tip - pts[c]
                    scale = z / z0 if c == "centre_z" else 1.0
                    offsets[c].append((o @ axis * scale, o @ across * scale))
            if not offsets["jaw_axis"]:
                continue
            cells = []
            for c in CANDIDATES:
                o = np.array(offsets[c])
                drift = np.hypot(*(o - o[0]).T)
                medians[c].append(float(np.median(drift)))
                cells.append(f"{c} {np.median(drift):5.1f} / {drift.max():5.1f}")
            print(f"{os.path.basename(vd):28s} drift median / worst px: " + ", ".join(cells))
        if medians["jaw_axis"]:
            print(f"== {kind}: median over {len(medians['jaw_axis'])} videos of the median drift, px: "
                  + ", ".join(f"{c} {statistics.median(medians[c]):.2f}" for c in CANDIDATES))
            print(f"== {kind}: the mask reaches {statistics.median(reach):.1f} px (median; "
                  f"{min(reach):.1f}-{max(reach):.1f}) past the true jaw ends along the jaws on frame 0")


if __name__ == "__main__":
    main()
