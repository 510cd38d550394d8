#!/usr/bin/env python3
"""stereo-calib on rendered chessboard sets with exact truth: the committed 12-view set
(calib-data/synthetic-9x6, truth.toml beside it) and a 30-view set rendered here
(`stereo-synth chessboard --seed 11 --views 30`, as tests/calibrate_synthetic.rs renders it),
each calibrated with the tool's defaults (joint refinement) and with `--fix-intrinsics`, and
compared with the true rig: signed relative error of fx and fy of each camera and of the
baseline, and the angle of R_est * R_true^T (the rig rotation's error), beside the one-sigma
uncertainty of fx and fy the report states. No Python peer: the truth is the reference.

Usage: python3 crates/stereo-calib/bench/rendered_bench.py [OUT.json]
Writes JSON (default docs/bench/calib_rendered.json); scripts/bench_report.py makes the table
of docs/stereo-calib.md ("Rendered sets with exact truth") from it.
"""
import datetime
import json
import math
import os
import subprocess
import sys
import tempfile
import tomllib

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
BIN = os.path.join(ROOT, "target", "release")
MODES = [("joint (default)", []), ("`--fix-intrinsics`", ["--fix-intrinsics"])]


def rig(path):
    with open(path, "rb") as f:
        c = tomllib.load(f)
    e = c["extrinsics"]
    return {
        "left": c["left"]["camera_matrix"],
        "right": c["right"]["camera_matrix"],
        "r": e["rotation_right_from_left"],
        "baseline_mm": math.sqrt(sum(x * x for x in e["translation_right_from_left_mm"])),
    }


def rotation_deg(a, b):
    """Angle of a * b^T, degrees."""
    trace = sum(a[i][k] * b[i][k] for i in range(3) for k in range(3))
    return math.degrees(math.acos(max(-1.0, min(1.0, (trace - 1.0) / 2.0))))


def errors(est, truth):
    rel = lambda a, b: 100.0 * (a - b) / b
    return {
        "fx_left_pct": rel(est["left"][0][0], truth["left"][0][0]),
        "fy_left_pct": rel(est["left"][1][1], truth["left"][1][1]),
        "fx_right_pct": rel(est["right"][0][0], truth["right"][0][0]),
        "fy_right_pct": rel(est["right"][1][1], truth["right"][1][1]),
        "baseline_pct": rel(est["baseline_mm"], truth["baseline_mm"]),
        "rotation_deg": rotation_deg(est["r"], truth["r"]),
    }


def main():
    out_path = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "docs", "bench", "calib_rendered.json")
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "stereo-calib", "-p", "stereo-synth"], check=True, cwd=ROOT)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        rendered = os.path.join(tmp, "views30")
        subprocess.run([os.path.join(BIN, "stereo-synth"), "chessboard", "--out", rendered, "--seed", "11",
                        "--views", "30", "-q"], check=True)
        sets = [("12 views", "calib-data/synthetic-9x6 (committed)", os.path.join(ROOT, "calib-data", "synthetic-9x6")),
                ("30 views", "stereo-synth chessboard --seed 11 --views 30", rendered)]
        for name, source, d in sets:
            truth = rig(os.path.join(d, "truth.toml"))
            for mode, flags in MODES:
                est = os.path.join(tmp, "est.toml")
                report = os.path.join(tmp, "report.json")
                subprocess.run([os.path.join(BIN, "stereo-calib"), "--left", os.path.join(d, "left_*.png"),
                                "--right", os.path.join(d, "right_*.png"), "--board", "9x6", "--square-mm", "25",
                                "-q", "-o", est, "--report", report] + flags, check=True)
                with open(report) as f:
                    r = json.load(f)
                sigma = {f"sigma_{k}_{side}_pct": 100.0 * r[side][f"std_{k}_px"] / r[side][f"{k}_px"]
                         for side in ("left", "right") for k in ("fx", "fy")}
                rows.append({"set": name, "source": source, "mode": mode, "flags": flags,
                             "pairs_used": r["pairs_used"], "pairs_total": r["pairs_total"], "rms_px": r["rms_px"],
                             **errors(rig(est), truth), **sigma})
    # The bounds, as tests/calibrate_synthetic.rs holds the 30-view set to them.
    bounds = {"focal_pct": 0.05, "baseline_pct": 0.05, "rotation_deg": 0.02}
    out = {"benchmark": "calib_rendered", "date": datetime.date.today().isoformat(), "bounds": bounds, "rows": rows}
    os.makedirs(os.path.dirname(out_path), exist_ok=True)
    with open(out_path + ".partial", "w") as f:
        json.dump(out, f, indent=1)
    os.replace(out_path + ".partial", out_path)
    print("rendered-set calibration benchmark written to", out_path)


if __name__ == "__main__":
    main()
