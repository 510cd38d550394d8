#!/usr/bin/env bash
# The main demo, end to end on data the project ships (calib-data/) or generates:
# calibrate a stereo rig, rectify a raw pair with that calibration, compute its depth map and
# point cloud, evaluate a depth map against exact ground truth, and track a forceps in a
# side-by-side laparoscope video. Installs missing system packages first.
# Outputs go to out/demo (or $DEMO_OUT); the last lines say where each one is.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh

echo "== building the tools (release; the first build compiles the OpenCV bindings and takes several minutes)" >&2
cargo build --release --locked -p stereo-synth -p stereo-calib -p stereo-depth -p forceps-track -p stereo-slam
# Where cargo put them: CARGO_TARGET_DIR when it is set (a relative one is relative to here).
BIN=${CARGO_TARGET_DIR:-target}/release
OUT=${DEMO_OUT:-out/demo}
rm -rf "$OUT"
mkdir -p "$OUT"

echo "== 1. calibrate from the shipped synthetic chessboard set (calib-data/synthetic-9x6)" >&2
$BIN/stereo-calib --left 'calib-data/synthetic-9x6/left_*.png' --right 'calib-data/synthetic-9x6/right_*.png' \
    --board 9x6 --square-mm 25 -o "$OUT/calib/calib.toml" --opencv-yaml "$OUT/calib/calib.yml" \
    --ros-dir "$OUT/calib/ros" --report "$OUT/calib/report.json" --preview "$OUT/calib/preview"

echo "== 2. render a raw (distorted, unrectified) stereo pair through the same rig" >&2
$BIN/stereo-synth pair --out "$OUT/scene" --seed 3 --rig calib-data/synthetic-9x6/truth.toml

echo "== 3. rectify it with the calibration from step 1; disparity, depth and point cloud" >&2
$BIN/stereo-depth --left "$OUT/scene/left.png" --right "$OUT/scene/right.png" \
    --calib "$OUT/calib/calib.toml" --preset default --ply -o "$OUT/depth"

echo "== 4. a rectified pair with exact disparity truth: depth map and its evaluation" >&2
$BIN/stereo-synth pair --out "$OUT/truth-pair" --seed 5
$BIN/stereo-depth --left "$OUT/truth-pair/left.png" --right "$OUT/truth-pair/right.png" \
    --rectified --calib "$OUT/truth-pair/calib.toml" --preset default -o "$OUT/truth-depth"
$BIN/stereo-depth eval --disparity "$OUT/truth-depth/disparity.pfm" --gt "$OUT/truth-pair/disparity.pfm" \
    --max-error 1 | tee "$OUT/truth-depth/eval.json"

echo "== 5. a side-by-side laparoscope video (2600x1000) and the forceps tracker" >&2
$BIN/stereo-synth video --out "$OUT/video" --seed 1 --frames 60
$BIN/forceps-track --video "$OUT/video/video.mp4" --layout "$OUT/video/layout.toml" \
    --bbox "$(cat "$OUT/video/init_bbox.txt")" --calib "$OUT/video/calib.toml" \
    -o "$OUT/track/track.csv" --annotated "$OUT/track/annotated.mp4"

echo "== 6. a rendered odometry sequence (30 frames) and stereo visual odometry with its ground truth" >&2
$BIN/stereo-synth sequence --out "$OUT/sequence" --seed 1 --frames 30
$BIN/stereo-slam --left "$OUT/sequence/image_l/*.png" --right "$OUT/sequence/image_r/*.png" \
    --calib "$OUT/sequence/calib.toml" -o "$OUT/slam/trajectory.txt" --map "$OUT/slam/map.ply" \
    --topdown "$OUT/slam/map.png" --gt "$OUT/sequence/poses.txt"

cat <<DONE

Demo outputs (in $OUT):
  calibration         $OUT/calib/calib.toml  (also calib.yml, ros/left.yaml, ros/right.yaml)
  calibration report  $OUT/calib/report.json; previews (corners, rectified pair with lines, coverage) in $OUT/calib/preview/
  raw pair            $OUT/scene/left.png, right.png  (true depth: depth.pfm)
  depth map           $OUT/depth/disparity_color.png, disparity.pfm, depth.pfm, summary.json
  point cloud         $OUT/depth/cloud.ply
  evaluation          $OUT/truth-depth/eval.json (against $OUT/truth-pair/disparity.pfm)
  forceps track       $OUT/track/track.csv, track.json, track.depth.png
  annotated video     $OUT/track/annotated.mp4
  stereo odometry     $OUT/slam/trajectory.txt (TUM), summary.json, map.ply, map.png (top view),
                      trajectory_vs_gt.png (against $OUT/sequence/poses.txt)
DONE
