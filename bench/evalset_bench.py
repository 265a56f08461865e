"""``./rescue bench --only evalset``: our SLAM (the ``./rescue slam`` code path, default config)
and ORB-SLAM3 (bench/evalset/orbslam3.py) on the same frames, one after the other, on every
sequence of the generated evaluation set (bench/evalset/sequences.py) and on the shared KITTI
clip: ATE (Sim(3), metres and % of the path), pose coverage and fps, and our figures over
ORB-SLAM3's as ratios; then mean and worst over the set, roads and indoor apart.

ATE % of path: the RMSE over the frames with a pose, over the ground-truth path length from
the first to the last of them (so a method that keeps a few frames is judged on the path it
covered, and its coverage says the rest). Pose %: frames with a pose of all frames run; for
ORB-SLAM3 the frames of its biggest map (``save_trajectory_euroc``: one frame of reference).
fps: frames over the tracking loop's wall time (ours reads frames in a prefetch thread;
ORB-SLAM3's frames are read before its run, its mapping and loop closing run in threads).

``--quick``: the first QUICK_FRAMES frames of a few sequences. Progress: a line per run on
stderr. ``python -m bench.evalset_bench [--quick] [--only NAME,...] [--no-orbslam3]``."""

import argparse
import json
import math
import os
import sys
import time
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

from bench.evalset import orbslam3, sequences as sq  # noqa: E402

TARGETS = {"ate_mean_pct": 0.5, "ate_worst_pct": 1.0, "pose_pct": 95.0, "fps_kitti": 20.0,
           "fps_vga_ratio": 0.7, "orb_tracks_pct": 90.0}


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def path_length(xyz: np.ndarray) -> float:
    xyz = np.asarray(xyz, float).reshape(-1, 3)
    return float(np.sum(np.linalg.norm(np.diff(xyz, axis=0), axis=1))) if len(xyz) > 1 else 0.0


def score(poses: Dict[int, np.ndarray], gt: np.ndarray, frames: int) -> Dict[str, Any]:
    """ATE (Sim(3) RMSE, m), the path it is a % of, ATE % and pose % of ``poses`` (frame ->
    camera-to-world 4x4, any frame of reference and scale) against ``gt`` (n, 4, 4)."""
    from rescue_vslam.slam.evaluation import ate
    idx = sorted(i for i in poses if 0 <= i < min(frames, len(gt)))
    out = {"frames": int(frames), "with_pose": len(idx),
           "pose_pct": 100.0 * len(idx) / frames if frames else 0.0,
           "ate_m": float("nan"), "path_m": float("nan"), "ate_pct": float("nan")}
    if len(idx) < 3:
        return out
    est = np.array([poses[i][:3, 3] for i in idx])
    ref = gt[idx, :3, 3]
    span = path_length(gt[idx[0]:idx[-1] + 1, :3, 3])
    rmse = ate(est, ref, with_scale=True).rmse
    out.update(ate_m=rmse, path_m=span, ate_pct=100.0 * rmse / span if span > 1e-6 else float("nan"))
    return out


def run_ours(folder: str, fps: float, max_frames: Optional[int],
             config: Optional[str] = None) -> Dict[str, Any]:
    from rescue_vslam.app.slam_mode import run_slam
    from rescue_vslam.slam.evaluation import read_kitti_poses
    gt_path = os.path.join(folder, "poses.txt")
    r = run_slam(os.path.join(folder, "image_l"), os.path.join(folder, "calib.txt"),
                 out_dir=None, gt=gt_path, fps=fps, max_frames=max_frames, keep_system=True,
                 config=config)
    system = r.pop("system")
    poses = {i: T for i, _, T in system.trajectory()}
    row = score(poses, read_kitti_poses(gt_path), r["frames"])
    row.update(fps=float(r["fps"]), init_frame=r.get("init_frame"),
               resets=len(r.get("resets") or []), relocalisations=len(r.get("relocalisations") or []),
               keyframes=r["keyframes"], lost_frames=_lost_frames(r["frames"], poses))
    return row


def _lost_frames(frames: int, poses: Dict[int, Any]) -> List[List[int]]:
    """Runs of frames without a pose, as [first, last] (the failure modes)."""
    out, start = [], None
    for k in range(frames):
        if k not in poses and start is None:
            start = k
        if k in poses and start is not None:
            out.append([start, k - 1])
            start = None
    if start is not None:
        out.append([start, frames - 1])
    return out


