#!/usr/bin/env python3
"""The analysis behind docs/stereo-slam.md's tables on the disparity offset, in one run, written
as JSON (docs/bench/slam_analysis.json by default) for scripts/bench_report.py to make the
tables from:

- `bias`: the key-point disparity error against KITTI 2012 #70's laser truth, per true
  disparity (example `disparity_bias`);
- `depth_scale`: the translation scale per disparity band on the KITTI clip, at several added
  disparity offsets, overall and per third of the clip (example `depth_scale`);
- `offsets`: runs of the tool on the clip with a parameter file (`disparity_offset_px`, the
  depth limit, the depth source), each scored by bench/ate.py --scale;
- `estimate`: the tool with `estimate_disparity_offset` off and on (20 and 51 frames), the
  estimate and its time read from summary.json;
- `sweep`: the estimate on rendered sequences with exact and wrong calibrations (example
  `offset_sweep`, 5 seeds of 30 frames per kind);
- `check`: the calibration check (`below_zero_correction`, on by default) on the clip: the
  defaults, other `offset_frames`, the calibration's offset moved by `disparity_offset_px`,
  and the check off; the correction, the offset used and the noise read from summary.json;
- `check_sweep`: the check on rendered rooms and open scenes with exact and wrong
  calibrations (example `check_sweep`, 5 seeds of 20 frames per kind);
- `windowed_adjustment`: the tool with `[tracking] ba_keyframes` 0 (off, the default), 3, 5
  and 8 on the clip, and 0, 3 and 5 on three rendered kinds (5 seeds each).
The `offsets` and `estimate` runs turn the check's correction and the depth limit's rules
(the measured noise, the checked floor) off, so that each row's offset and depth limit are
the ones it names.

Usage: python3 crates/stereo-slam/bench/analysis.py [OUT.json] [--quick] [--adjustment-only]
--quick: 2 seeds of 20 frames in the sweep (a check that the script works, not the table).
--adjustment-only: run only the windowed-adjustment part and put it into OUT.json's other
results.
Needs numpy (bench/ate.py) and builds the release binary and examples when missing. About
8 minutes on an idle 2-core machine, most of it the rendered sweep.
"""
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
DATA = os.environ.get("STEREO_DATA", os.path.join(ROOT, "..", "shared", "data"))
CLIP = os.path.join(DATA, "sequences", "kitti-clip-a")
PAIR = os.path.join(DATA, "stereo", "kitti2012-000070")
RELEASE = os.path.join(ROOT, "target", "release")

# (disparity_offset_px, max_depth_baselines = far_baselines, depth source)
OFFSET_RUNS = [
    (0.0, 30.0, "sparse"),
    (0.0, 100.0, "sparse"),
    (0.5, 30.0, "sparse"),
    (1.0, 30.0, "sparse"),
    (1.25, 25.0, "sparse"),
    (1.25, 30.0, "sparse"),
    (1.25, 40.0, "sparse"),
    (1.25, 100.0, "sparse"),
    (1.5, 30.0, "sparse"),
    (0.0, 30.0, "sgbm"),
    (1.25, 30.0, "sgbm"),
]
# Offsets added in the depth_scale example: the band table shows 0, 1.0, 1.25 and 1.5; the
# per-third table 0, 0.25 and 1.25.
SCALE_OFFSETS = [0.0, 0.25, 1.0, 1.25, 1.5]
# (estimate_disparity_offset, offset_frames); None: the tool's default.
ESTIMATE_RUNS = [(False, None), (True, None), (True, 51)]
# The calibration check on the clip: (label, [stereo] keys).
CHECK_RUNS = [
    ("defaults", {}),
    ("offset_frames = 10", {"offset_frames": 10}),
    ("offset_frames = 30", {"offset_frames": 30}),
    ("offset_frames = 51", {"offset_frames": 51}),
    ("calibration's offset -1 px", {"disparity_offset_px": -1.0}),
    ("calibration's offset -0.5 px", {"disparity_offset_px": -0.5}),
    ("calibration's offset +0.5 px", {"disparity_offset_px": 0.5}),
    ("calibration's offset +1 px", {"disparity_offset_px": 1.0}),
    ("calibration's offset +1.25 px", {"disparity_offset_px": 1.25}),
    ("below_zero_correction = false", {"below_zero_correction": False}),
    ("max_depth_rel_noise = 0, checked_depth_baselines = 0 (30 baselines)",
     {"max_depth_rel_noise": 0.0, "checked_depth_baselines": 0.0}),
    ("both off (the shipped settings before 2026-12-25)",
     {"below_zero_correction": False, "max_depth_rel_noise": 0.0, "checked_depth_baselines": 0.0}),
]

