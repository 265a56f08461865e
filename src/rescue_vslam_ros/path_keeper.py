"""slam_node's trajectory (``slam/path``) kept ready, so a long mission does not slow down.

Before, every publication rebuilt the whole nav_msgs/Path from the map: O(frames so far) per
publication, under the node's lock (about a second per publication after an hour at 10 fps),
and the message grew without bound. :class:`PathKeeper` instead

- appends one PoseStamped per tracked frame (:meth:`PathKeeper.append`, O(1));
- keeps at most ``max_poses`` of them (slam_node's ``~path_length``), the oldest dropped;
- after a local bundle adjustment, refreshes only the latest poses, those posed on the
  keyframes that BA moves (:meth:`PathKeeper.replace_tail`, O(that tail): the library's
  ``SlamSystem.recent_trajectory``);
- rebuilds the whole path only after a correction that moves past poses (:meth:`PathKeeper.
  stale`: a loop closure, a reset or a new map, a new metric scale), from a list the library
  copied out of its map (:meth:`PathKeeper.rebuild`; the latest ``max_poses`` only).

Each pose keeps its image's exact stamp (survivor_node pairs detections with poses by stamp):
the keeper remembers the stamps of the latest frames by the library's frame index
(:meth:`PathKeeper.note_stamp`). ``built`` counts the PoseStamped made, so a test can check
that the cost of a frame does not grow with the length of the run.
"""

from collections import OrderedDict, deque
from typing import Any, Callable, Hashable, Iterable, Optional, Tuple

import numpy as np

MakePose = Callable[[Any, np.ndarray], Any]   # (stamp, T_map_cam) -> geometry_msgs/PoseStamped


def _time_from_sec(seconds: float):
    """A stamp for a frame whose image's stamp is forgotten (rospy.Time, or the seconds
    where rospy is not there: the tests)."""
    try:
        import rospy
    except ImportError:
        return seconds
    return rospy.Time.from_sec(seconds)


def _default_make_pose(frame_id: str) -> MakePose:
    from geometry_msgs.msg import PoseStamped
    from std_msgs.msg import Header
    from rescue_vslam_ros import frames

    def make(stamp, T: np.ndarray):
        (x, y, z), (qx, qy, qz, qw) = frames.pose_parts(T)
        msg = PoseStamped(header=Header(stamp=stamp, frame_id=frame_id))
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = x, y, z
        o = msg.pose.orientation
        o.x, o.y, o.z, o.w = qx, qy, qz, qw
        return msg
    return make


