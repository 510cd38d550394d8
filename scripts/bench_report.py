#!/usr/bin/env python3
"""Make the benchmark tables of docs/benchmarks.md, the tools' pages and the README's figures
from the JSON files the benchmarks write (docs/bench/*.json): nothing in those tables is typed
by hand. A JSON file that is missing leaves its blocks as they are. A Python peer's rows say
which OpenCV build ran them (Debian's python3-opencv, the tools' own, or the pip wheel, with
its parallel framework); a JSON whose wheel peer did not run says why (`wheel_missing`) and the
table repeats it.

Each generated block sits between the lines `<!-- generated: NAME -->` and
`<!-- end generated: NAME -->`; the script replaces what is between them and leaves the rest.
A block whose begin line is indented (inside a list item) gets every line indented alike.

Usage: python3 scripts/bench_report.py [--check]   (from anywhere)
--check: write nothing; exit 1 and name each block that differs from what the JSON gives (the
test suite runs this, so a table typed over or a JSON committed without its tables fails).
"""
import json
import math
import os
import re
import statistics
import sys

CHECK = "--check" in sys.argv[1:]
STALE = []
ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
BENCH = os.path.join(ROOT, "docs", "bench")


def load(name):
    path = os.path.join(BENCH, name + ".json")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        return json.load(f)


def replace_block(path, name, text):
    with open(path) as f:
        doc = f.read()
    begin, end = f"<!-- generated: {name} -->", f"<!-- end generated: {name} -->"
    # A block inside a list item is indented like its begin line, and so is every line of it.
    pattern = re.compile(r"^([ \t]*)" + re.escape(begin) + r".*?" + re.escape(end), re.S | re.M)
    if not pattern.search(doc):
        sys.exit(f"bench_report: {path} has no block '{begin}' ... '{end}'")
    doc = pattern.sub(lambda m: m.group(1) + begin + "\n" + "".join(
        (m.group(1) + line if line else "") + "\n" for line in text.rstrip("\n").split("\n"))
        + m.group(1) + end, doc)
    if CHECK:
        with open(path) as f:
            if f.read() != doc:
                STALE.append(f"{os.path.relpath(path, ROOT)}: {name}")
        return
    with open(path + ".partial", "w") as f:
        f.write(doc)
    os.replace(path + ".partial", path)


def pct(x):
    return "-" if x is None or x != x else f"{x:.2f} %"


def wheel_note(j):
    """The sentence that says why a benchmark's JSON has no pip wheel peer ("" when it has one,
    or when the JSON predates the wheel peer)."""
    why = j.get("wheel_missing")
    return f" The pip wheel peer's rows are missing from this run: {why}." if why else ""


def library(p):
    """A Python peer's OpenCV as a table cell: version, which build, parallel framework."""
    build = "pip wheel" if p.get("label", "").startswith("pip wheel") else "Debian"
    framework = p.get("parallel_framework", "").split(" (")[0]
    return f"{p['opencv']} ({build}{', ' + framework if framework else ''})"


PEER_LABEL = {
    "plain": "plain SGBM (usual settings)",
    "wls": "SGBM + WLS (lambda 8000, sigma 1.5)",
    "dense": "SGBM + WLS + background fill (dense)",
}


def tool_library(version, peers):
    """The tool's OpenCV as a table cell: the Debian peer's cell when it is the same version (the
    tools link Debian's build), else the bare version."""
    same = next((p for p in peers if p.get("opencv") == version and "parallel_framework" in p
                 and not p.get("label", "").startswith("pip wheel")), None)
    return library(same) if same else version


def peer_name(p):
    wheel = " pip wheel" if p.get("label", "").startswith("pip wheel") else ""
    return f"Python, OpenCV {p['opencv']}{wheel}"


