"""Survivors as ROS messages (docs/interfaces.md §6): ``survivors`` (rescue_vslam/SurvivorArray)
and ``survivors/markers`` (visualization_msgs/MarkerArray), and back to the rows of the
recorder's files (survivors.csv and trajectory_tum.txt, in the SLAM world's axes). The
markers' layout is plain data first (:func:`marker_layout`, one cylinder and one label per
survivor), then messages (:func:`markers_msg`)."""

from typing import Any, Callable, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np
import rospy
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from sensor_msgs.msg import PointField
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from rescue_vslam.msg import Survivor, SurvivorArray
from rescue_vslam.survivors.live import LiveSurvivor
from rescue_vslam.survivors.tracker import Survivor as LibSurvivor
from rescue_vslam.viz.labels import label_offsets
from rescue_vslam_ros import frames
from rescue_vslam_ros.frames import quaternion_between

NS_BODY = "survivors"
NS_LABEL = "survivor_labels"
STILL_RGBA = (1.0, 0.45, 0.0, 0.9)      # orange: a person who stays where they are
MOVING_RGBA = (0.2, 0.6, 1.0, 0.9)      # light blue: a person walking
LABEL_RGBA = (1.0, 1.0, 1.0, 1.0)


class MarkerSpec(NamedTuple):
    """One marker as plain data: ``kind`` "cylinder" or "text", namespace, id (the
    survivor's), centre (x, y, z), orientation (x, y, z, w), scale (x, y, z), rgba, text."""
    kind: str
    ns: str
    id: int
    position: Tuple[float, float, float]
    orientation: Tuple[float, float, float, float]
    scale: Tuple[float, float, float]
    rgba: Tuple[float, float, float, float]
    text: str = ""


def label(survivor) -> str:
    """The survivor's label: "S<id> <best confidence>" (and "moving")."""
    return "S%d %.2f%s" % (survivor.id, survivor.best_confidence,
                           " moving" if survivor.moving else "")


LABEL_CHAR_WIDTH = 0.6   # an rviz text character's width, as a share of the text height


def marker_layout(survivors: Sequence, up: Optional[Sequence[float]] = None,
                  height: float = 1.7, radius: float = 0.25) -> List[MarkerSpec]:
    """Per survivor (anything with id, position, best_confidence, moving): a cylinder
    ``height`` tall and ``radius`` wide standing on its foot point along ``up`` (the ground
    plane's normal; default the map's z), orange when still, blue when moving, and above it
    a text label "S<id> <confidence>", beside the cylinder (first choice: the map's +y side,
    up in rviz's top view) where, seen from above, it covers no other cylinder and no label
    already placed (:func:`rescue_vslam.viz.labels.label_offsets`). Marker ids are the
    survivors' ids, so each keeps its markers."""
    u = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    q = quaternion_between([0.0, 0.0, 1.0], u)
    # the label beside the cylinder too (towards the map's +y, on the ground), so that a top
    # view shows both; rviz's top view (angle 0) has +y up and draws text along +x
    side = np.array([0.0, 1.0, 0.0]) - u[1] * u
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-6 else np.array([1.0, 0, 0])
    along = np.cross(side, u)
    text_h = 0.3 * height
    feet = [np.asarray(s.position, dtype=np.float64).reshape(3) for s in survivors]
    offsets = label_offsets([(float(f @ along), float(f @ side)) for f in feet],
                            [len(label(s)) * LABEL_CHAR_WIDTH * text_h for s in survivors],
                            text_h, radius, radius + 0.15 * height)
    out = []
    for s, foot, (dx, dy) in zip(survivors, feet, offsets):
        centre = foot + 0.5 * height * u
        top = foot + 1.25 * height * u + dx * along + dy * side
        rgba = MOVING_RGBA if s.moving else STILL_RGBA
        out.append(MarkerSpec("cylinder", NS_BODY, int(s.id), tuple(float(v) for v in centre),
                              q, (2 * radius, 2 * radius, height), rgba))
        out.append(MarkerSpec("text", NS_LABEL, int(s.id), tuple(float(v) for v in top),
                              (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, text_h), LABEL_RGBA,
                              label(s)))
    return out


def markers_msg(header: Header, specs: Sequence[MarkerSpec]) -> MarkerArray:
    """A DELETEALL (so survivors no longer published vanish), then the markers."""
    out = MarkerArray()
    out.markers.append(Marker(header=header, ns=NS_BODY, action=Marker.DELETEALL))
    for m in specs:
        out.markers.append(Marker(
            header=header, ns=m.ns, id=m.id, action=Marker.ADD,
            type=Marker.CYLINDER if m.kind == "cylinder" else Marker.TEXT_VIEW_FACING,
            pose=Pose(position=Point(*m.position), orientation=Quaternion(*m.orientation)),
            scale=Vector3(*m.scale), color=ColorRGBA(*m.rgba), text=m.text))
    return out


