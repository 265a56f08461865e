"""Soak benchmark: a long mission through the SLAM library (``SlamSystem``, default
configuration, the local BA in its worker process) by looping a short source forward then
backward (0, 1, ..., n-1, n-2, ..., 1, 0, 1, ...), so the motion stays continuous and the
camera revisits the same places again and again, as a robot searching a building does.

What it reports, per source: the time per frame (features + tracking + mapping, in the
caller's thread) over the first 500 frames against the last 500 (the ratio; target at most
1.2), the resident memory of the process and its BA worker (peak, and growth after warm-up:
target flat), and the keyframes, map points and the sizes of the structures that could grow
with the run length, sampled every ``--every`` frames; at the end the time of ``finish()``
(final BA and re-fit) and the ATE (Sim(3)) of the whole trajectory against the looped ground
truth.

Sources: the KITTI clip (``../shared/data/kitti06_0000_0050``, 51 frames) and the rescue
scenario made at setup (``.cache/scenario``, 420 frames, turns on the spot). ``run(results)``
(``./rescue bench --only soak [--frames N]``) fills ``results["soak"]`` for the KITTI clip;
``python -m bench.soak_bench [--frames 1500] [--source kitti,scenario]`` runs either or both.
"""

import argparse
import gc
import json
import os
import sys
import time
from typing import Any, Dict, List, Optional

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
KITTI = os.path.join(ROOT, ".cache", "data", "kitti06_0000_0050")
SHARED_KITTI = os.path.normpath(os.path.join(ROOT, "..", "shared", "data", "kitti06_0000_0050"))
SCENARIO = os.path.join(ROOT, ".cache", "scenario")
FRAMES = 5000          # the full soak, per source
WINDOW = 500           # frames compared at the start and at the end
WARM_UP = 1000         # memory growth is measured after this many frames


def ping_pong(n_images: int, n_frames: int) -> np.ndarray:
    """Image indices 0, 1, ..., n-1, n-2, ..., 1, 0, 1, ... (``n_frames`` of them): a
    sequence played forward then backward, over and over, without a jump."""
    if n_images < 2:
        return np.zeros(n_frames, dtype=np.int64)
    period = 2 * (n_images - 1)
    k = np.arange(n_frames) % period
    return np.where(k < n_images, k, period - k).astype(np.int64)


def _source(name: str):
    """(images folder, calibration file, ground-truth poses file) of a source, or None."""
    if name == "kitti":
        folder = KITTI if os.path.isdir(KITTI) else SHARED_KITTI
        return os.path.join(folder, "image_l"), os.path.join(folder, "calib.txt"), \
            os.path.join(folder, "poses.txt")
    if name == "scenario":
        return os.path.join(SCENARIO, "images"), os.path.join(SCENARIO, "calib.txt"), \
            os.path.join(SCENARIO, "poses.txt")
    raise ValueError("unknown soak source %r (kitti, scenario)" % name)


def _rss_mb(proc) -> float:
    """Resident memory of ``proc`` and its children (the BA worker), MB."""
    total = 0
    for p in [proc] + proc.children(recursive=True):
        try:
            total += p.memory_info().rss
        except Exception:  # a child that just ended
            pass
    return total / 2 ** 20


def structure_sizes(system) -> Dict[str, int]:
    """The sizes of what the SLAM system keeps that could grow with the run length."""
    mp = system.map
    with mp.lock:
        kfs = list(mp.keyframes.values())
        return {
            "keyframes": sum(1 for k in kfs if not k.bad),
            "keyframes_stored": len(kfs),       # culled ones included
            "keyframe_features_stored": sum(0 if k.desc is None else len(k.desc) for k in kfs),
            "map_points": mp.n_alive(),
            "point_slots": mp.n_points,          # alive and dead rows of the point arrays
            "database_keyframes": len(system.database),
            "trajectory": len(system.frames),
            "refit_matches": len(system._frame_matches),   # capped at MAX_REFINED_FRAMES
            "refit_bytes": sum(sum(a.nbytes for a in m[:3])
                               for m in list(system._frame_matches.values())),
            "segments": len(system.segments),
            "loops": len(mp.loops),
        }


