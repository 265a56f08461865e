"""The whole SLAM on rendered sequences with exact ground truth."""

import numpy as np
import pytest

import synthetic
from slam_helpers import BLANK, run_system, trajectory_ate


def _path_length(poses):
    return float(np.sum(np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)))


@pytest.fixture(scope="module")
def straight_run(straight_seq, synthetic_camera):
    return run_system(straight_seq, synthetic_camera)


def test_initialises_within_a_few_frames(straight_run):
    assert straight_run.status().init_frame is not None
    assert straight_run.status().init_frame <= 6
    assert straight_run.state_history()[0] == "INITIALISING"
    assert "TRACKING" in straight_run.state_history()


def test_straight_run_ate_small(straight_run, straight_seq):
    res, idx = trajectory_ate(straight_run, straight_seq.poses)
    assert len(idx) >= 0.9 * len(straight_seq.poses)
    length = _path_length(straight_seq.poses)
    assert res.rmse < 0.05 * length, (res.rmse, length)
    assert straight_run.status().keyframes >= 3
    assert straight_run.status().map_points > 300


@pytest.mark.parametrize("mapping_thread", [False, True])
def test_threaded_straight_run(straight_seq, synthetic_camera, mapping_thread):
    """The threaded layouts (pipelined BA; and local mapping in its own thread) track the
    straight run as well as the synchronous one."""
    system = run_system(straight_seq, synthetic_camera, threaded=True,
                        local_mapping_thread=mapping_thread)
    res, idx = trajectory_ate(system, straight_seq.poses)
    assert len(idx) >= 0.9 * len(straight_seq.poses)
    assert res.rmse < 0.05 * _path_length(straight_seq.poses), res.rmse
    assert system.status().bundle_adjustments >= 2  # BAs came back from the worker, applied


def test_deterministic_with_fixed_seed(straight_seq, synthetic_camera, straight_run):
    again = run_system(straight_seq, synthetic_camera)
    a = np.array([T for _, _, T in straight_run.trajectory()])
    b = np.array([T for _, _, T in again.trajectory()])
    assert a.shape == b.shape
    assert np.allclose(a, b, atol=1e-9)
    assert again.status().map_points == straight_run.status().map_points


def test_relocalises_after_blackout(blackout_seq, synthetic_camera):
    """Tracking is lost over the blank frames and found again by relocalisation right after.
    The map has 5 keyframes when the images go (one every 2-8 frames of this run), which the
    young-map reset (at most ``reset_when_lost_keyframes: 5``, ORB-SLAM's rule; tested below)
    would drop and start again from: this test is about relocalisation, so the reset is off."""
    statuses = []
    system = run_system(blackout_seq, synthetic_camera, statuses, reset_when_lost_keyframes=0)
    states = system.state_history()
    assert statuses[BLANK[0] - 1].keyframes >= 4  # the map's keyframes when the images go
    assert all(states[i] == "LOST" for i in BLANK)
    assert system.status().relocalisations, states
    first = system.status().relocalisations[0]
    assert BLANK[-1] < first <= BLANK[-1] + 5
    after = [i for i, _, _ in system.trajectory() if i > BLANK[-1]]
    assert len(after) >= 0.8 * (len(blackout_seq.poses) - BLANK[-1] - 1)
    res, _ = trajectory_ate(system, blackout_seq.poses)
    assert res.rmse < 0.05 * _path_length(blackout_seq.poses)


@pytest.mark.parametrize("max_age", [8, 20])
def test_frames_seen_while_initialising_get_poses_from_the_new_map(straight_seq, synthetic_camera,
                                                                   max_age):
    """A parallax bar the run reaches late (4 deg: 9-10 frames of this run, depending on the
    matches). With a reference at most 8 frames old, the first reference (frame 0) is dropped
    before it gets there and the map starts from a reference of frame 20 or later: the frames
    before it are tracked backwards from the new map and those between its two views posed on
    it. With 20 frames allowed, the map starts from frame 0 and the frames between are posed.
    Online those frames had no pose (the states say so); the trajectory has them, each near
    the truth."""
    system = run_system(straight_seq, synthetic_camera, init_min_parallax_deg=4.0,
                        init_max_reference_age=max_age)
    ref = system.keyframe_trajectory()[0][0]  # the first keyframe: the map's first view
    init = system.status().init_frame
    assert init - ref >= 5 and (ref >= 20 if max_age == 8 else ref == 0), (ref, init)
    assert all(s == "INITIALISING" for s in system.state_history()[:init])
    res, idx = trajectory_ate(system, straight_seq.poses)
    assert idx == sorted(set(idx))
    assert len(idx) >= 0.9 * len(straight_seq.poses) and idx[0] <= 2
    length = _path_length(straight_seq.poses)
    assert res.rmse < 0.05 * length
    est = np.array([T[:3, 3] for _, _, T in system.trajectory()])
    err = np.linalg.norm(res.align(est) - straight_seq.poses[idx, :3, 3], axis=1)
    before_map = np.array(idx) < init
    assert before_map.sum() >= init - 2
    assert err[before_map].max() < 0.05 * length