# The windowed adjustment: keyframe windows tried (0: off, the default) on the clip and on
# the renders, and the rendered kinds (name, frames, stereo-synth flags).
BA_WINDOWS_KITTI = [0, 3, 5, 8]
BA_WINDOWS_RENDERS = [0, 3, 5]
BA_SCENES = [
    ("room 480x360 f375", 30, []),
    ("open, walls at 400 m", 20, ["--far-walls-mm", "400000"]),
    ("open, walls at 100 m", 20, ["--far-walls-mm", "100000"]),
]


def example(name, args, tmp):
    """Run a release example with BENCH_JSON and return what it wrote."""
    out = os.path.join(tmp, name + ".json")
    env = dict(os.environ, BENCH_JSON=out)
    subprocess.run([os.path.join(RELEASE, "examples", name)] + [str(a) for a in args], env=env,
                   check=True, stdout=subprocess.DEVNULL)
    with open(out) as f:
        return json.load(f)


def slam(tmp, name, stereo_keys, tracking_keys=None, seq=CLIP, calib="calib.txt"):
    """One run of the tool on a sequence folder (the clip by default) with a parameter file
    of `[stereo]` (and `[tracking]`) keys: its summary.json and the ATE line of bench/ate.py
    --scale as numbers."""
    config = os.path.join(tmp, name + ".toml")
    with open(config, "w") as f:
        for table, keys in (("stereo", stereo_keys), ("tracking", tracking_keys or {})):
            f.write(f"[{table}]\n")
            for k, v in keys.items():
                f.write(f"{k} = {json.dumps(v)}\n")
    run_dir = os.path.join(tmp, name)
    os.makedirs(run_dir)
    traj = os.path.join(run_dir, "trajectory.txt")
    subprocess.run([os.path.join(RELEASE, "stereo-slam"), "--left", os.path.join(seq, "image_l", "*.png"),
                    "--right", os.path.join(seq, "image_r", "*.png"), "--calib",
                    os.path.join(seq, calib), "--config", config, "-o", traj, "--format",
                    "kitti", "-q"], check=True, stdout=subprocess.DEVNULL)
    line = subprocess.run([sys.executable, os.path.join(ROOT, "crates", "stereo-slam", "bench", "ate.py"),
                           traj, os.path.join(seq, "poses.txt"), "--scale"],
                          check=True, capture_output=True, text=True).stdout.split()
    ate = {line[i]: float(line[i + 1]) for i in range(0, len(line), 2)}
    with open(os.path.join(run_dir, "summary.json")) as f:
        return json.load(f), ate


