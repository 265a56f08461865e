"""Map points' scale-invariance range (the distances at which their descriptor can be matched):
it must follow the map when a bundle adjustment or a loop correction rescales it."""

import numpy as np
from hypothesis import given, settings, strategies as st

from rescue_vslam.slam.camera import PinholeCamera
from rescue_vslam.slam.features import Frame
from rescue_vslam.slam.map import Map
from rescue_vslam.slam.tracking import search_by_projection
from slam_helpers import pose_from_rotvec

CAM = PinholeCamera(500.0, 500.0, 320.0, 240.0, 640, 480)
SF = 1.2


def _frame(index, T_cw, X, desc, octave):
    Pc = X @ T_cw[:3, :3].T + T_cw[:3, 3]
    uv = CAM.project(Pc)
    return Frame(index, 0.1 * index, uv, octave, desc, SF, (CAM.width, CAM.height))


def _scene(seed, n=150):
    """A map of two keyframes that see ``n`` points, and a third frame to track; the points are
    created in keyframe 0 at the pyramid level ``octave`` of their keypoint there."""
    rng = np.random.default_rng(seed)
    X = np.c_[rng.uniform(-2, 2, n), rng.uniform(-1.5, 1.5, n), rng.uniform(3, 8, n)]
    desc = rng.integers(0, 256, (n, 32), dtype=np.uint8)
    octave = rng.integers(0, 4, n)
    T0, T1 = np.eye(4), pose_from_rotvec([0, 0.02, 0], [-0.2, 0, -0.1])
    mp = Map(scale_factor=SF, n_levels=8)
    kf0 = mp.add_keyframe(_frame(0, T0, X, desc, octave), T0)
    kf1 = mp.add_keyframe(_frame(1, T1, X, desc, octave), T1)
    ids = mp.add_points(X, desc, octave, kf0.id, kf0.centre)
    for pid, k in zip(ids.tolist(), range(n)):
        mp.add_observation(pid, kf0, k)
        mp.add_observation(pid, kf1, k)
    T2 = pose_from_rotvec([0, 0.03, 0.01], [-0.3, 0.05, -0.25])
    return mp, ids, _frame(2, T2, X, desc, octave), T2


def _rescale(mp, T, s):
    """What a bundle adjustment free in scale (or a Sim(3) loop correction) may do."""
    n = mp.n_points
    mp.pos[:n] *= s
    for kf in mp.keyframes.values():
        kf.T_cw[:3, 3] *= s
    T = T.copy()
    T[:3, 3] *= s
    return T


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10 ** 6), log_s=st.floats(-3.2, 3.2).filter(lambda v: abs(v) > 0.7))
def test_search_by_projection_finds_the_same_matches_in_a_rescaled_map_once_ranges_follow(
        seed, log_s):
    mp, ids, frame, T = _scene(seed)
    before = search_by_projection(frame, ids, mp, T, CAM, 15.0, 80)
    assert len(before[0]) >= 0.9 * len(ids)
    T_s = _rescale(mp, T, float(np.exp(log_s)))
    stale = search_by_projection(frame, ids, mp, T_s, CAM, 15.0, 80)
    # a factor of 2 or more is enough to lose most points with the ranges left as they were
    assert len(stale[0]) < 0.5 * len(before[0])
    mp.update_distance_range(ids)
    after = search_by_projection(frame, ids, mp, T_s, CAM, 15.0, 80)
    assert sorted(zip(after[0].tolist(), after[1].tolist())) == \
        sorted(zip(before[0].tolist(), before[1].tolist()))


def test_the_range_follows_the_reference_keyframe_when_the_first_is_culled():
    mp, ids, _, _ = _scene(3)
    kf0, kf1 = mp.keyframes[0], mp.keyframes[1]
    octave1 = np.arange(len(ids)) % 3     # keyframe 1 saw the points at other levels
    kf1.octave = octave1
    kf2 = mp.add_keyframe(_frame(5, np.eye(4), mp.pos[ids], mp.desc[ids], octave1), np.eye(4))
    for pid, k in zip(ids.tolist(), range(len(ids))):
        mp.add_observation(pid, kf2, k)
        mp.erase_observation(pid, kf0)
    assert mp.alive[ids].all() and (mp.ref_kf[ids] == kf1.id).all()
    mp.update_distance_range(ids)
    dist = np.linalg.norm(mp.pos[ids] - kf1.centre, axis=1)
    assert np.allclose(mp.dmax[ids], dist * SF ** octave1)
    assert not np.allclose(octave1, mp.octave[ids])   # not the creating keypoint's level