def run_orb(folder: str, fps: float, max_frames: Optional[int], why_not: Optional[str]
            ) -> Dict[str, Any]:
    if why_not:
        return {"skipped": why_not}
    from rescue_vslam.slam.camera import load_calibration
    from rescue_vslam.slam.evaluation import read_kitti_poses
    import cv2
    cam = load_calibration(os.path.join(folder, "calib.txt"))
    first = sorted(f for f in os.listdir(os.path.join(folder, "image_l")) if f.endswith(".png"))[0]
    h, w = cv2.imread(os.path.join(folder, "image_l", first), cv2.IMREAD_GRAYSCALE).shape
    d = orbslam3.run(folder, cam.K, (w, h), fps, max_frames or 0)
    if "skipped" in d:
        return d
    row = score(d["poses"], read_kitti_poses(os.path.join(folder, "poses.txt")), d["frames"])
    ok = sum(1 for s in d["states"] if s.endswith(".OK"))
    row.update(fps=d["frames"] / d["track_s"] if d["track_s"] > 0 else float("nan"),
               tracking_ok_pct=100.0 * ok / max(1, d["frames"]),
               maps_created=d["maps_created"], fail_to_track_local_map=d["fail_to_track_local_map"],
               trajectory_saved=bool(d.get("saved", True)), exit_code=d.get("exit_code", 0),
               lost_frames=_lost_frames(d["frames"], d["poses"]))
    return row


def ratios(ours: Dict[str, Any], orb: Dict[str, Any]) -> Dict[str, float]:
    """Ours over ORB-SLAM3's: ATE % (lower is better), pose % and fps (higher is better)."""
    def div(a, b):
        return a / b if b and np.isfinite(a) and np.isfinite(b) and b > 0 else float("nan")
    if "skipped" in orb:
        return {}
    return {"ate": div(ours["ate_pct"], orb["ate_pct"]), "pose": div(ours["pose_pct"], orb["pose_pct"]),
            "fps": div(ours["fps"], orb["fps"])}


def summarise(rows: Sequence[Dict[str, Any]], who: str) -> Dict[str, Any]:
    """Mean and worst over ``rows`` of ``row[who]`` (ATE %, pose %, fps); sequences without an
    ATE (under 3 poses) count in ``no_ate`` and, for the worst, as failures."""
    got = [r[who] for r in rows if who in r and "skipped" not in r[who]]
    if not got:
        return {"sequences": 0}
    ates = [g["ate_pct"] for g in got if np.isfinite(g["ate_pct"])]
    return {"sequences": len(got), "no_ate": len(got) - len(ates),
            "ate_mean_pct": float(np.mean(ates)) if ates else float("nan"),
            "ate_worst_pct": float(np.max(ates)) if ates else float("nan"),
            "ate_median_pct": float(np.median(ates)) if ates else float("nan"),
            "pose_mean_pct": float(np.mean([g["pose_pct"] for g in got])),
            "pose_worst_pct": float(np.min([g["pose_pct"] for g in got])),
            "fps_mean": float(np.mean([g["fps"] for g in got]))}


def targets(rows: Sequence[Dict[str, Any]]) -> Dict[str, Any]:
    """Where we stand against issue 23's targets (over the generated set, not the clip)."""
    gen = [r for r in rows if r["family"] != "kitti"]
    s = summarise(gen, "ours")
    fps_k = [r["ours"]["fps"] for r in gen if r["size"] == [1226, 370]]
    vga = [r["ratio"]["fps"] for r in gen if r["size"] == [640, 480] and r.get("ratio")]
    comparable = [r for r in gen if "skipped" not in r["orbslam3"]
                  and r["orbslam3"]["pose_pct"] >= TARGETS["orb_tracks_pct"]]
    no_worse = [r for r in comparable
                if np.isfinite(r["ours"]["ate_pct"]) and np.isfinite(r["orbslam3"]["ate_pct"])
                and r["ours"]["ate_pct"] <= r["orbslam3"]["ate_pct"]]
    return {"ate_mean_pct": s.get("ate_mean_pct"), "ate_mean_ok": bool(s.get("ate_mean_pct", 99) <= TARGETS["ate_mean_pct"]),
            "ate_worst_pct": s.get("ate_worst_pct"), "ate_worst_ok": bool(s.get("ate_worst_pct", 99) <= TARGETS["ate_worst_pct"]),
            "sequences_pose_ge_95": sum(1 for r in gen if r["ours"]["pose_pct"] >= TARGETS["pose_pct"]),
            "sequences": len(gen),
            "fps_1226x370_mean": float(np.mean(fps_k)) if fps_k else None,
            "fps_640x480_ratio_mean": float(np.mean([v for v in vga if np.isfinite(v)])) if vga else None,
            "orb_tracks_ge_90": len(comparable), "ours_ate_no_worse_there": len(no_worse)}


