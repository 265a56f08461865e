"""The SLAM map seen in metres (docs/interfaces.md §6), shared by ``./rescue mission`` and
slam_node: :class:`MetricView` keeps a scale for a running :class:`~rescue_vslam.slam.SlamSystem`
without touching the map (SLAM keeps its own units), re-estimated at each new keyframe from the
ground plane under the latest keyframes (:class:`~rescue_vslam.survivors.ground.ScaleKeeper`), so
what is placed in the view follows the scale as it is corrected. Without ``camera_height_m``
the view is the map's own units (scale 1)."""

import sys
from typing import Callable, Optional, Tuple

import numpy as np

from rescue_vslam.survivors.ground import (GroundPlane, ScaleKeeper, fit_ground_plane,
                                           metric_scale)

RECENT_KEYFRAMES = 12     # the part of the map the scale is kept on (drift is local)


def scaled_pose(T: np.ndarray, s: float) -> np.ndarray:
    """A camera-to-world pose in a map scaled by ``s`` about the world origin."""
    out = np.array(T, dtype=np.float64)
    out[:3, 3] *= s
    return out


class MetricView:
    """The SLAM map seen in metres: the scale, the ground plane and the map points as of the
    last keyframe (refreshed by :meth:`refresh` when the map has a new keyframe)."""

    def __init__(self, system, camera_height_m: Optional[float], seed: int = 0,
                 warn: Optional[Callable[[str], None]] = None):
        self.system = system
        self.camera_height_m = camera_height_m
        self._warn = warn or (lambda msg: print("warning: " + msg, file=sys.stderr))
        self.keeper = ScaleKeeper(camera_height_m, rng=seed) if camera_height_m else None
        self.scale = 1.0
        self.plane = None
        self.points = np.zeros((0, 3))
        self._keyframes = -1

    def refresh(self, tracker=None) -> float:
        """Re-estimate after a new keyframe (nothing otherwise); returns the scale correction
        applied (1.0 for none). A ``tracker`` (SurvivorTracker) has its survivors moved with
        their keyframes and the scale."""
        keyframes = self.system.status().keyframes
        if keyframes == self._keyframes:
            return 1.0
        self._keyframes = keyframes
        poses = self.system.keyframe_poses()
        points = self.system.map_points()
        if self.keeper is not None and len(poses) >= 2 and len(points):
            recent = [scaled_pose(poses[k], self.scale) for k in sorted(poses)[-RECENT_KEYFRAMES:]]
            correction = self.keeper.update(points * self.scale, recent)
            self.scale *= correction
        else:
            correction = 1.0
        self.points = points * self.scale
        all_poses = [scaled_pose(T, self.scale) for T in poses.values()]
        plane = fit_ground_plane(self.points, all_poses, rng=0) if len(all_poses) >= 2 else None
        if plane is None and self.keeper is not None and self.keeper.last_plane is not None:
            plane = self.keeper.last_plane.scaled(correction)   # the recent keyframes' floor
        if plane is not None:
            self.plane = plane
        # the map may have moved (BA, loop closure) and its scale changed: survivors follow
        if tracker is not None:
            tracker.relocate(lambda k: None if k not in poses else scaled_pose(poses[k], self.scale),
                             scale=correction)
        return correction

    def plane_for(self, T_wc: np.ndarray):
        """The floor under a camera (pose in the view's units), for placing people: once the
        view is metric the floor lies ``camera_height_m`` below that camera (its height is
        known: the camera is mounted on the robot), along the last fitted floor's normal, so
        neither drift nor a missing plane moves it; before that the last fitted plane (None
        if none was ever found)."""
        if not self.metric:
            return self.plane
        T = np.asarray(T_wc, dtype=np.float64)
        normal = self.plane.normal if self.plane is not None else -T[:3, 1]
        return GroundPlane(normal, self.camera_height_m - float(normal @ T[:3, 3]))

    @property
    def metric(self) -> bool:
        """Whether the view is in metres (a scale was set from a ground plane)."""
        return self.keeper is not None and self.keeper.initialised

    def final_scale(self) -> Tuple[float, bool]:
        """The scale of the whole final map (the one the output files are written in), and
        whether it is metric (a ground plane was found, at the end or during the run; else
        the floor seen moving in the keyframes' pictures, where the system keeps them)."""
        camera_height_m = self.camera_height_m
        if not camera_height_m:
            return 1.0, False
        by_id = self.system.keyframe_poses()
        poses = [by_id[k] for k in sorted(by_id)]
        points = self.system.map_points()
        during = self.keeper is not None and self.keeper.initialised
        if len(poses) >= 2 and len(points):
            scale = _whole_map_scale(points, poses, camera_height_m)
            if scale is None:
                scale = _windowed_scale(points, poses, camera_height_m)
            if scale is not None:
                return scale, True
        # no floor of map points anywhere: the floor seen moving in the keyframes' pictures
        seen = getattr(self.system, "seen_floor_depth", None)
        depth = seen() if seen is not None else None
        if depth is not None and depth > 0:
            return camera_height_m / depth, True
        self._warn("no ground plane in the final map: %s" % (
            "outputs keep the scale kept during the run" if during
            else "outputs are in map units, not metres"))
        return self.scale, during


def _whole_map_scale(points: np.ndarray, poses, camera_height_m: float) -> Optional[float]:
    plane = fit_ground_plane(points, poses, rng=0)
    if plane is None:
        return None
    try:
        return metric_scale(plane, np.array([T[:3, 3] for T in poses]), camera_height_m)
    except ValueError:
        return None


def _windowed_scale(points: np.ndarray, poses, camera_height_m: float) -> Optional[float]:
    """Where the whole map has no one floor (several maps chained, a floor that bends with
    drift), the median of the scales found under windows of RECENT_KEYFRAMES keyframes in
    a row (half overlapping); None if no window has a floor."""
    step = max(1, RECENT_KEYFRAMES // 2)
    scales = []
    for a in range(0, max(1, len(poses) - step), step):
        window = poses[a:a + RECENT_KEYFRAMES]
        if len(window) >= 2:
            scale = _whole_map_scale(points, window, camera_height_m)
            if scale is not None:
                scales.append(scale)
    return float(np.median(scales)) if scales else None


__all__ = ["MetricView", "scaled_pose", "RECENT_KEYFRAMES"]
