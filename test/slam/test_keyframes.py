"""The keyframe policy: translation, rotation and frame-count reasons, and no keyframe on the
frame right after one (its local BA still running) unless the track is weak, once the map is
past its first keyframes."""

import numpy as np
from hypothesis import given, settings, strategies as st

from rescue_vslam.slam.features import Frame
from rescue_vslam.slam.keyframes import KeyframePolicy
from rescue_vslam.slam.map import Map
from rescue_vslam.params.loader import load_params
from slam_helpers import pose_from_rotvec

PARAMS = load_params()


def _frame(index, T_cw):
    f = Frame(index, index / 10.0, np.zeros((0, 2)), np.zeros(0, dtype=np.int64),
              np.zeros((0, 32), dtype=np.uint8), 1.2, (640, 480))
    f.T_cw = T_cw
    return f


def _map_with_keyframes(n):
    """A map of ``n`` keyframes at frames 0..n-1 along x; the last one is returned too."""
    mp = Map()
    kf = None
    for i in range(n):
        T_cw = pose_from_rotvec([0, 0, 0], [-0.01 * i, 0, 0])
        kf = mp.add_keyframe(_frame(i, T_cw), T_cw)
    return mp, kf


def _reasons(mp, last_kf, gap, move, n_tracked, turn_deg=0.0, params=PARAMS):
    """Reasons for a frame ``gap`` frames after ``last_kf``, moved ``move`` along x from it."""
    x0 = -last_kf.T_cw[0, 3]
    T = pose_from_rotvec([0, np.radians(turn_deg), 0], [0, 0, 0]) @ \
        pose_from_rotvec([0, 0, 0], [-(x0 + move), 0, 0])
    policy = KeyframePolicy(params)  # median depth 1: translation threshold kf_max_translation
    return policy.reasons(_frame(last_kf.frame_index + gap, T), last_kf, None, mp, n_tracked,
                          mapper_idle=True)


def test_translation_rotation_and_frame_count_each_make_a_keyframe():
    mp, kf = _map_with_keyframes(2)
    thr = PARAMS.kf_max_translation
    assert _reasons(mp, kf, 3, 0.5 * thr, 500) == []
    assert _reasons(mp, kf, 3, 1.5 * thr, 500) == ["translation"]
    assert _reasons(mp, kf, 3, 0.0, 500, turn_deg=PARAMS.kf_max_rotation_deg + 1) == ["rotation"]
    assert _reasons(mp, kf, PARAMS.kf_max_frames, 0.0, 500) == ["max_frames"]


@settings(max_examples=60, deadline=None)
@given(n_kf=st.integers(1, 9), gap=st.integers(1, 4), n_tracked=st.integers(0, 400),
       min_frames=st.integers(1, 3), start=st.integers(0, 8))
def test_no_keyframe_sooner_than_min_frames_unless_weak_or_the_map_is_young(
        n_kf, gap, n_tracked, min_frames, start):
    params = PARAMS.replace(kf_min_frames=min_frames, kf_min_frames_from=start)
    mp, kf = _map_with_keyframes(n_kf)
    got = _reasons(mp, kf, gap, 2.0 * params.kf_max_translation, n_tracked, params=params)
    weak = n_tracked < 2 * params.min_tracked_points
    held = gap < min_frames and not weak and n_kf >= start
    assert got == ([] if held else ["translation"])


def test_the_default_holds_the_frame_after_a_keyframe_in_a_grown_map_only():
    assert PARAMS.kf_min_frames == 2
    strong = 4 * PARAMS.min_tracked_points
    weak = 2 * PARAMS.min_tracked_points - 1
    move = 2.0 * PARAMS.kf_max_translation
    young, young_kf = _map_with_keyframes(PARAMS.kf_min_frames_from - 1)
    grown, grown_kf = _map_with_keyframes(PARAMS.kf_min_frames_from)
    assert _reasons(young, young_kf, 1, move, strong) == ["translation"]
    assert _reasons(grown, grown_kf, 1, move, strong) == []
    assert _reasons(grown, grown_kf, 1, move, weak) == ["translation"]
    assert _reasons(grown, grown_kf, 2, move, strong) == ["translation"]
