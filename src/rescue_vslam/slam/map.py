"""The map: keyframes (features, pose, BoW) and map points (position, descriptor,
observations), stored as growable arrays so tracking can project them vectorised; it builds
itself from the two views of the initialisation (:meth:`Map.bootstrap`)."""

import threading
from collections import Counter
from typing import Callable, Dict, List, NamedTuple, Optional

import numpy as np

from rescue_vslam.slam.features import Frame
from rescue_vslam.slam.geometry import camera_centre, inv_T


class KeyFrame:
    def __init__(self, kf_id: int, frame: Frame, T_cw: np.ndarray) -> None:
        self.id = kf_id
        self.frame_index = frame.index
        self.timestamp = frame.timestamp
        self.uv = frame.uv
        self.octave = frame.octave
        self.desc = frame.desc
        self.scale_factor = frame.scale_factor
        self.point_ids = frame.point_ids.copy()
        self.T_cw = T_cw.copy()
        self.bad = False
        self.parent = None  # type: Optional[int]
        self.T_rel_parent = None  # type: Optional[np.ndarray]  # T_cw(self) @ inv(T_cw(parent))
        self.bow = {}  # type: Dict[int, float]
        self.words = None  # type: Optional[np.ndarray]
        self.loop_edges = set()  # type: set
        self.thumb = frame.thumb  # the picture, kept where the floor may be measured from it

    @property
    def sigma(self) -> np.ndarray:
        return self.scale_factor ** self.octave

    @property
    def centre(self) -> np.ndarray:
        return camera_centre(self.T_cw)

    def valid_points(self) -> np.ndarray:
        return self.point_ids[self.point_ids >= 0]

    def compact(self) -> None:
        """Drop the keypoints, descriptors and BoW of a culled keyframe: it keeps its id,
        frame, timestamp and pose (relative to its parent), which trajectories and survivors
        placed from it still resolve through. A long mission culls most of the keyframes it
        makes (one revisit after another); kept whole, each held ~0.2 MB for ever."""
        self.uv = np.zeros((0, 2), dtype=self.uv.dtype)
        self.octave = np.zeros(0, dtype=self.octave.dtype)
        self.desc = np.zeros((0, 32), dtype=np.uint8)
        self.point_ids = np.zeros(0, dtype=self.point_ids.dtype)
        self.bow = {}
        self.words = None
        self.thumb = None


class KeyFrameView:
    """A keyframe seen as a frame for ``tracking.search_by_projection``: its keypoints,
    descriptors and scales, with its own point ids or others given (e.g. none yet, -1), and a
    k-d tree of the keypoints built on first use."""

    def __init__(self, kf: KeyFrame, point_ids: Optional[np.ndarray] = None) -> None:
        self.kf = kf
        self.uv, self.desc, self.octave = kf.uv, kf.desc, kf.octave
        self.scale_factor = kf.scale_factor
        self.point_ids = kf.point_ids if point_ids is None else point_ids
        self._tree = None

    def __len__(self) -> int:
        return len(self.uv)

    def tree(self):
        if self._tree is None:
            from scipy.spatial import cKDTree
            self._tree = cKDTree(self.uv)
        return self._tree


class Bootstrap(NamedTuple):
    """What :meth:`Map.bootstrap` made."""
    first: KeyFrame           # the first view's keyframe: the world origin
    second: KeyFrame          # the second view's
    point_ids: np.ndarray     # the points triangulated from the two views
    n_alive: int              # those of them the two-view BA kept in the second keyframe


