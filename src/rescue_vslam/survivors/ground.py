"""The ground plane from the SLAM map points, the cameras' height above it and the metric
scale that height gives (docs/interfaces.md §6), and :class:`ScaleKeeper`, which keeps that scale as a
run goes on so that monocular scale drift is corrected, not only at the start.

Conventions: camera-to-world poses ``T_wc`` (4x4); a camera's "down" is the +y axis of its
rotation (x right, y down, z forward); lengths are in map units (metres once metric).

The plane is ``normal . x + offset = 0`` with ``normal`` a unit vector pointing up (towards the
cameras): ``normal . x + offset`` is the signed height of ``x`` above the ground.
"""

import math
from typing import List, Optional, Union

import numpy as np

SeedLike = Union[None, int, np.random.Generator]


class GroundPlane:
    """A fitted ground plane: unit ``normal`` (up), ``offset``, and its support: ``inliers``
    (the number of map points on it) and ``inlier_ratio`` (inliers / the points below the
    cameras that were candidates)."""

    __slots__ = ("normal", "offset", "inliers", "inlier_ratio")

    def __init__(self, normal: np.ndarray, offset: float, inliers: int = 0,
                 inlier_ratio: float = 0.0) -> None:
        n = np.asarray(normal, dtype=np.float64).reshape(3)
        norm = float(np.linalg.norm(n))
        if not norm > 0:
            raise ValueError("ground plane normal must be non-zero")
        self.normal = n / norm
        self.offset = float(offset) / norm
        self.inliers = int(inliers)
        self.inlier_ratio = float(inlier_ratio)

    def height(self, points: np.ndarray) -> np.ndarray:
        """Signed height above the plane of a point (3,) -> float, or of points (N, 3) -> (N,)."""
        p = np.asarray(points, dtype=np.float64)
        h = p @ self.normal + self.offset
        return float(h) if p.ndim == 1 else h

    def project(self, points: np.ndarray) -> np.ndarray:
        """Points dropped orthogonally onto the plane (same shape as given)."""
        p = np.asarray(points, dtype=np.float64)
        h = p @ self.normal + self.offset
        return p - np.multiply.outer(h, self.normal)

    def scaled(self, factor: float) -> "GroundPlane":
        """The same plane after the map was scaled by ``factor`` about the world origin."""
        return GroundPlane(self.normal, self.offset * float(factor), self.inliers,
                           self.inlier_ratio)

    def __repr__(self) -> str:
        return ("GroundPlane(normal=[%.4f, %.4f, %.4f], offset=%.4f, inliers=%d, ratio=%.2f)"
                % (self.normal[0], self.normal[1], self.normal[2], self.offset, self.inliers,
                   self.inlier_ratio))


def _rng(seed: SeedLike) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(0 if seed is None else seed)


def _poses(poses_wc) -> np.ndarray:
    T = np.asarray(poses_wc, dtype=np.float64)
    if T.ndim == 2:
        T = T[None]
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise ValueError("poses must be camera-to-world 4x4 matrices, got shape %r"
                         % (T.shape,))
    return T


def down_axis(poses_wc) -> np.ndarray:
    """The cameras' average "down" (+y of the camera-to-world rotations), a unit vector."""
    T = _poses(poses_wc)
    down = T[:, :3, 1].sum(axis=0)
    norm = float(np.linalg.norm(down))
    if not norm > 0:
        raise ValueError("the cameras' down axes cancel out")
    return down / norm


def camera_height(plane: GroundPlane, centre: np.ndarray) -> float:
    """The height of a camera centre (3,) above the plane (negative below it)."""
    return float(plane.height(np.asarray(centre, dtype=np.float64).reshape(3)))


def metric_scale(plane: GroundPlane, camera_centres: np.ndarray,
                 camera_height_m: float) -> float:
    """The factor that, applied to the map, makes the cameras' median height above ``plane``
    equal ``camera_height_m``. Raises ValueError when the cameras are not above the plane."""
    c = np.asarray(camera_centres, dtype=np.float64).reshape(-1, 3)
    if len(c) == 0:
        raise ValueError("metric_scale needs at least one camera centre")
    h = float(np.median(plane.height(c)))
    if not h > 0:
        raise ValueError("the cameras are not above the ground plane (median height %g)" % h)
    return float(camera_height_m) / h


def _fit_lsq(points: np.ndarray, up: np.ndarray):
    """Least-squares plane (total least squares) through points, normal oriented along up."""
    centroid = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centroid, full_matrices=False)
    n = vt[-1]
    if n @ up < 0:
        n = -n
    return n, -float(n @ centroid)


def _nearest_index(points: np.ndarray, centres: np.ndarray) -> np.ndarray:
    if len(centres) == 1:
        return np.zeros(len(points), dtype=np.intp)
    from scipy.spatial import cKDTree
    return cKDTree(centres).query(points)[1]


