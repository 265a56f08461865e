"""Two-view initialisation: homography vs fundamental matrix chosen by ORB-SLAM's score ratio,
motion hypotheses checked by triangulation (points in front of both cameras, reprojection
error, parallax), map scaled to a median depth of 1 (or a metric prior)."""

from typing import List, NamedTuple, Optional, Tuple

import cv2
import numpy as np

from rescue_vslam.slam.camera import PinholeCamera
from rescue_vslam.slam.features import Frame, match_knn_ratio
from rescue_vslam.slam.geometry import (make_T, parallax_deg, project, rotation_angle_deg,
                                        triangulate)
from rescue_vslam.slam.tracking import pure_rotation


FEW_MODEL_INLIERS = "too few inliers of any two-view model"
MAX_HISTORY = 50  # frames kept while initialising


class InitResult(NamedTuple):
    T_cw: np.ndarray          # pose of the second frame (the first is the world origin)
    points: np.ndarray        # (N, 3) world points
    idx_ref: np.ndarray       # keypoint index in the reference frame
    idx_cur: np.ndarray       # keypoint index in the current frame
    model: str                # "homography" or "essential"
    parallax_deg: float


def _score_homography(H: np.ndarray, p1: np.ndarray, p2: np.ndarray, sigma: float = 1.0
                      ) -> Tuple[float, np.ndarray]:
    th, gamma = 5.991, 5.991
    inv_s2 = 1.0 / (sigma * sigma)

    def transfer(M, a, b):
        ah = np.c_[a, np.ones(len(a))] @ M.T
        ah = ah[:, :2] / ah[:, 2:3]
        return np.sum((ah - b) ** 2, axis=1) * inv_s2

    d21 = transfer(H, p1, p2)
    d12 = transfer(np.linalg.inv(H), p2, p1)
    ok = (d21 < th) & (d12 < th)
    score = np.where(d21 < th, gamma - d21, 0).sum() + np.where(d12 < th, gamma - d12, 0).sum()
    return float(score), ok


def _score_fundamental(F: np.ndarray, p1: np.ndarray, p2: np.ndarray, sigma: float = 1.0
                       ) -> Tuple[float, np.ndarray]:
    th, gamma = 3.841, 5.991
    inv_s2 = 1.0 / (sigma * sigma)
    h1 = np.c_[p1, np.ones(len(p1))]
    h2 = np.c_[p2, np.ones(len(p2))]
    l2 = h1 @ F.T  # lines in image 2
    l1 = h2 @ F    # lines in image 1
    d2 = np.sum(l2 * h2, axis=1) ** 2 / (l2[:, 0] ** 2 + l2[:, 1] ** 2 + 1e-12) * inv_s2
    d1 = np.sum(l1 * h1, axis=1) ** 2 / (l1[:, 0] ** 2 + l1[:, 1] ** 2 + 1e-12) * inv_s2
    ok = (d1 < th) & (d2 < th)
    score = np.where(d2 < th, gamma - d2, 0).sum() + np.where(d1 < th, gamma - d1, 0).sum()
    return float(score), ok


class MotionCheck(NamedTuple):
    points: np.ndarray        # (N, 3) triangulated in the first camera
    good: np.ndarray          # in front of both, reprojected within the bound, parallax > 0.1 deg
    median_parallax: float    # of the good points, degrees
    n_consistent: int         # matches the motion explains (ORB-SLAM's nGood; see below)


def check_motion(R: np.ndarray, t: np.ndarray, K: np.ndarray, p1: np.ndarray, p2: np.ndarray,
                 max_err2: float = 4.0) -> MotionCheck:
    """Triangulate with [I|0], [R|t]. ``n_consistent`` counts the matches the motion explains:
    reprojected within the bound in both views and in front of both cameras, where a point
    whose parallax is too small to place it (< 0.36 deg) may lie on either side (ORB-SLAM's
    CheckRT)."""
    Ki = np.linalg.inv(K)
    n1 = (np.c_[p1, np.ones(len(p1))] @ Ki.T)[:, :2]
    n2 = (np.c_[p2, np.ones(len(p2))] @ Ki.T)[:, :2]
    X = triangulate(np.c_[np.eye(3), np.zeros(3)], np.c_[R, t], n1, n2)
    finite = np.all(np.isfinite(X), axis=1)
    X = np.where(finite[:, None], X, 0.0)
    K4 = (K[0, 0], K[1, 1], K[0, 2], K[1, 2])
    with np.errstate(divide="ignore", invalid="ignore"):
        # every depth divided as it is: a point behind a camera may still fit (see above)
        u1, z1 = project(X, K4, min_depth=None)
        u2, z2 = project(X @ R.T + t, K4, min_depth=None)
        e1 = np.sum((u1 - p1) ** 2, axis=1)
        e2 = np.sum((u2 - p2) ** 2, axis=1)
    c2 = -R.T @ t
    par = parallax_deg(X, np.zeros(3), c2)
    fits = finite & (e1 < max_err2) & (e2 < max_err2)
    good = fits & (z1 > 0) & (z2 > 0)
    n_consistent = int(np.count_nonzero(good | (fits & (par < 0.36))))
    # points with tiny parallax are kept out (depth unknown), as ORB-SLAM does
    good_par = good & (par > 0.1)
    med = float(np.median(par[good_par])) if np.any(good_par) else 0.0
    return MotionCheck(X, good_par, med, n_consistent)


