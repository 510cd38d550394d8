#!/usr/bin/env python3
"""ATE RMSE after SE(3) Umeyama alignment (no scale), as evo's `evo_ape --align` computes it,
for a KITTI or TUM trajectory against KITTI ground truth with one pose per frame.

Usage: python3 crates/stereo-slam/bench/ate.py EST.txt GT.txt [--scale]
--scale also prints `scale_est_true`: the estimate's scale over the truth's, 1 / s of the Sim(3)
Umeyama alignment `gt = s R est + t` (above 1: the estimated path is too long; the "Umeyama
scale est/true" of docs/stereo-slam.md)."""
import sys

import numpy as np


def positions(path):
    rows = [[float(v) for v in l.split()] for l in open(path) if l.strip() and not l.startswith("#")]
    a = np.array(rows)
    return a[:, [3, 7, 11]] if a.shape[1] == 12 else a[:, 1:4]


def ate(est, gt):
    mu_e, mu_g = est.mean(0), gt.mean(0)
    cov = (gt - mu_g).T @ (est - mu_e) / len(est)
    u, _, vt = np.linalg.svd(cov)
    s = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        s[2, 2] = -1
    r = u @ s @ vt
    t = mu_g - r @ mu_e
    err = np.linalg.norm((r @ est.T).T + t - gt, axis=1)
    return np.sqrt((err ** 2).mean())


def umeyama_scale(est, gt):
    """s of the Sim(3) Umeyama alignment gt = s R est + t."""
    e, g = est - est.mean(0), gt - gt.mean(0)
    cov = g.T @ e / len(est)
    u, d, vt = np.linalg.svd(cov)
    s = np.ones(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        s[2] = -1
    return float((d * s).sum() / ((e ** 2).sum() / len(est)))


if __name__ == "__main__":
    est, gt = positions(sys.argv[1]), positions(sys.argv[2])
    path = np.linalg.norm(np.diff(gt, axis=0), axis=1).sum()
    e = ate(est, gt)
    line = f"ate_rmse_m {e:.4f} pct_of_path {100 * e / path:.3f} path_m {path:.2f}"
    if "--scale" in sys.argv[3:]:
        line += f" scale_est_true {1.0 / umeyama_scale(est, gt):.4f}"
    print(line)
