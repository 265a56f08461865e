"""Pinhole camera with radial-tangential (plumb bob) distortion, loaded from a KITTI
``calib.txt`` (P0 line) or a ROS ``camera_info`` YAML as ``camera_calibration`` writes it."""

import os
from typing import Any, Dict, Optional, Tuple

import cv2
import numpy as np

from rescue_vslam.errors import InputError
from rescue_vslam.slam.geometry import project


class PinholeCamera:
    """Intrinsics ``K`` (3x3), distortion ``dist`` (OpenCV order k1 k2 p1 p2 [k3]), image size."""

    def __init__(self, fx: float, fy: float, cx: float, cy: float,
                 width: Optional[int] = None, height: Optional[int] = None,
                 dist: Optional[np.ndarray] = None) -> None:
        if not (fx > 0 and fy > 0):
            raise InputError("camera: focal lengths must be > 0, got fx=%r fy=%r" % (fx, fy))
        self.fx, self.fy, self.cx, self.cy = float(fx), float(fy), float(cx), float(cy)
        self.width = None if width is None else int(width)
        self.height = None if height is None else int(height)
        d = np.zeros(5) if dist is None else np.asarray(dist, dtype=np.float64).ravel()
        self.dist = d
        self.K4 = (self.fx, self.fy, self.cx, self.cy)
        self.K = np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])
        self.K_inv = np.linalg.inv(self.K)

    @property
    def has_distortion(self) -> bool:
        return bool(np.any(np.abs(self.dist) > 0))

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """(N, 3) points in the camera frame -> (N, 2) ideal (undistorted) pixels
        (:func:`geometry.project`, every depth divided as it is)."""
        return project(np.asarray(points_cam, dtype=np.float64), self.K4, min_depth=None)[0]

    def unproject(self, pixels: np.ndarray, depth: Optional[np.ndarray] = None) -> np.ndarray:
        """(N, 2) ideal pixels (and depths, default 1) -> (N, 3) points in the camera frame."""
        uv = np.asarray(pixels, dtype=np.float64)
        x = (uv[:, 0] - self.cx) / self.fx
        y = (uv[:, 1] - self.cy) / self.fy
        rays = np.stack([x, y, np.ones_like(x)], axis=1)
        if depth is not None:
            rays = rays * np.asarray(depth, dtype=np.float64).reshape(-1, 1)
        return rays

    def distort(self, pixels: np.ndarray) -> np.ndarray:
        """Ideal pixels -> pixels as the real (distorting) lens records them."""
        uv = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        if not self.has_distortion:
            return uv.copy()
        rays = self.unproject(uv)
        out, _ = cv2.projectPoints(rays.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), self.K,
                                   self.dist)
        return out.reshape(-1, 2)

    def undistort(self, pixels: np.ndarray) -> np.ndarray:
        """Recorded (distorted) pixels -> ideal pixels (identity without distortion)."""
        uv = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        if not self.has_distortion or len(uv) == 0:
            return uv.copy()
        out = cv2.undistortPointsIter(uv.reshape(-1, 1, 2), self.K, self.dist, None, self.K,
                                      (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-9))
        return out.reshape(-1, 2)

    def in_image(self, uv: np.ndarray, margin: float = 0.0) -> np.ndarray:
        if self.width is None or self.height is None:
            return np.ones(len(uv), dtype=bool)
        return ((uv[:, 0] >= margin) & (uv[:, 0] < self.width - margin)
                & (uv[:, 1] >= margin) & (uv[:, 1] < self.height - margin))

    def with_size(self, width: int, height: int) -> "PinholeCamera":
        return PinholeCamera(self.fx, self.fy, self.cx, self.cy, width, height, self.dist)

    def __repr__(self) -> str:
        return ("PinholeCamera(fx=%.3f, fy=%.3f, cx=%.3f, cy=%.3f, size=%sx%s, dist=%s)"
                % (self.fx, self.fy, self.cx, self.cy, self.width, self.height,
                   np.array2string(self.dist, precision=4)))


