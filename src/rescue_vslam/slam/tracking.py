"""Tracking: constant-velocity prediction, matching by projecting map points into the frame
(vectorised windowed search over a k-d tree of keypoints), motion-only BA, a PnP RANSAC
fall-back against the reference keyframe, and relocalisation against keyframes when lost."""

import enum
import itertools
from typing import List, Optional, Tuple

import cv2
import numpy as np

from rescue_vslam.slam.bundle_adjustment import optimise_pose
from rescue_vslam.slam.camera import PinholeCamera
from rescue_vslam.slam.features import Frame, hamming, match_knn_ratio
from rescue_vslam.slam.geometry import camera_centre, inv_T, motion_per_frame, project, rigid
from rescue_vslam.slam.map import KeyFrame, Map


class TrackingState(enum.Enum):
    INITIALISING = "INITIALISING"
    TRACKING = "TRACKING"
    LOST = "LOST"


def project_points(pos: np.ndarray, T_cw: np.ndarray, camera: PinholeCamera
                   ) -> Tuple[np.ndarray, np.ndarray]:
    """The pixels of world points seen from ``T_cw``, and which of them are in front of the
    camera (depth > 1e-3) and in the image; the others' pixels mean nothing."""
    uv, z = project(pos, (camera.fx, camera.fy, camera.cx, camera.cy), T_cw, min_depth=1e-3)
    ok = z > 1e-3
    ok &= camera.in_image(uv)
    return uv, ok


def search_by_projection(frame: Frame, pids: np.ndarray, mp: Map, T_cw: np.ndarray,
                         camera: PinholeCamera, radius: float, max_hamming: int,
                         ratio: float = 0.9, only_free: bool = True
                         ) -> Tuple[np.ndarray, np.ndarray, int]:
    """Match map points ``pids`` to free keypoints of ``frame`` near their projections.
    Returns (point ids, keypoint indices, number of points that project into the image)."""
    empty = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), 0)
    if len(pids) == 0 or len(frame) == 0:
        return empty
    pos = mp.pos[pids]
    uv, ok = project_points(pos, T_cw, camera)
    # scale invariance (ORB-SLAM): only points whose distance fits their pyramid range, searched
    # at the pyramid level the distance predicts
    sf = frame.scale_factor
    centre = camera_centre(T_cw)
    dist = np.linalg.norm(pos - centre, axis=1)
    dmax = mp.dmax[pids]
    finite = np.isfinite(dmax)
    dmin = dmax / sf ** (mp.n_levels - 1)
    ok &= ~finite | ((dist >= 0.8 * dmin) & (dist <= 1.2 * dmax))
    vis = np.flatnonzero(ok)
    if len(vis) == 0:
        return empty
    with np.errstate(divide="ignore", invalid="ignore"):
        level = np.ceil(np.log(dmax[vis] / np.maximum(dist[vis], 1e-12)) / np.log(sf))
    level = np.where(finite[vis], np.clip(level, 0, mp.n_levels - 1), mp.octave[pids[vis]])
    level = level.astype(np.int64)
    r = radius * (sf ** level)
    cand = frame.tree().query_ball_point(uv[vis], r)
    lens = np.fromiter((len(c) for c in cand), dtype=np.int64, count=len(cand))
    total = int(lens.sum())
    if total == 0:
        return empty[0], empty[1], len(vis)
    ki = np.fromiter(itertools.chain.from_iterable(cand), dtype=np.int64, count=total)
    pi = np.repeat(np.arange(len(vis)), lens)
    keep = np.abs(frame.octave[ki] - level[pi]) <= 1
    if only_free:
        keep &= frame.point_ids[ki] < 0
    ki, pi = ki[keep], pi[keep]
    if len(ki) == 0:
        return empty[0], empty[1], len(vis)
    d = hamming(mp.desc[pids[vis[pi]]], frame.desc[ki])
    order = np.lexsort((d, pi))
    pi, ki, d = pi[order], ki[order], d[order]
    starts = np.r_[0, np.flatnonzero(np.diff(pi)) + 1]
    ends = np.r_[starts[1:], len(pi)]
    best_d = d[starts]
    has2 = ends - starts > 1
    second = np.where(has2, d[np.minimum(starts + 1, len(d) - 1)], 10 ** 6)
    good = (best_d <= max_hamming) & (best_d < ratio * second)
    sel = starts[good]
    pi, ki, d = pi[sel], ki[sel], d[sel]
    # one map point per keypoint: keep the closest descriptor
    order = np.lexsort((pi, d))
    _, first = np.unique(ki[order], return_index=True)
    keep = order[first]
    return pids[vis[pi[keep]]], ki[keep], len(vis)