def survivor_array_msg(header: Header, survivors: Sequence[LiveSurvivor]) -> SurvivorArray:
    """SurvivorArray of the library's live survivors (positions in the header's frame; their
    first and last keys are the stamps, in ns, of the images they were seen in)."""
    out = SurvivorArray(header=header)
    for s in survivors:
        x, y, z = [float(v) for v in np.asarray(s.position, dtype=np.float64).reshape(3)]
        out.survivors.append(Survivor(
            id=int(s.id), position=Point(x=x, y=y, z=z),
            first_seen=rospy.Time(nsecs=int(s.first_key)),
            last_seen=rospy.Time(nsecs=int(s.last_key)),
            frames_seen=int(s.frames_seen), best_confidence=float(s.best_confidence),
            moving=bool(s.moving)))
    return out


def cloud_xyz(msg) -> np.ndarray:
    """(N, 3) float64 points of a PointCloud2 with float32 fields x, y, z (NaNs dropped)."""
    offsets = {f.name: (f.offset, f.datatype) for f in msg.fields}
    n = int(msg.width) * int(msg.height)
    if n == 0:
        return np.zeros((0, 3))
    if all(offsets.get(c, (None, None))[1] == PointField.FLOAT32 for c in "xyz") \
            and not msg.is_bigendian:
        raw = np.frombuffer(msg.data, dtype=np.uint8)
        rows = raw[:n * msg.point_step].reshape(n, msg.point_step)
        P = np.stack([rows[:, offsets[c][0]:offsets[c][0] + 4].copy().view("<f4")[:, 0]
                      for c in "xyz"], axis=1).astype(np.float64)
    else:
        from sensor_msgs import point_cloud2
        P = np.array(list(point_cloud2.read_points(msg, ("x", "y", "z"))),
                     dtype=np.float64).reshape(-1, 3)
    return P[np.all(np.isfinite(P), axis=1)]


def pose_matrix(pose: Pose) -> np.ndarray:
    """The 4x4 of a geometry_msgs/Pose."""
    p, q = pose.position, pose.orientation
    return frames.pose_matrix((p.x, p.y, p.z), (q.x, q.y, q.z, q.w))


def survivor_rows(msg: SurvivorArray, frame_index: Callable[[Any], int]) -> List[LibSurvivor]:
    """survivors.csv's rows of a SurvivorArray in ``map``: positions turned back to the SLAM
    world's axes (the trajectory's: x right, y down, z forward), the first and last sightings
    as frame indices (``frame_index(stamp)``)."""
    out = []
    for s in msg.survivors:
        p = frames.points_from_map(np.array([s.position.x, s.position.y, s.position.z]))
        out.append(LibSurvivor(int(s.id), p, frame_index(s.first_seen),
                               frame_index(s.last_seen), int(s.frames_seen),
                               float(s.best_confidence), bool(s.moving)))
    return out


class PathHistory:
    """The whole trajectory from a bounded ``slam/path`` (slam_node keeps its latest
    ``path_length`` poses): the poses that fall off the front of one message for the next are
    kept here, as they were last published, so a long run's trajectory file loses nothing."""

    def __init__(self) -> None:
        self.older = []          # type: List[Any]  # PoseStamped no longer in the latest path
        self.latest = None       # type: Any

    def add(self, msg) -> None:
        prev = self.latest
        self.latest = msg
        if prev is None or not prev.poses:
            return
        # what the new message no longer holds: all of the last one after a reset (an empty
        # path, or a new map's path that starts later)
        first = msg.poses[0].header.stamp.to_nsec() if msg.poses else float("inf")
        after = self.older[-1].header.stamp.to_nsec() if self.older else -1
        for pose in prev.poses:
            stamp = pose.header.stamp.to_nsec()
            if stamp >= first:
                break
            if stamp > after:
                self.older.append(pose)

    def poses(self) -> List[Any]:
        return list(self.older) + (list(self.latest.poses) if self.latest is not None else [])


def trajectory_rows(path, frame_index: Callable[[Any], int], fps: float
                    ) -> List[Tuple[int, float, np.ndarray]]:
    """(frame index, timestamp = index / fps, camera-to-world 4x4 in the SLAM world's axes) of
    each pose of a nav_msgs/Path in ``map`` (as ``tum_text`` takes them)."""
    out = []
    for pose in (path.poses() if isinstance(path, PathHistory) else path.poses):
        T = frames.pose_from_map(pose_matrix(pose.pose))
        index = frame_index(pose.header.stamp)
        out.append((index, index / float(fps), T))
    return out