class Map:
    def __init__(self, capacity: int = 8192, scale_factor: float = 1.2, n_levels: int = 8
                 ) -> None:
        self.scale_factor = scale_factor
        self.n_levels = n_levels
        self.lock = threading.RLock()
        self.keyframes = {}  # type: Dict[int, KeyFrame]
        self.pos = np.zeros((capacity, 3))
        self.desc = np.zeros((capacity, 32), dtype=np.uint8)
        self.alive = np.zeros(capacity, dtype=bool)
        self.octave = np.zeros(capacity, dtype=np.int64)
        self.visible = np.zeros(capacity, dtype=np.int64)
        self.found = np.zeros(capacity, dtype=np.int64)
        self.first_kf = np.zeros(capacity, dtype=np.int64)
        self.ref_kf = np.zeros(capacity, dtype=np.int64)
        self.dmax = np.full(capacity, np.inf)  # scale-invariance range (ORB-SLAM's max distance)
        self.obs = []  # type: List[Dict[int, int]]
        self.n_points = 0
        self.next_kf_id = 0
        self.loops = []  # type: List[tuple]
        self.correction_version = 0
        # good keyframe id -> the culled keyframes whose pose is kept relative to it
        self.culled_children = {}  # type: Dict[int, set]

    # ---- points ----
    def _grow(self, need: int) -> None:
        cap = len(self.pos)
        if need <= cap:
            return
        new = max(need, cap * 2)
        for name in ("pos", "desc", "alive", "octave", "visible", "found", "first_kf", "ref_kf",
                     "dmax"):
            old = getattr(self, name)
            arr = np.zeros((new,) + old.shape[1:], dtype=old.dtype)
            arr[:cap] = old
            setattr(self, name, arr)

    def add_points(self, pos: np.ndarray, desc: np.ndarray, octave: np.ndarray, kf_id: int,
                   centre: Optional[np.ndarray] = None) -> np.ndarray:
        n = len(pos)
        start = self.n_points
        self._grow(start + n)
        ids = np.arange(start, start + n)
        self.pos[ids] = pos
        self.desc[ids] = desc
        self.octave[ids] = octave
        self.alive[ids] = True
        self.visible[ids] = 1
        self.found[ids] = 1
        self.first_kf[ids] = kf_id
        self.ref_kf[ids] = kf_id
        if centre is not None:
            self.dmax[ids] = self._distance_range(pos, centre, octave)
        else:
            self.dmax[ids] = np.inf
        self.obs.extend({} for _ in range(n))
        self.n_points = start + n
        return ids

    def update_distance_range(self, pids: np.ndarray) -> None:
        """Recompute the scale-invariance range of points whose position or reference keyframe
        moved (ORB-SLAM's UpdateNormalAndDepth): distance to the reference keyframe times the
        scale of the pyramid level it was seen at there. Called after a Sim(3) loop correction,
        which rescales part of the map: with the old ranges its points would be searched at the
        wrong pyramid level or not at all."""
        pids = np.asarray(pids, dtype=np.int64)
        pids = pids[self.alive[pids]]
        if len(pids) == 0:
            return
        centres = np.zeros((len(pids), 3))
        octaves = np.zeros(len(pids))
        keep = np.ones(len(pids), dtype=bool)
        kf_centres = {}  # type: Dict[int, np.ndarray]
        for n, (pid, ref) in enumerate(zip(pids.tolist(), self.ref_kf[pids].tolist())):
            kf = self.keyframes.get(ref)
            idx = self.obs[pid].get(ref) if kf is not None else None
            if idx is None:
                keep[n] = False
                continue
            if ref not in kf_centres:
                kf_centres[ref] = kf.centre
            centres[n] = kf_centres[ref]
            octaves[n] = kf.octave[idx]
        pids, centres, octaves = pids[keep], centres[keep], octaves[keep]
        self.dmax[pids] = self._distance_range(self.pos[pids], centres, octaves)

    def _distance_range(self, pos: np.ndarray, centre: np.ndarray, octave) -> np.ndarray:
        """The farthest a point seen from ``centre`` at pyramid level ``octave`` is matched."""
        dist = np.linalg.norm(pos - centre, axis=1)
        return dist * self.scale_factor ** np.asarray(octave, dtype=np.float64)

    def add_observation(self, pid: int, kf: KeyFrame, idx: int) -> None:
        self.obs[pid][kf.id] = idx
        kf.point_ids[idx] = pid

    def erase_observation(self, pid: int, kf: KeyFrame) -> None:
        idx = self.obs[pid].pop(kf.id, None)
        if idx is not None and kf.point_ids[idx] == pid:
            kf.point_ids[idx] = -1
        if self.alive[pid] and len(self.obs[pid]) < 2:
            self.erase_point(pid)
        elif self.alive[pid] and self.ref_kf[pid] == kf.id and self.obs[pid]:
            self.ref_kf[pid] = next(iter(self.obs[pid]))

    def erase_point(self, pid: int) -> None:
        if not self.alive[pid]:
            return
        self.alive[pid] = False
        for kf_id, idx in list(self.obs[pid].items()):
            kf = self.keyframes.get(kf_id)
            if kf is not None and kf.point_ids[idx] == pid:
                kf.point_ids[idx] = -1
        self.obs[pid] = {}

    def replace_point(self, old: int, new: int) -> None:
        """Fuse: every observation of ``old`` becomes one of ``new``."""
        if old == new or not self.alive[old] or not self.alive[new]:
            return
        for kf_id, idx in list(self.obs[old].items()):
            kf = self.keyframes.get(kf_id)
            if kf is None:
                continue
            if kf_id in self.obs[new]:
                kf.point_ids[idx] = -1
            else:
                self.obs[new][kf_id] = idx
                kf.point_ids[idx] = new
        self.visible[new] += self.visible[old]
        self.found[new] += self.found[old]
        self.obs[old] = {}
        self.alive[old] = False

    def n_alive(self) -> int:
        return int(np.count_nonzero(self.alive[: self.n_points]))

    def alive_positions(self) -> np.ndarray:
        return self.pos[: self.n_points][self.alive[: self.n_points]].copy()

    def median_depth(self, kf: KeyFrame) -> float:
        """Median depth in ``kf`` of its alive points in front of it (1 when there are none)."""
        pids = kf.valid_points()
        pids = pids[self.alive[pids]]
        if len(pids) == 0:
            return 1.0
        z = self.pos[pids] @ kf.T_cw[2, :3] + kf.T_cw[2, 3]
        z = z[z > 0]
        return float(np.median(z)) if len(z) else 1.0

    # ---- the start ----
    def bootstrap(self, first: Frame, second: Frame, T_cw: np.ndarray, points: np.ndarray,
                  idx_first: np.ndarray, idx_second: np.ndarray,
                  two_view_ba: Callable[[KeyFrame], None], depth: float, min_points: int
                  ) -> Optional[Bootstrap]:
        """The map from the two views of the initialisation: keyframes of ``first`` (the world
        origin) and ``second`` (at ``T_cw``), and the triangulated ``points``, seen at keypoints
        ``idx_first`` and ``idx_second``; then ``two_view_ba(second keyframe)`` (a full BA of
        the two views) and the scale: every point, range and the second pose scaled so that the
        first keyframe's median depth is ``depth``. None, and the keyframes and points dropped
        again, when the BA left fewer than ``min_points`` of the second keyframe's points."""
        with self.lock:
            first.T_cw = np.eye(4)
            second.T_cw = T_cw
            kf0 = self.add_keyframe(first, first.T_cw)
            kf1 = self.add_keyframe(second, second.T_cw)
            ids = self.add_points(points, second.desc[idx_second], second.octave[idx_second],
                                  kf1.id, kf1.centre)
            self.first_kf[ids] = kf0.id
            for pid, a, b in zip(ids.tolist(), idx_first.tolist(), idx_second.tolist()):
                self.add_observation(pid, kf0, a)
                self.add_observation(pid, kf1, b)
        two_view_ba(kf1)
        with self.lock:
            alive = [k for k in kf1.valid_points() if self.alive[k]]
            if len(alive) < min_points:
                self.keyframes.clear()
                self.alive[:] = False
                return None
            s = depth / self.median_depth(kf0)
            n = self.n_points
            self.pos[:n] *= s
            self.dmax[:n] *= s
            kf1.T_cw[:3, 3] *= s
            # the two-view BA leaves the scale free (only the first keyframe is held) and has
            # moved it to 0.08-0.65 of the map's size on KITTI copies: scaling the ranges from
            # before it is not enough; they are taken again from the map as it is now
            self.update_distance_range(np.flatnonzero(self.alive[:n]))
        return Bootstrap(kf0, kf1, ids, len(alive))

    # ---- keyframes ----
    def add_keyframe(self, frame: Frame, T_cw: np.ndarray) -> KeyFrame:
        kf = KeyFrame(self.next_kf_id, frame, T_cw)
        self.next_kf_id += 1
        self.keyframes[kf.id] = kf
        return kf

    def good_keyframes(self) -> List[KeyFrame]:
        return [kf for kf in self.keyframes.values() if not kf.bad]

    def observers(self, pids: np.ndarray) -> Counter:
        """Keyframe id -> how many of the points ``pids`` it observes (in C; keys in
        first-seen order, as a dict filled point by point)."""
        obs = self.obs
        return Counter([kf_id for pid in pids.tolist() for kf_id in obs[pid]])

    def covisibility(self, kf: KeyFrame, min_shared: int = 1) -> Dict[int, int]:
        """Other good keyframes and how many map points they share with ``kf``."""
        counts = self.observers(kf.valid_points())
        counts.pop(kf.id, None)
        return {k: c for k, c in counts.items()
                if c >= min_shared and k in self.keyframes and not self.keyframes[k].bad}

    def best_covisible(self, kf: KeyFrame, n: int, min_shared: int = 15) -> List[KeyFrame]:
        cov = self.covisibility(kf, min_shared)
        if not cov:
            cov = self.covisibility(kf, 1)
        ids = sorted(cov, key=lambda k: (-cov[k], -k))[:n]
        return [self.keyframes[k] for k in ids]

    def set_bad(self, kf: KeyFrame, parent: KeyFrame) -> None:
        """Cull ``kf``: its observations go, its pose is kept relative to ``parent`` (a good
        keyframe), and what only a good keyframe needs is dropped (:meth:`KeyFrame.compact`).
        Keyframes culled before it that were kept relative to it are kept relative to
        ``parent`` instead, so every culled keyframe's pose is one step from a good one and
        :meth:`resolved_pose` costs the same after an hour as after a minute."""
        kf.bad = True
        kf.parent = parent.id
        kf.T_rel_parent = kf.T_cw @ inv_T(parent.T_cw)
        for idx in np.flatnonzero(kf.point_ids >= 0):
            pid = int(kf.point_ids[idx])
            self.erase_observation(pid, kf)
        kf.compact()
        moved = self.culled_children.pop(kf.id, set())
        for child_id in moved:
            child = self.keyframes[child_id]
            child.T_rel_parent = child.T_rel_parent @ kf.T_rel_parent
            child.parent = parent.id
        moved.add(kf.id)
        self.culled_children.setdefault(parent.id, set()).update(moved)

    def resolved_pose(self, kf_id: int) -> np.ndarray:
        """T_cw of a keyframe, through the parents of culled ones."""
        rel = np.eye(4)
        kf = self.keyframes[kf_id]
        guard = 0
        while kf.bad and kf.parent is not None and guard < 10000:
            rel = rel @ kf.T_rel_parent
            kf = self.keyframes[kf.parent]
            guard += 1
        return rel @ kf.T_cw