def depth_tables(d):
    tool = d["tool"]
    peers = d["peers"]
    same = next((p for p in peers if p["opencv"] == tool["opencv"]), peers[0] if peers else None)
    tool_lib = library(same) if same and same["opencv"] == tool["opencv"] else tool["opencv"]
    lines = [
        f"Run {d['date']} on {d['cores']} cores (load average {d['load_before']:.1f} before); "
        f"median of {tool['runs']} calls per row after a warm-up. Every row: colour images in, grey "
        f"conversion inside the timed region, OpenCV threads as stated. \"all\" counts every pixel "
        f"with ground truth and a missing estimate as an error; \"estimated\" counts only the pixels "
        f"the method gives a disparity for; density is their share. Time ratio against plain SGBM "
        f"in Python on the same OpenCV build ({same['opencv'] if same else '?'}); rows of other OpenCV builds "
        f"(the pip wheel) run the same script on the same images with the same threads and tell library speed "
        f"apart from the tool's own cost.{wheel_note(d)}",
        "",
        "| pair | method | OpenCV | threads | error, all px | error, estimated px | density | ms/pair | time vs plain SGBM |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for pair, metric in (("cones", "bad 1.0"), ("kitti", "D1")):
        base = same[pair]["plain"]["ms"] if same else None
        ratio = lambda ms: "-" if not base else f"{ms / base:.2f}x"
        for p in peers:
            for key in ("plain", "wls", "dense"):
                r = p[pair][key]
                lines.append(
                    f"| {pair} ({metric}) | {peer_name(p)}: {PEER_LABEL[key]} | {library(p)} | {p['threads']} | "
                    f"{pct(r['error_all_pct'])} | {pct(r['error_estimated_pct'])} | {r['density_pct']:.1f} % | "
                    f"{r['ms']:.1f} | {ratio(r['ms'])} |")
        for r in tool["rows"]:
            if r["pair"] != pair:
                continue
            lines.append(
                f"| {pair} ({metric}) | stereo-depth `{r['preset']}` | {tool_lib} | {tool['threads']} | "
                f"{pct(r['error_all_pct'])} | {pct(r['error_estimated_pct'])} | {r['density_pct']:.1f} % | "
                f"{r['ms']:.1f} | {ratio(r['ms'])} |")
    b = tool.get("batch")
    if b:
        lines += [
            "",
            f"kitti-clip-a, {b['pairs']} pairs, `default` preset, decode + match, best of 3 interleaved rounds:",
            "",
            "| run | pairs/s | batch speed-up |",
            "|---|---|---|",
            f"| sequential loop, OpenCV's own threads ({b['sequential_cv_threads']}) | {b['sequential_pairs_per_s']:.2f} | {b['parallel_pairs_per_s'] / b['sequential_pairs_per_s']:.2f}x |",
            f"| sequential loop, 1 OpenCV thread | {b['sequential_1_thread_pairs_per_s']:.2f} | {b['parallel_pairs_per_s'] / b['sequential_1_thread_pairs_per_s']:.2f}x |",
            f"| rayon batch, {b['workers']} workers, 1 OpenCV thread each | {b['parallel_pairs_per_s']:.2f} | - |",
        ]
    return "\n".join(lines)


def depth_readme(d):
    tool = {(r["pair"], r["preset"]): r for r in d["tool"]["rows"]}
    same = next((p for p in d["peers"] if p["opencv"] == d["tool"]["opencv"]), d["peers"][0])
    out = []
    for pair, preset, metric, name in (("cones", "middlebury", "bad 1.0", "Middlebury cones"),
                                       ("kitti", "kitti", "D1", "KITTI 2012 #70")):
        t, plain, dense = tool[(pair, preset)], same[pair]["plain"], same[pair]["dense"]
        out.append(
            f"On {name} the `{preset}` preset reaches {t['error_all_pct']:.1f} % {metric} over all pixels "
            f"({t['density_pct']:.0f} % dense); the strongest dense OpenCV-only peer (SGBM + WLS + background "
            f"fill, same OpenCV) {dense['error_all_pct']:.1f} %; plain SGBM {plain['error_all_pct']:.1f} % over all "
            f"pixels, {plain['error_estimated_pct']:.1f} % over the {plain['density_pct']:.0f} % it estimates.")
    return " ".join(out)


def presets_table(d):
    """Each preset's figures on the two shared pairs, for the presets table of docs/stereo-depth.md."""
    tool = {(r["pair"], r["preset"]): r for r in d["tool"]["rows"]}
    same = next((p for p in d["peers"] if p["opencv"] == d["tool"]["opencv"]), d["peers"][0])
    lines = [
        f"The presets measured (run {d['date']}, `crates/stereo-depth/bench/depth_bench.sh`; every row of "
        f"[benchmarks.md](benchmarks.md#stereo-depth-cratesstereo-depthbenchdepth_benchsh)): error over all pixels "
        f"with ground truth (a missing estimate is an error), and time per pair over plain SGBM in Python on the "
        f"same OpenCV {same['opencv']}, same threads.",
        "",
        "| preset | cones bad 1.0 | KITTI #70 D1 | time vs plain SGBM, cones / KITTI |",
        "|---|---|---|---|",
    ]
    for preset in dict.fromkeys(r["preset"] for r in d["tool"]["rows"]):
        c, k = tool.get(("cones", preset)), tool.get(("kitti", preset))
        if not c or not k:
            continue
        lines.append(f"| `{preset}` | {c['error_all_pct']:.1f} % | {k['error_all_pct']:.1f} % | "
                     f"{c['ms'] / same['cones']['plain']['ms']:.2f}x / {k['ms'] / same['kitti']['plain']['ms']:.2f}x |")
    p = same
    lines.append(f"| Python plain SGBM (OpenCV {p['opencv']}) | {p['cones']['plain']['error_all_pct']:.1f} % | "
                 f"{p['kitti']['plain']['error_all_pct']:.1f} % | 1.00x / 1.00x |")
    return "\n".join(lines)


def calib_table(c):
    lines = [
        f"Run {c['date']} on {c['cores']} cores (load average {c['load_before']:.1f} before), median of "
        f"{c['repeat']} runs. \"defaults\": the tool's joint refinement, automatic cornerSubPix window and "
        f"outlier rule; \"peer-equivalent\": `--fix-intrinsics --subpix-window 11 --keep-outliers`, the "
        f"peer's work. Threads: detection threads (the peer detects in sequence). \"vs tool\": in-process "
        f"time over the tool's, same set, peer-equivalent flags, 1 thread. Every row uses OpenCV's default "
        f"thread count inside its calls ({calib_cv_threads(c)}).{wheel_note(c)}",
        "",
        "| set | who | flags | threads | OpenCV | pairs used | stereo RMS px | baseline | rect. mean dy px | detect s | calib s | in-process s | wall s | vs tool |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in c["rows"]:
        ref = next(x for x in c["rows"] if x["set"] == r["set"] and x["who"] == "stereo-calib"
                   and x["flags"] == "peer-equivalent" and x["threads"] == 1)
        lines.append(
            f"| {r['set']} | {r['who']} | {r['flags']} | {r['threads']} | {calib_library(r, c)} | {r['pairs_used']}/{r['pairs_total']} | "
            f"{r['rms_px']:.3f} | {r['baseline_mm']:.3f} | {r['rectified_y_error_mean_px']:.3f} | {r['detection_s']:.3f} | "
            f"{r['calibration_s']:.3f} | {r['in_process_s']:.3f} | {r['wall_s']:.3f} | {r['in_process_s'] / ref['in_process_s']:.2f}x |")
    return "\n".join(lines)


def calib_library(r, c):
    if "parallel_framework" in r:
        return library(r)
    return tool_library(r["opencv"], c["rows"])


def calib_cv_threads(c):
    peers = {r["who"].removeprefix("Python peer, "): r for r in c["rows"] if r["who"] != "stereo-calib"}
    if not any("opencv_threads" in r for r in peers.values()):
        return "the tool's and the peers' alike"
    return "; ".join(f"{who}: {r['opencv_threads']}, {r['parallel_framework'].split(' (')[0]}"
                     for who, r in peers.items() if "opencv_threads" in r)


def calib_sets_table(c):
    lines = [
        f"Run {c['date']} (`crates/stereo-calib/bench/calib_bench.py`; the timings are in "
        f"[benchmarks.md](benchmarks.md)). Every detected pair that each run keeps is used; the RMS "
        f"figures are over all corners of those pairs, the rectified row error over the corners of "
        f"every used pair after rectification. Accuracy does not depend on the thread count: the "
        f"rows are the 1-thread runs. Baseline in squares where the set's square size is not known "
        f"(opencv-9x6), else mm.",
        "",
        "| set | run | OpenCV | pairs | stereo RMS px | mono RMS L/R px | baseline | fx left px | rect. mean / max dy px |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in c["rows"]:
        if r["threads"] != 1 or "left_rms_px" not in r:
            continue
        who = r["who"] if r["who"] != "stereo-calib" else (
            "stereo-calib (defaults)" if r["flags"] == "defaults"
            else "stereo-calib `--fix-intrinsics --subpix-window 11 --keep-outliers`")
        unit = "sq" if r.get("square_mm") == 1.0 else "mm"
        mx = r.get("rectified_y_error_max_px")
        lines.append(
            f"| {r['set']} | {who} | {calib_library(r, c)} | {r['pairs_used']}/{r['pairs_total']} | {r['rms_px']:.3f} | "
            f"{r['left_rms_px']:.3f} / {r['right_rms_px']:.3f} | {r['baseline_mm']:.3f} {unit} | {r['fx_left_px']:.2f} | "
            f"{r['rectified_y_error_mean_px']:.3f} / {'-' if mx is None else f'{mx:.2f}'} |")
    return "\n".join(lines)


def forceps_table(f):
    base = next(r for r in f["rows"] if r["pipeline"] == "paper pipeline (as published)")
    peers = [r for r in f["rows"] if r["who"] != "tool" and "threads" in r]
    threads = (" OpenCV threads: the tool's default (one per core, beside its decoding, tracking and disparity "
               "threads); the peers' `cv2.setNumThreads` as in the column." if peers else "")
    python = (f"The peers are the same script on `{f['peer_python']}` (Debian's build, the tool's own OpenCV) "
              f"and, where the OpenCV column says pip wheel, on the pip wheel (its own FFmpeg decodes the video)."
              if any(r["who"] == "peer-wheel" for r in f["rows"]) else f"The peer is `{f['peer_python']}`.")
    lines = [
        f"Run {f['date']} on {f['cores']} cores (load average {f['load_before']:.1f} before), {f['frames']} frames of a "
        f"{f['video']}. \"reported tip\": the point each pipeline reports (forceps-track's tip, the paper "
        f"pipeline's box centre) within 10 px of the true tip; \"box centre\": the tracker's box centre, which "
        f"favours a tool that re-centres its box on its own tip. {python}{threads}{wheel_note(f)}",
        "",
        "| pipeline | OpenCV | frames/s | vs paper | reported tip within 10 px | median tip error px | box centre within 10 px | tip depth median error | frames with depth |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in f["rows"]:
        d = r["depth_median_rel_err"]
        t = r["tip_median_px"]
        lines.append(
            f"| {r['pipeline']} | {library(r) if r['who'] != 'tool' and 'parallel_framework' in r else tool_library(r['opencv'], peers)}"
            f"{', ' + str(r['threads']) + ' threads' if 'threads' in r else ''} | {r['frames_per_s']:.1f} | {r['frames_per_s'] / base['frames_per_s']:.1f}x | "
            f"{100 * r['tip_near_10px']:.1f} % | {'-' if t is None else f'{t:.1f}'} | {100 * r['box_near_10px']:.1f} % | "
            f"{'-' if d is None else f'{100 * d:.2f} %'} | {r['depth_frames']}/{r['frames']} |")
    t = f["tool_timing_ms_per_frame"]
    st = f["tool_statuses"]
    lines += [
        "",
        "forceps-track time per frame (ms; tracking and disparity run in parallel): "
        + ", ".join(f"{k} {x:.1f}" for k, x in t.items()),
        f"tip measured in parallel with the tracker in {st['parallel_measurements']} of {st['frames']} frames; "
        f"statuses: {st['tracked']} tracked, {st['suspect']} suspect, {st['reacquired']} reacquired, {st['lost']} lost",
    ]
    return "\n".join(lines)


def slam_table(s):
    lines = [
        f"Run {s['date']} on {s['cores']} cores (load average {s['load_before']:.1f} before, "
        f"{s['load_after']:.1f} after); `{s['sequence']}`, {s['frames']} frames, {s['path_m']:.1f} m of path. "
        f"Every frame counts: the ATE is the {s['ate']}; frames/s is the {s['timing']}, so both sides "
        f"pay for reading their PNGs; \"in process\" is each program's own clock in its last run "
        f"(the tool's `summary.json`, the peer's loop), not the best run. \"speed vs peer\" is against the "
        f"peer on the tool's own OpenCV build; a pip wheel row is the same peer script on a newer OpenCV "
        f"(library speed).{wheel_note(s)}",
        "",
        "| design | OpenCV | threads | frames | ATE RMSE | % of path | frames/s (whole process, best run) | frames/s (in process, last run) | speed vs peer |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    peer = next(r for r in s["rows"] if r["who"] == "peer")
    for r in s["rows"]:
        fip = r.get("frames_per_s_in_process")
        lines.append(
            f"| {r['design']} | {library(r) if 'label' in r else tool_library(r['opencv'], s['rows'])} | {r['threads']}: {r['threads_note']} | {r['frames']} | "
            f"{r['ate_rmse_m']:.3f} m | {r['ate_pct_of_path']:.2f} % | {r['frames_per_s']:.2f} | "
            f"{'-' if fip is None else f'{fip:.2f}'} | {r['frames_per_s'] / peer['frames_per_s']:.2f}x |")
    t = s.get("tool_time_ms")
    if t:
        stages = ", ".join(f"{k.removesuffix('_ms')} {v / s['frames']:.1f}" for k, v in t.items()
                           if k.endswith("_ms") and k not in ("total_ms", "per_frame_ms"))
        lines += ["", f"stereo-slam's time per frame by stage (ms, its last run): {stages}; total {t['per_frame_ms']:.1f}."]
    return "\n".join(lines)


def slam_readme(s):
    tool = next(r for r in s["rows"] if r["who"] == "tool")
    peer = next(r for r in s["rows"] if r["who"] == "peer")
    return (f"On the shared KITTI clip ({s['frames']} frames): ATE {tool['ate_pct_of_path']:.2f} % of the path "
            f"(the OpenCV Python frame-to-frame design on the same OpenCV {peer['opencv']}: "
            f"{peer['ate_pct_of_path']:.2f} %) at {s['speed_ratio']:.1f}x its frame rate (whole process, "
            f"{tool['threads']} threads each).")


def restarts(r):
    """'run / the descent that found the set' of one search (older runs had no restarts)."""
    if "restarts" not in r:
        return "-"
    best = "first descent" if r["best_descent"] == 0 else f"restart {r['best_descent']}"
    return f"{r['restarts']} of {r['restarts_max']} / {best}"


def minimised(r):
    """What one tune search minimised, for the tables."""
    return f"{r['metric']} (`--gt`)" if r["score"] == "gt" else "self-supervised (`--score self`)"


def tune_seeds(t):
    """The seeds of a tune run, the first making the main table (older runs had one seed)."""
    return t.get("seeds", [t["searches"][0]["seed"]])


def tune_tables(t):
    lines = [
        f"Run {t['date']} on {t['cores']} cores (load average {t['load_before']:.1f} before the first search, "
        f"{t['load_after']:.1f} after the last; each row's own load in its last column), OpenCV {t['opencv']}, "
        f"{t['threads']} threads ({t['threads_note']}). Start `{t['start']}`, time budget "
        f"{t['budget_s']:.0f} s per search. The error counts {t['pixels']}; \"re-run\" is "
        f"`stereo-depth --params TUNED.toml` then `stereo-depth eval` on the written file.",
        "",
        "| pair | what is minimised | error at start | error tuned | change | re-run: error / density | sets | rounds | restarts: run / best from | time | stop | load before / after |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    seeds = tune_seeds(t)
    first = [r for r in t["searches"] if r["seed"] == seeds[0]]
    lines[0] += f" Seed {seeds[0]}; the other seeds are in the table after it."  if len(seeds) > 1 else ""
    for r in first:
        what = minimised(r)
        m, sec = divmod(r["time_s"], 60)
        lines.append(
            f"| {r['pair']} ({r['metric']}) | {what} | {r['error_start_pct']:.2f} % | {r['error_tuned_pct']:.2f} % | "
            f"{r['error_tuned_pct'] - r['error_start_pct']:+.1f} points | {r['rerun_error_all_pct']:.2f} % / "
            f"{r['rerun_density_pct']:.1f} % | {r['sets']} | {r['rounds']} | {restarts(r)} | {m} min {sec:02d} s | {r['stop']} | "
            f"{r['load_before']:.1f} / {r['load_after']:.1f} |")
    if len(seeds) > 1:
        lines += [
            "",
            f"The searches with ground truth at the seeds {', '.join(map(str, seeds))} (the seed orders the dimensions "
            "and draws the restarts' changes): the error reached, by seed, and its median and worst over the seeds.",
            "",
            "| pair | what is minimised | " + " | ".join(f"seed {x}" for x in seeds) + " | median / worst | gain: median / least | longest search |",
            "|---|---|" + "---|" * len(seeds) + "---|---|---|",
        ]
        for r0 in first:
            by_seed = {r["seed"]: r for r in t["searches"] if r["pair"] == r0["pair"] and r["score"] == r0["score"]}
            if len(by_seed) < 2:
                continue
            errs = [by_seed[x]["error_tuned_pct"] for x in seeds if x in by_seed]
            what = minimised(r0)
            m, sec = divmod(max(r["time_s"] for r in by_seed.values()), 60)
            lines.append(f"| {r0['pair']} ({r0['metric']}) | {what} | "
                         + " | ".join(f"{by_seed[x]['error_tuned_pct']:.2f} %" if x in by_seed else "-" for x in seeds)
                         + f" | {statistics.median(errs):.2f} / {max(errs):.2f} % | "
                         f"{r0['error_start_pct'] - statistics.median(errs):.1f} / {r0['error_start_pct'] - max(errs):.1f} points | "
                         f"{m} min {sec:02d} s |")
    k = t["rank"]
    lines += [
        "",
        f"Rank correlation: {k['rows'][0]['sets']} random `{k['start']}`-space sets (seed {k['seed']}), each scored "
        f"by the self-supervised score and by the true error over every pixel with ground truth, OpenCV "
        f"{k['opencv']}, {k['threads']} threads (load average {k['load_before']:.1f} before):",
        "",
        "| pair | metric | sets | Spearman | true error of the sets | time |",
        "|---|---|---|---|---|---|",
    ]
    for r in k["rows"]:
        lines.append(f"| {r['pair']} | {r['metric']} | {r['sets']} | {r['spearman']:.3f} | "
                     f"{r['true_error_min_pct']:.1f} .. {r['true_error_max_pct']:.1f} % | {r['time_s']:.0f} s |")
    return "\n".join(lines)


def tune_readme(t):
    first = tune_seeds(t)[0]
    by = {(r["pair"], r["score"]): r for r in t["searches"] if r["seed"] == first}
    g, s = by[("middlebury2003-cones", "gt")], by[("middlebury2003-cones", "self")]
    return (f"From `plain-sgbm` on cones ({g['error_start_pct']:.1f} % bad 1.0 over all pixels) it reaches "
            f"{g['error_tuned_pct']:.1f} % with ground truth and {s['error_tuned_pct']:.1f} % without.")


def synth_table(y):
    one, many = y["runs"][0], y["runs"][-1]
    lines = [
        f"Run {y['date']} on {y['cores']} cores (load average {y['load_before']:.1f} before, "
        f"{y['load_after']:.1f} after); wall clock in s, best of {one['runs']} renders per scene (the video "
        f"setup once), rayon threads as in the header; every pixel of both views is rendered.",
        "",
        f"| scene | {one['threads']} thread{'s' if one['threads'] > 1 else ''} | {many['threads']} threads |",
        "|---|---|---|",
    ]
    for a, b in zip(one["rows"], many["rows"]):
        lines.append(f"| {a['scene']} | {a['seconds']:.3f} s | {b['seconds']:.3f} s |")
    return "\n".join(lines)


def uncalibrated_table(u):
    """forceps-track without calibration on misaligned rigs (crates/forceps-track/bench/uncalibrated_sweep.py)."""
    runs = u["runs"]
    seeds = sorted({r["seed"] for r in runs})
    lines = [
        f"Run {u['date']} ({'load average ' + format(u['load_before'], '.1f') + ' before' if u.get('load_before') is not None else 'load not recorded'}), {u['frames']} frames per video at scale "
        f"{u['scale']} of 2600x1000, seeds {seeds[0]}-{seeds[-1]} per kind; each seed draws the right view's "
        "misalignment (roll up to 2 degrees, vertical shift up to 10 px at full size, zoom up to 1 %); true focal "
        "length and baseline, no calibration; tip within 10 px at full size; depth error = median relative error "
        "of the tip depth. `aligned`: the rendered video; `estimated`: the misaligned video, rectification "
        "estimated from it (default); `unchecked`: the misaligned video with `--no-rectify-estimate`.",
        "",
        "| kind | run | tip within 10 px, median / worst seed | depth error, median / worst seed | row error before -> after, worst |",
        "|---|---|---|---|---|",
    ]
    for kind in dict.fromkeys(r["kind"] for r in runs):
        rs = [r for r in runs if r["kind"] == kind]
        for n in ("aligned", "estimated", "unchecked"):
            ok = [r[n] for r in rs if "error" not in r[n]]
            failed = len(rs) - len(ok)
            if not ok:
                lines.append(f"| {kind} | {n} | all {failed} runs failed | | |")
                continue
            tips = [x["tip10"] for x in ok]
            deps = [x["depth"] for x in ok]
            rows = [(x["before_px"], x["after_px"]) for x in ok if x.get("after_px") is not None]
            row = f"{max(b for b, _ in rows):.2f} -> {max(a for _, a in rows):.2f} px" if rows else "-"
            note = f" ({failed} failed)" if failed else ""
            lines.append(
                f"| {kind} | {n}{note} | {100 * statistics.median(tips):.0f} / {100 * min(tips):.0f} % | "
                f"{100 * statistics.median(deps):.1f} / {100 * max(deps):.1f} % | {row} |"
            )
    return "\n".join(lines)


def box_sizes_table(b):
    """forceps-track's cost and accuracy against the first box's size (crates/forceps-track/bench/box_sizes.py)."""
    kinds = list(dict.fromkeys(r["kind"] for r in b["runs"]))
    seeds = f"seeds {b['first_seed']}-{b['first_seed'] + b['seeds'] - 1}"
    lines = [
        f"Run {b['date']} on {b['cores']} cores (load average {b['load_before']:.1f} before, {b['load_after']:.1f} after): "
        f"`box_sizes.py --first-seed {b['first_seed']} --seeds {b['seeds']} --frames {b['frames']}`, {seeds} of "
        f"{', '.join(kinds)} ({len(kinds) * b['seeds']} videos), 2600x1000 side by side, the true calibration; a square "
        "first box of each side centred on the first true tip. CPU is the tool's user + sys time over its frames; "
        "\"after the first frame\" subtracts a run of the first frame alone (the fixed start: libraries, video, "
        f"the tracker's start and the first frame's wide search, {b['summary'][0]['cpu_first_ms']:.0f} ms of CPU at "
        "the smallest box) and divides by the frames after it: the cost a frame of a long video, the figure for "
        "issue 12's bar. frames/s is the tool's own. The paper-style pipeline (`paper_pipeline.py --fixed`, "
        f"OpenCV {b['opencv_python']} Python) runs on the first seed of each kind at every side, alternating with the tool.",
        "",
        "| box side | videos | tip within 10 px: median / worst | CPU ms a frame, whole run (median) | over the smallest box | CPU ms a frame after the first (median) | over the smallest box | frames/s (median) | paper frames/s | vs paper |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in b["summary"]:
        paper = "-" if s["paper_fps"] is None else f"{s['paper_fps']:.1f}"
        ratio = "-" if s["ratio_to_paper"] is None else f"{s['ratio_to_paper']:.1f}x"
        lines.append(
            f"| {s['side']} px | {s['videos']} | {100 * s['tip10_median']:.1f} / {100 * s['tip10_worst']:.1f} % | "
            f"{s['cpu_ms_per_frame']:.1f} | {s['cpu_over_smallest']:.2f}x | {s['cpu_ms_per_frame_after_first']:.1f} | "
            f"{s['after_first_over_smallest']:.2f}x | {s['fps']:.1f} | {paper} | {ratio} |"
        )
    # Each video's own ratio of the largest box over the smallest, after the first frame.
    sides = [s["side"] for s in b["summary"]]
    cost = {(r["kind"], r["seed"], r["side"]): r["cpu_ms_per_frame_after_first"] for r in b["runs"]
            if "error" not in r}
    own = sorted(cost[(k, sd, sides[-1])] / cost[(k, sd, sides[0])] for (k, sd, side) in cost
                 if side == sides[0] and (k, sd, sides[-1]) in cost)
    if len(sides) > 1 and own:
        lines += ["", f"Each video's own ratio of the {sides[-1]} px box's CPU a frame after the first over the "
                      f"{sides[0]} px box's: median {statistics.median(own):.2f}x, from {own[0]:.2f}x to "
                      f"{own[-1]:.2f}x over the {len(own)} videos."]
    return "\n".join(lines)


def calib_rendered_table(c):
    """stereo-calib against the truth of rendered sets (crates/stereo-calib/bench/rendered_bench.py)."""
    rows = c["rows"]
    sources = dict.fromkeys((r["set"], r["source"]) for r in rows)
    lines = [
        f"Run {c['date']} (`crates/stereo-calib/bench/rendered_bench.py`); errors against the truth, signed "
        f"(estimate minus truth, relative), rotation: the angle of R_est R_true^T. "
        + "; ".join(f"\"{s}\": `{src.split(' (')[0]}`{' (' + src.split(' (')[1] if ' (' in src else ''}"
                    for s, src in sources) + ".",
        "",
        "| set | mode | pairs | stereo RMS px | fx / fy left | fx / fy right | baseline | rotation | reported 1 sigma, fx / fy left, right |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        sigma = (f"{r['sigma_fx_left_pct']:.3f} / {r['sigma_fy_left_pct']:.3f} %, {r['sigma_fx_right_pct']:.3f} / "
                 f"{r['sigma_fy_right_pct']:.3f} %" if "sigma_fx_left_pct" in r else "-")
        lines.append(
            f"| {r['set']} | {r['mode']} | {r['pairs_used']}/{r['pairs_total']} | {r['rms_px']:.3f} | "
            f"{r['fx_left_pct']:+.3f} / {r['fy_left_pct']:+.3f} % | {r['fx_right_pct']:+.3f} / {r['fy_right_pct']:+.3f} % | "
            f"{r['baseline_pct']:+.3f} % | {r['rotation_deg']:.3f} deg | {sigma} |")
    b = c.get("bounds")
    if b:
        def meets(r):
            focal = max(abs(r[k]) for k in ("fx_left_pct", "fy_left_pct", "fx_right_pct", "fy_right_pct"))
            return (focal <= b["focal_pct"], abs(r["baseline_pct"]) <= b["baseline_pct"],
                    r["rotation_deg"] <= b["rotation_deg"])
        lines += ["", f"The issue's bounds (fx, fy {b['focal_pct']} %, baseline {b['baseline_pct']} %, rotation "
                  f"{b['rotation_deg']} deg), per row, focal lengths / baseline / rotation: "
                  + "; ".join(f"{r['set']} {r['mode']}: " + " / ".join("met" if m else "not met" for m in meets(r))
                              for r in rows) + "."]
    return "\n".join(lines)


def sweep_table(w, ref=None):
    """forceps-track over seeds of every instrument kind (crates/forceps-track/bench/sweep.py)."""
    runs = w["runs"]
    kinds = list(dict.fromkeys(r["kind"] for r in runs))
    kinds_arg = "" if len(kinds) == 5 else f" --kinds {','.join(kinds)}"
    size = "2600x1000 side by side" + ("" if w["scale"] == 1 else f" scaled by {w['scale']:g}")
    optics = w.get("focal_px") is not None
    optics_arg = f" --focal-px {w['focal_px']:g} --baseline-mm {w['baseline_mm']:g}" if optics else ""
    if optics:
        size += (f", rendered through a focal length of {w['focal_px']:g} px and a baseline of "
                 f"{w['baseline_mm']:g} mm (the other tables: 1000 px, 5 mm)")
    lines = [
        f"Run {w['date']} on {w['cores']} cores (load average {w['load_before']:.1f} before, {w['load_after']:.1f} "
        f"after): `sweep.py --seeds {w['seeds']} --frames {w['frames']} --scale {w['scale']:g}"
        f"{' --paper' if w['paper'] else ''}{kinds_arg}{optics_arg}`, seeds {w['first_seed']}-{w['first_seed'] + w['seeds'] - 1} of each kind, "
        f"{size}, the true calibration; tip within 10 px (x scale) of the true tip; "
        + (f"\"vs paper\": the tool's frames/s over the paper-style pipeline's (`paper_pipeline.py --fixed`, OpenCV "
           f"{w['opencv_python']} Python) on the first seed's video in the same run. The machine is shared: frame rates "
           f"swing with the load; the ratio, measured on the same video in the same run, is the figure."
           if w["paper"] else "without the paper pipeline (no speed ratio)."),
        "",
        "| kind | seeds | tip within 10 px: median / worst | the user's point (tracker) within 10 px: median / worst "
        "| tip on mask "
        "| end point within 10 px | end point on mask | true tip on mask | depth error: median / worst "
        "| frames/s median | vs paper |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for kind in dict.fromkeys(r["kind"] for r in runs):
        rs = [r for r in runs if r["kind"] == kind and "error" not in r]
        failed = sum(1 for r in runs if r["kind"] == kind and "error" in r)
        if not rs:
            lines.append(f"| {kind} | all {failed} failed | | | | | | | | | |")
            continue

        def mw(key, worst=min):
            v = [r[key] for r in rs if r[key] is not None]
            return (statistics.median(v), worst(v)) if v else None

        pc = lambda x: "-" if x is None else f"{100 * x[0]:.1f} / {100 * x[1]:.1f} %"
        dm = mw("depth", max)
        ratio = [r["fps"] / r["paper_fps"] for r in rs if "paper_fps" in r]
        lines.append(
            f"| {kind} | {len(rs)}{f' ({failed} failed)' if failed else ''} | {pc(mw('tip10'))} | {pc(mw('point10'))} | "
            f"{pc(mw('on_mask'))} | {pc(mw('end10'))} | {pc(mw('end_on_mask'))} | {pc(mw('truth_on_mask'))} | "
            f"{'-' if dm is None else f'{100 * dm[0]:.2f} / {100 * dm[1]:.2f} %'} | "
            f"{statistics.median(r['fps'] for r in rs):.1f} | {f'{statistics.median(ratio):.1f}x' if ratio else '-'} |")
    failed = [r for r in runs if "error" in r]
    if failed:
        lines += ["", "Failed runs (forceps-track's error): " + "; ".join(
            f"{r['kind']} seed {r['seed']}: \"{r['error'].removeprefix('forceps-track: error: ').replace('`', '')}\""
            for r in failed) + "."]
    if ref is not None:
        lines += ["", paired_with(runs, ref)]
    edge = edge_split(runs, ref)
    if edge:
        lines += ["", edge]
    seen = visibility(runs)
    if seen:
        lines += ["", seen]
    off = misses(runs)
    if off:
        lines += ["", off]
    return "\n".join(lines)


def misses(runs):
    """Where the frames whose tip is off lie (sweep.py's off_* and no_tip; older runs lack
    them), over the videos with a crossing instrument and over those without."""
    rs = [r for r in runs if "error" not in r and "off_far" in r]
    if not rs:
        return ""
    keys = [("tip10", "within 10 px"), ("off_10_20", "10-20 px off"),
            ("off_on_jaw_end", "more than 20 px off on one jaw's end (jaws more than 20 px apart)"),
            ("off_far", "more than 20 px off elsewhere"), ("no_tip", "no tip")]
    parts = []
    for label, group in (("with a crossing instrument", [r for r in rs if r["nuisances"].get("crossings")]),
                         ("without one", [r for r in rs if not r["nuisances"].get("crossings")])):
        frames = sum(r["frames"] for r in group)
        if not frames:
            continue
        share = lambda k: 100 * sum(r[k] * r["frames"] for r in group) / frames
        parts.append(f"the {len(group)} videos {label} ({frames} frames): "
                     + ", ".join(f"{name} {share(k):.1f} %" for k, name in keys))
    return "Where the reported tip is, frame by frame (px x scale, as above): " + "; ".join(parts) + "."


def visibility(runs):
    """Whether the worst seeds fail where the tip is hidden (sweep.py's ends_visible and
    tip10_where_visible; older runs lack them)."""
    rs = [r for r in runs if "error" not in r and r.get("ends_visible") is not None]
    if not rs:
        return ""
    vis = [r["ends_visible"] for r in rs]
    worst = []
    for kind in dict.fromkeys(r["kind"] for r in rs):
        r = min((r for r in rs if r["kind"] == kind), key=lambda r: (r["tip10"], r["seed"]))
        where = "-" if r["tip10_where_visible"] is None else f"{100 * r['tip10_where_visible']:.1f} %"
        worst.append(f"{kind} seed {r['seed']} {100 * r['tip10']:.1f} % (both jaw ends in view in "
                     f"{100 * r['ends_visible']:.1f} % of its frames; over those, {where})")
    return (f"Both true jaw ends are in view (the mask, which loses what a crossing instrument hides, within 4 px of "
            f"each) in {100 * statistics.median(vis):.1f} % of the frames of the median video and {100 * min(vis):.1f} % "
            f"of the worst one's. The worst seed of each kind, its tip within 10 px over all frames and over the "
            f"frames with both ends in view: " + "; ".join(worst) + ".")


def edge_split(runs, ref):
    """The tip figure split by whether the true jaws reach the view's edge (sweep.py's
    jaws_at_edge_from; runs made before it have no such field: None)."""
    ok = [r for r in runs if "error" not in r and "jaws_at_edge_from" in r]
    if not ok:
        return None
    base = {} if ref is None else tip10_by_video(ref)
    inside = [r for r in ok if r["jaws_at_edge_from"] is None]
    first = [r for r in ok if r["jaws_at_edge_from"] == 0]
    later = [r for r in ok if r["jaws_at_edge_from"] not in (None, 0)]
    med = lambda rs, k="tip10": statistics.median(r[k] for r in rs)
    parts = []
    if inside:
        same = [base[(r["kind"], r["seed"])] for r in inside if (r["kind"], r["seed"]) in base]
        parts.append(f"{len(inside)} videos whose true jaw box stays more than 10 px inside the view in every "
                     f"frame: tip within 10 px {100 * med(inside):.1f} % at the median"
                     + (f" (the same videos through the default optics: {100 * statistics.median(same):.1f} %)"
                        if same else ""))
    if first:
        parts.append(f"{len(first)} whose jaws reach the edge on the first frame: {100 * med(first):.1f} % (the first "
                     f"box's centre, which the tool takes as the user's point, a median "
                     f"{med(first, 'box_off_tip_px'):.1f} px from the true tip: the box reaches past the view's "
                     f"edge, except where the tip itself is out of the view)")
    if later:
        parts.append(f"{len(later)} whose jaws reach it later (from frame "
                     f"{statistics.median(r['jaws_at_edge_from'] for r in later):.0f} at the median): "
                     f"{100 * med(later):.1f} %")
    return "Split by the view's edge: " + "; ".join(parts) + "."


def tip10_by_video(sweep):
    """A sweep's tip figure per (kind, seed), failed runs left out."""
    return {(r["kind"], r["seed"]): r["tip10"] for r in sweep["runs"] if "error" not in r}


def paired_with(runs, ref):
    """The tip figure of `runs` against the same kinds and seeds in the sweep `ref`, video by video."""
    base = tip10_by_video(ref)
    pairs = [(r["tip10"], base[(r["kind"], r["seed"])]) for r in runs
             if "error" not in r and (r["kind"], r["seed"]) in base]
    if len(pairs) < 2:
        return "No video of this run is in the default optics' sweep (`sweep20.json`) to compare with."
    d = [100 * (a - b) for a, b in pairs]
    se = statistics.stdev(d) / math.sqrt(len(d))
    return (f"Against the same scenes through the default optics (`sweep20.json`, video by video, "
            f"{len(d)} videos): the tip within 10 px changed by {statistics.mean(d):+.1f} points on average "
            f"(standard error {se:.1f}); {sum(x > 5 for x in d)} videos went up and {sum(x < -5 for x in d)} "
            f"down by more than 5 points.")


def median_worst(values, worst=max):
    """(median, worst) of a list: the median is the upper middle value, as the examples take it."""
    v = sorted(values)
    return v[len(v) // 2], worst(v)


def slam_bias_table(a):
    rows = ["| true disparity | sparse (n) | SGBM `kitti` preset (n) |", "|---|---|---|"]
    by_bin = {}
    for method in ("sparse", "sgbm"):
        for b in a["bias"][method]:
            by_bin.setdefault(tuple(b["true_disparity_px"]), {})[method] = b
    for (lo, hi), m in sorted(by_bin.items()):
        cell = lambda b: f"{b['mean_px']:+.2f} ({b['median_px']:+.2f}) ({b['n']})" if b else "-"
        rows.append(f"| {lo:.0f}-{hi:.0f} px | {cell(m.get('sparse'))} | {cell(m.get('sgbm'))} |")
    return "\n".join(rows)


def offset(o):
    """An offset in px as the docs write it: 1.0, 1.25, 0.5."""
    if o == 0:
        return "0"
    return f"{o:.1f}" if round(o * 10) == o * 10 else f"{o:g}"


def scale_runs(a):
    return {round(r["extra_offset_px"], 3): r for r in a["depth_scale"]}


def slam_scale_table(a):
    runs = scale_runs(a)
    offsets = [o for o in (0.0, 1.0, 1.25, 1.5) if o in runs]
    base = runs[offsets[0]]
    head = "| disparity band (depth at doffs 0) | " + " | ".join(
        f"scale, doffs {offset(o)}" if i == 0 else f"doffs {offset(o)}" for i, o in enumerate(offsets)) + " |"
    rows = [head, "|---|" + "---|" * len(offsets)]
    for i, band in enumerate(base["bands"]):
        lo, hi = band["disparity_px"]
        if lo >= 50:
            continue  # too few points beyond 50 px on the clip for a median that means much
        near, far = band["depth_m"]
        cells = []
        for o in offsets:
            b = [x for x in runs[o]["bands"] if x["disparity_px"] == [lo, hi]]
            cells.append(f"{b[0]['ratio_to_truth']:.3f}" if b else "-")
        rows.append(f"| {lo:.0f}-{hi:.0f} px ({near:.0f}-{far:.0f} m) | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def slam_thirds_table(a):
    runs = scale_runs(a)
    rows = ["| pairs | true turn per frame | doffs | 4-12 px | 12-25 px | 25-50 px |", "|---|---|---|---|---|---|"]
    for o in (0.0, 0.25, 1.25):
        if o not in runs:
            continue
        for t in runs[o]["thirds"]:
            cells = ["-" if c is None else f"{c:.3f}" for c in t["ratio_to_truth_per_band"][:3]]
            rows.append(f"| {t['pairs'][0]}-{t['pairs'][1]} | {t['turn_deg_per_frame']:.2f} deg | {offset(o)} | "
                        + " | ".join(cells) + " |")
    return "\n".join(rows)


def slam_offsets_table(a):
    rows = ["| `disparity_offset_px` | `max_depth_baselines` (= `far_baselines`) | ATE RMSE | % of path | Umeyama scale est/true |",
            "|---|---|---|---|---|"]
    for r in a["offsets"]:
        off = offset(r["disparity_offset_px"])
        if r["disparity_offset_px"] == 0 and r["max_depth_baselines"] == 30 and r["mode"] == "sparse":
            off += " (the calibration's)"
        if r["mode"] != "sparse":
            off += f', `mode = "{r["mode"]}"`'
        depth = f"{r['max_depth_baselines']:g}" + (" (default)" if r["max_depth_baselines"] == 30 and r["mode"] == "sparse" and r["disparity_offset_px"] == 0 else "")
        rows.append(f"| {off} | {depth} | {r['ate_rmse_m']:.3f} m | {r['pct_of_path']:.2f} % | {r['scale_est_true']:.3f} |")
    return "\n".join(rows)


def slam_estimate_table(a):
    rows = ["| on `kitti-clip-a` | estimate | standard error | ATE RMSE | % of path | Umeyama scale est/true | estimation time |",
            "|---|---|---|---|---|---|---|"]
    for r in a["estimate"]:
        if not r["on"]:
            label, est, sig, t = "off (default; the check's correction off in these rows)", "-", "-", "-"
        else:
            label = (f"on, {r['offset_frames']} frames (default `offset_frames`)" if r["offset_frames"] == 20
                     else f"on, {r['offset_frames']} frames (`offset_frames = {r['offset_frames']}`)")
            est = "-" if r["estimate_px"] is None else f"{r['estimate_px']:.2f} px"
            sig = "-" if r["sigma_px"] is None else f"{r['sigma_px']:.2f} px"
            if r["used"] is False:
                est += " (not used)"
            t = f"{r['offset_ms'] / 1000:.2f} s"
        rows.append(f"| {label} | {est} | {sig} | {r['ate_rmse_m']:.3f} m | {r['pct_of_path']:.2f} % | {r['scale_est_true']:.3f} | {t} |")
    return "\n".join(rows)


def grouped(runs, key):
    """The runs by `key(run)`, in the order the keys first appear."""
    out = {}
    for r in runs:
        out.setdefault(key(r), []).append(r)
    return out


def slam_sweep_table(a):
    w = a["sweep"]
    rows = [f"{w['seeds']} seeds, {w['frames']} frames each:", "",
            "| scene | injected px | used | median / worst abs(estimate) px | median / worst ATE on % | worst (on - off) % |",
            "|---|---|---|---|---|---|"]
    for (scene, px), sel in grouped(w["runs"], lambda r: (r["scene"], r["injected_px"])).items():
        used = sum(1 for r in sel if r["used"])
        est = [abs(r["estimate_px"]) for r in sel if r["estimate_px"] is not None]
        em = "- / -" if not est else "{:.3f} / {:.3f}".format(*median_worst(est))
        am, aw = median_worst([r["ate_on_pct"] for r in sel])
        worse = max(r["ate_on_pct"] - r["ate_off_pct"] for r in sel)
        rows.append(f"| {scene} | {px:+.1f} | {used}/{len(sel)} | {em} | {am:.3f} / {aw:.3f} | {worse:+.3f} |")
    return "\n".join(rows)


def slam_check_table(a):
    rows = ["| on `kitti-clip-a` | corrected | correction | offset used | noise | gap | ratio at the offset given / least | depth limit | ATE RMSE | % of path | Umeyama scale est/true |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in a["check"]:
        label = r["label"] + (" (the shipped settings)" if r["label"] == "defaults" else "")
        limit = "-" if r.get("depth_limit_baselines") is None else f"{r['depth_limit_baselines']:.1f} baselines"
        if r["correction_px"] is None:
            rows.append(f"| {label} | - | - | {r['doffs_px']:+.2f} px | - | - | - | {limit} | {r['ate_rmse_m']:.3f} m | {r['pct_of_path']:.2f} % | {r['scale_est_true']:.3f} |")
            continue
        corrected = "yes" if r["applied"] else "no"
        rows.append(
            f"| {label} | {corrected} | {r['correction_px']:.2f} px | {r['doffs_px']:+.2f} px | "
            f"{r['noise_px']:.3f} px | {r['gap_px']:.2f} px | {r['ratio_at_calibration']:.3f} / {r['ratio_least']:.3f} | "
            f"{limit} | {r['ate_rmse_m']:.3f} m | {r['pct_of_path']:.2f} % | {r['scale_est_true']:.3f} |")
    return "\n".join(rows)


def slam_adjustment_table(a):
    w = a["windowed_adjustment"]
    kitti = {r["ba_keyframes"]: r for r in w["kitti"]}
    windows = sorted(kitti)
    head = " | ".join("off (default)" if k == 0 else f"{k} keyframes" for k in windows)
    rows = [f"| sequence | {head} |", "|---|" + "---|" * len(windows),
            "| KITTI clip | " + " | ".join(f"{kitti[k]['pct_of_path']:.3f}" for k in windows) + " |"]
    for scene, sel in grouped(w["renders"], lambda r: r["scene"]).items():
        cells = []
        for k in windows:
            v = [r["pct_of_path"] for r in sel if r["ba_keyframes"] == k]
            cells.append(f"{statistics.median(v):.3f} / {max(v):.3f}" if v else "-")
        rows.append(f"| {scene}, seeds 1-{w['seeds']}: median / worst | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def slam_check_sweep_table(a):
    w = a["check_sweep"]
    rows = [f"{w['seeds']} seeds, {w['frames']} frames each (true offset 0):", "",
            "| scene | calibration's offset | corrected | offset used: median / worst px | noise px (median) | depth limit, baselines (median) | ATE, shipped settings: median / worst % | without the correction | at 30 baselines |",
            "|---|---|---|---|---|---|---|---|---|"]
    for (scene, px), sel in grouped(w["runs"], lambda r: (r["scene"], r["injected_px"])).items():
        corrected = sum(1 for r in sel if r["applied"])
        used = [r["doffs_used_px"] for r in sel]
        used_s = f"{statistics.median(used):+.2f} / {max(used, key=abs):+.2f}"
        noise = [r["noise_px"] for r in sel if r["noise_px"] is not None]
        noise_s = "-" if not noise else f"{statistics.median(noise):.3f}"
        on = median_worst([r["ate_with_pct"] for r in sel])
        off = median_worst([r["ate_without_pct"] for r in sel])
        fixed = median_worst([r["ate_fixed_limit_pct"] for r in sel])
        limit = statistics.median(r["depth_limit_baselines"] for r in sel)
        rows.append(f"| {scene} | {px:+.1f} px | {corrected}/{len(sel)} | {used_s} | {noise_s} | {limit:.0f} | "
                    f"{on[0]:.2f} / {on[1]:.2f} | {off[0]:.2f} / {off[1]:.2f} | {fixed[0]:.2f} / {fixed[1]:.2f} |")
    return "\n".join(rows)


def circles_table(c):
    grids = {"acircles": "asymmetric", "circles": "symmetric"}
    rows = [f"{c['seeds']} seeds of each grid, {c['views']} views at {c['width']}x{c['height']}, "
            f"{c['supersample']}x{c['supersample']} samples per pixel; pairs used {min(s['pairs_used'] for s in c['sets'])}-"
            f"{max(s['pairs_used'] for s in c['sets'])}:", "",
            "| grid | correction | focal | baseline | rotation (worst) | correction median / max px |",
            "|---|---|---|---|---|---|"]
    for grid in ("acircles", "circles"):
        sets = [s for s in c["sets"] if s["grid"] == grid]
        if not sets:
            continue
        name = f"{grids[grid]} {sets[0]['cols']}x{sets[0]['rows']}"
        for side, label in (("off", "off"), ("on", "on (default)")):
            # The example's median: the mean of the two middle values for an even count.
            f = [100 * s[side]["focal_rel"] for s in sets]
            f = (statistics.median(f), max(f))
            b = [100 * s[side]["baseline_rel"] for s in sets]
            b = (statistics.median(b), max(b))
            r = max(s[side]["rotation_deg"] for s in sets)
            corr = ""
            if side == "on":
                med = [s["correction_median_px"] for s in sets]
                mx = [s["correction_max_px"] for s in sets]
                corr = f"{min(med):.3f}-{max(med):.3f} / {min(mx):.3f}-{max(mx):.3f}"
            rows.append(f"| {name} | {label} | {f[0]:.3f} / {f[1]:.3f} % | {b[0]:.3f} / {b[1]:.3f} % | {r:.3f} deg | {corr} |")
    return "\n".join(rows)


def main():
    doc = os.path.join(ROOT, "docs", "benchmarks.md")
    readme = os.path.join(ROOT, "README.md")
    done = []
    d = load("depth")
    if d:
        replace_block(doc, "depth", depth_tables(d))
        replace_block(readme, "depth", depth_readme(d))
        replace_block(os.path.join(ROOT, "docs", "stereo-depth.md"), "presets", presets_table(d))
        done.append("depth")
    c = load("calib")
    if c:
        replace_block(doc, "calib", calib_table(c))
        if "left_rms_px" in c["rows"][0]:
            replace_block(os.path.join(ROOT, "docs", "stereo-calib.md"), "calib-sets", calib_sets_table(c))
        done.append("calib")
    f = load("forceps")
    if f:
        replace_block(doc, "forceps", forceps_table(f))
        done.append("forceps")
    s = load("slam")
    if s:
        replace_block(doc, "slam", slam_table(s))
        replace_block(os.path.join(ROOT, "docs", "stereo-slam.md"), "slam", slam_table(s))
        replace_block(readme, "slam", slam_readme(s))
        done.append("slam")
    t = load("tune")
    if t:
        replace_block(doc, "tune", tune_tables(t))
        replace_block(os.path.join(ROOT, "docs", "stereo-depth.md"), "tune", tune_tables(t))
        replace_block(readme, "tune", tune_readme(t))
        done.append("tune")
    y = load("synth")
    if y:
        replace_block(doc, "synth", synth_table(y))
        replace_block(os.path.join(ROOT, "docs", "stereo-synth.md"), "synth", synth_table(y))
        done.append("synth")
    r = load("calib_rendered")
    if r:
        replace_block(os.path.join(ROOT, "docs", "stereo-calib.md"), "calib-rendered", calib_rendered_table(r))
        done.append("calib_rendered")
    w = load("sweep")
    if w:
        replace_block(os.path.join(ROOT, "docs", "forceps-track.md"), "sweep", sweep_table(w))
        done.append("sweep")
    for name in ("sweep20", "sweep_f900", "sweep_f1400"):
        w = load(name)
        if w:
            ref = load("sweep20") if name != "sweep20" else None
            replace_block(os.path.join(ROOT, "docs", "forceps-track.md"), name.replace("_", "-"), sweep_table(w, ref))
            done.append(name)
    u = load("uncalibrated")
    if u:
        replace_block(os.path.join(ROOT, "docs", "forceps-track.md"), "uncalibrated", uncalibrated_table(u))
        done.append("uncalibrated")
    b = load("box_sizes")
    if b:
        replace_block(os.path.join(ROOT, "docs", "forceps-track.md"), "box-sizes", box_sizes_table(b))
        done.append("box_sizes")
    a = load("slam_analysis")
    if a:
        page = os.path.join(ROOT, "docs", "stereo-slam.md")
        for name, table in (("slam-bias", slam_bias_table), ("slam-scale", slam_scale_table),
                            ("slam-thirds", slam_thirds_table), ("slam-offsets", slam_offsets_table),
                            ("slam-estimate", slam_estimate_table), ("slam-sweep", slam_sweep_table),
                            ("slam-check", slam_check_table), ("slam-check-sweep", slam_check_sweep_table),
                            ("slam-adjustment", slam_adjustment_table)):
            replace_block(page, name, table(a))
        done.append("slam_analysis")
    k = load("circles")
    if k:
        replace_block(os.path.join(ROOT, "docs", "stereo-calib.md"), "circles", circles_table(k))
        done.append("circles")
    if CHECK:
        if STALE:
            sys.exit("bench_report: these generated blocks differ from docs/bench/*.json (run "
                     "python3 scripts/bench_report.py): " + "; ".join(STALE))
        print("bench_report: every generated block matches docs/bench/*.json:", ", ".join(done))
        return
    print("bench_report: tables written for", ", ".join(done) if done else "nothing (no docs/bench/*.json)")


if __name__ == "__main__":
    main()
