"""``run_slam``: a whole sequence through the SLAM system, evaluation against ground truth
when given, and the output files (TUM trajectories, PLY map, top-view plot) written
atomically at the end. The output folder is checked before the run; a stop signal (see
:mod:`rescue_vslam.app.signals`) ends the run early, and the files then cover the frames
done (without the final bundle adjustment)."""

import os
import sys
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable, Dict, Iterator, Mapping, Optional, Tuple

import numpy as np

from rescue_vslam.errors import InputError
from rescue_vslam.slam.camera import load_calibration, scale_for_size
from rescue_vslam.slam.features import Frame
from rescue_vslam.slam.evaluation import ate, evaluate_against_kitti, read_kitti_poses
from rescue_vslam.io.media import open_frames
from rescue_vslam.app import signals
from rescue_vslam.io.outputs import as_output_dir
from rescue_vslam.io.slam_files import atomic_write, ply_text, tum_text
from rescue_vslam.params.loader import load_params
from rescue_vslam.slam.place_recognition import vocabulary_for
from rescue_vslam.viz.trajectory_plot import plot_top_view
from rescue_vslam.slam.system import SlamSystem
from rescue_vslam.survivors.metric import MetricView, scaled_pose


def run_slam(source: str, calib: str, out_dir="out/slam",
             max_frames: Optional[int] = None, fps: Optional[float] = None,
             gt: Optional[str] = None, config: Optional[str] = None,
             overrides: Optional[Mapping[str, Any]] = None, seed: int = 0,
             keep_system: bool = False, progress: Optional[bool] = False) -> Dict[str, Any]:
    """Run SLAM on ``source``; returns a summary dict (and writes the files when ``out_dir``:
    a folder, whose outputs are replaced, or the CLI's OutputDir, checked). ``progress``: a
    progress bar on stderr (None: when stderr is a terminal)."""
    out = as_output_dir(out_dir) if out_dir else None
    params = load_params(config, overrides)
    camera = load_calibration(calib)
    frames = open_frames(source, max_frames, colour="grey", devices=False)
    camera = scale_for_size(camera, frames.size)
    if fps is not None and not fps > 0:
        raise InputError("--fps must be > 0, got %r" % fps)
    fps = fps or frames.fps
    gt_poses = read_kitti_poses(gt) if gt else None
    vocab = vocabulary_for(params)
    t_setup = time.perf_counter()
    system = SlamSystem(camera, params, vocab, seed)
    t_start = time.perf_counter()
    n = 0
    from tqdm import tqdm
    bar = tqdm(total=frames.expected_count or None, unit="frame", desc="slam",
               disable=not (sys.stderr.isatty() if progress is None else progress),
               dynamic_ncols=True)
    try:
        with signals.graceful():
            for frame in prefetched_frames(system, frames.frames(), fps):
                if signals.requested():
                    break
                system.process_frame(frame)
                n += 1
                bar.update(1)
        bar.close()
        t_loop = time.perf_counter()
        if not signals.requested():
            system.finish()
    finally:
        bar.close()
        system.close()
    t_end = time.perf_counter()
    # metric outputs (docs/interfaces.md §6): the final map's ground plane and camera_height_m
    scale, metric = MetricView(system, params.camera_height_m).final_scale()
    traj = [(i, t, scaled_pose(T, scale)) for i, t, T in system.trajectory()]
    kfs = [(i, t, scaled_pose(T, scale)) for i, t, T in system.keyframe_trajectory()]
    pts = system.map_points() * scale
    status = system.status()
    loop_s = t_loop - t_start
    summary = {
        "frames": n, "frames_with_pose": len(traj),
        "pose_ratio": len(traj) / n if n else 0.0,
        "keyframes": len(kfs), "points": int(len(pts)), "loops": status.loop_closures,
        "fps": n / loop_s if loop_s > 0 else 0.0,
        "fps_including_drain": n / (t_end - t_start) if t_end > t_start else 0.0,
        "startup_s": t_start - t_setup, "run_s": loop_s, "drain_s": t_end - t_loop,
        "init_frame": status.init_frame, "relocalisations": list(status.relocalisations),
        "resets": list(status.resets),
        "held_centres": len(system.held_centres),
        # each loop closed: (frame of the keyframe that closed it, frame of the one it met)
        "loop_pairs": list(status.loop_pairs),
        "stages": system.timers.as_dict(),
        "states": system.state_history(), "threaded": params.threaded,
        "scale": scale, "metric": metric,
    }
    ev = None
    if gt_poses is not None:
        summary.update(accuracy(traj, gt_poses, fps, metric))
        ev = summary["evaluation"]
    if out is not None:
        out_dir = out.begin()
        est = np.array([T[:3, 3] for _, _, T in traj]).reshape(-1, 3)
        kxyz = np.array([T[:3, 3] for _, _, T in kfs]).reshape(-1, 3)
        gt_xyz = None
        errors = None
        if gt_poses is not None and ev is not None:
            idx = [i for i, _, _ in traj if i < len(gt_poses)]
            res = ate(est[: len(idx)], gt_poses[idx, :3, 3])
            est = res.align(est)
            kxyz = res.align(kxyz)
            gt_xyz = gt_poses[: n, :3, 3]
            errors = (np.array(idx), np.linalg.norm(est[: len(idx)] - gt_poses[idx, :3, 3],
                                                    axis=1))
        try:
            atomic_write(os.path.join(out_dir, "trajectory_tum.txt"), tum_text(traj))
            atomic_write(os.path.join(out_dir, "keyframes_tum.txt"), tum_text(kfs))
            atomic_write(os.path.join(out_dir, "map_points.ply"), ply_text(pts))
            plot_top_view(os.path.join(out_dir, "trajectory.png"), est, gt_xyz, kxyz,
                          errors=errors)
        finally:
            out.end()
    if keep_system:
        summary["system"] = system
    return summary


