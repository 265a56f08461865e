"""Local mapping for each new keyframe: BoW vector, culling of doubtful recent points, new
points from an epipolar-guided search against covisible keyframes (parallax, reprojection and
scale checks), fusion of neighbours' points, local bundle adjustment over a sliding window
(GTSAM, Huber; when threaded, pipelined by :mod:`background_ba`: solved in the worker process
while tracking goes on and applied at a fixed later frame), and culling of redundant
keyframes."""

from typing import Callable, List, Optional

import cv2
import numpy as np

from rescue_vslam.slam.background_ba import BackgroundBa, BaJob
from rescue_vslam.slam.bundle_adjustment import CHI2_2D, local_ba_problem, reprojection_chi2
from rescue_vslam.slam.camera import PinholeCamera
from rescue_vslam.slam.geometry import parallax_deg, project, skew, triangulate
from rescue_vslam.slam.map import KeyFrame, KeyFrameView, Map
from rescue_vslam.slam.tracking import search_by_projection


def search_for_triangulation(kf1, kf2, free1: np.ndarray, free2: np.ndarray, F: np.ndarray,
                             max_hamming: int, ratio: float):
    """Matches between unmatched keypoints of two keyframes, each searched only along its
    epipolar line (within the 95 % band of the second keypoint's scale) and best against
    second best among those candidates; one match per keypoint. Returns (idx1, idx2)."""
    empty = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
    if len(free1) == 0 or len(free2) == 0:
        return empty
    x1 = np.c_[kf1.uv[free1], np.ones(len(free1))]
    lines = x1 @ F.T
    lines /= np.maximum(np.hypot(lines[:, 0], lines[:, 1]), 1e-12)[:, None]
    x2 = np.c_[kf2.uv[free2], np.ones(len(free2))]
    dist = lines.astype(np.float32) @ x2.T.astype(np.float32)
    np.abs(dist, out=dist)
    band = (np.sqrt(3.84) * kf2.sigma[free2]).astype(np.float32)
    mask = (dist < band[None, :]).view(np.uint8)
    d, nn = cv2.batchDistance(kf1.desc[free1], kf2.desc[free2], cv2.CV_32S,
                              normType=cv2.NORM_HAMMING, K=2, mask=mask)
    best, second = d[:, 0].astype(np.int64), d[:, 1].astype(np.int64)
    ok = (nn[:, 0] >= 0) & (best <= max_hamming) & ((nn[:, 1] < 0) | (best < ratio * second))
    a = np.flatnonzero(ok)
    b = nn[a, 0].astype(np.int64)
    # one match per keypoint of kf2: the closest descriptor
    order = np.lexsort((a, best[a]))
    _, first = np.unique(b[order], return_index=True)
    keep = order[first]
    return free1[a[keep]], free2[b[keep]]


