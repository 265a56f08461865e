"""The start of a map: Map.bootstrap (the map from the two views, the two-view BA, the scale)
and Tracker.start_from (tracking starts at the second view with the two views' motion)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rescue_vslam.slam.camera import PinholeCamera
from rescue_vslam.slam.features import Frame
from rescue_vslam.slam.geometry import inv_T, project
from rescue_vslam.slam.map import Map
from slam_helpers import pose_from_rotvec

CAM = PinholeCamera(500.0, 500.0, 320.0, 240.0, 640, 480)
SF = 1.2


def _two_views(seed, n=120):
    rng = np.random.default_rng(seed)
    X = np.c_[rng.uniform(-2, 2, n), rng.uniform(-1.5, 1.5, n), rng.uniform(3, 8, n)]
    T1 = pose_from_rotvec(rng.normal(0, 0.02, 3), [rng.uniform(-0.5, 0.5), 0.0, -0.3])
    desc = rng.integers(0, 256, (n, 32), dtype=np.uint8)
    octave = rng.integers(0, 4, n)
    frames = []
    for index, T in ((0, np.eye(4)), (4, T1)):
        uv, _ = project(X, CAM.K4, T)
        frames.append(Frame(index, 0.1 * index, uv, octave, desc, SF, (CAM.width, CAM.height)))
    return X, T1, frames[0], frames[1]


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10 ** 6), depth=st.sampled_from([1.0, 2.5, 12.0]),
       ba_scale=st.floats(0.08, 3.0))
def test_bootstrap_leaves_a_map_whose_median_depth_is_the_requested_scale(seed, depth, ba_scale):
    """Whatever scale the two-view BA leaves (it holds only the first keyframe), the map comes
    out with the first keyframe's median depth at ``depth``, every projection as it was and
    every point's range taken from the map as it is then."""
    X, T1, first, second = _two_views(seed)
    n = len(X)
    mp = Map(scale_factor=SF, n_levels=8)
    seen = []

    def two_view_ba(kf1):  # a BA that moves the free scale
        seen.append(kf1)
        mp.pos[: mp.n_points] *= ba_scale
        kf1.T_cw[:3, 3] *= ba_scale

    idx = np.arange(n)
    boot = mp.bootstrap(first, second, T1, X, idx, idx, two_view_ba, depth, min_points=n // 2)
    assert boot is not None and seen == [boot.second]
    kf0, kf1 = boot.first, boot.second
    assert boot.n_alive == n and len(boot.point_ids) == n
    assert sorted(mp.keyframes) == [kf0.id, kf1.id]
    assert np.array_equal(kf0.T_cw, np.eye(4)) and np.array_equal(first.T_cw, np.eye(4))
    assert mp.median_depth(kf0) == pytest.approx(depth, rel=1e-12)
    assert np.median(mp.pos[boot.point_ids, 2]) == pytest.approx(depth, rel=1e-12)
    for kf, frame in ((kf0, first), (kf1, second)):
        assert np.array_equal(kf.point_ids, boot.point_ids)
        uv, _ = project(mp.pos[boot.point_ids], CAM.K4, kf.T_cw)
        assert np.allclose(uv, frame.uv, atol=1e-9)
    # ranges: distance to the reference keyframe (the second) times its pyramid scale
    want = np.linalg.norm(mp.pos[boot.point_ids] - kf1.centre, axis=1) * SF ** second.octave
    assert np.allclose(mp.dmax[boot.point_ids], want, rtol=1e-12)
    assert all(mp.obs[p] == {kf0.id: k, kf1.id: k} for k, p in enumerate(boot.point_ids))


def test_bootstrap_gives_up_when_the_two_view_ba_leaves_too_few_points():
    X, T1, first, second = _two_views(5)
    mp = Map(scale_factor=SF, n_levels=8)

    def two_view_ba(kf1):  # the BA finds most points to be outliers
        for pid in kf1.valid_points()[10:].tolist():
            mp.erase_point(pid)

    idx = np.arange(len(X))
    assert mp.bootstrap(first, second, T1, X, idx, idx, two_view_ba, 1.0, min_points=11) is None
    assert not mp.keyframes and mp.n_alive() == 0


def test_start_from_sets_the_motion_model_from_the_two_views():
    """The tracker starts at the second view: that frame takes the keyframe's pose and
    points, is the last frame, the keyframe the reference, and the velocity is the two views'
    motion per frame (repeated over the span it gives their motion)."""
    from rescue_vslam.slam import load_params
    from rescue_vslam.slam.timing import StageTimers
    from rescue_vslam.slam.tracking import Tracker
    step = pose_from_rotvec([0.004, -0.01, 0.002], [0.02, -0.01, -0.15])
    T0 = pose_from_rotvec([0.1, 0.2, -0.05], [0.3, -0.2, 1.0])  # anywhere, not only the origin
    span = 5
    T1 = np.linalg.matrix_power(step, span) @ T0
    mp = Map(scale_factor=SF, n_levels=8)
    X, _, first, second = _two_views(7)
    second.index = first.index + span
    kf0, kf1 = mp.add_keyframe(first, T0), mp.add_keyframe(second, T1)
    kf1.point_ids[:] = np.arange(len(X))
    tracker = Tracker(CAM, mp, load_params(overrides={"threaded": False}), StageTimers())
    assert tracker.velocity is None and tracker.last_frame is None
    tracker.start_from(second, kf0, kf1, 87)
    assert tracker.last_frame is second and tracker.reference is kf1
    assert tracker.n_inliers == 87
    assert np.array_equal(second.T_cw, kf1.T_cw) and second.T_cw is not kf1.T_cw
    assert np.array_equal(second.point_ids, kf1.point_ids) and second.point_ids is not kf1.point_ids
    np.testing.assert_allclose(tracker.velocity, step, atol=1e-12)
    np.testing.assert_allclose(np.linalg.matrix_power(tracker.velocity, span),
                               kf1.T_cw @ inv_T(kf0.T_cw), atol=1e-12)
    # the next frame's prediction is one more step
    np.testing.assert_allclose(tracker.velocity @ second.T_cw,
                               np.linalg.matrix_power(step, span + 1) @ T0, atol=1e-12)
