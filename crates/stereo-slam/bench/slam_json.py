#!/usr/bin/env python3
"""Write the result of bench/run_kitti.sh as JSON (docs/bench/slam.json by default), for
scripts/bench_report.py to make the tables of docs/benchmarks.md and docs/stereo-slam.md.

  slam_json.py OUT.json SEQUENCE FRAMES RUNS TOOL_S PEER_S TOOL_ATE PEER_ATE TOOL_OPENCV
               TOOL_THREADS LOAD_BEFORE PEER_LOG TOOL_SUMMARY

TOOL_S / PEER_S: best wall-clock time of the whole process over RUNS runs; TOOL_ATE /
PEER_ATE: the line bench/ate.py prints; PEER_LOG: the peer's own last line (frames, time,
OpenCV version, threads); TOOL_SUMMARY: the tool's summary.json of its last run.
"""
import datetime
import json
import os
import sys


def ate_fields(line):
    v = line.split()
    d = dict(zip(v[0::2], v[1::2]))
    return float(d["ate_rmse_m"]), float(d["pct_of_path"]), float(d["path_m"])


def main():
    (dest, seq, frames, runs, tool_s, peer_s, tool_ate, peer_ate, tool_cv, tool_threads,
     load_before, peer_log, tool_summary) = sys.argv[1:14]
    frames, runs, tool_s, peer_s = int(frames), int(runs), float(tool_s), float(peer_s)
    t_ate, t_pct, path_m = ate_fields(tool_ate)
    p_ate, p_pct, _ = ate_fields(peer_ate)
    words = open(peer_log).read().split()
    peer = dict(zip(words[0::2], words[1::2]))
    summary = json.load(open(tool_summary))
    rows = [
        {
            "design": "stereo-slam, defaults (sparse depth, local map, motion-only refinement)",
            "who": "tool",
            "opencv": tool_cv,
            "threads": int(tool_threads),
            "threads_note": f"rayon pool of {tool_threads} (left and right features in parallel) and OpenCV's default {tool_threads}",
            "frames": frames,
            "ate_rmse_m": t_ate,
            "ate_pct_of_path": t_pct,
            "wall_s": tool_s,
            "frames_per_s": frames / tool_s,
            "frames_per_s_in_process": summary.get("frames_per_s"),
        },
        {
            "design": "paper frame-to-frame, OpenCV Python (ORB 3000, BF cross check, SGBM, solvePnPRansac)",
            "who": "peer",
            "python": "/usr/bin/python3",
            "opencv": peer["opencv"],
            "threads": int(peer["threads"]),
            "threads_note": f"cv2.setNumThreads({peer['threads']}), one Python thread",
            "frames": frames,
            "ate_rmse_m": p_ate,
            "ate_pct_of_path": p_pct,
            "wall_s": peer_s,
            "frames_per_s": frames / peer_s,
            "frames_per_s_in_process": float(peer["fps"]),
        },
    ]
    out = {
        "benchmark": "slam",
        "date": datetime.date.today().isoformat(),
        "cores": os.cpu_count(),
        "load_before": float(load_before),
        "load_after": float(open("/proc/loadavg").read().split()[0]),
        "sequence": os.path.basename(os.path.normpath(seq)),
        "frames": frames,
        "path_m": path_m,
        "runs": runs,
        "timing": f"best of {runs} runs each, tool and peer alternating, wall clock of the whole process (image reading included)",
        "ate": "RMSE over every frame's position after SE(3) Umeyama alignment, no scale (bench/ate.py, the same for both)",
        "rows": rows,
        "speed_ratio": rows[0]["frames_per_s"] / rows[1]["frames_per_s"],
        "tool_time_ms": summary.get("time_ms"),
    }
    os.makedirs(os.path.dirname(os.path.abspath(dest)), exist_ok=True)
    with open(dest + ".partial", "w") as f:
        json.dump(out, f, indent=1)
    os.replace(dest + ".partial", dest)
    print("stereo-slam benchmark written to", dest, file=sys.stderr)


if __name__ == "__main__":
    main()
