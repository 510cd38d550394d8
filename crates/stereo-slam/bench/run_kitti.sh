#!/usr/bin/env bash
# stereo-slam against the SLAM paper's frame-to-frame design in OpenCV's Python bindings,
# in one go, on the shared KITTI clip: ATE RMSE (SE(3)-aligned, one formula for both:
# bench/ate.py) and frames/s of the whole run (image reading included) for each.
#
#   bash crates/stereo-slam/bench/run_kitti.sh [SEQUENCE_DIR] [RUNS] [OUT.json]
#
# Needs python3-opencv (Debian's, the same OpenCV 4.6 as the tools) and a release build
# (made here if missing). When scripts/bench_wheel.sh finds the pip wheel, the peer also runs
# on it (same script, frames and cv2.setNumThreads), as a third design in each round.
# RUNS (default 3) repeats them, alternating, and keeps each one's best time.
# OUT.json (or $BENCH_JSON): also write the figures there (bench/slam_json.py; scripts/bench.sh
# passes docs/bench/slam.json, from which scripts/bench_report.py makes the docs' tables).
set -euo pipefail
root="$(cd "$(dirname "$0")/../../.." && pwd)"
data="${STEREO_DATA:-$root/../shared/data}"
seq="${1:-$data/sequences/kitti-clip-a}"
runs="${2:-3}"
json="${3:-${BENCH_JSON:-}}"
load_before="$(cut -d' ' -f1 /proc/loadavg)"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
if ! /usr/bin/python3 -c 'import cv2' 2>/dev/null; then
    echo "needs Debian's python3-opencv: apt-get install -y python3-opencv" >&2
    exit 1
fi
(cd "$root" && cargo build --release -q -p stereo-slam)
bin="$root/target/release/stereo-slam"
py=/usr/bin/python3
wheel="$(bash "$root/scripts/bench_wheel.sh" 2> "$out/wheel-missing")"
frames=$(ls "$seq"/image_l/*.png | wc -l)
best_rust=""; best_py=""; best_wheel=""
for i in $(seq 1 "$runs"); do
    s=$(date +%s.%N)
    "$bin" --left "$seq/image_l/*.png" --right "$seq/image_r/*.png" --calib "$seq/calib.txt" \
        -o "$out/rust.txt" --format kitti -q > /dev/null
    e=$(date +%s.%N)
    t=$(echo "$e - $s" | bc)
    if [ -z "$best_rust" ] || (( $(echo "$t < $best_rust" | bc) )); then best_rust=$t; fi
    s=$(date +%s.%N)
    "$py" "$root/crates/stereo-slam/bench/peer_frame_to_frame.py" --left "$seq/image_l/*.png" \
        --right "$seq/image_r/*.png" --calib "$seq/calib.txt" -o "$out/python.txt" > "$out/python.log"
    e=$(date +%s.%N)
    t=$(echo "$e - $s" | bc)
    if [ -z "$best_py" ] || (( $(echo "$t < $best_py" | bc) )); then best_py=$t; fi
    if [ -n "$wheel" ]; then
        s=$(date +%s.%N)
        "$wheel" "$root/crates/stereo-slam/bench/peer_frame_to_frame.py" --left "$seq/image_l/*.png" \
            --right "$seq/image_r/*.png" --calib "$seq/calib.txt" -o "$out/wheel.txt" > "$out/wheel.log"
        e=$(date +%s.%N)
        t=$(echo "$e - $s" | bc)
        if [ -z "$best_wheel" ] || (( $(echo "$t < $best_wheel" | bc) )); then best_wheel=$t; fi
    fi
done
ate_rust=$("$py" "$root/crates/stereo-slam/bench/ate.py" "$out/rust.txt" "$seq/poses.txt")
ate_py=$("$py" "$root/crates/stereo-slam/bench/ate.py" "$out/python.txt" "$seq/poses.txt")
fps_rust=$(echo "scale=2; $frames / $best_rust" | bc)
fps_py=$(echo "scale=2; $frames / $best_py" | bc)
echo "sequence: $seq ($frames frames), best of $runs runs, wall clock of the whole process"
printf "%-44s %-52s %s\n" "design" "ATE" "frames/s"
printf "%-44s %-52s %s\n" "stereo-slam (default)" "$ate_rust" "$fps_rust"
printf "%-44s %-52s %s\n" "paper frame-to-frame, OpenCV Python" "$ate_py" "$fps_py"
"$py" "$root/scripts/cv_info.py" > "$out/peer-info.json"
wheel_args=()
if [ -n "$wheel" ]; then
    ate_wheel=$("$py" "$root/crates/stereo-slam/bench/ate.py" "$out/wheel.txt" "$seq/poses.txt")
    printf "%-44s %-52s %s\n" "the same on the pip wheel" "$ate_wheel" "$(echo "scale=2; $frames / $best_wheel" | bc)"
    "$wheel" "$root/scripts/cv_info.py" > "$out/wheel-info.json"
    wheel_args=(--wheel "$best_wheel" "$ate_wheel" "$out/wheel.log" "$out/wheel-info.json")
else
    echo "the pip wheel peer: $(cat "$out/wheel-missing")"
fi
echo "speed ratio: $(echo "scale=2; $fps_rust / $fps_py" | bc)x"
if [ -n "$json" ]; then
    "$py" "$root/crates/stereo-slam/bench/slam_json.py" "$json" "$seq" "$frames" "$runs" \
        "$best_rust" "$best_py" "$ate_rust" "$ate_py" "$(pkg-config --modversion opencv4)" \
        "${RAYON_NUM_THREADS:-$(nproc)}" "$load_before" "$out/python.log" "$out/summary.json" \
        "${wheel_args[@]}" --wheel-missing "$(cat "$out/wheel-missing")" --peer-info "$out/peer-info.json"
fi