@pytest.fixture(scope="module")
def early_blackout_seq():
    """A turn looking outwards (6 deg a frame) with 10 blank frames right after the start:
    when the images come back the camera looks at walls the young map has never seen."""
    return synthetic.make_sequence(synthetic.loop_poses(60, overlap=0.0), seed=2,
                                   blank=tuple(range(6, 16)))


def test_a_young_map_lost_for_good_is_dropped_and_slam_starts_again(early_blackout_seq,
                                                                    synthetic_camera):
    """ORB-SLAM's reset: lost with at most `reset_when_lost_keyframes` keyframes and not
    relocalised, the map is dropped and this frame is the new initialisation's reference.
    Without it the run stays lost until the turn brings the first walls back (frame 56)."""
    seq = early_blackout_seq
    kept = run_system(seq, synthetic_camera, reset_when_lost_keyframes=0)
    assert not kept.status().resets and all(s == "LOST" for s in kept.state_history()[6:50])
    system = run_system(seq, synthetic_camera)
    assert system.status().resets == (6,)
    assert 16 <= system.status().init_frame <= 20
    idx = [i for i, _, _ in system.trajectory()]
    assert min(idx) >= 16                   # the first map's poses went with it
    assert len(idx) >= 0.9 * (len(seq.poses) - 16)
    res, _ = trajectory_ate(system, seq.poses)
    assert res.rmse < 0.05 * _path_length(seq.poses[16:])


def test_frames_are_refitted_to_the_final_map_at_the_end(straight_seq, synthetic_camera,
                                                         straight_run):
    """At the end every tracked frame that is not a keyframe is re-fitted to the final map:
    the trajectory gets closer to the truth, the keyframes do not move, and a frame whose
    stored pose is pushed off comes back to the map's pose for it."""
    without = run_system(straight_seq, synthetic_camera, final_frame_refinement=False)
    with_fit, _ = trajectory_ate(straight_run, straight_seq.poses)
    no_fit, _ = trajectory_ate(without, straight_seq.poses)
    assert with_fit.rmse < no_fit.rmse, (with_fit.rmse, no_fit.rmse)
    a = np.array([T for _, _, T in straight_run.keyframe_trajectory()])
    b = np.array([T for _, _, T in without.keyframe_trajectory()])
    assert a.shape == b.shape and np.allclose(a, b, atol=1e-12)

    kf_frames = {i for i, _, _ in straight_run.keyframe_trajectory()}
    saved = list(straight_run.frames)
    k = next(n for n, (i, _, _, _) in enumerate(saved)
             if i not in kf_frames and i in straight_run._frame_matches)
    i, t, ref, T_rel = saved[k]
    push = np.eye(4)
    push[:3, 3] = [0.05, -0.03, 0.04]  # 5 % of the run's length
    try:
        straight_run.frames[k] = (i, t, ref, push @ T_rel)
        assert straight_run.refine_frame_poses() >= 0.8 * (len(saved) - len(kf_frames))
        assert np.allclose(straight_run.frames[k][3], T_rel, atol=1e-4)
    finally:
        straight_run.frames[:] = saved


def test_only_the_latest_frames_keep_their_matches_for_the_refit(straight_seq, synthetic_camera,
                                                                 monkeypatch):
    """The matches kept for the re-fit are bounded (a robot's run is long): the latest
    ``MAX_REFINED_FRAMES`` frames only; older frames keep their online pose."""
    import rescue_vslam.slam.system as slam_system
    monkeypatch.setattr(slam_system, "MAX_REFINED_FRAMES", 5)
    system = run_system(straight_seq, synthetic_camera)
    kept = list(system._frame_matches)
    assert kept == [i for i, _, _, _ in system.frames][-5:]
    assert kept[-1] == len(straight_seq.poses) - 1


