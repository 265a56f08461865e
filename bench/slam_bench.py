"""SLAM benchmark on ``../shared/data/kitti06_0000_0050``: ATE (Sim(3)) and fps of our SLAM
(the ``./rescue slam`` code path, default config) next to a plain frame-to-frame
essential-matrix ORB VO baseline run here too; pose ratio and time per stage.

``run(results)`` fills ``results["slam"]`` (plain JSON); ``python -m bench.slam_bench`` prints it.
"""

import glob
import json
import os
import platform
import time
from typing import Any, Dict

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

DATA = os.path.normpath(os.path.join(ROOT, "..", "shared", "data", "kitti06_0000_0050"))


def baseline_vo(folder: str, calib: str, n_features: int = 2000) -> Dict[str, Any]:
    """ORB + BFMatcher (Hamming, Lowe ratio 0.75) + findEssentialMat (RANSAC) + recoverPose,
    chained frame to frame with unit-length steps (monocular: no scale)."""
    from rescue_vslam.slam.camera import load_calibration
    cam = load_calibration(calib)
    K = cam.K
    orb = cv2.ORB_create(n_features)
    bf = cv2.BFMatcher(cv2.NORM_HAMMING)
    files = sorted(glob.glob(os.path.join(folder, "*.png")))
    T_wc = np.eye(4)
    poses = {0: T_wc.copy()}
    prev = None
    t0 = time.perf_counter()
    for i, f in enumerate(files):
        img = cv2.imread(f, cv2.IMREAD_GRAYSCALE)
        kp, des = orb.detectAndCompute(img, None)
        if prev is not None and des is not None and prev[1] is not None:
            knn = bf.knnMatch(prev[1], des, k=2)
            matches = [m[0] for m in knn if len(m) == 2 and m[0].distance < 0.75 * m[1].distance]
            if len(matches) >= 8:
                p1 = np.float64([prev[0][m.queryIdx].pt for m in matches])
                p2 = np.float64([kp[m.trainIdx].pt for m in matches])
                E, mask = cv2.findEssentialMat(p1, p2, K, cv2.RANSAC, 0.999, 1.0)
                if E is not None and E.shape == (3, 3):
                    _, R, t, _ = cv2.recoverPose(E, p1, p2, K, mask=mask)
                    T_rel = np.eye(4)  # camera i-1 -> camera i (x_i = R x_{i-1} + t)
                    T_rel[:3, :3] = R
                    T_rel[:3, 3] = t.ravel() / max(np.linalg.norm(t), 1e-12)
                    T_wc = T_wc @ np.linalg.inv(T_rel)
                    poses[i] = T_wc.copy()
        prev = (kp, des)
    dt = time.perf_counter() - t0
    return {"poses": poses, "frames": len(files), "seconds": dt}


def _ate(poses: Dict[int, np.ndarray], gt: np.ndarray) -> float:
    from rescue_vslam.slam.evaluation import ate
    idx = sorted(i for i in poses if i < len(gt))
    est = np.array([poses[i][:3, 3] for i in idx])
    return ate(est, gt[idx, :3, 3]).rmse


