"""Survivors from a live stream (docs/interfaces.md §6), as the robot's survivor_node sees it: camera
poses and person boxes of the images SLAM tracked, and now and then the map (its points and
the whole trajectory). The same steps as ``./rescue mission``, on what a node receives:

- :meth:`LiveSurvivors.set_map`: the ground plane from the latest map points and the cameras
  (:func:`~rescue_vslam.survivors.ground.fit_ground_plane`); the points stay for placements
  where the plane fails;
- :meth:`LiveSurvivors.observe`: each person box placed at its foot point
  (:func:`~rescue_vslam.survivors.placement.place_person`) and handed to the
  :class:`~rescue_vslam.survivors.tracker.SurvivorTracker`, each sighting stored relative to
  its own image's camera (the image's stamp is its key);
- :meth:`LiveSurvivors.follow`: when the trajectory comes again (bundle adjustment, a loop
  closure, a new metric scale), every sighting follows its camera's new pose, and its distance
  from the camera the trajectory's change of scale (:func:`scale_change`).

Every position is in the world of the poses given (any axes: a camera's "down" is the +y axis
of its camera-to-world rotation, as in the optical frame). No ROS here."""

from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from rescue_vslam.survivors.ground import GroundPlane, fit_ground_plane
from rescue_vslam.survivors.placement import place_person
from rescue_vslam.survivors.tracker import Sighting, SurvivorTracker

MAX_PLANE_POSES = 200     # cameras used for the plane fit (evenly spread over the trajectory)


class LiveSurvivor(NamedTuple):
    """A confirmed survivor with the times of its first and last sighting (the images'
    stamps, seconds) and its frames (the caller's keys of those images)."""
    id: int
    position: np.ndarray
    first_time: float
    last_time: float
    first_key: int
    last_key: int
    frames_seen: int
    best_confidence: float
    moving: bool


def scale_change(old: Dict[int, np.ndarray], new: Dict[int, np.ndarray]) -> float:
    """How much a trajectory was scaled between two versions of it: the length of the path
    through the cameras both versions hold (in key order) now, over what it was. 1.0 when
    fewer than two cameras are shared or the old path has no length."""
    keys = sorted(set(old) & set(new))
    if len(keys) < 2:
        return 1.0
    a = np.array([np.asarray(old[k])[:3, 3] for k in keys])
    b = np.array([np.asarray(new[k])[:3, 3] for k in keys])
    la = float(np.sum(np.linalg.norm(np.diff(a, axis=0), axis=1)))
    lb = float(np.sum(np.linalg.norm(np.diff(b, axis=0), axis=1)))
    if not (la > 1e-12 and np.isfinite(lb) and lb > 0):
        return 1.0
    return lb / la


def spread(items: Sequence, most: int) -> List:
    """At most ``most`` items, evenly spread over the sequence (first and last kept)."""
    if len(items) <= most:
        return list(items)
    idx = np.unique(np.round(np.linspace(0, len(items) - 1, most)).astype(int))
    return [items[i] for i in idx]


