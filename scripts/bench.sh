#!/usr/bin/env bash
# Run every benchmark (the Rust tool and OpenCV's Python bindings in the same run), write their
# JSON to docs/bench/, then regenerate every generated table of docs/ (benchmarks.md and the
# tools' pages) and the README's figures from it (scripts/bench_report.py). Took 30 min on a
# 2-core machine (2026-12-23, the pip wheel installed and the forceps-track sweep's 15 videos
# rendered in the run), before the tune searches gained their restarts and ran at three seeds:
# those now take about 50 min of it (eight searches, a budget of 9 min each), beside the
# forceps-track sweeps and the stereo-slam disparity-offset analysis (about 8 min). Up to about
# two hours on a busy machine. The forceps-track sweeps through other optics render 200 more
# videos the first time (about 25 min), and reuse them after.
# The default Python peer is Debian's python3-opencv (the same OpenCV build as the tools),
# installed here when missing; the pip wheel (opencv-contrib-python-headless, a newer OpenCV)
# is set up in target/bench-venv (scripts/bench_wheel.sh) and each peer runs a second time on
# it. If the wheel cannot be installed the run goes on without it and the tables say so.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
if ! /usr/bin/python3 -c "import cv2" 2>/dev/null; then
    echo "bench: installing python3-opencv (the Python peer on the tools' own OpenCV build)" >&2
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq python3-opencv >/dev/null
fi
echo "## the pip wheel peer"; wheel="$(bash scripts/bench_wheel.sh --install)"
if [ -n "$wheel" ]; then "$wheel" scripts/cv_info.py; else echo "not set up (above: why); the tables say so"; fi
echo "## stereo-depth"; bash crates/stereo-depth/bench/depth_bench.sh
echo "## stereo-calib"; /usr/bin/python3 crates/stereo-calib/bench/calib_bench.py
echo "## stereo-calib on rendered sets"; /usr/bin/python3 crates/stereo-calib/bench/rendered_bench.py
echo "## stereo-calib on rendered circle grids, centroid correction off and on (8 seeds each)"
BENCH_JSON="$PWD/docs/bench/circles.json" cargo run --release -q -p stereo-calib --example circle_sweep
echo "## forceps-track"; PYTHON="${PYTHON:-/usr/bin/python3}" bash crates/forceps-track/bench/run.sh
echo "## forceps-track on every instrument kind"; /usr/bin/python3 crates/forceps-track/bench/sweep.py --seeds 3 --frames 40 --paper --json docs/bench/sweep.json
echo "## forceps-track, 20 seeds of every instrument kind"; /usr/bin/python3 crates/forceps-track/bench/sweep.py --seeds 20 --frames 40 --json docs/bench/sweep20.json
echo "## forceps-track, the same scenes through other optics"
/usr/bin/python3 crates/forceps-track/bench/sweep.py --seeds 20 --frames 40 --focal-px 900 --baseline-mm 5 --json docs/bench/sweep_f900.json
/usr/bin/python3 crates/forceps-track/bench/sweep.py --seeds 20 --frames 40 --focal-px 1400 --baseline-mm 4 --json docs/bench/sweep_f1400.json
echo "## forceps-track: cost and accuracy against the box's size"; /usr/bin/python3 crates/forceps-track/bench/box_sizes.py --first-seed 2 --seeds 3 --frames 40 --json docs/bench/box_sizes.json
echo "## forceps-track without calibration"; /usr/bin/python3 crates/forceps-track/bench/uncalibrated_sweep.py --seeds 5 --frames 30 --json docs/bench/uncalibrated.json
echo "## stereo-synth"; bash crates/stereo-synth/bench/render_bench.sh
echo "## stereo-slam"; bash crates/stereo-slam/bench/run_kitti.sh "" 3 docs/bench/slam.json
echo "## stereo-slam: the disparity-offset analysis"; /usr/bin/python3 crates/stereo-slam/bench/analysis.py docs/bench/slam_analysis.json
echo "## stereo-depth tune (four searches at three seeds, up to 9 min each)"; bash crates/stereo-depth/bench/tune_bench.sh
python3 scripts/bench_report.py
