"""Loop closing: place recognition through the BoW keyframe database (inverted file),
temporal consistency of candidates, geometric verification by a Sim(3) RANSAC on 3D-3D
matches (Umeyama) with reprojection inliers and guided matching, then correction: the loop's
Sim(3) applied to the current keyframe's neighbourhood, map-point fusion, a Sim(3) pose-graph
optimisation of all keyframes (GTSAM) and points moved with their reference keyframes."""

from typing import List, Optional, Tuple

import numpy as np

from rescue_vslam.slam.bundle_adjustment import optimise_pose_graph, sim3_matrix, sim3_parts
from rescue_vslam.slam.camera import PinholeCamera
from rescue_vslam.slam.features import match_knn_ratio
from rescue_vslam.slam.geometry import camera_centre, inv_T, project, umeyama
from rescue_vslam.slam.map import KeyFrame, KeyFrameView, Map
from rescue_vslam.slam.place_recognition import KeyframeDatabase, Vocabulary
from rescue_vslam.slam.tracking import search_by_projection

CHI2_LOOP = 9.21


def sim3_ransac(P_cur: np.ndarray, P_loop: np.ndarray, kf: KeyFrame, idx_cur: np.ndarray,
                cand: KeyFrame, idx_loop: np.ndarray, K4, rng: np.random.Generator,
                iterations: int = 300) -> Tuple[Optional[np.ndarray], np.ndarray]:
    """Similarity S (4x4) with P_loop ~ S(P_cur), inliers by reprojection in both keyframes."""
    n = len(P_cur)
    best_inl = np.zeros(n, dtype=bool)
    if n < 3:
        return None, best_inl
    s_cur = kf.sigma[idx_cur] ** 2
    s_loop = cand.sigma[idx_loop] ** 2

    def inliers(S):
        s, R, t = sim3_parts(S)
        Xl = (s * (P_cur @ R.T)) + t
        uv1, z1 = project(Xl, K4, cand.T_cw)
        Si = inv_sim3(S)
        si, Ri, ti = sim3_parts(Si)
        Xc = (si * (P_loop @ Ri.T)) + ti
        uv2, z2 = project(Xc, K4, kf.T_cw)
        e1 = np.sum((uv1 - cand.uv[idx_loop]) ** 2, axis=1) / s_loop
        e2 = np.sum((uv2 - kf.uv[idx_cur]) ** 2, axis=1) / s_cur
        return (e1 < CHI2_LOOP) & (e2 < CHI2_LOOP) & (z1 > 0) & (z2 > 0)

    for _ in range(iterations):
        sample = rng.choice(n, 3, replace=False)
        try:
            s, R, t = umeyama(P_cur[sample], P_loop[sample], with_scale=True)
        except (ValueError, np.linalg.LinAlgError):
            continue
        if not np.isfinite(s) or s <= 0:
            continue
        inl = inliers(sim3_matrix(s, R, t))
        if inl.sum() > best_inl.sum():
            best_inl = inl
    if best_inl.sum() < 3:
        return None, best_inl
    s, R, t = umeyama(P_cur[best_inl], P_loop[best_inl], with_scale=True)
    S = sim3_matrix(s, R, t)
    return S, inliers(S)


def inv_sim3(S: np.ndarray) -> np.ndarray:
    s, R, t = sim3_parts(S)
    return sim3_matrix(1.0 / s, R.T, -(R.T @ t) / s)


