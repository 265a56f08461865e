"""Pinhole camera with lens distortion, loaded from a KITTI ``calib.txt`` (P0 line) or a ROS
``camera_info`` YAML as ``camera_calibration`` writes it.

Distortion models (ROS's ``distortion_model`` names, as image_geometry reads them):

- ``plumb_bob``: radial-tangential, D = k1 k2 p1 p2 k3 (4 or 5 numbers; OpenCV's default);
- ``rational_polynomial``: D = k1 k2 p1 p2 k3 k4 k5 k6 (8 numbers; OpenCV's rational model);
- ``equidistant``: the fisheye model, D = k1 k2 k3 k4 (4 numbers; ``cv2.fisheye``).

Anything else with non-zero coefficients is refused (:func:`check_distortion`): SLAM on a lens
model it does not know would give silently wrong poses. Trailing zeros past a model's count
are dropped (drivers pad D), an empty D or all zeros is no distortion whatever the name."""

import os
from typing import Any, Dict, Optional, Sequence, Tuple

import cv2
import numpy as np

from rescue_vslam.errors import InputError
from rescue_vslam.slam.geometry import project

# model -> the numbers of coefficients it takes (the first one is the full count)
DISTORTION_MODELS = {
    "plumb_bob": (5, 4),
    "rational_polynomial": (8,),
    "equidistant": (4,),
}
_COEFFICIENTS = {
    "plumb_bob": "k1 k2 p1 p2 k3",
    "rational_polynomial": "k1 k2 p1 p2 k3 k4 k5 k6",
    "equidistant": "k1 k2 k3 k4",
}
_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-9)
# a size change with the same shape (aspect ratio within this share) is taken as a rescaled image
ASPECT_TOLERANCE = 0.01


