#!/usr/bin/env bash
# stereo-synth render speed: examples/bench_render.rs (best of 3 per scene) with one rayon
# thread and with one per core, in one run. No peer (OpenCV has no scene renderer). Writes
# JSON (default docs/bench/synth.json); scripts/bench_report.py makes the table of
# docs/stereo-synth.md and docs/benchmarks.md from it.
#
# Run from anywhere:   crates/stereo-synth/bench/render_bench.sh [OUT.json]
set -euo pipefail
cd "$(dirname "$0")/../../.."
OUT="${1:-docs/bench/synth.json}"
cargo build --release -q -p stereo-synth --example bench_render
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
load_before="$(cut -d' ' -f1 /proc/loadavg)"
RAYON_NUM_THREADS=1 ./target/release/examples/bench_render --json > "$tmp/1.json"
RAYON_NUM_THREADS="$(nproc)" ./target/release/examples/bench_render --json > "$tmp/n.json"
mkdir -p "$(dirname "$OUT")"
python3 - "$tmp" "$OUT" "$load_before" <<'PY'
import datetime, json, os, sys
tmp, dest, load = sys.argv[1:4]
runs = [json.load(open(f"{tmp}/{n}.json")) for n in ("1", "n")]
out = {
    "benchmark": "synth",
    "date": datetime.date.today().isoformat(),
    "cores": os.cpu_count(),
    "load_before": float(load),
    "load_after": float(open("/proc/loadavg").read().split()[0]),
    "runs": runs,
}
with open(dest + ".partial", "w") as f:
    json.dump(out, f, indent=1)
os.replace(dest + ".partial", dest)
print("stereo-synth render benchmark written to", dest, file=sys.stderr)
PY