def soak(source: str, frames: int = FRAMES, every: int = 100,
         overrides: Optional[Dict[str, Any]] = None, progress: bool = True) -> Dict[str, Any]:
    """One soak run of ``frames`` frames looped from ``source`` (see the module's doc)."""
    import cv2
    import psutil
    from rescue_vslam.slam import SlamSystem, load_calibration, load_params
    from rescue_vslam.slam.evaluation import ate, read_kitti_poses
    folder, calib, gt_path = _source(source)
    if not os.path.isdir(folder):
        return {"skipped": "no images at %s" % folder}
    files = sorted(f for f in os.listdir(folder) if f.endswith(".png"))
    images = [cv2.imread(os.path.join(folder, f), cv2.IMREAD_GRAYSCALE) for f in files]
    gt = read_kitti_poses(gt_path)[: len(images)]
    fps = 10.0
    order = ping_pong(len(images), frames)
    params = load_params(None, overrides)
    system = SlamSystem(load_calibration(calib), params)
    proc = psutil.Process()
    gc.collect()
    rss_start = _rss_mb(proc)
    per_frame = np.zeros(frames)
    timeline = []  # type: List[Dict[str, Any]]
    t_run = time.perf_counter()
    try:
        for n, k in enumerate(order.tolist()):
            t0 = time.perf_counter()
            system.process_frame(system.extract(images[k], n / fps))
            per_frame[n] = time.perf_counter() - t0
            if (n + 1) % every == 0 or n + 1 == frames:
                row = {"frame": n + 1, "rss_mb": round(_rss_mb(proc), 1),
                       "ms_per_frame": round(1e3 * float(np.mean(per_frame[n + 1 - every:n + 1]))
                                             if n + 1 >= every else 0.0, 2),
                       "state": system.state.value}
                row.update(structure_sizes(system))
                timeline.append(row)
                if progress:
                    print("  soak %s %5d/%d  %6.1f ms/frame  rss %6.1f MB  kf %4d  pts %6d"
                          % (source, n + 1, frames, row["ms_per_frame"], row["rss_mb"],
                             row["keyframes"], row["map_points"]), file=sys.stderr, flush=True)
        run_s = time.perf_counter() - t_run
        t_fin = time.perf_counter()
        system.finish()
        finish_s = time.perf_counter() - t_fin
    finally:
        system.close()
    traj = system.trajectory()
    idx = np.array([i for i, _, _ in traj], dtype=np.int64)
    out = summarise(per_frame, timeline, rss_start)
    out.update({"source": source, "images": len(images), "frames": frames,
                "run_s": round(run_s, 1), "finish_s": round(finish_s, 2),
                "frames_with_pose": int(len(idx)),
                "pose_ratio": round(len(idx) / frames, 4),
                "stage_ms_per_frame": {name: round(1e3 * v["total_s"] / frames, 2)
                                       for name, v in system.timers.as_dict().items()},
                "timeline": timeline})
    if len(idx) >= 3:
        est = np.array([T[:3, 3] for _, _, T in traj])
        out["ate_sim3_m"] = round(float(ate(est, gt[order[idx], :3, 3]).rmse), 4)
    status = system.status()
    out.update({"loops": status.loop_closures, "resets": len(status.resets),
                "new_maps": len(system.new_maps),
                "relocalisations": len(status.relocalisations)})
    return out


