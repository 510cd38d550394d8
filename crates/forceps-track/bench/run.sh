#!/usr/bin/env bash
# forceps-track benchmark: the tool against the forceps paper's pipeline (Python + OpenCV,
# bench/paper_pipeline.py), in the same run, on a full-size 2600x1000 side-by-side video
# rendered by stereo-synth (moving forceps, known truth).
#
# Usage, from the repository root:
#   crates/forceps-track/bench/run.sh [FRAMES]        (default 150)
# Environment: PYTHON (default /usr/bin/python3, Debian's python3-opencv: the tool's own
# OpenCV build; the paper pipeline runs on it, and a second time on the pip wheel when
# scripts/bench_wheel.sh finds it, with the same script, video and thread count), BENCH_DIR (default target/forceps-bench), BENCH_JSON (default
# docs/bench/forceps.json; scripts/bench_report.py makes the docs' table from it).
#
# The first box is the size of the renderer's first jaw box, centred on the first frame's
# true tip (the box a user draws around the tip); later frames are only compared with the
# truth. Frames/s of the tool is its whole run (decode, tracking, disparity, CSV; the
# annotated video is measured separately); the paper pipeline's is its loop (decode,
# crop, resize, CSRT, full-frame SGBM, box mean).
set -euo pipefail
FRAMES=${1:-150}
LOAD_BEFORE=$(cut -d' ' -f1 /proc/loadavg)
PY=${PYTHON:-/usr/bin/python3}
OUT=${BENCH_DIR:-target/forceps-bench}
HERE=crates/forceps-track/bench
V=$OUT/video-$FRAMES

cargo build --release -q -p stereo-synth -p forceps-track
if [ ! -f "$V/ground_truth.csv" ]; then
  target/release/stereo-synth video --out "$V" --frames "$FRAMES" --scale 1.0
fi
read -r BBOX FOCAL BASELINE < <("$PY" - "$V" <<'PYEOF'
import csv, sys, tomllib
d = sys.argv[1]
g = next(csv.DictReader(open(f"{d}/ground_truth.csv")))
w, h = int(g["box_w"]), int(g["box_h"])
u, v = float(g["tip_u"]), float(g["tip_v"])
c = tomllib.load(open(f"{d}/calib.toml", "rb"))
t = c["extrinsics"]["translation_right_from_left_mm"]
print(f"{round(u + 0.5 - w / 2)},{round(v + 0.5 - h / 2)},{w},{h}", c["left"]["camera_matrix"][0][0], sum(x * x for x in t) ** 0.5)
PYEOF
)
echo "video $V: $FRAMES frames, first box $BBOX, focal $FOCAL px, baseline $BASELINE mm" >&2
TOOL=target/release/forceps-track
COMMON=(--video "$V/video.mp4" --layout "$V/layout.toml" --calib "$V/calib.toml" --bbox "$BBOX" -q)

"$TOOL" "${COMMON[@]}" -o "$OUT/track.csv" 2>/dev/null
"$TOOL" "${COMMON[@]}" -o "$OUT/track-annotated.csv" --annotated "$OUT/annotated.mp4" 2>/dev/null
WHEEL=$(bash scripts/bench_wheel.sh 2> "$OUT/wheel-missing")
rm -f "$OUT"/paper-wheel*.json
for peer in debian ${WHEEL:+wheel}; do
  if [ "$peer" = debian ]; then P=$PY; S=""; else P=$WHEEL; S="-wheel"; fi
  "$P" scripts/cv_info.py > "$OUT/info$S.json"
  "$P" "$HERE/paper_pipeline.py" "$V/video.mp4" --bbox "$BBOX" --focal-px "$FOCAL" --baseline-mm "$BASELINE" -o "$OUT/paper$S.csv" > "$OUT/paper$S.json"
  "$P" "$HERE/paper_pipeline.py" "$V/video.mp4" --bbox "$BBOX" --focal-px "$FOCAL" --baseline-mm "$BASELINE" -o "$OUT/paper-fixed$S.csv" --fixed > "$OUT/paper-fixed$S.json"
done

JSON=${BENCH_JSON:-docs/bench/forceps.json}
TOOL_OPENCV=$(pkg-config --modversion opencv4 2>/dev/null || echo unknown)
"$PY" - "$OUT" "$V" "$HERE" "$JSON" "$FRAMES" "$TOOL_OPENCV" "$LOAD_BEFORE" <<'PYEOF'
import cv2, datetime, json, os, subprocess, sys
out, v, here, dest, frames, tool_cv, load = sys.argv[1:8]
def ev(csv):
    r = subprocess.run([sys.executable, f"{here}/evaluate.py", csv, f"{v}/ground_truth.csv"], capture_output=True, text=True, check=True)
    return json.loads(r.stdout)
ours = json.load(open(f"{out}/track.json"))
ann = json.load(open(f"{out}/track-annotated.json"))
wheel = os.path.exists(f"{out}/paper-wheel.json")
rows = [
    {"pipeline": "forceps-track (CSV, summary, plot)", "who": "tool", "opencv": tool_cv,
     "frames_per_s": ours["frames_per_s"], **ev(f"{out}/track.csv")},
    {"pipeline": "forceps-track + annotated video", "who": "tool", "opencv": tool_cv,
     "frames_per_s": ann["frames_per_s"], **ev(f"{out}/track-annotated.csv")},
]
for suffix, who in (("", "peer"), ("-wheel", "peer-wheel")) if wheel else (("", "peer"),):
    info = json.load(open(f"{out}/info{suffix}.json"))
    lib = "" if who == "peer" else f", pip wheel (OpenCV {info['opencv']})"
    for name, stem in (("paper pipeline (as published)", "paper"), ("paper pipeline, flaws fixed", "paper-fixed")):
        p = json.load(open(f"{out}/{stem}{suffix}.json"))
        rows.append({"pipeline": name + lib, "who": who, "opencv": p["opencv"], "threads": p["threads"],
                     "python": info["python"], "label": info["label"], "parallel_framework": info["parallel_framework"],
                     "frames_per_s": p["frames_per_s"], **ev(f"{out}/{stem}{suffix}.csv")})
missing = open(f"{out}/wheel-missing").read().strip()
result = {
    "date": datetime.date.today().isoformat(),
    "cores": os.cpu_count(),
    "load_before": float(load),
    "frames": int(frames),
    "video": "stereo-synth video, 2600x1000 side by side",
    "peer_python": sys.executable,
    "rows": rows,
    "wheel_missing": None if wheel else missing or "not run",
    "tool_timing_ms_per_frame": ours["timing_ms_per_frame"],
    "tool_statuses": {k: ours[k] for k in ("parallel_measurements", "frames", "tracked", "suspect", "reacquired", "lost")},
}
with open(dest + ".partial", "w") as f:
    json.dump(result, f, indent=1)
os.replace(dest + ".partial", dest)
print(f"forceps-track bench: wrote {dest}", file=sys.stderr)
PYEOF
