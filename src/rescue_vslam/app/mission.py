"""``./rescue mission``: the whole system offline, without ROS (docs/interfaces.md §6).

Per frame: the detector first (its boxes go to SLAM, which does not use keypoints inside them:
``mask_people``), then SLAM tracks the frame, the paper's per-frame ranking is planned
(recommendations.csv, annotated.mp4), and every person is placed in the SLAM world at their
foot point and handed to the survivor tracker. Detection and feature extraction of the next
frame run in a second thread while this one is tracked (OpenVINO and OpenCV release the GIL).

Units: SLAM keeps its own map units; the mission works in a metric view of that map. With
``camera_height_m`` the view's scale comes from the ground plane (a :class:`ScaleKeeper` fed
with the latest keyframes' map points, re-estimated at every new keyframe, so the survivors
follow the scale as it is corrected) and at the end from the final map; without it the view
is the map's own units (``scale=1``). Survivors are stored relative to the keyframe they were
seen from and follow it when the map moves (loop closures, the final bundle adjustment).
"""

import os
import sys
import time
from contextlib import ExitStack
from typing import Any, Dict, Mapping, Optional

import numpy as np

from rescue_vslam.app import signals
from rescue_vslam.app.modes import AnnotationWriter, warn
from rescue_vslam.app.slam_mode import accuracy, accuracy_text, prefetched
from rescue_vslam.detection.detector import Detector, mission_detector
from rescue_vslam.io.media import open_frames, read_mask
from rescue_vslam.io.outputs import AnnotatedVideo, RecommendationCsv, as_output_dir
from rescue_vslam.io.slam_files import atomic_write, ply_text, tum_text
from rescue_vslam.params.loader import load_config, load_params
from rescue_vslam.planning.occupancy import build_occupancy
from rescue_vslam.planning.plan import plan_frame
from rescue_vslam.slam.camera import load_calibration, scale_for_size
from rescue_vslam.slam.evaluation import read_kitti_poses
from rescue_vslam.slam.place_recognition import vocabulary_for
from rescue_vslam.slam.system import SlamSystem
from rescue_vslam.survivors.csvfile import write_survivors_csv
from rescue_vslam.survivors.metric import MetricView, scaled_pose
from rescue_vslam.survivors.placement import place_person
from rescue_vslam.survivors.tracker import Sighting, SurvivorTracker

def label_survivors(image: np.ndarray, detections, ids: Mapping[int, int]) -> np.ndarray:
    """The frame with "S<id>" inside the bottom of each detection's box that is a confirmed
    survivor (the overlays label the box's top), for annotated.mp4; a copy, the frame itself
    is unchanged."""
    if not ids:
        return image
    import cv2
    out = image.copy()
    scale = max(0.5, min(1.2, image.shape[1] / 900.0))
    for k, sid in ids.items():
        det = detections[k]
        org = (int(det.x1) + 4, min(int(det.y2), image.shape[0]) - 8)
        text = "S%d" % sid
        cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 4, cv2.LINE_AA)
        cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 255, 255), 2,
                    cv2.LINE_AA)
    return out


# frames detected and extracted ahead of tracking (~1 MB each at 640x480): with one, the two
# threads wait for each other on every swing of either (docs/experiments.md, "Detection
# further ahead of tracking")
PREFETCH_DEPTH = 16


def _detect_and_extract(system: SlamSystem, detector: Detector, frames, fps: float):
    """(index, BGR image, detections, SLAM frame) per image; the next one is read, detected
    and extracted in a second thread while the caller tracks the current one."""
    def work(item):
        index, image = item
        detections = detector.detect(image)
        boxes = np.array([[d.x1, d.y1, d.x2, d.y2] for d in detections]).reshape(-1, 4)
        return index, image, detections, system.extract(image, index / fps, people=boxes)

    return prefetched(frames, work, "detect-extract", depth=PREFETCH_DEPTH)