def test_the_motion_model_starts_from_the_two_views_motion(straight_seq, synthetic_camera,
                                                            monkeypatch):
    """Right after the start the tracker predicts the next frame with the two views' motion
    per frame (not with no motion), and that prediction lands near the pose then tracked.
    (The tracker's velocity is seen through a spy on Tracker.start_from; the rest through the
    system's status and keyframe poses.)"""
    from rescue_vslam.slam import SlamSystem, load_params
    from rescue_vslam.slam.geometry import camera_centre, inv_T
    from rescue_vslam.slam.tracking import Tracker
    started = []
    real = Tracker.start_from

    def start_from(self, frame, first, second, n_inliers):
        real(self, frame, first, second, n_inliers)
        started.append(self.velocity)

    monkeypatch.setattr(Tracker, "start_from", start_from)
    system = SlamSystem(synthetic_camera, load_params(overrides={"threaded": False}))
    try:
        i = 0
        while system.status().init_frame is None:
            system.process(straight_seq.images[i], i / 10.0)
            i += 1
        (i0, _, T_wc0), (i1, _, T_wc1) = system.keyframe_trajectory()
        assert i1 == system.status().init_frame
        span = i1 - i0
        assert len(started) == 1
        v = started[0]
        assert v is not None
        np.testing.assert_allclose(np.linalg.matrix_power(v, span), inv_T(T_wc1) @ T_wc0,
                                   atol=1e-9)
        T_last = inv_T(T_wc1)  # the frame at the second view: the last one tracked
        predicted = v @ T_last
        T_wc = system.process(straight_seq.images[i], i / 10.0)
        assert T_wc is not None and system.status().state.value == "TRACKING"
        tracked = inv_T(T_wc)
        miss = np.linalg.norm(camera_centre(predicted) - camera_centre(tracked))
        step = np.linalg.norm(camera_centre(T_last) - camera_centre(tracked))
        assert miss < 0.2 * step, (miss, step)
    finally:
        system.close()


def test_status_tells_where_the_run_stands_after_every_frame(straight_seq, synthetic_camera):
    """SlamSystem.status(): a frozen record of the run after each frame, consistent with the
    state history, the trajectories and the map points the system gives."""
    from rescue_vslam.slam import SlamStatus, TrackingState, load_params
    statuses = []
    system = run_system(straight_seq, synthetic_camera, statuses)
    assert all(isinstance(s, SlamStatus) for s in statuses)
    with pytest.raises(AttributeError):
        statuses[-1].keyframes = 0
    states = system.state_history()
    assert [s.frames for s in statuses] == list(range(1, len(straight_seq.images) + 1))
    assert [s.state.value for s in statuses] == states
    init = statuses[-1].init_frame
    assert init is not None and all(s.init_frame is None for s in statuses[:init])
    assert all(s.init_frame == init for s in statuses[init:])
    min_tracked = load_params().min_tracked_points
    for s in statuses:
        if s.state == TrackingState.TRACKING:
            assert s.tracked_points >= min_tracked and s.keyframes >= 2 and s.map_points > 0
        else:
            assert s.tracked_points == 0
    assert all(s.state == TrackingState.INITIALISING and s.keyframes == 0
               for s in statuses[:init])
    assert statuses[init].keyframes == 2  # the map's two views
    n_ba = [s.bundle_adjustments for s in statuses]
    assert n_ba == sorted(n_ba) and n_ba[init] == 1 and n_ba[-1] >= 3  # two-view BA, then local
    end = system.status()  # after finish: the final BA and the re-fit
    assert end.frames == len(straight_seq.images) and end.state == TrackingState.TRACKING
    assert end.keyframes == len(system.keyframe_trajectory())
    assert end.map_points == len(system.map_points())
    assert end.bundle_adjustments == n_ba[-1] + 1  # the final global BA
    assert end.loop_closures == 0 and end.loop_pairs == ()
    assert end.relocalisations == () and end.resets == ()
    for value in (end.tracked_points, end.keyframes, end.map_points, end.loop_closures,
                  end.frames, end.init_frame, end.bundle_adjustments):
        assert type(value) is int
