"""The floor's depth below the camera from how the floor moves between two views.

Where a map holds too few floor points for :func:`rescue_vslam.survivors.ground.fit_ground_plane`
(low cameras, grazing views, plank floors: docs/experiments.md), the floor is still in the
pictures. Two views whose relative pose SLAM knows (R, t in the map's units) see a floor d
below the first camera move by the plane homography H(d) = K (R + t nᵀ / d) K⁻¹, n the first
camera's down axis (the camera assumed level, as a robot's forward camera is mounted): the d
whose warp makes the second view look most like the first over a floor patch is the floor's
depth in map units. A turn on the spot (t = 0) says nothing of d and is refused (its score
does not beat a plane at infinity), as is a patch without texture or a match at the search's
ends.

The patch is the image's lowest rows, cut into tiles: each tile finds its own d; a wall or a
box standing on the floor fits a d smaller than the floor's (what stands on the floor is
above it), so a pair's floor is a high percentile of its tiles'. A map's floor is the median
over several keyframe pairs. Tested on rescue scenarios against the maps' true scale
(docs/experiments.md, "The floor from its motion between keyframes").
"""

from typing import List, Optional, Sequence, Tuple

import cv2
import numpy as np

from rescue_vslam.slam.features import grey

# the image's lowest rows and middle columns, as fractions of its size; tiles (rows, columns)
PATCH_ROWS = (0.70, 0.98)
PATCH_COLS = (0.10, 0.90)
TILES = (2, 4)
TILE_PERCENTILE = 75.0
MIN_NCC = 0.6
MIN_GAIN = 0.05       # over a plane at infinity (a rotation alone)
MAX_GAP_FRAMES = 8    # a keyframe pair further apart in frames sees too little of one floor
MIN_PAIRS = 3


def _ncc(a: np.ndarray, b: np.ndarray) -> float:
    a = a - a.mean()
    b = b - b.mean()
    return float((a * b).sum() / (np.sqrt((a * a).sum() * (b * b).sum()) + 1e-9))


def tile_depths(img1: np.ndarray, img2: np.ndarray, T1_cw: np.ndarray, T2_cw: np.ndarray,
                K: np.ndarray, down: Sequence[float] = (0.0, 1.0, 0.0),
                steps: int = 48, refine: int = 14) -> List[float]:
    """The floor depth below camera 1 (map units) that each textured tile of ``img1``'s floor
    patch finds in ``img2`` (grey images of the size K is for; T*_cw world-to-camera). A
    tile whose floor would leave ``img2`` at the depth tried scores nothing there."""
    T = T2_cw @ np.linalg.inv(T1_cw)
    R, t = T[:3, :3], T[:3, 3]
    baseline = float(np.linalg.norm(t))
    if baseline <= 0:
        return []
    h, w = img1.shape[:2]
    Ki = np.linalg.inv(K)
    n = np.asarray(down, dtype=np.float64)
    second = img2.astype(np.float32)
    depths = np.exp(np.linspace(np.log(0.3), np.log(300.0), steps)) * baseline
    rows = np.linspace(PATCH_ROWS[0] * h, PATCH_ROWS[1] * h, TILES[0] + 1).astype(int)
    cols = np.linspace(PATCH_COLS[0] * w, PATCH_COLS[1] * w, TILES[1] + 1).astype(int)
    out = []
    for r0, r1 in zip(rows, rows[1:]):
        for c0, c1 in zip(cols, cols[1:]):
            ref = img1[r0:r1, c0:c1].astype(np.float64).ravel()
            if ref.size < 16 or ref.std() < 2.0:
                continue
            vv, uu = np.mgrid[r0:r1, c0:c1]
            P = np.stack([uu.ravel(), vv.ravel(), np.ones(uu.size)]).astype(np.float64)
            rotated = K @ R @ Ki @ P                 # the plane at infinity
            shifted = K @ np.outer(t, n) @ Ki @ P    # its shift, times 1 / d

            def score(d: float, ref=ref, rotated=rotated, shifted=shifted) -> float:
                q = rotated + shifted / d
                with np.errstate(divide="ignore", invalid="ignore"):
                    x = q[0] / q[2]
                    y = q[1] / q[2]
                inside = (q[2] > 0) & (x >= 0) & (y >= 0) & (x <= w - 1) & (y <= h - 1)
                if inside.mean() < 0.8:
                    return -1.0
                sampled = cv2.remap(second, x[inside].astype(np.float32).reshape(1, -1),
                                    y[inside].astype(np.float32).reshape(1, -1),
                                    cv2.INTER_LINEAR).ravel().astype(np.float64)
                return _ncc(ref[inside], sampled)

            scores = np.array([score(d) for d in depths])
            best = int(np.argmax(scores))
            if best in (0, steps - 1) or scores[best] < MIN_NCC \
                    or scores[best] - scores[-1] < MIN_GAIN:
                continue
            lo, hi = depths[best - 1], depths[best + 1]
            golden = (np.sqrt(5.0) - 1.0) / 2.0
            for _ in range(refine):
                a = hi - golden * (hi - lo)
                b = lo + golden * (hi - lo)
                if score(a) > score(b):
                    hi = b
                else:
                    lo = a
            out.append(0.5 * (lo + hi))
    return out


