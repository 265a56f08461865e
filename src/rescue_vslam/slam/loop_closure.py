"""Loop closing: place recognition through the BoW keyframe database (inverted file),
temporal consistency of candidates, geometric verification by a Sim(3) RANSAC on 3D-3D
matches (Umeyama) with reprojection inliers in both keyframes and guided matching; then one
of:

- a *link*, when the loop's Sim(3) agrees with the map as it is (a small correction in
  rotation, in translation for the keyframe's scene depth and in scale), or when the map as
  it is explains the Sim(3)'s matches about as well (a Sim(3) fitted to the poor depths of a
  wall seen from afar): the loop side's points are fused into the current keyframe's
  neighbourhood, nothing moves (local and final BA take it from there);
- a *correction*, when the Sim(3) is large and confirmed in the current keyframe's
  covisible neighbours:
  the Sim(3) applied to the neighbourhood, map-point fusion, a Sim(3) pose-graph optimisation
  of all keyframes (GTSAM) and points moved with their reference keyframes; then the whole
  map's robust reprojection cost of every observation is compared with the map before, and
  the correction rolled back (map restored exactly) unless it is lower.

``LoopCloser.stats`` counts each outcome."""

from typing import Dict, List, NamedTuple, Optional, Tuple

import numpy as np

from rescue_vslam.slam.bundle_adjustment import optimise_pose_graph, sim3_matrix, sim3_parts
from rescue_vslam.slam.camera import PinholeCamera
from rescue_vslam.slam.features import match_knn_ratio
from rescue_vslam.slam.geometry import camera_centre, inv_T, project, rotation_angle_deg, umeyama
from rescue_vslam.slam.map import KeyFrame, KeyFrameView, Map
from rescue_vslam.slam.place_recognition import KeyframeDatabase, Vocabulary
from rescue_vslam.slam.tracking import search_by_projection

CHI2_LOOP = 9.21