def _essential_hypotheses(E: np.ndarray) -> List[Tuple[np.ndarray, np.ndarray]]:
    R1, R2, tt = cv2.decomposeEssentialMat(E)
    tt = tt.ravel()
    return [(R1, tt), (R1, -tt), (R2, tt), (R2, -tt)]


def _best_motion(hyps, K: np.ndarray, q1: np.ndarray, q2: np.ndarray):
    """(R, t, check, good count of the runner-up) of the hypothesis with most good points."""
    results = []
    for R, t in hyps:
        t = t / (np.linalg.norm(t) + 1e-12)
        results.append((R, t, check_motion(R, t, K, q1, q2)))
    results.sort(key=lambda r: -int(r[2].good.sum()))
    R, t, best = results[0]
    second = int(results[1][2].good.sum()) if len(results) > 1 else 0
    return R, t, best, second


def five_point_motion(K: np.ndarray, p1: np.ndarray, p2: np.ndarray, min_points: int):
    """(inliers, (R, t, check, runner-up's good count)) of OpenCV's 5-point essential matrix
    (RANSAC, 1 px), or None when it finds none with ``min_points`` inliers."""
    E, mask = cv2.findEssentialMat(p1, p2, K, cv2.RANSAC, 0.999, 1.0, 1000)
    if E is None or E.shape[0] < 3 or mask is None:
        return None
    E = E[:3]
    Ki = np.linalg.inv(K)
    _, inl = _score_fundamental(Ki.T @ E @ Ki, p1, p2)
    if inl.sum() < min_points:
        return None
    return inl, _best_motion(_essential_hypotheses(E), K, p1[inl], p2[inl])


def motions_agree(R_a: np.ndarray, t_a: np.ndarray, R_b: np.ndarray, t_b: np.ndarray,
                  max_translation_deg: float, max_rotation_deg: float) -> bool:
    """Unit translations within ``max_translation_deg`` of each other and rotations within
    ``max_rotation_deg``."""
    # atan2 of the angle's sine and cosine: exact for equal directions, where arccos of their
    # normalised dot product is not
    t_angle = np.degrees(np.arctan2(np.linalg.norm(np.cross(t_a, t_b)), float(np.dot(t_a, t_b))))
    return bool(t_angle <= max_translation_deg
                and rotation_angle_deg(R_a.T @ R_b) <= max_rotation_deg)