def prefetched(items: Iterator[Any], work: Callable[[Any], Any],
               name: str = "prefetch", depth: int = 1) -> Iterator[Any]:
    """``work(item)`` for each item, in order, computed in a second thread up to ``depth``
    items ahead of the one the caller uses (OpenCV and OpenVINO release the GIL). More than
    one ahead evens out the two threads' frame-to-frame swings (a lost frame costs tracking
    twice a tracked one): each waits less for the other."""
    def next_result() -> Any:
        item = next(items, _END)
        return _END if item is _END else work(item)

    with ThreadPoolExecutor(max_workers=1, thread_name_prefix=name) as pool:
        pending = deque(pool.submit(next_result) for _ in range(max(1, depth)))
        try:
            while True:
                result = pending.popleft().result()
                if result is _END:
                    return
                pending.append(pool.submit(next_result))
                yield result
        finally:
            for future in pending:  # a caller that stops early waits for one item, not all
                future.cancel()


_END = object()


def prefetched_frames(system: SlamSystem, images: Iterator[Tuple[int, np.ndarray]], fps: float
                      ) -> Iterator[Frame]:
    """The frames of ``images`` with their features, the next image read and extracted in a
    second thread while the caller tracks the current one."""
    return prefetched(images, lambda item: system.extract(item[1], item[0] / fps), "features")


def summary_line(summary: Mapping[str, Any]) -> str:
    line = ("frames=%d keyframes=%d points=%d loops=%d fps=%.1f pose=%.0f%%"
            % (summary["frames"], summary["keyframes"], summary["points"], summary["loops"],
               summary["fps"], 100.0 * summary["pose_ratio"]))
    if summary.get("metric"):
        line += " scale=%.4g" % summary["scale"]
    return line + accuracy_text(summary)


def accuracy(traj, gt_poses: np.ndarray, fps: float, metric: bool) -> Dict[str, Any]:
    """A run's summary keys against ground truth: ``ate`` (Sim(3)), ``evaluation`` and, when
    the trajectory is metric, ``ate_se3`` (no scale fitted) and ``scale_error`` (the scale
    still missing): metres against metres."""
    ev = evaluate_against_kitti(traj, gt_poses, fps)
    out = {"ate": ev["ate_rmse"] if ev else float("nan"),
           "evaluation": ev}  # type: Dict[str, Any]
    if metric and ev:
        out["ate_se3"] = ev["ate_se3_rmse"]
        out["scale_error"] = 1.0 / ev["scale"] - 1.0
    return out


def accuracy_text(summary: Mapping[str, Any]) -> str:
    """The summary line's tail for the keys of :func:`accuracy` ("" without them)."""
    text = ""
    if "ate" in summary:
        text += " ate=%.4f" % summary["ate"]
    if "ate_se3" in summary:
        text += " ate_se3=%.4f scale_error=%+.1f%%" % (summary["ate_se3"],
                                                       100.0 * summary["scale_error"])
    return text
