"""A loop closure never makes the map worse (issue 23, 5): the loop closer's decisions on small
maps built in code (keyframes on a circle looking out at a ring of points, no rendering), with
and without drift: a loop the map agrees with is linked, not corrected; a drifted loop is
corrected and the map's error drops; a wrong Sim(3) is rolled back and leaves the map exactly
as it was; a far wall seen along its normal does not fix a Sim(3)'s scale."""

import math

import numpy as np
import pytest

from rescue_vslam.slam import PinholeCamera, load_params
from rescue_vslam.slam.bundle_adjustment import sim3_matrix, sim3_parts
from rescue_vslam.slam.features import Frame
from rescue_vslam.slam.geometry import camera_centre, inv_T, so3_exp
from rescue_vslam.slam.loop_closure import LoopCloser, reprojection_cost, sim3_change
from rescue_vslam.slam.map import Map
from rescue_vslam.slam.place_recognition import KeyframeDatabase, vocabulary_for
from rescue_vslam.slam.timing import StageTimers

W, H, F = 640, 480, 500.0
K4 = (F, F, (W - 1) / 2.0, (H - 1) / 2.0)
CAMERA = PinholeCamera(F, F, K4[2], K4[3], W, H)
N_KF = 44            # keyframes every 9 deg: one lap is 40, the last 4 see the first 4's place
STEP_DEG = 9.0


