"""Shared helpers of the rescue_vslam nodes: parameters, image <-> message conversion, and the
messages built from library results. Translation only: every algorithm lives in the ROS-free
library (``rescue_vslam``); this module knows messages, the library does not.

The nodes import it from the folder they live in (``scripts/``).
"""

import math
import sys
import threading
from collections import OrderedDict
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence

import numpy as np

import rospy
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion
from nav_msgs.msg import MapMetaData, OccupancyGrid, Path
from sensor_msgs.msg import Image
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from rescue_vslam import gridmaps
from rescue_vslam.config import KEYS as LIBRARY_KEYS
from rescue_vslam.config import load_config, package_file, read_yaml_mapping
from rescue_vslam.detection import Detection as LibDetection
from rescue_vslam.errors import InputError
from rescue_vslam.msg import (Detection, DetectionArray, Recommendation,
                              RecommendationArray)
from rescue_vslam.sectors import grid_cell, sector_label

ROS_DEFAULTS_PATH = package_file("config", "ros.yaml")
EXIT_BAD_INPUT = 2


# --------------------------------------------------------------------------- parameters

def node_defaults(section: str) -> Dict[str, Any]:
    """The defaults of one node (its section of config/ros.yaml)."""
    data = read_yaml_mapping(ROS_DEFAULTS_PATH, "ROS defaults")
    values = data.get(section)
    if not isinstance(values, dict):
        raise InputError("%s has no '%s' section" % (ROS_DEFAULTS_PATH, section))
    return dict(values)


def _type_ok(default: Any, value: Any) -> bool:
    if default is None:
        return True
    if isinstance(default, bool):
        return isinstance(value, bool)
    if isinstance(default, (int, float)):
        return (isinstance(value, (int, float)) and not isinstance(value, bool)
                and math.isfinite(value) and (isinstance(default, float) or isinstance(value, int)))
    if isinstance(default, str):
        return isinstance(value, (str, int)) and not isinstance(value, bool)
    if isinstance(default, list):
        return isinstance(value, list)
    return True


def param_name(key: str) -> str:
    return rospy.resolve_name("~" + key)


def bad_param(key: str, problem: str) -> InputError:
    return InputError("parameter %s: %s" % (param_name(key), problem))


def read_params(section: str, library_keys: Iterable[str] = ()) -> Dict[str, Any]:
    """The node's private parameters: config/ros.yaml's ``section`` as defaults, overridden by
    private ROS params of the same names (type-checked against the default). A private param
    the node does not know is an error, so a typo does not pass silently."""
    defaults = node_defaults(section)
    known = set(defaults) | set(library_keys) | {"config"}
    prefix = rospy.get_name().rstrip("/") + "/"
    for name in rospy.get_param_names():
        if name.startswith(prefix):
            key = name[len(prefix):].split("/")[0]
            if key not in known:
                raise InputError("parameter %s%s: unknown (known: %s)"
                                 % (prefix, key, ", ".join(sorted(known))))
    values = {}
    for key, default in defaults.items():
        value = rospy.get_param("~" + key, default)
        if not _type_ok(default, value):
            raise bad_param(key, "must be a %s like the default %r, got %r"
                            % (type(default).__name__, default, value))
        if isinstance(default, float) and isinstance(value, int):
            value = float(value)
        if isinstance(default, str) and isinstance(value, int):
            value = str(value)
        values[key] = value
    return values


def read_library_config(keys: Iterable[str] = LIBRARY_KEYS):
    """The library Config: config/rescue.yaml, then the YAML file in ``~config`` if set, then
    the private params named like its keys. A bad value is an InputError naming the param."""
    overrides = {}
    for key in keys:
        if rospy.has_param("~" + key):
            overrides[key] = rospy.get_param("~" + key)
    path = rospy.get_param("~config", "") or None
    try:
        return load_config(path, overrides)
    except InputError as exc:
        text = str(exc)
        for key in overrides:
            if "'%s'" % key in text:
                raise InputError("parameter %s: %s" % (param_name(key), text))
        if path is not None:
            raise InputError("parameter %s: %s" % (param_name("config"), text))
        raise


def require(condition: bool, key: str, problem: str) -> None:
    if not condition:
        raise bad_param(key, problem)


_FATAL = []


def _log_fatal_to_rosout(message: str, timeout: float = 5.0) -> None:
    """logfatal once /rosout has a subscriber (its publisher is latched, but any later message,
    e.g. a TCP warning, would replace ours), then a moment for it to go out."""
    import time
    try:
        from rospy.impl import rosout
        pub = rosout._rosout_pub
        deadline = time.time() + timeout
        while pub is not None and pub.get_num_connections() == 0 and time.time() < deadline:
            time.sleep(0.05)
    except Exception:  # best effort: stderr has the message anyway
        pass
    rospy.logfatal(message)
    time.sleep(0.3)


