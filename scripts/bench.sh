#!/usr/bin/env bash
# Run every benchmark (the Rust tool and OpenCV's Python bindings in the same run), write their
# JSON to docs/bench/, then regenerate the tables of docs/benchmarks.md and the README's
# figures from it (scripts/bench_report.py).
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
python3 scripts/bench_report.py