def run(results: Dict[str, Any], quick: bool = False, only: Optional[Sequence[str]] = None,
        with_orbslam3: bool = True, config: Optional[str] = None) -> Dict[str, Any]:
    """``config``: a SLAM YAML (keys of config/slam.yaml) for our runs, to judge a change on
    the set (ORB-SLAM3's runs do not depend on it)."""
    from bench.machine import machine_line
    from bench.slam_bench import DATA
    names = list(only) if only else list(sq.QUICK if quick else [e.name for e in sq.SEQUENCES])
    max_frames = sq.QUICK_FRAMES if quick else None
    out = {"machine": machine_line(), "quick": quick, "vocabulary_note": orbslam3.VOCAB_NOTE,
           "rows": [], "config": config}  # type: Dict[str, Any]
    t0 = time.perf_counter()
    folders = sq.ensure(names, log=log)
    why_not = orbslam3.ensure_venv(log=log) if with_orbslam3 else "not asked for (--no-orbslam3)"
    if why_not:
        log("orbslam3: skipped: %s" % why_not)
    todo = [(n, folders[n], sq.read_info(folders[n])) for n in names]
    if os.path.isdir(os.path.join(DATA, "image_l")):
        todo.append(("kitti06_0000_0050 (clip)", DATA,
                     {"family": "kitti", "fps": 10.0, "frames": None}))
    for i, (name, folder, info) in enumerate(todo, 1):
        import cv2
        first = sorted(os.listdir(os.path.join(folder, "image_l")))[0]
        h, w = cv2.imread(os.path.join(folder, "image_l", first), cv2.IMREAD_GRAYSCALE).shape
        ours = run_ours(folder, info["fps"], max_frames, config)
        orb = run_orb(folder, info["fps"], max_frames, why_not)
        row = {"name": name, "family": info["family"], "fps_in": info["fps"], "size": [w, h],
               "ours": ours, "orbslam3": orb}
        row["ratio"] = ratios(ours, orb)
        out["rows"].append(row)
        results["evalset"] = out
        log("[%d/%d] %-32s ours: ATE %s, pose %5.1f %%, %5.1f fps | ORB-SLAM3: %s  (%.0f s)" % (
            i, len(todo), name, _ate_text(ours), ours["pose_pct"], ours["fps"],
            _orb_text(orb), time.perf_counter() - t0))
    rows = out["rows"]
    gen = [r for r in rows if r["family"] != "kitti"]
    out["summary"] = {}
    for label, subset in (("all", gen), ("road", [r for r in gen if r["family"] == "road"]),
                          ("indoor", [r for r in gen if r["family"] == "indoor"])):
        out["summary"][label] = {"ours": summarise(subset, "ours"),
                                 "orbslam3": summarise(subset, "orbslam3")}
    out["targets"] = targets(rows)
    out["seconds"] = round(time.perf_counter() - t0, 1)
    results["evalset"] = out
    return out


def _ate_text(r: Dict[str, Any]) -> str:
    if not np.isfinite(r["ate_pct"]):
        return "   n/a          "
    return "%6.3f m %6.2f %%" % (r["ate_m"], r["ate_pct"])


def _orb_text(r: Dict[str, Any]) -> str:
    if "skipped" in r:
        return "skipped (%s)" % r["skipped"]
    return "ATE %s, pose %5.1f %%, %5.1f fps" % (_ate_text(r), r["pose_pct"], r["fps"])


def _f(v, fmt: str) -> str:
    return fmt % v if v is not None and np.isfinite(v) else "n/a"