def windowed_adjustment(tmp, quick):
    """The windowed bundle adjustment (`[tracking] ba_keyframes`) on the clip and on rendered
    kinds, against it off."""
    out = {"kitti": [], "renders": [], "seeds": 2 if quick else 5}
    for w in BA_WINDOWS_KITTI:
        print(f"analysis: windowed adjustment, {w} keyframes, KITTI clip", file=sys.stderr)
        _, ate = slam(tmp, f"ba_kitti{w}", {}, {"ba_keyframes": w})
        out["kitti"].append({"ba_keyframes": w, **ate})
    for scene, frames, flags in BA_SCENES:
        for seed in range(1, out["seeds"] + 1):
            seq = os.path.join(tmp, f"ba_{len(out['renders'])}")
            subprocess.run([os.path.join(RELEASE, "stereo-synth"), "sequence", "--out", seq, "--seed", str(seed),
                            "--size", "480x360", "--focal-px", "375", "--frames", str(frames),
                            "--supersample", "1", "-q"] + flags, check=True)
            for w in BA_WINDOWS_RENDERS:
                print(f"analysis: windowed adjustment, {w} keyframes, {scene} seed {seed}", file=sys.stderr)
                _, ate = slam(tmp, f"ba_{len(out['renders'])}_{seed}_{w}", {}, {"ba_keyframes": w},
                              seq=seq, calib="calib.toml")
                out["renders"].append({"scene": scene, "seed": seed, "ba_keyframes": w, **ate})
    return out


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    quick = "--quick" in sys.argv[1:]
    out_path = args[0] if args else os.path.join(ROOT, "docs", "bench", "slam_analysis.json")
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "stereo-slam", "--bin", "stereo-slam",
                    "--example", "disparity_bias", "--example", "depth_scale", "--example",
                    "offset_sweep", "--example", "check_sweep", "-p", "stereo-synth", "--bin", "stereo-synth"],
                    cwd=ROOT, check=True)
    if "--adjustment-only" in sys.argv[1:]:
        with open(out_path) as f:
            result = json.load(f)
        with tempfile.TemporaryDirectory() as tmp:
            result["windowed_adjustment"] = windowed_adjustment(tmp, quick)
        write(result, out_path)
        return
    result = {"sequence": os.path.basename(CLIP), "pair": os.path.basename(PAIR)}
    with tempfile.TemporaryDirectory() as tmp:
        print("analysis: disparity bias at key points (KITTI #70)", file=sys.stderr)
        result["bias"] = example("disparity_bias", [PAIR], tmp)
        result["depth_scale"] = []
        for off in SCALE_OFFSETS:
            print(f"analysis: depth scale per band, offset {off} px", file=sys.stderr)
            result["depth_scale"].append(example("depth_scale", [CLIP, off], tmp))
        result["offsets"] = []
        for i, (off, depth, mode) in enumerate(OFFSET_RUNS):
            print(f"analysis: offset {off} px, depth limit {depth}, {mode}", file=sys.stderr)
            keys = {"disparity_offset_px": off, "max_depth_baselines": depth, "far_baselines": depth,
                    "below_zero_correction": False, "max_depth_rel_noise": 0.0, "checked_depth_baselines": 0.0}
            if mode != "sparse":
                keys["mode"] = mode
            _, ate = slam(tmp, f"offset{i}", keys)
            result["offsets"].append({"disparity_offset_px": off, "max_depth_baselines": depth,
                                      "mode": mode, **ate})
        result["estimate"] = []
        for i, (on, frames) in enumerate(ESTIMATE_RUNS):
            print(f"analysis: offset estimate {'on' if on else 'off'}, frames {frames}", file=sys.stderr)
            keys = {"estimate_disparity_offset": on, "below_zero_correction": False,
                    "max_depth_rel_noise": 0.0, "checked_depth_baselines": 0.0}
            if frames is not None:
                keys["offset_frames"] = frames
            summary, ate = slam(tmp, f"estimate{i}", keys)
            e = summary.get("disparity_offset_estimate") or {}
            result["estimate"].append({
                "on": on, "offset_frames": frames if frames is not None else summary["params"]["stereo"]["offset_frames"],
                "estimate_px": e.get("estimate_px"), "sigma_px": e.get("sigma_px"), "used": e.get("used"),
                "offset_ms": summary["time_ms"]["offset_ms"], **ate})
        seeds, frames = (2, 20) if quick else (5, 30)
        print(f"analysis: offset estimate on rendered sequences ({seeds} seeds, {frames} frames)", file=sys.stderr)
        result["sweep"] = example("offset_sweep", [seeds, frames], tmp)
        result["check"] = []
        for i, (label, keys) in enumerate(CHECK_RUNS):
            print(f"analysis: calibration check, {label}", file=sys.stderr)
            summary, ate = slam(tmp, f"check{i}", keys)
            c = summary.get("below_zero_correction") or {}
            r = c.get("report") or {}
            whole = summary.get("disparity_check") or {}
            result["check"].append({
                "label": label, "keys": keys, "applied": c.get("applied", False),
                "frames": c.get("frames"), "correction_px": r.get("correction_px"),
                "doffs_px": summary["camera"]["doffs_px"],
                "noise_px": (r.get("noise") or {}).get("sigma_px"), "gap_px": r.get("gap_px"),
                "ratio_at_calibration": (r.get("at_calibration") or {}).get("ratio"),
                "ratio_least": (r.get("least") or {}).get("ratio"),
                "depth_limit_baselines": (summary.get("depth_limit") or {}).get("max_baselines"),
                "whole_run_suspected": whole.get("offset_suspected"),
                "whole_run_correction_px": whole.get("correction_px"), **ate})
        seeds, frames = (2, 12) if quick else (5, 20)
        print(f"analysis: calibration check on rendered sequences ({seeds} seeds, {frames} frames)", file=sys.stderr)
        result["check_sweep"] = example("check_sweep", [seeds, frames], tmp)
        result["windowed_adjustment"] = windowed_adjustment(tmp, quick)
    write(result, out_path)


def write(result, out_path):
    os.makedirs(os.path.dirname(os.path.abspath(out_path)), exist_ok=True)
    with open(out_path + ".partial", "w") as f:
        json.dump(result, f, indent=1)
    os.replace(out_path + ".partial", out_path)
    print(f"analysis: wrote {out_path}", file=sys.stderr)


if __name__ == "__main__":
    main()
