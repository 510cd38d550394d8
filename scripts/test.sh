#!/usr/bin/env bash
# Run the whole test suite (installs missing system packages first).
# Tests that use the shared public stereo data read it from $STEREO_DATA (default
# ../shared/data next to this repository). Without that data the run fails, so that a green
# run means every test ran; on a machine without it, STEREO_SKIP_SHARED_DATA=1 runs the rest
# and the summary says what was skipped.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh

data="${STEREO_DATA:-../shared/data}"
skip="${STEREO_SKIP_SHARED_DATA:-}"
if [ ! -d "$data" ] && { [ -z "$skip" ] || [ "$skip" = "0" ]; }; then
    echo "test: the shared stereo data is not at $data: set STEREO_DATA to its folder, or STEREO_SKIP_SHARED_DATA=1 to skip the tests that need it" >&2
    exit 1
fi

status=0
# The tables in docs/ and the README's figures are generated from docs/bench/*.json: a table
# typed over, or a JSON committed without its tables, fails here (Python's standard library only).
python3 scripts/bench_report.py --check || status=$?
cargo test --workspace --locked "$@" || status=$?
if [ -n "$skip" ] && [ "$skip" != "0" ]; then
    if [ -d "$data" ]; then
        echo "test: note: STEREO_SKIP_SHARED_DATA is set, but the shared data was found at $data and its tests ran"
    else
        echo "test: note: STEREO_SKIP_SHARED_DATA is set and $data is missing: the tests that need the shared data (calibration sets, Middlebury, KITTI) were skipped"
    fi
fi
exit $status