def print_table(out: Dict[str, Any]) -> None:
    print("\nevalset: ours vs ORB-SLAM3 on the same frames (%s)%s" % (
        out["machine"], ", --quick" if out.get("quick") else ""))
    print("  note: " + out["vocabulary_note"])
    head = "%-30s %12s | %14s %6s %6s | %14s %6s %6s | %5s %5s %5s" % (
        "sequence", "size Hz", "ours ATE m / %", "pose%", "fps", "ORB ATE m / %", "pose%", "fps",
        "xATE", "xpose", "xfps")
    print(head)
    print("-" * len(head))
    for r in out["rows"]:
        o, b, q = r["ours"], r["orbslam3"], r.get("ratio", {})
        cells = "%-30s %4dx%-3d %2.0f | %6s %7s %6.1f %6.1f | " % (
            r["name"][:30], r["size"][0], r["size"][1], r["fps_in"], _f(o["ate_m"], "%.3f"),
            _f(o["ate_pct"], "%.2f%%"), o["pose_pct"], o["fps"])
        if "skipped" in b:
            cells += "%-28s |" % "skipped"
        else:
            cells += "%6s %7s %6.1f %6.1f | %5s %5s %5s" % (
                _f(b["ate_m"], "%.3f"), _f(b["ate_pct"], "%.2f%%"), b["pose_pct"], b["fps"],
                _f(q.get("ate"), "%.2f"), _f(q.get("pose"), "%.2f"), _f(q.get("fps"), "%.2f"))
        print(cells)
    print("-" * len(head))
    for label in ("all", "road", "indoor"):
        s = out.get("summary", {}).get(label)
        if not s:
            continue
        for who in ("ours", "orbslam3"):
            v = s[who]
            if not v.get("sequences"):
                print("%-7s %-9s skipped" % (label, who))
                continue
            print("%-7s %-9s %2d seq: ATE mean %s worst %s (median %s, %d without), pose mean %.1f %% "
                  "worst %.1f %%, %.1f fps" % (
                      label, who, v["sequences"], _f(v["ate_mean_pct"], "%.2f%%"),
                      _f(v["ate_worst_pct"], "%.2f%%"), _f(v["ate_median_pct"], "%.2f%%"),
                      v["no_ate"], v["pose_mean_pct"], v["pose_worst_pct"], v["fps_mean"]))
    t = out.get("targets")
    if t:
        print("targets: ATE mean %s (<= 0.5 %%: %s), worst %s (<= 1 %%: %s); pose >= 95 %% on %d of %d; "
              "%s fps at 1226x370 (>= 20); %s x ORB-SLAM3's fps at 640x480 (>= 0.7); "
              "ORB-SLAM3 tracks >= 90 %% on %d, our ATE no worse on %d of them" % (
                  _f(t["ate_mean_pct"], "%.2f%%"), t["ate_mean_ok"], _f(t["ate_worst_pct"], "%.2f%%"),
                  t["ate_worst_ok"], t["sequences_pose_ge_95"], t["sequences"],
                  _f(t["fps_1226x370_mean"], "%.1f"), _f(t["fps_640x480_ratio_mean"], "%.2f"),
                  t["orb_tracks_ge_90"], t["ours_ate_no_worse_there"]))


def main(argv=None) -> int:
    from rescue_vslam.errors import InputError
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", help="comma-separated sequence names")
    ap.add_argument("--no-orbslam3", action="store_true")
    ap.add_argument("--out", help="write the section's JSON here")
    ap.add_argument("--config", help="a SLAM YAML overriding keys of config/slam.yaml (ours only)")
    args = ap.parse_args(argv)
    try:
        only = [n for n in args.only.split(",") if n] if args.only else None
        for n in only or []:
            sq.entry(n)
        results = {}  # type: Dict[str, Any]
        if args.config:
            from rescue_vslam.params.loader import load_params
            load_params(args.config)                  # a bad file fails here, before any run
        out = run(results, quick=args.quick, only=only, with_orbslam3=not args.no_orbslam3,
                  config=args.config)
    except (ValueError, OSError, InputError) as exc:
        print("error: %s" % exc, file=sys.stderr)
        return 2
    print_table(out)
    if args.out:
        from rescue_vslam.io.slam_files import atomic_write
        atomic_write(args.out, json.dumps(out, indent=1, sort_keys=True, default=_json))
    return 0


def _json(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    raise TypeError(type(v))


if __name__ == "__main__":
    sys.exit(main())