def _range_ratio(mp, ids):
    """Each point's stored farthest matching distance over the one its reference keyframe's
    geometry gives now (1 where the range follows the map)."""
    ratios = []
    for pid in ids.tolist():
        kf = mp.keyframes.get(int(mp.ref_kf[pid]))
        idx = mp.obs[pid].get(kf.id) if kf is not None else None
        if idx is None:
            continue
        want = np.linalg.norm(mp.pos[pid] - kf.centre) * SF ** kf.octave[idx]
        ratios.append(mp.dmax[pid] / want)
    return np.array(ratios)


def test_ranges_follow_the_map_when_the_two_view_ba_moves_its_scale(
        straight_seq, synthetic_camera, monkeypatch):
    """The two-view BA at initialisation holds only the first keyframe, so the map at any scale
    is an optimum of it. On KITTI copies it came back at 0.08-0.65 of its size; the ranges
    stayed, so the next frames' projection search dropped most points (a copy played
    backwards at 5 Hz found 2 of 329 and was lost for good at frame 3). Here the BA's answer
    is shrunk tenfold on purpose, which leaves every reprojection as it was."""
    import rescue_vslam.slam.system as system_module
    from rescue_vslam.slam import SlamSystem, load_params
    real = system_module.local_ba_problem

    def shrunk(T_cw, fixed, *args):
        assert np.allclose(T_cw[fixed], np.eye(4))  # the first keyframe: the world origin
        poses, points, e0, e1 = real(T_cw, fixed, *args)
        poses = poses.copy()
        poses[:, :3, 3] *= 0.1
        return poses, points * 0.1, e0, e1

    monkeypatch.setattr(system_module, "local_ba_problem", shrunk)
    at_start = _spy_on_bootstrap(monkeypatch)
    system = SlamSystem(synthetic_camera, load_params(overrides={"threaded": False}))
    try:
        for i, img in enumerate(straight_seq.images[:12]):
            system.process(img, i / 10.0)
        assert len(at_start) == 1
        ratio = at_start[0][1]  # the map as the start left it
        assert len(ratio) > 100
        assert np.allclose(ratio, 1.0, rtol=1e-9), np.median(ratio)
        init = system.status().init_frame
        assert init is not None and init < 8
        states = system.state_history()
        assert all(s == "TRACKING" for s in states[init:]), states
    finally:
        system.close()


def _spy_on_bootstrap(monkeypatch):
    """A list that gets (the map, the range ratios of its points) from every map started:
    the map as Map.bootstrap leaves it, and the map a run works on from then on."""
    from rescue_vslam.slam.map import Map
    started = []
    real = Map.bootstrap

    def bootstrap(self, *args, **kwargs):
        boot = real(self, *args, **kwargs)
        if boot is not None:
            started.append((self, _range_ratio(self, np.flatnonzero(self.alive[: self.n_points]))))
        return boot

    monkeypatch.setattr(Map, "bootstrap", bootstrap)
    return started


def test_ranges_follow_the_points_that_bundle_adjustment_moved(straight_seq, synthetic_camera,
                                                               monkeypatch):
    """ORB-SLAM updates a point's distance range after every BA that moves it; at the end of a
    run each point's range is the one its reference keyframe's geometry gives."""
    from slam_helpers import run_system
    started = _spy_on_bootstrap(monkeypatch)
    system = run_system(straight_seq, synthetic_camera)
    mp = started[-1][0]  # the map the run ended with
    assert system.status().bundle_adjustments >= 3
    ratio = _range_ratio(mp, np.flatnonzero(mp.alive[: mp.n_points]))
    assert len(ratio) > 300
    assert np.allclose(ratio, 1.0, rtol=1e-9), (np.min(ratio), np.max(ratio))