class LiveSurvivors:
    """Person boxes of posed images -> survivors (see the module's doc).

    ``K`` (3x3), ``dist`` (or None) and its lens model ``dist_model`` (``plumb_bob``,
    ``rational_polynomial``, ``equidistant``) are the intrinsics of the images the boxes
    come from; ``tracker`` a configured SurvivorTracker (default: the
    library's defaults)."""

    def __init__(self, K: np.ndarray, dist=None, tracker: Optional[SurvivorTracker] = None,
                 seed: int = 0, dist_model: Optional[str] = "plumb_bob") -> None:
        self.K = np.asarray(K, dtype=np.float64).reshape(3, 3)
        self.dist_model = dist_model
        self.dist = None if dist is None or not np.any(np.abs(np.asarray(dist)) > 0) else \
            np.asarray(dist, dtype=np.float64)
        self.tracker = tracker or SurvivorTracker()
        self.seed = seed
        self.plane = None                  # type: Optional[GroundPlane]
        self.points = np.zeros((0, 3))
        self.frames = 0                    # images observed (the tracker's frame counter)
        self.poses = {}                    # type: Dict[int, np.ndarray]  # key -> pose used
        self._times = {}                   # type: Dict[int, float]       # frame -> time
        self._keys = {}                    # type: Dict[int, int]         # frame -> key

    def set_map(self, points: np.ndarray, poses_wc: Sequence[np.ndarray]) -> Optional[GroundPlane]:
        """The map as it is now: its points (N, 3) and camera-to-world poses (at most
        MAX_PLANE_POSES of them are used, evenly spread). Returns the ground plane, or None
        where it is not found (then placements use the map points only)."""
        P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        self.points = P[np.all(np.isfinite(P), axis=1)]
        poses = spread(list(poses_wc), MAX_PLANE_POSES)
        self.plane = fit_ground_plane(self.points, poses, rng=self.seed) \
            if len(poses) >= 2 and len(self.points) else None
        return self.plane

    def observe(self, key: int, time: float, T_wc: np.ndarray,
                boxes: Sequence[Sequence[float]], image_size: Optional[Tuple[int, int]] = None
                ) -> List[Optional[int]]:
        """One image's person boxes (x1, y1, x2, y2, confidence) seen from the camera
        ``T_wc``; ``key`` identifies the image (e.g. its stamp in ns: :meth:`follow` finds
        its camera by it), ``time`` in seconds, ``image_size`` = (width, height). Returns, per
        box, the survivor id (None: not placed, or its track not confirmed yet)."""
        T = np.asarray(T_wc, dtype=np.float64)
        frame = self.frames
        self.frames += 1
        sightings, placed_of = [], []
        for k, box in enumerate(boxes):
            placed = place_person(box[:4], self.K, T, self.plane, self.points, image_size,
                                  dist=self.dist, dist_model=self.dist_model)
            if placed is not None:
                conf = float(box[4]) if len(box) > 4 else 1.0
                sightings.append(Sighting.from_placement(placed, conf))
                placed_of.append(k)
        ids = [None] * len(boxes)          # type: List[Optional[int]]
        if not sightings:
            return ids
        self.poses[int(key)] = T.copy()
        self._times[frame] = float(time)
        self._keys[frame] = int(key)
        got = self.tracker.update(frame, sightings, time=float(time), keyframe_id=int(key),
                                  keyframe_pose=T)
        for k, sid in zip(placed_of, got):
            ids[k] = sid
        return ids

    def follow(self, poses: Dict[int, np.ndarray]) -> float:
        """The trajectory again (key -> camera-to-world pose now, e.g. after bundle adjustment,
        a loop closure or a new scale): every sighting is recomputed from its camera's new
        pose, its distance from the camera scaled as the trajectory was. Returns that scale
        factor (1.0: none)."""
        new = {k: np.asarray(v, dtype=np.float64) for k, v in poses.items() if k in self.poses}
        if not new:
            return 1.0
        s = scale_change(self.poses, new)
        self.tracker.relocate(lambda k: new.get(k), scale=s)
        self.poses.update(new)
        if s != 1.0:
            # sightings whose camera the trajectory no longer holds were scaled about the
            # origin by relocate; their stored poses follow likewise
            for k in set(self.poses) - set(new):
                self.poses[k] = self.poses[k].copy()
                self.poses[k][:3, 3] *= s
        return s

    def survivors(self) -> List[LiveSurvivor]:
        """The confirmed survivors, by id."""
        out = []
        for t in self.tracker.tracks:
            if not t.confirmed:
                continue
            out.append(LiveSurvivor(
                t.id, t.position.copy(), self._times[t.first_frame], self._times[t.last_frame],
                self._keys[t.first_frame], self._keys[t.last_frame], t.frames_seen,
                t.best_confidence, t.moving))
        return sorted(out, key=lambda s: s.id)


__all__ = ["LiveSurvivor", "LiveSurvivors", "scale_change", "spread", "MAX_PLANE_POSES"]
