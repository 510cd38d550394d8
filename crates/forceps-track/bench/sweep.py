#!/usr/bin/env python3
"""forceps-track over many seeds of every instrument kind (issue 12's test bed).

For each kind and seed: stereo-synth renders a 2600x1000 side-by-side video (the seed also
picks the shaft finish and draws the nuisances: smoke, blood tint, auto-exposure swings,
highlights, motion blur, a second instrument crossing; see draw_nuisances), forceps-track runs on it with the true calibration and the
first box of init_bbox.txt (the first jaw box's size centred on the first true tip, cut to
the view; where it was cut, a box of the first truth jaw box's size centred on the tip
again, reaching past the view's edge, see first_box), and
the track is compared with the truth:

  tip10     share of frames whose reported tip (tip_x, tip_y) is within 10 px (x scale) of
            the true tip; a frame without a tip counts as a miss
  point10   the same for the user's point as the tracker follows it (point_x, point_y: the
            tracker's box centre; the first box is centred on the true tip, so this is the
            plain tracker's figure, with no tip rule)
  on_mask   share of frames whose reported tip pixel lies on the instrument's mask
            (mask/NNNNNN.png; a frame without a tip counts as off)
  end10, end_on_mask  the same two figures for the instrument's end point (end_x, end_y)
  truth_on_mask       share of frames whose TRUE tip pixel lies on the mask (the midpoint
            of open jaws lies between them: the two targets conflict there)
  ends_visible        share of frames where both true jaw ends are visible (the mask, which
            loses what a crossing instrument hides, has a pixel within 4 px, x scale, of
            each), and tip10_where_visible the tip10 figure over those frames only: a low
            tip10 with the ends in view is the tool's failure, not the scene's
  jaws_at_edge_from   the first frame whose true jaw box comes within 10 px of the view's
            edge (None: never), and box_off_tip_px how far the first box's centre is from the
            first true tip (more than 0.5 px only when the box was cut to the view)
  depth     median relative error of depth_mm against tip_z_mm
  fps       the tool's whole run (track.json frames_per_s)

Prints one line per video and writes everything as JSON (--json; scripts/bench.sh writes
docs/bench/sweep.json), from which scripts/bench_report.py makes the table of
docs/forceps-track.md (per kind, the median and the worst seed of each figure). With --paper,
the paper-style full-frame pipeline (paper_pipeline.py --fixed) also runs on the first seed of
each kind, in the same run and on the same interpreter as this script, for the frame-rate
ratio.

Usage, from the repository root (after cargo build --release -p stereo-synth -p forceps-track):
  /usr/bin/python3 crates/forceps-track/bench/sweep.py [--seeds 20] [--frames 60] [--scale 1.0]
      [--kinds grasper,hook] [--seed-list 1,6,7] [--track-params FILE] [--out target/forceps-sweep]
      [--tool-args=ARGS] [--tag NAME] [--paper] [--focal-px F --baseline-mm B] [--json sweep.json]
--track-params runs the tool with another parameter set of its own (configs/forceps-default.toml
is the shipped one) and names the tracks after the file, so that two sets are compared on the
same renders; --seed-list takes those seeds instead of --first-seed/--seeds. --tool-args passes
more options to forceps-track (for example --tool-args=--no-tip-offset) and --tag names the
tracks (DIR-TAG.csv beside each render folder DIR instead of DIR.csv), so that runs do not
overwrite each other. --focal-px and --baseline-mm render the same scenes (the instrument's
path, the finish and the nuisances are the seed's, in mm) through other optics, so that the
instrument's size in pixels and its disparity differ from the defaults' (1000 px, 5 mm) that
every other figure uses; those renders go to folders of their own (DIR-fF-bB).
"""
import argparse
import csv
import datetime
import json
import math
import os
import random
import statistics
import subprocess
import sys
import tomllib

import cv2

KINDS = ["bipolar-forceps", "grasper", "scissors", "needle-driver", "hook"]
FINISHES = ["marked", "bright-metal", "black-coated"]
NEAR_PX = 10.0
# A jaw box closer than this to the view's edge counts as leaving the view (px, x scale).
EDGE_PX = 10.0
# A true jaw end is visible when the instrument's mask (which loses what a crossing instrument
# hides) has a pixel within this many px (x scale) of it.
VISIBLE_PX = 4.0


