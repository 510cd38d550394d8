#!/usr/bin/env bash
# stereo-depth benchmark: every preset on the shared cones and KITTI pairs, beside three Python
# OpenCV peers (plain SGBM, SGBM + WLS, SGBM + WLS + background filling) in the same run and
# with the same OpenCV thread count, then the kitti-clip-a batch throughput. Writes JSON
# (default docs/bench/depth.json); scripts/bench_report.py turns it into the tables of docs/.
#
# Run from anywhere:   crates/stereo-depth/bench/depth_bench.sh [RUNS] [OUT.json]
# Peers: Debian's python3-opencv (the same OpenCV 4.6 build as the tool; installed by
# scripts/bench.sh) and, when scripts/bench_wheel.sh finds it, the pip wheel as a second set
# of rows, with the same script, images, thread count and grey conversion; when it is
# missing, the JSON says why (`wheel_missing`).
# Shared data: STEREO_DATA, default ../shared/data.
set -euo pipefail
cd "$(dirname "$0")/../../.."
RUNS="${1:-7}"
OUT="${2:-docs/bench/depth.json}"
DATA="${STEREO_DATA:-../shared/data}"
THREADS="${BENCH_THREADS:-$(nproc)}"
export LOAD_BEFORE="$(cut -d' ' -f1 /proc/loadavg)"
cargo build --release -q -p stereo-depth --example depth_bench
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
wheel="$(bash scripts/bench_wheel.sh 2> "$tmp/wheel-missing")"
export WHEEL_MISSING="$(cat "$tmp/wheel-missing")"
peers=()
for py in /usr/bin/python3 ${wheel:+"$wheel"}; do
    n=${#peers[@]}
    "$py" scripts/cv_info.py > "$tmp/info-$n.json"
    "$py" crates/stereo-depth/bench/peer.py "$DATA" "$RUNS" "$THREADS" > "$tmp/peer-$n.json"
    peers+=("$tmp/peer-$n.json")
done
STEREO_DATA="$DATA" ./target/release/examples/depth_bench --runs "$RUNS" --threads "$THREADS" > "$tmp/tool.json"
mkdir -p "$(dirname "$OUT")"
python3 - "$tmp/tool.json" "$OUT" "${peers[@]}" <<'PY'
import json, os, sys, datetime
tool = json.load(open(sys.argv[1]))
peers = []
for p in sys.argv[3:]:
    peer = json.load(open(p))
    info = json.load(open(p.replace("/peer-", "/info-")))
    peer.update(label=info["label"], python=info["python"], parallel_framework=info["parallel_framework"])
    peers.append(peer)
out = {
    "benchmark": "depth",
    "date": datetime.date.today().isoformat(),
    "cores": os.cpu_count(),
    "load_before": float(os.environ["LOAD_BEFORE"]),
    "tool": tool,
    "peers": peers,
    "wheel_missing": None if len(peers) > 1 else os.environ.get("WHEEL_MISSING") or "not run",
}
tmp = sys.argv[2] + ".partial"
with open(tmp, "w") as f:
    json.dump(out, f, indent=1)
os.replace(tmp, sys.argv[2])
print("depth benchmark written to", sys.argv[2])
PY
