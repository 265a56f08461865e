"""ORB features over a scale pyramid, spread over the image by a grid (one best keypoint per
cell and level first, then the second best …, as ORB-SLAM's distribution aims for), and
vectorised Hamming distances."""

from typing import Optional

import cv2
import numpy as np

from rescue_vslam.slam.camera import PinholeCamera

_POPCOUNT = np.array([bin(i).count("1") for i in range(256)], dtype=np.uint8)


def grey(image: np.ndarray) -> np.ndarray:
    """A BGR image in grey (a grey one as it is)."""
    return image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)


def hamming(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise Hamming distance between two (N, 32) uint8 descriptor arrays."""
    return _POPCOUNT[np.bitwise_xor(a, b)].sum(axis=1, dtype=np.int32)


def hamming_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(len(a), len(b)) Hamming distances, computed by OpenCV."""
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)), dtype=np.int32)
    bits_a = np.unpackbits(a, axis=1).astype(np.int32)
    bits_b = np.unpackbits(b, axis=1).astype(np.int32)
    # |a xor b| = |a| + |b| - 2 a.b on bit vectors
    return (bits_a.sum(1)[:, None] + bits_b.sum(1)[None, :] - 2 * bits_a @ bits_b.T).astype(np.int32)


class Frame:
    """One image's features: ideal pixel coords ``uv`` (N, 2), ``octave`` (N,), ``desc`` (N, 32)."""

    def __init__(self, index: int, timestamp: float, uv: np.ndarray, octave: np.ndarray,
                 desc: np.ndarray, scale_factor: float, size: tuple) -> None:
        self.index = index
        self.timestamp = timestamp
        self.uv = uv
        self.octave = octave
        self.desc = desc
        self.scale_factor = scale_factor
        self.size = size
        self.T_cw = None  # type: Optional[np.ndarray]
        self.point_ids = np.full(len(uv), -1, dtype=np.int64)
        self.thumb = None  # type: Optional[np.ndarray]  # half-size grey image (floor views)
        self._tree = None

    def __len__(self) -> int:
        return len(self.uv)

    @property
    def sigma(self) -> np.ndarray:
        return self.scale_factor ** self.octave

    def tree(self):
        if self._tree is None:
            from scipy.spatial import cKDTree
            self._tree = cKDTree(self.uv)
        return self._tree


def pyramid_to_image_maps(width: int, height: int, scale_factor: float, n_levels: int
                          ) -> np.ndarray:
    """(n_levels, 4) affine maps (a_x, b_x, a_y, b_y): level-L pixel coordinates -> full-image
    pixel coordinates, for OpenCV's ORB pyramid. OpenCV resizes each level from the one below
    it to round(size / 1.2^L) pixels (pixel centres at (x + 0.5) * ratio - 0.5) but reports a
    keypoint at x_L * 1.2^L: that ignores the half pixel and the rounding of the level sizes,
    which puts keypoints of upper levels up to 1.3 px towards the top-left and scales them by
    up to 0.5 % (measured sizes of a 920x278 image)."""
    maps = np.zeros((n_levels, 4))
    maps[0] = (1.0, 0.0, 1.0, 0.0)
    prev_w, prev_h = width, height
    for level in range(1, n_levels):
        s = np.float32(scale_factor) ** level  # OpenCV computes the level scales in float
        w = int(np.rint(np.float32(width) / s))
        h = int(np.rint(np.float32(height) / s))
        rx, ry = prev_w / w, prev_h / h
        ax, bx, ay, by = maps[level - 1]
        # x_prev = rx * x + (rx - 1) / 2, then the map of the level below
        maps[level] = (ax * rx, ax * (rx - 1.0) / 2.0 + bx, ay * ry, ay * (ry - 1.0) / 2.0 + by)
        prev_w, prev_h = w, h
    return maps


