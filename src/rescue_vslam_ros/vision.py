"""vision_msgs, optional: ``detections/vision`` (vision_msgs/Detection2DArray) out of
detector_node and into planner_node / survivor_node (``~input: vision``), so detectnet,
ultralytics_ros or a tracker can feed the planner and anyone can read our detections.

vision_msgs is not in Debian 12: ./rescue setup builds ../shared/third_party/vision_msgs in the
workspace where the system lacks it (on Noetic: rosdep key ``vision_msgs``). With neither, the
nodes run without it and say so once (:func:`load`); only ``~input: vision`` needs it.
"""

import importlib
import math
from typing import Any, Callable, Optional, Tuple

OFF = ("vision_msgs is not installed (neither the system's nor the workspace's): "
       "detections/vision is off")

_said = set()


def load(say: Optional[Callable[[str], None]] = None, who: str = ""):
    """The ``vision_msgs.msg`` module, or None when it cannot be imported; then ``say`` (e.g.
    rospy.logwarn) is told :data:`OFF` once per ``who``."""
    try:
        return importlib.import_module("vision_msgs.msg")
    except ImportError:
        if say is not None and who not in _said:
            _said.add(who)
            say("%s: %s" % (who, OFF) if who else OFF)
        return None


def hypothesis_id_score(hyp: Any) -> Tuple[Optional[int], float]:
    """(class id, score) of an ObjectHypothesisWithPose: vision_msgs 0.0.x (Noetic: ``id``
    int64, ``score``) or 2.x/3.x (``hypothesis.class_id`` a string, ``hypothesis.score``);
    id None when it is not an integer."""
    inner = getattr(hyp, "hypothesis", None)
    if inner is not None:
        raw, score = getattr(inner, "class_id", None), getattr(inner, "score", 0.0)
    else:
        raw, score = getattr(hyp, "id", None), getattr(hyp, "score", 0.0)
    try:
        return int(raw), float(score)
    except (TypeError, ValueError):
        return None, float(score)


def box_corners(cx: float, cy: float, size_x: float, size_y: float,
                theta: float = 0.0) -> Tuple[float, float, float, float]:
    """x1, y1, x2, y2 of the axis-aligned box around a BoundingBox2D (centre, size, rotation
    ``theta`` in radians)."""
    c, s = abs(math.cos(theta)), abs(math.sin(theta))
    half_w = (c * size_x + s * size_y) / 2.0
    half_h = (s * size_x + c * size_y) / 2.0
    return cx - half_w, cy - half_h, cx + half_w, cy + half_h


class VisionInput(object):
    """``~input: vision``: subscribes ``detections/vision`` (vision_msgs/Detection2DArray) and
    ``camera/camera_info`` (for the image size, which vision_msgs does not carry unless a
    detection holds its source image) and hands ``callback`` each message as our
    DetectionArray (rescue_vslam_ros.conversions.detections_from_vision: min_conf, classes,
    sectors and cells as for our detector). Raises the node's parameter error for
    ``input`` when vision_msgs is not installed."""

    def __init__(self, config, callback: Callable[[Any], None], who: str,
                 queue_size: int = 5) -> None:
        import rospy
        from sensor_msgs.msg import CameraInfo
        from rescue_vslam_ros import params as ros_params
        module = load()
        if module is None:
            raise ros_params.bad_param("input", "vision needs vision_msgs, which is not "
                                       "installed (./rescue setup builds it in the workspace)")
        self.config = config
        self.callback = callback
        self.who = who
        self.size = None          # (width, height) from camera/camera_info
        self.info_sub = rospy.Subscriber("camera/camera_info", CameraInfo, self.on_info,
                                         queue_size=1)
        self.sub = rospy.Subscriber("detections/vision", module.Detection2DArray,
                                    self.on_detections, queue_size=queue_size,
                                    tcp_nodelay=True)

    def on_info(self, info) -> None:
        if info.width > 0 and info.height > 0:
            self.size = (int(info.width), int(info.height))

    def on_detections(self, msg) -> None:
        import rospy
        from rescue_vslam_ros.conversions import detections_from_vision, vision_image_size
        size = vision_image_size(msg) or self.size
        if size is None:
            rospy.logwarn_throttle(5.0, "%s: detections/vision dropped: no image size yet "
                                   "(no camera/camera_info, no source_img)" % self.who)
            return
        self.callback(detections_from_vision(msg, size[0], size[1], self.config))