def _yaw_pose_wc(theta: float, radius: float = 1.0) -> np.ndarray:
    """Camera-to-world on a circle of ``radius`` at angle theta, looking outwards (y down)."""
    c, s = math.cos(theta), math.sin(theta)
    T = np.eye(4)
    T[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    T[:3, 3] = [radius * s, 0.0, radius * c]
    return T


def _drift(theta: float, scale_per_lap: float, yaw_deg_per_lap: float) -> np.ndarray:
    """The similarity that takes the true world to the map's at trajectory angle theta."""
    f = theta / (2 * math.pi)
    R = so3_exp(np.array([0.0, math.radians(yaw_deg_per_lap) * f, 0.0]))
    return sim3_matrix(math.exp(math.log(scale_per_lap) * f), R, np.zeros(3))


class Built:
    def __init__(self, mp, truth_wc, closer, kf, cand):
        self.map, self.truth_wc, self.closer, self.kf, self.cand = mp, truth_wc, closer, kf, cand

    def centre_error(self) -> float:
        """RMS distance of the keyframes' centres from the truth (the map's frame is the
        truth's at keyframe 0, which never moves)."""
        err = [np.linalg.norm(camera_centre(k.T_cw) - self.truth_wc[k.id][:3, 3])
               for k in self.map.good_keyframes()]
        return float(np.sqrt(np.mean(np.square(err))))


def build_map(scale_per_lap: float = 1.0, yaw_deg_per_lap: float = 0.0, seed: int = 0,
              depth_bias: float = 0.0, **overrides) -> Built:
    """Keyframes on a 1 m circle looking out at points on a 6 m ring (heights +-1.5 m) and at
    clutter between 3 and 5 m (depth spread), each point seen by the keyframes within 5 steps
    that see it in the image (4 steps at most). The last lap's keyframes have map points of their own (the
    duplicates a loop fuses). The map is the truth moved by ``_drift`` at each point's middle
    keyframe and each keyframe's angle; keypoints are the true projections + 0.5 px noise.
    ``depth_bias``: the last lap's points are that much farther along the last keyframe's
    rays (a poor triangulation: they still project where that keyframe sees them)."""
    rng = np.random.default_rng(seed)
    n_wall, n_clutter = 1600, 700
    a = rng.uniform(0, 2 * math.pi, n_wall + n_clutter)
    r = np.concatenate([np.full(n_wall, 6.0), rng.uniform(3.0, 5.0, n_clutter)])
    y = rng.uniform(-1.5, 1.5, n_wall + n_clutter)
    P = np.stack([r * np.sin(a), y, r * np.cos(a)], axis=1)
    desc = rng.integers(0, 256, (len(P), 32), dtype=np.uint8)
    thetas = [math.radians(STEP_DEG * k) for k in range(N_KF)]
    truth_wc = [_yaw_pose_wc(t) for t in thetas]
    lap = [0 if k < N_KF - 4 else 1 for k in range(N_KF)]
    drifts = [_drift(t, scale_per_lap, yaw_deg_per_lap) for t in thetas]
    # which keyframe sees which point (in the image, 0.5-12 m)
    seen = []
    for T in truth_wc:
        Tcw = inv_T(T)
        Xc = P @ Tcw[:3, :3].T + Tcw[:3, 3]
        z = Xc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = K4[0] * Xc[:, 0] / z + K4[2]
            v = K4[1] * Xc[:, 1] / z + K4[3]
        ok = (z > 0.5) & (z < 12) & (u >= 2) & (u < W - 2) & (v >= 2) & (v < H - 2)
        seen.append((ok, np.stack([u, v], axis=1)))
    mp = Map()
    kfs = []
    for k in range(N_KF):
        ok, uv = seen[k]
        idx = np.flatnonzero(ok)
        kp = uv[idx] + rng.normal(0, 0.5, (len(idx), 2))
        d = desc[idx].copy()
        flips = rng.integers(0, 32, (len(idx), 2))
        d[np.arange(len(idx)), flips[:, 0]] ^= np.uint8(1 << 3)
        frame = Frame(k, 0.1 * k, kp, np.zeros(len(idx), dtype=np.int64), d, 1.2, (W, H))
        # the map's pose: the truth seen through this keyframe's drift
        D = drifts[k]
        s, R, t = sim3_parts(D)
        T_wc = np.eye(4)
        T_wc[:3, :3] = R @ truth_wc[k][:3, :3]
        T_wc[:3, 3] = s * (R @ truth_wc[k][:3, 3]) + t
        kf = mp.add_keyframe(frame, inv_T(T_wc))
        kf.phys = idx  # keypoint -> physical point
        kfs.append(kf)
    # map points: one per physical point and lap, at its first keyframe's drift
    for L in (0, 1):
        members = [k for k in range(N_KF) if lap[k] == L]
        for j in range(len(P)):
            obs = [k for k in members if seen[k][0][j]]
            # a point spans consecutive keyframes (at most 4 steps from its first), placed with
            # the drift of the middle one (the map is consistent where it is seen)
            obs = [k for k in obs if k - obs[0] <= 4] if obs else []
            if len(obs) < 2:
                continue
            mid = obs[len(obs) // 2]
            D = drifts[mid]
            pos = (D[:3, :3] @ P[j] + D[:3, 3])[None]
            if L == 1 and depth_bias:
                c = kfs[-1].centre
                pos = c + (pos - c) * (1.0 + depth_bias)
            first = kfs[obs[0]]
            pid = int(mp.add_points(pos, desc[j][None], np.zeros(1, dtype=np.int64), first.id,
                                    first.centre)[0])
            for k in obs:
                mp.add_observation(pid, kfs[k], int(np.flatnonzero(kfs[k].phys == j)[0]))
    values = {"threaded": False}
    values.update(overrides)
    params = load_params(overrides=values)
    vocab = vocabulary_for(params)
    closer = LoopCloser(CAMERA, mp, params, StageTimers(), vocab, KeyframeDatabase(vocab))
    kf, cand = kfs[-1], kfs[N_KF - 40]   # the last keyframe is back at the first one's place
    return Built(mp, truth_wc, closer, kf, cand)


def _state(mp: Map):
    n = mp.n_points
    return ({k: kf.T_cw.copy() for k, kf in mp.keyframes.items()},
            {k: kf.point_ids.copy() for k, kf in mp.keyframes.items()},
            mp.pos[:n].copy(), mp.alive[:n].copy(), [dict(o) for o in mp.obs[:n]])


def _same_state(a, b) -> bool:
    return (all(np.array_equal(a[0][k], b[0][k]) for k in a[0])
            and all(np.array_equal(a[1][k], b[1][k]) for k in a[1])
            and np.array_equal(a[2], b[2]) and np.array_equal(a[3], b[3]) and a[4] == b[4])


def _only(built: Built):
    """The loop closer sees the one candidate (place recognition is not under test here)."""
    built.closer.candidates = lambda kf: [built.cand]
    return built.closer


def test_a_loop_the_map_agrees_with_is_linked_and_nothing_moves():
    built = build_map(seed=1)
    poses = {k: kf.T_cw.copy() for k, kf in built.map.keyframes.items()}
    alive = built.map.n_alive()
    closer = _only(built)
    assert closer.process(built.kf)
    assert closer.stats["linked"] == 1 and closer.stats["corrected"] == 0, closer.stats
    assert built.map.loops == [(built.kf.id, built.cand.id)]
    assert built.map.correction_version == 0
    assert all(np.array_equal(kf.T_cw, poses[k]) for k, kf in built.map.keyframes.items())
    # the duplicates were fused into the loop side's points: the two sides now share points
    assert built.map.n_alive() < alive - 50
    assert built.cand.id in built.map.covisibility(built.kf)


def test_a_drifted_loop_is_corrected_and_the_error_drops():
    """10 % scale and 3 deg of drift over the lap: a correction, kept; the map's reprojection
    cost falls, and so do the keyframes' errors (the current keyframe's most)."""
    built = build_map(scale_per_lap=1.1, yaw_deg_per_lap=3.0, seed=2)
    before = built.centre_error()
    truth = built.truth_wc[built.kf.id][:3, 3]
    kf_before = np.linalg.norm(camera_centre(built.kf.T_cw) - truth)
    closer = _only(built)
    assert closer.process(built.kf)
    assert closer.stats["corrected"] == 1 and closer.stats["linked"] == 0, closer.stats
    cost_before, cost_after = closer.last_costs
    assert cost_after < 0.5 * cost_before
    after = built.centre_error()
    kf_after = np.linalg.norm(camera_centre(built.kf.T_cw) - truth)
    print("drifted loop: keyframe centre error %.3f -> %.3f m (current keyframe %.3f -> %.3f)"
          % (before, after, kf_before, kf_after))
    assert after < before and kf_after < 0.85 * kf_before
    assert built.map.correction_version == 1
    assert built.map.loops == [(built.kf.id, built.cand.id)]


def test_a_wrong_sim3_is_rolled_back_and_the_map_is_unchanged():
    built = build_map(seed=3)
    mp, closer = built.map, built.closer
    state = _state(mp)
    # a 25 % scale change about the loop keyframe and half a metre sideways: what a far wall
    # seen along its normal allows
    C = built.cand.centre
    S = sim3_matrix(0.75, np.eye(3), 0.25 * C + np.array([0.5, 0.0, 0.0]))
    assert sim3_change(S, built.kf.T_cw, mp.median_depth(built.kf))[2] > 0.2
    assert not closer.correct(built.kf, built.cand, S)
    assert closer.stats["rolled_back"] == 1
    before, after = closer.last_costs
    assert after >= before
    assert _same_state(state, _state(mp))
    assert mp.loops == [] and mp.correction_version == 0
    # and the same Sim(3) is not confirmed by the current keyframe's neighbours
    assert closer.confirmations(built.kf, built.cand, S) == 0


def test_the_reprojection_cost_sees_the_loop_gap():
    built = build_map(scale_per_lap=1.1, yaw_deg_per_lap=3.0, seed=4)
    mp = built.map
    good = mp.good_keyframes()
    poses = {k.id: k.T_cw for k in good}
    base = reprojection_cost(mp, good, mp.pos, poses, K4, 2.45)
    # observations of the loop side's points made in the current keyframe at its keypoints:
    # what a fusion does; with the drift between them they cost far more than the map's own
    side = set(built.cand.point_ids[built.cand.point_ids >= 0].tolist())
    n = 0
    for k, pid in enumerate(built.kf.point_ids.tolist()):
        j = built.kf.phys[k]
        match = [q for q in side if built.cand.phys[np.flatnonzero(built.cand.point_ids == q)[0]]
                 == j]
        if match and pid >= 0:
            mp.replace_point(pid, match[0])
            n += 1
    assert n > 30
    fused = reprojection_cost(mp, good, mp.pos, poses, K4, 2.45)
    assert fused > 2 * base


def test_a_sim3_fitted_to_poor_depths_is_not_followed():
    """The issue's case: the current side's points are 15 % too far along the rays they were
    seen on (a poor triangulation), so the 3D-3D Sim(3) wants a 14 % rescale, while the map as
    it is explains the matches' reprojections in both keyframes: linked, nothing moved."""
    built = build_map(seed=5, depth_bias=0.15)
    closer = _only(built)
    res = closer.verify(built.kf, built.cand)
    assert res is not None
    rot, shift, dscale = sim3_change(res.S, built.kf.T_cw, built.map.median_depth(built.kf))
    assert dscale > 2 * closer.p.loop_consistent_scale, (rot, shift, dscale)
    assert res.identity_inliers >= closer.p.loop_consistent_inlier_ratio * res.inliers
    poses = {k: kf.T_cw.copy() for k, kf in built.map.keyframes.items()}
    assert closer.process(built.kf)
    assert closer.stats["linked"] == 1 and closer.stats["corrected"] == 0, closer.stats
    assert all(np.array_equal(kf.T_cw, poses[k]) for k, kf in built.map.keyframes.items())


@pytest.mark.parametrize("bias", [0.15, 0.3])
def test_a_confirmed_sim3_on_poor_depths_is_rolled_back(bias):
    """The same loop without the identity test (and with depths so poor that the map as it
    is explains few matches): the neighbours confirm the Sim(3) (they share the poor
    points), the correction raises the map's reprojection cost, and it is undone."""
    built = build_map(seed=5, depth_bias=bias, loop_consistent_inlier_ratio=1.0)
    state = _state(built.map)
    closer = _only(built)
    res = closer.verify(built.kf, built.cand)
    assert not closer.is_consistent(built.kf, res)
    assert closer.confirmations(built.kf, built.cand, res.S) >= closer.p.loop_confirmations
    assert not closer.process(built.kf)
    assert closer.stats["rolled_back"] == 1, closer.stats
    assert _same_state(state, _state(built.map))
