#!/usr/bin/env bash
# stereo-depth benchmark: every preset on the shared cones and KITTI pairs next to OpenCV's
# Python SGBM (usual settings, and with WLS) in the same run, then the kitti-clip-a batch
# throughput. Prints markdown (the source of docs/benchmarks-depth.md).
#
# Run from the repository root:   crates/stereo-depth/bench/depth_bench.sh [RUNS]
# Needs the Python peer's venv:   python3 -m venv .venv && .venv/bin/pip install opencv-contrib-python-headless numpy
# Shared data: STEREO_DATA, default ../shared/data.
set -euo pipefail
cd "$(dirname "$0")/../../.."
RUNS="${1:-7}"
DATA="${STEREO_DATA:-../shared/data}"
PY="${PYTHON:-.venv/bin/python}"
cargo build --release -q -p stereo-depth --example depth_bench
PEER="$(mktemp)"
trap 'rm -f "$PEER"' EXIT
"$PY" crates/stereo-depth/bench/peer.py "$DATA" "$RUNS" > "$PEER"
echo "Machine: $(nproc) cores; $(date -u +%Y-%m-%d); median of $RUNS runs per row."
echo
STEREO_DATA="$DATA" ./target/release/examples/depth_bench --runs "$RUNS" --peer "$PEER"