class PointNeighbours:
    """The two nearest keypoints of one frame, by descriptor, of map points, each point's
    computed once: relocalisation tries up to six keyframes on a frame and they share most of
    their points. Each point's pair depends only on its descriptor and the frame's (OpenCV's
    brute-force k-nearest search is row by row, ties to the lower keypoint index), so
    :meth:`match` gives exactly ``match_knn_ratio(desc[pids], frame.desc, ratio, max_dist,
    mutual=False)``. Valid while the points' descriptors do not change (one frame's
    tracking)."""

    def __init__(self, frame: Frame, desc: np.ndarray) -> None:
        self.frame = frame
        self.desc = desc  # the map's descriptor array, indexed by point id
        self.row = np.full(len(desc), -1, dtype=np.int64)  # point id -> row below
        self.nn = np.zeros((0, 2), dtype=np.int64)   # the two nearest keypoints
        self.dist = np.zeros((0, 2), dtype=np.float64)  # their Hamming distances

    def match(self, pids: np.ndarray, ratio: float, max_dist: int) -> np.ndarray:
        """(M, 2) pairs (index into ``pids``, keypoint) passing the distance and ratio tests,
        in the order of ``pids``."""
        train = self.frame.desc
        if len(pids) < 2 or len(train) < 2:
            return np.zeros((0, 2), dtype=np.int64)
        new = np.unique(pids[self.row[pids] < 0])
        if len(new):
            d, nn = cv2.batchDistance(np.ascontiguousarray(self.desc[new]), train, cv2.CV_32S,
                                      normType=cv2.NORM_HAMMING, K=2)
            self.row[new] = len(self.nn) + np.arange(len(new))
            self.nn = np.concatenate([self.nn, nn.astype(np.int64)])
            self.dist = np.concatenate([self.dist, d.astype(np.float64)])
        rows = self.row[pids]
        best, second = self.dist[rows, 0], self.dist[rows, 1]
        ok = (best <= max_dist) & (best < ratio * second)
        q = np.flatnonzero(ok)
        return np.c_[q, self.nn[rows[q], 0]].astype(np.int64)