class LocalMapper:
    def __init__(self, camera: PinholeCamera, mp: Map, params, timers, vocabulary=None,
                 database=None, ba_runner: Optional[Callable] = None,
                 background: Optional[BackgroundBa] = None) -> None:
        """``ba_runner``: what solves a BA problem (``local_ba_problem``'s arguments in, its
        result out), default ``local_ba_problem`` in this thread; ``background``: the
        pipelined BA of a threaded system, which then gets each keyframe's local BA."""
        self.camera = camera
        self.map = mp
        self.p = params
        self.timers = timers
        self.vocabulary = vocabulary
        self.database = database
        self.ba_runner = ba_runner or (lambda *a: local_ba_problem(*a))
        self.K4 = (camera.fx, camera.fy, camera.cx, camera.cy)
        self.recent_points = []  # type: List[np.ndarray]
        self.protected = set()  # type: set
        self.n_ba = 0
        self.background = background

    # ---- the whole step ----
    def process(self, kf: KeyFrame, run_ba: bool = True) -> None:
        mp = self.map
        self.finish_background_ba()
        if self.vocabulary is not None and kf.words is None:
            with self.timers.time("loop_detection"):
                kf.bow, kf.words = self.vocabulary.bow(kf.desc)
        with mp.lock:
            with self.timers.time("mapping"):
                self.cull_points(kf)
                new = self.triangulate(kf)
                self.recent_points.append(new)
                self.fuse(kf)
        if run_ba:
            if self.background is not None:
                job = self.prepare_ba(kf)
                if job is not None:
                    self.background.start(job, kf.frame_index)
            else:
                self.local_ba(kf)
        with mp.lock:
            with self.timers.time("mapping"):
                self.cull_keyframes(kf)
        if self.database is not None:
            self.database.add(kf.id, kf.bow)

    # ---- points ----
    def cull_points(self, kf: KeyFrame) -> None:
        mp = self.map
        keep = []
        for batch in self.recent_points:
            batch = batch[mp.alive[batch]]
            if len(batch) == 0:
                continue
            ratio = mp.found[batch] / np.maximum(mp.visible[batch], 1)
            n_obs = np.array([len(mp.obs[pid]) for pid in batch])
            age = kf.id - mp.first_kf[batch]
            bad = (ratio < 0.25) | ((age >= 2) & (n_obs <= 2))
            for pid in batch[bad]:
                mp.erase_point(int(pid))
            still = batch[~bad & (age < 3)]
            if len(still):
                keep.append(still)
        self.recent_points = keep

    def triangulate(self, kf: KeyFrame) -> np.ndarray:
        mp, cam = self.map, self.camera
        K = cam.K
        created = []
        neighbours = mp.best_covisible(kf, self.p.triangulation_neighbours)
        c1 = kf.centre
        R1, t1 = kf.T_cw[:3, :3], kf.T_cw[:3, 3]
        min_cos_par = self.p.min_triangulation_parallax_deg
        for nb in neighbours:
            c2 = nb.centre
            baseline = float(np.linalg.norm(c2 - c1))
            if baseline / max(mp.median_depth(nb), 1e-9) < 0.01:
                continue
            f1 = np.flatnonzero(kf.point_ids < 0)
            f2 = np.flatnonzero(nb.point_ids < 0)
            if len(f1) < 10 or len(f2) < 10:
                continue
            R2, t2 = nb.T_cw[:3, :3], nb.T_cw[:3, 3]
            R21 = R2 @ R1.T
            t21 = t2 - R21 @ t1
            Kinv = np.linalg.inv(K)
            F = Kinv.T @ skew(t21) @ R21 @ Kinv
            i1, i2 = search_for_triangulation(kf, nb, f1, f2, F,
                                              self.p.triangulation_max_hamming,
                                              self.p.triangulation_ratio)
            if len(i1) == 0:
                continue
            # linear triangulation in normalised coordinates (pixel-unit DLT is badly scaled)
            X = triangulate(kf.T_cw[:3], nb.T_cw[:3], cam.unproject(kf.uv[i1])[:, :2],
                            cam.unproject(nb.uv[i2])[:, :2])
            finite = np.all(np.isfinite(X), axis=1)
            X = np.where(finite[:, None], X, 0.0)
            uv1, z1 = project(X, self.K4, kf.T_cw)
            uv2, z2 = project(X, self.K4, nb.T_cw)
            good = finite & (z1 > 0) & (z2 > 0)
            e1 = np.sum((uv1 - kf.uv[i1]) ** 2, axis=1) / kf.sigma[i1] ** 2
            e2 = np.sum((uv2 - nb.uv[i2]) ** 2, axis=1) / nb.sigma[i2] ** 2
            par = parallax_deg(X, c1, c2)
            good &= (e1 < CHI2_2D) & (e2 < CHI2_2D) & (par > min_cos_par)
            # scale consistency (ORB-SLAM): distance ratio must agree with the octave ratio
            d1 = np.linalg.norm(X - c1, axis=1)
            d2 = np.linalg.norm(X - c2, axis=1)
            ratio_dist = d2 / np.maximum(d1, 1e-12)
            ratio_oct = kf.scale_factor ** (kf.octave[i1] - nb.octave[i2]).astype(np.float64)
            f = 1.5 * kf.scale_factor
            good &= (ratio_dist * f > ratio_oct) & (ratio_dist < ratio_oct * f)
            # a keypoint may have been taken by an earlier neighbour in this loop
            good &= (kf.point_ids[i1] < 0) & (nb.point_ids[i2] < 0)
            if not np.any(good):
                continue
            i1, i2, X = i1[good], i2[good], X[good]
            ids = mp.add_points(X, kf.desc[i1], kf.octave[i1], kf.id, c1)
            for pid, a, b in zip(ids.tolist(), i1.tolist(), i2.tolist()):
                mp.add_observation(pid, kf, a)
                mp.add_observation(pid, nb, b)
            created.append(ids)
        return np.concatenate(created) if created else np.zeros(0, dtype=np.int64)

    def fuse(self, kf: KeyFrame) -> None:
        """Neighbours' points seen in ``kf`` (and the reverse) become shared observations."""
        mp = self.map
        neighbours = mp.best_covisible(kf, self.p.triangulation_neighbours + 2)
        kv = KeyFrameView(kf)
        own = kf.valid_points()
        for nb in neighbours:
            pts = nb.valid_points()
            pts = np.setdiff1d(pts[mp.alive[pts]], own)
            pids, kidx, _ = search_by_projection(kv, pts, mp, kf.T_cw, self.camera, 3.0,
                                                 min(self.p.match_max_hamming, 64), ratio=0.8)
            for pid, k in zip(pids.tolist(), kidx.tolist()):
                if kf.id not in mp.obs[pid] and kf.point_ids[k] < 0:
                    mp.add_observation(pid, kf, k)
            own = kf.valid_points()
            nv = KeyFrameView(nb)
            mine = np.setdiff1d(own[mp.alive[own]], nb.valid_points())
            pids, kidx, _ = search_by_projection(nv, mine, mp, nb.T_cw, self.camera, 3.0,
                                                 min(self.p.match_max_hamming, 64), ratio=0.8)
            for pid, k in zip(pids.tolist(), kidx.tolist()):
                if nb.id not in mp.obs[pid] and nb.point_ids[k] < 0:
                    mp.add_observation(pid, nb, k)

    # ---- bundle adjustment ----
    def collect_ba(self, kf: KeyFrame, window_size: int, n_fixed: int, all_keyframes: bool = False):
        mp = self.map
        if all_keyframes:
            window = mp.good_keyframes()
        else:
            window = [kf] + mp.best_covisible(kf, window_size - 1)
        win_ids = set(k.id for k in window)
        pts = np.unique(np.concatenate([k.valid_points() for k in window]))
        pts = pts[mp.alive[pts]]
        counts = {k: c for k, c in mp.observers(pts).items()
                  if k not in win_ids and not mp.keyframes[k].bad}
        fixed_ids = sorted(counts, key=lambda k: (-counts[k], k))[:n_fixed]
        kfs = window + [mp.keyframes[k] for k in fixed_ids]
        fixed = np.array([False] * len(window) + [True] * len(fixed_ids))
        first = min(mp.keyframes)
        for i, k in enumerate(kfs):
            if k.id == first:
                fixed[i] = True
        # gauge of a monocular map (7 dof, scale included): always hold at least two keyframes;
        # with one, LM may wander along the free scale direction
        if fixed.sum() < 2:
            for i in np.argsort([k.id for k in kfs]).tolist():
                if fixed.sum() >= 2 or fixed.sum() >= len(kfs) - 1:
                    break
                if not fixed[i] and kfs[i].id != kf.id:
                    fixed[i] = True
        local = {k.id: i for i, k in enumerate(kfs)}
        obs_kf, obs_pt, obs_idx = [], [], []
        keep_pts = []
        for pid in pts.tolist():
            items = [(local[kid], idx) for kid, idx in mp.obs[pid].items() if kid in local]
            if len(items) < 2:
                continue
            j = len(keep_pts)
            keep_pts.append(pid)
            for li, idx in items:
                obs_kf.append(li)
                obs_pt.append(j)
                obs_idx.append(idx)
        pts = np.array(keep_pts, dtype=np.int64)
        obs_kf = np.array(obs_kf, dtype=np.int64)
        obs_pt = np.array(obs_pt, dtype=np.int64)
        obs_idx = np.array(obs_idx, dtype=np.int64)
        uv = np.zeros((len(obs_kf), 2))
        sigma = np.ones(len(obs_kf))
        for li, k in enumerate(kfs):
            sel = np.flatnonzero(obs_kf == li)
            if len(sel):
                uv[sel] = k.uv[obs_idx[sel]]
                sigma[sel] = k.scale_factor ** k.octave[obs_idx[sel]]
        poses = np.array([k.T_cw for k in kfs])
        return kfs, fixed, pts, poses, obs_kf, obs_pt, obs_idx, uv, sigma

    def prepare_ba(self, kf: KeyFrame, all_keyframes: bool = False,
                   iterations: Optional[int] = None) -> Optional[BaJob]:
        """The BA problem around ``kf`` (the whole map when ``all_keyframes``), copied out of
        the map; None when there is nothing to optimise."""
        mp = self.map
        with mp.lock:
            data = self.collect_ba(kf, self.p.ba_window, self.p.ba_fixed, all_keyframes)
            kfs, fixed, pts, poses, obs_kf, obs_pt, obs_idx, uv, sigma = data
            if len(pts) < 10 or fixed.all():
                return None
            args = (poses, fixed, mp.pos[pts].copy(), obs_kf, obs_pt, uv, sigma, self.K4,
                    self.p.ba_huber_px, iterations or self.p.ba_iterations,
                    self.p.ba_first_pass_iterations, self.p.ba_min_relative_decrease, True,
                    self.p.ba_solver)
            return BaJob(kfs, pts, obs_idx, args, mp.correction_version)

    def solve_ba(self, job: BaJob, runner: Optional[Callable] = None):
        with self.timers.time("local_ba"):
            return (runner or self.ba_runner)(*job.args)

    def apply_ba(self, job: BaJob, result) -> None:
        """Optimised poses and points back into the map (those still there), and the
        observations BA found to be outliers removed."""
        mp = self.map
        new_poses, new_pts = result[0], result[1]
        _, fixed, _, obs_kf, obs_pt, uv, sigma = job.args[:7]
        self.n_ba += 1
        with mp.lock:
            if mp.correction_version != job.version:
                return  # a loop correction moved the map meanwhile: this result is stale
            for i, k in enumerate(job.kfs):
                if not fixed[i] and not k.bad:
                    k.T_cw = new_poses[i]
            pts = job.pts
            alive = mp.alive[pts]
            mp.pos[pts[alive]] = new_pts[alive]
            # the points' ranges follow them (ORB-SLAM's UpdateNormalAndDepth after BA)
            mp.update_distance_range(pts[alive])
            e2, z = reprojection_chi2(new_poses, new_pts, obs_kf, obs_pt, uv, sigma, self.K4)
            bad = np.flatnonzero((e2 > CHI2_2D) | (z <= 0))
            for b in bad.tolist():
                pid = int(pts[obs_pt[b]])
                k = job.kfs[obs_kf[b]]
                if mp.alive[pid] and mp.obs[pid].get(k.id) == job.obs_idx[b]:
                    mp.erase_observation(pid, k)

    def local_ba(self, kf: KeyFrame, all_keyframes: bool = False, iterations: Optional[int] = None,
                 runner: Optional[Callable] = None) -> None:
        """The BA around ``kf`` (the whole map when ``all_keyframes``), solved and applied now.
        ``runner`` solves it (``local_ba_problem``'s arguments in, its result out): by default
        this mapper's ``ba_runner`` (the worker process when threaded); ``local_ba_problem``
        itself solves it in this thread."""
        job = self.prepare_ba(kf, all_keyframes, iterations)
        if job is not None:
            self.apply_ba(job, self.solve_ba(job, runner))

    def finish_background_ba(self) -> None:
        """Wait for the BA started at the previous keyframe and apply it."""
        if self.background is not None:
            self.background.finish(self.apply_ba)

    # ---- keyframes ----
    def cull_keyframes(self, kf: KeyFrame) -> None:
        mp = self.map
        first = min(mp.keyframes)
        for nb in mp.best_covisible(kf, 20):
            if nb.id == first or nb.id >= kf.id - 1 or nb.id in self.protected or nb.bad:
                continue
            pids = nb.valid_points()
            pids = pids[mp.alive[pids]]
            if len(pids) == 0:
                continue
            redundant = sum(1 for pid in pids.tolist() if len(mp.obs[pid]) - 1 >= 3)
            if redundant > self.p.redundant_kf_ratio * len(pids):
                parents = [k for k in mp.best_covisible(nb, 5) if k.id != nb.id and not k.bad]
                if not parents:
                    continue
                mp.set_bad(nb, parents[0])
                if self.database is not None:
                    self.database.erase(nb.id)