def run_mission(source: str, calib: str, out_dir="out/mission",
                camera_height_m: Optional[float] = None, mask_path: Optional[str] = None,
                max_frames: Optional[int] = None, model: Optional[str] = None,
                config: Optional[str] = None, slam_config: Optional[str] = None,
                slam_overrides: Optional[Mapping[str, Any]] = None, gt: Optional[str] = None,
                detector: Optional[Detector] = None, progress: Optional[bool] = None,
                seed: int = 0) -> Dict[str, Any]:
    """Run the mission on ``source``; writes the files of docs/interfaces.md §6 into
    ``out_dir`` (a folder, whose outputs are replaced, or the CLI's OutputDir, checked) and
    returns a summary (the summary line's numbers and more). A stop signal (see
    :mod:`rescue_vslam.app.signals`) ends the loop; every file is then written for the frames
    done (without SLAM's final bundle adjustment), and ``summary["interrupted"]`` is set."""
    out = as_output_dir(out_dir)
    cfg = load_config(config, {"model_path": model} if model else None)
    overrides = dict(slam_overrides or {})
    if camera_height_m is not None:
        overrides["camera_height_m"] = camera_height_m
    params = load_params(slam_config, overrides)
    camera = load_calibration(calib)
    frames = open_frames(source, max_frames, "bgr", devices=False)
    width, height = frames.size
    camera = scale_for_size(camera, frames.size)
    fps = frames.fps or 10.0
    mask = read_mask(mask_path, width, height) if mask_path else None
    occupancy = build_occupancy(mask, cfg.nav_rows, cfg.nav_cols)
    gt_poses = read_kitti_poses(gt) if gt else None
    # the detector leaves a core to SLAM's tracking (OpenVINO's latency mode would keep every
    # core busy) and works on the frame's own shape
    detector = detector or mission_detector(cfg.model_path, cfg.min_conf, cfg.classes,
                                            model_sha256=cfg.model_sha256)
    system = SlamSystem(camera, params, vocabulary_for(params), seed)
    tracker = SurvivorTracker(fps=fps)
    view = MetricView(system, params.camera_height_m, seed, warn=warn)
    K = camera.K
    dist = camera.dist if camera.has_distortion else None
    from tqdm import tqdm
    n = 0
    stack = ExitStack()
    stack.callback(out.end)
    stack.callback(system.close)
    with stack:
        out_dir = out.begin()
        csv_out = RecommendationCsv(os.path.join(out_dir, "recommendations.csv"))
        stack.callback(csv_out.close)
        annotated = AnnotatedVideo(os.path.join(out_dir, "annotated.mp4"), fps)
        video = AnnotationWriter(annotated, cfg)
        stack.callback(video.close)
        bar = tqdm(total=frames.expected_count or None, unit="frame", desc="mission",
                   disable=not (sys.stderr.isatty() if progress is None else progress),
                   dynamic_ncols=True)
        stack.callback(bar.close)
        t0 = time.perf_counter()
        with signals.graceful():
            for index, image, detections, frame in _detect_and_extract(system, detector,
                                                                       frames.frames(), fps):
                if signals.requested():
                    break
                pose = system.process_frame(frame)
                plan = plan_frame(detections, width, height, cfg, occupancy=occupancy)
                csv_out.write_frame(index, plan)
                ids = {}  # type: Dict[int, int]  # detection index -> survivor id
                if pose is not None:
                    view.refresh(tracker)
                    ref = system.reference_keyframe()
                    T_wc = scaled_pose(pose, view.scale)
                    sightings, placed_of = [], []
                    floor = view.plane_for(T_wc)
                    for k, det in enumerate(detections):
                        placed = place_person((det.x1, det.y1, det.x2, det.y2), K, T_wc, floor,
                                              view.points, (width, height), dist=dist,
                                              dist_model=camera.model)
                        if placed is not None:
                            sightings.append(Sighting.from_placement(placed, det.confidence))
                            placed_of.append(k)
                    if sightings:
                        if ref is None:
                            got = tracker.update(index, sightings)
                        else:
                            got = tracker.update(index, sightings, keyframe_id=ref[0],
                                                 keyframe_pose=scaled_pose(ref[1], view.scale))
                        ids = {k: i for k, i in zip(placed_of, got) if i is not None}
                video.write(label_survivors(image, detections, ids), plan)
                n += 1
                bar.update(1)
        t_loop = time.perf_counter()
        bar.close()
        video.close()
        for problem in annotated.problems:
            warn(problem)
        if not signals.requested():
            system.finish()
        system.close()
        summary = _write_mission_files(out_dir, system, view, tracker, n, t_loop - t0)
    if gt_poses is not None:
        summary.update(accuracy(summary["trajectory"], gt_poses, fps, summary["metric"]))
    summary["interrupted"] = signals.requested() is not None
    return summary


