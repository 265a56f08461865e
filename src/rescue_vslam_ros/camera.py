"""camera_node's logic, testable without a camera or a ROS master:

- :class:`ReopeningDevice` (from :mod:`rescue_vslam.io.device`, shared with the CLI): frames
  of a V4L2 device that survive an unplug, reopened with back-off.
- :class:`CameraInfoFollower`: the CameraInfo for each frame's size. Uncalibrated: K all zeros
  at the frame's size. Calibrated: as calibrated; frames of another size with the same aspect
  ratio (a driver's other mode, a resized stream) get K and P scaled to them, as
  image_proc's resize does; another aspect ratio (a crop) cannot be derived from the
  calibration and is an InputError. :meth:`CameraInfoFollower.replace` puts a new
  calibration in use at once (the set_camera_info service).
- camera_info_manager's small parts (Debian has no python3-camera-info-manager):
  :func:`url_path` resolves ``file://`` and ``package://`` URLs, :func:`camera_info_yaml`
  writes a calibration in camera_calibration's YAML, :func:`check_camera_info` says what is
  wrong with one sent to set_camera_info.
"""

import math
import os
import threading
from typing import Any, Callable, Optional, Tuple

import numpy as np

from rescue_vslam.errors import InputError
from rescue_vslam.io.device import POLL_S, ReopeningDevice, interruptible_wait  # noqa: F401

ASPECT_TOLERANCE = 0.01      # relative: 1280x720 -> 640x360 scales, 640x480 -> 640x360 does not


class CameraInfoFollower(object):
    """The CameraInfo to publish with each frame (see the module's text). ``info`` is the
    calibration's message (None: uncalibrated); its width/height 0 means "the first frame's
    size". :meth:`for_frame` returns a message (shared per size; set its header)."""

    def __init__(self, info: Any = None, frame_id: str = "") -> None:
        from sensor_msgs.msg import CameraInfo
        self.calibrated = info is not None
        self.base = info if info is not None else CameraInfo()
        self.base.header.frame_id = self.base.header.frame_id or frame_id
        self.cache = {}           # (width, height) -> CameraInfo
        self.notes = []           # what was said about scaled sizes (one per size)
        self.lock = threading.Lock()
        self.last_size = None     # the latest frame's (width, height)

    def for_frame(self, width: int, height: int) -> Any:
        size = (int(width), int(height))
        self.last_size = size
        with self.lock:
            msg = self.cache.get(size)
            if msg is None:
                msg = self._make(*size)
                self.cache[size] = msg
            return msg

    def replace(self, info: Any) -> None:
        """A new calibration (a copy of ``info``), used from the next frame on."""
        import copy
        info = copy.deepcopy(info)
        info.header.frame_id = info.header.frame_id or self.base.header.frame_id
        with self.lock:
            self.base, self.calibrated, self.cache = info, True, {}

    def _make(self, width: int, height: int) -> Any:
        import copy
        base = self.base
        if not self.calibrated or not base.width or not base.height:
            if not base.width or not base.height:
                base.width, base.height = width, height   # uncalibrated, or the first size
            if not self.calibrated:
                msg = copy.deepcopy(base)
                msg.width, msg.height = width, height
                return msg
        if (width, height) == (base.width, base.height):
            return base
        sx, sy = scale_factors(base.width, base.height, width, height)
        msg = copy.deepcopy(base)
        msg.width, msg.height = width, height
        K = list(msg.K)
        K[0], K[1], K[2] = K[0] * sx, K[1] * sx, K[2] * sx
        K[4], K[5] = K[4] * sy, K[5] * sy
        msg.K = K
        P = list(msg.P)
        P[0], P[1], P[2], P[3] = P[0] * sx, P[1] * sx, P[2] * sx, P[3] * sx
        P[5], P[6], P[7] = P[5] * sy, P[6] * sy, P[7] * sy
        msg.P = P
        msg.roi.x_offset, msg.roi.y_offset = 0, 0
        msg.roi.width, msg.roi.height = 0, 0
        self.notes.append("frames are %dx%d, the calibration is for %dx%d: camera_info scaled "
                          "by %.4g x %.4g" % (width, height, base.width, base.height, sx, sy))
        return msg


def scale_factors(width0: int, height0: int, width: int, height: int) -> Tuple[float, float]:
    """(sx, sy) from a calibration of width0 x height0 to frames of width x height, when the
    aspect ratios agree (within ASPECT_TOLERANCE); else an InputError naming camera_info."""
    sx, sy = width / float(width0), height / float(height0)
    if abs(sx - sy) > ASPECT_TOLERANCE * max(sx, sy):
        raise InputError("camera_info: frames are %dx%d but the calibration is for %dx%d, "
                         "another aspect ratio (a crop, not a scaling): calibrate this size "
                         "(camera_calibration) and set camera_info to it"
                         % (width, height, width0, height0))
    return sx, sy


# camera_info_manager's small parts ----------------------------------------------------------

def url_path(url: str, find_package: Optional[Callable[[str], str]] = None) -> str:
    """The file of a camera_info URL: ``file:///abs/path.yaml`` or
    ``package://pkg/rel/path.yaml`` (``find_package``: the package's folder, rospkg's by
    default); anything else is an InputError."""
    if url.startswith("file://"):
        path = url[len("file://"):]
        if not path.startswith("/"):
            raise InputError("camera_info_url %s: a file:// URL needs an absolute path "
                             "(file:///...)" % url)
        return os.path.expandvars(path)
    if url.startswith("package://"):
        rest = url[len("package://"):]
        package, _, rel = rest.partition("/")
        if not package or not rel:
            raise InputError("camera_info_url %s: package://PACKAGE/PATH expected" % url)
        if find_package is None:
            import rospkg
            find_package = rospkg.RosPack().get_path
        try:
            return os.path.join(find_package(package), rel)
        except Exception as exc:  # rospkg.ResourceNotFound
            raise InputError("camera_info_url %s: package %s not found (%s)"
                             % (url, package, exc))
    raise InputError("camera_info_url %r: only file:// and package:// URLs are supported" % url)


def check_camera_info(info: Any) -> Optional[str]:
    """What makes ``info`` unusable as a calibration (None: nothing)."""
    if not info.width or not info.height:
        return "width and height must be set"
    for name, size in (("K", 9), ("R", 9), ("P", 12)):
        values = list(getattr(info, name))
        if len(values) != size or not all(math.isfinite(float(v)) for v in values):
            return "%s must be %d finite numbers" % (name, size)
    if not all(math.isfinite(float(v)) for v in info.D):
        return "D must be finite numbers"
    K = list(info.K)
    if K[0] <= 0 or K[4] <= 0:
        return "K's focal lengths must be positive, got fx=%r fy=%r" % (K[0], K[4])
    return None


def camera_info_yaml(info: Any, camera_name: str = "camera") -> str:
    """``info`` as camera_calibration writes it (what camera_node's camera_info reads)."""
    import yaml

    def matrix(rows: int, cols: int, values) -> dict:
        return {"rows": rows, "cols": cols, "data": [float(v) for v in values]}

    data = {
        "image_width": int(info.width), "image_height": int(info.height),
        "camera_name": camera_name,
        "camera_matrix": matrix(3, 3, info.K),
        "distortion_model": info.distortion_model or "plumb_bob",
        "distortion_coefficients": matrix(1, len(info.D), info.D),
        "rectification_matrix": matrix(3, 3, info.R),
        "projection_matrix": matrix(3, 4, info.P),
    }
    return yaml.safe_dump(data, default_flow_style=None, sort_keys=False)