def se3_in_corrected_world(T_cw: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Camera pose (world->camera, SE3) once the world is mapped by the similarity S."""
    s, Rs, ts = sim3_parts(S)
    C = camera_centre(T_cw)
    R_new = T_cw[:3, :3] @ Rs.T
    C_new = s * Rs @ C + ts
    T = np.eye(4)
    T[:3, :3] = R_new
    T[:3, 3] = -R_new @ C_new
    return T


class LoopCloser:
    def __init__(self, camera: PinholeCamera, mp: Map, params, timers,
                 vocabulary: Vocabulary, database: KeyframeDatabase, seed: int = 0) -> None:
        self.camera = camera
        self.map = mp
        self.p = params
        self.timers = timers
        self.vocabulary = vocabulary
        self.database = database
        self.K4 = (camera.fx, camera.fy, camera.cx, camera.cy)
        self.rng = np.random.default_rng(seed)
        self.groups = []  # type: List[Tuple[set, int]]
        self.last_loop_kf = -10 ** 9
        self.attempts = 0

    # ---- detection ----
    def candidates(self, kf: KeyFrame) -> List[KeyFrame]:
        mp, p = self.map, self.p
        if len(self.database) < p.loop_min_keyframe_gap or not kf.bow:
            self.groups = []
            return []
        cov = mp.covisibility(kf)
        min_cov = 1.0
        for k in cov:
            other = mp.keyframes[k]
            if other.bow:
                min_cov = min(min_cov, Vocabulary.score(kf.bow, other.bow))
        if not cov:
            min_cov = 0.0
        exclude = set(cov) | {k for k in self.database.vectors if k > kf.id - p.loop_min_keyframe_gap}
        exclude.add(kf.id)
        found = self.database.query(kf.bow, exclude, max(p.loop_min_score, min_cov), 5)
        out = []
        new_groups = []
        for kid, _score in found:
            cand = mp.keyframes[kid]
            if cand.bad:
                continue
            group = {kid} | set(mp.covisibility(cand, 15))
            count = 0
            for g, c in self.groups:
                if g & group:
                    count = max(count, c + 1)
            new_groups.append((group, count))
            if count + 1 >= p.loop_consistency:
                out.append(cand)
        self.groups = new_groups
        return out

    def verify(self, kf: KeyFrame, cand: KeyFrame) -> Optional[Tuple[np.ndarray, int]]:
        mp, p = self.map, self.p
        i_cur = np.flatnonzero(kf.point_ids >= 0)
        i_loop = np.flatnonzero(cand.point_ids >= 0)
        if len(i_cur) < p.loop_min_inliers or len(i_loop) < p.loop_min_inliers:
            return None
        pairs = match_knn_ratio(kf.desc[i_cur], cand.desc[i_loop], 0.75, 64, mutual=True)
        if len(pairs) < p.loop_min_inliers:
            return None
        ic, il = i_cur[pairs[:, 0]], i_loop[pairs[:, 1]]
        Pc = mp.pos[kf.point_ids[ic]]
        Pl = mp.pos[cand.point_ids[il]]
        S, inl = sim3_ransac(Pc, Pl, kf, ic, cand, il, self.K4, self.rng)
        if S is None or inl.sum() < p.loop_min_inliers:
            return None
        # guided matching: the loop side's points seen from the corrected current keyframe
        T_corr = se3_in_corrected_world(kf.T_cw, S)
        loop_pts = self._group_points(cand)
        view = KeyFrameView(kf, np.full(len(kf.uv), -1, dtype=np.int64))
        pids, _, _ = search_by_projection(view, loop_pts, mp, T_corr, self.camera, 6.0, 64,
                                          ratio=0.9)
        if len(pids) < max(p.loop_min_inliers, int(inl.sum())):
            return None
        return S, len(pids)

    def _group_points(self, cand: KeyFrame) -> np.ndarray:
        mp = self.map
        group = [cand] + mp.best_covisible(cand, 8)
        pts = np.unique(np.concatenate([k.valid_points() for k in group]))
        return pts[mp.alive[pts]]

    def process(self, kf: KeyFrame) -> bool:
        """Detect and, when verified, close a loop at ``kf``; True when one was closed."""
        if kf.id - self.last_loop_kf < self.p.loop_min_keyframe_gap // 2:
            return False
        with self.timers.time("loop_detection"):
            with self.map.lock:
                cands = self.candidates(kf)
                found = None
                for cand in cands:
                    self.attempts += 1
                    res = self.verify(kf, cand)
                    if res is not None:
                        found = (cand, res[0])
                        break
        if found is None:
            return False
        with self.timers.time("loop_correction"):
            with self.map.lock:
                self.correct(kf, found[0], found[1])
        self.last_loop_kf = kf.id
        self.groups = []
        return True

    # ---- correction ----
    def correct(self, kf: KeyFrame, cand: KeyFrame, S: np.ndarray) -> None:
        mp = self.map
        good = [k for k in mp.good_keyframes()]
        S_before = {k.id: inv_T(k.T_cw) for k in good}   # camera->world, scale 1
        group = [kf] + [k for k in mp.best_covisible(kf, 30) if k.id != cand.id]
        cand_side = {cand.id} | set(mp.covisibility(cand, 15))
        group = [k for k in group if k.id not in cand_side]
        S_init = dict(S_before)
        for g in group:
            S_init[g.id] = S @ S_before[g.id]
        for g in group:
            g.T_cw = se3_in_corrected_world(g.T_cw, S)
        # fuse the loop side's points into the group
        loop_pts = self._group_points(cand)
        for g in group:
            view = KeyFrameView(g, g.point_ids)
            pids, kidx, _ = search_by_projection(view, loop_pts, mp, g.T_cw, self.camera, 4.0,
                                                 64, ratio=0.9, only_free=False)
            for pid, k in zip(pids.tolist(), kidx.tolist()):
                cur = int(g.point_ids[k])
                if cur == pid or not mp.alive[pid]:
                    continue
                if cur >= 0:
                    mp.replace_point(cur, pid)
                elif g.id not in mp.obs[pid]:
                    mp.add_observation(pid, g, k)
        # pose graph: chronological chain + strong covisibility + loop edges
        good = [k for k in mp.good_keyframes()]
        ids = sorted(k.id for k in good)
        edges = []
        for a, b in zip(ids[:-1], ids[1:]):
            edges.append((a, b, inv_sim3(S_before[a]) @ S_before[b], 10.0))
        group_ids = set(g.id for g in group)
        for k in good:
            for o, c in mp.covisibility(k, 100).items():
                if o > k.id and not (k.id in group_ids) ^ (o in group_ids):
                    edges.append((k.id, o, inv_sim3(S_before[k.id]) @ S_before[o], 1.0))
        loop_pairs = set()
        for g in group:
            for o in mp.covisibility(g, 15):
                if o in cand_side:
                    loop_pairs.add((o, g.id))
        loop_pairs.add((cand.id, kf.id))
        for a, b in sorted(loop_pairs):
            edges.append((a, b, inv_sim3(S_init[a]) @ S_init[b], 10.0))
        fixed = [ids[0]]
        if cand.id != ids[0]:
            fixed.append(cand.id)
        S_new = optimise_pose_graph({k: S_init[k] for k in ids}, edges, fixed)
        # keyframe poses and points follow
        for k in good:
            sn, Rn, tn = sim3_parts(S_new[k.id])
            T = np.eye(4)
            T[:3, :3] = Rn.T
            T[:3, 3] = -Rn.T @ tn
            k.T_cw = T
        n = mp.n_points
        alive = np.flatnonzero(mp.alive[:n])
        refs = mp.ref_kf[alive]
        for r in np.unique(refs).tolist():
            if r not in S_new:  # reference keyframe culled: the point keeps its position
                continue
            sel = alive[refs == r]
            M = S_new[r] @ inv_sim3(S_before[r])
            mp.pos[sel] = mp.pos[sel] @ M[:3, :3].T + M[:3, 3]
            mp.update_distance_range(sel)
        kf.loop_edges.add(cand.id)
        cand.loop_edges.add(kf.id)
        mp.loops.append((kf.id, cand.id))
        mp.correction_version += 1