def check_distortion(model: Optional[str], coefficients: Optional[Sequence[float]],
                     where: str = "calibration") -> Tuple[str, np.ndarray]:
    """(model, coefficients) checked: the model one of :data:`DISTORTION_MODELS` (``""`` or
    None: plumb_bob, ROS's default), the count the model's (trailing zeros dropped, plumb_bob's
    4 padded to 5). An InputError, one line starting with ``where``, otherwise."""
    name = "plumb_bob" if model is None or str(model).strip() == "" else str(model).strip()
    try:
        d = np.zeros(0) if coefficients is None else \
            np.asarray([float(v) for v in coefficients], dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise InputError("%s: distortion coefficients are not numbers" % where)
    if not np.all(np.isfinite(d)):
        raise InputError("%s: distortion coefficients hold non-finite numbers" % where)
    if not np.any(d != 0):
        # no distortion at all: the name does not matter
        counts = DISTORTION_MODELS.get(name, DISTORTION_MODELS["plumb_bob"])
        return (name if name in DISTORTION_MODELS else "plumb_bob"), np.zeros(counts[0])
    if name not in DISTORTION_MODELS:
        raise InputError("%s: distortion_model '%s' is not supported (plumb_bob, "
                         "rational_polynomial, equidistant)" % (where, name))
    counts = DISTORTION_MODELS[name]
    last = int(np.flatnonzero(d)[-1]) + 1          # coefficients up to the last non-zero
    n = len(d)
    if n > counts[0]:
        if last > counts[0]:
            raise InputError("%s: distortion_model %s takes %d coefficients (%s), got %d"
                             % (where, name, counts[0], _COEFFICIENTS[name], n))
        d, n = d[:counts[0]], counts[0]
    if n not in counts:
        raise InputError("%s: distortion_model %s takes %d coefficients (%s), got %d"
                         % (where, name, counts[0], _COEFFICIENTS[name], n))
    if n < counts[0]:
        d = np.concatenate([d, np.zeros(counts[0] - n)])
    return name, d


class PinholeCamera:
    """Intrinsics ``K`` (3x3), lens distortion (``model`` and ``dist``, see the module's doc),
    image size."""

    def __init__(self, fx: float, fy: float, cx: float, cy: float,
                 width: Optional[int] = None, height: Optional[int] = None,
                 dist: Optional[np.ndarray] = None, model: Optional[str] = "plumb_bob") -> None:
        if not (fx > 0 and fy > 0):
            raise InputError("camera: focal lengths must be > 0, got fx=%r fy=%r" % (fx, fy))
        self.fx, self.fy, self.cx, self.cy = float(fx), float(fy), float(cx), float(cy)
        self.width = None if width is None else int(width)
        self.height = None if height is None else int(height)
        self.model, self.dist = check_distortion(model, dist, "camera")
        self.K4 = (self.fx, self.fy, self.cx, self.cy)
        self.K = np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])
        self.K_inv = np.linalg.inv(self.K)

    @property
    def has_distortion(self) -> bool:
        return bool(np.any(np.abs(self.dist) > 0))

    @property
    def fisheye(self) -> bool:
        return self.model == "equidistant"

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
        if not self.has_distortion or len(uv) == 0:
            return uv.copy()
        rays = self.unproject(uv)
        if self.fisheye:
            out = cv2.fisheye.distortPoints(rays[:, :2].reshape(-1, 1, 2), self.K, self.dist)
        else:
            out, _ = cv2.projectPoints(rays.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), self.K,
                                       self.dist)
        return out.reshape(-1, 2)

    def undistort(self, pixels: np.ndarray) -> np.ndarray:
        """Recorded (distorted) pixels -> ideal pixels (identity without distortion)."""
        uv = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        if not self.has_distortion or len(uv) == 0:
            return uv.copy()
        if self.fisheye:
            out = cv2.fisheye.undistortPoints(uv.reshape(-1, 1, 2), self.K, self.dist, None,
                                              self.K, criteria=_CRITERIA)
        else:
            out = cv2.undistortPointsIter(uv.reshape(-1, 1, 2), self.K, self.dist, None, self.K,
                                          _CRITERIA)
        return out.reshape(-1, 2)

    def in_image(self, uv: np.ndarray, margin: float = 0.0) -> np.ndarray:
        if self.width is None or self.height is None:
            return np.ones(len(uv), dtype=bool)
        return ((uv[:, 0] >= margin) & (uv[:, 0] < self.width - margin)
                & (uv[:, 1] >= margin) & (uv[:, 1] < self.height - margin))

    def with_size(self, width: int, height: int) -> "PinholeCamera":
        return PinholeCamera(self.fx, self.fy, self.cx, self.cy, width, height, self.dist,
                             self.model)

    def scaled_to(self, width: int, height: int) -> "PinholeCamera":
        """The same lens on images resized to ``width`` x ``height`` (the calibration's size
        known): focal lengths and principal point scaled about pixel centres, distortion
        unchanged (it acts on normalised coordinates)."""
        if self.width is None or self.height is None:
            raise ValueError("scaled_to needs the calibration's image size")
        sx, sy = float(width) / self.width, float(height) / self.height
        return PinholeCamera(self.fx * sx, self.fy * sy, (self.cx + 0.5) * sx - 0.5,
                             (self.cy + 0.5) * sy - 0.5, width, height, self.dist, self.model)

    def __repr__(self) -> str:
        return ("PinholeCamera(fx=%.3f, fy=%.3f, cx=%.3f, cy=%.3f, size=%sx%s, %s dist=%s)"
                % (self.fx, self.fy, self.cx, self.cy, self.width, self.height, self.model,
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
    dist = None
    dkey = "distortion_coefficients" if "distortion_coefficients" in data else "D"
    if dkey in data:
        dist = _matrix(data, dkey, path, 1, None)
    model = data.get("distortion_model")
    model, dist = check_distortion(None if model is None else str(model), dist,
                                   "calibration %s" % path)
    w, h = data.get("image_width"), data.get("image_height")
    for name, v in (("image_width", w), ("image_height", h)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v <= 0):
            raise InputError("calibration %s: key '%s' must be a positive integer" % (path, name))
    return PinholeCamera(K[0, 0], K[1, 1], K[0, 2], K[1, 2], w, h, dist, model)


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


def same_shape(a: Tuple[int, int], b: Tuple[int, int]) -> bool:
    """Two image sizes (width, height) of the same aspect ratio (within ASPECT_TOLERANCE)."""
    return abs(float(a[0]) * b[1] / (float(a[1]) * b[0]) - 1.0) <= ASPECT_TOLERANCE


def scale_for_size(camera: PinholeCamera, size: Tuple[int, int],
                   allow_scaling: bool = False) -> PinholeCamera:
    """The camera with the frame size filled in. A calibration for another size is an
    InputError, unless ``allow_scaling`` and the two sizes have the same aspect ratio: then the
    intrinsics are scaled to the frames (:meth:`PinholeCamera.scaled_to`; a driver's lower
    resolution mode of the same sensor). Another aspect ratio is a crop we cannot know."""
    w, h = size
    if camera.width is not None and camera.height is not None:
        if (camera.width, camera.height) == (w, h):
            return camera
        if allow_scaling and same_shape((camera.width, camera.height), (w, h)):
            return camera.scaled_to(w, h)
        raise InputError("calibration is for %dx%d images, frames are %dx%d%s"
                         % (camera.width, camera.height, w, h,
                            " (another aspect ratio: a crop, not a scaling)" if allow_scaling
                            else ""))
    return camera.with_size(w, h)
