#!/usr/bin/env bash
# Calibration time and quality: `stereo-calib calibrate` (release build) against the
# Python/OpenCV peer (bench/peer.py: the same steps, detection in sequence) on both real
# chessboard sets, in one run. Prints a Markdown table.
#
# From the repository root:
#   python3 -m venv .venv && .venv/bin/pip install opencv-contrib-python-headless numpy   # once
#   crates/stereo-calib/bench/calib_bench.sh            # REPEAT=5 by default
#
# STEREO_DATA points at the shared data (default ../shared/data). Times are medians of
# REPEAT runs. "detect", "calib" and "in-process" are measured inside each program (from
# the first image read to stereoRectify; ours also computes the report's quality figures);
# "wall" is the whole process, start-up (library loading, Python import) included.
set -euo pipefail

cd "$(dirname "$0")/../../.."
DATA="${STEREO_DATA:-../shared/data}"
REPEAT="${REPEAT:-5}"
PY="${PYTHON:-.venv/bin/python}"
if [[ ! -x "$PY" ]]; then
    echo "no Python venv at $PY: python3 -m venv .venv && .venv/bin/pip install opencv-contrib-python-headless numpy" >&2
    exit 1
fi
cargo build --release -q -p stereo-calib
BIN=target/release/stereo-calib
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT

median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }
json() { "$PY" -c "import json,sys; d=json.load(open(sys.argv[1])); print(eval(sys.argv[2], {}, d))" "$1" "$2"; }
now() { date +%s.%N; }

echo "| set | tool | pairs used | stereo RMS px | baseline | rect. mean dy px | detect s | calib s | in-process s | wall s |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for spec in "opencv-9x6:1" "webcam-9x6-24mm:24.23"; do
    set_name="${spec%%:*}"
    square="${spec##*:}"
    dir="$DATA/calib/$set_name"
    : > "$TMP/ours.txt"
    : > "$TMP/ours1.txt"
    : > "$TMP/peer.txt"
    for _ in $(seq "$REPEAT"); do
        for threads in 0 1; do
            out="$TMP/ours.txt"
            [[ $threads == 1 ]] && out="$TMP/ours1.txt"
            start=$(now)
            "$BIN" --left "$dir/left*.jpg" --right "$dir/right*.jpg" --board 9x6 --square-mm "$square" \
                -q --report "$TMP/report$threads.json" --threads "$threads"
            end=$(now)
            echo "$(json "$TMP/report$threads.json" "timing['detection_s']") $(json "$TMP/report$threads.json" "timing['calibration_s']") \
$(json "$TMP/report$threads.json" "timing['total_s']") $(echo "$end - $start" | bc -l)" >> "$out"
        done
        start=$(now)
        "$PY" crates/stereo-calib/bench/peer.py "$dir" 9x6 "$square" > "$TMP/peer.json"
        end=$(now)
        echo "$(json "$TMP/peer.json" detection_s) $(json "$TMP/peer.json" calibration_s) \
$(json "$TMP/peer.json" seconds) $(echo "$end - $start" | bc -l)" >> "$TMP/peer.txt"
    done
    col() { awk -v c="$2" '{print $c}' "$1" | median; }
    for who in ours ours1 peer; do
        case $who in
            ours) f="$TMP/report0.json"; name="stereo-calib (2 threads)" ;;
            ours1) f="$TMP/report1.json"; name="stereo-calib --threads 1" ;;
            peer) f="$TMP/peer.json"; name="OpenCV Python peer" ;;
        esac
        printf "| %s | %s | %s/%s | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f |\n" "$set_name" "$name" \
            "$(json "$f" pairs_used)" "$(json "$f" pairs_total)" "$(json "$f" rms_px)" "$(json "$f" baseline_mm)" \
            "$(json "$f" rectified_y_error_mean_px)" "$(col "$TMP/$who.txt" 1)" "$(col "$TMP/$who.txt" 2)" \
            "$(col "$TMP/$who.txt" 3)" "$(col "$TMP/$who.txt" 4)"
    done
    for c in 1 2 3 4; do
        r[$c]=$(echo "$(col "$TMP/peer.txt" $c) / $(col "$TMP/ours.txt" $c)" | bc -l)
    done
    printf "| %s | **peer / ours** (2 threads) | | | | | %.2f | %.2f | %.2f | %.2f |\n" "$set_name" "${r[1]}" "${r[2]}" "${r[3]}" "${r[4]}"
    printf "| %s | **1 thread / 2 threads** (ours) | | | | | %.2f | | | |\n" "$set_name" \
        "$(echo "$(col "$TMP/ours1.txt" 1) / $(col "$TMP/ours.txt" 1)" | bc -l)"
done
echo
echo "cores: $(nproc); load average before: $(cut -d' ' -f1-3 /proc/loadavg); OpenCV (Rust, system): $(pkg-config --modversion opencv4 2>/dev/null || echo '?'); OpenCV (Python): $("$PY" -c 'import cv2; print(cv2.__version__)')"