def fatal(message: str) -> None:
    """From a callback: log a ROS fatal error and shut the node down; it exits with status 2."""
    rospy.logfatal(message)
    _FATAL.append(message)
    rospy.signal_shutdown(message)


def run_node(main: Callable[[], None]) -> None:
    """Run a node's main; an InputError (bad parameter, file, model) is logged as a ROS fatal
    error naming what is at fault (stderr and /rosout), and the node exits with status 2 (also
    after ``fatal`` from a callback)."""
    try:
        main()
        if _FATAL:
            sys.exit(EXIT_BAD_INPUT)
    except InputError as exc:
        message = str(exc)
        if rospy.core.is_initialized():
            _log_fatal_to_rosout(message)
            rospy.signal_shutdown(message)
        else:
            sys.stderr.write("error: %s\n" % message)
            sys.stderr.flush()
        sys.exit(EXIT_BAD_INPUT)
    except rospy.ROSInterruptException:
        pass


# --------------------------------------------------------------------------- images

_CHANNELS = {"bgr8": 3, "rgb8": 3, "bgra8": 4, "rgba8": 4, "mono8": 1, "8UC1": 1, "8UC3": 3}


def image_msg(image: np.ndarray, header: Header, encoding: Optional[str] = None) -> Image:
    """sensor_msgs/Image from an 8-bit array (H x W x 3 -> bgr8, H x W -> mono8)."""
    image = np.ascontiguousarray(image, dtype=np.uint8)
    msg = Image()
    msg.header = header
    msg.height, msg.width = image.shape[:2]
    channels = 1 if image.ndim == 2 else image.shape[2]
    msg.encoding = encoding or ("mono8" if channels == 1 else "bgr8")
    msg.is_bigendian = 0
    msg.step = msg.width * channels
    msg.data = image.tobytes()
    return msg


def image_array(msg: Image) -> np.ndarray:
    """The message's pixels as an array (no copy), H x W x C or H x W for one channel."""
    channels = _CHANNELS.get(msg.encoding)
    if channels is None:
        raise ValueError("unsupported image encoding %r (8-bit bgr/rgb/mono only)" % msg.encoding)
    flat = np.frombuffer(msg.data, dtype=np.uint8)
    rows = flat.reshape(msg.height, msg.step)[:, :msg.width * channels]
    return rows.reshape(msg.height, msg.width, channels) if channels > 1 else rows


def bgr_array(msg: Image) -> np.ndarray:
    """The message as a writable BGR uint8 array (converted from rgb/mono/alpha encodings)."""
    import cv2
    image = image_array(msg)
    if msg.encoding in ("bgr8", "8UC3"):
        return image.copy()
    if msg.encoding == "rgb8":
        return cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    if msg.encoding == "bgra8":
        return cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    if msg.encoding == "rgba8":
        return cv2.cvtColor(image, cv2.COLOR_RGBA2BGR)
    return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)


def mono_array(msg: Image) -> np.ndarray:
    """The message as one channel (any non-zero channel counts for a colour mask)."""
    image = image_array(msg)
    return image if image.ndim == 2 else image.max(axis=2)


# --------------------------------------------------------------------------- detections

def detection_array_msg(header: Header, width: int, height: int,
                        detections: Sequence[LibDetection], config) -> DetectionArray:
    """DetectionArray (header = the image's) with each detection's sector and navigation cell."""
    out = DetectionArray(header=header, image_width=width, image_height=height)
    for det in detections:
        row, col = grid_cell(det.cx, det.cy, width, height, config.nav_rows, config.nav_cols)
        out.detections.append(Detection(
            label=det.label, class_id=det.class_id, confidence=det.confidence,
            x1=det.x1, y1=det.y1, x2=det.x2, y2=det.y2, cx=det.cx, cy=det.cy,
            sector=sector_label(det.cx, det.cy, width, height, config.grid_rows, config.grid_cols),
            nav_row=row, nav_col=col))
    return out


def library_detections(msg: DetectionArray) -> List[LibDetection]:
    return [LibDetection(d.class_id, d.label, d.confidence, d.x1, d.y1, d.x2, d.y2, d.cx, d.cy)
            for d in msg.detections]


def recommendation_array_msg(header: Header, result) -> RecommendationArray:
    """RecommendationArray of a FrameResult: every person, rank 1 first."""
    out = RecommendationArray(header=header)
    for rank, index in enumerate(result.ranking, start=1):
        length = result.path_lengths[index]
        row, col = result.nav_cells[index]
        out.recommendations.append(Recommendation(
            detection_index=index, rank=rank, score=result.scores[index],
            reachable=length is not None, path_length=float("nan") if length is None else length,
            pixel_distance=result.pixel_distances[index], target_row=row, target_col=col,
            sector=result.sectors[index]))
    return out


