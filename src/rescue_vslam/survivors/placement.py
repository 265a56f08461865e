"""A person detection placed in the SLAM world at its foot point (docs/interfaces.md §6).

First choice, method ``"ground"``: the ray from the camera through the bottom centre of the
box (undistorted) meets the ground plane; valid only when the feet are in the picture (the
box's bottom is more than ``edge_margin`` pixels above the image's bottom edge), the point is
in front of the camera and within ``max_range``. Where that fails (feet cut off, no plane, a
ray that misses the ground), method ``"map_points"``: the depth of the map points whose
projections fall inside the box (the median depth of the nearest cluster of at least
``min_points``) puts the box's bottom-centre ray (feet visible) or centre ray (feet cut off)
at that depth, dropped onto the plane when there is one. Else None.

Each placement also says how uncertain it is: ``sigma`` (map units, 1 sigma), from how far
the foot point moves when the box's bottom centre moves by ``pixel_sigma`` pixels (the error
grows with the square of the range on the ground), or from the spread of the cluster's
depths (at least ``depth_sigma_rel`` of the depth).

Boxes are (x1, y1, x2, y2[, confidence]) in the pixels of the image the detector saw; with
``dist`` they are undistorted first, by the lens model ``dist_model`` (ROS's names, as
:mod:`rescue_vslam.slam.camera` reads them: ``plumb_bob`` k1 k2 p1 p2 [k3], the default;
``rational_polynomial``; ``equidistant``, the fisheye k1..k4). Poses: ``T_wc`` camera-to-world.
"""

from typing import NamedTuple, Optional, Sequence, Tuple

import numpy as np

from rescue_vslam.survivors.ground import GroundPlane

GROUND = "ground"
MAP_POINTS = "map_points"


class Placement(NamedTuple):
    """Where a person stands: ``position`` (3,) in the world, the ``method`` that placed it
    (``"ground"`` or ``"map_points"``), ``range`` (distance from the camera centre, map units),
    ``camera_point`` (3,), the same point in the camera frame, and ``sigma``, its error scale
    (map units, 1 sigma)."""
    position: np.ndarray
    method: str
    range: float
    camera_point: np.ndarray
    sigma: float = 0.0


def _undistort(pixels: np.ndarray, K: np.ndarray, dist, model: Optional[str] = "plumb_bob"
               ) -> np.ndarray:
    uv = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    if dist is None or not np.any(np.abs(np.asarray(dist, dtype=np.float64)) > 0):
        return uv
    from rescue_vslam.slam.camera import PinholeCamera
    K = np.asarray(K, dtype=np.float64)
    lens = PinholeCamera(K[0, 0], K[1, 1], K[0, 2], K[1, 2], dist=np.asarray(dist, np.float64),
                         model=model)
    return lens.undistort(uv)