def run(results: Dict[str, Any]) -> None:
    from rescue_vslam.slam.evaluation import read_kitti_poses
    from rescue_vslam.app.slam_mode import run_slam
    folder = os.path.join(DATA, "image_l")
    calib = os.path.join(DATA, "calib.txt")
    gt_path = os.path.join(DATA, "poses.txt")
    out: Dict[str, Any] = {
        "sequence": "kitti06_0000_0050",
        "machine": {"cpu_cores": os.cpu_count(), "platform": platform.platform(),
                    "python": platform.python_version(), "opencv": cv2.__version__},
    }
    if not os.path.isdir(folder):
        out["skipped"] = "data not found: %s" % DATA
        results["slam"] = out
        return
    gt = read_kitti_poses(gt_path)
    repeats = int(os.environ.get("RESCUE_BENCH_SLAM_REPEATS", "5"))

    def runs(n: int, **overrides: Any):
        return [run_slam(folder, calib, out_dir=None, gt=gt_path, overrides=overrides or None)
                for _ in range(n)]

    def spread(xs):
        return {"median": round(float(np.median(xs)), 4), "min": round(float(np.min(xs)), 4),
                "max": round(float(np.max(xs)), 4), "all": [round(float(x), 4) for x in xs]}

    default = runs(repeats)
    order = np.argsort([r["fps"] for r in default])
    s = default[int(order[len(order) // 2])]  # the median-fps run: its stage split
    n = s["frames"]
    stages = {k: v["total_s"] for k, v in s["stages"].items()}
    out["slam"] = {
        "runs": len(default),
        "ate_rmse_m": spread([r["ate"] for r in default]),
        "fps": spread([r["fps"] for r in default]),
        "pose_percent": spread([100.0 * r["pose_ratio"] for r in default]),
        "keyframes": spread([r["keyframes"] for r in default]),
        "fps_including_final_mapping": round(s["fps_including_drain"], 2),
        "startup_s": round(s["startup_s"], 3),
        "frames": n, "frames_with_pose": s["frames_with_pose"],
        "points": s["points"], "loops": s["loops"],
        "rpe_trans_rmse_m": round(float(s["evaluation"]["rpe_trans_rmse"]), 4),
        "stage_seconds_total": {k: round(v, 3) for k, v in sorted(stages.items())},
        "stage_ms_per_frame": {k: round(1000.0 * v / n, 2) for k, v in sorted(stages.items())},
        "threaded": s["threaded"],
        "note": ("wall time per stage. features: the prefetch thread (overlaps tracking); "
                 "matching/pose/mapping/loop_detection: the tracking thread; local_ba: the "
                 "background thread waiting on the BA worker process; global_ba: once at "
                 "the end (not in fps)"),
    }
    # the execution designs measured against each other (what config/slam.yaml chose)
    variants = {}
    for name, n_runs, ov in (("sync (threaded: false)", 1, {"threaded": False}),
                             ("GTSAM BA (ba_solver: gtsam)", 3, {"ba_solver": "gtsam"}),
                             ("mapping thread (local_mapping_thread: true)", 3,
                              {"local_mapping_thread": True})):
        rs = runs(n_runs, **ov)
        variants[name] = {"ate_rmse_m": spread([r["ate"] for r in rs]),
                          "fps": spread([r["fps"] for r in rs]),
                          "pose_percent": spread([100.0 * r["pose_ratio"] for r in rs]),
                          "keyframes": spread([r["keyframes"] for r in rs])}
    out["slam_variants"] = variants
    vo = baseline_vo(folder, calib)
    vo_ate = _ate(vo["poses"], gt)
    out["baseline_vo"] = {
        "ate_rmse_m": round(vo_ate, 4), "fps": round(vo["frames"] / vo["seconds"], 2),
        "pose_percent": round(100.0 * len(vo["poses"]) / vo["frames"], 1),
        "method": "ORB 2000 + BFMatcher Hamming ratio 0.75 + findEssentialMat RANSAC + "
                  "recoverPose, chained with unit steps",
    }
    med_ate, med_fps = out["slam"]["ate_rmse_m"]["median"], out["slam"]["fps"]["median"]
    out["ratio"] = {
        "ate_baseline_over_slam": round(vo_ate / max(med_ate, 1e-9), 2),
        "fps_slam_over_baseline": round(med_fps / max(out["baseline_vo"]["fps"], 1e-9), 2),
    }
    out["ba_solvers"] = ba_solvers()
    out["held_out"] = held_out_variants(DATA)
    out["targets"] = {"ate_le_0.10_every_run": bool(out["slam"]["ate_rmse_m"]["max"] <= 0.10),
                      "pose_ge_90pct_every_run": bool(out["slam"]["pose_percent"]["min"] >= 90),
                      "fps_ge_15_every_run": bool(out["slam"]["fps"]["min"] >= 15.0)}
    results["slam"] = out
    _print_table(out)


def _ba_window(seed: int, n_kf: int = 10, n_fixed: int = 3, n_pt: int = 2000):
    """A local-BA problem the size of the rescue scenario's (10 keyframes, 3 fixed, 2000
    points, about 8 views each): a camera walking forwards past points 3-15 m ahead, 1 px
    noise, 5 % of the observations 20-60 px off, the free poses and the points perturbed."""
    from rescue_vslam.slam.geometry import make_T, so3_exp
    rng = np.random.default_rng(seed)
    K = (500.0, 500.0, 320.0, 240.0)
    T = np.array([make_T(so3_exp(rng.normal(0, 0.03, 3)),
                         -np.array([0.1 * rng.normal(), 0.02 * rng.normal(), 0.3 * i]))
                  for i in range(n_kf)])
    X = np.c_[rng.uniform(-4, 4, n_pt), rng.uniform(-2, 2, n_pt), rng.uniform(3, 15, n_pt)]
    kf, pt, uv = [], [], []
    for i, Ti in enumerate(T):
        Xc = X @ Ti[:3, :3].T + Ti[:3, 3]
        u = K[0] * Xc[:, 0] / Xc[:, 2] + K[2]
        v = K[1] * Xc[:, 1] / Xc[:, 2] + K[3]
        seen = np.flatnonzero((Xc[:, 2] > 0.5) & (abs(u - 320) < 320) & (abs(v - 240) < 240))
        kf += [i] * len(seen)
        pt += seen.tolist()
        uv += np.c_[u[seen], v[seen]].tolist()
    kf, pt, uv = np.array(kf), np.array(pt), np.array(uv) + rng.normal(0, 1.0, (len(kf), 2))
    bad = rng.random(len(uv)) < 0.05
    ang = rng.uniform(0, 2 * np.pi, bad.sum())
    uv[bad] += rng.uniform(20, 60, bad.sum())[:, None] * np.c_[np.cos(ang), np.sin(ang)]
    fixed = np.arange(n_kf) < n_fixed
    T0 = T.copy()
    for i in range(n_fixed, n_kf):
        T0[i] = make_T(so3_exp(rng.normal(0, 0.005, 3)), rng.normal(0, 0.02, 3)) @ T[i]
    sigma = 1.2 ** rng.integers(0, 8, len(kf))
    return (T0, fixed, X + rng.normal(0, 0.05, X.shape), kf, pt, uv, sigma, K, 2.45, 10, 5,
            1e-3, True)


def ba_solvers(seeds: int = 5) -> Dict[str, Any]:
    """``ba_solver`` schur against gtsam on the same generated local-BA problems: time per
    BA (median over the seeds, each the best of 3), their ratio, and how far the results
    differ."""
    import time
    from rescue_vslam.slam.bundle_adjustment import local_ba_problem
    times: Dict[str, list] = {"schur": [], "gtsam": []}
    d_pose, d_cost, n_obs = [], [], 0
    for seed in range(seeds):
        args = _ba_window(seed)
        n_obs = n_obs or len(args[3])
        res = {}
        for solver in ("gtsam", "schur"):
            best = float("inf")
            for _ in range(3):
                t0 = time.perf_counter()
                res[solver] = local_ba_problem(*args, solver=solver)
                best = min(best, time.perf_counter() - t0)
            times[solver].append(best)
        d_pose.append(float(np.abs(res["gtsam"][0] - res["schur"][0]).max()))
        d_cost.append(abs(res["gtsam"][3] - res["schur"][3]) / res["gtsam"][3])
    med = {k: float(np.median(v)) for k, v in times.items()}
    return {"problems": seeds, "observations": int(n_obs),
            "ms_per_ba": {k: round(1e3 * v, 1) for k, v in med.items()},
            "speedup_schur_over_gtsam": round(med["gtsam"] / med["schur"], 2),
            "max_pose_difference": float("%.2g" % max(d_pose)),
            "max_relative_cost_difference": float("%.2g" % max(d_cost))}


def held_out_variants(src: str) -> Dict[str, Any]:
    """Default SLAM and the baseline VO on each variant of the clip (bench/kitti_variants.py):
    sequences nothing was tuned on. One run each (SLAM results are deterministic)."""
    from bench.kitti_variants import DITHER_SEEDS, VARIANTS, variant_in_temp_folder
    from rescue_vslam.slam.evaluation import read_kitti_poses
    from rescue_vslam.app.slam_mode import run_slam

    def slam_and_vo(name, seed=0, with_vo=True):
        with variant_in_temp_folder(src, name, seed) as paths:
            r = run_slam(paths["images"], paths["calib"], out_dir=None, gt=paths["poses"])
            row = {"ate_rmse_m": round(float(r["ate"]), 4), "fps": round(float(r["fps"]), 2),
                   "pose_percent": round(100.0 * r["pose_ratio"], 1),
                   "keyframes": r["keyframes"], "frames": r["frames"]}
            if with_vo:
                vo = baseline_vo(paths["images"], paths["calib"])
                row["baseline_vo_ate_rmse_m"] = round(
                    _ate(vo["poses"], read_kitti_poses(paths["poses"])), 4)
        return row

    rows = {name: slam_and_vo(name) for name in VARIANTS}
    ates = [v["ate_rmse_m"] for v in rows.values()]
    dither = [dict(seed=seed, **slam_and_vo("dither", seed, with_vo=False))
              for seed in DITHER_SEEDS]
    dither_ates = [d["ate_rmse_m"] for d in dither]
    return {"variants": rows,
            "dither": {"runs": dither, "ate_mean_m": round(float(np.mean(dither_ates)), 4),
                       "ate_min_m": round(float(np.min(dither_ates)), 4),
                       "ate_max_m": round(float(np.max(dither_ates)), 4)},
            "ate_mean_m": round(float(np.mean(ates)), 4),
            "ate_max_m": round(float(np.max(ates)), 4),
            "meeting_all_targets": sum(1 for v in rows.values() if v["ate_rmse_m"] <= 0.10
                                       and v["pose_percent"] >= 90 and v["fps"] >= 15),
            "ate_le_0.10": sum(1 for a in ates if a <= 0.10),
            "note": "made from kitti06_0000_0050 by bench/kitti_variants.py; never used to tune"}


def _print_table(out: Dict[str, Any]) -> None:
    s, b = out["slam"], out["baseline_vo"]
    print("SLAM benchmark on %s (%d cores), %d runs of the default"
          % (out["sequence"], out["machine"]["cpu_cores"], s["runs"]))
    print("%-44s %22s %20s %8s" % ("", "ATE [m] median (range)", "fps median (range)",
                                   "pose %"))

    def row(name, r):
        a, f = r["ate_rmse_m"], r["fps"]
        print("%-44s %8.3f (%.3f-%.3f) %7.1f (%.1f-%.1f) %8.1f"
              % (name, a["median"], a["min"], a["max"], f["median"], f["min"], f["max"],
                 r["pose_percent"]["min"]))

    row("rescue_vslam SLAM (default)", s)
    for name, r in out.get("slam_variants", {}).items():
        row("  " + name, r)
    print("%-44s %8.3f %13s %7.1f %14s %8.1f" % ("baseline E-matrix VO", b["ate_rmse_m"], "",
                                                  b["fps"], "", b["pose_percent"]))
    print("ratio: ATE baseline/SLAM %.2f, fps SLAM/baseline %.2f"
          % (out["ratio"]["ate_baseline_over_slam"], out["ratio"]["fps_slam_over_baseline"]))
    print("ms per frame by stage: " + ", ".join("%s %.1f" % kv
                                                for kv in s["stage_ms_per_frame"].items()))
    b2 = out.get("ba_solvers")
    if b2:
        print("local BA, %d generated problems of %d observations: schur %.1f ms, gtsam %.1f ms "
              "(%.2fx); results differ by %.1g in pose, %.1g of the cost"
              % (b2["problems"], b2["observations"], b2["ms_per_ba"]["schur"],
                 b2["ms_per_ba"]["gtsam"], b2["speedup_schur_over_gtsam"],
                 b2["max_pose_difference"], b2["max_relative_cost_difference"]))
    h = out.get("held_out")
    if h:
        print("held-out variants of the clip (one run each): ATE [m] | fps | pose % | VO ATE [m]")
        for name, v in h["variants"].items():
            print("  %-22s %6.3f %6.1f %6.1f %8.3f" % (name, v["ate_rmse_m"], v["fps"],
                                                     v["pose_percent"], v["baseline_vo_ate_rmse_m"]))
        print("  mean ATE %.3f, max %.3f; ATE <= 0.10 on %d of %d, all three targets on %d"
              % (h["ate_mean_m"], h["ate_max_m"], h["ate_le_0.10"], len(h["variants"]),
                 h["meeting_all_targets"]))
        d = h["dither"]
        print("the clip with +-1 grey level of seeded noise, %d seeds: ATE %.3f-%.3f m, mean %.3f"
              % (len(d["runs"]), d["ate_min_m"], d["ate_max_m"], d["ate_mean_m"]))


if __name__ == "__main__":
    res: Dict[str, Any] = {}
    run(res)
    print(json.dumps(res, indent=2))
