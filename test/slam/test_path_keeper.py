"""slam_node's slam/path kept ready (rescue_vslam_ros.path_keeper) on the library's SlamSystem:
one pose made per tracked frame, a bounded tail refreshed after local BA, a whole rebuild only
after a correction; and SlamSystem.recent_trajectory, the tail it refreshes from. Costs are
counted (poses made), never timed."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rescue_vslam_ros.path_keeper import PathKeeper

KEYFRAMES = 4   # (slam_node: ba_window + 1; a shorter tail here, for a 50-frame sequence)


def _keeper(max_poses):
    return PathKeeper(max_poses, make_pose=lambda stamp, T: (stamp, np.array(T)))


def test_appending_costs_one_pose_whatever_the_length():
    keeper = _keeper(500)
    made = []
    for i in range(10000):
        before = keeper.built
        keeper.append(i, i * 100, np.eye(4))
        made.append(keeper.built - before)
    assert set(made) == {1}                       # the same cost at frame 10 and at 10000
    assert len(keeper) == 500 and keeper.indices() == list(range(9500, 10000))
    assert keeper.rebuilds == 0
    assert [s for s, _ in keeper.poses()][:2] == [950000, 950100]


@settings(max_examples=60, deadline=None)
@given(ops=st.lists(st.tuples(st.sampled_from(["append", "tail", "rebuild"]),
                              st.integers(1, 40)), max_size=60),
       max_poses=st.integers(1, 50))
def test_the_kept_poses_are_the_latest_in_frame_order(ops, max_poses):
    keeper = _keeper(max_poses)
    truth = {}          # frame index -> the pose it should have now
    n = 0
    for op, k in ops:
        if op == "append":
            for _ in range(k):
                truth[n] = float(n)
                keeper.append(n, n, np.full((4, 4), float(n)))
                n += 1
        elif op == "tail" and n:
            start = max(0, n - k)
            entries = [(i, i, np.full((4, 4), i + 0.5)) for i in range(start, n)]
            before = keeper.built
            keeper.replace_tail(entries)
            assert keeper.built - before == len(entries)     # only the tail is made again
            truth.update((i, i + 0.5) for i in range(start, n))
        elif op == "rebuild":
            entries = [(i, i, np.full((4, 4), i - 0.25)) for i in range(n)]
            keeper.rebuild(entries, version=op + str(k))
            assert not keeper.stale(op + str(k)) and keeper.stale(None)
            truth = dict((i, i - 0.25) for i in range(n))
    idx = keeper.indices()
    assert idx == sorted(set(idx)) and len(idx) <= max_poses
    assert idx == list(range(max(0, n - max_poses), n))
    assert [T[0, 0] for _, T in keeper.poses()] == [truth[i] for i in idx]


def test_stamps_are_kept_exactly_and_only_for_recent_frames():
    keeper = _keeper(10)
    for i in range(5000):
        keeper.note_stamp(i, ("stamp", i))
    assert keeper.stamp_of(4999, 0.0, lambda t: "from %r" % t) == ("stamp", 4999)
    assert keeper.stamp_of(3, 0.3, lambda t: "from %r" % t) == "from 0.3"  # forgotten
    assert len(keeper._stamps) <= 2 * 10 + 1000


def test_recent_trajectory_is_the_tail_of_the_trajectory(straight_seq, synthetic_camera):
    from rescue_vslam.slam import SlamSystem, load_params
    system = SlamSystem(synthetic_camera, load_params(overrides={"threaded": False}))
    try:
        for i, img in enumerate(straight_seq.images[:40]):
            system.process(img, i / 10.0)
        full = system.trajectory()
        tail = system.recent_trajectory(3, 10 ** 6)
        assert 0 < len(tail) < len(full)
        assert [i for i, _, _ in tail] == [i for i, _, _ in full[-len(tail):]]
        for (_, _, A), (_, _, B) in zip(tail, full[-len(tail):]):
            assert np.allclose(A, B)
        refs = set(ref for i, t, ref, T in system.frames[-len(tail):])
        assert len(refs) <= 3
        assert len(system.recent_trajectory(3, 5)) == 5      # the limit holds
    finally:
        system.close()


def test_a_slam_run_refreshes_a_bounded_tail_and_rebuilds_only_on_a_correction(
        straight_seq, synthetic_camera):
    """slam_node's loop on a real SLAM run: per publication (every 5 frames) the poses made
    stay bounded while the run grows; a loop correction (the map's correction count) makes
    one whole rebuild."""
    from rescue_vslam.slam import SlamSystem, load_params
    system = SlamSystem(synthetic_camera, load_params(overrides={"threaded": False}))
    keeper = _keeper(1000)
    made, kinds = [], []
    try:
        for i, img in enumerate(straight_seq.images):
            T = system.process(img, i / 10.0)
            keeper.note_stamp(i, i)
            if T is not None:
                keeper.append(i, i, T)
            if i % 5 == 4:
                version = (id(system.map), system.map.correction_version)
                before = keeper.built
                kinds.append(keeper.refresh(system, lambda T: T, version, KEYFRAMES))
                made.append(keeper.built - before)
        assert kinds[0] == "rebuild" and set(kinds[1:]) == {"tail"}
        tails = made[1:]
        assert max(tails) < 30 and tails[-1] < len(keeper) / 2, made   # not the whole path
        # the keeper's path is the library's trajectory, pose for pose
        full = system.trajectory()
        assert keeper.indices() == [i for i, _, _ in full]
        err = max(np.abs(A[:3, 3] - B[:3, 3]).max() for (_, A), (_, _, B) in
                  zip(keeper.poses(), full))
        assert err < 1e-3       # what local BA still moves beyond the tail: little
        system.map.correction_version += 1                    # as a loop closure does
        version = (id(system.map), system.map.correction_version)
        assert keeper.refresh(system, lambda T: T, version, KEYFRAMES) == "rebuild"
        assert keeper.refresh(system, lambda T: T, version, 4, rescaled=True) == "rebuild"
        assert keeper.refresh(system, lambda T: T, version, KEYFRAMES) == "tail"
    finally:
        system.close()
