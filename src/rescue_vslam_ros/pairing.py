"""Detections paired with the camera pose of their image (survivor_node), by stamp; no ROS
needed (stamps are integers, nanoseconds).

The detector and SLAM each take the latest image and drop the rest, so not every image with
detections has a pose. A detection is paired with the pose of the same stamp when SLAM
tracked that image; once a pose with a later stamp has come (SLAM works in stamp order, so
the exact one will not come any more), it gets the pose interpolated between the poses just
before and just after it, when those are at most ``max_gap_ns`` apart (0: exact stamps
only); else it is dropped. A detection still waiting after ``timeout_ns`` (SLAM lost, or
behind) is dropped too. Poses come one by one (:meth:`PosePairing.add_pose`) or as a whole
trajectory that replaces the earlier ones (:meth:`PosePairing.replace_poses`: slam/path)."""

import bisect
from collections import OrderedDict
from typing import Any, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from rescue_vslam_ros.frames import interpolate_pose


class Paired(NamedTuple):
    """A detection (``item``, whatever the caller gave) with the pose of its image."""
    stamp: int
    item: Any
    pose: np.ndarray
    exact: bool


class PosePairing(object):
    """See the module's doc. ``keep_poses`` bounds the poses kept, ``keep_pending`` the
    detections waiting (the oldest beyond is dropped)."""

    def __init__(self, max_gap_ns: int = 500000000, timeout_ns: int = 5000000000,
                 keep_poses: int = 1000, keep_pending: int = 300) -> None:
        self.max_gap_ns = int(max_gap_ns)
        self.timeout_ns = int(timeout_ns)
        self.keep_poses = int(keep_poses)
        self.keep_pending = int(keep_pending)
        self._stamps = []                   # type: List[int]        # sorted
        self._poses = []                    # type: List[np.ndarray]
        self._pending = OrderedDict()       # type: OrderedDict      # stamp -> (item, since)
        self.exact = 0
        self.interpolated = 0
        self.dropped = 0

    def add_pose(self, stamp: int, pose: np.ndarray) -> List[Paired]:
        """A tracked image's pose; returns the detections it pairs (now or never)."""
        stamp = int(stamp)
        i = bisect.bisect_left(self._stamps, stamp)
        if i < len(self._stamps) and self._stamps[i] == stamp:
            self._poses[i] = np.asarray(pose, dtype=np.float64)
        else:
            self._stamps.insert(i, stamp)
            self._poses.insert(i, np.asarray(pose, dtype=np.float64))
        if len(self._stamps) > self.keep_poses:
            del self._stamps[:-self.keep_poses]
            del self._poses[:-self.keep_poses]
        return self._resolve_pending()

    def _resolve_pending(self) -> List[Paired]:
        out = []
        if not self._stamps:
            return out
        for s in [s for s in self._pending if s <= self._stamps[-1]]:
            item, _ = self._pending.pop(s)
            got = self._resolve(s, item)
            if got is not None:
                out.append(got)
        return out

    def replace_poses(self, poses: Sequence[Tuple[int, np.ndarray]]) -> List[Paired]:
        """A whole trajectory again, (stamp, pose) in stamp order (e.g. slam/path, re-optimised
        and at the map's current scale): it replaces the poses kept (its latest
        ``keep_poses``); returns the detections it pairs (now or never)."""
        poses = list(poses)[-self.keep_poses:]
        self._stamps = [int(t) for t, _ in poses]
        self._poses = [np.asarray(T, dtype=np.float64) for _, T in poses]
        return self._resolve_pending()

    def add_detections(self, stamp: int, item: Any, now: int) -> List[Paired]:
        """An image's detections (``now``: the receiving clock, ns, for the timeout); returns
        what can be paired now (this one, or nothing: then it waits)."""
        stamp = int(stamp)
        if self._stamps and stamp <= self._stamps[-1]:
            got = self._resolve(stamp, item)
            return [] if got is None else [got]
        self._pending[stamp] = (item, int(now))
        while len(self._pending) > self.keep_pending:
            self._pending.popitem(last=False)
            self.dropped += 1
        return []

    def expire(self, now: int) -> int:
        """Drop the detections that waited more than ``timeout_ns``; returns how many."""
        old = [s for s, (_, since) in self._pending.items() if int(now) - since > self.timeout_ns]
        for s in old:
            del self._pending[s]
        self.dropped += len(old)
        return len(old)

    @property
    def pending(self) -> int:
        return len(self._pending)

    def pose_at(self, stamp: int) -> Optional[np.ndarray]:
        """The pose of exactly that stamp, if kept."""
        i = bisect.bisect_left(self._stamps, int(stamp))
        if i < len(self._stamps) and self._stamps[i] == int(stamp):
            return self._poses[i]
        return None

    def _resolve(self, stamp: int, item: Any) -> Optional[Paired]:
        i = bisect.bisect_left(self._stamps, stamp)
        if i < len(self._stamps) and self._stamps[i] == stamp:
            self.exact += 1
            return Paired(stamp, item, self._poses[i], True)
        if 0 < i < len(self._stamps):
            a, b = self._stamps[i - 1], self._stamps[i]
            if b - a <= self.max_gap_ns:
                self.interpolated += 1
                pose = interpolate_pose(self._poses[i - 1], self._poses[i],
                                        (stamp - a) / float(b - a))
                return Paired(stamp, item, pose, False)
        self.dropped += 1
        return None
