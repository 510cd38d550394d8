#!/usr/bin/env python3
"""Write the result of bench/run_kitti.sh as JSON (docs/bench/slam.json by default), for
scripts/bench_report.py to make the tables of docs/benchmarks.md and docs/stereo-slam.md.

  slam_json.py OUT.json SEQUENCE FRAMES RUNS TOOL_S PEER_S TOOL_ATE PEER_ATE TOOL_OPENCV
               TOOL_THREADS LOAD_BEFORE PEER_LOG TOOL_SUMMARY
               [--wheel WHEEL_S WHEEL_ATE WHEEL_LOG WHEEL_INFO] [--wheel-missing WHY] [--peer-info INFO]

TOOL_S / PEER_S: best wall-clock time of the whole process over RUNS runs; TOOL_ATE /
PEER_ATE: the line bench/ate.py prints; PEER_LOG: the peer's own last line (frames, time,
OpenCV version, threads); TOOL_SUMMARY: the tool's summary.json of its last run.
--wheel: the same peer on the pip wheel (its best time, ATE line, last line and
scripts/cv_info.py's JSON), a third row; --wheel-missing: why it did not run; --peer-info:
scripts/cv_info.py's JSON for the Debian peer.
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
    extra = sys.argv[14:]
    wheel, wheel_missing, peer_info = None, "not run", {}
    while extra:
        if extra[0] == "--wheel":
            wheel, extra = extra[1:5], extra[5:]
        elif extra[0] == "--peer-info":
            peer_info, extra = json.load(open(extra[1])), extra[2:]
        elif extra[0] == "--wheel-missing":
            wheel_missing, extra = extra[1] or wheel_missing, extra[2:]
        else:
            sys.exit(f"slam_json.py: unexpected argument {extra[0]!r}")
    frames, runs, tool_s, peer_s = int(frames), int(runs), float(tool_s), float(peer_s)
    t_ate, t_pct, path_m = ate_fields(tool_ate)
    p_ate, p_pct, _ = ate_fields(peer_ate)
    words = open(peer_log).read().split()
    peer = dict(zip(words[0::2], words[1::2]))
    summary = json.load(open(tool_summary))
    rows = [
        {
            "design": "stereo-slam, defaults (sparse depth, local map, motion-only refinement, calibration check)",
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
            **({"label": peer_info["label"], "parallel_framework": peer_info["parallel_framework"]} if peer_info else {}),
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
    if wheel:
        w_s, w_ate, w_log, w_info = wheel
        w_s = float(w_s)
        w_rmse, w_pct, _ = ate_fields(w_ate)
        words = open(w_log).read().split()
        w = dict(zip(words[0::2], words[1::2]))
        info = json.load(open(w_info))
        rows.append({
            "design": f"the same, pip wheel (OpenCV {w['opencv']})",
            "who": "peer-wheel",
            "python": info["python"],
            "label": info["label"],
            "opencv": w["opencv"],
            "parallel_framework": info["parallel_framework"],
            "threads": int(w["threads"]),
            "threads_note": f"cv2.setNumThreads({w['threads']}), one Python thread",
            "frames": frames,
            "ate_rmse_m": w_rmse,
            "ate_pct_of_path": w_pct,
            "wall_s": w_s,
            "frames_per_s": frames / w_s,
            "frames_per_s_in_process": float(w["fps"]),
        })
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
        "timing": f"best of {runs} runs each, tool and {'peers' if wheel else 'peer'} alternating, wall clock of the whole process (image reading included)",
        "ate": "RMSE over every frame's position after SE(3) Umeyama alignment, no scale (bench/ate.py, the same for both)",
        "rows": rows,
        "speed_ratio": rows[0]["frames_per_s"] / rows[1]["frames_per_s"],
        "tool_time_ms": summary.get("time_ms"),
        "wheel_missing": None if wheel else wheel_missing,
    }
    os.makedirs(os.path.dirname(os.path.abspath(dest)), exist_ok=True)
    with open(dest + ".partial", "w") as f:
        json.dump(out, f, indent=1)
    os.replace(dest + ".partial", dest)
    print("stereo-slam benchmark written to", dest, file=sys.stderr)


if __name__ == "__main__":
    main()
