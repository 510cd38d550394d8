#!/usr/bin/env bash
# stereo-depth tune benchmark: the four automatic searches of docs/stereo-depth.md ("Measured"
# under Tuning: from configs/plain-sgbm.toml on Middlebury cones and KITTI 2012 #70, with
# ground truth and self-supervised), one after the other, then the rank correlation of the
# self-supervised score with the true error (examples/tune_rank.rs). Each tuned file is run
# again through `stereo-depth --params` and `stereo-depth eval`, the check that the figure in
# the file's header is what a user gets. Writes JSON (default docs/bench/tune.json);
# scripts/bench_report.py turns it into the tables of docs/.
#
# Run from anywhere:   crates/stereo-depth/bench/tune_bench.sh [OUT.json]
# Environment: STEREO_DATA (default ../shared/data), TUNE_BUDGET_S (default 540, the tool's
# default time budget of one search; 0 turns it off), TUNE_SEEDS (the searches' seeds, "1 2 3":
# the two searches with ground truth run once per seed, the self-supervised ones at the first
# seed; the first seed's rows make the main table, the table over seeds has every seed),
# TUNE_RANK_SETS (30), TUNE_RANK_SEED (7).
# Takes up to 8 x the budget plus a few minutes (about 45 minutes here).
set -euo pipefail
cd "$(dirname "$0")/../../.."
OUT="${1:-docs/bench/tune.json}"
DATA="${STEREO_DATA:-../shared/data}"
BUDGET="${TUNE_BUDGET_S:-540}"
SETS="${TUNE_RANK_SETS:-30}"
SEED="${TUNE_RANK_SEED:-7}"
SEEDS="${TUNE_SEEDS:-1 2 3}"
cargo build --release -q -p stereo-depth --bin stereo-depth --example tune_rank
BIN=target/release/stereo-depth
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
C="$DATA/stereo/middlebury2003-cones"
K="$DATA/stereo/kitti2012-000070"
load() { cut -d' ' -f1 /proc/loadavg; }

# search NAME PAIR SCORE LEFT RIGHT GT EVAL_RULE...: one `tune --auto`, then the tuned file
# through compute and eval; NAME.json holds what the header, the log and eval say.
search() {
    local name=$1 pair=$2 score=$3 left=$4 right=$5 gt=$6 seed=$7
    shift 7
    echo "tune_bench: $name, seed $seed (budget ${BUDGET} s)" >&2
    local before s e
    before=$(load)
    s=$(date +%s.%N)
    "$BIN" tune --auto --left "$left" --right "$right" --rectified --params configs/plain-sgbm.toml \
        --gt "$gt" --score "$score" --seed "$seed" --budget-s "$BUDGET" -o "$tmp/$name.toml" 2> "$tmp/$name.log"
    e=$(date +%s.%N)
    "$BIN" --left "$left" --right "$right" --rectified --params "$tmp/$name.toml" -o "$tmp/$name-out" -q \
        > /dev/null
    "$BIN" eval --disparity "$tmp/$name-out/disparity.pfm" --gt "$gt" "$@" > "$tmp/$name-eval.json"
    /usr/bin/python3 - "$tmp/$name" "$pair" "$score" "$before" "$(load)" "$(echo "$e - $s" | bc)" <<'PY'
import json, re, sys
stem, pair, score, before, after, wall = sys.argv[1:7]
header = [l[2:].strip() for l in open(stem + ".toml") if l.startswith("# ")]
text = " ".join(header)
m = re.search(r"seed (\d+)\), (\d+) parameter sets scored in (\d+) round\(s\), (\d+) s, (.*?)\.(?: |$)", text)
seed, sets, rounds, time_s, stop = m.groups()
r = re.search(r"Restarts: (\d+) of --restarts (\d+) run, changing (\d+) dimension\(s\) each; the best set came from (?:restart (\d+)|the first descent)\.", text)
restarts, restarts_max, perturbed, best_descent = int(r.group(1)), int(r.group(2)), int(r.group(3)), int(r.group(4) or 0)
m = next(m for m in (re.match(r"(.*): ([0-9.]+) at the start, ([0-9.]+) tuned\.$", l) for l in header) if m)
minimised, score_start, score_end = m.group(1).strip(), float(m.group(2)), float(m.group(3))
if score == "gt":
    err_start, err_end = score_start, score_end
    metric = minimised.replace(" (%)", "")
else:
    m = re.search(r"ground truth \(reported, not used by the search\): (.*?) ([0-9.]+) % -> ([0-9.]+) %", text)
    metric, err_start, err_end = m.group(1), float(m.group(2)), float(m.group(3))
log = open(stem + ".log").read()
m = re.search(r"density ([0-9.]+) %; ([0-9.]+) ms per frame", log)
ev = json.load(open(stem + "-eval.json"))
json.dump({
    "pair": pair,
    "score": score,
    "metric": metric,
    "minimised": minimised,
    "seed": int(seed),
    "score_start": score_start,
    "score_tuned": score_end,
    "error_start_pct": err_start,
    "error_tuned_pct": err_end,
    "rerun_error_all_pct": ev["error_all_pct"],
    "rerun_error_covered_pct": ev["error_covered_pct"],
    "rerun_density_pct": ev["density_pct"],
    "tuned_ms_per_frame": float(m.group(2)) if m else None,
    "sets": int(sets),
    "rounds": int(rounds),
    "restarts": restarts,
    "restarts_max": restarts_max,
    "perturbed_dims": perturbed,
    "best_descent": best_descent,
    "time_s": int(time_s),
    "wall_s": float(wall),
    "stop": stop,
    "load_before": float(before),
    "load_after": float(after),
}, open(stem + ".json", "w"), indent=1)
PY
}