def draw_nuisances(seed):
    """The seed's nuisances: each present with probability 1/2, at a random strength."""
    rng = random.Random(1000003 * seed + 17)
    n = {}
    if rng.random() < 0.5:
        n["smoke"] = round(rng.uniform(0.1, 0.5), 3)
    if rng.random() < 0.5:
        n["blood_tint"] = round(rng.uniform(0.2, 0.7), 3)
    if rng.random() < 0.5:
        n["exposure_swing"] = round(rng.uniform(0.05, 0.3), 3)
    if rng.random() < 0.5:
        n["specular_gain"] = round(rng.uniform(1.5, 4.0), 3)
    # Drawn last, so that the draws above are those of earlier sweeps.
    if rng.random() < 0.5:
        n["motion_blur"] = round(rng.uniform(0.3, 1.0), 3)
    if rng.random() < 0.5:
        n["crossings"] = rng.choice([1, 2])
    return n


def render(synth, out, kind, seed, frames, scale, optics=None):
    """Render (or reuse) the seed's video in `out`; `optics`: (focal px, baseline mm) instead
    of stereo-synth's defaults."""
    finish = FINISHES[seed % len(FINISHES)]
    nuis = draw_nuisances(seed)
    os.makedirs(out, exist_ok=True)
    cfg = os.path.join(out, "..", f"scene-{os.path.basename(out)}.toml")
    text = "" if optics is None else f"focal_px = {optics[0]:.6g}\nbaseline_mm = {optics[1]:.6g}\n"
    text += "[nuisances]\n" + "".join(f"{k} = {v}\n" for k, v in nuis.items())
    with open(cfg, "w") as f:
        f.write(text)
    # A video in `out` is reused only when it was rendered with these nuisances.
    stamp = os.path.join(out, "sweep-nuisances.toml")
    cached = os.path.isfile(os.path.join(out, "ground_truth.csv")) and os.path.isfile(stamp) \
        and open(stamp).read() == text
    if not cached:
        subprocess.run(
            [synth, "video", "--out", out, "--seed", str(seed), "--frames", str(frames),
             "--scale", str(scale), "--instrument", kind, "--finish", finish, "--config", cfg,
             "--force"],
            check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        with open(stamp, "w") as f:
            f.write(text)
    return finish, nuis


def focal_baseline(calib_path):
    """The left focal length (px) and the baseline (mm) of a native calibration TOML."""
    with open(calib_path, "rb") as f:
        c = tomllib.load(f)
    ext = c["extrinsics"]
    baseline = ext.get("baseline_mm")
    if baseline is None:
        baseline = math.sqrt(sum(x * x for x in ext["translation_right_from_left_mm"]))
    return c["left"]["camera_matrix"][0][0], baseline


def num(r, k):
    try:
        x = float(r.get(k, ""))
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def evaluate(video_dir, track_csv, scale):
    with open(os.path.join(video_dir, "ground_truth.csv"), newline="") as f:
        truth = {int(r["frame"]): r for r in csv.DictReader(f)}
    with open(track_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    near = point_near = on_mask = end_near = end_on = truth_on = 0
    visible = near_visible = 0
    # Frames whose tip is off: 1-2x NEAR_PX off, on one jaw's end (more than 2x off, within
    # NEAR_PX of an end of jaws more than 2x NEAR_PX apart), farther, or without a tip.
    off_near = off_jaw_end = off_far = no_tip = 0
    derr = []

    def on(m, u, v):
        x, y = int(round(u)), int(round(v))
        return 0 <= y < m.shape[0] and 0 <= x < m.shape[1] and m[y, x] > 0

    def seen(m, u, v):
        r = int(math.ceil(VISIBLE_PX * scale))
        x, y = int(round(u)), int(round(v))
        if not (0 <= y < m.shape[0] and 0 <= x < m.shape[1]):
            return False
        return bool((m[max(0, y - r):y + r + 1, max(0, x - r):x + r + 1] > 0).any())

    for r in rows:
        i = int(r["frame"])
        t = truth[i]
        tu, tv = float(t["tip_u"]), float(t["tip_v"])
        m = cv2.imread(os.path.join(video_dir, "mask", f"{i:06d}.png"), cv2.IMREAD_GRAYSCALE)
        truth_on += on(m, tu, tv)
        ends_seen = all(seen(m, float(t[f"end{k}_u"]), float(t[f"end{k}_v"])) for k in (1, 2))
        visible += ends_seen
        u, v = num(r, "tip_x"), num(r, "tip_y")
        if u is not None and v is not None:
            e = math.hypot(u - tu, v - tv)
            hit = e <= NEAR_PX * scale
            near += hit
            near_visible += hit and ends_seen
            on_mask += on(m, u, v)
            if not hit and e <= 2 * NEAR_PX * scale:
                off_near += 1
            elif not hit:
                ends = [(float(t[f"end{k}_u"]), float(t[f"end{k}_v"])) for k in (1, 2)]
                on_end = (math.dist(*ends) > 2 * NEAR_PX * scale
                          and min(math.dist((u, v), p) for p in ends) <= NEAR_PX * scale)
                off_jaw_end += on_end
                off_far += not on_end
        else:
            no_tip += 1
        u, v = num(r, "end_x"), num(r, "end_y")
        if u is not None and v is not None:
            end_near += math.hypot(u - tu, v - tv) <= NEAR_PX * scale
            end_on += on(m, u, v)
        u, v = num(r, "point_x"), num(r, "point_y")
        if u is not None and v is not None:
            point_near += math.hypot(u - tu, v - tv) <= NEAR_PX * scale
        z = num(r, "depth_mm")
        if z is not None:
            tz = float(t["tip_z_mm"])
            derr.append(abs(z - tz) / tz)
    n = max(len(rows), 1)
    # The first frame whose true jaw box comes within EDGE_PX of the view's edge (None: never).
    with open(os.path.join(video_dir, "layout.toml"), "rb") as f:
        left = tomllib.load(f)["left"]
    w, h = left["width"] * 1.0, left["height"] * 1.0

    def at_edge(t):
        x, y, bw, bh = (float(t[k]) for k in ("box_x", "box_y", "box_w", "box_h"))
        m = EDGE_PX * scale
        return x < m or y < m or x + bw > w - m or y + bh > h - m

    edge = [i for i in sorted(truth) if at_edge(truth[i])]
    return {
        "jaws_at_edge_from": edge[0] if edge else None,
        "frames": len(rows),
        "tip10": near / n,
        "off_10_20": off_near / n,
        "off_on_jaw_end": off_jaw_end / n,
        "off_far": off_far / n,
        "no_tip": no_tip / n,
        "ends_visible": visible / n,
        "tip10_where_visible": near_visible / visible if visible else None,
        "point10": point_near / n,
        "on_mask": on_mask / n,
        "end10": end_near / n,
        "end_on_mask": end_on / n,
        "truth_on_mask": truth_on / n,
        "depth": statistics.median(derr) if derr else None,
    }


def first_tip_and_view(video_dir):
    """The first true tip (u, v) and the left view's size (w, h) of a render."""
    with open(os.path.join(video_dir, "ground_truth.csv"), newline="") as f:
        row = next(csv.DictReader(f))
    with open(os.path.join(video_dir, "layout.toml"), "rb") as f:
        lay = tomllib.load(f)
    return (float(row["tip_u"]), float(row["tip_v"])), (lay["left"]["width"], lay["left"]["height"])


def off_tip(bbox, tip):
    """How far the centre of box `x,y,w,h` lies from `tip`, px (the tool takes the box centre
    as the user's point; pixel-centre convention, the centre is at x + w/2 - 0.5)."""
    x, y, w, h = (float(v) for v in bbox.split(","))
    return math.hypot(x + w / 2 - 0.5 - tip[0], y + h / 2 - 0.5 - tip[1])


def first_box(video_dir):
    """The first box the user draws and its centre's distance from the first true tip:
    init_bbox.txt (the first jaw box's size centred on the first true tip, cut to the view),
    or, when that was cut and the tip lies in the view, a box of the first truth jaw box's
    size centred on the tip, reaching past the view's edge (forceps-track tracks the part
    inside and keeps the centre as the user's point)."""
    bbox = open(os.path.join(video_dir, "init_bbox.txt")).read().strip()
    (u, v), (vw, vh) = first_tip_and_view(video_dir)
    off = off_tip(bbox, (u, v))
    if off <= 0.5 or not (0 <= u <= vw - 1 and 0 <= v <= vh - 1):
        return bbox, off  # not cut, or the tip is out of the view: the user boxes what is in it
    with open(os.path.join(video_dir, "ground_truth.csv"), newline="") as f:
        t = next(csv.DictReader(f))
    w, h = int(float(t["box_w"])), int(float(t["box_h"]))
    bbox = f"{math.floor(u + 1 - w / 2)},{math.floor(v + 1 - h / 2)},{w},{h}"
    return bbox, off_tip(bbox, (u, v))


def write_json(path, out):
    """Write a benchmark's JSON through a temporary file (no half-written file in its place)."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path + ".partial", "w") as f:
        json.dump(out, f, indent=1)
    os.replace(path + ".partial", path)
    print(f"written to {path}; python3 scripts/bench_report.py makes its table", file=sys.stderr)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=1)
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--kinds", default=",".join(KINDS))
    ap.add_argument("--out", default="target/forceps-sweep")
    ap.add_argument("--bin", default="target/release")
    ap.add_argument("--paper", action="store_true")
    ap.add_argument("--seed-list", help="comma-separated seeds (instead of --first-seed and --seeds)")
    ap.add_argument("--track-params", help="the tool's --track-params (default: its shipped set)")
    ap.add_argument("--tool-args", default="", help="more arguments for forceps-track, space-separated")
    ap.add_argument("--tag", default="", help="suffix of the track files (default: the --track-params file's name)")
    ap.add_argument("--focal-px", type=float, help="render with this focal length (stereo-synth's default: 1000 px)")
    ap.add_argument("--baseline-mm", type=float, help="... and this baseline (default 5 mm); both or neither")
    ap.add_argument("--json")
    a = ap.parse_args()
    if (a.focal_px is None) != (a.baseline_mm is None):
        sys.exit("--focal-px and --baseline-mm go together")
    optics = None if a.focal_px is None else (a.focal_px, a.baseline_mm)
    # Renders with other optics get their own folders (the defaults keep the old names).
    suffix = "" if optics is None else f"-f{optics[0]:g}-b{optics[1]:g}"
    synth, tool = os.path.join(a.bin, "stereo-synth"), os.path.join(a.bin, "forceps-track")
    here = os.path.dirname(os.path.abspath(__file__))
    results = []
    load_before = os.getloadavg()[0]
    for kind in a.kinds.split(","):
        if kind not in KINDS:
            sys.exit(f"--kinds: unknown kind {kind!r}, one of {', '.join(KINDS)}")
        seeds = [int(x) for x in a.seed_list.split(",")] if a.seed_list else range(a.first_seed, a.first_seed + a.seeds)
        for seed in seeds:
            vd = os.path.join(a.out, f"{kind}-{seed}-{a.frames}f-x{a.scale:g}{suffix}")  # a render is reused only as made
            finish, nuis = render(synth, vd, kind, seed, a.frames, a.scale, optics)
            bbox, box_off = first_box(vd)
            params = ["--track-params", a.track_params] if a.track_params else []
            tag = "-" + os.path.splitext(os.path.basename(a.track_params))[0] if a.track_params else ""
            tag = "-" + a.tag if a.tag else tag
            track = vd + tag + ".csv"
            p = subprocess.run(
                [tool, "--video", os.path.join(vd, "video.mp4"), "--layout", os.path.join(vd, "layout.toml"),
                 "--calib", os.path.join(vd, "calib.toml"), "--bbox", bbox, "-q", "--no-plot", "-o", track]
                + params + a.tool_args.split(),
                capture_output=True, text=True)
            if p.returncode != 0:
                print(f"{kind} seed {seed}: forceps-track failed: {p.stderr.strip()}", file=sys.stderr)
                results.append({"kind": kind, "seed": seed, "error": p.stderr.strip()})
                continue
            e = evaluate(vd, track, a.scale)
            e["fps"] = json.load(open(track[:-4] + ".json"))["frames_per_s"]
            e.update(kind=kind, seed=seed, finish=finish, nuisances=nuis, box_px=bbox,
                     box_off_tip_px=box_off)
            if a.paper and seed == seeds[0]:
                focal, baseline = focal_baseline(os.path.join(vd, "calib.toml"))
                pp = subprocess.run(
                    [sys.executable, os.path.join(here, "paper_pipeline.py"), os.path.join(vd, "video.mp4"),
                     "--bbox", bbox, "--focal-px", str(focal), "--baseline-mm", str(baseline), "--fixed",
                     "-o", vd + "-paper.csv"],
                    capture_output=True, text=True, check=True)
                e["paper_fps"] = json.loads(pp.stdout)["frames_per_s"]
            results.append(e)
            d = "-" if e["depth"] is None else f"{100 * e['depth']:.2f} %"
            extra = f", paper {e['paper_fps']:.1f} fps ({e['fps'] / e['paper_fps']:.1f}x)" if "paper_fps" in e else ""
            print(f"{kind} seed {seed} ({finish}, {nuis}, box {bbox}): tip10 {100 * e['tip10']:.1f} %, "
                  f"point10 {100 * e['point10']:.1f} %, on mask {100 * e['on_mask']:.1f} %, end10 {100 * e['end10']:.1f} %, "
                  f"end on mask {100 * e['end_on_mask']:.1f} %, true tip on mask {100 * e['truth_on_mask']:.1f} %, depth {d}, "
                  f"{e['fps']:.1f} fps{extra}", flush=True)
    out = {
        "benchmark": "forceps-sweep",
        "date": datetime.date.today().isoformat(),
        "cores": os.cpu_count(),
        "load_before": load_before,
        "load_after": os.getloadavg()[0],
        "seeds": a.seeds,
        "first_seed": a.first_seed,
        "frames": a.frames,
        "scale": a.scale,
        "focal_px": None if optics is None else optics[0],
        "baseline_mm": None if optics is None else optics[1],
        "paper": a.paper,
        "python": sys.executable,
        "opencv_python": cv2.__version__,
        "runs": results,
    }
    if a.json:
        write_json(a.json, out)


if __name__ == "__main__":
    main()