def summarise(per_frame: np.ndarray, timeline: List[Dict[str, Any]], rss_start: float
              ) -> Dict[str, Any]:
    """The soak's figures from the per-frame times and the sampled timeline."""
    n = len(per_frame)
    w = min(WINDOW, n // 2)
    first, last = per_frame[:w], per_frame[n - w:]
    out = {"first_ms_mean": round(1e3 * float(np.mean(first)), 2),
           "last_ms_mean": round(1e3 * float(np.mean(last)), 2),
           "first_ms_median": round(1e3 * float(np.median(first)), 2),
           "last_ms_median": round(1e3 * float(np.median(last)), 2),
           "window": w}
    out["ratio_mean"] = round(out["last_ms_mean"] / max(out["first_ms_mean"], 1e-9), 3)
    out["ratio_median"] = round(out["last_ms_median"] / max(out["first_ms_median"], 1e-9), 3)
    rss = [r["rss_mb"] for r in timeline]
    out["rss_start_mb"] = round(rss_start, 1)
    out["rss_peak_mb"] = max(rss) if rss else rss_start
    out["rss_end_mb"] = rss[-1] if rss else rss_start
    warm = [r for r in timeline if r["frame"] >= min(WARM_UP, n // 2)]
    if len(warm) >= 2:
        f = np.array([r["frame"] for r in warm], float)
        m = np.array([r["rss_mb"] for r in warm], float)
        out["rss_after_warm_up_mb"] = m[0]
        # least-squares slope after warm-up: what a longer run would add
        out["rss_growth_mb_per_1000_frames"] = round(1000.0 * float(np.polyfit(f, m, 1)[0]), 2)
        out["rss_growth_after_warm_up_mb"] = round(float(m[-1] - m[0]), 1)
    return out


def run(results: Dict[str, Any], quick: bool = False, frames: Optional[int] = None,
        sources=("kitti",)) -> None:
    """The ``soak`` section of ``./rescue bench``: the KITTI clip (the scenario, which spends
    long stretches LOST at ~0.4 s a frame, would add half an hour: ``python -m
    bench.soak_bench --source kitti,scenario`` runs both)."""
    frames = frames or (600 if quick else FRAMES)
    out = {"frames": frames, "window": min(WINDOW, frames // 2), "sources": {}}
    for source in sources:
        print("soak benchmark: %s, %d frames ..." % (source, frames), file=sys.stderr, flush=True)
        out["sources"][source] = soak(source, frames)
    results["soak"] = out
    print_table(out)


def print_table(out: Dict[str, Any]) -> None:
    print("\nsoak (%d frames looped forward/backward): ms/frame first %d | last %d | ratio "
          "(mean, median) | RSS start/peak/end MB, growth after warm-up MB/1000 frames | "
          "keyframes, points at end | ATE m | pose %% | finish s"
          % (out["frames"], out["window"], out["window"]))
    for name, r in out["sources"].items():
        if "skipped" in r:
            print("  %-9s skipped (%s)" % (name, r["skipped"]))
            continue
        end = r["timeline"][-1]
        print("  %-9s %.1f | %.1f | %.2fx, %.2fx | %.0f/%.0f/%.0f, %+.1f | %d, %d | %s | %.0f%% "
              "| %.1f" % (name, r["first_ms_mean"], r["last_ms_mean"], r["ratio_mean"],
                          r["ratio_median"], r["rss_start_mb"], r["rss_peak_mb"],
                          r["rss_end_mb"], r.get("rss_growth_mb_per_1000_frames", float("nan")),
                          end["keyframes"], end["map_points"],
                          "%.3f" % r["ate_sim3_m"] if "ate_sim3_m" in r else "-",
                          100 * r["pose_ratio"], r["finish_s"]))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=FRAMES,
                        help="frames per source (default %d; e.g. 1500 for a quick run)" % FRAMES)
    parser.add_argument("--source", default="kitti,scenario",
                        help="comma-separated: kitti, scenario (default both)")
    parser.add_argument("--json", default=None, help="also write the results to this file")
    args = parser.parse_args(argv)
    if args.frames < 2:
        print("error: --frames must be at least 2, got %d" % args.frames, file=sys.stderr)
        return 2
    sources = [s for s in args.source.split(",") if s]
    for s in sources:
        if s not in ("kitti", "scenario"):
            print("error: unknown --source '%s' (kitti, scenario)" % s, file=sys.stderr)
            return 2
    results = {}  # type: Dict[str, Any]
    run(results, frames=args.frames, sources=sources)
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(results, handle, indent=1, sort_keys=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