class Tracker:
    def __init__(self, camera: PinholeCamera, mp: Map, params, timers) -> None:
        self.camera = camera
        self.map = mp
        self.p = params
        self.timers = timers
        self.K4 = (camera.fx, camera.fy, camera.cx, camera.cy)
        self.last_frame = None  # type: Optional[Frame]
        self.velocity = None  # type: Optional[np.ndarray]
        self.reference = None  # type: Optional[KeyFrame]
        self.n_inliers = 0
        self.ref_version = -1
        self._neighbours = None  # type: Optional[PointNeighbours]  # the current frame's

    def start_from(self, frame: Frame, first: KeyFrame, second: KeyFrame, n_inliers: int
                   ) -> None:
        """Tracking starts at ``frame``, the second view of a new map (``Map.bootstrap``):
        the frame takes ``second``'s pose and points and is the last frame tracked, ``second``
        is the reference keyframe, ``n_inliers`` the frame's inliers, and the constant-velocity
        model starts from the two views' motion spread over the frames between them: a
        prediction of no motion puts the next frame's search windows a whole step off (5 Hz
        KITTI copies: that frame posed at 6 % of its step)."""
        frame.T_cw = second.T_cw.copy()
        frame.point_ids = second.point_ids.copy()
        self.last_frame = frame
        self.reference = second
        self.velocity = motion_per_frame(second.T_cw @ inv_T(first.T_cw),
                                         max(second.frame_index - first.frame_index, 1))
        self.n_inliers = n_inliers

    # ---- pose refinement ----
    def _optimise(self, frame: Frame, T0: np.ndarray, pids: np.ndarray, kidx: np.ndarray
                  ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        with self.timers.time("pose"):
            T, inl = optimise_pose(T0, self.map.pos[pids], frame.uv[kidx],
                                   frame.sigma[kidx], self.K4, huber=self.p.ba_huber_px)
        return T, pids[inl], kidx[inl]

    def _ransac_guess(self, frame: Frame, T_pred: np.ndarray, pids: np.ndarray,
                      kidx: np.ndarray) -> np.ndarray:
        """The prediction, or a PnP RANSAC pose when that explains clearly more matches: keeps
        the robust refinement out of a wrong basin (repetitive texture, a poor prediction)."""
        X = self.map.pos[pids].astype(np.float64)
        uv = frame.uv[kidx].astype(np.float64)
        sig2 = frame.sigma[kidx] ** 2
        with self.timers.time("pose"):
            def n_inl(T):
                d, z = project(X, self.K4, T)
                d -= uv
                d *= d
                e2 = (d[:, 0] + d[:, 1]) / sig2
                return int(np.count_nonzero((e2 < 5.991) & (z > 0)))
            rvec, _ = cv2.Rodrigues(T_pred[:3, :3])
            ok, rvec, tvec, inl = cv2.solvePnPRansac(
                X, uv, self.camera.K, None, rvec.copy(), T_pred[:3, 3].copy().reshape(3, 1),
                useExtrinsicGuess=False, iterationsCount=100, reprojectionError=2.5,
                confidence=0.99, flags=cv2.SOLVEPNP_AP3P)
            if not ok or inl is None:
                return T_pred
            R, _ = cv2.Rodrigues(rvec)
            T_r = np.eye(4)
            T_r[:3, :3] = R
            T_r[:3, 3] = tvec.ravel()
            return T_r if n_inl(T_r) > 1.1 * n_inl(T_pred) else T_pred

    def _assign(self, frame: Frame, pids: np.ndarray, kidx: np.ndarray) -> None:
        frame.point_ids[:] = -1
        frame.point_ids[kidx] = pids

    # ---- tracking a frame ----
    def track(self, frame: Frame) -> bool:
        """Pose of ``frame`` from the map (state TRACKING); False when lost."""
        mp, p = self.map, self.p
        last = self.last_frame
        if last is None or last.T_cw is None:
            return False
        if self.velocity is not None:
            T_pred = self.velocity @ last.T_cw
        else:
            T_pred = last.T_cw.copy()
        last_pids = last.point_ids[last.point_ids >= 0]
        last_pids = last_pids[mp.alive[last_pids]]
        ok = False
        T = T_pred
        if len(last_pids) >= 10:
            for scale in (1.0, 2.0):
                with self.timers.time("matching"):
                    pids, kidx, _ = search_by_projection(frame, last_pids, mp, T_pred, self.camera,
                                                         p.search_radius_motion * scale,
                                                         p.match_max_hamming)
                if len(pids) >= 20:
                    T0 = self._ransac_guess(frame, T_pred, pids, kidx)
                    T, pids, kidx = self._optimise(frame, T0, pids, kidx)
                    if len(pids) >= 10:
                        self._assign(frame, pids, kidx)
                        ok = True
                        break
        if not ok and self.reference is not None:
            res = self.pnp_against(frame, self.reference, T_guess=last.T_cw)
            if res is not None:
                T, pids, kidx = res
                self._assign(frame, pids, kidx)
                ok = True
        if not ok:
            return False
        return self.track_local_map(frame, T)

    def local_map(self, frame: Frame) -> Tuple[List[KeyFrame], np.ndarray]:
        mp = self.map
        counts = {}  # type: dict
        for pid in frame.point_ids[frame.point_ids >= 0]:
            for kf_id in mp.obs[pid]:
                counts[kf_id] = counts.get(kf_id, 0) + 1
        counts = {k: c for k, c in counts.items() if not mp.keyframes[k].bad}
        if not counts and self.reference is not None:
            counts = {self.reference.id: 1}
        if not counts:
            return [], np.zeros(0, dtype=np.int64)
        best = sorted(counts, key=lambda k: (-counts[k], -k))
        ref = mp.keyframes[best[0]]
        self.reference = ref
        kfs = [mp.keyframes[k] for k in best[: p_cov(self.p)]]
        seen = set(k.id for k in kfs)
        for nb in mp.best_covisible(ref, self.p.covisible_keyframes):
            if nb.id not in seen and len(kfs) < 2 * p_cov(self.p):
                kfs.append(nb)
                seen.add(nb.id)
        pts = np.unique(np.concatenate([k.valid_points() for k in kfs]))
        pts = pts[mp.alive[pts]]
        return kfs, pts

    def track_local_map(self, frame: Frame, T: np.ndarray) -> bool:
        mp, p = self.map, self.p
        _, local_pts = self.local_map(frame)
        matched = frame.point_ids[frame.point_ids >= 0]
        rest = np.setdiff1d(local_pts, matched, assume_unique=False)
        with self.timers.time("matching"):
            pids, kidx, n_vis = search_by_projection(frame, rest, mp, T, self.camera,
                                                     p.search_radius_local, p.match_max_hamming)
        all_k = np.r_[np.flatnonzero(frame.point_ids >= 0), kidx]
        all_p = np.r_[frame.point_ids[frame.point_ids >= 0], pids]
        if len(all_p) < p.min_tracked_points:
            return False
        T, all_p, all_k = self._optimise(frame, T, all_p, all_k)
        if p.pose_from_seasoned_points:
            T = self._refit_to_seasoned(frame, T, all_p, all_k)
        self._assign(frame, all_p, all_k)
        if len(all_p) < p.min_tracked_points:
            return False
        # statistics for point culling
        vis_pts = rest
        uv, ok = project_points(mp.pos[vis_pts], T, self.camera)
        mp.visible[vis_pts[ok]] += 1
        mp.visible[matched] += 1
        mp.found[all_p] += 1
        frame.T_cw = T
        self.n_inliers = len(all_p)
        return True

    def _refit_to_seasoned(self, frame: Frame, T: np.ndarray, pids: np.ndarray,
                           kidx: np.ndarray) -> np.ndarray:
        """The pose re-fitted to the inlier points seen by 3 or more keyframes, when there are
        enough of them. A point seen by two keyframes has its depth fixed by one baseline, so
        the error of a keyframe made a frame ago goes straight into it, and frames tracked on
        it move the same wrong way (measured: steps 20 % short right after a keyframe on KITTI);
        a third view over-determines the point. All matches stay assigned to the frame."""
        mp = self.map
        n_obs = np.fromiter((len(mp.obs[q]) for q in pids.tolist()), dtype=np.int64,
                            count=len(pids))
        seasoned = n_obs >= 3
        if seasoned.sum() < self.p.min_tracked_points:
            return T
        T2, _, _ = self._optimise(frame, T, pids[seasoned], kidx[seasoned])
        return T2

    def update_motion(self, frame: Frame) -> None:
        last = self.last_frame
        if last is not None and last.T_cw is not None and frame.T_cw is not None \
                and frame.index - last.index == 1:
            self.velocity = rigid(frame.T_cw @ inv_T(last.T_cw))
        elif frame.T_cw is None:
            self.velocity = None
        self.last_frame = frame

    def pose_from_map(self, frame: Frame, T_guess: np.ndarray, pids: np.ndarray
                      ) -> Optional[np.ndarray]:
        """The pose of a frame that is not being tracked (one seen before the map existed),
        from the points ``pids`` searched around their projections by ``T_guess``: the tracking
        steps without the local map and without touching the map's statistics. None when
        fewer than ``min_tracked_points`` inliers are left."""
        p = self.p
        with self.timers.time("matching"):
            pids_m, kidx, _ = search_by_projection(frame, pids, self.map, T_guess, self.camera,
                                                   2.0 * p.search_radius_motion,
                                                   p.match_max_hamming)
        if len(pids_m) < p.min_tracked_points:
            return None
        T0 = self._ransac_guess(frame, T_guess, pids_m, kidx)
        T, inl, _ = self._optimise(frame, T0, pids_m, kidx)
        return T if len(inl) >= p.min_tracked_points else None

    # ---- PnP fall-back and relocalisation ----
    def neighbours(self, frame: Frame) -> PointNeighbours:
        """The frame's :class:`PointNeighbours` for this map, made on first use in a frame."""
        nb = self._neighbours
        if nb is None or nb.frame is not frame or nb.desc is not self.map.desc:
            nb = self._neighbours = PointNeighbours(frame, self.map.desc)
        return nb

    def pnp_against(self, frame: Frame, kf: KeyFrame, T_guess: Optional[np.ndarray] = None,
                    min_inliers: int = 15):
        mp = self.map
        kf_idx = np.flatnonzero(kf.point_ids >= 0)
        kf_pids = kf.point_ids[kf_idx]
        alive = mp.alive[kf_pids]
        kf_pids = kf_pids[alive]
        if len(kf_pids) < min_inliers:
            return None
        with self.timers.time("matching"):
            pairs = self.neighbours(frame).match(kf_pids, self.p.match_ratio,
                                                 self.p.match_max_hamming)
        if len(pairs) < min_inliers:
            return None
        pids = kf_pids[pairs[:, 0]]
        kidx = pairs[:, 1]
        _, first = np.unique(kidx, return_index=True)
        pids, kidx = pids[first], kidx[first]
        with self.timers.time("pose"):
            ok, rvec, tvec, inl = cv2.solvePnPRansac(
                mp.pos[pids].astype(np.float64), frame.uv[kidx].astype(np.float64),
                self.camera.K, None, iterationsCount=200, reprojectionError=3.0,
                confidence=0.99, flags=cv2.SOLVEPNP_EPNP)
        if not ok or inl is None or len(inl) < min_inliers:
            return None
        inl = inl.ravel()
        R, _ = cv2.Rodrigues(rvec)
        T0 = np.eye(4)
        T0[:3, :3] = R
        T0[:3, 3] = tvec.ravel()
        T, pids_i, kidx_i = self._optimise(frame, T0, pids[inl], kidx[inl])
        if len(pids_i) < min_inliers:
            return None
        # more matches by projection, then refine again
        frame.point_ids[:] = -1
        frame.point_ids[kidx_i] = pids_i
        with self.timers.time("matching"):
            more_p, more_k, _ = search_by_projection(frame, kf_pids, mp, T, self.camera, 8.0,
                                                     self.p.match_max_hamming)
        all_p = np.r_[pids_i, more_p]
        all_k = np.r_[kidx_i, more_k]
        T, all_p, all_k = self._optimise(frame, T, all_p, all_k)
        frame.point_ids[:] = -1
        if len(all_p) < min_inliers:
            return None
        return T, all_p, all_k

    def relocalise(self, frame: Frame, candidates: List[KeyFrame]) -> bool:
        for kf in candidates:
            res = self.pnp_against(frame, kf, min_inliers=self.p.reloc_min_inliers)
            if res is None:
                continue
            T, pids, kidx = res
            self._assign(frame, pids, kidx)
            self.reference = kf
            if self.track_local_map(frame, T):
                self.velocity = None
                return True
            frame.point_ids[:] = -1
        return False


def p_cov(params) -> int:
    return max(1, int(params.covisible_keyframes))


def relative_motion(prev: Frame, frame: Frame, camera: PinholeCamera, ratio: float,
                    max_hamming: int, min_inliers: int = 30
                    ) -> Optional[Tuple[np.ndarray, Optional[np.ndarray]]]:
    """The motion from ``prev``'s camera to ``frame``'s seen in their matches alone, for a
    frame no map point poses: (R, None) when a rotation about the camera centre explains them
    (:func:`pure_rotation`), else (R, unit translation) of their essential matrix (5-point
    RANSAC, 1 px) when it has ``min_inliers``; None when neither. A monocular map cannot grow
    while the camera turns on the spot (no parallax, no new points), so a turn that looks past
    the map loses it whatever the search; this is what is left to measure."""
    pairs = match_knn_ratio(prev.desc, frame.desc, ratio, max_hamming, mutual=True)
    if len(pairs) < min_inliers:
        return None
    p1 = prev.uv[pairs[:, 0]].astype(np.float64)
    p2 = frame.uv[pairs[:, 1]].astype(np.float64)
    R = pure_rotation(p1, p2, camera.K, min_inliers)
    if R is not None:
        return R, None
    E, mask = cv2.findEssentialMat(p1, p2, camera.K, cv2.RANSAC, 0.999, 1.0, 1000)
    if E is None or E.shape != (3, 3) or mask is None or int(mask.sum()) < min_inliers:
        return None
    n, R, t, _ = cv2.recoverPose(E, p1, p2, camera.K, mask=mask.copy())
    if n < min_inliers:
        return None
    return R, t.ravel() / (np.linalg.norm(t) + 1e-12)


def pure_rotation(p1: np.ndarray, p2: np.ndarray, K: np.ndarray, min_inliers: int = 30,
                  max_err_px: float = 3.0) -> Optional[np.ndarray]:
    """The rotation R (second camera = R · first) when matched pixels ``p1`` -> ``p2`` are
    explained by a rotation about the camera centre alone: the infinite homography K R K^-1
    explains, within ``max_err_px``, at least ``min_inliers`` of them and as many as 0.8 of a
    general homography's RANSAC inliers (8 degrees of freedom against 3: translation with
    parallax, or a plane seen from a moving camera, fits the one but not the other); else
    None."""
    p1 = np.asarray(p1, dtype=np.float64)
    p2 = np.asarray(p2, dtype=np.float64)
    if len(p1) < max(4, min_inliers):
        return None
    H, mask = cv2.findHomography(p1, p2, cv2.RANSAC, max_err_px, maxIters=500, confidence=0.99)
    if H is None or mask is None:
        return None
    inl = mask.ravel().astype(bool)
    n_h = int(np.count_nonzero(inl))
    if n_h < min_inliers:
        return None
    Ki = np.linalg.inv(K)
    b1 = np.c_[p1, np.ones(len(p1))] @ Ki.T
    b2 = np.c_[p2, np.ones(len(p2))] @ Ki.T
    b1 /= np.linalg.norm(b1, axis=1, keepdims=True)
    b2 /= np.linalg.norm(b2, axis=1, keepdims=True)
    f, c = np.array([K[0, 0], K[1, 1]]), np.array([K[0, 2], K[1, 2]])
    R = None
    for _ in range(2):  # least-squares rotation (Kabsch) on the homography's inliers, again
        u, _, vt = np.linalg.svd(b2[inl].T @ b1[inl])
        d = np.sign(np.linalg.det(u @ vt))
        R = u @ np.diag([1.0, 1.0, d]) @ vt
        q = b1 @ R.T
        with np.errstate(divide="ignore", invalid="ignore"):
            err = np.linalg.norm(q[:, :2] / q[:, 2:3] * f + c - p2, axis=1)
        inl = (q[:, 2] > 0) & (err < max_err_px)
        if np.count_nonzero(inl) < max(min_inliers, 0.8 * n_h):
            return None
    return R