def _numbers(text: str, path: str, what: str) -> np.ndarray:
    try:
        return np.array([float(v) for v in text.split()], dtype=np.float64)
    except ValueError:
        raise InputError("calibration %s: %s is not a list of numbers" % (path, what))


def _load_kitti(path: str, text: str) -> PinholeCamera:
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    p0 = None
    for ln in lines:
        if ln.startswith("P0:"):
            p0 = _numbers(ln[3:], path, "the P0 line")
            break
    if p0 is None:
        if any(":" in ln for ln in lines):
            raise InputError("calibration %s: no P0 line" % path)
        p0 = _numbers(lines[0], path, "the first line") if lines else np.zeros(0)
    if p0.size != 12 or not np.all(np.isfinite(p0)):
        raise InputError("calibration %s: P0 must hold 12 numbers, got %d" % (path, p0.size))
    P = p0.reshape(3, 4)
    return PinholeCamera(P[0, 0], P[1, 1], P[0, 2], P[1, 2])


def _matrix(data: Dict[str, Any], key: str, path: str, rows: int, cols: Optional[int]) -> np.ndarray:
    block = data.get(key)
    values = block.get("data") if isinstance(block, dict) else block
    if not isinstance(values, (list, tuple)):
        raise InputError("calibration %s: key '%s' missing or without 'data'" % (path, key))
    try:
        arr = np.array([float(v) for v in values], dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError("calibration %s: key '%s' holds non-numbers" % (path, key))
    if cols is not None and arr.size != rows * cols:
        raise InputError("calibration %s: key '%s' must hold %d numbers, got %d"
                         % (path, key, rows * cols, arr.size))
    if not np.all(np.isfinite(arr)):
        raise InputError("calibration %s: key '%s' holds non-finite numbers" % (path, key))
    return arr


def _load_camera_info(path: str) -> PinholeCamera:
    from rescue_vslam.params.loader import read_yaml_mapping
    data = read_yaml_mapping(path, "calibration")
    if "camera_matrix" not in data and "K" not in data:
        raise InputError("calibration %s: neither 'camera_matrix' nor 'K' (not a camera_info YAML)"
                         % path)
    key = "camera_matrix" if "camera_matrix" in data else "K"
    K = _matrix(data, key, path, 3, 3).reshape(3, 3)
    dist = np.zeros(5)
    dkey = "distortion_coefficients" if "distortion_coefficients" in data else "D"
    if dkey in data:
        dist = _matrix(data, dkey, path, 1, None)
        model = str(data.get("distortion_model", "plumb_bob"))
        if model not in ("plumb_bob", "rational_polynomial") and np.any(dist != 0):
            raise InputError("calibration %s: distortion_model '%s' not supported (plumb_bob)"
                             % (path, model))
    w, h = data.get("image_width"), data.get("image_height")
    for name, v in (("image_width", w), ("image_height", h)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v <= 0):
            raise InputError("calibration %s: key '%s' must be a positive integer" % (path, name))
    return PinholeCamera(K[0, 0], K[1, 1], K[0, 2], K[1, 2], w, h, dist)


def load_calibration(path: str) -> PinholeCamera:
    """A camera from a KITTI ``calib.txt`` or a ROS ``camera_info`` YAML; InputError if bad."""
    if not os.path.isfile(path):
        raise InputError("calibration file not found: %s" % path)
    try:
        with open(path, "r") as handle:
            text = handle.read()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("calibration file unreadable: %s (%s)" % (path, exc))
    if not text.strip():
        raise InputError("calibration file is empty: %s" % path)
    ext = os.path.splitext(path)[1].lower()
    looks_yaml = ext in (".yaml", ".yml") or "camera_matrix" in text
    return _load_camera_info(path) if looks_yaml else _load_kitti(path, text)


def scale_for_size(camera: PinholeCamera, size: Tuple[int, int]) -> PinholeCamera:
    """The camera with the frame size filled in; InputError if the calibration says otherwise."""
    w, h = size
    if camera.width is not None and camera.height is not None:
        if (camera.width, camera.height) != (w, h):
            raise InputError("calibration is for %dx%d images, frames are %dx%d"
                             % (camera.width, camera.height, w, h))
        return camera
    return camera.with_size(w, h)
