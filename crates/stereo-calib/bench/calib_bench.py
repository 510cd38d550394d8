#!/usr/bin/env python3
"""Calibration benchmark: `stereo-calib calibrate` (release build) beside the Python/OpenCV
peer (bench/peer.py: findChessboardCorners + cornerSubPix 11x11 in sequence, calibrateCamera,
stereoCalibrate with CALIB_FIX_INTRINSIC, stereoRectify) on both real chessboard sets, in one
run. The tool is timed twice over: with its defaults (joint refinement, automatic window,
outlier rule) and with the peer's work (`--fix-intrinsics --subpix-window 11 --keep-outliers`),
each with one detection thread (as the peer) and with one per core; threads are stated as
numbers. Peers: Debian's python3-opencv (the same OpenCV 4.6 build as the tool) and, when
scripts/bench_wheel.sh finds it, the pip wheel (the same script on the same images, OpenCV's
default thread count on both; when it is missing the JSON says why: `wheel_missing`). Times
are medians of REPEAT runs; "in-process" is measured inside each program, "wall" is the whole
process.

Usage: python3 crates/stereo-calib/bench/calib_bench.py [OUT.json]   (env STEREO_DATA, REPEAT)
Writes JSON (default docs/bench/calib.json); scripts/bench_report.py makes the tables.
"""
import datetime
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
DATA = os.environ.get("STEREO_DATA", os.path.join(ROOT, "..", "shared", "data"))
REPEAT = int(os.environ.get("REPEAT", "5"))
BIN = os.path.join(ROOT, "target", "release", "stereo-calib")
PEER = os.path.join(ROOT, "crates", "stereo-calib", "bench", "peer.py")
SETS = [("opencv-9x6", "1"), ("webcam-9x6-24mm", "24.23")]
CORES = os.cpu_count() or 1


def timed(cmd):
    t = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    return time.perf_counter() - t


def tool_runs(d, square, flags, threads, tmp):
    report = os.path.join(tmp, "report.json")
    rows = []
    for _ in range(REPEAT):
        cmd = [BIN, "--left", os.path.join(d, "left*.jpg"), "--right", os.path.join(d, "right*.jpg"),
               "--board", "9x6", "--square-mm", square, "-q", "--report", report, "--threads", str(threads)] + flags
        wall = timed(cmd)
        r = json.load(open(report))
        t = r["timing"]
        rows.append((t["detection_s"], t["calibration_s"], t["total_s"], wall, r))
    return summarise(rows)


def peer_runs(python, d, square):
    rows = []
    for _ in range(REPEAT):
        t = time.perf_counter()
        out = subprocess.run([python, PEER, d, "9x6", square], check=True, capture_output=True, text=True).stdout
        wall = time.perf_counter() - t
        r = json.loads(out)
        rows.append((r["detection_s"], r["calibration_s"], r["seconds"], wall, r))
    res = summarise(rows)
    info = json.loads(subprocess.run([python, os.path.join(ROOT, "scripts", "cv_info.py")], check=True,
                                     capture_output=True, text=True).stdout)
    res.update(opencv=info["opencv"], python=info["python"], label=info["label"], opencv_threads=info["default_threads"],
               parallel_framework=info["parallel_framework"])
    return res


def summarise(rows):
    last = rows[-1][4]
    return {
        "detection_s": statistics.median(r[0] for r in rows),
        "calibration_s": statistics.median(r[1] for r in rows),
        "in_process_s": statistics.median(r[2] for r in rows),
        "wall_s": statistics.median(r[3] for r in rows),
        "pairs_used": last["pairs_used"],
        "pairs_total": last["pairs_total"],
        "rms_px": last["rms_px"],
        "baseline_mm": last["baseline_mm"],
        "rectified_y_error_mean_px": last["rectified_y_error_mean_px"],
        "rectified_y_error_max_px": last.get("rectified_y_error_max_px"),
        "left_rms_px": last["left_rms_px"],
        "right_rms_px": last["right_rms_px"],
        "fx_left_px": last["left"]["fx_px"] if "left" in last else last["fx_px"],
    }


def main():
    out_path = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "docs", "bench", "calib.json")
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "stereo-calib"], check=True, cwd=ROOT)
    load = os.getloadavg()[0]
    pythons = [("python3-opencv (Debian)", "/usr/bin/python3")]
    wheel = subprocess.run(["bash", os.path.join(ROOT, "scripts", "bench_wheel.sh")], capture_output=True, text=True)
    wheel_missing = wheel.stderr.strip() or "not run"
    if wheel.stdout.strip():
        pythons.append(("pip wheel", wheel.stdout.strip()))
        wheel_missing = None
    peer_equivalent = ["--fix-intrinsics", "--subpix-window", "11", "--keep-outliers"]
    opencv_tool = subprocess.run(["pkg-config", "--modversion", "opencv4"], capture_output=True, text=True).stdout.strip()
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, square in SETS:
            d = os.path.join(DATA, "calib", name)
            for label, flags in (("defaults", []), ("peer-equivalent", peer_equivalent)):
                for threads in (1, CORES):
                    r = tool_runs(d, square, flags, threads, tmp)
                    r.update(set=name, who="stereo-calib", flags=label, threads=threads, opencv=opencv_tool,
                             square_mm=float(square))
                    results.append(r)
            for label, python in pythons:
                r = peer_runs(python, d, square)
                if label == "pip wheel":
                    label = f"pip wheel (OpenCV {r['opencv']})"
                r.update(set=name, who="Python peer, " + label, flags="peer", threads=1, square_mm=float(square))
                results.append(r)
    out = {"benchmark": "calib", "date": datetime.date.today().isoformat(), "cores": CORES,
           "load_before": load, "repeat": REPEAT, "rows": results, "wheel_missing": wheel_missing}
    os.makedirs(os.path.dirname(out_path), exist_ok=True)
    with open(out_path + ".partial", "w") as f:
        json.dump(out, f, indent=1)
    os.replace(out_path + ".partial", out_path)
    print("calibration benchmark written to", out_path)


if __name__ == "__main__":
    main()