export LOAD_BEFORE="$(load)" SEEDS
D1=(--max-error 3 --relative 0.05)
# The self-supervised searches (twice the matching per set, stopped by the time budget on KITTI)
# run at the first seed only; the searches with ground truth at every seed.
first_seed="${SEEDS%% *}"
for seed in $SEEDS; do
    search "cones-gt-$seed" middlebury2003-cones gt "$C/im2.png" "$C/im6.png" "$C/disp2.png" "$seed"
    if [ "$seed" = "$first_seed" ]; then
        search "cones-self-$seed" middlebury2003-cones self "$C/im2.png" "$C/im6.png" "$C/disp2.png" "$seed"
    fi
    search "kitti-gt-$seed" kitti2012-000070 gt "$K/colored_0/000070_10.png" "$K/colored_1/000070_10.png" \
        "$K/disp_occ/000070_10.png" "$seed" "${D1[@]}"
    if [ "$seed" = "$first_seed" ]; then
        search "kitti-self-$seed" kitti2012-000070 self "$K/colored_0/000070_10.png" "$K/colored_1/000070_10.png" \
            "$K/disp_occ/000070_10.png" "$seed" "${D1[@]}"
    fi
done
echo "tune_bench: rank correlation ($SETS sets, seed $SEED)" >&2
rank_before="$(load)"
STEREO_DATA="$DATA" ./target/release/examples/tune_rank "$SETS" "$SEED" --json > "$tmp/rank.json"
mkdir -p "$(dirname "$OUT")"
/usr/bin/python3 - "$tmp" "$OUT" "$BUDGET" "$(pkg-config --modversion opencv4)" "$rank_before" <<'PY'
import datetime, json, os, sys
tmp, dest, budget, cv, rank_before = sys.argv[1:6]
rank = json.load(open(f"{tmp}/rank.json"))
rank["load_before"] = float(rank_before)
out = {
    "benchmark": "tune",
    "date": datetime.date.today().isoformat(),
    "cores": os.cpu_count(),
    "load_before": float(os.environ["LOAD_BEFORE"]),
    "load_after": float(open("/proc/loadavg").read().split()[0]),
    "opencv": cv,
    "threads": rank["threads"],
    "threads_note": "OpenCV's default, one per core; the search scores one set at a time",
    "start": "configs/plain-sgbm.toml",
    "budget_s": float(budget),
    "pixels": "every pixel with ground truth; a pixel without an estimate counts as an error",
    "seeds": [int(x) for x in os.environ["SEEDS"].split()],
    "searches": [json.load(open(f"{tmp}/{n}-{seed}.json"))
                 for seed in os.environ["SEEDS"].split()
                 for n in ("cones-gt", "cones-self", "kitti-gt", "kitti-self")
                 if os.path.exists(f"{tmp}/{n}-{seed}.json")],
    "rank": rank,
}
with open(dest + ".partial", "w") as f:
    json.dump(out, f, indent=1)
os.replace(dest + ".partial", dest)
print("tune benchmark written to", dest, file=sys.stderr)
PY
