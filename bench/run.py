#!/usr/bin/env python3
"""./rescue bench: every benchmark, each figure beside a baseline measured in the same run.

Writes out/bench/results.json and prints a table. ``--only planning,detector,video,slam,ros,survivors,soak,evalset``
runs a subset; ``--quick`` shrinks the workloads (for a smoke run); ``--frames N`` sets the soak's
length (default 5000 frames per source).
"""

import argparse
import importlib
import json
import os
import statistics
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

from bench.baselines import networkx_astar, networkx_grid, plain_astar, plain_cost_field
from bench.machine import machine
from rescue_vslam.params.loader import load_config
from rescue_vslam.detection.detector import make_detection
from rescue_vslam.planning.astar import astar, cost_field, path_cost
from rescue_vslam.planning.plan import plan_frame

SECTIONS = ("planning", "detector", "video", "slam", "ros", "survivors", "soak", "evalset")


def timed(fn, *args):
    start = time.perf_counter()
    value = fn(*args)
    return time.perf_counter() - start, value


def median_ms(samples):
    return 1e3 * statistics.median(samples)


def random_grid(rng, size, density):
    return (rng.random((size, size)) < density).astype(np.uint8)


def random_free_pairs(rng, occ, count):
    free = np.argwhere(occ == 0)
    picks = rng.integers(0, len(free), size=(count, 2))
    return [(tuple(int(v) for v in free[a]), tuple(int(v) for v in free[b])) for a, b in picks]


def bench_astar_protocol(rng, queries):
    """The paper's protocol: 200 random start/goal pairs on 30x30 at 0, 20, 40 % density."""
    rows = []
    for density in (0.0, 0.2, 0.4):
        occ = random_grid(rng, 30, density)
        pairs = random_free_pairs(rng, occ, queries)
        graph = networkx_grid(occ)
        ours, plain, nx_times, ratios = [], [], [], []
        reachable = 0
        for start, goal in pairs:
            # interleaved, so drift in machine load hits all three alike
            t_ours, path = timed(astar, occ, start, goal)
            t_plain, path_plain = timed(plain_astar, occ, start, goal)
            t_nx, path_nx = timed(networkx_astar, graph, start, goal)
            ours.append(t_ours)
            plain.append(t_plain)
            nx_times.append(t_nx)
            if path is not None:
                reachable += 1
                field = cost_field(occ, start)
                ratios.append(path_cost(path) / field[goal] if field[goal] > 0 else 1.0)
                assert abs(path_cost(path) - path_cost(path_plain)) < 1e-9
                assert abs(path_cost(path) - path_cost(path_nx)) < 1e-9
        rows.append({
            "density": density, "queries": len(pairs), "reachable": reachable,
            "ours_ms_median": median_ms(ours), "plain_heapq_ms_median": median_ms(plain),
            "networkx_ms_median": median_ms(nx_times),
            "speedup_vs_plain": statistics.median(plain) / statistics.median(ours),
            "speedup_vs_networkx": statistics.median(nx_times) / statistics.median(ours),
            "path_cost_over_cost_field_mean": float(np.mean(ratios)) if ratios else float("nan"),
            "path_cost_over_cost_field_max": float(np.max(ratios)) if ratios else float("nan"),
        })
    return rows


def bench_cost_field_30(rng, repeats):
    occ = random_grid(rng, 30, 0.2)
    ours, plain = [], []
    for _ in range(repeats):
        ours.append(timed(cost_field, occ, (29, 15))[0])
        plain.append(timed(plain_cost_field, occ, (29, 15))[0])
    same = np.array_equal(np.isinf(cost_field(occ, (29, 15))), np.isinf(plain_cost_field(occ, (29, 15))))
    return {"ours_ms_median": median_ms(ours), "plain_heapq_ms_median": median_ms(plain),
            "speedup_vs_plain": statistics.median(plain) / statistics.median(ours),
            "same_reachability": bool(same)}


def synthetic_people(rng, count, width=768, height=576):
    people = []
    for _ in range(count):
        x, y = rng.uniform(40, width - 40), rng.uniform(40, height - 100)
        people.append(make_detection(0, "person", rng.uniform(0.3, 0.95), x - 20, y - 50, x + 20, y + 50))
    return people


