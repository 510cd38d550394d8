#!/usr/bin/env bash
# Run the whole test suite (installs missing system packages first).
# Tests that use the shared public stereo data read it from $STEREO_DATA (default
# ../shared/data next to this repository).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo test --workspace --locked "$@"