class Initialiser:
    def __init__(self, camera: PinholeCamera, params) -> None:
        self.camera = camera
        self.p = params
        self.reference = None  # type: Optional[Frame]
        # the frames seen while initialising (the last MAX_HISTORY), to be posed from the map
        # once it exists
        self.history = []  # type: List[Frame]
        self.last_model = ""
        # the motions of the latest pair reconstructed: ((reference index, frame index),
        # fundamental matrix's (R, t), 5-point (R, t))
        self._motions = None  # type: Optional[tuple]

    def reset(self) -> None:
        self.reference = None
        self.history = []
        self._motions = None

    def try_initialise(self, frame: Frame) -> Optional[InitResult]:
        p = self.p
        self.history = self.history[-(MAX_HISTORY - 1):] + [frame]
        if len(frame) < p.init_min_matches:
            return None
        if self.reference is None or frame.index - self.reference.index > p.init_max_reference_age:
            self.reference = frame
            return None
        ref = self.reference
        pairs = match_knn_ratio(ref.desc, frame.desc, 0.9, p.match_max_hamming, mutual=True)
        if len(pairs) < p.init_min_matches:
            if len(pairs) < p.init_min_matches // 2:
                self.reference = frame
            return None
        p1 = ref.uv[pairs[:, 0]]
        p2 = frame.uv[pairs[:, 1]]
        res, failure = self._reconstruct(p1, p2, (ref.index, frame.index))
        if failure == FEW_MODEL_INLIERS:
            # the matches to the reference no longer support a two-view model: it has gone
            # out of view (or never fit), so waiting for more parallax against it is futile
            self.reference = frame
        if res is None:
            return None
        R, t, X, good, par, model = res
        X = X[good]
        depth_med = float(np.median(X[:, 2]))
        if depth_med <= 0:
            return None
        target = p.metric_depth_prior if p.metric_depth_prior else 1.0
        scale = target / depth_med
        T = make_T(R, t * scale)
        self.last_model = model
        return InitResult(T, X * scale, pairs[good, 0], pairs[good, 1], model, par)

    def _five_point_holds(self, previous: Optional[tuple], current: tuple) -> bool:
        """``init_consecutive_five_point``: ``previous`` is the frame before ``current``
        against the same reference, its 5-point motion agrees with this one and its
        fundamental-matrix motion does not (see the key's note)."""
        if not self.p.init_consecutive_five_point or previous is None or current[0] is None:
            return False
        (ref_index, frame_index), (R_f, t_f), (R_5, t_5) = current
        pair, fundamental, five = previous
        if pair != (ref_index, frame_index - 1):
            return False
        bounds = (self.p.init_agreement_translation_deg, self.p.init_agreement_rotation_deg)
        return motions_agree(five[0], five[1], R_5, t_5, *bounds) \
            and not motions_agree(fundamental[0], fundamental[1], R_f, t_f, *bounds)

    def _reconstruct(self, p1: np.ndarray, p2: np.ndarray,
                     pair: Optional[Tuple[int, int]] = None):
        """(R, t, points, good, parallax, model), "" when a motion is accepted; else None and
        why not. ``pair``: (reference index, frame index) of the matches, for
        ``init_consecutive_five_point``."""
        p = self.p
        K = self.camera.K
        if pure_rotation(p1, p2, K, p.init_min_points) is not None:
            # a turn on the spot: a rotation alone explains the matches, and whatever the
            # triangulation makes of their noise is no map (seen: a start in mid-turn, 0.17 m)
            return None, "pure rotation"
        H, _ = cv2.findHomography(p1, p2, cv2.RANSAC, 2.0, maxIters=500, confidence=0.99)
        F, _ = cv2.findFundamentalMat(p1, p2, cv2.FM_RANSAC, 1.0, 0.99, 500)
        if F is not None and F.shape != (3, 3):
            F = F[:3]
        s_h, ok_h = _score_homography(H, p1, p2) if H is not None else (0.0, None)
        s_f, ok_f = _score_fundamental(F, p1, p2) if F is not None else (0.0, None)
        if s_h + s_f <= 0:
            return None, FEW_MODEL_INLIERS
        r_h = s_h / (s_h + s_f)
        if r_h > p.init_homography_ratio and H is not None:
            model, inl = "homography", ok_h
            n, Rs, ts, _ = cv2.decomposeHomographyMat(H, K)
            hyps = [(Rs[i], ts[i].ravel()) for i in range(n)]
        elif F is not None:
            model, inl = "essential", ok_f
            hyps = _essential_hypotheses(K.T @ F @ K)
        else:
            return None, FEW_MODEL_INLIERS
        if inl is None or inl.sum() < p.init_min_points:
            return None, FEW_MODEL_INLIERS
        R, t, best, second = _best_motion(hyps, K, p1[inl], p2[inl])
        if model == "essential":
            # a second, independent estimate: OpenCV's 5-point essential matrix. Alone it finds,
            # on a short forward baseline, a sideways motion with a yawed rotation that explains
            # every match (seen: 7.5 deg of rotation and a translation 99 deg off, 9.3 m ATE);
            # the fundamental matrix alone starts now and then on a wrong one (a translation
            # 22 deg off that explained 63 % of its inliers, 8.7 m ATE). When they disagree the
            # start waits for the next frame; when they agree the 5-point motion is kept.
            five = five_point_motion(K, p1, p2, p.init_min_points)
            if five is not None:
                inl5, motion5 = five
                current = (pair, (R, t), (motion5[0], motion5[1]))
                previous, self._motions = self._motions, current
                if not motions_agree(R, t, motion5[0], motion5[1],
                                     p.init_agreement_translation_deg,
                                     p.init_agreement_rotation_deg) \
                        and not self._five_point_holds(previous, current):
                    return None, "fundamental and 5-point essential motions disagree"
                inl, (R, t, best, second) = inl5, motion5
        q1 = p1[inl]
        n_best = int(best.good.sum())
        if n_best < p.init_min_points or second > 0.75 * n_best:
            return None, "ambiguous or too few points"
        if best.n_consistent < p.init_min_consistent * len(q1):
            # the model's inliers mostly behind a camera or off their reprojection: a wrong
            # model (seen: a fundamental matrix 43 deg off in translation on a KITTI copy)
            return None, "motion does not explain the model"
        if best.median_parallax < p.init_min_parallax_deg:
            return None, "too little parallax"
        full_good = np.zeros(len(p1), dtype=bool)
        full_good[np.flatnonzero(inl)[best.good]] = True
        X_full = np.zeros((len(p1), 3))
        X_full[inl] = best.points
        return (R, t, X_full, full_good, best.median_parallax, model), ""
