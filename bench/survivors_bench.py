"""Survivors on the map (docs/interfaces.md §6), each figure beside a baseline from the same run:

- metric scale on the KITTI clip with its 1.65 m camera height, against the median-depth
  scale SLAM has without it (the error of taking map units for metres);
- per rescue scenario seed (generated here, so the set is not the one anybody tuned on):
  survivors against the ground truth (standing people found once, duplicates, misses,
  walkers found and marked moving, survivors near nobody, floor error mean and max), the
  scale error and SE(3) ATE of the metric trajectory, with ``mask_people`` on and off;
- mission fps against SLAM alone on the same frames and against the detector alone.
"""

import os
import tempfile
import time
from typing import Any, Dict

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
KITTI = os.path.join(ROOT, ".cache", "data", "kitti06_0000_0050")
SEEDS = (0, 7, 11)          # 0: the demo's; the others were never looked at while writing it


def kitti_scale() -> Dict[str, Any]:
    from rescue_vslam.app.slam_mode import run_slam
    calib, gt = os.path.join(KITTI, "calib.txt"), os.path.join(KITTI, "poses.txt")
    images = os.path.join(KITTI, "image_l")
    if not os.path.isdir(images):
        return {"skipped": "no KITTI clip at %s" % KITTI}
    metric = run_slam(images, calib, None, gt=gt,
                      overrides={"camera_height_m": 1.65, "threaded": False})
    plain = run_slam(images, calib, None, gt=gt, overrides={"threaded": False})
    out = {"median_depth_scale_error": 1.0 / plain["evaluation"]["scale"] - 1.0,
           "metric": bool(metric["metric"]), "ate_sim3": metric["ate"]}
    if metric["metric"]:
        out["scale_error"] = metric["scale_error"]
        out["ate_se3"] = metric["ate_se3"]
    return out


def one_seed(seed: int, frames: int, detector, work: str) -> Dict[str, Any]:
    from rescue_vslam.app.mission import run_mission
    from rescue_vslam.app.slam_mode import run_slam
    from rescue_vslam.scenario import generate, load
    from rescue_vslam.scenario.evaluation import rigid_alignment, score_survivors
    folder = os.path.join(work, "s%d" % seed)
    generate(folder, seed=seed, frames=frames)
    sc = load(folder)
    images, calib = os.path.join(folder, "images"), os.path.join(folder, "calib.txt")
    gt, h = os.path.join(folder, "poses.txt"), sc.info.camera_height_m
    row = {"seed": seed, "frames": sc.info.frames, "camera_height_m": h,
           "path_length_m": sc.info.path_length_m}
    for mask in (True, False):
        key = "mask_on" if mask else "mask_off"
        s = run_mission(images, calib, os.path.join(work, "m%d_%s" % (seed, key)),
                        camera_height_m=h, detector=detector, gt=gt, progress=False,
                        slam_overrides={"mask_people": mask})
        try:
            align = rigid_alignment(s["trajectory"], sc.poses)
        except ValueError:
            align = None
        score = score_survivors(s["survivor_list"], sc.people, alignment=align)
        row[key] = {"fps": s["fps"], "pose_ratio": s["frames_with_pose"] / max(1, s["frames"]),
                    "metric": bool(s["metric"]), "ate_sim3": s.get("ate"),
                    "ate_se3": s.get("ate_se3"), "scale_error": s.get("scale_error"),
                    "survivors": s["survivors"], "score": score.as_dict()}
    alone = run_slam(images, calib, None, gt=gt, overrides={"camera_height_m": h})
    row["slam_alone_fps"] = alone["fps"]
    return row


def detector_fps(detector, frames: int = 30) -> float:
    from rescue_vslam.scenario import load
    sc = load(os.path.join(ROOT, ".cache", "scenario"))
    images = [sc.image(k) for k in range(min(frames, len(sc.frames)))]
    detector.detect(images[0])
    t0 = time.perf_counter()
    for im in images:
        detector.detect(im)
    return len(images) / (time.perf_counter() - t0)


def run(results: Dict[str, Any], quick: bool = False) -> None:
    from rescue_vslam.detection.detector import mission_detector
    from rescue_vslam.params.loader import load_config
    cfg = load_config(None)
    # as the mission makes its own: SLAM keeps a core (the detector alone is timed so too)
    detector = mission_detector(cfg.model_path, cfg.min_conf, cfg.classes)
    out = {"kitti": kitti_scale(), "detector_alone_fps": detector_fps(detector), "seeds": []}
    with tempfile.TemporaryDirectory(prefix="rescue-survivors-bench-") as work:
        for seed in SEEDS[:1] if quick else SEEDS:
            print("survivors benchmark: scenario seed %d ..." % seed, flush=True)
            out["seeds"].append(one_seed(seed, 80 if quick else None, detector, work))
    results["survivors"] = out
    print_table(out)


def _pct(v) -> str:
    return "-" if v is None else "%+.1f%%" % (100.0 * v)


def _m(v) -> str:
    return "-" if v is None or (isinstance(v, float) and np.isnan(v)) else "%.3f" % v


def print_table(out: Dict[str, Any]) -> None:
    k = out["kitti"]
    if "skipped" in k:
        print("\nsurvivors: KITTI scale skipped (%s)" % k["skipped"])
    else:
        print("\nmetric scale, KITTI 06 0-50 with 1.65 m: scale error %s, SE(3) ATE %s m "
              "(median-depth scale, the baseline: %s)"
              % (_pct(k.get("scale_error")) if k["metric"] else "no floor found",
                 _m(k.get("ate_se3")), _pct(k["median_depth_scale_error"])))
    print("\nsurvivors per scenario seed (mask_people on | off): standing found once/seen, "
          "twice, missed, walkers found/moving, near nobody, floor error mean/max m, "
          "scale error, SE(3) ATE m, pose %, fps")
    for r in out["seeds"]:
        for key in ("mask_on", "mask_off"):
            m = r[key]
            s = m["score"]
            print("  seed %-3d %-8s %d/%d %d %d  %d/%d  %d  %s/%s  %s  %s  %.0f%%  %.1f"
                  % (r["seed"], key, s["standing_found_once"], s["seen_standing"],
                     s["standing_found_twice"], s["standing_missed"], s["walkers_found"],
                     s["walkers_marked_moving"], s["unmatched"], _m(s["floor_error_mean"]),
                     _m(s["floor_error_max"]), _pct(m["scale_error"]) if m["metric"] else "none",
                     _m(m["ate_se3"]), 100 * m["pose_ratio"], m["fps"]))
        print("  seed %-3d SLAM alone %.1f fps; detector alone %.1f fps"
              % (r["seed"], r["slam_alone_fps"], out["detector_alone_fps"]))


__all__ = ["run", "print_table"]
