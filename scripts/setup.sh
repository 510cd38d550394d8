#!/usr/bin/env bash
# Install the system packages the toolkit needs on Debian 12, only those missing.
# Idempotent: a second run installs nothing. Needs root or sudo when something is missing.
set -euo pipefail

# xvfb: the stereo-depth tune window is tested under a virtual display.
# parallel: the GNU parallel example of docs/examples is run by a test.
PACKAGES=(libopencv-dev libopencv-contrib-dev clang libclang-dev pkg-config xvfb parallel)

missing=()
for p in "${PACKAGES[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
        missing+=("$p")
    fi
done

if [ ${#missing[@]} -gt 0 ]; then
    echo "setup: installing ${missing[*]}" >&2
    SUDO=""
    if [ "$(id -u)" -ne 0 ]; then
        if command -v sudo >/dev/null; then SUDO="sudo"; else
            echo "setup: need root or sudo to install: ${missing[*]}" >&2
            exit 1
        fi
    fi
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi

if ! command -v cargo >/dev/null; then
    echo "setup: cargo not found: install Rust (https://rustup.rs) first" >&2
    exit 1
fi