# --------------------------------------------------------------------------- grids

class GridGeometry(object):
    """Where the navigation grid is drawn: a plane ``depth`` m in front of the camera in the
    image's (optical) frame, ``resolution`` m per cell, centred on the optical axis."""

    def __init__(self, rows: int, cols: int, resolution: float, depth: float, frame_id: str = ""):
        self.rows, self.cols = rows, cols
        self.resolution, self.depth = resolution, depth
        self.frame_id = frame_id

    def header(self, image_header: Header) -> Header:
        return Header(stamp=image_header.stamp, frame_id=self.frame_id or image_header.frame_id)

    def point(self, row: float, col: float, lift: float = 0.0) -> Point:
        x, y = gridmaps.cell_position(row, col, self.rows, self.cols, self.resolution)
        return Point(x=x, y=y, z=self.depth - lift)

    def grid_msg(self, image_header: Header, data: np.ndarray, behind: float = 0.0) -> OccupancyGrid:
        """The grid ``behind`` metres beyond the plane (so two grids do not z-fight in rviz)."""
        x0, y0 = gridmaps.grid_origin(self.rows, self.cols, self.resolution)
        msg = OccupancyGrid(header=self.header(image_header))
        msg.info = MapMetaData(map_load_time=image_header.stamp, resolution=self.resolution,
                               width=self.cols, height=self.rows,
                               origin=Pose(position=Point(x=x0, y=y0, z=self.depth + behind),
                                           orientation=Quaternion(w=1.0)))
        msg.data = np.asarray(data, dtype=np.int8).tolist()
        return msg

    def path_msg(self, image_header: Header, cells: Optional[Sequence]) -> Path:
        header = self.header(image_header)
        msg = Path(header=header)
        for row, col in cells or []:
            msg.poses.append(PoseStamped(header=header, pose=Pose(
                position=self.point(row, col, lift=0.01), orientation=Quaternion(w=1.0))))
        return msg

    def markers_msg(self, image_header: Header, result, ns: str = "persons") -> MarkerArray:
        """A DELETEALL (clears the last frame's), then one text marker per person:
        '#rank sector score'."""
        header = self.header(image_header)
        out = MarkerArray()
        out.markers.append(Marker(header=header, ns=ns, action=Marker.DELETEALL))
        for rank, index in enumerate(result.ranking, start=1):
            row, col = result.nav_cells[index]
            target = rank == 1
            text = "#%d %s %.2f%s" % (rank, result.sectors[index], result.scores[index],
                                      "" if result.paths[index] is not None else " unreachable")
            out.markers.append(Marker(
                header=header, ns=ns, id=index, type=Marker.TEXT_VIEW_FACING, action=Marker.ADD,
                pose=Pose(position=self.point(row, col, lift=0.05), orientation=Quaternion(w=1.0)),
                scale=Point(x=0.0, y=0.0, z=1.6 * self.resolution), text=text,
                color=ColorRGBA(r=0.9 if target else 0.1, g=0.0 if target else 0.1,
                                b=0.0 if target else 0.5, a=1.0)))
        return out


# --------------------------------------------------------------------------- stamps

def stamp_key(header: Header) -> int:
    return header.stamp.to_nsec()


class StampMatcher(object):
    """Messages of several topics that share a header stamp (the image's), handed to a callback
    once every topic has one: a minimal exact-time synchroniser (message_filters' Python module
    is not everywhere). Older unmatched stamps are dropped; ``size`` bounds each queue."""

    def __init__(self, names: Sequence[str], callback: Callable[..., None], size: int = 30):
        self.names = list(names)
        self.callback = callback
        self.size = size
        self.queues = dict((name, OrderedDict()) for name in self.names)
        self.lock = threading.Lock()

    def add(self, name: str, key: int, msg: Any) -> None:
        with self.lock:
            queue = self.queues[name]
            queue[key] = msg
            while len(queue) > self.size:
                queue.popitem(last=False)
            if not all(key in self.queues[n] for n in self.names):
                return
            matched = [self.queues[n][key] for n in self.names]
            for n in self.names:
                q = self.queues[n]
                for old in [k for k in q if k <= key]:
                    del q[old]
        self.callback(*matched)

    def adder(self, name: str) -> Callable[[Any], None]:
        return lambda msg: self.add(name, stamp_key(msg.header), msg)


def load_yaml(path: str, what: str) -> Dict[str, Any]:
    return read_yaml_mapping(path, what)