def inside_boxes(xy: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Bool per point of ``xy`` (N x 2 pixels): inside any of ``boxes`` (M x 4: x1, y1, x2,
    y2; edges included)."""
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    x, y = xy[:, 0:1], xy[:, 1:2]
    return np.any((x >= b[:, 0]) & (x <= b[:, 2]) & (y >= b[:, 1]) & (y <= b[:, 3]), axis=1)


class OrbExtractor:
    def __init__(self, n_features: int = 2000, scale_factor: float = 1.2, n_levels: int = 8,
                 fast_threshold: int = 12, cell_px: int = 32, oversample: float = 1.6,
                 patch_size: int = 31, edge_threshold: int = 19) -> None:
        self.n_features = n_features
        self.scale_factor = scale_factor
        self.cell_px = cell_px
        self.n_levels = n_levels
        self.orb = cv2.ORB_create(nfeatures=int(n_features * oversample), scaleFactor=scale_factor,
                                  nlevels=n_levels, edgeThreshold=edge_threshold,
                                  patchSize=patch_size,
                                  fastThreshold=fast_threshold)
        self._maps = {}  # type: dict  # image size -> pyramid_to_image_maps

    def distribute(self, xy: np.ndarray, resp: np.ndarray, octv: np.ndarray, shape) -> np.ndarray:
        """Indices of the best keypoints, spread over a grid per pyramid level (round robin
        over cells: every cell's best first, then every cell's second best, ...)."""
        n = len(xy)
        if n <= self.n_features:
            return np.arange(n)
        h, w = shape[:2]
        cell = (self.cell_px * self.scale_factor ** octv)
        cols = np.ceil(w / cell).astype(np.int64)
        cid = (octv * 1000000 + (xy[:, 1] // cell).astype(np.int64) * (cols + 1)
               + (xy[:, 0] // cell).astype(np.int64))
        order = np.lexsort((-resp, cid))
        cs = cid[order]
        starts = np.r_[0, np.flatnonzero(np.diff(cs)) + 1]
        first = np.repeat(starts, np.diff(np.r_[starts, n]))
        rank = np.empty(n, dtype=np.int64)
        rank[order] = np.arange(n) - first
        keep = np.lexsort((-resp, rank))[: self.n_features]
        keep.sort()
        return keep

    def image_coordinates(self, xy: np.ndarray, octave: np.ndarray, size) -> np.ndarray:
        """OpenCV's keypoint positions (x_L * 1.2^L) mapped exactly into the image."""
        maps = self._maps.get(size)
        if maps is None:
            maps = self._maps[size] = pyramid_to_image_maps(size[0], size[1], self.scale_factor,
                                                            self.n_levels)
        m = maps[octave]
        level_xy = xy / (np.float32(self.scale_factor) ** octave.astype(np.float64))[:, None]
        return np.c_[m[:, 0] * level_xy[:, 0] + m[:, 1], m[:, 2] * level_xy[:, 1] + m[:, 3]]

    def extract(self, image: np.ndarray, camera: PinholeCamera, index: int = 0,
                timestamp: float = 0.0, exclude_boxes: Optional[np.ndarray] = None) -> Frame:
        """The frame's keypoints and descriptors. ``exclude_boxes`` (N x 4: x1, y1, x2, y2 in
        image pixels) are regions whose keypoints are dropped before the grid picks the
        frame's budget (people, who move: ``mask_people``)."""
        gray = grey(image)
        # one pass (detectAndCompute: one pyramid), then the grid picks among the candidates
        kps, desc = self.orb.detectAndCompute(gray, None)
        size = (gray.shape[1], gray.shape[0])
        if desc is None or len(kps) == 0:
            return Frame(index, timestamp, np.zeros((0, 2)), np.zeros(0, dtype=np.int64),
                         np.zeros((0, 32), dtype=np.uint8), self.scale_factor, size)
        xy = np.array([k.pt for k in kps], dtype=np.float64)
        resp = np.array([k.response for k in kps], dtype=np.float64)
        octv = np.array([k.octave for k in kps], dtype=np.int64)
        xy = self.image_coordinates(xy, octv, size)
        if exclude_boxes is not None and len(exclude_boxes):
            outside = ~inside_boxes(xy, exclude_boxes)
            xy, resp, octv, desc = xy[outside], resp[outside], octv[outside], desc[outside]
        keep = self.distribute(xy, resp, octv, gray.shape)
        uv = camera.undistort(xy[keep])
        return Frame(index, timestamp, uv, octv[keep], np.ascontiguousarray(desc[keep]),
                     self.scale_factor, size)


def match_knn_ratio(desc1: np.ndarray, desc2: np.ndarray, ratio: float, max_dist: int,
                    mutual: bool = True) -> np.ndarray:
    """(M, 2) index pairs (i1, i2) passing the ratio test (and mutual best when asked)."""
    if len(desc1) < 2 or len(desc2) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    bf = cv2.BFMatcher(cv2.NORM_HAMMING)
    knn = bf.knnMatch(desc1, desc2, k=2)
    pairs = [(m[0].queryIdx, m[0].trainIdx) for m in knn
             if len(m) == 2 and m[0].distance <= max_dist and m[0].distance < ratio * m[1].distance]
    if not pairs:
        return np.zeros((0, 2), dtype=np.int64)
    pairs = np.array(pairs, dtype=np.int64)
    if mutual:
        back = bf.match(desc2[pairs[:, 1]], desc1)
        back_idx = np.array([m.trainIdx for m in back], dtype=np.int64)
        pairs = pairs[back_idx == pairs[:, 0]]
    return pairs