def _write_mission_files(out_dir: str, system: SlamSystem, view: MetricView,
                         tracker: SurvivorTracker, n: int, loop_s: float) -> Dict[str, Any]:
    # the outputs in the final map's metric scale; survivors follow their keyframes there
    s, metric = view.final_scale()
    poses = system.keyframe_poses()
    tracker.relocate(lambda k: None if k not in poses else scaled_pose(poses[k], s),
                     scale=s / view.scale)
    traj = [(i, t, scaled_pose(T, s)) for i, t, T in system.trajectory()]
    kfs = [(i, t, scaled_pose(T, s)) for i, t, T in system.keyframe_trajectory()]
    points = system.map_points() * s
    survivors = tracker.survivors()
    atomic_write(os.path.join(out_dir, "trajectory_tum.txt"), tum_text(traj))
    atomic_write(os.path.join(out_dir, "keyframes_tum.txt"), tum_text(kfs))
    atomic_write(os.path.join(out_dir, "map_points.ply"), ply_text(points))
    write_survivors_csv(os.path.join(out_dir, "survivors.csv"), survivors)
    from rescue_vslam.viz.mission_map import save_mission_map
    save_mission_map(os.path.join(out_dir, "mission_map.png"), traj, points, survivors,
                     metric=metric, frames=n)
    status = system.status()
    return {"frames": n, "keyframes": status.keyframes, "points": int(len(points)),
            "loops": status.loop_closures, "survivors": len(survivors), "scale": s,
            "metric": metric,
            "fps": n / loop_s if loop_s > 0 else 0.0, "frames_with_pose": len(traj),
            "survivor_list": survivors, "trajectory": traj}


def summary_line(summary: Mapping[str, Any]) -> str:
    line = ("frames=%d keyframes=%d points=%d loops=%d survivors=%d scale=%.4g fps=%.1f"
            % (summary["frames"], summary["keyframes"], summary["points"], summary["loops"],
               summary["survivors"], summary["scale"], summary["fps"]))
    return line + accuracy_text(summary)


def add_mission_parser(subparsers) -> None:
    from rescue_vslam.app.slam_cli import _positive_float, _positive_int
    p = subparsers.add_parser(
        "mission", help="SLAM + detection + survivors on the map, offline (no ROS)",
        description="The whole system offline: SLAM, person detection, survivors placed and "
                    "tracked on the map, the paper's per-frame ranking. Writes "
                    "trajectory_tum.txt, keyframes_tum.txt, map_points.ply, survivors.csv, "
                    "recommendations.csv, annotated.mp4 and mission_map.png to --out.")
    p.add_argument("source", metavar="SOURCE", help="folder of images or a video file")
    p.add_argument("--calib", required=True, help="KITTI calib.txt or ROS camera_info YAML")
    p.add_argument("--camera-height", type=_positive_float, default=None, metavar="M",
                   help="camera height above the floor in metres: makes the map metric")
    p.add_argument("--mask", default=None, help="obstacle mask for the per-frame planner")
    p.add_argument("--out", default="out/mission", help="output folder (default out/mission)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the outputs of an earlier run in --out (else that is refused)")
    p.add_argument("--max-frames", type=_positive_int, default=None, metavar="N")
    p.add_argument("--model", default=None, help="YOLO model")
    p.add_argument("--config", default=None, help="YAML overriding keys of config/rescue.yaml")
    p.add_argument("--slam-config", default=None, help="YAML overriding keys of config/slam.yaml")
    p.add_argument("--gt", default=None, metavar="POSES", help="KITTI poses.txt: print the ATE")
    p.add_argument("--no-mask-people", action="store_true",
                   help="SLAM uses keypoints inside person boxes too")
    from rescue_vslam.app.slam_cli import add_progress
    add_progress(p)


def run_mission_command(args) -> int:
    from rescue_vslam.app.cli import interrupted_status, output_dir
    out = output_dir(args, "out/mission", [args.source, args.calib, args.mask, args.config,
                                           args.slam_config, args.gt])
    overrides = {"mask_people": False} if args.no_mask_people else None
    summary = run_mission(args.source, args.calib, out, args.camera_height, args.mask,
                          args.max_frames, args.model, args.config, args.slam_config,
                          overrides, args.gt, progress=args.progress)
    print(summary_line(summary), flush=True)
    return interrupted_status("%d frame(s)" % summary["frames"])
