#!/usr/bin/env bash
# Install the tools with their shell completions and man pages.
#
#   bash scripts/install.sh [--prefix DIR] [--no-build] [--bin-dir DIR] [--tools "T1 T2 ..."]
#
# Builds and installs each tool with `cargo install --locked --path crates/TOOL` into
# PREFIX/bin (default prefix ~/.local, or $PREFIX), then asks each installed binary for its
# completions and man pages, generated from its own clap definitions (`TOOL completions
# SHELL`, `TOOL man --dir DIR`), and writes them to
#   PREFIX/share/bash-completion/completions/TOOL
#   PREFIX/share/zsh/site-functions/_TOOL
#   PREFIX/share/fish/vendor_completions.d/TOOL.fish
#   PREFIX/share/man/man1/TOOL.1 and TOOL-SUBCOMMAND.1
# --no-build skips cargo and uses the binaries in PREFIX/bin, or in --bin-dir DIR.
# --tools installs only the tools named (default: all five).
set -euo pipefail
cd "$(dirname "$0")/.."

prefix="${PREFIX:-$HOME/.local}"
build=1
bin_dir=""
tools="stereo-calib stereo-depth forceps-track stereo-synth stereo-slam"
while [ $# -gt 0 ]; do
    case "$1" in
        --prefix) prefix="$2"; shift 2 ;;
        --prefix=*) prefix="${1#*=}"; shift ;;
        --no-build) build=0; shift ;;
        --bin-dir) bin_dir="$2"; shift 2 ;;
        --bin-dir=*) bin_dir="${1#*=}"; shift ;;
        --tools) tools="$2"; shift 2 ;;
        --tools=*) tools="${1#*=}"; shift ;;
        -h | --help) sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "install: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done
for t in $tools; do
    if [ ! -d "crates/$t" ]; then
        echo "install: '$t' is not a tool of this repository" >&2
        exit 2
    fi
done

if [ "$build" = 1 ]; then
    bash scripts/setup.sh
    for t in $tools; do
        echo "install: building and installing $t into $prefix/bin" >&2
        # One target folder for every tool: OpenCV's bindings are compiled once.
        CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}" \
            cargo install --locked --path "crates/$t" --bin "$t" --root "$prefix" --force
    done
fi
bin_dir="${bin_dir:-$prefix/bin}"

bash_dir="$prefix/share/bash-completion/completions"
zsh_dir="$prefix/share/zsh/site-functions"
fish_dir="$prefix/share/fish/vendor_completions.d"
man_dir="$prefix/share/man/man1"
mkdir -p "$bash_dir" "$zsh_dir" "$fish_dir" "$man_dir"
pages=0
for t in $tools; do
    exe="$bin_dir/$t"
    if [ ! -x "$exe" ]; then
        echo "install: $exe is missing: build it first (drop --no-build) or give --bin-dir" >&2
        exit 1
    fi
    "$exe" completions bash >"$bash_dir/$t"
    "$exe" completions zsh >"$zsh_dir/_$t"
    "$exe" completions fish >"$fish_dir/$t.fish"
    n=$("$exe" man --dir "$man_dir" | wc -l)
    pages=$((pages + n))
done

echo "install: $(echo $tools | wc -w) tool(s) in $bin_dir; completions in $bash_dir, $zsh_dir, $fish_dir; $pages man page(s) in $man_dir"
case ":${MANPATH:-}:" in
    *":$prefix/share/man:"*) ;;
    *) [ "$prefix" = /usr/local ] || [ "$prefix" = /usr ] ||
        echo "install: for man, add $prefix/share/man to MANPATH (man reads PATH's ../share/man too)" ;;
esac