def fit_ground_plane(points: np.ndarray, poses_wc, rng: SeedLike = None,
                     iterations: int = 200, threshold: Optional[float] = None,
                     threshold_rel: float = 0.04, margin: Optional[float] = None,
                     margin_rel: float = 0.25, radius_rel: Optional[float] = 4.0,
                     max_tilt_deg: float = 25.0, min_inliers: int = 20,
                     min_peak_ratio: float = 1.5, max_below_ratio: float = 0.2,
                     below_k: float = 3.0, below_weight: float = 2.0,
                     max_points: int = 3000) -> Optional[GroundPlane]:
    """The ground plane of a map, or None when there is not enough support.

    ``points`` (N, 3) map points and ``poses_wc`` (M, 4, 4) camera-to-world poses (keyframes),
    both in map units. The floor is the deepest layer of points with support under the
    cameras: nothing stands below the floor, and it is denser than what stands on it.

    Each point is measured from its nearest camera centre (so a map whose scale drifts along
    the path still shows one floor layer under every camera): candidates lie more than
    ``margin`` below that camera along the cameras' average down axis and, with
    ``radius_rel``, within ``radius_rel * s`` of it across (far floor points are the worst
    triangulated). The map's length unit ``s`` is the 80th percentile of the below-camera
    points' depth; ``threshold`` (the layer's half width) and ``margin`` default to
    ``threshold_rel * s`` and ``margin_rel * s``.

    RANSAC over triples of those camera-relative points (``iterations``, drawn from ``rng``:
    a Generator, a seed, or None for seed 0) gives layers (a normal within ``max_tilt_deg`` of
    the down axis, a depth below the cameras); each scores its inliers minus ``below_weight`` times the
    candidates below it, so a table top or the walls' middle lose to the floor. The best is refitted by
    least squares on its inliers. It is rejected (None) with fewer than ``min_inliers``
    inliers, more than ``max_below_ratio`` of its inliers below it, fewer than
    ``min_peak_ratio`` times the points of the layer of the same width just above it (a wall
    whose foot is the lowest thing in the map is no floor), a tilt over ``max_tilt_deg`` or
    the cameras less than ``margin`` above it.

    The returned plane is global (``normal . x + offset = 0``) with its offset set so that the
    cameras' median height above it is the layer's depth below them.
    """
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    P = P[np.all(np.isfinite(P), axis=1)]
    T = _poses(poses_wc)
    if len(P) < 3 or len(T) == 0:
        return None
    down = down_axis(T)
    up = -down
    centres = T[:, :3, 3]
    rel = P - centres[_nearest_index(P, centres)]      # each point from its nearest camera
    depth = rel @ down
    below = depth > 0
    if np.count_nonzero(below) < 3:
        return None
    s = float(np.percentile(depth[below], 80))
    thr = float(threshold) if threshold is not None else threshold_rel * s
    mar = float(margin) if margin is not None else margin_rel * s
    keep = depth > mar
    if radius_rel is not None:
        across = np.linalg.norm(rel - np.multiply.outer(depth, down), axis=1)
        keep &= across <= radius_rel * s
    cand = rel[keep]
    n_cand = len(cand)
    if n_cand < max(3, min_inliers):
        return None
    gen = _rng(rng)
    sub = cand if n_cand <= max_points else cand[gen.choice(n_cand, max_points, replace=False)]

    # RANSAC hypotheses, all at once: a normal and the layer's height (negative: below).
    tri = sub[gen.integers(0, len(sub), size=(int(iterations), 3))]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norms = np.linalg.norm(normals, axis=1)
    ok = norms > 1e-12 * s * s
    normals = normals[ok] / norms[ok, None]
    normals[normals @ up < 0] *= -1
    cos_tilt = math.cos(math.radians(max_tilt_deg))
    tilt_ok = normals @ up >= cos_tilt
    normals = normals[tilt_ok]
    if len(normals) == 0:
        return None
    offsets = -np.einsum("ij,ikj->ik", normals, tri[ok][tilt_ok]).mean(axis=1)
    best_score, best = -np.inf, None
    chunk = max(1, 2000000 // max(1, len(sub)))
    for start in range(0, len(normals), chunk):
        r = sub @ normals[start:start + chunk].T + offsets[start:start + chunk]
        score = (np.count_nonzero(np.abs(r) < thr, axis=0)
                 - below_weight * np.count_nonzero(r < -below_k * thr, axis=0))
        i = int(np.argmax(score))
        if score[i] > best_score:
            best_score, best = score[i], start + i
    n, d = normals[best], float(offsets[best])

    # Least-squares refit on the inliers (a few rounds: the inlier set settles).
    inl = np.abs(cand @ n + d) < thr
    for _ in range(3):
        if np.count_nonzero(inl) < 3:
            return None
        n, d = _fit_lsq(cand[inl], up)
        new = np.abs(cand @ n + d) < thr
        if np.array_equal(new, inl):
            break
        inl = new
    r = cand @ n + d
    n_inl = int(np.count_nonzero(np.abs(r) < thr))
    n_below = int(np.count_nonzero(r < -below_k * thr))
    n_above = int(np.count_nonzero((r >= thr) & (r < 3 * thr)))
    if n_inl < min_inliers or n_below > max_below_ratio * n_inl:
        return None
    if n_inl < min_peak_ratio * n_above:
        return None
    # d: the cameras' height above the layer. A tilted layer can run up to the cameras
    # (seen: a 16° layer 0.0004 units under them, chaining the next map 450x too large);
    # what lies under ``margin`` is no floor, as for the candidates
    if n @ up < cos_tilt or not d > mar:
        return None
    offset = d - float(np.median(centres @ n))
    return GroundPlane(n, offset, n_inl, n_inl / float(n_cand))


class ScaleKeeper:
    """Keeps the map metric as keyframes come: each :meth:`update` with a snapshot of the map
    (points and camera poses, in the current map units) re-fits the ground plane and returns
    the scale correction to apply to the map now (1.0 for none).

    The caller applies every correction it is given (scales the map, the poses and anything
    placed in it, about any fixed point) before the next update; :attr:`scale` is the product
    of all corrections so far (map units at the start -> metres).

    Robustness: each snapshot gives an absolute estimate (correction needed x corrections
    applied so far); the target is the median of the last ``window`` estimates; the first
    correction comes once ``min_estimates`` estimates are in and is not bounded (the initial
    map scale is arbitrary); later ones are bounded to ``1 +- max_step`` per update, and
    changes under ``deadband`` are not applied. A snapshot without a plane changes nothing.

    For drift, the snapshot should be the recent part of the map (the points the latest
    keyframes see and those keyframes' poses): the whole map gives the run's average scale.
    """

    def __init__(self, camera_height_m: float, window: int = 5, min_estimates: int = 3,
                 max_step: float = 0.05, deadband: float = 0.002, rng: SeedLike = None,
                 **fit_kwargs) -> None:
        if not camera_height_m > 0:
            raise ValueError("camera_height_m must be > 0, got %r" % (camera_height_m,))
        if window < 1 or min_estimates < 1 or not max_step > 0:
            raise ValueError("ScaleKeeper: window and min_estimates >= 1, max_step > 0")
        self.camera_height_m = float(camera_height_m)
        self.window = int(window)
        self.min_estimates = int(min(min_estimates, window))
        self.max_step = float(max_step)
        self.deadband = float(deadband)
        self._rng = _rng(rng)
        self._fit_kwargs = fit_kwargs
        self._estimates: List[float] = []
        self.scale = 1.0
        self.initialised = False
        self.last_plane = None  # type: Optional[GroundPlane]
        self.last_estimate = None  # type: Optional[float]

    def estimate(self, points: np.ndarray, poses_wc) -> Optional[float]:
        """The correction this snapshot alone asks for (None without a plane); no state."""
        plane = fit_ground_plane(points, poses_wc, rng=self._rng, **self._fit_kwargs)
        self.last_plane = plane
        if plane is None:
            return None
        try:
            return metric_scale(plane, _poses(poses_wc)[:, :3, 3], self.camera_height_m)
        except ValueError:
            return None

    def update(self, points: np.ndarray, poses_wc) -> float:
        """Feed one snapshot; returns the correction factor to apply to the map now."""
        factor = self.estimate(points, poses_wc)
        self.last_estimate = factor
        if factor is None or not np.isfinite(factor) or factor <= 0:
            return 1.0
        self._estimates.append(factor * self.scale)
        del self._estimates[:-self.window]
        if len(self._estimates) < self.min_estimates:
            return 1.0
        target = float(np.median(self._estimates))
        correction = target / self.scale
        if self.initialised:
            if abs(correction - 1.0) < self.deadband:
                return 1.0
            correction = min(max(correction, 1.0 / (1.0 + self.max_step)), 1.0 + self.max_step)
        self.initialised = True
        self.scale *= correction
        return correction

    @property
    def target(self) -> Optional[float]:
        """The current smoothed absolute scale (None before the first estimate)."""
        return float(np.median(self._estimates)) if self._estimates else None


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """The angle between two directions, in degrees."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    c = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


__all__ = ["GroundPlane", "down_axis", "camera_height", "metric_scale", "fit_ground_plane",
           "ScaleKeeper", "angle_deg"]
