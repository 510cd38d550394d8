#!/usr/bin/env bash
# Run every benchmark (Rust tool and OpenCV's Python bindings in the same run) and print
# their tables; docs/benchmarks.md collects the results.
# Needs the Python peer once: python3 -m venv .venv && .venv/bin/pip install opencv-contrib-python-headless numpy
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
if [ ! -x .venv/bin/python ]; then
    echo "bench: no Python peer: run  python3 -m venv .venv && .venv/bin/pip install opencv-contrib-python-headless numpy" >&2
    exit 1
fi
echo "## stereo-depth"; bash crates/stereo-depth/bench/depth_bench.sh
echo "## stereo-calib"; bash crates/stereo-calib/bench/calib_bench.sh
echo "## forceps-track"; bash crates/forceps-track/bench/run.sh
