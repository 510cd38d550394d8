#!/usr/bin/env bash
# The benchmarks' second Python peer: OpenCV's pip wheel (opencv-contrib-python-headless and
# numpy) in a venv made from /usr/bin/python3, by default target/bench-venv (BENCH_VENV; under
# target/, so never committed). The first peer, Debian's python3-opencv, is the tools' own
# OpenCV build; the wheel is a newer OpenCV, so the two columns tell library speed apart from
# the tool's own cost.
#
#   bash scripts/bench_wheel.sh --install   # make the venv if it has no cv2 (scripts/bench.sh does)
#   bash scripts/bench_wheel.sh             # only look for it (each benchmark does)
#
# Prints the venv's python (an absolute path) on stdout when it imports cv2 and numpy. When it does not (or cannot
# be installed: no network, no venv module), prints nothing, says why on stderr and still exits
# 0: a benchmark then runs without the wheel and writes the reason into its JSON
# (`wheel_missing`), and the tables say that the column is missing and why.
# BENCH_WHEEL_PYTHON=PATH uses another interpreter as the wheel peer; BENCH_WHEEL_PYTHON=""
# turns the wheel peer off.
set -uo pipefail
cd "$(dirname "$0")/.."
if [ "${BENCH_WHEEL_PYTHON+set}" = set ]; then
    if [ -z "$BENCH_WHEEL_PYTHON" ]; then
        echo "turned off (BENCH_WHEEL_PYTHON is empty)" >&2
        exit 0
    fi
    py="$BENCH_WHEEL_PYTHON"
else
    venv="${BENCH_VENV:-target/bench-venv}"
    py="$venv/bin/python"
fi
works() { [ -x "$py" ] && "$py" -c "import cv2, numpy" 2>/dev/null; }
if [ "${1:-}" = "--install" ] && ! works && [ "${BENCH_WHEEL_PYTHON+set}" != set ]; then
    echo "bench: setting up the pip wheel peer in $venv (opencv-contrib-python-headless, numpy)" >&2
    log="$(mktemp)"
    if ! { /usr/bin/python3 -m venv "$venv" && "$py" -m pip install -q --disable-pip-version-check \
            opencv-contrib-python-headless numpy; } >"$log" 2>&1; then
        why="$(grep -v '^\s*$' "$log" | tail -n 1)"
        rm -f "$log"
        echo "could not be installed: ${why:-pip failed}" >&2
        exit 0
    fi
    rm -f "$log"
fi
if works; then
    echo "$(cd "$(dirname "$py")" && pwd)/$(basename "$py")"
elif [ -x "$py" ]; then
    echo "$py does not import cv2 and numpy" >&2
else
    echo "not installed (no $py; bash scripts/bench_wheel.sh --install makes it)" >&2
fi
exit 0
