#!/usr/bin/env python3
"""Which nuisances the failing videos of a sweep share.

Reads a JSON written by sweep.py and prints, for each nuisance, the share of frames with the
tip within 10 px over the videos with it and over those without it (median, worst, mean, and
how many videos fall below 85 %), then the same split by two nuisances together (the crossing
instrument and each other one).

The nuisances are drawn per seed, the same for every kind, so a sweep of 20 seeds holds only
20 draws: a nuisance that comes with the crossing instrument in most seeds shares its
failures. A split is a lead, not a cause; re-rendering a video without one nuisance (the
same seed) is the test.

Usage: python3 crates/forceps-track/bench/nuisances.py docs/bench/sweep20.json
"""
import json
import statistics
import sys


def line(runs):
    v = sorted(100 * r["tip10"] for r in runs)
    if not v:
        return "no videos"
    return (f"{len(v):3d} videos, median {statistics.median(v):5.1f} %, worst {v[0]:5.1f} %, "
            f"mean {statistics.mean(v):5.1f} %, below 85 %: {sum(x < 85 for x in v)}")


def has(r, k):
    return bool(r["nuisances"].get(k))


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    runs = [r for r in json.load(open(sys.argv[1]))["runs"] if "tip10" in r]
    names = sorted({k for r in runs for k in r["nuisances"]})
    print(f"all: {line(runs)}")
    for k in names:
        print(f"{k:15s} with:    {line([r for r in runs if has(r, k)])}")
        print(f"{'':15s} without: {line([r for r in runs if not has(r, k)])}")
    for k in names:
        if k == "crossings":
            continue
        for c in (True, False):
            for w in (True, False):
                sel = [r for r in runs if has(r, "crossings") == c and has(r, k) == w]
                seeds = sorted({r["seed"] for r in sel})
                print(f"crossing {'yes' if c else 'no ':3s} {k} {'yes' if w else 'no ':3s}: {line(sel)}; seeds {seeds}")


if __name__ == "__main__":
    main()
