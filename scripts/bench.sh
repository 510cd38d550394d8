#!/usr/bin/env bash
# Run every benchmark (the Rust tool and OpenCV's Python bindings in the same run), write their
# JSON to docs/bench/, then regenerate every generated table of docs/ (benchmarks.md and the
# tools' pages) and the README's figures from it (scripts/bench_report.py). Takes about 45 min,
# most of it the four `stereo-depth tune --auto` searches (up to 9 min each).
# The default Python peer is Debian's python3-opencv (the same OpenCV build as the tools),
# installed here when missing; a .venv with the pip wheel adds a second peer.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
if ! /usr/bin/python3 -c "import cv2" 2>/dev/null; then
    echo "bench: installing python3-opencv (the Python peer on the tools' own OpenCV build)" >&2
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq python3-opencv >/dev/null
fi
echo "## stereo-depth"; bash crates/stereo-depth/bench/depth_bench.sh
echo "## stereo-calib"; /usr/bin/python3 crates/stereo-calib/bench/calib_bench.py
echo "## forceps-track"; PYTHON="${PYTHON:-/usr/bin/python3}" bash crates/forceps-track/bench/run.sh
echo "## forceps-track without calibration"; /usr/bin/python3 crates/forceps-track/bench/uncalibrated_sweep.py --seeds 5 --frames 30 --json docs/bench/uncalibrated.json
echo "## stereo-synth"; bash crates/stereo-synth/bench/render_bench.sh
echo "## stereo-slam"; bash crates/stereo-slam/bench/run_kitti.sh "" 3 docs/bench/slam.json
echo "## stereo-depth tune (four searches of up to 9 min each)"; bash crates/stereo-depth/bench/tune_bench.sh
python3 scripts/bench_report.py