def _ray(K: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """The camera-frame ray (z = 1) through an ideal pixel."""
    return np.linalg.solve(K, np.array([uv[0], uv[1], 1.0]))


def feet_visible(box: Sequence[float], image_height: Optional[int],
                 edge_margin: float = 4.0) -> bool:
    """Whether the box's bottom is above the image's bottom edge by more than the margin
    (unknown image height: assumed visible)."""
    if image_height is None:
        return True
    return float(box[3]) < float(image_height) - 1.0 - float(edge_margin)


def _default_range(plane: Optional[GroundPlane], centre: np.ndarray,
                   max_range: Optional[float], range_heights: float) -> float:
    if max_range is not None:
        return float(max_range)
    if plane is not None:
        h = plane.height(centre)
        if h > 0:
            return range_heights * h
    return np.inf


def ground_point(uv: Sequence[float], K: np.ndarray, T_wc: np.ndarray, plane: GroundPlane,
                 max_range: float = np.inf) -> Optional[Tuple[np.ndarray, float]]:
    """The world point where the ray through the ideal pixel ``uv`` meets ``plane``, and its
    range; None when the ray does not meet the ground in front of the camera within range."""
    T = np.asarray(T_wc, dtype=np.float64)
    R, c = T[:3, :3], T[:3, 3]
    d = R @ _ray(np.asarray(K, dtype=np.float64), np.asarray(uv, dtype=np.float64))
    h = plane.height(c)
    rate = float(plane.normal @ d)          # height change per unit of camera depth
    if not h > 0 or not rate < 0:
        return None
    t = h / -rate                           # the camera depth (z) of the hit: > 0, in front
    p = c + t * d
    rng = float(np.linalg.norm(p - c))
    if not rng <= max_range:
        return None
    return p, rng


def map_points_depth(box_ideal: Sequence[float], K: np.ndarray, T_wc: np.ndarray,
                     map_points: np.ndarray, min_points: int = 5, gap_rel: float = 0.15,
                     min_depth: float = 1e-6) -> Optional[float]:
    """The median camera depth (z) of the nearest cluster of at least ``min_points`` map
    points whose projections fall inside the (ideal-pixel) box; clusters split where the
    sorted depths jump by more than ``gap_rel`` x depth. None when no cluster is big enough."""
    got = _cluster_depth(box_ideal, K, T_wc, map_points, min_points, gap_rel, min_depth)
    return None if got is None else got[0]


def _cluster_depth(box_ideal, K, T_wc, map_points, min_points, gap_rel, min_depth
                   ) -> Optional[Tuple[float, float]]:
    """(median depth, robust spread 1.4826 x MAD) of the nearest big enough cluster."""
    P = np.asarray(map_points, dtype=np.float64).reshape(-1, 3)
    if len(P) < min_points:
        return None
    T = np.asarray(T_wc, dtype=np.float64)
    R, c = T[:3, :3], T[:3, 3]
    pc = (P - c) @ R                        # world -> camera: R^T (p - c)
    z = pc[:, 2]
    front = z > min_depth
    if np.count_nonzero(front) < min_points:
        return None
    pc, z = pc[front], z[front]
    Kf = np.asarray(K, dtype=np.float64)
    u = Kf[0, 0] * pc[:, 0] / z + Kf[0, 1] * pc[:, 1] / z + Kf[0, 2]
    v = Kf[1, 1] * pc[:, 1] / z + Kf[1, 2]
    x1, y1, x2, y2 = [float(b) for b in box_ideal[:4]]
    inside = (u >= x1) & (u <= x2) & (v >= y1) & (v <= y2)
    zs = np.sort(z[inside])
    if len(zs) < min_points:
        return None
    breaks = np.nonzero(np.diff(zs) > gap_rel * zs[:-1])[0] + 1
    for part in np.split(zs, breaks):
        if len(part) >= min_points:
            med = float(np.median(part))
            return med, 1.4826 * float(np.median(np.abs(part - med)))
    return None


def place_person(box: Sequence[float], K: np.ndarray, T_wc: np.ndarray,
                 plane: Optional[GroundPlane] = None, map_points: Optional[np.ndarray] = None,
                 image_size: Optional[Tuple[int, int]] = None, dist=None,
                 dist_model: Optional[str] = "plumb_bob", edge_margin: float = 4.0, max_range: Optional[float] = None,
                 range_heights: float = 25.0, min_points: int = 5, gap_rel: float = 0.15,
                 pixel_sigma: float = 2.0, depth_sigma_rel: float = 0.05
                 ) -> Optional[Placement]:
    """A person's foot point in the world (see the module's doc), or None.

    ``image_size`` = (width, height) of the image (None: the feet are taken as visible);
    ``max_range`` in map units, default ``range_heights`` x the camera's height above the
    plane (no limit without a plane).
    """
    K = np.asarray(K, dtype=np.float64)
    T = np.asarray(T_wc, dtype=np.float64)
    R, c = T[:3, :3], T[:3, 3]
    x1, y1, x2, y2 = [float(b) for b in box[:4]]
    corners = _undistort(np.array([[x1, y1], [x2, y1], [x1, y2], [x2, y2],
                                   [0.5 * (x1 + x2), y2], [0.5 * (x1 + x2), 0.5 * (y1 + y2)]]),
                         K, dist, dist_model)
    bottom, centre = corners[4], corners[5]
    limit = _default_range(plane, c, max_range, range_heights)
    visible = feet_visible(box, None if image_size is None else image_size[1], edge_margin)
    if plane is not None and visible:
        hit = ground_point(bottom, K, T, plane, limit)
        if hit is not None:
            p, rng = hit
            return Placement(p, GROUND, rng, R.T @ (p - c),
                             _ground_sigma(bottom, K, T, plane, p, pixel_sigma))
    if map_points is None:
        return None
    box_ideal = (corners[:4, 0].min(), corners[:4, 1].min(),
                 corners[:4, 0].max(), corners[:4, 1].max())
    got = _cluster_depth(box_ideal, K, T, map_points, min_points, gap_rel, 1e-6)
    if got is None:
        return None
    z, spread = got
    ray = _ray(K, bottom if visible else centre)
    p = c + R @ (z * ray)
    if plane is not None:
        p = plane.project(p)
    rng = float(np.linalg.norm(p - c))
    if not rng <= limit:
        return None
    sigma = max(spread, depth_sigma_rel * z) * float(np.linalg.norm(ray))
    return Placement(p, MAP_POINTS, rng, R.T @ (p - c), sigma)


def _ground_sigma(uv: np.ndarray, K: np.ndarray, T: np.ndarray, plane: GroundPlane,
                  p: np.ndarray, pixel_sigma: float) -> float:
    """How far the ground point moves for ``pixel_sigma`` pixels of error of the box's bottom
    centre: the mean of one pixel down and one up (where that still meets the ground),
    combined with one pixel across."""
    def shift(du: float, dv: float) -> Optional[float]:
        hit = ground_point(uv + np.array([du, dv]), K, T, plane)
        return None if hit is None else float(np.linalg.norm(hit[0] - p))

    vertical = [d for d in (shift(0.0, 1.0), shift(0.0, -1.0)) if d is not None]
    across = shift(1.0, 0.0)
    v = float(np.mean(vertical)) if vertical else 0.0
    return float(pixel_sigma) * float(np.hypot(v, 0.0 if across is None else across))


__all__ = ["Placement", "GROUND", "MAP_POINTS", "feet_visible", "ground_point",
           "map_points_depth", "place_person"]
