#!/usr/bin/env bash
# GNU parallel running stereo-depth on a batch of rectified stereo pairs in N shards, then
# merging their summaries. Add `-S host1,host2` to parallel to spread the shards over
# machines that share the output folder.
#
#   LEFT='seq/image_l/*.png' RIGHT='seq/image_r/*.png' CALIB=calib.txt OUT=out N=8 \
#       bash docs/examples/stereo-depth-parallel.sh
set -euo pipefail
LEFT="${LEFT:-seq/image_l/*.png}"
RIGHT="${RIGHT:-seq/image_r/*.png}"
CALIB="${CALIB:-calib.txt}"
OUT="${OUT:-out}"
N="${N:-8}"
STEREO_DEPTH="${STEREO_DEPTH:-stereo-depth}"

parallel "$STEREO_DEPTH" --left "'$LEFT'" --right "'$RIGHT'" --calib "'$CALIB'" --rectified \
    --shard {}/"$N" --threads 1 -q -o "'$OUT'" ::: $(seq 1 "$N")
"$STEREO_DEPTH" merge -o "$OUT"