def bench_planning_per_frame(rng, repeats):
    """Occupancy (from a frame-sized mask, or none) + A* for every person + scores, 1..6
    people; the baseline is the plain heapq A* alone for the same people (no occupancy, no
    scores)."""
    config = load_config()
    walls = np.zeros((576, 768), np.uint8)
    walls[300:330, 100:500] = 255
    walls[150:400, 600:620] = 255
    rows = []
    for mask_name, mask in (("no mask", None), ("two walls", walls)):
        for people_count in range(1, 7):
            people = synthetic_people(rng, people_count)
            ours, plain = [], []
            for _ in range(repeats):
                ours.append(timed(plan_frame, people, 768, 576, config, mask)[0])
                plan = plan_frame(people, 768, 576, config, mask)
                start = time.perf_counter()
                for person in plan.persons:
                    plain_astar(plan.occupancy, plan.start_cell, person.cell)
                plain.append(time.perf_counter() - start)
            rows.append({"mask": mask_name, "people": people_count,
                         "ours_ms_median": median_ms(ours),
                         "plain_astar_only_ms_median": median_ms(plain),
                         "ratio_plain_over_ours": statistics.median(plain) / statistics.median(ours)})
    return rows


def bench_growth(rng, sizes, plain_limit):
    rows = []
    for size in sizes:
        start, goal = (size - 1, size // 2), (0, 0)
        for _ in range(20):       # a grid where the far corner is reachable, so A* runs its course
            occ = random_grid(rng, size, 0.2)
            occ[start] = occ[goal] = 0
            if np.isfinite(cost_field(occ, start)[goal]):
                break
        t_astar, path = timed(astar, occ, start, goal)
        t_field, field = timed(cost_field, occ, start)
        row = {"size": size, "cells": size * size, "astar_s": t_astar, "cost_field_s": t_field,
               "reachable": path is not None}
        if size <= plain_limit:
            row["plain_astar_s"] = timed(plain_astar, occ, start, goal)[0]
            row["plain_cost_field_s"] = timed(plain_cost_field, occ, start)[0]
            row["astar_speedup_vs_plain"] = row["plain_astar_s"] / t_astar
            row["cost_field_speedup_vs_plain"] = row["plain_cost_field_s"] / t_field
        rows.append(row)
    return rows


def vtest_frames(count):
    import cv2
    video = os.environ.get("RESCUE_VSLAM_VIDEO") or os.path.join(ROOT, ".cache", "data", "vtest.avi")
    capture = cv2.VideoCapture(video)
    frames = []
    while len(frames) < count:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(frame)
    return video, frames


def image_frames(folder, count):
    import cv2
    names = sorted(n for n in os.listdir(folder) if n.endswith(".png")) if os.path.isdir(folder) else []
    step = max(1, len(names) // max(1, count))
    return [cv2.imread(os.path.join(folder, n)) for n in names[::step][:count]]


def bench_detector(frames, sources=()):
    """Our wrapper's detect() next to a plain YOLO.predict on the same frames, interleaved: on
    vtest.avi (``frames``), then per frame size of ``sources`` ((name, frames) pairs). The
    mission's wrapper gives a static square OpenVINO export an input of the frame's aspect
    (detection/rect_input.py); plain predict, and the wrapper as image and video mode run it
    (its overhead), letterbox to the square."""
    from ultralytics import YOLO
    from rescue_vslam.detection.detector import Detector
    ours = Detector(min_conf=0.25, classes=[0], fit_input=True)      # the mission's input
    square = Detector(ours.model_path, 0.25, [0])                      # image / video mode's
    plain = YOLO(ours.model_path, task="detect")
    plain.predict(frames[0], conf=0.25, classes=[0], batch=1, verbose=False)

    def compare(clip):
        t_ours, t_square, t_plain, n_ours, n_plain = [], [], [], 0, 0
        for frame in clip:
            t_square.append(timed(square.detect, frame)[0])
            seconds, result = timed(lambda f: plain.predict(f, conf=0.25, classes=[0], batch=1,
                                                            verbose=False), frame)
            t_plain.append(seconds)
            n_plain += len(result[0].boxes)
            seconds, found = timed(ours.detect, frame)
            t_ours.append(seconds)
            n_ours += len(found)
        return {"frames": len(clip), "frame_size": "%dx%d" % (clip[0].shape[1], clip[0].shape[0]),
                "network_input": "%dx%d" % tuple(reversed(ours.network_input))
                                 if ours.network_input else "square",
                "ours_ms_median": median_ms(t_ours), "plain_predict_ms_median": median_ms(t_plain),
                "square_ms_median": median_ms(t_square),
                "ours_over_plain": statistics.median(t_ours) / statistics.median(t_plain),
                "people_ours": n_ours, "people_plain": n_plain}

    row = compare(frames)
    row.update({"overhead_pct": 100.0 * (row["square_ms_median"] / row["plain_predict_ms_median"] - 1.0),
                "model": os.path.basename(ours.model_path)})
    row["by_source"] = [dict(compare(clip), source=name) for name, clip in sources if clip]
    return row


def bench_video(frame_count, out_dir):
    """Video mode end to end (reading, detection, planning, drawing, mp4, CSV) on vtest.avi."""
    import rescue_vslam.app.modes as modes
    from rescue_vslam.detection.detector import Detector
    video, frames = vtest_frames(frame_count)
    detector = Detector(min_conf=0.25, classes=[0])
    # baseline: detector alone on the same frames (the floor video mode cannot beat)
    start = time.perf_counter()
    for frame in frames:
        detector.detect(frame)
    detect_only = time.perf_counter() - start
    spent_on_references = []
    original = modes.write_reference_frame

    def timed_reference(*args, **kwargs):
        t0 = time.perf_counter()
        value = original(*args, **kwargs)
        spent_on_references.append(time.perf_counter() - t0)
        return value

    modes.write_reference_frame = timed_reference
    try:
        start = time.perf_counter()
        processed = modes.run_video(video, out_dir, load_config(), max_frames=frame_count,
                                    detector=detector, progress=False)
        total = time.perf_counter() - start
    finally:
        modes.write_reference_frame = original
    loop = total - sum(spent_on_references)
    return {"frames": processed, "total_s": total, "reference_artefacts_s": sum(spent_on_references),
            "fps_end_to_end": processed / total, "fps_without_reference_artefacts": processed / loop,
            "fps_detector_alone": len(frames) / detect_only,
            "ratio_video_over_detector_alone": (processed / loop) / (len(frames) / detect_only)}


def print_table(results):
    def line(*cells):
        print("  ".join(str(c) for c in cells))
    print("\nmachine: %(cpu)s, %(cores)s cores, Python %(python)s" % results["machine"])
    if "astar_protocol" in results:
        print("\nA* per query (30x30, 200 random pairs), median ms: ours | plain heapq | networkx | x plain | x nx | cost/field")
        for r in results["astar_protocol"]:
            line("  %3d%%" % (100 * r["density"]), "%.4f" % r["ours_ms_median"],
                 "%.4f" % r["plain_heapq_ms_median"], "%.4f" % r["networkx_ms_median"],
                 "%.2fx" % r["speedup_vs_plain"], "%.2fx" % r["speedup_vs_networkx"],
                 "%.3f" % r["path_cost_over_cost_field_mean"])
    if "cost_field_30" in results:
        r = results["cost_field_30"]
        print("\ncost field 30x30, median ms: ours %.3f | plain heapq Dijkstra %.3f | %.2fx"
              % (r["ours_ms_median"], r["plain_heapq_ms_median"], r["speedup_vs_plain"]))
    if "planning_per_frame" in results:
        print("\nplanning per frame (occupancy + A* per person + scores), median ms: mask | people | ours | plain A* alone")
        for r in results["planning_per_frame"]:
            line("  %-9s" % r["mask"], "%d" % r["people"], "%.3f" % r["ours_ms_median"],
                 "%.3f" % r["plain_astar_only_ms_median"])
    if "growth" in results:
        print("\ngrowth (20%% obstacles), seconds: size | A* | cost field | plain A* | plain field")
        for r in results["growth"]:
            line("  %4d" % r["size"], "%.4f" % r["astar_s"], "%.4f" % r["cost_field_s"],
                 "%.4f" % r.get("plain_astar_s", float("nan")),
                 "%.4f" % r.get("plain_cost_field_s", float("nan")))
    if "detector" in results:
        r = results["detector"]
        print("\ndetector (%s), median ms a frame: source | frame -> mission's input | mission's "
              "wrapper | plain predict (square letterbox) | ratio | people wrapper / plain | "
              "image mode's wrapper (square)" % r["model"])
        for row in [dict(r, source="vtest.avi")] + r.get("by_source", []):
            line("  %-15s" % row["source"], "%s -> %s" % (row["frame_size"], row["network_input"]),
                 "%.1f" % row["ours_ms_median"], "%.1f" % row["plain_predict_ms_median"],
                 "%.2fx" % row["ours_over_plain"], "%d / %d" % (row["people_ours"], row["people_plain"]),
                 "%.1f" % row["square_ms_median"])
        print("  wrapper's overhead over plain predict, both square (vtest): %+.1f%%" % r["overhead_pct"])
    if "video" in results:
        r = results["video"]
        print("\nvideo mode, %d frames of vtest.avi: %.1f fps end to end, %.1f fps without the 5 reference "
              "frames' artefacts; detector alone %.1f fps (ratio %.2f)"
              % (r["frames"], r["fps_end_to_end"], r["fps_without_reference_artefacts"],
                 r["fps_detector_alone"], r["ratio_video_over_detector_alone"]))


    if "survivors" in results and "seeds" in results["survivors"]:
        from bench.survivors_bench import print_table as survivors_table
        survivors_table(results["survivors"])
    if "soak" in results and "sources" in results["soak"]:
        from bench.soak_bench import print_table as soak_table
        soak_table(results["soak"])
    if "evalset" in results and "rows" in results["evalset"]:
        from bench.evalset_bench import print_table as evalset_table
        evalset_table(results["evalset"])


def write_json_atomic(path, data):
    from rescue_vslam.io.outputs import atomic_write_bytes
    os.makedirs(os.path.dirname(path), exist_ok=True)
    atomic_write_bytes(path, (json.dumps(data, indent=2, sort_keys=True) + "\n").encode())


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default=",".join(SECTIONS))
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--frames", type=int, default=None,
                        help="frames per source of the soak benchmark (default 5000; 600 with --quick)")
    parser.add_argument("--out", default=os.path.join(ROOT, "out", "bench"))
    args = parser.parse_args(argv)
    sections = [s for s in args.only.split(",") if s]
    if args.frames is not None and args.frames < 2:
        print("error: --frames must be at least 2, got %d" % args.frames, file=sys.stderr)
        return 2
    unknown = [s for s in sections if s not in SECTIONS]
    if unknown:
        print("error: unknown benchmark section '%s' (known: %s)" % (unknown[0], ", ".join(SECTIONS)),
              file=sys.stderr)
        return 2
    rng = np.random.default_rng(2024)
    results = {"machine": machine(), "when": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    quick = args.quick
    if "planning" in sections:
        print("planning benchmarks ...", file=sys.stderr)
        results["astar_protocol"] = bench_astar_protocol(rng, 40 if quick else 200)
        results["cost_field_30"] = bench_cost_field_30(rng, 20 if quick else 200)
        results["planning_per_frame"] = bench_planning_per_frame(rng, 20 if quick else 200)
        results["growth"] = bench_growth(rng, (30, 100) if quick else (30, 100, 300, 1000),
                                         100 if quick else 300)
    if "detector" in sections:
        print("detector benchmark ...", file=sys.stderr)
        count = 10 if quick else 60
        results["detector"] = bench_detector(vtest_frames(count)[1], [
            ("rescue scenario", image_frames(os.path.join(ROOT, ".cache", "scenario", "images"), count)),
            ("KITTI clip", image_frames(os.path.join(os.path.dirname(ROOT), "shared", "data",
                                                     "kitti06_0000_0050", "image_l"), count))])
    if "video" in sections:
        print("video-mode benchmark ...", file=sys.stderr)
        results["video"] = bench_video(20 if quick else 200, os.path.join(args.out, "video"))
    for name in ("slam", "ros", "survivors", "soak", "evalset"):
        if name in sections:
            try:
                module = importlib.import_module("bench.%s_bench" % name)
            except ImportError as exc:
                results[name] = {"skipped": "bench/%s_bench.py not importable: %s" % (name, exc)}
                continue
            print("%s benchmark ..." % name, file=sys.stderr)
            if name in ("survivors", "evalset"):
                module.run(results, quick=quick)
            elif name == "soak":
                module.run(results, quick=quick, frames=args.frames)
            else:
                module.run(results)
    write_json_atomic(os.path.join(args.out, "results.json"), results)
    print_table(results)
    print("\nwrote %s" % os.path.join(args.out, "results.json"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