def umeyama_batch(src: np.ndarray, dst: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`~rescue_vslam.slam.geometry.umeyama` with scale on a stack of point sets: src,
    dst (K, N, 3) -> s (K,), R (K, 3, 3), t (K, 3), one stacked SVD for all K. A set whose
    source has no spread gets s = 1, as there."""
    mu_s, mu_d = src.mean(axis=1), dst.mean(axis=1)
    xs, xd = src - mu_s[:, None], dst - mu_d[:, None]
    n = src.shape[1]
    cov = np.einsum("kni,knj->kij", xd, xs) / n
    U, D, Vt = np.linalg.svd(cov)
    d = np.where(np.linalg.det(U) * np.linalg.det(Vt) < 0, -1.0, 1.0)
    R = U @ (Vt * np.stack([np.ones_like(d), np.ones_like(d), d], axis=1)[:, :, None])
    var_s = np.sum(xs ** 2, axis=(1, 2)) / n
    trace = D[:, 0] + D[:, 1] + d * D[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(var_s > 0, trace / np.where(var_s > 0, var_s, 1.0), 1.0)
    t = mu_d - s[:, None] * np.einsum("kij,kj->ki", R, mu_s)
    return s, R, t


def _umeyama_each(P_cur: np.ndarray, P_loop: np.ndarray, samples: np.ndarray
                  ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`umeyama_batch`'s result one sample at a time; s = nan where the fit fails."""
    s = np.full(len(samples), np.nan)
    R = np.tile(np.eye(3), (len(samples), 1, 1))
    t = np.zeros((len(samples), 3))
    for k, sample in enumerate(samples):
        try:
            s[k], R[k], t[k] = umeyama(P_cur[sample], P_loop[sample], with_scale=True)
        except (ValueError, np.linalg.LinAlgError):
            pass
    return s, R, t


def _reprojected_inliers(P: np.ndarray, A: np.ndarray, b: np.ndarray, T_cw: np.ndarray,
                         uv: np.ndarray, sig2: np.ndarray, K4) -> np.ndarray:
    """(K, N) mask: the points P (N, 3) moved by each similarity x -> A_k x + b_k, seen from
    T_cw in front of the camera within chi2(2, 0.99) of ``uv`` (errors over ``sig2``)."""
    fx, fy, cx, cy = K4
    M = T_cw[:3, :3] @ A                       # (K, 3, 3)
    c = b @ T_cw[:3, :3].T + T_cw[:3, 3]       # (K, 3)
    X = np.einsum("nj,kij->kni", P, M) + c[:, None, :]
    z = X[:, :, 2]
    zs = np.maximum(z, 1e-9)
    e = ((fx * X[:, :, 0] / zs + cx - uv[:, 0]) ** 2 +
         (fy * X[:, :, 1] / zs + cy - uv[:, 1]) ** 2) / sig2
    return (e < CHI2_LOOP) & (z > 0)


def sim3_inliers(s: np.ndarray, R: np.ndarray, t: np.ndarray, P_cur: np.ndarray,
                 P_loop: np.ndarray, uv_cur: np.ndarray, uv_loop: np.ndarray,
                 sig2_cur: np.ndarray, sig2_loop: np.ndarray, T_cur: np.ndarray,
                 T_loop: np.ndarray, K4) -> np.ndarray:
    """(K, N) mask of the matches each similarity x -> s_k R_k x + t_k (s (K,), R (K, 3, 3),
    t (K, 3)) explains both ways: the current side's points P_cur moved into the loop keyframe
    (pose T_loop, keypoints uv_loop) and the loop side's P_loop moved back into the current
    one (T_cur, uv_cur), in front of the camera within chi2(2, 0.99), errors over each
    keypoint's squared pyramid scale ``sig2_*``."""
    Rt = np.transpose(R, (0, 2, 1))
    fwd = _reprojected_inliers(P_cur, s[:, None, None] * R, t, T_loop, uv_loop, sig2_loop, K4)
    back = _reprojected_inliers(P_loop, Rt / s[:, None, None],
                                -np.einsum("kij,kj->ki", Rt, t) / s[:, None], T_cur, uv_cur,
                                sig2_cur, K4)
    return fwd & back


def _stacked_parts(*S: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s, R, t) of the 4x4 similarities S, stacked as :func:`sim3_inliers` takes them."""
    parts = [sim3_parts(M) for M in S]
    return (np.array([p[0] for p in parts]), np.array([p[1] for p in parts]),
            np.array([p[2] for p in parts]))


def sim3_ransac(P_cur: np.ndarray, P_loop: np.ndarray, kf: KeyFrame, idx_cur: np.ndarray,
                cand: KeyFrame, idx_loop: np.ndarray, K4, rng: np.random.Generator,
                iterations: int = 300) -> Tuple[Optional[np.ndarray], np.ndarray]:
    """Similarity S (4x4) with P_loop ~ S(P_cur), inliers by reprojection in both keyframes:
    ``iterations`` 3-point samples (drawn one by one from ``rng``), each one's Umeyama fit
    and inliers computed for all samples at once, the first with the most inliers refitted
    on them."""
    n = len(P_cur)
    best_inl = np.zeros(n, dtype=bool)
    if n < 3:
        return None, best_inl
    P_cur = np.asarray(P_cur, dtype=np.float64)
    P_loop = np.asarray(P_loop, dtype=np.float64)
    views = (P_cur, P_loop, kf.uv[idx_cur], cand.uv[idx_loop], kf.sigma[idx_cur] ** 2,
             cand.sigma[idx_loop] ** 2, kf.T_cw, cand.T_cw, K4)
    samples = np.array([rng.choice(n, 3, replace=False) for _ in range(iterations)])
    best_count = 0
    chunk = max(1, 200000 // n)  # hypotheses per block: (chunk, n, 3) arrays stay small
    for k0 in range(0, len(samples), chunk):
        idx = samples[k0:k0 + chunk]
        try:
            s, R, t = umeyama_batch(P_cur[idx], P_loop[idx])
        except np.linalg.LinAlgError:  # an SVD that did not converge: sample by sample
            s, R, t = _umeyama_each(P_cur, P_loop, idx)
        ok = np.isfinite(s) & (s > 0)
        if not ok.any():
            continue
        inl = sim3_inliers(s[ok], R[ok], t[ok], *views)
        counts = inl.sum(axis=1)
        j = int(np.argmax(counts))
        if counts[j] > best_count:
            best_count = int(counts[j])
            best_inl = inl[j]
    if best_count < 3:
        return None, best_inl
    s, R, t = umeyama(P_cur[best_inl], P_loop[best_inl], with_scale=True)
    S = sim3_matrix(s, R, t)
    return S, sim3_inliers(*_stacked_parts(S), *views)[0]


class Sim3Fit(NamedTuple):
    """How well a loop's Sim(3) explains its matches (:func:`assess_sim3`)."""
    inliers: np.ndarray           # mask over the matches: chi2(2, 0.99) in both keyframes
    identity_inliers: np.ndarray  # the same with the map as it is (no correction)


def assess_sim3(S: np.ndarray, P_cur: np.ndarray, P_loop: np.ndarray, uv_cur: np.ndarray,
                uv_loop: np.ndarray, sig_cur: np.ndarray, sig_loop: np.ndarray,
                T_cur: np.ndarray, T_loop: np.ndarray, K4) -> Sim3Fit:
    """The matches that S explains, reprojecting the current side's points into the loop
    keyframe and the loop side's into the current keyframe (errors in units of each keypoint's
    pyramid scale), and those that the identity explains: the two keyframes' relative pose and
    points as the map has them now. A Sim(3) fitted 3D-3D to points whose depths are poor (a
    wall triangulated from afar) can be far from the identity while the identity explains the
    same matches: then the matches cannot tell a correction from none."""
    both = sim3_inliers(*_stacked_parts(S, np.eye(4)), np.asarray(P_cur, float),
                        np.asarray(P_loop, float), uv_cur, uv_loop,
                        np.asarray(sig_cur, float) ** 2, np.asarray(sig_loop, float) ** 2,
                        T_cur, T_loop, K4)
    return Sim3Fit(both[0], both[1])


def sim3_change(S: np.ndarray, T_cw: np.ndarray, depth: float) -> Tuple[float, float, float]:
    """How far the similarity S moves a keyframe of pose ``T_cw`` and median scene depth
    ``depth``: (rotation in degrees, its camera centre's shift in units of ``depth``, |log s|)."""
    s, R, _ = sim3_parts(S)
    C = camera_centre(T_cw)
    shift = float(np.linalg.norm((S[:3, :3] @ C + S[:3, 3]) - C)) / max(depth, 1e-12)
    return rotation_angle_deg(R), shift, abs(float(np.log(s)))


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
        # verified: candidates whose Sim(3) passed; linked: loops the map agreed with (fused,
        # nothing moved); unconfirmed: corrections not seen by enough covisible neighbours;
        # corrected / rolled_back: corrections kept / undone
        self.stats = {k: 0 for k in ("verified", "linked", "unconfirmed", "corrected",
                                     "rolled_back")}  # type: Dict[str, int]
        self.last_costs = None  # type: Optional[Tuple[float, float]]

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

    def verify(self, kf: KeyFrame, cand: KeyFrame) -> Optional["LoopMatch"]:
        """The loop's Sim(3) between ``kf`` and ``cand``, refined on its inliers'
        reprojection, with its guided matches; None when too few matches support it."""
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
        fit = assess_sim3(S, Pc[inl], Pl[inl], kf.uv[ic[inl]], cand.uv[il[inl]],
                          kf.sigma[ic[inl]], cand.sigma[il[inl]], kf.T_cw, cand.T_cw, self.K4)
        n_inl = int(fit.inliers.sum())
        if n_inl < p.loop_min_inliers:
            return None
        # guided matching: the loop side's points seen from the corrected current keyframe
        n_guided = self._guided_matches(kf, cand, S)
        if n_guided < max(p.loop_min_inliers, n_inl):
            return None
        return LoopMatch(cand, S, n_guided, n_inl, int(fit.identity_inliers.sum()))

    def _guided_matches(self, kf: KeyFrame, cand: KeyFrame, S: np.ndarray,
                        loop_pts: Optional[np.ndarray] = None) -> int:
        """How many of the loop side's points ``kf`` sees where S puts it."""
        mp = self.map
        T_corr = se3_in_corrected_world(kf.T_cw, S)
        if loop_pts is None:
            loop_pts = self._group_points(cand)
        view = KeyFrameView(kf, np.full(len(kf.uv), -1, dtype=np.int64))
        pids, _, _ = search_by_projection(view, loop_pts, mp, T_corr, self.camera, 6.0, 64,
                                          ratio=0.9)
        return len(pids)

    def _group_points(self, cand: KeyFrame) -> np.ndarray:
        mp = self.map
        group = [cand] + mp.best_covisible(cand, 8)
        pts = np.unique(np.concatenate([k.valid_points() for k in group]))
        return pts[mp.alive[pts]]

    def _cand_side(self, cand: KeyFrame) -> set:
        return {cand.id} | set(self.map.covisibility(cand, 15))

    def is_consistent(self, kf: KeyFrame, match: "LoopMatch") -> bool:
        """Does the loop agree with the map's current relative pose of the two keyframes: a
        Sim(3) too small to be worth moving the map for, or matches that the map as it is
        explains in both keyframes about as well as the Sim(3) does (at least
        ``loop_consistent_inlier_ratio`` of its inliers: the matches cannot tell the two
        apart, so nothing is moved)?"""
        p = self.p
        rot, shift, dscale = sim3_change(match.S, kf.T_cw, self.map.median_depth(kf))
        if (rot <= p.loop_consistent_rotation_deg and shift <= p.loop_consistent_translation
                and dscale <= p.loop_consistent_scale):
            return True
        return match.identity_inliers >= max(p.loop_min_inliers,
                                             p.loop_consistent_inlier_ratio * match.inliers)

    def confirmations(self, kf: KeyFrame, cand: KeyFrame, S: np.ndarray) -> int:
        """Covisible neighbours of ``kf`` (outside the loop side) that see, where S puts them,
        as many of the loop side's points as a loop needs: each one a keyframe pair that agrees
        with the loop's Sim(3)."""
        p = self.p
        cand_side = self._cand_side(cand)
        loop_pts = self._group_points(cand)
        n = 0
        for other in self.map.best_covisible(kf, 2 * p.loop_confirmations + 2):
            if other.id in cand_side:
                continue
            if self._guided_matches(other, cand, S, loop_pts) >= p.loop_min_inliers:
                n += 1
                if n >= p.loop_confirmations:
                    break
        return n

    def process(self, kf: KeyFrame) -> bool:
        """Detect and, when verified, close a loop at ``kf`` (a link or a correction that was
        kept); True when one was closed."""
        p = self.p
        if kf.id - self.last_loop_kf < p.loop_min_keyframe_gap // 2:
            return False
        with self.timers.time("loop_detection"):
            with self.map.lock:
                cands = self.candidates(kf)
                found = None
                for cand in cands:
                    self.attempts += 1
                    res = self.verify(kf, cand)
                    if res is None:
                        continue
                    self.stats["verified"] += 1
                    if self.is_consistent(kf, res):
                        found = ("link", res)
                        break
                    if self.confirmations(kf, cand, res.S) < p.loop_confirmations:
                        self.stats["unconfirmed"] += 1
                        continue
                    found = ("correct", res)
                    break
        if found is None:
            return False
        kind, res = found
        with self.timers.time("loop_correction"):
            with self.map.lock:
                if kind == "link":
                    self.link(kf, res.cand)
                    closed = True
                else:
                    closed = self.correct(kf, res.cand, res.S)
        self.last_loop_kf = kf.id
        self.groups = []
        return closed

    # ---- correction ----
    def _loop_group(self, kf: KeyFrame, cand: KeyFrame,
                    cand_side: Optional[set] = None) -> List[KeyFrame]:
        """``kf`` and its covisible keyframes, less the loop side (``cand_side``, made here
        when not given)."""
        mp = self.map
        group = [kf] + [k for k in mp.best_covisible(kf, 30) if k.id != cand.id]
        if cand_side is None:
            cand_side = self._cand_side(cand)
        return [k for k in group if k.id not in cand_side]

    def _fuse(self, group: List[KeyFrame], cand: KeyFrame) -> None:
        """The loop side's points fused into the group's keyframes, at their poses now."""
        mp = self.map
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

    def _record(self, kf: KeyFrame, cand: KeyFrame) -> None:
        kf.loop_edges.add(cand.id)
        cand.loop_edges.add(kf.id)
        self.map.loops.append((kf.id, cand.id))

    def link(self, kf: KeyFrame, cand: KeyFrame) -> None:
        """A loop the map already agrees with: its points fused, nothing moved."""
        self._fuse(self._loop_group(kf, cand), cand)
        self._record(kf, cand)
        self.stats["linked"] += 1

    def correct(self, kf: KeyFrame, cand: KeyFrame, S: np.ndarray) -> bool:
        """Close the loop by S (see the module); False, and the map as it was, when the
        corrected map's reprojection cost is higher than before."""
        mp = self.map
        snap = MapSnapshot.take(mp)
        good = [k for k in mp.good_keyframes()]
        S_before = {k.id: inv_T(k.T_cw) for k in good}   # camera->world, scale 1
        cand_side = self._cand_side(cand)
        group = self._loop_group(kf, cand, cand_side)
        S_init = dict(S_before)
        for g in group:
            S_init[g.id] = S @ S_before[g.id]
        for g in group:
            g.T_cw = se3_in_corrected_world(g.T_cw, S)
        # fuse the loop side's points into the group
        self._fuse(group, cand)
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
        # a loop closure never makes the map worse: every observation (those the fusion made
        # included) against the map before and after the correction
        huber = self.p.ba_huber_px
        before = reprojection_cost(mp, good, snap.pos, snap.poses, self.K4, huber)
        after = reprojection_cost(mp, good, mp.pos, {k.id: k.T_cw for k in good}, self.K4,
                                  huber)
        self.last_costs = (before, after)
        if not after < before:
            snap.restore(mp)
            self.stats["rolled_back"] += 1
            return False
        self._record(kf, cand)
        mp.correction_version += 1
        self.stats["corrected"] += 1
        return True


class LoopMatch(NamedTuple):
    """A verified loop candidate."""
    cand: KeyFrame
    S: np.ndarray            # the current keyframe's world -> the loop keyframe's
    matches: int             # guided matches in the current keyframe
    inliers: int             # the Sim(3)'s inliers (reprojection in both keyframes)
    identity_inliers: int    # of its matches, those the map as it is explains as well


def reprojection_cost(mp: Map, keyframes: List[KeyFrame], pos: np.ndarray,
                      poses: Dict[int, np.ndarray], K4, huber: float) -> float:
    """The Huber cost (squared error in units of the keypoint's pyramid scale, linear past
    ``huber``) of every observation of the alive points in ``keyframes``, with the points at
    ``pos`` and the keyframes at ``poses`` (id -> T_cw). A point behind a camera costs as a
    100-scale error."""
    total = 0.0
    for kf in keyframes:
        idx = np.flatnonzero(kf.point_ids >= 0)
        if len(idx) == 0:
            continue
        pids = kf.point_ids[idx]
        keep = mp.alive[pids]
        idx, pids = idx[keep], pids[keep]
        uv, z = project(pos[pids], K4, poses[kf.id])
        e = np.sqrt(np.sum((uv - kf.uv[idx]) ** 2, axis=1)) / kf.sigma[idx]
        e = np.where(z > 0, e, 100.0)
        total += float(np.sum(np.where(e <= huber, 0.5 * e * e, huber * (e - 0.5 * huber))))
    return total


class MapSnapshot:
    """What a loop correction changes in a map (keyframe poses and point ids; the points'
    positions, ranges, observations and liveness), to put it back exactly."""

    def __init__(self) -> None:
        self.poses = {}  # type: Dict[int, np.ndarray]
        self.point_ids = {}  # type: Dict[int, np.ndarray]

    @classmethod
    def take(cls, mp: Map) -> "MapSnapshot":
        snap = cls()
        n = mp.n_points
        snap.n = n
        for k in mp.good_keyframes():
            snap.poses[k.id] = k.T_cw.copy()
            snap.point_ids[k.id] = k.point_ids.copy()
        snap.pos = mp.pos.copy()
        snap.arrays = {name: getattr(mp, name)[:n].copy()
                       for name in ("dmax", "alive", "visible", "found", "ref_kf")}
        snap.obs = [dict(o) for o in mp.obs[:n]]
        return snap

    def restore(self, mp: Map) -> None:
        n = self.n
        for k, T in self.poses.items():
            kf = mp.keyframes[k]
            kf.T_cw = T.copy()
            kf.point_ids[:] = self.point_ids[k]
        mp.pos[:n] = self.pos[:n]
        for name, arr in self.arrays.items():
            getattr(mp, name)[:n] = arr
        mp.obs[:n] = [dict(o) for o in self.obs]