def pair_depth(img1: np.ndarray, img2: np.ndarray, T1_cw: np.ndarray, T2_cw: np.ndarray,
               K: np.ndarray) -> Optional[float]:
    """The floor's depth from one pair (the cameras stand at one height over it): the tiles'
    75th percentile (None under 2 tiles). The patch is taken in the view further forward:
    the floor at the bottom of the one behind has left the other's picture."""
    T12 = T2_cw @ np.linalg.inv(T1_cw)
    ahead = -(T12[:3, :3].T @ T12[:3, 3])[2] > 0      # camera 2's centre in camera 1: z > 0
    if ahead:
        depths = tile_depths(img2, img1, T2_cw, T1_cw, K)
    else:
        depths = tile_depths(img1, img2, T1_cw, T2_cw, K)
    if len(depths) < 2:
        return None
    return float(np.percentile(depths, TILE_PERCENTILE))


def views_floor_depth(views: Sequence[Tuple[int, np.ndarray, np.ndarray]], K: np.ndarray,
                      cache: Optional[dict] = None, keys: Optional[Sequence] = None
                      ) -> Optional[float]:
    """The floor's depth below the cameras, in map units, from ``views`` ((frame index, grey
    image, T_cw) in frame order, e.g. a map's keyframes near a join): the median over
    consecutive pairs at most ``MAX_GAP_FRAMES`` apart; None from fewer than ``MIN_PAIRS``.
    ``cache`` (a dict) with ``keys`` (one per view) keeps each pair's answer."""
    found = []
    for k in range(len(views) - 1):
        (i1, g1, T1), (i2, g2, T2) = views[k], views[k + 1]
        if not 1 <= i2 - i1 <= MAX_GAP_FRAMES or g1 is None or g2 is None:
            continue
        key = None if cache is None or keys is None else (keys[k], keys[k + 1])
        if key is not None and key in cache:
            d = cache[key]
        else:
            d = pair_depth(g1, g2, T1, T2, K)
            if key is not None:
                cache[key] = d
        if d is not None and d > 0:
            found.append(d)
    if len(found) < MIN_PAIRS:
        return None
    return float(np.median(found))


def thumbnail(image: np.ndarray) -> np.ndarray:
    """The half-size grey copy a keyframe keeps for :func:`views_floor_depth`."""
    gray = grey(image)
    return cv2.resize(gray, (gray.shape[1] // 2, gray.shape[0] // 2), interpolation=cv2.INTER_AREA)


def thumbnail_K(K: np.ndarray, full_size: Tuple[int, int]) -> np.ndarray:
    """K for :func:`thumbnail`'s image of a ``full_size`` (width, height) frame (pixel centres
    kept: x_half = (x + 0.5) * w_half / w - 0.5)."""
    w, h = full_size
    sx, sy = (w // 2) / float(w), (h // 2) / float(h)
    out = np.array(K, dtype=np.float64).copy()
    out[0, 0] *= sx
    out[0, 1] *= sx
    out[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
    out[1, 1] *= sy
    out[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
    return out