class PathKeeper(object):
    """See the module's doc. ``max_poses`` 0 keeps every pose (unbounded: not for long
    missions). ``make_pose`` builds one PoseStamped (default: geometry_msgs in ``frame_id``)."""

    def __init__(self, max_poses: int, frame_id: str = "map",
                 make_pose: Optional[MakePose] = None) -> None:
        self.max_poses = int(max_poses)
        bound = self.max_poses or None
        self._indices = deque(maxlen=bound)   # type: deque  # library frame index per pose
        self._poses = deque(maxlen=bound)     # type: deque  # PoseStamped, oldest first
        # stamps of the latest frames: the path's poses and the frames a rebuild may pose
        # after the fact (the library poses frames seen before its map, at initialisation)
        self._stamps = OrderedDict()          # type: OrderedDict
        self._keep_stamps = 2 * self.max_poses + 1000 if self.max_poses else 0
        self.make_pose = make_pose or _default_make_pose(frame_id)
        self.version = None                   # type: Optional[Hashable]
        self.built = 0                        # PoseStamped made so far
        self.rebuilds = 0                     # whole rebuilds so far

    def __len__(self) -> int:
        return len(self._poses)

    # stamps ------------------------------------------------------------------------------

    def note_stamp(self, index: int, stamp) -> None:
        """The stamp of the image that became the library's frame ``index``."""
        self._stamps[int(index)] = stamp
        if self._keep_stamps:
            while len(self._stamps) > self._keep_stamps:
                self._stamps.popitem(last=False)

    def stamp_of(self, index: int, timestamp: float, from_sec: Callable[[float], Any]):
        """The image's stamp of frame ``index``, or ``from_sec(timestamp)`` when forgotten."""
        stamp = self._stamps.get(int(index))
        return stamp if stamp is not None else from_sec(timestamp)

    # poses -------------------------------------------------------------------------------

    def append(self, index: int, stamp, T_map: np.ndarray):
        """The pose of a newly tracked frame; returns its PoseStamped."""
        msg = self.make_pose(stamp, T_map)
        self.built += 1
        if self._indices and int(index) <= self._indices[-1]:
            self._drop_from(int(index))
        self._indices.append(int(index))
        self._poses.append(msg)
        return msg

    def _drop_from(self, index: int) -> None:
        while self._indices and self._indices[-1] >= index:
            self._indices.pop()
            self._poses.pop()

    def replace_tail(self, entries: Iterable[Tuple[int, Any, np.ndarray]]) -> int:
        """(index, stamp, T_map) of the latest frames, in frame order (re-optimised): they
        replace the poses from the first one's index on. Returns how many were made."""
        entries = list(entries)
        if not entries:
            return 0
        self._drop_from(int(entries[0][0]))
        for index, stamp, T in entries:
            self._indices.append(int(index))
            self._poses.append(self.make_pose(stamp, T))
        self.built += len(entries)
        return len(entries)

    def stale(self, version: Hashable) -> bool:
        """Whether the poses kept were made before a correction: ``version`` is what tells
        (e.g. the map, its loop-correction count and the metric scale's generation)."""
        return version != self.version

    def rebuild(self, entries: Iterable[Tuple[int, Any, np.ndarray]],
                version: Hashable) -> int:
        """Every pose again (index, stamp, T_map, in frame order; only the latest
        ``max_poses`` are made), as of ``version``. Returns how many were made."""
        entries = list(entries)
        if self.max_poses:
            entries = entries[-self.max_poses:]
        self._indices.clear()
        self._poses.clear()
        for index, stamp, T in entries:
            self._indices.append(int(index))
            self._poses.append(self.make_pose(stamp, T))
        self.built += len(entries)
        self.rebuilds += 1
        self.version = version
        return len(entries)

    def refresh(self, system, to_map: Callable[[np.ndarray], np.ndarray], version: Hashable,
                keyframes: int, rescaled: bool = False) -> str:
        """Bring the poses up to date with a SlamSystem (the library's): the tail that a
        local BA moves (``system.recent_trajectory(keyframes, ...)``), or everything when
        :meth:`stale` (``version``), ``rescaled`` or the system has several maps.
        ``to_map``: a library camera-to-world pose as published (axes, metric scale).
        Returns "tail" or "rebuild"."""
        limit = self.max_poses or 10 ** 9
        tail = None
        if not rescaled and not self.stale(version):
            tail = system.recent_trajectory(keyframes, limit)

        def entries(items):
            return [(i, self.stamp_of(i, t, _time_from_sec), to_map(T)) for i, t, T in items]

        if tail is None:
            self.rebuild(entries(system.trajectory()[-limit:]), version)
            return "rebuild"
        self.replace_tail(entries(tail))
        return "tail"

    def clear(self, version: Hashable = None) -> None:
        """No poses (a new SLAM system: its frames start again at 0)."""
        self._indices.clear()
        self._poses.clear()
        self._stamps.clear()
        self.version = version

    def indices(self):
        return list(self._indices)

    def poses(self):
        """The PoseStamped kept, oldest first (a new list: the caller may publish it)."""
        return list(self._poses)

    def message(self, header):
        """nav_msgs/Path of the poses kept, with ``header``."""
        from nav_msgs.msg import Path
        return Path(header=header, poses=list(self._poses))
